"""Physics of whole runs, checked against exact answers, in both engines.

- The three-ball 1D scene against an exact rational event-driven calculation (docs/theory.md §3).
- The fast engine against the reference engine, bit for bit, over 18 small random systems.
- Conservation: elastic energy over 10^5 collisions, linear and angular momentum, energy balance.
- Walls: the analytic wall-contact time, ``v_n → −e v_n`` and the energy lost.
- The invalid-state rules of docs/theory.md §1 inside an engine.
"""
import itertools
import math
from fractions import Fraction

import numpy as np
import pytest

import hsim
from three_balls import THREE_V, THREE_X, exact_1d

ENGINES = ["fast", "reference"]
def three_ball(engine, e, until=100.0, capacity=10**4):
    sim = hsim.Simulation.from_yaml(
        "configs/three_ball_collapse.yaml", [f"collisions.e={e!r}", f"run.until={until!r}"],
        engine=engine, log_capacity=capacity)
    return sim


@pytest.fixture(autouse=True)
def _repo_root(monkeypatch, configs):
    monkeypatch.chdir(configs.parent)


@pytest.mark.parametrize("engine", ENGINES)
def test_three_ball_config_matches_the_exact_history(engine):
    """configs/three_ball_collapse.yaml (e = 0.5): exactly three collisions, (01) (12) (01)."""
    sim = hsim.Simulation.from_yaml("configs/three_ball_collapse.yaml", engine=engine,
                                    log_capacity=100)
    assert sim.scene.collisions.e == 0.5
    assert sim.run(until=100.0) == "completed"
    log, x, v = exact_1d(THREE_X, THREE_V, 0.5, until=100)
    assert [c[:2] for c in log] == [(0, 1), (1, 2), (0, 1)]
    # for the decimal inputs 0.9, -0.1, -0.8, 4.3: t = 1, 41/29, 83/47 and final velocities
    # -93/320, 1/320, 23/80 (the floats the engine sees differ from them by round-off only)
    decimal, _, v_decimal = exact_1d([0, 2, Fraction("4.3")],
                                     [Fraction(a) for a in ("0.9", "-0.1", "-0.8")],
                                     Fraction(1, 2), until=100)
    assert [c[2] for c in decimal] == [1, Fraction(41, 29), Fraction(83, 47)]
    assert v_decimal == [Fraction(-93, 320), Fraction(1, 320), Fraction(23, 80)]
    for (_, _, t), (_, _, nice) in zip(log, decimal):
        assert float(t) == pytest.approx(float(nice), rel=1e-15)
    assert [c[:2] for c in sim.collision_log] == [c[:2] for c in log]
    for (_, _, t), (_, _, exact) in zip(sim.collision_log, log):
        assert t == pytest.approx(float(exact), rel=1e-14)
    d = sim.diagnostics()
    assert d["collisions"] == 3 and d["time"] == 100.0
    np.testing.assert_allclose(sim.state["velocity"].ravel(), [float(a) for a in v], rtol=1e-14)
    np.testing.assert_allclose(sim.state["position"].ravel(), [float(a) for a in x], rtol=1e-13)
    # after the last collision the velocities are ordered: nobody can ever meet again
    assert np.all(np.diff(sim.state["velocity"].ravel()) >= 0.0)
    lost = sum(Fraction(a) ** 2 for a in THREE_V) / 2 - sum(a * a for a in v) / 2
    assert d["energy_dissipated"] == pytest.approx(float(lost), rel=1e-14)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("e, count, rel", [(0.5, 3, 1e-14), (0.2, 4, 1e-13), (0.1, 6, 1e-12),
                                           (0.08, 11, 1e-9)])
def test_three_ball_collision_count_is_finite_and_exact_above_e_c(engine, e, count, rel):
    """e > e_c = 7 − 4√3: finitely many collisions, alternating (01)(12)(01)…, as computed exactly.

    Near e_c the intervals shrink geometrically, so absolute times carry the round-off of ever
    smaller differences (1e-11 relative at e = 0.08); the count and order stay exact.
    """
    assert e > 7 - 4 * math.sqrt(3)
    log, x, v = exact_1d(THREE_X, THREE_V, e, until=100)
    assert len(log) == count
    sim = three_ball(engine, e)
    assert sim.run(until=100.0) == "completed"
    pairs = [c[:2] for c in sim.collision_log]
    assert pairs == [c[:2] for c in log]
    assert pairs == [(0, 1), (1, 2)] * (count // 2) + [(0, 1)] * (count % 2)  # alternating
    for (_, _, t), (_, _, exact) in zip(sim.collision_log, log):
        assert t == pytest.approx(float(exact), rel=rel)
    assert sim.diagnostics()["collisions"] == count
    assert np.all(np.diff(sim.state["velocity"].ravel()) >= 0.0)
    # nothing more happens later
    assert sim.run(until=1000.0) == "completed"
    assert sim.diagnostics()["collisions"] == count


@pytest.mark.parametrize("engine", ENGINES)
def test_three_ball_cycle_matrix(engine):
    """One (01)+(12) cycle maps w = (v0 − v1, v1 − v2) to M w with tr M = (1 − 6e + e²)/4 and
    det M = e² (docs/theory.md §3); at e = 0.05 the speeds shrink by λ+ = 0.16 per cycle."""
    e = 0.05
    c01 = np.array([[-e, 0.0], [(1 + e) / 2, 1.0]])
    c12 = np.array([[1.0, (1 + e) / 2], [0.0, -e]])
    m = c12 @ c01
    assert np.trace(m) == pytest.approx((1 - 6 * e + e * e) / 4, rel=1e-15)
    assert np.linalg.det(m) == pytest.approx(e * e, rel=1e-12)
    np.testing.assert_allclose(sorted(np.linalg.eigvals(m).real), [1 / 64, 0.16], rtol=1e-12)
    sim = three_ball(engine, e, capacity=100)
    w = [np.array([THREE_V[0] - THREE_V[1], THREE_V[1] - THREE_V[2]])]
    for k in range(12):  # six cycles, one collision at a time
        assert sim.run(events=1) == "max_events"
        assert sim.collision_log[-1][:2] == ((0, 1) if k % 2 == 0 else (1, 2))
        if k % 2 == 1:
            vel = sim.state["velocity"].ravel()
            w.append(np.array([vel[0] - vel[1], vel[1] - vel[2]]))
    for before, after in zip(w, w[1:]):
        np.testing.assert_allclose(after, m @ before, rtol=0, atol=1e-13 * np.abs(before).max())
    ratios = [np.linalg.norm(b) / np.linalg.norm(a) for a, b in zip(w, w[1:])]
    assert ratios[-1] == pytest.approx(0.16, rel=1e-3)


@pytest.mark.parametrize("engine", ENGINES)
def test_three_ball_collapse_follows_the_exact_history_towards_t_c(engine):
    """e = 0.05 < e_c: the collisions alternate and converge geometrically on the exact collapse
    time t_c (here 17/11, where all three meet at the centre of mass).

    Round-off in the positions (~1e-16) divided by closing speeds that shrink by 0.16 per cycle
    limits the times: the first 10 to 1e-12, collision 30 to about 1e-9.
    """
    e = 0.05
    exact, _, _ = exact_1d(THREE_X, THREE_V, e, max_collisions=80)
    assert [c[:2] for c in exact] == [(0, 1), (1, 2)] * 40
    assert float(exact[-1][2] - exact[-2][2]) < 1e-25  # converged: exact[-1] is t_c to 1e-25
    t_c = float(exact[-1][2])
    assert t_c == pytest.approx(17 / 11, rel=1e-15)
    sim = three_ball(engine, e, until=1.5454, capacity=1000)  # stop before the collapse
    assert sim.run(until=1.5454) == "completed"
    log = sim.collision_log
    assert len(log) == sum(1 for c in exact if c[2] < Fraction(1.5454))
    assert [c[:2] for c in log] == [c[:2] for c in exact[:len(log)]]
    for k, ((_, _, t), (_, _, s)) in enumerate(zip(log, exact)):
        assert t == pytest.approx(float(s), rel=1e-12 if k < 10 else 1e-9)
    assert max(t for _, _, t in log) < t_c


@pytest.mark.parametrize("engine", ENGINES)
def test_inelastic_collapse_is_reported_not_counted(engine):
    """e = 0.05 < e_c has infinitely many collisions before t_c = 17/11; a run past t_c must
    raise or end with a status other than "completed" (never a silent finite count)."""
    sim = three_ball(engine, 0.05, until=3.0)
    try:
        status = sim.run(until=3.0)
    except hsim.SimulationError:
        return
    assert status != "completed", f"completed with {sim.diagnostics()['collisions']} collisions"


# --- fast against reference, bit for bit ------------------------------------------------------

# Collisions per case: 10^4 in 2D and 3D; 3000 in 1D, where equal spheres only swap velocities
# and the reference engine's many refresh events would triple the runtime.
MATRIX_COLLISIONS = {1: 3000, 2: 10**4, 3: 10**4}
MATRIX = list(itertools.product([1, 2, 3], ["open", "periodic", "walls"],
                                ["elastic", "restitution"]))


@pytest.mark.parametrize("dim, box, model", MATRIX, ids=["-".join(map(str, c)) for c in MATRIX])
def test_fast_and_reference_engines_agree_bit_for_bit(make_gas, dim, box, model):
    """Random small systems (N = 20..60): the same collisions in the same order at the same
    times, and the same final state, to the last bit.

    Both engines evaluate every pair time from the later of the two particles' local times and
    apply every event through the same kernels (:mod:`hsim.engine.events`), so nothing may
    differ, not even by an ulp. Open clusters stop colliding, so they run to t = 15 instead of
    an event budget.
    """
    case = MATRIX.index((dim, box, model))
    # N = 20..60; periodic 3D needs N >= 40 for a box above the fast engine's 4·(2R) minimum
    n = 40 + (7 * case) % 21 if (dim, box) == (3, "periodic") else 20 + (7 * case) % 41
    # 1D gases of more than ~8 balls collapse at e = 0.8 (McNamara & Young 1992): detection
    # would end them early; this test compares the engines over the whole budget, so it is off
    scene = make_gas(dim, box, model, n=n, seed=case + 1, e=0.8, collapse={"detect": False})
    until = 15.0 if box == "open" else None
    budget = MATRIX_COLLISIONS[dim]
    runs = {}
    for engine in ENGINES:
        sim = hsim.Simulation(scene, engine=engine, log_capacity=budget)
        runs[engine] = (sim.run(until=until, events=budget), sim)
    (s_fast, fast), (s_ref, ref) = runs["fast"], runs["reference"]
    assert s_fast == s_ref
    assert s_fast in (("completed", "max_events") if box == "open" else ("max_events",))
    assert len(fast.collision_log) > (20 if box == "open" else budget // 2)
    assert fast.collision_log == ref.collision_log  # pairs and times, exactly
    assert all(i < j for i, j, _ in fast.collision_log)
    assert np.all(np.diff([t for _, _, t in fast.collision_log]) >= 0.0)
    df, dr = fast.diagnostics(), ref.diagnostics()
    # (sums over particles such as the kinetic energy run in each engine's row order: not here)
    for key in ("events", "collisions", "wall_events", "refreshes", "time", "energy_dissipated",
                "virial"):
        assert df[key] == dr[key], key
    assert (df["wall_events"] > 0) == (box == "walls")
    for key in ("position", "velocity", "collisions"):
        assert np.array_equal(fast.state[key], ref.state[key]), key
    assert fast.state["collisions"].sum() == 2 * df["collisions"]


# --- conservation ----------------------------------------------------------------------------

def rel_energy_change(sim):
    return abs(sim.diagnostics()["kinetic_energy"] - sim.energy_initial) / sim.energy_initial


def momentum_scale(sim):
    """``Σ m |v|`` now: momentum errors are relative to it (taken at the start of a run)."""
    return np.sum(sim.state["mass"] * np.linalg.norm(sim.state["velocity"], axis=1))


def momentum_error(sim, p0, scale):
    return np.max(np.abs(sim.diagnostics()["momentum"] - p0)) / scale


@pytest.mark.parametrize("engine, collisions", [("fast", 10**5), ("reference", 10**4)])
def test_elastic_energy_is_conserved_over_many_collisions(make_gas, engine, collisions):
    """Round-off budgets. Measured: |ΔE|/E 3.3e-13 (fast, 10^5 collisions) and 3.2e-14
    (reference, 10^4), momentum 1.8e-16 of Σ m|v|, largest overlap 9e-15 of a diameter."""
    sim = hsim.Simulation(make_gas(3, "periodic", "elastic", n=100, seed=2), engine=engine)
    p0, scale = sim.diagnostics()["momentum"], momentum_scale(sim)
    assert sim.run(events=collisions) == "max_events"
    d = sim.diagnostics()
    assert d["collisions"] == collisions and d["wall_events"] == 0
    assert d["energy_dissipated"] == 0.0
    assert rel_energy_change(sim) < 1e-12
    assert momentum_error(sim, p0, scale) < 1e-13
    assert d["max_overlap"] < 1e-12


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("dim", [2, 3])
def test_momentum_and_energy_balance_in_a_periodic_inelastic_gas(make_gas, engine, dim):
    """Measured: momentum 1.7e-17 of Σ m|v|, energy balance 2.2e-15 (2D) and 3.3e-16 (3D) of E0,
    after 3000 collisions; e = 0.7 has removed all but 4e-10 (2D) and 6e-8 (3D) of E0."""
    sim = hsim.Simulation(make_gas(dim, "periodic", "restitution", n=60, seed=dim, e=0.7),
                          engine=engine)
    p0, scale = sim.diagnostics()["momentum"], momentum_scale(sim)
    sim.run(events=3000)
    d = sim.diagnostics()
    assert momentum_error(sim, p0, scale) < 1e-13
    assert d["energy_dissipated"] > 0.5 * sim.energy_initial  # it did cool
    assert d["kinetic_energy"] + d["energy_dissipated"] == pytest.approx(sim.energy_initial,
                                                                       rel=1e-12)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("dim, model", [(2, "restitution"), (3, "elastic"), (3, "restitution")])
def test_open_cluster_conserves_momentum_and_angular_momentum(make_gas, engine, dim, model):
    """In an open box every impulse is central, so Σ m v and Σ m x × v (about any origin, here
    the coordinate origin, away from the centre of the cluster) are conserved.

    Measured over 110–320 collisions: momentum ≤ 7e-17 of Σ m|v|, angular momentum ≤ 1.1e-16
    of its scale, energy balance ≤ 6.7e-16 of E0; the bounds are round-off budgets far above.
    """
    sim = hsim.Simulation(make_gas(dim, "open", model, n=50, seed=7, e=0.6), engine=engine)
    d0 = sim.diagnostics()
    p_scale = momentum_scale(sim)
    assert sim.run(until=15.0) == "completed"  # the cluster has converged and flown apart
    d = sim.diagnostics()
    assert d["collisions"] > 50
    assert momentum_error(sim, d0["momentum"], p_scale) < 1e-13
    # Σ m |x| |v| bounds every term of the angular momentum; use its larger value
    st = sim.state
    l_scale = max(np.abs(st["position"]).max(), 10.0) * p_scale
    dl = np.max(np.abs(np.asarray(d["angular_momentum"]) - np.asarray(d0["angular_momentum"])))
    assert dl / l_scale < 1e-13
    assert d["kinetic_energy"] + d["energy_dissipated"] == pytest.approx(sim.energy_initial,
                                                                       rel=1e-12)
    if model == "elastic":
        assert rel_energy_change(sim) < 1e-13


# --- walls -----------------------------------------------------------------------------------

def walled_single(engine, velocity, e_wall=0.7, mass=2.0, dim=2):
    scene = {"dimension": dim, "box": {"kind": "walls", "size": [10.0] * dim, "e": e_wall},
             "particles": {"position": [[5.0] * dim], "velocity": [velocity], "radius": 0.5,
                           "mass": mass},
             "run": {"until": 100.0}}
    return hsim.Simulation(scene, engine=engine)


@pytest.mark.parametrize("engine", ENGINES)
def test_wall_reflection_time_velocity_and_energy(engine):
    """From x = 5 at speed 2 the sphere (R = 0.5) meets the wall x = 10 when x = 9.5: t = 2.25.

    It leaves at −e·2 = −1.4 and loses (m/2)(1 − e²)·2² = 2.04 (m = 2, e = 0.7); it next meets the
    wall x = 0 at x = 0.5, 9/1.4 later, leaving at +0.98.
    """
    sim = walled_single(engine, [2.0, 0.0])
    assert sim.run(events=1) == "max_events"
    d = sim.diagnostics()
    assert d["wall_events"] == 1 and d["collisions"] == 0
    # refresh events on the way (every skin = 0.25) round the stored position a few times
    assert sim.time == pytest.approx(2.25, rel=1e-14)
    np.testing.assert_allclose(sim.state["position"], [[9.5, 5.0]], rtol=1e-15)
    np.testing.assert_allclose(sim.state["velocity"], [[-1.4, 0.0]], rtol=1e-15)
    assert d["energy_dissipated"] == pytest.approx(0.5 * 2.0 * (1 - 0.49) * 4.0, rel=1e-15)
    assert d["kinetic_energy"] == pytest.approx(0.5 * 2.0 * 1.4 ** 2, rel=1e-15)
    assert sim.run(events=1) == "max_events"
    assert sim.time == pytest.approx(2.25 + 9.0 / 1.4, rel=1e-15)
    assert sim.state["position"][0, 0] == pytest.approx(0.5, abs=1e-14)
    np.testing.assert_allclose(sim.state["velocity"], [[0.98, 0.0]], rtol=1e-15)
    assert sim.diagnostics()["wall_events"] == 2
    assert sim.diagnostics()["energy_dissipated"] == pytest.approx(
        0.5 * 2.0 * (4.0 - 0.98 ** 2), rel=1e-14)


@pytest.mark.parametrize("engine", ENGINES)
def test_corner_hit_reflects_both_axes(engine):
    sim = walled_single(engine, [1.0, 1.0, -1.0], e_wall=0.5, mass=1.0, dim=3)
    # from x = 5 at (1, 1, −1) it touches three walls at once when x = (9.5, 9.5, 0.5), t = 4.5,
    # leaves at (−e, −e, +e) = (−0.5, −0.5, 0.5) and is at 9.5 − 0.05, 0.5 + 0.05 at t = 4.6;
    # it lost (1/2)(1 − e²) per axis
    assert sim.run(until=4.6) == "completed"
    d = sim.diagnostics()
    assert d["wall_events"] == 3
    np.testing.assert_array_equal(sim.state["velocity"], [[-0.5, -0.5, 0.5]])
    np.testing.assert_allclose(sim.state["position"], [[9.45, 9.45, 0.55]], rtol=1e-14)
    assert d["energy_dissipated"] == pytest.approx(3 * 0.5 * 0.75, rel=1e-15)


@pytest.mark.parametrize("engine", ENGINES)
def test_walls_take_the_collision_restitution_by_default_and_keep_a_gas_inside(make_gas, engine):
    scene = make_gas(2, "walls", "restitution", n=50, seed=5, e=0.9)
    sim = hsim.Simulation(scene, engine=engine)
    assert sim.scene.box.e == 0.9 and sim.system.e_wall == 0.9
    sim.run(events=3000)
    d = sim.diagnostics()
    assert d["wall_events"] > 0
    x, r, L = sim.state["position"], sim.state["radius"][:, None], np.array(sim.scene.box.size)
    # measured: no sphere beyond a wall by more than 4.4e-16 (round-off of the contact point)
    assert np.all(x - r >= -1e-12) and np.all(x + r <= L + 1e-12)
    assert d["kinetic_energy"] + d["energy_dissipated"] == pytest.approx(sim.energy_initial,
                                                                       rel=1e-12)


# --- invalid-state rules inside an engine ----------------------------------------------------

def pair_scene(x1, x2, v1, v2, model="elastic"):
    return {"dimension": len(x1), "box": {"kind": "open"},
            "particles": {"position": [x1, x2], "velocity": [v1, v2], "radius": 0.5},
            "collisions": {"model": "elastic"} if model == "elastic" else
            {"model": "restitution", "e": 0.5},
            "run": {"until": 10.0}}


@pytest.mark.parametrize("engine", ENGINES)
def test_touching_and_approaching_collides_at_time_zero(engine):
    sim = hsim.Simulation(pair_scene([0.0], [1.0], [1.0], [-1.0]), engine=engine,
                          log_capacity=10)
    assert sim.run(until=10.0) == "completed"
    assert sim.collision_log == [(0, 1, 0.0)]
    np.testing.assert_array_equal(sim.state["velocity"], [[-1.0], [1.0]])
    np.testing.assert_array_equal(sim.state["position"], [[-10.0], [11.0]])


@pytest.mark.parametrize("engine", ENGINES)
def test_touching_on_a_diagonal_and_approaching_collides_at_time_zero(engine):
    # radii 2.5 and a (3, 4, 0) offset: r² = 25 = s² exactly
    scene = pair_scene([0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [0.2, 0.0, 0.0], [0.0, 0.0, 0.0],
                       "restitution")
    scene["particles"]["radius"] = 2.5
    sim = hsim.Simulation(scene, engine=engine, log_capacity=10)
    sim.run(until=10.0)
    assert sim.collision_log == [(0, 1, 0.0)]
    # the impulse is along the line of centres n = (3, 4, 0)/5, with u_n = (v1 − v0)·n = −0.12:
    # v0 += (1 + e)/2 u_n n, v1 −= (1 + e)/2 u_n n (equal masses, e = 0.5)
    n = np.array([0.6, 0.8, 0.0])
    un = -0.2 * 0.6
    np.testing.assert_allclose(sim.state["velocity"],
                               [[0.2, 0.0, 0.0] + 0.75 * un * n, -0.75 * un * n],
                               rtol=0, atol=1e-16)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("dim", [1, 3])
def test_overlapping_by_round_off_and_receding_separates_without_a_collision(engine, dim):
    r = 1.0 - 1e-15  # overlap 1e-15 of the contact distance 1
    assert r < 1.0
    x2 = [r] + [0.0] * (dim - 1)
    sim = hsim.Simulation(pair_scene([0.0] * dim, x2, [-0.5] + [0.0] * (dim - 1),
                                     [0.5] + [0.1] * (dim - 1)),
                          engine=engine, log_capacity=10)
    assert sim.diagnostics()["max_overlap"] > 0.0
    assert sim.run(until=10.0) == "completed"
    assert sim.collision_log == []
    assert sim.diagnostics()["collisions"] == 0
    np.testing.assert_array_equal(sim.state["velocity"][:, 0], [-0.5, 0.5])
    assert sim.diagnostics()["max_overlap"] == 0.0


@pytest.mark.parametrize("engine", ENGINES)
def test_overlapping_by_round_off_and_approaching_collides_once_at_time_zero(engine):
    sim = hsim.Simulation(pair_scene([0.0], [1.0 - 1e-15], [0.5], [-0.5], "restitution"),
                          engine=engine, log_capacity=10)
    assert sim.run(until=10.0) == "completed"
    assert sim.collision_log == [(0, 1, 0.0)]  # once, not again while still overlapping
    np.testing.assert_allclose(sim.state["velocity"].ravel(), [-0.25, 0.25], rtol=1e-15)
