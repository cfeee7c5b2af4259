"""The ``hsim`` command line (hsim.cli): check, run (overrides, summaries, resume), info, export,
and the H5MD files it writes as read by MDAnalysis and gsd."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

import hsim
from hsim.cli import main
from hsim.io import load_checkpoint, read_header, read_trajectory

SUMMARY_KEYS = ("status", "time", "events", "collisions", "wall_s", "cpu_s", "collisions_per_s",
                "energy_initial", "energy_final", "energy_dissipated", "momentum_drift",
                "max_overlap", "n_particles")


@pytest.fixture
def three_ball(configs):
    return str(configs / "three_ball_collapse.yaml")


def test_check_lists_the_active_components(three_ball, capsys):
    assert main(["check", three_ball]) == 0
    out = capsys.readouterr().out
    assert "boundary" in out and "open" in out
    lines = {line.split(":", 1)[0].strip("# ").strip(): line for line in out.splitlines()
             if line.startswith("#   ")}
    assert "open" in lines["boundary"]
    assert "restitution e=0.5" in lines["collisions"]
    assert "off" in lines["walls"] and "off" in lines["output"]
    assert "3 particles, all checks passed" in out
    # the resolved scene is printed as YAML that loads back to the same scene
    scene_text = out.split("# 3 particles")[0]
    assert hsim.load_scene(yaml.safe_load(scene_text)) == hsim.load_scene(three_ball)


def test_check_applies_overrides(three_ball, capsys):
    assert main(["check", three_ball, "--set", "collisions.e=0.25"]) == 0
    assert "restitution e=0.25" in capsys.readouterr().out


def test_check_of_a_large_scene_of_groups_shortens_every_group(tmp_path, capsys):
    # more than 20 particles in a list of groups: the header shortens each group's lists
    scene = {"dimension": 2, "box": {"kind": "periodic", "size": [40.0, 40.0]},
             "run": {"until": 1.0},
             "particles": [
                 {"position": [[1.0 + 2.0 * k, 1.0] for k in range(18)]
                  + [[1.0 + 2.0 * k, 5.0] for k in range(12)],
                  "velocity": [[1.0, 0.0]] * 30, "radius": 0.5},
                 {"position": [[1.0 + 2.0 * k, 39.0] for k in range(3)],
                  "velocity": [[0.0, 0.0]] * 3, "radius": 0.25}]}
    path = tmp_path / "groups.yaml"
    path.write_text(yaml.safe_dump(scene))
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "# 33 particles, all checks passed" in out
    for rows in (30, 3):
        assert f"position: <{rows} rows>" in out and f"velocity: <{rows} rows>" in out


def test_run_with_overrides_writes_the_summary_json(three_ball, tmp_path, capsys):
    path = tmp_path / "summary.json"
    code = main(["run", three_ball, "--set", "run.until=50", "--set", "collisions.e=0.2",
                 "--summary-json", str(path), "--no-progress"])
    assert code == 0
    assert capsys.readouterr().out.startswith("completed: t=50 ")
    summary = json.loads(path.read_text())
    for key in SUMMARY_KEYS:
        assert key in summary, key
    assert summary["status"] == "completed"
    assert summary["time"] == 50.0
    assert summary["n_particles"] == 3
    # e = 0.2 gives exactly four collisions (see test_reference.py), all within t < 2
    assert summary["collisions"] == summary["events"] == 4
    assert summary["energy_initial"] == pytest.approx(0.5 * (0.81 + 0.01 + 0.64), rel=1e-15)
    assert summary["energy_final"] + summary["energy_dissipated"] == pytest.approx(
        summary["energy_initial"], rel=1e-14)
    assert summary["momentum_drift"] < 1e-15 and summary["max_overlap"] == 0.0


def test_run_engine_option_gives_the_same_run(three_ball, tmp_path):
    out = {}
    for engine in ("fast", "reference"):
        path = tmp_path / f"{engine}.json"
        assert main(["run", three_ball, "--engine", engine, "--summary-json", str(path),
                     "--no-progress"]) == 0
        out[engine] = json.loads(path.read_text())
    assert out["fast"]["engine"] == "fast" and out["reference"]["engine"] == "reference"
    for key in ("collisions", "energy_final", "energy_dissipated", "time"):
        assert out["fast"][key] == out["reference"][key], key


def test_invalid_override_exits_2_naming_the_key(three_ball, capsys):
    assert main(["run", three_ball, "--set", "collisions.e=1.5", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "collisions.e" in err and "1.5" in err
    assert main(["check", three_ball, "--set", "box.colour=red"]) == 2
    assert "box.colour" in capsys.readouterr().err


def test_run_without_a_scene_or_with_a_missing_file_exits_2(tmp_path, capsys):
    assert main(["run", "--no-progress"]) == 2
    assert "scene" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "nope.yaml"), "--no-progress"]) == 2
    assert "nope.yaml" in capsys.readouterr().err


def test_console_script_exit_codes(three_ball):
    script = Path(sys.executable).parent / "hsim"
    if not script.exists():
        pytest.skip("hsim console script not installed next to this interpreter")
    ok = subprocess.run([str(script), "check", three_ball], capture_output=True, text=True)
    assert ok.returncode == 0 and "boundary" in ok.stdout
    bad = subprocess.run([str(script), "check", three_ball, "--set", "collisions.e=1.5"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "collisions.e" in bad.stderr


# --- resume ----------------------------------------------------------------------------------

def small_gas_yaml(tmp_path, out_name):
    scene = {"name": "cli resume", "dimension": 2, "box": {"kind": "periodic"},
             "particles": {"generate": {"n": 40, "packing_fraction": 0.3, "temperature": 1.0,
                                        "seed": 8}, "radius": 0.5},
             "collisions": {"model": "restitution", "e": 0.9},
             "run": {"until": 4.0},
             "output": {"path": str(tmp_path / out_name), "every": 0.5, "checkpoint_every": 1.0}}
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(scene))
    return path


def test_run_resume_continues_an_interrupted_run_bit_for_bit(tmp_path, capsys):
    scene = small_gas_yaml(tmp_path, "whole.h5")
    assert main(["run", str(scene), "--no-progress"]) == 0  # the uninterrupted run
    # an interrupted run: stopped after its checkpoint at t = 2
    cut = tmp_path / "cut.h5"
    sim = hsim.Simulation.from_yaml(scene, [f"output.path={json.dumps(str(cut))}"])
    sim.attach_output()
    sim.run(until=2.0)
    sim.close()
    assert read_header(cut)["n_frames"] == 5
    summary = tmp_path / "resumed.json"
    capsys.readouterr()
    assert main(["run", "--resume", str(cut), "--summary-json", str(summary),
                 "--no-progress"]) == 0
    assert capsys.readouterr().out.startswith("completed: t=4 ")
    s = json.loads(summary.read_text())
    assert s["status"] == "completed" and s["time"] == 4.0 and s["collisions"] > 0
    whole, resumed = read_trajectory(tmp_path / "whole.h5"), read_trajectory(cut)
    np.testing.assert_array_equal(resumed["time"], np.arange(9) * 0.5)
    for key in ("time", "step", "position", "velocity"):
        assert np.array_equal(whole[key], resumed[key]), key


def test_resume_extends_a_finished_run_with_run_until(tmp_path, capsys):
    scene = small_gas_yaml(tmp_path, "whole.h5")
    assert main(["run", str(scene), "--no-progress", "--set", "run.until=6",
                 "--set", f"output.path={json.dumps(str(tmp_path / 'six.h5'))}"]) == 0
    assert main(["run", str(scene), "--no-progress"]) == 0  # to t = 4, finished
    summary = tmp_path / "extended.json"
    capsys.readouterr()
    assert main(["run", "--resume", str(tmp_path / "whole.h5"), "--set", "run.until=6",
                 "--summary-json", str(summary), "--no-progress"]) == 0
    assert capsys.readouterr().out.startswith("completed: t=6 ")
    s = json.loads(summary.read_text())
    assert s["status"] == "completed" and s["time"] == 6.0
    six, extended = read_trajectory(tmp_path / "six.h5"), read_trajectory(tmp_path / "whole.h5")
    for key in ("time", "step", "position", "velocity"):
        assert np.array_equal(six[key], extended[key]), key
    # the new end is the scene's now: resumed again, the run is already there
    assert load_checkpoint(tmp_path / "whole.h5")["time"] == 6.0
    assert main(["run", "--resume", str(tmp_path / "whole.h5"), "--no-progress"]) == 0
    assert capsys.readouterr().out.startswith("completed: t=6 ")


def test_resume_honours_run_max_events(tmp_path, capsys):
    scene = small_gas_yaml(tmp_path, "whole.h5")
    assert main(["run", str(scene), "--no-progress", "--set", "run.until=2"]) == 0
    done = load_checkpoint(tmp_path / "whole.h5")["counters"]["events"]
    summary = tmp_path / "more.json"
    assert main(["run", "--resume", str(tmp_path / "whole.h5"), "--set", "run.until=null",
                 "--set", f"run.max_events={done + 500}", "--summary-json", str(summary),
                 "--no-progress"]) == 0
    s = json.loads(summary.read_text())
    assert s["status"] == "max_events" and s["events"] == done + 500


@pytest.mark.parametrize("item", ["collisions.e=0.5", "dimension=3", "box.kind=walls",
                                  "particles.radius=0.4", "engine=reference", "run.seed=2",
                                  "output.every=0.1"])
def test_resume_refuses_keys_that_cannot_change_naming_them(tmp_path, capsys, item):
    scene = small_gas_yaml(tmp_path, "whole.h5")
    assert main(["run", str(scene), "--no-progress", "--set", "run.until=1"]) == 0
    capsys.readouterr()
    assert main(["run", "--resume", str(tmp_path / "whole.h5"), "--set", item,
                 "--no-progress"]) == 2
    key = item.split("=")[0]
    err = capsys.readouterr().err
    assert f"run.until and run.max_events can change on resume; got {key}" in err, err
    assert "Traceback" not in err


def test_out_on_a_scene_without_output_implies_default_cadences(tmp_path, capsys):
    scene = yaml.safe_load(small_gas_yaml(tmp_path, "unused.h5").read_text())
    del scene["output"]
    path = tmp_path / "plain.yaml"
    path.write_text(yaml.safe_dump(scene))
    out = tmp_path / "out.h5"
    assert main(["run", str(path), "--out", str(out), "--no-progress"]) == 0
    frames = read_trajectory(out)["time"]
    np.testing.assert_allclose(frames, np.arange(101) * 0.04, rtol=1e-12)
    assert load_checkpoint(out)["time"] == pytest.approx(4.0)
    # without run.until there is no cadence to imply: refused, saying what to give
    capsys.readouterr()
    assert main(["run", str(path), "--out", str(out), "--set", "run.until=null",
                 "--set", "run.max_events=100", "--no-progress"]) == 2
    assert "output.every" in capsys.readouterr().err


# --- a real trajectory: info, MDAnalysis, gsd ------------------------------------------------

@pytest.fixture(scope="module")
def granular_run(tmp_path_factory, configs):
    """configs/granular_cooling_2d.yaml (2000 disks, frames every 0.5) run to t = 2."""
    tmp = tmp_path_factory.mktemp("granular")
    out, summary = tmp / "granular.h5", tmp / "summary.json"
    code = main(["run", str(configs / "granular_cooling_2d.yaml"), "--set", "run.until=2",
                 "--out", str(out), "--summary-json", str(summary), "--no-progress"])
    assert code == 0
    return out, json.loads(summary.read_text())


def test_granular_run_summary(granular_run):
    _, s = granular_run
    assert s["status"] == "completed" and s["time"] == 2.0 and s["n_particles"] == 2000
    assert s["energy_initial"] == pytest.approx(2000.0, rel=1e-12)  # N d T/2, d = 2, T = 1
    assert 0.0 < s["energy_dissipated"] < s["energy_initial"]
    assert s["energy_final"] + s["energy_dissipated"] == pytest.approx(s["energy_initial"],
                                                                       rel=1e-12)


def test_info_mentions_the_frames(granular_run, capsys):
    path, _ = granular_run
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "frames: 5" in out and "time 0 .. 2" in out
    assert "particles: 2000" in out and "granular cooling 2d" in out


@pytest.mark.filterwarnings("ignore:there is no reference attributes:UserWarning")
def test_trajectory_loads_in_mdanalysis(granular_run):
    mda = pytest.importorskip("MDAnalysis")
    path, _ = granular_run
    traj = read_trajectory(path)
    u = mda.Universe(str(path), format="H5MD", topology_format="MINIMAL", n_atoms=2000,
                     convert_units=False)
    assert len(u.atoms) == 2000
    assert len(u.trajectory) == 5 == len(traj["time"])
    box = read_header(path)["box_size"]
    for k, ts in enumerate(u.trajectory):
        assert ts.time == pytest.approx(0.5 * k)
        np.testing.assert_allclose(ts.positions[:, :2], traj["position"][k], rtol=1e-6,
                                   atol=1e-4)
        assert np.all(ts.positions[:, 2] == 0.0)
        np.testing.assert_allclose(ts.dimensions[:2], box, rtol=1e-6)


def test_export_gsd_is_readable(granular_run, tmp_path, capsys):
    hoomd = pytest.importorskip("gsd.hoomd")
    path, _ = granular_run
    out = tmp_path / "granular.gsd"
    assert main(["export", str(path), "--gsd", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    traj = read_trajectory(path)
    box = read_header(path)["box_size"]
    with hoomd.open(str(out), "r") as frames:
        assert len(frames) == 5
        for k, frame in enumerate(frames):
            assert frame.particles.N == 2000
            assert frame.configuration.dimensions == 2
            np.testing.assert_allclose(frame.configuration.box[:2], box, rtol=1e-6)
            np.testing.assert_allclose(frame.particles.position[:, :2],
                                       traj["position"][k] - box / 2, rtol=0, atol=1e-4)
            np.testing.assert_allclose(frame.particles.diameter, 1.0)


@pytest.mark.parametrize("action, code", [("stop", 0), ("error", 3)])
def test_a_collapsing_run_reports_and_keeps_its_summary(three_ball, tmp_path, capsys, action,
                                                        code):
    path = tmp_path / "summary.json"
    rc = main(["run", three_ball, "--set", "collisions.e=0.05", "--set",
               f"collapse.action={action}", "--summary-json", str(path), "--no-progress"])
    assert rc == code
    out = capsys.readouterr()
    assert "inelastic collapse at t=1.54545454" in out.out
    summary = json.loads(path.read_text())
    assert summary["status"] == "collapsed"
    assert summary["collapse"]["particles"] == [0, 1, 2]
    assert (action == "error") == ("hsim: inelastic collapse" in out.err)
