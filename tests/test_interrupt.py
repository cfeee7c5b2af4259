"""Stopping a run cleanly: ``Simulation.request_stop``, Ctrl-C (SIGINT) and SIGTERM.

A stop is acted on at the next chunk boundary, never inside the compiled loop; the run then ends
one collision on, synchronised there as a run by event count ends, so a run stopped after ``k``
events in all is ``run(until, events=k)`` bit for bit, and so is everything after it.
"""
import json
import os
import signal
import threading

import numpy as np
import pytest
import yaml

import hsim
from hsim.cli import main
from hsim.io import load_checkpoint, read_trajectory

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
    assert frames[-1] < sim.time and np.all(frames % 5.0 == 0.0)  # no frame added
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
