"""Stiff and extreme scenes: each runs correctly or stops with a clear, specific error.

"Correctly" means, for every case: energy and momentum conserved to round-off (or energy
bookkept exactly with what was dissipated), no pair overlapping beyond round-off, no NaN, no
hang (every run is guarded by an alarm), and where there is an exact answer, that answer:

- mass ratios 1e6 and 1e-6 (a heavy and a light sphere in a gas; the exact two-body result);
- radius ratio 100 (a big disk in a bath; the fast engine against the reference engine);
- η = 0.55–0.6 crystals and near-jammed fcc: the pressure of Speedy's crystal equation of state;
- lattices at contact (simple cubic: runs; fcc, which is jammed: must stop clearly);
- grazing contact at impact parameter σ(1 − 1e-12): the exact deflection;
- speeds spanning 12 orders of magnitude: the reference engine event by event;
- a cluster 1e6 diameters from the origin: the same collisions as at the origin;
- a long run with the time origin re-based at every stop (10^6 collisions; 10^8 is in
  ``hsim validate --extreme``);
- e = 0; N = 1, N = 2 (exact trajectories) and N = 0 (a SceneError).

Engine defects found here are ``xfail(strict=True)`` tests with the reproducer in the reason
until fixed (the jammed lattices and the empty event budgets were; none is open).
"""
import math
import signal
from contextlib import contextmanager

import numpy as np
import pytest

import hsim
from hsim import theory
from hsim.generate import random_gas

EPS = np.finfo(float).eps


# --- helpers ---------------------------------------------------------------------------------

class Hang(Exception):
    """A run did not finish within its alarm."""


@contextmanager
def no_hang(seconds):
    """Raise :class:`Hang` if the block takes longer than ``seconds`` (SIGALRM).

    The Python driver returns from the compiled loop at least every 10^6 events, so the alarm
    handler gets to run even when the dynamics stalls.
    """
    def alarm(signum, frame):
        raise Hang(f"no result after {seconds} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def simulation(dim, box, position, velocity, radius=0.5, mass=1.0, collisions=None, **kw):
    scene = {"dimension": dim, "box": box,
             "particles": {"position": np.asarray(position, float).tolist(),
                           "velocity": np.asarray(velocity, float).tolist(),
                           "radius": radius, "mass": mass},
             "collisions": collisions or {"model": "elastic"}, "run": {"until": 1e9}}
    scene.update(kw.pop("sections", {}))
    return hsim.Simulation(scene, **kw)


def gas(n, dim, phi, seed, **kw):
    """A generated elastic gas in a periodic box (as a Simulation)."""
    scene = {"dimension": dim, "box": {"kind": "periodic"},
             "particles": {"generate": {"n": n, "packing_fraction": phi, "temperature": 1.0,
                                        "seed": seed}, "radius": 0.5, "mass": 1.0},
             "run": {"until": 1e9}}
    scene.update(kw.pop("sections", {}))
    return hsim.Simulation(scene, **kw)


def check_sound(sim, energy=1e-12, momentum=1e-14, overlap=1e-12, dissipative=False):
    """Conservation (or exact energy bookkeeping), no overlap beyond ``overlap``, finite state."""
    s = sim.summary()
    st = sim.state
    assert np.all(np.isfinite(st["position"])) and np.all(np.isfinite(st["velocity"]))
    assert math.isfinite(sim.time)
    if dissipative:
        total = s["energy_final"] + s["energy_dissipated"]
        assert abs(total - s["energy_initial"]) <= energy * s["energy_initial"], s
        assert s["energy_dissipated"] >= 0
    else:
        assert abs(s["relative_energy_change"]) <= energy, s
    if sim.scene.box.kind != "walls":
        assert s["momentum_drift"] <= momentum, s
    assert s["max_overlap"] <= overlap, s
    return s


def fcc(cells, eta):
    """An fcc crystal of 4·cells³ spheres (σ = 1) at packing fraction ``eta`` in a cube."""
    a = (4 * math.pi / 6 / eta) ** (1 / 3)  # cube edge holding 4 spheres at η
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]) + 0.25
    grid = np.stack(np.meshgrid(*[np.arange(cells)] * 3, indexing="ij"), -1).reshape(-1, 1, 3)
    return ((grid + basis).reshape(-1, 3) * a), cells * a


def thermal(n, dim, seed, mass=1.0):
    """Velocities of zero total momentum at T = 1 (for unit mass, or the masses given)."""
    rng = np.random.default_rng(seed)
    mass = np.broadcast_to(np.asarray(mass, float), (n,))
    v = rng.normal(size=(n, dim)) / np.sqrt(mass)[:, None]
    v -= (mass[:, None] * v).sum(axis=0) / mass.sum()
    return v


# --- mass and radius ratios -------------------------------------------------------------------

@pytest.mark.parametrize("ratio", [1e6, 1e-6])
def test_mass_ratio_one_particle_in_a_gas(ratio):
    x, _, box = random_gas(150, 0.3, 1.0, 0.5, 1.0, 3, "periodic", seed=2)
    mass = np.ones(150)
    mass[0] = ratio
    v = thermal(150, 3, 5, mass)
    runs = {}
    for engine in ("fast", "reference"):
        sim = simulation(3, {"kind": "periodic", "size": box.tolist()}, x, v, mass=mass.tolist(),
                         engine=engine, log_capacity=1500)
        with no_hang(60):
            sim.run(events=1500)
        runs[engine] = sim
    assert runs["fast"].collision_log == runs["reference"].collision_log
    assert np.array_equal(runs["fast"].state["velocity"], runs["reference"].state["velocity"])
    sim = runs["fast"]
    with no_hang(60):
        sim.run(events=60_000)
    # the light particle moves 1000 times faster than the rest: overlaps scale with its speed
    check_sound(sim, energy=1e-12, momentum=1e-14, overlap=1e-11)
    hits = int(sim.state["collisions"][0])
    assert hits > (1000 if ratio < 1 else 100)  # it took part, and often


@pytest.mark.parametrize("ratio", [1e6, 1e-6])
def test_mass_ratio_head_on_collision_is_exact(ratio):
    # sphere 0 (mass `ratio`) at rest, sphere 1 (mass 1) hits it head on at speed 1
    sim = simulation(3, {"kind": "open"}, [[0, 0, 0], [-3, 0, 0]], [[0, 0, 0], [1, 0, 0]],
                     mass=[ratio, 1.0])
    with no_hang(30):
        assert sim.run(events=10) == "free_flight"
    v = sim.state["velocity"]
    total = ratio + 1.0
    assert v[0, 0] == pytest.approx(2.0 / total, rel=4 * EPS)
    assert v[1, 0] == pytest.approx((1.0 - ratio) / total, rel=4 * EPS)
    assert np.all(v[:, 1:] == 0.0)
    check_sound(sim, energy=4 * EPS, momentum=4 * EPS)


def big_disk_in_a_bath(ratio=100.0, box=110.0, spacing=3.0):
    """A disk of radius 0.5·ratio in the middle of a walled box, small disks (R = 0.5) on a grid
    around it, masses ∝ R² (equal density), thermal velocities."""
    big = 0.5 * ratio
    grid = np.arange(0.6, box - 0.6, spacing)
    pts = np.stack(np.meshgrid(grid, grid, indexing="ij"), -1).reshape(-1, 2)
    bath = pts[np.linalg.norm(pts - box / 2, axis=1) > big + 0.6]
    x = np.vstack([[box / 2, box / 2], bath])
    radius = np.full(len(x), 0.5)
    radius[0] = big
    mass = (radius / 0.5) ** 2
    return x, thermal(len(x), 2, 7, mass), radius, mass


def test_radius_ratio_100_big_disk_in_a_bath_matches_the_reference_engine():
    x, v, radius, mass = big_disk_in_a_bath()
    runs = {}
    for engine in ("fast", "reference"):
        sim = simulation(2, {"kind": "walls", "size": [110.0, 110.0]}, x, v,
                         radius=radius.tolist(), mass=mass.tolist(), engine=engine,
                         log_capacity=300)
        with no_hang(120):
            sim.run(events=300)  # (the dilute bath also makes ~15 refreshes per collision)
        runs[engine] = sim
    fast, ref = runs["fast"], runs["reference"]
    assert fast.collision_log == ref.collision_log
    assert np.array_equal(fast.state["position"], ref.state["position"])
    assert int(fast.state["collisions"][0]) > 10  # the big disk was hit
    with no_hang(60):
        fast.run(events=40_000)
    check_sound(fast, energy=1e-12, overlap=1e-12)


def test_radius_ratio_100_in_a_small_periodic_box_is_refused_with_the_reason():
    x, v, radius, mass = big_disk_in_a_bath()
    with pytest.raises(hsim.SceneError) as info:
        simulation(2, {"kind": "periodic", "size": [110.0, 110.0]}, x, v,
                   radius=radius.tolist(), mass=mass.tolist())
    err = info.value
    assert err.path == "box.size" and "max(2R) = 400" in err.expected, err


# --- dense, jammed and touching ----------------------------------------------------------------

@pytest.mark.parametrize("eta", [0.55, 0.58, 0.6])
def test_dense_crystals_follow_the_crystal_equation_of_state(eta):
    sim = gas(256, 3, eta, seed=3)
    with no_hang(60):
        sim.run(events=100_000)
    s = check_sound(sim)
    # the generator's fcc start stays crystalline above melting (η_m = 0.545)
    assert s["compressibility"] == pytest.approx(theory.speedy_z(eta), rel=0.01)


@pytest.mark.parametrize("eta", [0.70, 0.73])
def test_near_jammed_fcc_follows_the_crystal_equation_of_state(eta):
    x, side = fcc(4, eta)  # gaps of 4.6 % and 0.48 % of a diameter
    sim = simulation(3, {"kind": "periodic", "size": [side] * 3}, x, thermal(len(x), 3, 1))
    with no_hang(60):
        assert sim.run(until=0.5) == "completed"
    s = check_sound(sim, energy=1e-12)
    assert s["collisions"] > 10_000
    assert s["compressibility"] == pytest.approx(theory.speedy_z(eta), rel=0.01)


def test_simple_cubic_cluster_at_contact_runs_and_flies_apart():
    m = 6  # every sphere touches its neighbours; the chains have free ends, so they unjam
    grid = np.stack(np.meshgrid(*[np.arange(m)] * 3, indexing="ij"), -1).reshape(-1, 3) + 0.5
    sim = simulation(3, {"kind": "open"}, grid, thermal(len(grid), 3, 2), log_capacity=10 ** 5)
    with no_hang(60):
        assert sim.run(events=10 ** 6) == "free_flight"
    s = check_sound(sim, energy=1e-14, momentum=1e-15)
    assert s["collisions"] > 500 and sim.time > 1.0
    times = [t for _, _, t in sim.collision_log]
    assert times[0] == 0.0 and times[-1] > 0.1  # collisions at contact first, then time moves


def stops_as_stalled(sim, until):
    """The run raises SimulationError naming the stall, promptly, with the state intact."""
    with no_hang(30), pytest.raises(hsim.SimulationError, match="stalled at t = "):
        sim.run(until=until)
    assert sim.status == "stalled" and sim.time < until
    check_sound(sim)


def test_periodic_simple_cubic_lattice_at_contact_stops_as_stalled():
    # each row is a ring of touching spheres: velocity exchanges round it never end, at t = 0
    m = 6
    grid = np.stack(np.meshgrid(*[np.arange(m)] * 3, indexing="ij"), -1).reshape(-1, 3) + 0.5
    sim = simulation(3, {"kind": "periodic", "size": [float(m)] * 3}, grid,
                     thermal(len(grid), 3, 2))
    stops_as_stalled(sim, 2.0)
    assert sim.time == 0.0


def test_fcc_lattice_at_contact_stops_as_stalled():
    # jammed: every sphere caged by twelve touching ones; collisions come ~1e-19 apart
    x, side = fcc(4, math.pi / (3 * math.sqrt(2)))
    sim = simulation(3, {"kind": "periodic", "size": [side] * 3}, x, thermal(len(x), 3, 1))
    stops_as_stalled(sim, 1.0)
    assert sim.time < 1e-9


def test_touching_rods_on_a_ring_stop_as_stalled():
    # the 400 rods of tests/test_engine.py::test_dense_1d_line_and_touching_start, run by time
    n = 400
    x = (np.arange(n) + 0.5)[:, None]
    sim = simulation(1, {"kind": "periodic", "size": [float(n)]}, x, thermal(n, 1, 3))
    stops_as_stalled(sim, 1.0)


def test_jammed_triangular_lattice_at_contact_with_restitution_stops_as_a_collapse():
    rows, cols = 8, 8  # a triangular lattice at contact: every disk caged by six touching ones
    x = np.array([[c + 0.5 * (r % 2) + 0.25, (r + 0.5) * math.sqrt(3) / 2]
                  for r in range(rows) for c in range(cols)])
    box = {"kind": "periodic", "size": [float(cols), rows * math.sqrt(3) / 2]}
    sim = simulation(2, box, x, thermal(len(x), 2, 4),
                     collisions={"model": "restitution", "e": 0.9})
    with no_hang(30):
        status = sim.run(until=1.0)
    assert status == "collapsed"
    report = sim.summary()["collapse"]
    assert report["time"] == sim.time and report["particles"]
    check_sound(sim, dissipative=True)


# --- round-off stress ---------------------------------------------------------------------------

@pytest.mark.parametrize("dim", [2, 3])
def test_grazing_collision_deflects_exactly(dim):
    b = 1.0 - 1e-12  # impact parameter in units of σ = 1
    pos = np.zeros((2, dim))
    pos[1, :2] = [-10.0, b]
    vel = np.zeros((2, dim))
    vel[1, 0] = 1.0
    sim = simulation(dim, {"kind": "open"}, pos, vel, log_capacity=4)
    with no_hang(30):
        assert sim.run(events=10) == "free_flight"
    assert sim.summary()["collisions"] == 1
    (_, _, t), = sim.collision_log
    cos = math.sqrt((1 - b) * (1 + b))  # component of the approach along the contact normal
    assert t == pytest.approx(10.0 - cos, rel=1e-14)
    target = sim.state["velocity"][0]
    normal = np.zeros(dim)
    normal[:2] = [cos, -b]
    # the struck sphere leaves along the normal with the normal speed cos ≈ 1.4e-6; the
    # contact time is good to ~1e-15, so the normal (and this speed) to ~1e-9 relative
    np.testing.assert_allclose(target, cos * normal, rtol=1e-6, atol=1e-18)
    check_sound(sim, energy=4 * EPS, momentum=4 * EPS)


def test_speeds_spanning_twelve_orders_of_magnitude():
    x, _, box = random_gas(200, 0.1, 1.0, 0.5, 1.0, 3, "periodic", seed=4)
    rng = np.random.default_rng(3)
    speed = 10.0 ** np.linspace(-6, 6, 200)
    direction = rng.normal(size=(200, 3))
    v = rng.permutation(speed)[:, None] * direction / np.linalg.norm(direction, axis=1)[:, None]
    runs = {}
    for engine in ("fast", "reference"):
        sim = simulation(3, {"kind": "periodic", "size": box.tolist()}, x, v, engine=engine,
                         log_capacity=2000)
        with no_hang(60):
            sim.run(events=2000)
        runs[engine] = sim
    assert runs["fast"].collision_log == runs["reference"].collision_log
    assert np.array_equal(runs["fast"].state["velocity"], runs["reference"].state["velocity"])
    sim = runs["fast"]
    with no_hang(60):
        sim.run(events=50_000)
    check_sound(sim, energy=1e-12, momentum=1e-14)


def test_a_cluster_far_from_the_origin_collides_as_at_the_origin():
    x, v, size = random_gas(64, 0.3, 1.0, 0.5, 1.0, 3, "periodic", seed=5)
    v = v - 0.5 * (x - size / 2)  # converging: it collides for a while, then flies apart
    runs = {}
    for offset in (0.0, 1e6):  # coordinates ~1e6 with σ = 1: ulp(x) = 1.2e-10 σ
        sim = simulation(3, {"kind": "open"}, x + offset, v, log_capacity=10_000)
        with no_hang(60):
            assert sim.run(events=10 ** 6) == "free_flight"
        runs[offset] = sim
    near, far = runs[0.0], runs[1e6]
    assert [c[:2] for c in far.collision_log] == [c[:2] for c in near.collision_log]
    assert len(near.collision_log) > 50
    near_t = np.array([c[2] for c in near.collision_log])
    far_t = np.array([c[2] for c in far.collision_log])
    # x + 1e6 rounds every coordinate by up to ulp(1e6)/2 = 6e-11; the gas is chaotic, so that
    # difference grows from collision to collision (to ~5e-8 by the last, measured)
    np.testing.assert_allclose(far_t[:50], near_t[:50], rtol=0, atol=1e-9)
    np.testing.assert_allclose(far_t, near_t, rtol=0, atol=1e-6)
    check_sound(near, energy=1e-14, momentum=1e-15)
    # positions carry ~1e-10 of absolute round-off at 1e6: so may the gaps
    check_sound(far, energy=1e-14, momentum=1e-14, overlap=1e-9)


def test_a_long_run_rebases_the_time_origin_and_stays_exact():
    n, eta = 1000, 0.3
    sim = gas(n, 3, eta, seed=6)
    step = 2.0
    with no_hang(120):
        while sim.summary()["collisions"] < 1_000_000:
            sim.run(until=sim.time + step)
            assert sim.engine.origin == sim.time  # re-based at every stop
            assert float(np.max(np.abs(sim.system.tloc))) == 0.0
    s = check_sound(sim, energy=1e-11, momentum=1e-14, overlap=1e-12)
    # after 10^6 collisions and ~100 re-basings the dynamics is still a hard-sphere fluid
    assert s["collision_rate"] == pytest.approx(theory.enskog_rate(eta, 3), rel=0.02)


# --- e = 0 ---------------------------------------------------------------------------------------

def test_perfectly_plastic_three_balls_collapse_cleanly(configs):
    sim = hsim.Simulation.from_yaml(configs / "three_ball_collapse.yaml", ["collisions.e=0.0"])
    with no_hang(30):
        status = sim.run(until=10.0)
    assert status == "collapsed"  # e = 0 < e_c = 7 − 4√3: infinitely many collisions
    report = sim.summary()["collapse"]
    assert sorted(report["particles"]) == [0, 1, 2]
    check_sound(sim, dissipative=True, energy=1e-14)


def test_perfectly_plastic_gas_finishes_or_reports_a_collapse():
    scene = {"dimension": 2, "box": {"kind": "periodic"},
             "particles": {"generate": {"n": 100, "packing_fraction": 0.2, "temperature": 1.0,
                                        "seed": 9}, "radius": 0.5},
             "collisions": {"model": "restitution", "e": 0.0}, "run": {"until": 50.0}}
    sim = hsim.Simulation(scene)
    with no_hang(60):
        status = sim.run(until=50.0)
    assert status in ("completed", "collapsed")
    s = check_sound(sim, dissipative=True, energy=1e-12)
    if status == "collapsed":
        assert s["collapse"]["time"] == sim.time <= 50.0
    assert s["energy_dissipated"] > 0


# --- N = 0, 1, 2 ---------------------------------------------------------------------------------

def test_one_particle_in_a_periodic_box_flies_straight():
    sim = simulation(3, {"kind": "periodic", "size": [5.0, 5.0, 5.0]}, [[1, 1, 1]],
                     [[0.3, 0.2, 0.1]])
    with no_hang(30):
        assert sim.run(until=100.0) == "completed"
    np.testing.assert_allclose(sim.state["position"], [[(1 + 30) % 5, (1 + 20) % 5, 11 % 5]],
                               atol=1e-12)
    assert sim.summary()["collisions"] == 0 and sim.summary()["events"] == 0


def test_one_particle_between_walls_reflects_exactly():
    sim = simulation(2, {"kind": "walls", "size": [4.0, 3.0]}, [[1, 1]], [[1.0, 0.5]])
    with no_hang(30):
        assert sim.run(until=10.0) == "completed"
    # unfolded: x travels 10 in [0.5, 3.5] (period 6), y travels 5 in [0.5, 2.5] (period 4)
    np.testing.assert_allclose(sim.state["position"], [[2.0, 2.0]], atol=1e-12)
    np.testing.assert_array_equal(sim.state["velocity"], [[-1.0, 0.5]])
    assert sim.summary()["wall_events"] == 5


def test_one_particle_in_an_open_box_ends_in_free_flight():
    sim = simulation(3, {"kind": "open"}, [[1, 1, 1]], [[0.3, 0.2, 0.1]])
    with no_hang(30):
        assert sim.run(events=10) == "free_flight"


@pytest.mark.parametrize("position, velocity", [
    ([[1, 1, 1]], [[0.3, 0.2, 0.1]]),                      # one sphere, periodic
    ([[1, 1, 1], [1, 3, 1]], [[0.3, 0.2, 0.1]] * 2),       # two moving in parallel
])
def test_nothing_to_collide_with_an_event_budget_ends_in_free_flight(position, velocity):
    sim = simulation(3, {"kind": "periodic", "size": [5.0, 5.0, 5.0]}, position, velocity)
    with no_hang(30):
        assert sim.run(events=10) == "free_flight"
    assert math.isfinite(sim.time) and sim.summary()["events"] == 0


def test_one_particle_at_rest_with_an_event_budget_stays_finite():
    sim = simulation(3, {"kind": "periodic", "size": [5.0, 5.0, 5.0]}, [[1, 1, 1]], [[0, 0, 0]])
    with no_hang(10):
        sim.run(events=10)
    assert math.isfinite(sim.time)
    np.testing.assert_array_equal(sim.state["position"], [[1.0, 1.0, 1.0]])


def test_two_particles_head_on_in_open_space():
    sim = simulation(3, {"kind": "open"}, [[0, 0, 0], [3, 0, 0]], [[1, 0, 0], [-1, 0, 0]],
                     log_capacity=10)
    with no_hang(30):
        assert sim.run(events=100) == "free_flight"
    assert sim.collision_log == [(0, 1, 1.0)]
    np.testing.assert_array_equal(sim.state["velocity"], [[-1, 0, 0], [1, 0, 0]])


def test_two_particles_on_a_periodic_ring_collide_every_four_time_units():
    # along x in a 10 x 10 box: first contact at t = 0.5, then through the image every 4
    sim = simulation(2, {"kind": "periodic", "size": [10.0, 10.0]}, [[1, 5], [3, 5]],
                     [[1, 0], [-1, 0]], log_capacity=100)
    with no_hang(30):
        assert sim.run(until=20.0) == "completed"
    times = [t for _, _, t in sim.collision_log]
    np.testing.assert_allclose(times, [0.5, 4.5, 8.5, 12.5, 16.5], rtol=0, atol=1e-12)
    check_sound(sim, energy=4 * EPS, momentum=4 * EPS)


@pytest.mark.parametrize("particles", [
    {"position": [], "velocity": []},
    {"generate": {"n": 0, "packing_fraction": 0.3, "temperature": 1.0}},
])
def test_no_particles_is_a_scene_error(particles):
    box = {"kind": "periodic"} if "generate" in particles else {"kind": "open"}
    with pytest.raises(hsim.SceneError) as info:
        hsim.Simulation({"dimension": 3, "box": box, "particles": particles,
                         "run": {"until": 1.0}})
    assert info.value.path in ("particles.position", "particles.generate.n")
