"""Reported numbers a user can trust and output that loses nothing: energies at a synchronised
point of the gravity step, momentum drift against a scale fixed at the start, compile time apart
from the run, the end state stored, frames that never change the trajectory, spins in frames."""
import h5py
import numpy as np
import pytest

import hsim
from regression_scenes import fingerprint

CLOUD = dict(dimension=3, box={"kind": "open"},
             particles={"generate": {"kind": "uniform_sphere", "n": 200, "packing_fraction": 0.05,
                                     "temperature": 0.0, "seed": 3},
                        "radius": 0.03, "mass": 0.005},
             collisions={"model": "restitution", "e": 0.5},
             collapse={"action": "tc", "tc": 1e-4},
             gravity={"G": 1.0, "method": "tree", "theta": 0.5, "dt": 0.01})
GAS_2D = dict(dimension=2, box={"kind": "periodic"},
              particles={"generate": {"kind": "random_gas", "n": 150, "packing_fraction": 0.2,
                                      "temperature": 1.0, "seed": 5},
                         "radius": 0.5},
              collisions={"model": "restitution", "e": 0.9})


def _run(scene, until, path=None, every=None, checkpoint_every=None):
    scene = dict(scene, run={"until": until})
    if path is not None:
        scene["output"] = {"path": str(path), "every": every,
                           "checkpoint_every": checkpoint_every or 100.0 * until}
    sim = hsim.Simulation(scene)
    if path is not None:
        sim.attach_output()
    sim.run(until=until)
    sim.close()
    return sim


def test_with_gravity_output_changes_nothing_and_a_killed_run_resumes_the_same_history(tmp_path):
    """Checkpoints of a run with gravity ride on its kicks, whose re-base the run takes anyway:
    with frames and checkpoints at any cadence the history, and so the energy error, are those of
    the run without output, to the bit; a run killed after a checkpoint and resumed from the
    file ends in that same state."""
    plain = _run(CLOUD, 0.3)
    want, error = fingerprint(plain), plain.summary()["energy_error"]
    for k, (every, ckpt) in enumerate(((0.05, 0.05), (0.07, 0.14), (0.05, 0.2))):
        framed = _run(CLOUD, 0.3, tmp_path / f"g{k}.h5", every=every, checkpoint_every=ckpt)
        assert fingerprint(framed) == want
        assert framed.summary()["energy_error"] == error
    path = tmp_path / "killed.h5"
    sim = hsim.Simulation(dict(CLOUD, run={"until": 0.3},
                               output={"path": str(path), "every": 0.05, "checkpoint_every": 0.1}))
    sim.attach_output()

    class Kill(Exception):
        pass

    def kill(s):
        if s.engine.live_time > 0.25:
            raise Kill

    with pytest.raises(Kill):
        sim.run(until=0.3, progress=kill)
    sim.close()
    resumed = hsim.Simulation.from_checkpoint(path)
    assert 0.19 < resumed.time < 0.21  # the checkpoint on the kick at 0.2
    resumed.run(until=0.3)
    assert fingerprint(resumed) == want


def test_writing_frames_never_changes_the_trajectory(tmp_path):
    """Final-state hashes equal without output and with two frame cadences (2D gas, and a
    gravitating cloud whose kicks no longer snap onto frames)."""
    for scene, until in ((GAS_2D, 4.0), (CLOUD, 0.3)):
        want = fingerprint(_run(scene, until))
        for k, every in enumerate((0.07, 0.5)):
            got = fingerprint(_run(scene, until, tmp_path / f"f{k}.h5", every=every))
            assert got == want


def test_the_run_stores_its_end_as_the_last_frame_and_checkpoint(tmp_path):
    """The end (t = 0.95) is neither on the frame grid (0.2) nor a checkpoint time (0.4): both
    are written there anyway, and a continued run keeps the grid."""
    path = tmp_path / "end.h5"
    sim = _run(GAS_2D, 0.95, path, every=0.2, checkpoint_every=0.4)
    with h5py.File(path) as f:
        times = f["particles/trajectory/position/time"][:]
    assert times[-1] == 0.95 and list(times[:-1]) == pytest.approx([0, 0.2, 0.4, 0.6, 0.8])
    from hsim.io.checkpoint import load_checkpoint
    assert load_checkpoint(path)["time"] == 0.95
    resumed = hsim.Simulation.from_checkpoint(path)
    resumed.attach_output(path, resume=True)
    resumed.run(until=1.25)
    resumed.close()
    with h5py.File(path) as f:
        times = f["particles/trajectory/position/time"][:]
        steps = f["particles/trajectory/position/step"][:]
    assert list(times[-4:]) == pytest.approx([0.95, 1.0, 1.2, 1.25]) and times[-1] == 1.25
    assert load_checkpoint(path)["time"] == 1.25
    assert np.all(np.diff(steps) == 1)


def test_momentum_drift_is_measured_against_the_start_and_refused_between_walls(tmp_path):
    """A cold cloud (Σ m|v| = 0 at the start) gets the scale √(2 M (K + |W|)), kept in its
    checkpoints; a box with walls does not conserve momentum and says so."""
    sim = hsim.Simulation(dict(CLOUD, run={"until": 0.2}))
    scale = sim.engine.momentum_scale
    w = abs(sim.diagnostics()["potential_energy"])
    assert scale == pytest.approx(np.sqrt(2 * 200 * 0.005 * w), rel=1e-12)
    sim.run(until=0.2)
    s = sim.summary()
    assert s["momentum_conserved"] and 0 <= s["momentum_drift"] < 1e-5  # tree forces
    assert sim.checkpoint()["accumulators"]["momentum_reference"] == scale
    sim.save_checkpoint(tmp_path / "c.h5")
    assert hsim.Simulation.from_checkpoint(tmp_path / "c.h5").engine.momentum_scale == scale
    walls = dict(GAS_2D, box={"kind": "walls"})
    sim = hsim.Simulation(dict(walls, run={"until": 1.0}))
    sim.run(until=1.0)
    s = sim.summary()
    assert s["momentum_drift"] is None and s["momentum_conserved"] is False


def test_compile_time_is_reported_apart_from_the_run():
    """``sim.compile()`` warms the kernels up in a copy (the simulation is left as it was); the
    summary has ``compile_s`` and the rate counts the run alone."""
    sim = hsim.Simulation(dict(GAS_2D, run={"until": 2.0}))
    before = fingerprint(sim)
    seconds = sim.compile()
    assert seconds >= 0.0 and sim.compile_s == seconds
    assert fingerprint(sim) == before and sim.counts()["collisions"] == 0
    sim.run(until=2.0)
    s = sim.summary()
    assert s["compile_s"] == pytest.approx(sim.compile_s)
    assert s["collisions_per_s"] == pytest.approx(s["collisions"] / (s["cpu_s"] - s["compile_s"]))


def test_rough_spheres_write_spin_and_rotational_temperature(tmp_path):
    """Per-frame ``spin`` (H5MD ``particles/trajectory/spin/{step,time,value}``) and ``T_rot``
    (``observables/T_rot/...``) of rough spheres; ``sim.state`` has the spins too."""
    rough = dict(GAS_2D, collisions={"model": "rough", "e": 0.9, "e_t": 0.3})
    path = tmp_path / "rough.h5"
    sim = _run(rough, 1.0, path, every=0.5)
    spin = sim.state["spin"]
    assert spin.shape == (150, 3) and np.any(spin[:, 2]) and not np.any(spin[:, :2])
    q = sim.engine.resolver.inertia_factor
    t_rot = float(np.sum(q * sim.state["mass"] * sim.state["radius"] ** 2 * spin[:, 2] ** 2)) / 150
    with h5py.File(path) as f:
        g = f["particles/trajectory/spin"]
        assert set(g) >= {"step", "time", "value"} and g["value"].shape[1:] == (150, 3)
        np.testing.assert_array_equal(g["value"][-1], spin)
        o = f["observables/T_rot"]
        assert set(o) >= {"step", "time", "value"}
        assert o["value"][-1] == pytest.approx(t_rot, rel=1e-12)


def test_an_initial_spin_from_the_scene_seeds_rough_spheres():
    """Two rough spheres, one spinning (``particles.spin``), collide head on a little off
    centre: the spin is in the state from the start, and total angular momentum (orbital +
    ``Σ q m R² ω``) is conserved through the collision, as the resolver's impulse keeps it."""
    scene = {"dimension": 3, "box": {"kind": "open"},
             "particles": {"position": [[0.0, 0.0, 0.0], [3.0, 0.4, 0.0]],
                           "velocity": [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]],
                           "spin": [[0.0, 0.0, 2.0], [0.5, 0.0, -1.0]], "radius": 0.5},
             "collisions": {"model": "rough", "e": 0.9, "e_t": 0.4},
             "run": {"until": 3.0}}
    sim = hsim.Simulation(scene)
    np.testing.assert_array_equal(sim.state["spin"], [[0, 0, 2.0], [0.5, 0, -1.0]])
    l0 = sim.diagnostics()["angular_momentum"]
    e0 = sim.diagnostics()["total_energy"]
    sim.run(until=3.0)
    d = sim.diagnostics()
    assert d["collisions"] == 1
    np.testing.assert_allclose(d["angular_momentum"], l0, rtol=0, atol=1e-14)
    assert not np.array_equal(sim.state["spin"], [[0, 0, 2.0], [0.5, 0, -1.0]])
    assert d["total_energy"] + d["energy_dissipated"] == pytest.approx(e0, rel=1e-14)
