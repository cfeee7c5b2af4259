"""Stopping a body run anywhere changes nothing (hsim.aggregates.bodies): a run stopped at a
time between its kicks (or between its contacts, without kicks), checkpointed and resumed, or
just run on, is the uninterrupted run bit for bit, with self-gravity, with a field and with
neither; and frames written between events leave the trajectory as it is."""
import numpy as np
import pytest

import hsim
from hsim.io.h5md import read_observable, read_trajectory
from written_runs import checkpoints, whole_and_resumed

T_END = 0.8
DT = 0.011  # not a power of two: kicks never fall on the stop times or the frame grid
STOPS = (0.4071, 0.5333)  # stops between contacts and between kicks


def cloud(kick):
    """27 unit-mass spheres of radius 0.3 on a jittered cubic lattice of spacing 1 falling
    together and sticking into aggregates: ``kick`` is ``"gravity"`` (direct self-gravity,
    ``G = 1``, step :data:`DT`), ``"field"`` (the cloud on a circular orbit at radius 20 about a
    central mass ``GM = 2000``, steps of ``η`` of the local dynamical time, varying), ``"both"``
    or ``None``; without self-gravity the spheres start on an inward flow ``v = −0.7 x``.
    Their contacts fall between ``t = 0.25`` and ``0.7``."""
    rng = np.random.default_rng(11)
    grid = np.array([[i, j, k] for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)],
                    dtype=float)
    pos = grid + rng.uniform(-0.1, 0.1, size=grid.shape)
    vel = 0.2 * rng.normal(size=grid.shape)
    if kick in ("field", None):
        vel -= 0.7 * pos
    if kick in ("field", "both"):
        pos[:, 0] += 20.0
        vel[:, 1] += np.sqrt(2000.0 / 20.0)
    sc = {"dimension": 3, "particles": [{"position": pos.tolist(), "velocity": vel.tolist(),
                                         "radius": 0.3, "mass": 1.0}],
          "collisions": {"model": "stick"}, "run": {"until": T_END}}
    if kick in ("gravity", "both"):
        sc["gravity"] = {"G": 1.0, "method": "direct", "dt": DT}
    if kick in ("field", "both"):
        sc["fields"] = [{"kind": "central_mass", "GM": 2000.0, "eta": 0.003}]
    return sc


def same(a, b):
    """The two simulations hold the same bodies and spheres, bit for bit."""
    for k in ("position", "velocity", "body"):
        np.testing.assert_array_equal(a.state[k], b.state[k], err_msg=k)
    ba, bb = a.engine.bodies, b.engine.bodies
    for k in ("id", "position", "velocity", "quaternion", "angular_momentum"):
        np.testing.assert_array_equal(ba[k], bb[k], err_msg=k)
    assert a.engine.counts() == b.engine.counts()
    da, db = a.diagnostics(), b.diagnostics()
    for k in ("kinetic_energy", "energy_dissipated", "energy_error", "merges"):
        assert da[k] == db[k], k


def between_kicks(sim, t):
    """Whether ``t`` lies inside the open kick step of ``sim``, not at either end."""
    g = sim.engine.kick
    t0 = g.next_kick - g.step
    return g.open and t0 + 1e-6 * g.step < t < g.next_kick - 1e-6 * g.step


@pytest.mark.parametrize("kick", ["gravity", "field", "both", None])
def test_a_run_stopped_between_kicks_and_resumed_from_its_file_is_the_whole_run(kick, tmp_path):
    """The whole run to ``T_END`` beside the run stopped at ``t_mid`` (off the frame grid and,
    with a kick, inside a step), resumed from the checkpoint at its end: the same bodies, and
    the same frames at every time both files hold."""
    sc = dict(cloud(kick), output={"every": 0.1, "checkpoint_every": 0.2})
    for k, t_mid in enumerate(STOPS):
        path = tmp_path / str(k)
        path.mkdir()
        whole, part, resumed = whole_and_resumed(sc, t_mid, T_END, path)
        assert part.time == t_mid
        assert t_mid in [row["time"] for row in checkpoints(path / "part.h5")]
        if kick is not None:
            assert between_kicks(part, t_mid)
        assert 0 < part.engine.counts()["collisions"] < whole.engine.counts()["collisions"]
        same(whole, resumed)
        w, r = read_trajectory(path / "whole.h5"), read_trajectory(path / "part.h5")
        on_both = np.isin(r["time"], w["time"])
        assert on_both.sum() == len(w["time"]) and np.sum(~on_both) == 1  # r's frame at t_mid
        for key in ("time", "position", "velocity", "body", "orientation", "spin"):
            np.testing.assert_array_equal(r[key][on_both], w[key], err_msg=key)


@pytest.mark.parametrize("kick", ["gravity", "both"])
def test_a_run_run_on_after_a_stop_between_kicks_is_the_whole_run(kick):
    sc = cloud(kick)
    whole = hsim.Simulation(sc)
    whole.run(until=T_END)
    part = hsim.Simulation(sc)
    for t in STOPS + (T_END,):
        part.run(until=t)
    same(whole, part)


def test_what_a_stop_reports_is_the_frame_of_the_uninterrupted_run_there(tmp_path):
    """The bodies stay at their last events at a stop; what is reported there (the state, and a
    frame: velocities at the synchronised point of the step, spins, orientations, energies) is
    computed at the stop time, as the whole run's frame at that time is."""
    sc = cloud("gravity")
    whole = hsim.Simulation(dict(sc, output={"every": STOPS[0], "checkpoint_every": 10.0,
                                             "path": str(tmp_path / "w.h5")}), observe_every=1.0)
    whole.attach_output()
    whole.run(until=T_END)
    whole.close()
    part = hsim.Simulation(sc, observe_every=1.0)
    part.run(until=STOPS[0])
    assert between_kicks(part, STOPS[0])
    frames = read_trajectory(tmp_path / "w.h5")
    assert frames["time"][1] == STOPS[0]
    pos, vel, _, per_frame = part.engine.frame_data()
    np.testing.assert_array_equal(part.state["position"], frames["position"][1])
    np.testing.assert_array_equal(pos, frames["position"][1])
    np.testing.assert_array_equal(vel, frames["velocity"][1])
    for key in ("body", "body_position", "orientation", "spin"):
        np.testing.assert_array_equal(per_frame[key], frames[key][1], err_msg=key)
    _, t, w = read_observable(tmp_path / "w.h5", "potential_energy")
    assert t[1] == STOPS[0] and w[1] == part.diagnostics()["potential_energy"]


@pytest.mark.parametrize("kick", ["gravity", None])
def test_a_run_stopped_by_its_event_count_resumes_as_the_whole_run(kick, tmp_path):
    """``run(until, events=k)`` stops at its k-th contact, where the other bodies are not:
    resumed from a checkpoint there, the run is the one that never stopped."""
    sc = cloud(kick)
    whole = hsim.Simulation(sc)
    whole.run(until=T_END)
    n = whole.engine.counts()["collisions"]
    part = hsim.Simulation(sc)
    assert part.run(until=T_END, events=n // 2) == "max_events"
    part.save_checkpoint(tmp_path / "part.ckpt")
    resumed = hsim.Simulation.from_checkpoint(tmp_path / "part.ckpt")
    assert resumed.time == part.time < T_END
    resumed.run(until=T_END)
    same(whole, resumed)


@pytest.mark.parametrize("kick", ["gravity", None])
def test_frames_between_events_leave_the_trajectory_as_it_is(kick, tmp_path):
    """Frames at a cadence that matches no kick, observation or contact (checkpoints only at
    the start and the end, which sync nobody): the run ends in the bits of one without
    output."""
    sc = dict(cloud(kick), output={"every": 0.0377, "checkpoint_every": 10.0,
                                   "path": str(tmp_path / "f.h5")})
    framed = hsim.Simulation(sc, observe_every=0.25)
    framed.attach_output()
    framed.run(until=T_END)
    framed.close()
    assert len(read_trajectory(tmp_path / "f.h5")["time"]) == 23  # t = 0, 21 frames, T_END
    bare = hsim.Simulation(cloud(kick), observe_every=0.25)
    bare.run(until=T_END)
    same(framed, bare)
