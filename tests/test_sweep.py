"""Parameter sweeps (hsim.sweep, ``hsim sweep``): the grid, the executors, seeds, bad files."""
import hashlib
import json
from fractions import Fraction

import pytest
import yaml

import hsim
from hsim.cli import main
from hsim.sweep import SweepError, derive_seed, expand, load_sweep, run_sweep

from three_balls import THREE_V, THREE_X, exact_1d

E_VALUES = [0.05, 0.07, 0.075, 0.5]  # 7 − 4√3 = 0.0718 lies between 0.07 and 0.075


@pytest.fixture
def three_ball_sweep(configs):
    return {"base": str(configs / "three_ball_collapse.yaml"), "set": {"run.until": 100.0},
            "grid": {"collisions.e": E_VALUES}}


def check_three_ball_rows(rows):
    """Below e_c a detected collapse; above it exactly the rational history's count."""
    assert [r["collisions.e"] for r in rows] == E_VALUES
    for row in rows:
        e = row["collisions.e"]
        if e < 0.0718:
            assert row["status"] == "collapsed"
            assert row["collapse_particles"] == 3
            # the exact history converges on t_c (17/11 at e = 0.05); hsim's time is off by about
            # the time left when the gaps reach round-off (2e-9 relative at 0.05, 2e-5 at 0.07)
            exact, _, _ = exact_1d(THREE_X, THREE_V, Fraction(e), max_collisions=140)
            t_c = float(exact[-1][2])
            assert row["collapse_time"] == pytest.approx(t_c, rel=1e-4 if e == 0.07 else 1e-8)
        else:
            exact, _, _ = exact_1d(THREE_X, THREE_V, Fraction(e), until=100)
            assert row["status"] == "completed" and row["collisions"] == len(exact)


def test_local_executor_runs_four_independent_runs(three_ball_sweep, tmp_path):
    result = run_sweep(three_ball_sweep, workers=2, out_dir=tmp_path, progress=False)
    check_three_ball_rows(result.rows)
    assert result.failed == []
    # one summary JSON per run, and one table
    for run in result.runs:
        record = json.loads((tmp_path / "runs" / f"{run['id']}.json").read_text())
        assert record["params"] == {"collisions.e": run["params"]["collisions.e"]}
        assert record["summary"]["status"] == run["summary"]["status"]
        assert "collisions.e=" + json.dumps(run["params"]["collisions.e"]) in record["overrides"]
    lines = (tmp_path / "sweep.csv").read_text().splitlines()
    assert len(lines) == 5 and lines[0].startswith("id,collisions.e,seed,status")


def test_dask_local_cluster_gives_the_same_table(three_ball_sweep, tmp_path):
    pytest.importorskip("distributed")
    local = run_sweep(three_ball_sweep, executor="serial", out_dir=tmp_path / "a", progress=False)
    dask = run_sweep(three_ball_sweep, dask_local=2, out_dir=tmp_path / "b", progress=False)
    check_three_ball_rows(dask.rows)
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in local.rows]
    assert [{k: v for k, v in r.items() if k != "wall_s"} for r in dask.rows] == strip


def gas_sweep(**extra):
    sweep = {"base": {"dimension": 2, "box": {"kind": "periodic"},
                      "particles": {"generate": {"n": 30, "packing_fraction": 0.3,
                                                 "temperature": 1.0, "melt": 0}},
                      "collisions": {"model": "restitution", "e": 0.9},
                      "run": {"max_events": 300}},
             "grid": {"collisions.e": [0.8, 0.9], "particles.generate.n": [30, 40]}}
    sweep.update(extra)
    return sweep


def test_seeds_derive_from_the_parameters_and_reruns_repeat(tmp_path):
    first = run_sweep(gas_sweep(), executor="serial", out_dir=tmp_path / "1", progress=False)
    again = run_sweep(gas_sweep(), workers=2, out_dir=tmp_path / "2", progress=False)
    seeds = [r["seed"] for r in first.rows]
    assert len(set(seeds)) == 4  # every parameter set its own seed
    for row, run in zip(first.rows, first.runs):
        params = {"collisions.e": row["collisions.e"],
                  "particles.generate.n": row["particles.generate.n"]}
        canonical = json.dumps({"salt": 0, "params": params}, sort_keys=True,
                               separators=(",", ":"))
        expected = int.from_bytes(hashlib.sha256(canonical.encode()).digest()[:8], "big") >> 1
        assert row["seed"] == expected == derive_seed(params)
        assert run["scene"]["particles"]["generate"]["seed"] == expected
        assert run["scene"]["run"]["seed"] == expected
        # the seed reaches the generator: the same gas as a direct run with that seed
        direct = hsim.Simulation(hsim.load_scene(run["scene"]))
        direct.run(events=300)
        assert direct.summary()["energy_initial"] == run["summary"]["energy_initial"]
        assert direct.summary()["energy_final"] == run["summary"]["energy_final"]
    # rerun (another executor, other processes): identical results, bit for bit
    assert [(r["seed"], r["collisions"], r["energy_ratio"]) for r in again.rows] == \
        [(r["seed"], r["collisions"], r["energy_ratio"]) for r in first.rows]
    # seed.by: the same gas at both e (the seed depends on n only); a salt changes all seeds
    by_n = expand(load_sweep(gas_sweep(seed={"by": ["particles.generate.n"]})))
    assert by_n[0]["seed"] == by_n[2]["seed"] != by_n[1]["seed"]
    salted = expand(load_sweep(gas_sweep(seed={"salt": 1})))
    assert not {r["seed"] for r in salted} & set(seeds)


def test_zip_groups_vary_together_and_labels_stay_out_of_the_scene(configs):
    sweep = load_sweep({"base": str(configs / "three_ball_collapse.yaml"),
                        "grid": {"collisions.e": [0.1, 0.2]},
                        "zip": [{"particles.position": [[[0.0], [2.0], [4.3]],
                                                        [[0.0], [2.5], [5.0]]],
                                 "_start": ["config", "wider"]}]})
    runs = expand(sweep)
    assert [(r["params"]["collisions.e"], r["params"]["_start"]) for r in runs] == \
        [(0.1, "config"), (0.1, "wider"), (0.2, "config"), (0.2, "wider")]
    assert runs[1]["scene"]["particles"]["position"] == [[0.0], [2.5], [5.0]]
    assert not any("_start" in o for r in runs for o in r["overrides"])
    assert len({r["seed"] for r in runs}) == 4


@pytest.mark.parametrize("change, key", [
    ({"grid": {"collisions.e": [0.1, 1.5]}},
     r"grid\.collisions\.e\[1\]: got 1\.5; expected a number in \[0, 1\].*\(collisions\.e of run 0001\)"),
    ({"grid": {"collisions.e": []}}, r"grid\.collisions\.e: got \[\]"),
    ({"grid": {"collisions..e": [0.1]}}, r"grid\.collisions\.\.e"),
    ({"grid": {"collisions.e": 0.1}}, r"grid\.collisions\.e: got 0\.1; expected a mapping"),
    ({"grid": {"collisions.e": [0.1]}, "set": {"collisions.e": 0.2}},
     r"grid\.collisions\.e: .*not also in set"),
    ({"zip": [{"collisions.e": [0.1, 0.2], "run.until": [1.0]}]}, r"zip\[0\]\.run\.until"),
    ({"seed": {"by": ["run.until"]}}, r"seed\.by\[0\]"),
    ({"output": {"table": "t.txt"}}, r"output\.table"),
    ({"workers": 0}, r"workers: got 0"),
    ({"grids": {}}, r"grids: got .*no such key"),
    ({"set": {"run.untl": 5.0}}, r"set\.run\.untl: .*no such key"),
    ({"base": "no/such/scene.yaml"}, r"base: got 'no/such/scene.yaml'"),
])
def test_bad_sweep_files_name_the_key(configs, change, key):
    sweep = {"base": str(configs / "three_ball_collapse.yaml"),
             "grid": {"collisions.e": [0.1, 0.2]}}
    sweep.update(change)
    with pytest.raises(SweepError, match=key):
        expand(load_sweep(sweep))


def test_cli_sweep_prints_the_table_and_refuses_bad_files(configs, tmp_path, capsys):
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump({
        "base": str(configs / "three_ball_collapse.yaml"), "set": {"run.until": 100.0},
        "grid": {"collisions.e": [0.05, 0.5]},
        "output": {"dir": str(tmp_path / "out"), "table": "table.json"}}))
    assert main(["sweep", str(path), "--serial", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "collapsed" in out and "completed" in out
    table = json.loads((tmp_path / "out" / "table.json").read_text())
    assert [r["status"] for r in table] == ["collapsed", "completed"]
    assert table[1]["collisions"] == 3  # e = 0.5: (01)(12)(01), as in test_reference.py
    path.write_text(yaml.safe_dump({"base": str(configs / "three_ball_collapse.yaml"),
                                    "grid": {"collisions.e": [2.0]}}))
    assert main(["sweep", str(path), "--dry-run"]) == 2
    assert "invalid sweep: grid.collisions.e[0]: got 2.0" in capsys.readouterr().err


@pytest.mark.parametrize("text, expected", [
    (None, "a readable YAML file"), ("a: [1, 2", "valid YAML"), ("- 1\n- 2\n", "a mapping")])
def test_unreadable_or_non_mapping_sweep_and_base_files_are_sweep_errors(tmp_path, configs,
                                                                         text, expected):
    """The sweep file and its base scene are read by the scene's own YAML reader: the error
    names the key (``sweep`` or ``base``), the file and what it should hold."""
    bad = tmp_path / "bad.yaml"
    if text is not None:
        bad.write_text(text)
    with pytest.raises(SweepError, match=rf"^sweep: .*expected {expected}"):
        load_sweep(bad)
    sweep = load_sweep({"base": str(bad), "grid": {"collisions.e": [0.1]}})
    with pytest.raises(SweepError, match=rf"^base: .*expected {expected}"):
        expand(sweep)


def test_numerical_settings_keep_the_initial_state_and_gravity_rows_report_the_energy_error(
        tmp_path):
    """A convergence study in the kick step starts every point from the same cloud (the seed
    skips numerical keys), while a physical key still draws a state per value; with gravity the
    table gives the energy error, not a ratio of energies of no fixed sign."""
    cloud = {"dimension": 3, "box": {"kind": "open"},
             "particles": {"generate": {"kind": "uniform_sphere", "n": 60,
                                        "packing_fraction": 0.05, "temperature": 0.0},
                           "radius": 0.03, "mass": 1 / 60},
             "collisions": {"model": "restitution", "e": 0.5},
             "gravity": {"G": 1.0, "method": "direct", "dt": 0.02}, "run": {"until": 0.1}}
    sweep = {"base": cloud, "grid": {"gravity.dt": [0.02, 0.01], "gravity.theta": [0.5, 0.7]},
             "output": {"dir": str(tmp_path)}}
    result = run_sweep(sweep, executor="serial", progress=False)
    assert len({r["seed"] for r in result.rows}) == 1
    assert len({run["summary"]["energy_initial"] for run in result.runs}) == 1
    assert all(r["energy_ratio"] is None for r in result.rows)
    assert [r["energy_error"] for r in result.rows] == \
        [run["summary"]["energy_error"] for run in result.runs]
    assert abs(result.rows[0]["energy_error"]) > abs(result.rows[2]["energy_error"]) > 0  # dt²
    physical = expand(load_sweep({"base": cloud, "grid": {"gravity.dt": [0.02, 0.01],
                                                          "particles.generate.n": [60, 61]}}))
    assert physical[0]["seed"] == physical[2]["seed"] != physical[1]["seed"]
