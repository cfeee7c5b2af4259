"""Faults: ``hsim run`` killed with SIGKILL at random moments, then ``hsim run --resume``.

tests/test_h5md.py kills a bare H5MD *writer* (frames and checkpoints of made-up data) and
tests/test_cli.py resumes a run that stopped cleanly. Here the whole command is killed, the
simulation included, several times in a row, the later kills landing in resumed runs:

- after every kill the file opens and holds only whole frames, each equal bit for bit to the
  same frame of an uninterrupted run, and its last complete checkpoint is that run's state;
- ``--resume`` then finishes the run with the uninterrupted run's trajectory and final state,
  bit for bit (wall and CPU times aside);
- files that cannot be resumed (truncated, of another checkpoint format version, not HDF5,
  not hsim's) are refused with a clear message and exit code 2, never a traceback or a hang.
"""
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
import yaml

import hsim
from hsim.cli import main
from hsim.io import load_checkpoint, read_observable, read_trajectory
from hsim.io.checkpoint import GROUP, open_for_read, read_checkpoint

# 2D periodic restitution, as tests/test_cli.py (same compiled loop); output-heavy on purpose,
# so that a kill has many frames and checkpoints to land between.
SCENE = {
    "name": "fault test", "dimension": 2, "box": {"kind": "periodic"},
    "particles": {"generate": {"n": 200, "packing_fraction": 0.35, "temperature": 1.0,
                               "seed": 11}, "radius": 0.5},
    "collisions": {"model": "restitution", "e": 0.95},
    "run": {"until": 24.0},
    "output": {"path": "unused.h5", "every": 0.125, "checkpoint_every": 1.0},
}
ATTEMPTS = 4  # kills that land in a run (with frames written) wanted, in at most
MAX_ATTEMPTS = 10  # attempts (a run may also finish before its kill, or die in its start-up)
CHILD = [sys.executable, "-c", "import sys; from hsim.cli import main; sys.exit(main())"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run: its file, trajectory, checkpoints and summary."""
    tmp = tmp_path_factory.mktemp("faults")
    scene = tmp / "scene.yaml"
    scene.write_text(yaml.safe_dump(SCENE))
    path, summary = tmp / "whole.h5", tmp / "whole.json"
    t0 = time.perf_counter()
    assert main(["run", str(scene), "--out", str(path), "--summary-json", str(summary),
                 "--no-progress"]) == 0
    wall = time.perf_counter() - t0
    with open_for_read(path) as f:
        rows = [read_checkpoint(f[GROUP], row) for row in range(int(f[GROUP]["count"][0]))]
    return {"scene": scene, "path": path, "trajectory": read_trajectory(path), "wall": wall,
            "checkpoints": {ckpt["step"]: ckpt for ckpt in rows},
            "summary": json.loads(summary.read_text())}


def assert_state_equal(a, b):
    """Two checkpoint dicts hold the same dynamical state, bit for bit (times of the wall clock
    and CPU aside)."""
    assert a["time"] == b["time"] and a["step"] == b["step"]
    for key in ("position", "velocity", "radius", "mass"):
        assert a[key].tobytes() == b[key].tobytes(), key
    assert a["counters"] == b["counters"]
    for name, value in a["accumulators"].items():
        if name not in ("wall_s", "cpu_s", "compile_s", "run_compile_s"):  # timings
            assert value == b["accumulators"][name], name
    for name, array in a["per_particle"].items():
        assert array.tobytes() == b["per_particle"][name].tobytes(), name


def check_killed_file(path, ref):
    """What a kill left: whole frames equal to the uninterrupted run's; returns (frames,
    checkpoint step or None), or None if the file was killed before its layout was written."""
    try:
        traj = read_trajectory(path)
    except (OSError, KeyError, ValueError):
        # killed while creating the file: nothing was flushed yet, so nothing can be resumed
        with pytest.raises((OSError, ValueError)):
            load_checkpoint(path)
        return None
    whole = ref["trajectory"]
    frames = len(traj["time"])
    assert frames <= len(whole["time"])
    for key in ("time", "step", "position", "velocity"):
        assert np.array_equal(traj[key], whole[key][:frames]), key
    _, _, energy = read_observable(path, "kinetic_energy")
    assert len(energy) == frames
    try:
        ckpt = load_checkpoint(path)
    except ValueError as err:
        assert "no complete checkpoint" in str(err)
        return frames, None
    assert_state_equal(ckpt, ref["checkpoints"][ckpt["step"]])
    assert frames >= ckpt["step"] + 1  # the frames up to the checkpoint are all there
    return frames, ckpt["step"]


def spawn_and_kill(args, delay, cwd):
    """Run ``hsim ARGS`` in a child and SIGKILL it ``delay`` seconds after it starts; returns
    the child's exit code (``-SIGKILL`` if the kill landed) and its stderr."""
    child = subprocess.Popen(CHILD + args, cwd=cwd, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    try:
        child.wait(timeout=delay)
    except subprocess.TimeoutExpired:
        child.send_signal(signal.SIGKILL)
    _, err = child.communicate(timeout=120)
    return child.returncode, err


def child_timing(reference, tmp_path):
    """``(start-up s, run s)`` of an uninterrupted ``hsim run`` child on this machine now."""
    summary = tmp_path / "timing.json"
    t0 = time.perf_counter()
    subprocess.run(CHILD + ["run", str(reference["scene"]), "--out", str(tmp_path / "timing.h5"),
                            "--summary-json", str(summary), "--no-progress"],
                   cwd=tmp_path, stdout=subprocess.DEVNULL, check=True, timeout=600)
    total = time.perf_counter() - t0
    wall = json.loads(summary.read_text())["wall_s"]
    return max(total - wall, 0.1), wall


def test_hsim_run_killed_at_random_moments_resumes_to_the_uninterrupted_state(reference,
                                                                               tmp_path):
    path = tmp_path / "run.h5"
    rng = random.Random(20240605)
    startup, wall = child_timing(reference, tmp_path)
    killed_with_frames = 0
    history = []
    for attempt in range(MAX_ATTEMPTS):
        if killed_with_frames >= ATTEMPTS:
            break
        resume = path.exists() and _has_checkpoint(path)
        args = (["run", "--resume", str(path)] if resume else
                ["run", str(reference["scene"]), "--out", str(path)]) + ["--no-progress"]
        # kills land in the start-up (interpreter, hsim, the cached loop) too, but mostly in
        # the run: start-up and run are measured on this machine, at its present load, and a
        # resumed run has only the part after its checkpoint left
        left = 1.0 - load_checkpoint(path)["time"] / SCENE["run"]["until"] if resume else 1.0
        delay = rng.uniform(0.5 * startup, startup + 0.9 * wall * max(left, 0.05))
        code, err = spawn_and_kill(args, delay, tmp_path)
        history.append((attempt, "resume" if resume else "fresh", round(delay, 2), code))
        if code == 0:  # finished before the kill: it is the uninterrupted run; start afresh
            done = read_trajectory(path)
            for key in ("time", "step", "position", "velocity"):
                assert np.array_equal(done[key], reference["trajectory"][key]), (key, history)
            path.unlink()
            continue
        assert code == -signal.SIGKILL, (history, err)
        if not path.exists():
            continue  # killed before the file was created
        state = check_killed_file(path, reference)
        if state is not None and state[0] > 1:
            killed_with_frames += 1
    assert killed_with_frames >= 2, f"too few kills landed inside the run: {history}"
    print("kills (attempt, run, delay s, exit code):", history)

    summary = tmp_path / "resumed.json"
    if path.exists() and _has_checkpoint(path):
        args = ["run", "--resume", str(path)]
    else:
        args = ["run", str(reference["scene"]), "--out", str(path)]
    assert main(args + ["--summary-json", str(summary), "--no-progress"]) == 0
    whole, resumed = reference["trajectory"], read_trajectory(path)
    for key in ("time", "step", "position", "velocity"):
        assert np.array_equal(resumed[key], whole[key]), key
    for name in ("kinetic_energy", "energy_dissipated", "collisions"):
        assert np.array_equal(read_observable(path, name)[2],
                              read_observable(reference["path"], name)[2]), name
    assert_state_equal(load_checkpoint(path), load_checkpoint(reference["path"]))
    s, r = json.loads(summary.read_text()), reference["summary"]
    for key in ("status", "time", "events", "collisions", "energy_final", "energy_dissipated",
                "momentum_drift", "max_overlap"):
        assert s[key] == r[key], key


def _has_checkpoint(path):
    try:
        load_checkpoint(path)
    except (OSError, ValueError):
        return False
    return True


# --- files that cannot be resumed ------------------------------------------------------------

@pytest.fixture(scope="module")
def checkpoint_file(reference, tmp_path_factory):
    """A standalone checkpoint of the fault scene at t = 2."""
    sim = hsim.Simulation.from_yaml(reference["scene"])
    sim.run(until=2.0)
    path = tmp_path_factory.mktemp("ckpt") / "state.h5"
    sim.save_checkpoint(path)
    return path


def refused(path, capsys, *words):
    """``Simulation.from_checkpoint`` raises ValueError and ``hsim run --resume`` exits 2, both
    naming the file and saying why (``words``)."""
    with pytest.raises(ValueError) as info:
        hsim.Simulation.from_checkpoint(path)
    message = str(info.value)
    assert str(path) in message and all(w in message for w in words), message
    capsys.readouterr()
    assert main(["run", "--resume", str(path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hsim: ") and str(path) in err and "Traceback" not in err
    return message


@pytest.mark.parametrize("fraction", [0.0, 0.002, 0.05, 0.3, 0.6, 0.9, 0.999])
def test_a_truncated_checkpoint_is_refused(checkpoint_file, tmp_path, capsys, fraction):
    data = checkpoint_file.read_bytes()
    cut = tmp_path / "cut.h5"
    cut.write_bytes(data[:int(len(data) * fraction)])
    word = "not a readable" if fraction == 0.0 else "truncated"  # no superblock: not HDF5
    refused(cut, capsys, word)


def test_a_truncated_trajectory_is_refused(reference, tmp_path, capsys):
    data = reference["path"].read_bytes()
    cut = tmp_path / "cut.h5"
    cut.write_bytes(data[:len(data) // 2])
    refused(cut, capsys, "truncated")


@pytest.mark.parametrize("attrs, words", [
    ({"format_version": 2}, ["version 2", "version 1"]),
    ({"format_version": 0}, ["version 0"]),
    ({"format": "other-format"}, ["'other-format'"]),
])
def test_a_checkpoint_of_another_format_version_is_refused(checkpoint_file, tmp_path, capsys,
                                                           attrs, words):
    path = tmp_path / "other.h5"
    shutil.copy(checkpoint_file, path)
    with h5py.File(path, "r+") as f:
        f[GROUP].attrs.update(attrs)
    refused(path, capsys, *words)


def test_a_checkpoint_without_a_version_is_refused(checkpoint_file, tmp_path, capsys):
    path = tmp_path / "unversioned.h5"
    shutil.copy(checkpoint_file, path)
    with h5py.File(path, "r+") as f:
        del f[GROUP].attrs["format_version"]
    refused(path, capsys, "version None")


def test_files_that_are_not_hsim_checkpoints_are_refused(tmp_path, capsys):
    text = tmp_path / "notes.h5"
    text.write_text("not an HDF5 file\n")
    refused(text, capsys, "not a readable")
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["data"] = np.arange(3)
    refused(other, capsys, "not an hsim file")
    with pytest.raises(FileNotFoundError):
        hsim.Simulation.from_checkpoint(tmp_path / "missing.h5")
    assert main(["run", "--resume", str(tmp_path / "missing.h5"), "--no-progress"]) == 2


def test_a_damaged_checkpoint_dataset_is_refused(checkpoint_file, tmp_path, capsys):
    path = tmp_path / "damaged.h5"
    shutil.copy(checkpoint_file, path)
    with h5py.File(path, "r+") as f:
        del f[GROUP]["velocity"]
    refused(path, capsys, "damaged")


def test_the_uninterrupted_reference_is_a_real_run(reference):
    """Guards the fault test against a trivial scene: many collisions, frames and checkpoints."""
    s = reference["summary"]
    assert s["status"] == "completed" and s["time"] == SCENE["run"]["until"]
    assert s["collisions"] > 3000
    assert len(reference["trajectory"]["time"]) == 24 * 8 + 1
    assert len(reference["checkpoints"]) >= 20
    assert os.path.getsize(reference["path"]) > 10 ** 5
