"""Stopping a run cleanly: ``Simulation.request_stop``, Ctrl-C (SIGINT) and SIGTERM.

A stop is acted on at the next chunk boundary, never inside the compiled loop; the run then ends
one collision on, synchronised there as a run by event count ends, so a run stopped after ``k``
events in all is ``run(until, events=k)`` bit for bit, and so is everything after it.
"""
import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

import hsim
from hsim.cli import main
from hsim.io import load_checkpoint, read_trajectory
from hsim.simulation import _Pace
from regression_scenes import SCENES, fingerprint, scene

GOLDEN = json.loads((Path(__file__).parent / "data/regression.json").read_text())

# 2D elastic gas: ~2e6 collisions per second of wall time, 6000 per unit of simulated time
GAS = {
    "name": "interrupt test", "dimension": 2, "box": {"kind": "periodic"},
    "particles": {"generate": {"n": 4000, "packing_fraction": 0.35, "temperature": 1.0,
                               "seed": 5}, "radius": 0.5},
    "collisions": {"model": "elastic"},
    "run": {"until": 4000.0},
}


def gas(**sections):
    return hsim.load_scene({**GAS, **sections})


def state_bytes(sim):
    """The dynamical state of ``sim``, as bytes and counts (wall and CPU times aside)."""
    s = sim.state
    return (sim.time, s["position"].tobytes(), s["velocity"].tobytes(),
            sim.engine.counts()["collisions"])


def stop_after(sim, collisions):
    """A progress callback that asks ``sim`` to stop once ``collisions`` have happened."""
    def progress(s):
        if s.engine.counts()["collisions"] >= collisions:
            s.request_stop()
    return progress


def test_a_stopped_run_is_the_run_by_event_count_that_ends_there():
    sim = hsim.Simulation(gas())
    status = sim.run(until=60.0, progress=stop_after(sim, 100_000))
    assert status == "interrupted" and sim.status == "interrupted"
    assert sim.stopped_by == "request" and sim.summary()["status"] == "interrupted"
    k = sim.engine.budget_count()
    assert 100_000 < k and sim.time < 60.0
    ref = hsim.Simulation(gas())
    assert ref.run(until=60.0, events=k) == "max_events"
    assert state_bytes(sim) == state_bytes(ref)
    # and so is the rest of the run
    assert sim.run(until=60.0) == ref.run(until=60.0) == "completed"
    assert state_bytes(sim) == state_bytes(ref)
    assert sim.stopped_by is None


def test_a_stop_requested_before_the_run_stops_it_at_its_first_boundary():
    sim = hsim.Simulation(gas())
    sim.request_stop("test")
    assert sim.run(until=60.0) == "interrupted" and sim.stopped_by == "test"
    assert sim.engine.budget_count() < 50_000  # one chunk and one collision


def test_ctrl_c_in_the_python_api_stops_at_a_chunk_boundary():
    sim = hsim.Simulation(gas())
    sent = []

    def progress(s):
        if not sent:
            sent.append(s.time)
            os.kill(os.getpid(), signal.SIGINT)  # no KeyboardInterrupt: a clean stop

    assert sim.run(until=4000.0, progress=progress) == "interrupted"
    assert sim.stopped_by == signal.SIGINT and sim.time < 100.0
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    ref = hsim.Simulation(gas())
    ref.run(until=4000.0, events=sim.engine.budget_count())
    assert state_bytes(sim) == state_bytes(ref)


def test_an_interrupted_run_checkpoints_its_trajectory(tmp_path):
    path = tmp_path / "gas.h5"
    out = {"path": str(path), "every": 5.0, "checkpoint_every": 20.0}
    sim = hsim.Simulation(gas(output=out))
    sim.attach_output()
    assert sim.run(until=60.0, progress=stop_after(sim, 200_000)) == "interrupted"
    sim.close()
    ckpt = load_checkpoint(path)  # the last one: at the interruption, not on a frame
    assert ckpt["time"] == sim.time and sim.time % 5.0 != 0.0
    frames = read_trajectory(path)["time"]
    # the end is stored, as for any run stopped by its budget: the frames of the cadence, then
    # one at the stop
    assert frames[-1] == sim.time and np.all(frames[:-1] % 5.0 == 0.0)
    resumed = hsim.Simulation.from_checkpoint(path)
    assert state_bytes(resumed) == state_bytes(sim)
    assert resumed.run(until=60.0) == sim.run(until=60.0) == "completed"
    assert state_bytes(resumed) == state_bytes(sim)


def test_sigterm_stops_hsim_run_with_143_and_a_standalone_checkpoint(tmp_path, capsys,
                                                                   monkeypatch):
    scene = tmp_path / "gas.yaml"
    scene.write_text(yaml.safe_dump(GAS))
    monkeypatch.chdir(tmp_path)
    hsim.Simulation(gas()).run(until=1.0)  # compiled and cached: the run starts at once
    summary = tmp_path / "summary.json"
    timer = threading.Timer(1.5, os.kill, (os.getpid(), signal.SIGTERM))
    timer.start()
    try:
        code = main(["run", str(scene), "--summary-json", str(summary), "--no-progress"])
    finally:
        timer.cancel()
    assert code == 143
    out, err = capsys.readouterr()
    assert out.startswith("interrupted: t=") and len(out.splitlines()) == 1
    assert "SIGTERM" in out and "hsim run --resume gas.stop.h5" in out
    assert "Traceback" not in err
    s = json.loads(summary.read_text())
    assert s["status"] == "interrupted" and 0 < s["time"] < GAS["run"]["until"]
    # the scene has no output section: the state is in gas.stop.h5, and resumes from there
    ckpt = load_checkpoint(tmp_path / "gas.stop.h5")
    assert ckpt["time"] == s["time"] and ckpt["counters"]["collisions"] == s["collisions"]
    ref = hsim.Simulation(gas())
    ref.run(until=GAS["run"]["until"], events=s["events"])
    resumed = hsim.Simulation.from_checkpoint(tmp_path / "gas.stop.h5")
    assert state_bytes(resumed) == state_bytes(ref)


# --- the pace: the driver has control back often, and its cuts change nothing ---------------

@pytest.mark.parametrize("name", sorted(SCENES))
def test_cuts_of_the_pace_anywhere_leave_the_history_unchanged(name, monkeypatch):
    """The regression scenes, their engine's work cut at hundreds of random times each (fewer in
    those that collapse early): the same
    final states, bit for bit."""
    until = SCENES[name][1]
    rng = random.Random(name)
    cuts = []

    def update(self, frontier, wall_s):
        self.frontier = frontier
        self.span = until / 300 * rng.uniform(0.001, 1.0)

    def stop(self, t_sys, original=_Pace.stop):
        t = original(self, t_sys)
        cuts.append(t < t_sys)
        return t

    monkeypatch.setattr(_Pace, "FIRST", 1e-3)
    monkeypatch.setattr(_Pace, "update", update)
    monkeypatch.setattr(_Pace, "stop", stop)
    sim = hsim.Simulation(scene(name))
    sim.run(until=until)
    assert sum(cuts) > 10
    assert fingerprint(sim) == GOLDEN["final"][name]


def test_progress_comes_at_least_every_second_with_the_live_clock():
    """The reference engine takes seconds for one chunk of 20 events per particle: the pace
    cuts it, and the callback sees the engine's live clock move while ``sim.time`` waits for
    the next sync."""
    scene = {**GAS, "engine": "reference",
             "particles": {**GAS["particles"], "generate": {**GAS["particles"]["generate"],
                                                            "n": 1000}}}
    sim = hsim.Simulation(hsim.load_scene(scene))
    calls = []

    def progress(s):
        calls.append((time.perf_counter(), s.engine.live_time, s.time))
        if calls[-1][0] - calls[0][0] > 4.0:
            s.request_stop()

    start = time.perf_counter()
    assert sim.run(until=1000.0, progress=progress) == "interrupted"
    wall = np.array([start] + [c[0] for c in calls])
    assert np.diff(wall).max() < 1.0, np.diff(wall).max()
    live = np.array([c[1] for c in calls])
    assert np.all(np.diff(live) > 0) and live[-1] > 0
    assert all(c[2] == 0.0 for c in calls)  # no sync on the way: sim.time is still 0
    assert sim.time == pytest.approx(live[-1], rel=1e-3)


def test_hsim_run_progress_bar_shows_the_live_clock(tmp_path, capsys):
    scene = tmp_path / "gas.yaml"
    scene.write_text(yaml.safe_dump({**GAS, "run": {"until": 300.0}}))
    assert main(["run", str(scene), "--progress"]) == 0
    err = capsys.readouterr().err
    draws = [d for d in err.split("\r") if "coll/s" in d]
    assert len(draws) >= 3, err  # about 1 s of run, redrawn every 0.2 s
    times = [float(d.split("t=")[1].split("/")[0]) for d in draws]
    assert times == sorted(times) and 0 < times[0] < times[-1] <= 300.0
    assert all("/300 [" in d and "events=" in d for d in draws)
    for flag in (["--no-progress"], []):  # off, and off by default when stderr is no terminal
        assert main(["run", str(scene), "--set", "run.until=10", *flag]) == 0
        assert capsys.readouterr().err == ""


# --- acceptance: Ctrl-C three seconds into a long hsim run, then --resume ------------------

CHILD = [sys.executable, "-c", "import sys; from hsim.cli import main; sys.exit(main())"]


def test_sigint_three_seconds_into_hsim_run_then_resume_reproduces_the_run(tmp_path):
    """A run of ~13 s (25 million collisions) gets SIGINT after 3 s: exit code 130, one line,
    a readable trajectory whose last checkpoint is at the stop, a summary with status
    ``interrupted``. ``hsim run --resume`` then finishes it with the trajectory and final state
    of the uninterrupted run that stops at the same event (the stop's sync, like every
    checkpoint's, is part of the history), bit for bit."""
    out = {"every": 40.0, "checkpoint_every": 400.0}
    scene = tmp_path / "gas.yaml"
    scene.write_text(yaml.safe_dump({**GAS, "output": {"path": "gas.h5", **out}}))
    hsim.Simulation(gas()).run(until=1.0)  # compiled and cached: the child starts at once
    path, summary = tmp_path / "gas.h5", tmp_path / "stopped.json"
    child = subprocess.Popen(CHILD + ["run", str(scene), "--summary-json", str(summary),
                                      "--no-progress"], cwd=tmp_path, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.perf_counter() + 60
        while not path.exists() and child.poll() is None and time.perf_counter() < deadline:
            time.sleep(0.05)  # the first frame is written just before the run starts
        time.sleep(3.0)
        child.send_signal(signal.SIGINT)
        stdout, stderr = child.communicate(timeout=120)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == 130, (stdout, stderr)
    assert "Traceback" not in stderr
    assert len(stdout.splitlines()) == 1 and stdout.startswith("interrupted: t=")
    assert "stopped by SIGINT; continue with: hsim run --resume gas.h5" in stdout
    s = json.loads(summary.read_text())
    assert s["status"] == "interrupted" and 0 < s["time"] < GAS["run"]["until"]
    frames = read_trajectory(path)  # readable: frames on the cadence, and the stop's
    assert len(frames["time"]) >= 3 and np.all(frames["time"][:-1] % 40.0 == 0.0)
    assert frames["time"][-1] == s["time"]
    assert load_checkpoint(path)["time"] == s["time"]

    resumed = tmp_path / "resumed.json"
    assert main(["run", "--resume", str(path), "--summary-json", str(resumed),
                 "--no-progress"]) == 0
    # the uninterrupted reference: the same run, ended at the same event count and continued
    ref_path = tmp_path / "reference.h5"
    ref = hsim.Simulation(gas(output={"path": str(ref_path), **out}))
    ref.attach_output()
    assert ref.run(until=GAS["run"]["until"], events=s["events"]) == "max_events"
    assert ref.time == s["time"]
    assert ref.run(until=GAS["run"]["until"]) == "completed"
    ref.close()
    whole, after = read_trajectory(ref_path), read_trajectory(path)
    for key in ("time", "step", "position", "velocity"):
        assert np.array_equal(whole[key], after[key]), key
    a, b = load_checkpoint(path), load_checkpoint(ref_path)
    assert a["time"] == b["time"] == GAS["run"]["until"]
    for key in ("position", "velocity"):
        assert a[key].tobytes() == b[key].tobytes(), key
    assert a["counters"] == b["counters"]
    r, final = json.loads(resumed.read_text()), ref.summary()
    for key in ("status", "time", "events", "collisions", "energy_final"):
        assert r[key] == final[key], key
