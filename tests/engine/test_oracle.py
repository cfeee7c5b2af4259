"""Both engines against the independent plain-Python oracle (tests/oracle.py) on small scenes.

The engines share their prediction, boundary, resolver and collapse kernels, so their
bit-for-bit agreement (tests/test_reference.py) says nothing about those kernels. The oracle is
written apart, from the formulas of docs/theory.md §1–§2 only, and must give the same history.

Tolerance. The collision sequence (which pairs, in which order) must be identical. Times and
states agree to round-off of a different but equivalent ordering of the same formulas: hsim
keeps times relative to a moving origin, re-anchors positions at refresh events and wraps
periodic coordinates with compares, the oracle keeps absolute times, never refreshes and wraps
with ``%``. Each event so differs by a few ulp, and a hard-sphere gas amplifies a perturbation
at every collision (it is chaotic: Lyapunov exponents of order one per collision time). The
scenes are kept to a few collisions per particle (2D: 120 among 50, 3D: 150 among 40), where
the largest measured differences are 1e-12 relative in the times and 2e-11 in the velocities
(1D: 1e-14, nothing amplifies there). ``TOL = 1e-9`` leaves a margin of 50 over the worst case
and is still far below the effect of any error of a formula (a wrong sign, factor or image
shows at order one after a single collision). Twice as many collisions would not do: the
differences grow tenfold every ~60 collisions, to 1e-8 at 200 collisions of the 2D gas.
"""
import numpy as np
import pytest

import hsim
from hsim.generate import random_gas

from oracle import Oracle, contact_dt

TOL = 1e-9
ENGINES = ["fast", "reference"]
E, E_T, E_WALL = 0.8, 0.3, 0.9
N = {1: 20, 2: 50, 3: 40}
COLLISIONS = {1: 300, 2: 120, 3: 150}  # a few per particle (see the module docstring)
T_MAX = 100.0  # open clusters fly apart, 1D gases cool, well before
CASES = [(d, box, model) for d in (1, 2, 3) for box in ("open", "periodic", "walls")
         for model in ("elastic", "restitution", "rough") if not (d == 1 and model == "rough")]


def small_scene(dim, box, model, seed):
    """A small gas (φ = 0.2, masses uniform in [0.5, 2]) as an hsim scene and an Oracle.

    In an open box the gas of a periodic lattice start gets an inward flow ``−0.5 (x − centre)``
    so that it collides for a while and then flies apart.
    """
    n = N[dim]
    x, v, size = random_gas(n, 0.2, 1.0, 0.5, 1.0, dim, "walls" if box == "walls" else
                            "periodic", seed=seed)
    mass = np.random.default_rng(seed).uniform(0.5, 2.0, n)
    if box == "open":
        v = v - 0.5 * (x - size / 2)
    scene = {"dimension": dim, "box": {"kind": box},
             "particles": {"position": x.tolist(), "velocity": v.tolist(), "radius": 0.5,
                           "mass": mass.tolist()},
             "run": {"until": 1000.0}, "collapse": {"detect": False}}
    law = {}
    if model == "elastic":
        scene["collisions"] = {"model": "elastic"}
    elif model == "restitution":
        scene["collisions"] = {"model": "restitution", "e": E}
        law = {"e": E}
    else:
        q = 0.4 if dim == 3 else 0.5  # solid spheres, solid disks (the scene's default)
        scene["collisions"] = {"model": "rough", "e": E, "e_t": E_T, "inertia_factor": q}
        law = {"e": E, "e_t": E_T, "inertia_factor": q}
    if box != "open":
        scene["box"]["size"] = size.tolist()
    if box == "walls":
        scene["box"]["e"] = E_WALL
        law["e_wall"] = E_WALL
    oracle = Oracle(x.tolist(), v.tolist(), 0.5, mass.tolist(), box=box,
                    size=None if box == "open" else size.tolist(), **law)
    return scene, oracle


def spins(sim):
    """Angular velocities by id, ``(N, 3)``."""
    state = sim.state
    if "spin" in state:
        return np.asarray(state["spin"])
    return np.asarray(sim.system.spin)[np.argsort(sim.ids, kind="stable")]


@pytest.fixture(scope="module", params=CASES, ids=["-".join(map(str, c)) for c in CASES])
def history(request):
    """The oracle's history of a case, up to its budget of collisions or ``T_MAX``; a run that
    reaches the budget ends at the midpoint between that collision and the next event (so that
    round-off cannot move an event across the end)."""
    dim, box, model = request.param
    scene, oracle = small_scene(dim, box, model, seed=CASES.index(request.param) + 1)
    oracle.run(until=T_MAX, collisions=COLLISIONS[dim])
    until = T_MAX
    if oracle.collisions == COLLISIONS[dim]:
        until = 0.5 * (oracle.log[-1][2] + oracle.next_event_time())
        oracle.t = until
    return request.param, scene, oracle, until


@pytest.mark.parametrize("engine", ENGINES)
def test_engines_follow_the_oracle(history, engine):
    (dim, box, model), scene, oracle, until = history
    sim = hsim.Simulation(scene, engine=engine, log_capacity=10**4)
    assert sim.run(until=until) == "completed"
    log = sim.collision_log
    assert oracle.collisions >= 60
    assert [c[:2] for c in log] == [c[:2] for c in oracle.log]
    t_sim = np.array([c[2] for c in log])
    t_ora = np.array([c[2] for c in oracle.log])
    np.testing.assert_allclose(t_sim, t_ora, rtol=TOL, atol=0)
    d = sim.diagnostics()
    assert d["collisions"] == oracle.collisions
    assert d["wall_events"] == oracle.wall_events
    assert (oracle.wall_events > 0) == (box == "walls")
    st = sim.state
    x_ora = np.array(oracle.positions(until))
    dx = st["position"] - x_ora
    if box == "periodic":  # the same point may be wrapped to 0 by one and to L by the other
        size = np.array(scene["box"]["size"])
        dx -= size * np.round(dx / size)
    scale = max(np.abs(x_ora).max(), 1.0)
    assert np.abs(dx).max() <= TOL * scale
    v_ora = np.array(oracle.vel)
    v_scale = np.abs(v_ora).max()
    np.testing.assert_allclose(st["velocity"], v_ora, rtol=0, atol=TOL * v_scale)
    if model == "rough":
        w_ora = np.array(oracle.spin)
        assert np.abs(w_ora).max() > 0.1 * v_scale  # the collisions did spin them up
        np.testing.assert_allclose(spins(sim), w_ora, rtol=0, atol=TOL * v_scale / 0.5)  # ω ~ v/R
    if model == "elastic" and box != "walls":
        assert d["energy_dissipated"] == oracle.dissipated == 0.0
    else:
        assert oracle.dissipated > 0.0
        assert d["energy_dissipated"] == pytest.approx(oracle.dissipated, rel=TOL)
    assert d["total_energy"] == pytest.approx(oracle.kinetic_energy(), rel=TOL)


# --- checks of the oracle itself, against exact answers ----------------------------------------

def test_oracle_contact_time_is_exact_for_a_head_on_pair():
    """Gap 1 closed at speed 2: dt = 1/2; touching and approaching: 0; receding: never."""
    assert contact_dt([2.0, 0.0], [-2.0, 0.0], 1.0) == 0.5
    assert contact_dt([1.0, 0.0], [-1.0, 0.0], 1.0) == 0.0
    assert contact_dt([1.0 - 1e-15, 0.0], [1.0, 0.0], 1.0) == np.inf
    assert contact_dt([2.0, 1.0], [-1.0, 0.0], 1.0) == np.inf  # impact parameter 1 = s: grazes


def test_oracle_matches_the_exact_three_ball_history():
    """The rational three-ball history of tests/test_reference.py: e = 0.5, collisions at
    t = 1, 41/29, 83/47."""
    oracle = Oracle([[0.0], [2.0], [4.3]], [[0.9], [-0.1], [-0.8]], 0.5, 1.0, e=0.5).run()
    assert [c[:2] for c in oracle.log] == [(0, 1), (1, 2), (0, 1)]
    np.testing.assert_allclose([c[2] for c in oracle.log], [1, 41 / 29, 83 / 47], rtol=1e-15)
    np.testing.assert_allclose(np.ravel(oracle.vel), [-93 / 320, 1 / 320, 23 / 80], rtol=1e-14)


@pytest.mark.parametrize("e_t", [1.0, 0.3, -1.0])
def test_oracle_rough_collision_gives_the_restitutions_and_conserves(e_t):
    """u_n' = −e_n u_n, u_t' = e_t u_t (docs/theory.md §2); momentum and angular momentum about
    the origin are kept, and the energy lost is −(μ/2)[(1 − e_n²)u_n² + (2/7)(1 − e_t²)u_t²]."""
    x = [[0.0, 0.0, 0.0], [0.6, 0.8, 0.0]]  # touching (s = 1), n = (0.6, 0.8, 0)
    v = [[0.3, 0.1, -0.2], [-0.4, 0.2, 0.5]]
    w = [[0.5, -1.0, 2.0], [0.0, 0.7, -0.3]]
    m, R = [1.0, 3.0], [0.5, 0.5]
    oracle = Oracle(x, v, R, m, e=0.7, e_t=e_t, spin=w)
    n = np.array([0.6, 0.8, 0.0])

    def contact_velocity(o):
        vv, ww = np.array(o.vel), np.array(o.spin)
        return vv[1] - vv[0] - 0.5 * np.cross(ww[0], n) - 0.5 * np.cross(ww[1], n)

    def momenta(o):
        vv, ww = np.array(o.vel), np.array(o.spin)
        p = (np.array(m)[:, None] * vv).sum(axis=0)
        xx = np.array(o.positions())
        orbit = sum(mi * np.cross(xi, vi) for mi, xi, vi in zip(m, xx, vv))
        spin = sum(0.4 * mi * ri ** 2 * wi for mi, ri, wi in zip(m, R, ww))
        return p, orbit + spin

    u = contact_velocity(oracle)
    un = u @ n
    ut = u - un * n
    p0, l0 = momenta(oracle)
    e0 = oracle.kinetic_energy()
    oracle.run(collisions=1)
    assert oracle.log[0][2] == 0.0
    u2 = contact_velocity(oracle)
    assert u2 @ n == pytest.approx(-0.7 * un, rel=1e-14)
    np.testing.assert_allclose(u2 - (u2 @ n) * n, e_t * ut, rtol=0, atol=1e-15)
    p1, l1 = momenta(oracle)
    np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(l1, l0, rtol=0, atol=1e-15)
    mu = 0.75
    lost = 0.5 * mu * ((1 - 0.49) * un ** 2 + (2 / 7) * (1 - e_t ** 2) * (ut @ ut))
    assert oracle.dissipated == pytest.approx(lost, rel=1e-14)
    assert e0 - oracle.kinetic_energy() == pytest.approx(lost, rel=1e-13)


def test_oracle_periodic_contact_through_the_boundary_and_walls():
    """x = 0.25 and 2.75 in a periodic L = 4, receding directly but approaching through the
    edge (image distance 1.5, gap 0.5, speed 1): contact at t = 0.5. A sphere at 5 moving at 2
    in a walled box of 10 meets the wall at x = 9.5 at t = 2.25 and leaves at −e·2."""
    o = Oracle([[0.25], [2.75]], [[-0.5], [0.5]], 0.5, 1.0, box="periodic", size=[4.0]).run(
        collisions=1)
    assert o.log == [(0, 1, 0.5)]
    w = Oracle([[5.0, 5.0]], [[2.0, 0.0]], 0.5, 2.0, box="walls", size=[10.0, 10.0], e=0.7)
    assert w.next_event_time() == 2.25
    w.run(until=2.5)
    assert w.wall_events == 1 and w.vel[0] == [-1.4, 0.0]
    assert w.dissipated == pytest.approx(0.5 * 2.0 * (1 - 0.49) * 4.0, rel=1e-15)
