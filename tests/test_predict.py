"""Contact prediction (hsim.predict) and the boundary kernels it uses (hsim.boundary).

docs/theory.md §1: ``dt = (r² − s²)/(−b + sqrt(b² − v²(r² − s²)))`` for ``b = r·v < 0`` and a
positive discriminant; overlapping-and-approaching collides now, overlapping-and-receding never,
and no time is ever negative.
"""
import math
from decimal import Decimal, getcontext
from fractions import Fraction

import numpy as np
import pytest

import hsim
from hsim import boundary
from hsim.boundary import OPEN, PERIODIC, WALLS
from hsim.predict import (contact_dt, pair_time, pair_time_before, pair_time_within, skip_bound,
                          skip_slack)

INF = math.inf


def two_body(x1, x2, v1, v2, r1=0.5, r2=0.5, t1=0.0, t2=0.0):
    """Arrays for ``pair_time(0, 1, ...)`` from two positions and velocities."""
    pos = np.array([x1, x2], dtype=np.float64)
    vel = np.array([v1, v2], dtype=np.float64)
    return pos, vel, np.array([t1, t2]), np.array([r1, r2])


def open_pair_time(x1, x2, v1, v2, **kw):
    pos, vel, tloc, rad = two_body(x1, x2, v1, v2, **kw)
    d = pos.shape[1]
    return pair_time(0, 1, pos, vel, tloc, rad, np.ones(d), d, OPEN)


def exact_root(r2, b, v2, s2):
    """The smaller root of ``v² t² + 2 b t + (r² − s²) = 0`` for these exact float coefficients.

    The discriminant is formed exactly with fractions; only its square root is rounded, at 60
    significant digits.
    """
    r2, b, v2, s2 = (Fraction(x) for x in (r2, b, v2, s2))
    c = r2 - s2
    disc = b * b - v2 * c
    assert disc > 0
    getcontext().prec = 60
    dec = lambda q: Decimal(q.numerator) / Decimal(q.denominator)
    root = dec(disc).sqrt()
    return float(dec(c) / (dec(-b) + root))  # no cancellation: -b > 0 and root > 0


def textbook(r2, b, v2, s2):
    """The cancelling textbook form ``(−b − sqrt(disc))/v²``."""
    return (-b - math.sqrt(b * b - v2 * (r2 - s2))) / v2


# --- contact_dt: the formula ------------------------------------------------------------------

def test_head_on_three_apart_closing_at_two_touches_at_one():
    # r = 3 x̂, v = -2 x̂, s = 1: r² = 9, b = -6, v² = 4; gap 2 closed at speed 2.
    assert contact_dt(9.0, -6.0, 4.0, 1.0) == 1.0
    assert open_pair_time([0.0], [3.0], [1.0], [-1.0]) == 1.0
    assert open_pair_time([0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.5, 0.0, 0.0],
                          [-1.5, 0.0, 0.0]) == 1.0


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("y0", [0.0, 0.1, 0.5, 0.8, 0.99])
def test_oblique_contact_is_at_x_equal_sqrt_s2_minus_y02(dim, y0):
    """Relative position (x0, y0), relative velocity −v x̂: contact when x = sqrt(s² − y0²)."""
    s, x0, v = 1.0, 5.0, 1.7
    lateral = [y0] if dim == 2 else [0.6 * y0, 0.8 * y0]  # the same offset |y0| in 3D
    t = open_pair_time([1.0] + [0.0] * (dim - 1), [1.0 + x0] + lateral, [0.3] + [0.0] * (dim - 1),
                       [0.3 - v] + [0.0] * (dim - 1))
    expected = (x0 - math.sqrt(s * s - y0 * y0)) / v
    assert t == pytest.approx(expected, rel=1e-14)


def test_nearly_grazing_contact():
    # y0 → s is ill-conditioned (dt depends on sqrt(s² − y0²)), so compare loosely.
    y0, x0 = 0.999999, 5.0
    t = open_pair_time([0.0, 0.0], [x0, y0], [0.0, 0.0], [-1.0, 0.0])
    assert t == pytest.approx(x0 - math.sqrt(1.0 - y0 * y0), rel=1e-11)


@pytest.mark.parametrize("y0", [1.0 + 1e-9, 1.01, 2.0, 50.0])
def test_grazing_miss_never_touches(y0):
    assert open_pair_time([0.0, 0.0], [5.0, y0], [0.0, 0.0], [-1.0, 0.0]) == INF
    assert open_pair_time([0.0, 0.0, 0.0], [5.0, 0.0, y0], [0.0, 0.0, 0.0],
                          [-1.0, 0.0, 0.0]) == INF


def test_exactly_tangential_path_is_no_event():
    # y0 = s: disc = 0 (a touch without impulse), reported as no event.
    assert contact_dt(25.0 + 1.0, -5.0, 1.0, 1.0) == INF
    assert open_pair_time([0.0, 0.0], [5.0, 1.0], [0.0, 0.0], [-1.0, 0.0]) == INF


@pytest.mark.parametrize("v_rel", [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0], [3.0, -2.0]])
def test_receding_or_tangential_motion_is_no_event(v_rel):
    # r = 3 x̂, b = r·v >= 0 in every case.
    assert open_pair_time([0.0, 0.0], [3.0, 0.0], [0.0, 0.0], v_rel) == INF


def test_parallel_motion_is_no_event():
    assert open_pair_time([0.0, 0.0], [0.0, 1.5], [1.0, 2.0], [1.0, 2.0]) == INF


def test_touching_and_approaching_collides_now():
    assert contact_dt(1.0, -1.0, 1.0, 1.0) == 0.0
    assert open_pair_time([0.0], [1.0], [1.0], [-1.0]) == 0.0
    assert open_pair_time([0.0, 0.0], [0.6, 0.8], [0.0, 0.0], [-1.0, 0.0]) == 0.0


@pytest.mark.parametrize("overlap", [1e-16, 1e-15, 1e-12, 1e-3, 0.5])
def test_overlapping_and_approaching_collides_now(overlap):
    x2 = 1.0 - overlap
    assert open_pair_time([0.0], [x2], [0.5], [-0.5]) == 0.0
    assert open_pair_time([0.0, 0.0], [x2, 0.0], [0.0, 0.0], [-1.0, 0.3]) == 0.0


@pytest.mark.parametrize("overlap", [1e-16, 1e-15, 1e-12, 1e-3])
def test_overlapping_and_receding_is_no_event(overlap):
    x2 = 1.0 - overlap
    assert x2 < 1.0
    assert open_pair_time([0.0], [x2], [-0.5], [0.5]) == INF
    assert open_pair_time([0.0, 0.0], [x2, 0.0], [0.0, 0.0], [1e-9, 5.0]) == INF


def test_touching_and_receding_is_no_event():
    assert open_pair_time([0.0], [1.0], [-1.0], [1.0]) == INF


def test_never_a_negative_time():
    rng = np.random.default_rng(11)
    r2 = rng.uniform(0.0, 4.0, 20000)
    s2 = rng.uniform(0.0, 4.0, 20000)
    v2 = rng.uniform(0.0, 4.0, 20000)
    b = rng.uniform(-1.0, 1.0, 20000) * np.sqrt(r2 * v2)  # |b| <= |r||v|
    dts = np.array([contact_dt(*args) for args in zip(r2, b, v2, s2)])
    assert np.all((dts >= 0.0) | np.isinf(dts))
    assert not np.any(np.isnan(dts))
    # and the rules: overlapping approaching pairs collide now, receding ones never
    assert np.all(dts[(r2 <= s2) & (b < 0)] == 0.0)
    assert np.all(np.isinf(dts[b >= 0]))


def test_pair_time_is_absolute_from_the_later_local_time():
    # Particle 0 stored at t=0 at x=0, particle 1 stored at t=2 at x=5 (it was at 7 at t=0).
    # At t0 = 2: 0 is at 2, 1 at 5: gap 2 closing at 2 → contact at t = 3.
    pos, vel, tloc, rad = two_body([0.0], [5.0], [1.0], [-1.0], t2=2.0)
    assert pair_time(0, 1, pos, vel, tloc, rad, np.ones(1), 1, OPEN) == 3.0
    # the same, asked the other way round (j stored earlier than i)
    pos, vel, tloc, rad = two_body([2.0], [7.0], [1.0], [-1.0], t1=2.0)
    assert pair_time(0, 1, pos, vel, tloc, rad, np.ones(1), 1, OPEN) == 3.0


def test_pair_time_uses_the_sum_of_unequal_radii():
    # s = 0.25 + 1.0; gap 3 - 1.25 = 1.75 closed at speed 0.5
    t = open_pair_time([0.0], [3.0], [0.0], [-0.5], r1=0.25, r2=1.0)
    assert t == pytest.approx(3.5, rel=1e-15)


def closing_pair(rng, edge, lo, hi):
    """Two random 3D positions in ``[0, edge)`` and velocities of scale ``10^U(lo, hi)``, the
    second's pushed towards the first, so that most such pairs approach."""
    pos = rng.uniform(0, edge, (2, 3))
    vel = rng.normal(size=(2, 3)) * 10.0 ** rng.uniform(lo, hi)
    vel[1] += (pos[0] - pos[1]) * rng.uniform(0, 2) * np.abs(vel).max()
    return pos, vel


@pytest.mark.parametrize("bc", [OPEN, PERIODIC])
def test_bounded_pair_time_is_pair_time_or_certainly_later(bc):
    """``pair_time_before`` skips the root only for times beyond ``best``, never for a tie.

    Bounds are drawn at, and a few ulp either side of, each pair's true time, and at far
    earlier and later values; local times are large so that ``t0 + dt`` rounds.
    """
    rng = np.random.default_rng(11)
    L = np.full(3, 6.0)
    skipped = kept = 0
    for _ in range(3000):
        pos, vel = closing_pair(rng, 6.0, -6, 3)
        tloc = rng.uniform(0, 1e6, 2) * (rng.random() < 0.5)
        rad = rng.uniform(0.2, 1.0, 2)
        if rng.random() < 0.3:  # head on, nearly touching: the bound c/(−2b) is nearly exact
            rad[:] = 0.5
            gap = 10.0 ** rng.uniform(-16, -4)
            pos[1] = pos[0] + (1.0 + gap) * np.array([1.0, 0.0, 0.0])
            vel[1] = vel[0] - rng.uniform(0.1, 10.0) * np.array([1.0, 0.0, 0.0])
            tloc[1] = tloc[0]
        t = pair_time(0, 1, pos, vel, tloc, rad, L, 3, bc)
        ref = t if t < INF else max(tloc) + rng.exponential()
        for best in (ref, np.nextafter(ref, INF), np.nextafter(ref, -INF), ref * (1 + 1e-13),
                     ref * (1 - 1e-13), ref * 0.5, ref * 2.0 + 1.0, 0.0, INF):
            tb = pair_time_before(0, 1, best, pos, vel, tloc, rad, L, 3, bc)
            if tb == INF and t < INF:
                assert t > best  # skipped: it could neither beat nor tie with best
                skipped += 1
            else:
                assert tb == t  # bit for bit
                kept += t < INF
    assert skipped > 500 and kept > 1000, (skipped, kept)  # both branches were exercised


@pytest.mark.parametrize("bc", [OPEN, PERIODIC])
def test_pair_time_is_the_same_bit_for_bit_asked_either_way_round(bc):
    """Swapping ``i`` and ``j`` negates ``dx`` and ``dv`` exactly, so a particle may ask its
    neighbours in any order and still get the reference engine's ``(lower, higher)`` times."""
    rng = np.random.default_rng(12)
    L = np.full(3, 5.0)
    touching = 0
    for _ in range(2000):
        pos = rng.uniform(0, 5.0, (2, 3))
        vel = rng.normal(size=(2, 3)) * 10.0 ** rng.uniform(-150, 2)  # some underflow in v²
        tloc = rng.uniform(0, 100.0, 2)
        rad = rng.uniform(0.1, 1.0, 2)
        t01 = pair_time(0, 1, pos, vel, tloc, rad, L, 3, bc)
        t10 = pair_time(1, 0, pos, vel, tloc, rad, L, 3, bc)
        assert t01 == t10
        touching += t01 < INF
    assert touching > 100  # 111 of the 2000 pairs touch in the open box


@pytest.mark.parametrize("bc", [OPEN, PERIODIC])
def test_current_form_is_the_same_bits_when_i_is_at_the_later_time(bc):
    """``pair_time_within(..., current=True)``, which does not advance ``i`` and takes its bound
    ``skip_bound`` from the caller, is :func:`pair_time_before` bit for bit whenever
    ``t_i ≥ t_j`` (a particle at its event's time asking its neighbours), including the
    tiny-speed rescue and skipped roots."""
    rng = np.random.default_rng(13)
    L = np.full(3, 5.0)
    touching = skipped = 0
    for _ in range(3000):
        pos, vel = closing_pair(rng, 5.0, -150, 2)
        tloc = np.sort(rng.uniform(0, 1e3, 2))[::-1] * (rng.random() < 0.8)  # t_i ≥ t_j
        rad = rng.uniform(0.1, 1.0, 2)
        t = pair_time(0, 1, pos, vel, tloc, rad, L, 3, bc)
        for best in (INF, t, tloc[0] + rng.exponential()):
            slack = skip_slack(best)
            bound = skip_bound(best, tloc[0], slack)  # as the loop forms it, once per best
            fast = pair_time_within(0, 1, best, slack, bound, pos, vel, tloc, rad, L, 3, bc,
                                    True)
            assert fast == pair_time_before(0, 1, best, pos, vel, tloc, rad, L, 3, bc)
            skipped += fast == INF and t < INF
        touching += t < INF
    assert touching > 300 and skipped > 100, (touching, skipped)


# --- numerical stability near contact --------------------------------------------------------

@pytest.mark.parametrize("gap_exponent", [20, 30, 40, 45, 50])
def test_stable_formula_keeps_every_digit_near_contact(gap_exponent):
    s2, b, v2 = 1.0, -0.7, 1.3  # not dyadic, so that sqrt(disc) must round
    r2 = 1.0 + 2.0 ** -gap_exponent  # r² − s² is exactly 2^-k
    exact = exact_root(r2, b, v2, s2)
    stable = contact_dt(r2, b, v2, s2)
    assert abs(stable - exact) <= 1e-15 * exact
    # The textbook form cancels (−b ≈ sqrt(disc)): about k of its 53 bits are lost.
    assert abs(textbook(r2, b, v2, s2) - exact) > 1e-12 * exact


def test_stable_formula_beats_textbook_on_random_near_contacts():
    rng = np.random.default_rng(5)
    stable_err, textbook_err = [], []
    for _ in range(500):
        s = rng.uniform(0.5, 2.0)
        s2 = s * s
        gap = s * 10.0 ** rng.uniform(-15, -5)
        r2 = (s + gap) ** 2
        if not r2 > s2:
            continue
        v2 = rng.uniform(0.1, 10.0)
        b = -math.sqrt(r2 * v2) * rng.uniform(0.2, 1.0)  # approaching, not grazing
        exact = exact_root(r2, b, v2, s2)
        stable_err.append(abs(contact_dt(r2, b, v2, s2) - exact) / exact)
        textbook_err.append(abs(textbook(r2, b, v2, s2) - exact) / exact)
    assert len(stable_err) > 450
    assert max(stable_err) < 1e-12
    assert max(textbook_err) > 1e-3  # the textbook form loses essentially every digit


# --- periodic boxes --------------------------------------------------------------------------

def test_min_image_and_wrap():
    L = 10.0
    assert boundary.min_image(9.6, L, PERIODIC) == pytest.approx(-0.4, abs=1e-15)
    assert boundary.min_image(-9.6, L, PERIODIC) == pytest.approx(0.4, abs=1e-15)
    assert boundary.min_image(4.9, L, PERIODIC) == 4.9
    assert boundary.min_image(9.6, L, OPEN) == 9.6
    assert boundary.min_image(9.6, L, WALLS) == 9.6
    assert boundary.wrap(10.25, L, PERIODIC) == pytest.approx(0.25, abs=1e-15)
    assert boundary.wrap(-0.25, L, PERIODIC) == 9.75
    assert boundary.wrap(-1e-300, L, PERIODIC) == 0.0  # rounds up to L: folded to 0
    assert 0.0 <= boundary.wrap(-1e-17, L, PERIODIC) < L
    assert boundary.wrap(-0.25, L, OPEN) == -0.25


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_periodic_pair_collides_across_the_boundary(dim):
    """Spheres of radius 0.1 at x = 0.2 and x = L − 0.2 approaching through x = 0."""
    L = np.full(dim, 10.0)
    x1 = [0.2] + [3.0] * (dim - 1)
    x2 = [L[0] - 0.2] + [3.0] * (dim - 1)
    v1 = [-1.0] + [0.0] * (dim - 1)
    v2 = [1.0] + [0.0] * (dim - 1)
    pos, vel, tloc, rad = two_body(x1, x2, v1, v2, r1=0.1, r2=0.1)
    # separation 0.4 across the boundary, contact at 0.2, closing speed 2
    t = pair_time(0, 1, pos, vel, tloc, rad, L, dim, PERIODIC)
    assert t == pytest.approx(0.1, rel=1e-12)
    # without images they are 9.6 apart and receding
    assert pair_time(0, 1, pos, vel, tloc, rad, L, dim, OPEN) == INF
    assert pair_time(1, 0, pos[::-1].copy(), vel[::-1].copy(), tloc, rad, L, dim,
                     PERIODIC) == pytest.approx(0.1, rel=1e-12)


@pytest.mark.parametrize("engine", ["fast", "reference"])
@pytest.mark.parametrize("dim", [1, 2])
def test_periodic_engine_collides_across_the_boundary_and_wraps(engine, dim):
    """Sphere 1 at L − 0.2 chases sphere 0 at 0.2 through the boundary and hits it at t = 0.2.

    Radii 0.1: separation 0.4 across the boundary, gap 0.2, closing speed 2 − 1 = 1. At contact
    sphere 1 has wrapped to 0.2 and sphere 0 is at 0.4; the elastic equal-mass collision swaps the
    velocities, so at t = 0.5 sphere 0 is at 0.4 + 2·0.3 = 1.0 and sphere 1 at 0.2 + 0.3 = 0.5.
    """
    L = 10.0
    lateral = [[]] if dim == 1 else [[5.0], [5.0]]
    scene = {
        "dimension": dim, "box": {"kind": "periodic", "size": [L] * dim},
        "particles": {"position": [[0.2] + lateral[0], [L - 0.2] + lateral[-1]],
                      "velocity": [[1.0] + [0.0] * (dim - 1), [2.0] + [0.0] * (dim - 1)],
                      "radius": 0.1, "mass": 1.0},
        "run": {"until": 0.5},
    }
    sim = hsim.Simulation(scene, engine=engine, log_capacity=10)
    assert sim.run(until=0.5) == "completed"
    (i, j, t), = sim.collision_log
    assert (i, j) == (0, 1)
    assert t == pytest.approx(0.2, rel=1e-12)
    x = sim.state["position"]
    assert np.all((x >= 0.0) & (x < L))
    assert x[0, 0] == pytest.approx(1.0, abs=1e-12)
    assert x[1, 0] == pytest.approx(0.5, abs=1e-12)
    np.testing.assert_array_equal(sim.state["velocity"][:, 0], [2.0, 1.0])


# --- walls -----------------------------------------------------------------------------------

def test_wall_time_and_reflection_kernels():
    L = np.array([10.0, 4.0])
    pos = np.array([[5.0, 2.0]])
    vel = np.array([[2.0, -0.5]])
    rad = np.array([0.5])
    # x: (9.5 − 5)/2 = 2.25; y: (0.5 − 2)/(−0.5) = 3 → the upper x wall (code 1) first
    t, code = boundary.wall_time(0, pos, vel, np.array([1.0]), rad, L, 2)
    assert (t, code) == (3.25, 1)
    vel2 = np.array([[0.0, -0.5]])
    t, code = boundary.wall_time(0, pos, vel2, np.zeros(1), rad, L, 2)
    assert (t, code) == (3.0, 2)  # lower wall of axis 1
    assert boundary.wall_time(0, pos, np.zeros((1, 2)), np.zeros(1), rad, L, 2)[0] == INF
    # touching the wall and moving outward: now; moving inward: the far wall
    touching = np.array([[9.5, 2.0]])
    assert boundary.wall_time(0, touching, vel2 + [1.0, 0.5], np.zeros(1), rad, L, 2) == (0.0, 1)
    assert boundary.wall_time(0, touching, -(vel2 + [1.0, 0.5]), np.zeros(1), rad, L,
                              2) == (9.0, 0)
    v = np.array([[2.0, -0.5]])
    de = boundary.reflect_wall(0, 1, v, np.array([3.0]), 0.6)
    np.testing.assert_array_equal(v, [[-1.2, -0.5]])
    assert de == pytest.approx(0.5 * 3.0 * (1 - 0.36) * 4.0, rel=1e-15)


@pytest.mark.parametrize("speed", [1e-3, 1e-150, 1e-200, 1e-300])
def test_approaching_pairs_get_an_event_however_slow(speed):
    """b² and v²c underflow below ~1e-154: the pair time rescales instead of missing it."""
    pos = np.array([[0.0], [2.0]])
    vel = np.array([[speed], [-speed]])
    t = pair_time(0, 1, pos, vel, np.zeros(2), np.array([0.5, 0.5]), np.ones(1), 1, OPEN)
    assert t == pytest.approx(0.5 / speed, rel=1e-15)
