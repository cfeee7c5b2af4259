"""Inelastic collapse: detection, the report, the TC rules (docs/theory.md §3)."""
import math
from fractions import Fraction

import numpy as np
import pytest

import hsim
from hsim.scene import load_scene

from three_balls import THREE_V, THREE_X, exact_1d

ENGINES = ["fast", "reference"]
E_C = 7 - 4 * math.sqrt(3)


def three_ball(engine="fast", e=0.05, until=10.0, log_capacity=0, **collapse):
    scene = {
        "dimension": 1, "box": {"kind": "open"},
        "particles": {"position": [[x] for x in THREE_X], "velocity": [[v] for v in THREE_V],
                      "radius": 0.5, "mass": 1.0},
        "collisions": {"model": "restitution", "e": e}, "run": {"until": until}}
    if collapse:
        scene["collapse"] = collapse
    return hsim.Simulation(scene, engine=engine, log_capacity=log_capacity)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("e, collapses", [(0.05, True), (0.07, True), (0.075, False),
                                          (0.5, False)])
def test_three_balls_collapse_exactly_below_e_c(engine, e, collapses):
    """7 − 4√3 = 0.0718: 0.07 collapses, 0.075 has finitely many collisions (then flies apart)."""
    assert (e < E_C) == collapses
    sim = three_ball(engine, e)
    status = sim.run(until=10.0)
    assert status == ("collapsed" if collapses else "completed")
    summary = sim.summary()
    assert summary["status"] == status
    assert (summary["collapse"] is not None) == collapses
    if not collapses:  # the finite history is the exact one
        exact, _, _ = exact_1d(THREE_X, THREE_V, e)
        assert summary["collisions"] == len(exact)


@pytest.mark.parametrize("engine", ENGINES)
def test_collapse_report_says_when_where_and_how(engine):
    """e = 0.05: all three balls are involved, at the exact collapse time t_c = 17/11."""
    sim = three_ball(engine, 0.05)
    assert sim.run(until=10.0) == "collapsed"
    r = sim.collapse_report
    assert set(r) >= {"time", "particles", "collisions_in_burst", "last_gap",
                      "last_relative_speed", "trigger", "consecutive", "window"}
    exact, _, _ = exact_1d(THREE_X, THREE_V, 0.05, max_collisions=80)
    t_c = float(exact[-1][2])
    # position round-off (1e-16) over closing speeds of ~1e-8 at the last resolved collisions
    assert r["time"] == pytest.approx(t_c, rel=1e-8)
    assert sim.time == r["time"]  # synchronised at the collapse, nothing lost
    assert r["particles"] == [0, 1, 2]
    assert r["trigger"] == 1  # the middle ball takes part in every collision
    assert r["consecutive"] == 10  # the scene's default burst
    assert r["collisions_in_burst"] >= r["consecutive"]
    # measured: the last gap is 0 (below round-off) and the last approach speed 7.0e-9, from ~1
    assert 0 <= r["last_gap"] < 1e-12 and 0 <= r["last_relative_speed"] < 1e-6
    # the state is valid: no overlap, momentum kept, energy bookkept
    d = sim.summary()
    assert d["max_overlap"] < 1e-12 and d["momentum_drift"] < 1e-15
    assert d["energy_final"] + d["energy_dissipated"] == pytest.approx(d["energy_initial"],
                                                                       rel=1e-14)


def test_collapse_error_action_raises_with_the_report():
    sim = three_ball(e=0.05, action="error")
    with pytest.raises(hsim.CollapseError, match="inelastic collapse at t = 1.545") as err:
        sim.run(until=10.0)
    assert err.value.report["particles"] == [0, 1, 2]
    assert isinstance(err.value, hsim.SimulationError)
    assert sim.status == "collapsed" and sim.time == err.value.report["time"]


def test_detection_off_counts_on_into_round_off():
    """Without detection the run 'completes' with a round-off count (815 collisions, where the
    exact history has infinitely many before t_c): why detection is the default."""
    sim = three_ball(e=0.05, detect=False)
    assert sim.run(until=10.0) == "completed"
    assert sim.summary()["collisions"] > 100


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("rule", [{"tc": 1e-3}, {"min_travel": 1e-3}])
def test_tc_rules_keep_a_collapsing_scene_running(engine, rule):
    """Luding–McNamara TC and pkdgrav's travel rule: no collapse, momentum kept to round-off."""
    sim = three_ball(engine, 0.05, until=20.0, action="tc", **rule)
    assert sim.run(until=20.0) == "completed"
    d = sim.summary()
    assert d["collapse"] is None
    assert d["momentum_drift"] < 1e-15
    assert d["energy_final"] + d["energy_dissipated"] == pytest.approx(d["energy_initial"],
                                                                       rel=1e-14)
    # still strongly inelastic: measured 0.9993 (tc) and 0.9958 (min_travel) of E0 dissipated
    assert d["energy_dissipated"] > 0.9 * d["energy_initial"]
    v = sim.state["velocity"].ravel()
    assert v[0] < v[1] < v[2]  # they separate: the burst ended


def test_tc_makes_a_second_collision_within_tc_elastic():
    """Two balls hit a third in quick succession: with tc larger than the gap, it is elastic."""
    scene = {
        "dimension": 1, "box": {"kind": "open"},
        "particles": {"position": [[0.0], [1.001], [5.0]], "velocity": [[1.0], [0.0], [-1.0]],
                      "radius": 0.5, "mass": 1.0},
        "collisions": {"model": "restitution", "e": 0.5}, "run": {"until": 10.0}}
    plain = hsim.Simulation(scene)
    plain.run(until=0.01)
    tc = hsim.Simulation(dict(scene, collapse={"action": "tc", "tc": 10.0}))
    tc.run(until=0.01)
    # first collision (0, 1) at t = 0.001: nobody collided before, so both are inelastic
    assert plain.summary()["energy_dissipated"] == tc.summary()["energy_dissipated"] > 0
    plain.run(until=10.0)
    tc.run(until=10.0)
    # ball 1 collides with 2 within tc of its first collision: elastic under TC
    assert tc.summary()["energy_dissipated"] < plain.summary()["energy_dissipated"]
    assert tc.summary()["collisions"] == plain.summary()["collisions"]


@pytest.mark.parametrize("box, rule", [
    ("periodic", {"action": "stop"}),
    ("walls", {"action": "tc", "tc": 1e-4}),
    ("walls", {"action": "tc", "min_travel": 0.01}),  # walls: travel banked at wall events
])
def test_engines_agree_event_by_event_with_collapse_handling(make_gas, box, rule):
    """Detection and TC bookkeeping are shared kernels: the engines stay bit-for-bit equal."""
    logs = []
    for engine in ENGINES:
        sim = hsim.Simulation(make_gas(2, box, "restitution", n=40, seed=7, phi=0.4, e=0.5,
                                       collapse=rule), engine=engine, log_capacity=3000)
        sim.run(events=3000)
        logs.append((sim.collision_log, sim.state["velocity"].copy()))
    assert logs[0][0] == logs[1][0]
    assert np.array_equal(logs[0][1], logs[1][1])


def test_resume_continues_the_tc_bookkeeping_bit_for_bit(make_gas, tmp_path):
    scene = make_gas(2, "walls", "restitution", n=60, seed=5, phi=0.4, e=0.5,
                     collapse={"action": "tc", "tc": 1e-3, "min_travel": 0.01})
    whole = hsim.Simulation(scene)
    whole.run(until=1.5)  # the same system events (a sync at 1.5) as the interrupted run
    whole.run(until=3.0)
    first = hsim.Simulation(scene)
    first.run(until=1.5)
    first.save_checkpoint(tmp_path / "half.h5")
    rest = hsim.Simulation.from_checkpoint(tmp_path / "half.h5")
    assert rest.scene.collapse.window == first.scene.collapse.window
    rest.run(until=3.0)
    assert rest.summary()["collisions"] == whole.summary()["collisions"]
    np.testing.assert_array_equal(rest.state["velocity"], whole.state["velocity"])
    np.testing.assert_array_equal(rest.system.cstate, whole.system.cstate)


def test_elastic_scenes_pay_nothing_for_collapse_handling(make_gas):
    sim = hsim.Simulation(make_gas(3, "periodic", n=40))
    assert sim.scene.collapse.detect is False and sim.collapse is None
    assert sim.system.cstate.shape[0] == 0 and sim.system.cint.shape[0] == 0
    inelastic = hsim.Simulation(make_gas(3, "periodic", "restitution", n=40))
    assert inelastic.scene.collapse.detect is True
    assert inelastic.system.cstate.shape == (40, 4)


def test_default_window_is_resolved_into_the_scene():
    sim = three_ball(e=0.05)
    v_rms = math.sqrt(np.mean(np.square(THREE_V)))
    assert sim.scene.collapse.window == pytest.approx(1e-9 * 1.0 / v_rms, rel=1e-15)
    assert "window" in sim.scene.to_yaml()


@pytest.mark.parametrize("collapse, key", [
    ({"action": "tc"}, "collapse.tc"),
    ({"tc": 1e-3}, "collapse.tc"),
    ({"action": "stop", "min_travel": 0.1}, "collapse.min_travel"),
    ({"action": "merge"}, "collapse.action"),
    ({"burst": 1}, "collapse.burst"),
    ({"tc": -1.0, "action": "tc"}, "collapse.tc"),
    ({"speed_floor": 1.0}, "collapse.speed_floor"),
])
def test_bad_collapse_sections_name_the_key(collapse, key):
    scene = {"dimension": 1, "particles": {"position": [[0.0]], "velocity": [[0.0]]},
             "collisions": {"model": "restitution", "e": 0.5}, "run": {"until": 1.0},
             "collapse": collapse}
    with pytest.raises(hsim.SceneError, match=key.replace(".", r"\.")):
        load_scene(scene)


def test_tc_needs_a_model_it_can_make_elastic():
    scene = {"dimension": 1, "particles": {"position": [[0.0], [2.0]],
                                           "velocity": [[1.0], [-1.0]]},
             "collisions": {"model": "user", "kernel": "user_kernels:counting_restitution",
                            "params": [0.5, 0.0]},
             "run": {"until": 1.0}, "collapse": {"action": "tc", "tc": 1e-3}}
    with pytest.raises(ValueError, match="collapse.action"):
        hsim.Simulation(scene)


def test_exact_collapse_time_is_the_geometric_sum():
    """Check of the oracle itself: the exact collision times converge on 17/11 geometrically,
    with interval ratio λ−/λ+ = (1/64)/0.16 per cycle (docs/theory.md §3)."""
    exact, _, _ = exact_1d(THREE_X, THREE_V, Fraction(1, 20), max_collisions=40)
    times = [c[2] for c in exact]
    cycle = [times[k + 2] - times[k] for k in range(20, 38, 2)]
    for a, b in zip(cycle, cycle[1:]):
        assert float(b / a) == pytest.approx((1 / 64) / 0.16, rel=1e-6)


@pytest.mark.parametrize("engine", ENGINES)
def test_min_speed_makes_slow_collisions_elastic(engine):
    """pkdgrav's floor: the three-ball collapse stops being inelastic once approach speeds fall
    below collisions.min_speed, so the run completes and the balls fly apart."""
    scene = {
        "dimension": 1, "box": {"kind": "open"},
        "particles": {"position": [[x] for x in THREE_X], "velocity": [[v] for v in THREE_V],
                      "radius": 0.5, "mass": 1.0},
        "collisions": {"model": "restitution", "e": 0.05, "min_speed": 1e-3},
        "run": {"until": 20.0}}
    sim = hsim.Simulation(scene, engine=engine, log_capacity=100)
    assert sim.run(until=20.0) == "completed"
    d = sim.summary()
    assert d["momentum_drift"] < 1e-15 and d["collapse"] is None
    v = sim.state["velocity"].ravel()
    assert v[0] < v[1] < v[2]
    # every collision faster than the floor lost energy; the slow ones none
    exact, _, _ = exact_1d(THREE_X, THREE_V, 0.05, max_collisions=6)
    assert [c[:2] for c in sim.collision_log[:6]] == [c[:2] for c in exact]


# --- the burst is consecutive degenerate collisions of one particle, not a running total ----

WINDOW_GAS = dict(n=40, seed=3, phi=0.3, e=0.8)
WINDOW = 0.2  # about half the mean free time: many collisions of a particle come this soon


def window_gas(make_gas, engine, burst):
    """A cooling 2D gas whose only degeneracy criterion is a wide window (floors off)."""
    collapse = {"detect": True, "action": "stop", "window": WINDOW, "burst": burst,
                "speed_floor": 0.0, "gap_floor": 0.0}
    return hsim.Simulation(make_gas(2, "periodic", "restitution", collapse=collapse,
                                    **WINDOW_GAS), engine=engine, log_capacity=3000)


def window_runs(log, window):
    """From a collision log: each particle's runs of collisions within ``window`` of its
    previous one, as ``(k, p, run, k_start)`` whenever particle ``p``'s run grows at collision
    ``k`` (the run began at collision ``k_start``); and each particle's total of such collisions.
    """
    last, run, start, total, grows = {}, {}, {}, {}, []
    for k, (i, j, t) in enumerate(log):
        for p in (i, j):
            if t - last.get(p, -math.inf) <= window:
                run[p] = run.get(p, 0) + 1
                if run[p] == 1:
                    start[p] = k
                total[p] = total.get(p, 0) + 1
                grows.append((k, p, run[p], start[p]))
            else:
                run[p] = 0
            last[p] = t
    return grows, total


@pytest.mark.parametrize("engine", ENGINES)
def test_degenerate_collisions_that_are_not_consecutive_are_no_collapse(make_gas, engine):
    """Over 3000 collisions no particle has more than 5 degenerate collisions in a row, but some
    have up to 12 in all: with burst 6 the run must not stop (it would with a counter that is
    never reset by a non-degenerate collision)."""
    sim = window_gas(make_gas, engine, burst=6)
    assert sim.run(events=3000) == "max_events"
    assert sim.summary()["collapse"] is None
    grows, total = window_runs(sim.collision_log, WINDOW)
    assert len(sim.collision_log) == 3000
    assert max(run for _, _, run, _ in grows) == 5
    assert max(total.values()) >= 12


@pytest.mark.parametrize("engine", ENGINES)
def test_collapse_is_reported_at_the_first_run_of_burst_consecutive_collisions(make_gas,
                                                                                engine):
    """burst 5: the run stops at the first collision that completes 5 degenerate collisions in
    a row of one particle (as counted from the log), and the report gives that burst."""
    sim = window_gas(make_gas, engine, burst=5)
    assert sim.run(events=3000) == "collapsed"
    log = sim.collision_log
    grows, _ = window_runs(log, WINDOW)
    k, p, run, k_start = next(g for g in grows if g[2] == 5)
    assert len(log) == k + 1  # nothing after the collision that completed the burst
    r = sim.collapse_report
    assert r["time"] == log[k][2] and r["trigger"] == p
    assert r["consecutive"] == 5
    assert r["collisions_in_burst"] == k - k_start + 1
    assert r["burst_began"] == log[k_start][2]
