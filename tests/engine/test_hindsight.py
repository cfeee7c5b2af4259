"""Hindsight detection (hsim.engine.hindsight): collisions found as overlaps after each drift,
pushed apart along the line of centres; the step rules; what it misses that foresight finds."""
import math

import numpy as np
import pytest

import hsim
from hsim.engine.hindsight import (HindsightEngine, aarseth_step, derivatives,
                                   overlapping_pairs)
from hsim.engine.protocol import HOLD
from hsim.errors import SceneError


def pair_scene(x2, v, dt, *, e=0.5, masses=(1.0, 2.0), detection=True, missed=True):
    """Two spheres of radius 1/2 on the x axis, at 0 and ``x2``, moving at ``±v``."""
    sc = {"dimension": 3,
          "particles": {"position": [[0.0, 0.0, 0.0], [x2, 0.0, 0.0]],
                        "velocity": [[v, 0.0, 0.0], [-v, 0.0, 0.0]], "radius": 0.5,
                        "mass": list(masses)},
          "collisions": {"model": "restitution", "e": e}, "run": {"until": 1.0}}
    if detection:
        sc["detection"] = {"method": "hindsight", "dt": dt, "count_missed": missed}
    return sc


def cluster_scene(n=3000, dt=0.1, seed=4, e=0.7):
    """A dense clump of unequal spheres in an open box with random velocities, none
    overlapping at the start (overlaps form in the first drift)."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-3.0, 3.0, (n, 3))
    rad = rng.uniform(0.3, 0.5, n)
    keep = [0]
    for i in range(1, n):
        if np.all(np.linalg.norm(pos[keep] - pos[i], axis=1) > rad[keep] + rad[i]):
            keep.append(i)
    m = len(keep)
    return {"dimension": 3,
            "particles": {"position": pos[keep].tolist(),
                          "velocity": rng.normal(0, 3, (m, 3)).tolist(),
                          "radius": rad[keep].tolist(), "mass": rng.uniform(0.5, 2.0, m).tolist()},
            "collisions": {"model": "restitution", "e": e}, "run": {"until": 1.0},
            "detection": {"method": "hindsight", "dt": dt}}


def brute_pairs(pos, rad, tol=1e-12):
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    s = (rad[:, None] + rad[None]) * (1 - tol)
    i, j = np.nonzero(np.triu(d < s, 1))
    return set(zip(i.tolist(), j.tolist()))


def test_engine_is_chosen_by_the_detection_key():
    assert isinstance(hsim.Simulation(pair_scene(3.0, 1.0, 0.01)).engine, HindsightEngine)
    assert not isinstance(hsim.Simulation(pair_scene(3.0, 1.0, 0.01, detection=False)).engine,
                          HindsightEngine)


def test_head_on_pair_bounces_with_the_restitution_impulse():
    """m = 1 at v = 1 against m = 2 at v = −1, e = 1/2: J = (1 + e) μ u_n with μ = 2/3,
    u_n = −2, so v₁' = 1 − 2 = −1, v₂' = −1 + 1 = 0, and (μ/2)(1 − e²) u_n² = 1 is
    dissipated."""
    sim = hsim.Simulation(pair_scene(3.0, 1.0, 0.001))
    sim.run(until=2.0)
    s = sim.summary()
    v = sim.state["velocity"]
    assert s["collisions"] == 1 and s["missed"] == 0
    np.testing.assert_allclose(v[:, 0], [-1.0, 0.0], rtol=0, atol=1e-12)
    assert s["energy_dissipated"] == pytest.approx(1.0, rel=1e-12)
    assert s["energy_error"] == pytest.approx(0.0, abs=1e-12)
    assert s["overlaps_found"] >= 1 and s["overlaps_left"] == 0
    gap = np.linalg.norm(np.diff(sim.state["position"], axis=0))
    assert gap >= 1.0 - 1e-12  # pushed apart to contact, then separating


def test_fast_pair_tunnels_through_a_large_step_but_not_foresight():
    """Gap 1/2, approach speed 30, step 0.1: in one drift the pair crosses 3 > 2σ + gap, so it
    never overlaps at a step's end. Hindsight misses the collision (and its audit says so);
    foresight, on the same scene, finds it; a small step finds it too."""
    big = hsim.Simulation(pair_scene(1.5, 15.0, 0.1))
    big.run(until=0.1)
    s = big.summary()
    assert s["collisions"] == 0 and s["overlaps_found"] == 0 and s["missed"] == 1
    assert big.state["position"][0, 0] > big.state["position"][1, 0]  # passed through
    fore = hsim.Simulation(pair_scene(1.5, 15.0, 0.1, detection=False))
    fore.run(until=0.1)
    assert fore.summary()["collisions"] == 1
    small = hsim.Simulation(pair_scene(1.5, 15.0, 0.001))
    small.run(until=0.1)
    assert small.summary()["collisions"] == 1 and small.summary()["missed"] == 0


def test_momentum_and_centre_of_mass_through_collisions_and_pushes():
    """One step of a clump with many overlaps: the impulses keep the momentum and the pushes
    the centre of mass (x_cm(h) = x_cm(0) + P h/M), to round-off."""
    sc = cluster_scene()
    sim = hsim.Simulation(sc)
    m = np.array(sc["particles"]["mass"])
    x0, v0 = np.array(sc["particles"]["position"]), np.array(sc["particles"]["velocity"])
    p0 = m @ v0
    h = 0.1
    sim.run(until=h)
    s = sim.summary()
    assert s["collisions"] > 10 and s["overlaps_found"] > s["collisions"] / 2
    st = sim.state
    scale = float(m @ np.linalg.norm(v0, axis=1))
    assert np.max(np.abs(m @ st["velocity"] - p0)) < 1e-14 * scale
    x_cm = m @ st["position"] / m.sum()
    np.testing.assert_allclose(x_cm, m @ x0 / m.sum() + p0 * h / m.sum(), rtol=0, atol=1e-13)


def test_overlaps_found_and_left_are_the_brute_force_counts():
    """``overlaps_found`` is the number of pairs overlapping after the drift; ``overlaps_left``
    the number still overlapping after the push (one pass: chains leave some)."""
    sc = cluster_scene(dt=0.1)
    x0, v0 = np.array(sc["particles"]["position"]), np.array(sc["particles"]["velocity"])
    rad = np.array(sc["particles"]["radius"])
    sim = hsim.Simulation(sc)
    sim.run(until=0.1)
    s = sim.summary()
    assert s["overlaps_found"] == len(brute_pairs(x0 + 0.1 * v0, rad))
    assert s["overlaps_left"] == len(brute_pairs(np.array(sim.state["position"]), rad))
    assert s["overlaps_left"] < s["overlaps_found"]


def test_pair_finder_matches_brute_force_in_a_small_periodic_box():
    """A periodic box of two cells per axis (each cell visited twice): no pair lost or
    repeated, minimum image."""
    rng = np.random.default_rng(1)
    L = np.array([4.0, 4.0, 4.0])
    pos = rng.uniform(0, 4.0, (60, 3))
    rad = np.full(60, 0.5)
    pairs = overlapping_pairs(pos, rad, L, True, 1e-12)
    d = pos[:, None] - pos[None]
    d -= L * np.round(d / L)
    r = np.linalg.norm(d, axis=2)
    i, j = np.nonzero(np.triu(r < 1.0 - 1e-12, 1))
    assert [tuple(p) for p in pairs.tolist()] == sorted(zip(i.tolist(), j.tolist()))


def test_derivatives_of_a_cubic_are_exact():
    """The cubic through four unequally spaced samples of a(t) = c0 + c1 t + c2 t² + c3 t³ is
    a(t) itself: ȧ, ä, a⃛ at the newest time are the analytic ones."""
    c = np.array([[1.0, -2.0], [0.5, 3.0], [-1.5, 0.25], [2.0, -0.75]])  # c_k per component
    ts = np.array([0.0, 0.3, 0.45, 1.0])
    acc = np.stack([c[0] + c[1] * t + c[2] * t ** 2 + c[3] * t ** 3 for t in ts])[:, None, :]
    j, s, k = derivatives(ts, acc)
    t = ts[-1]
    np.testing.assert_allclose(j[0], c[1] + 2 * c[2] * t + 3 * c[3] * t ** 2, rtol=1e-12)
    np.testing.assert_allclose(s[0], 2 * c[2] + 6 * c[3] * t, rtol=1e-12)
    np.testing.assert_allclose(k[0], 6 * c[3], rtol=1e-12)


def test_aarseth_step_formula():
    """Δt = √(η (|a||ä| + |ȧ|²)/(|ȧ||a⃛| + |ä|²)), the least over particles."""
    a = np.array([[3.0, 4.0], [1.0, 0.0]])
    j = np.array([[0.0, 2.0], [10.0, 0.0]])
    s = np.array([[1.0, 0.0], [0.0, 10.0]])
    k = np.array([[0.0, 3.0], [0.0, 100.0]])
    want = [math.sqrt(0.01 * (5 * 1 + 4) / (2 * 3 + 1)),
            math.sqrt(0.01 * (10 + 100) / (1000 + 100))]
    assert aarseth_step(a, j, s, k, 0.01) == pytest.approx(min(want), rel=1e-14)


def binary(detection, dt=0.01):
    """Two equal gravitating spheres on a circular orbit (G = 1, separation 4, period 8π√2)."""
    v = 0.5 * math.sqrt(0.5)  # v²/r = G m/d² at r = 2 from the centre, d = 4
    sc = {"dimension": 3,
          "particles": {"position": [[-2.0, 0, 0], [2.0, 0, 0]],
                        "velocity": [[0, -v, 0], [0, v, 0]], "radius": 0.5, "mass": 1.0},
          "collisions": {"model": "elastic"}, "run": {"until": 10.0},
          "gravity": {"G": 1.0, "method": "direct", "dt": dt}}
    if detection is not None:
        sc["detection"] = detection
    return sc


def test_same_kick_as_foresight_without_collisions():
    """With no contact the two methods are the same kick–drift–kick leapfrog of the same
    terms: equal trajectories to round-off, and an energy error of O(dt²) (1e-6 here)."""
    a, b = hsim.Simulation(binary("hindsight")), hsim.Simulation(binary(None))
    a.run(until=5.0)
    b.run(until=5.0)
    np.testing.assert_allclose(a.state["position"], b.state["position"], rtol=0, atol=1e-11)
    np.testing.assert_allclose(a.state["velocity"], b.state["velocity"], rtol=0, atol=1e-11)
    assert abs(a.summary()["energy_error"]) < 1e-6
    assert a.summary()["collisions"] == 0


def test_aarseth_step_on_a_binary_and_resume_bit_for_bit(tmp_path):
    """A circular binary at Ω: |ȧ| = Ω|a|, |ä| = Ω²|a|, |a⃛| = Ω³|a|, so Aarseth's step is
    √η/Ω (0.566 at η = 0.01, under the cap dt = 2). The cubic through the last four kicks'
    accelerations gives the derivatives with relative errors O(Ω Δt) (the third derivative's
    about (3/2) Ω Δt = 0.15), hence the 20 % bound. A run checkpointed at t = 8 and
    resumed ends in the bits of the run that went on from there (t = 8 falls inside a step:
    the sync there is part of the history, as in the event engine)."""
    sc = binary({"method": "hindsight", "aarseth": 0.01}, dt=2.0)
    whole = hsim.Simulation(sc)
    whole.run(until=8.0)
    whole.run(until=16.0)
    omega = 2 * math.pi / (8 * math.pi * math.sqrt(2))
    assert whole.gravity.step == pytest.approx(math.sqrt(0.01) / omega, rel=0.2)
    assert whole.gravity.min_step < 1.0  # the cap of the three starting steps is left
    half = hsim.Simulation(sc)
    half.run(until=8.0)
    half.save_checkpoint(tmp_path / "half.ckpt")
    rest = hsim.Simulation.from_checkpoint(tmp_path / "half.ckpt")
    rest.run(until=16.0)
    assert np.array_equal(rest.state["position"], whole.state["position"])
    assert np.array_equal(rest.state["velocity"], whole.state["velocity"])


@pytest.mark.parametrize("change, key", [
    ({"collisions": {"model": "rough", "e": 0.5, "beta": 0.0}}, "collisions.model"),
    ({"box": {"kind": "walls", "size": [10, 10, 10]}}, "box.kind"),
    ({"detection": {"method": "hindsight"}}, "detection.dt"),
    ({"detection": {"method": "hindsight", "dt": 0.1, "aarseth": 0.01}}, "detection.aarseth"),
    ({"detection": {"method": "foresight", "dt": 0.1}}, "detection.dt"),
    ({"detection": "hinsight"}, "detection"),
    ({"detection": {"method": "hindsight", "dt": -1.0}}, "detection.dt"),
    ({"engine": "reference"}, "engine"),
])
def test_bad_input_is_refused_by_key(change, key):
    sc = pair_scene(3.0, 1.0, 0.01)
    sc.update(change)
    if key == "box.kind":
        sc["particles"]["position"] = [[2.0, 2, 2], [5.0, 2, 2]]
    with pytest.raises(SceneError) as err:
        hsim.Simulation(sc)
    assert str(err.value).startswith(key + ":")


def test_dt_beside_gravity_is_refused():
    sc = binary({"method": "hindsight", "dt": 0.1})
    with pytest.raises(SceneError, match=r"^detection\.dt:"):
        hsim.Simulation(sc)


def test_head_on_merger_goes_through_the_outcome_step(monkeypatch):
    """``merge: always``: the overlapping approaching pair becomes one sphere through
    :func:`hsim.outcome.apply`, with m = 3, v = (1·1 − 2·1)/3 = −1/3, R = (2 R³)^(1/3), and
    the kinetic energy lost (3/2 − 1/6 = 4/3) dissipated; the state keeps id 0 only."""
    import hsim.outcome as outcome
    applied = []
    real = outcome.apply
    monkeypatch.setattr(outcome, "apply", lambda e, o: (applied.append(o), real(e, o)))
    sc = pair_scene(3.0, 1.0, 0.001)
    sc["collisions"] = {"model": "merge", "merge": "always"}
    sim = hsim.Simulation(sc)
    sim.run(until=2.0)
    s, st = sim.summary(), sim.state
    assert len(applied) == 1 and isinstance(applied[0], outcome.Merger)
    assert s["merges"] == 1 and st["id"].tolist() == [0]
    assert st["mass"][0] == 3.0 and st["radius"][0] == pytest.approx(0.25 ** (1 / 3), rel=1e-15)
    np.testing.assert_allclose(st["velocity"][0], [-1 / 3, 0, 0], rtol=0, atol=1e-15)
    assert s["energy_dissipated"] == pytest.approx(4 / 3, rel=1e-14)
    assert s["energy_error"] == pytest.approx(0.0, abs=1e-14)


def test_mergers_in_a_clump_keep_mass_momentum_and_resume(tmp_path):
    """A clump merging (``merge: always``) over several steps keeps the total mass and the
    momentum to round-off; frames and checkpoints keep one row per original id (−1 once merged
    away), and a run resumed from its last checkpoint ends as the one that went on."""
    sc = cluster_scene(dt=0.05)
    sc["collisions"] = {"model": "merge", "merge": "always"}
    m0 = np.array(sc["particles"]["mass"])
    p0 = m0 @ np.array(sc["particles"]["velocity"])
    sim = hsim.Simulation(sc)
    sim.run(until=0.2)
    sim.save_checkpoint(tmp_path / "c.ckpt")
    sim.run(until=0.4)
    s, st = sim.summary(), sim.state
    assert s["merges"] > 10 and len(st["id"]) == len(m0) - s["merges"]
    assert st["mass"].sum() == pytest.approx(m0.sum(), rel=1e-14)
    assert np.max(np.abs(st["mass"] @ st["velocity"] - p0)) < 1e-13 * float(m0 @ np.abs(
        np.array(sc["particles"]["velocity"])).sum(axis=1))
    rest = hsim.Simulation.from_checkpoint(tmp_path / "c.ckpt")
    rest.run(until=0.4)
    assert np.array_equal(rest.state["id"], st["id"])
    assert np.array_equal(rest.state["position"], st["position"])


def test_periodic_gas_keeps_momentum_and_positions_in_the_box():
    """An elastic gas in a periodic box: collisions across the edges (minimum image) keep the
    momentum to round-off and the energy exactly up to the impulses' round-off (elastic: no
    loss), and every position stays in ``[0, L)``."""
    sc = {"dimension": 2, "box": {"kind": "periodic"},
          "particles": {"generate": {"n": 200, "packing_fraction": 0.3, "temperature": 1.0,
                                     "seed": 2}, "radius": 0.5, "mass": 1.0},
          "collisions": {"model": "elastic"}, "run": {"until": 2.0},
          "detection": {"method": "hindsight", "dt": 0.01}}
    sim = hsim.Simulation(sc)
    p0 = sim.state["mass"] @ sim.state["velocity"]
    sim.run(until=2.0)
    s, st = sim.summary(), sim.state
    L = np.array(sim.scene.box.size)
    assert s["collisions"] > 200
    assert np.max(np.abs(st["mass"] @ st["velocity"] - p0)) < 1e-12
    assert abs(s["energy_error"]) < 1e-12 and s["energy_dissipated"] == 0.0
    assert np.all((st["position"] >= 0) & (st["position"] < L))


def test_a_merger_in_a_field_books_the_fields_potential(monkeypatch):
    """A pair merging (``merge: always``) at distance ~5 from a central mass (GM = 10, no
    self-gravity): the merged sphere sits at the members' centre of mass, where the field's
    ``Σ m Φ`` differs from the members' (second order in their separation), and that change
    goes to ``energy_merged`` (``−ΔW_f``), taken from the rows just before and after."""
    import hsim.outcome as outcome
    booked = []
    real = outcome.apply

    def recording(engine, o):
        engine.sync(o.time, HOLD)
        f = [t for t in engine.kick.terms if hasattr(t, "potential")]
        w0 = sum(t.potential(engine.pos, engine.mass, o.time) for t in f)
        m0 = engine.accum["energy_merged"]
        real(engine, o)
        w1 = sum(t.potential(engine.pos, engine.mass, o.time) for t in f)
        booked.append((w1 - w0, engine.accum["energy_merged"] - m0))

    monkeypatch.setattr(outcome, "apply", recording)
    sc = pair_scene(3.0, 1.0, 0.001)
    sc["particles"]["position"] = [[0.0, 5.0, 0.0], [3.0, 5.0, 0.0]]
    sc["fields"] = [{"kind": "central_mass", "GM": 10.0}]  # its step rule sets the drifts
    del sc["detection"]["dt"]
    sc["collisions"] = {"model": "merge", "merge": "always"}
    sim = hsim.Simulation(sc)
    sim.run(until=2.0)
    assert len(booked) == 1
    dw, dm = booked[0]
    assert abs(dw) > 1e-4  # the members were ~1 apart at r ~ 5: ΔΦ is not round-off
    assert dm == pytest.approx(-dw, rel=1e-12)
