"""The outcome step on its own (hsim.outcome.fragment, no engine): thousands of random impacts
in every regime keep mass, linear momentum and total angular momentum (orbital + spin, the
debris included) to round-off, and no piece overlaps anything when it is made."""
import math

import numpy as np
import pytest

from hsim import laws
from hsim.laws import leinhardt_stewart as ls
from hsim.laws import threshold as th
from hsim.outcome import OutcomeRule, ParticleView, _rigid_rotation, fragment

Q = 0.4  # I = q m R²


def cross(a, b):
    pa, pb = np.zeros((len(a), 3)), np.zeros((len(b), 3))
    pa[:, :a.shape[1]], pb[:, :b.shape[1]] = a, b
    return np.cross(pa, pb)


def impact(rng, dim, G, v_scale, neighbours=True):
    """A touching pair (rows 0, 1) at a random speed and angle, with spin, among a lattice of
    neighbours that overlap nothing."""
    R = np.array([1.0, rng.uniform(0.15, 1.0)])
    m = R ** 3 * rng.uniform(1, 4, 2)
    n = rng.normal(size=dim)
    n /= np.linalg.norm(n)
    centre = rng.normal(size=dim) * 5
    pos = np.array([centre, centre + R.sum() * n])
    t = rng.normal(size=dim)
    t -= (t @ n) * n
    t /= np.linalg.norm(t)
    th_ = rng.uniform(0, math.pi / 2)
    w = v_scale * rng.uniform(0.5, 10) * (-math.cos(th_) * n + math.sin(th_) * t)
    vel = np.array([np.zeros(dim), w]) + rng.normal(size=dim)
    spin = rng.normal(size=(2, 3)) * 0.2
    if dim == 2:
        spin[:, :2] = 0.0
    if neighbours:
        grid = np.indices((3,) * dim).reshape(dim, -1).T - 1.0
        op = centre + grid * 4.5 + rng.uniform(-0.2, 0.2, dim)
        orad = np.full(len(op), 0.6)
        gap = np.linalg.norm(pos[:, None] - op[None], axis=2) - R[:, None] - orad[None]
        ok = np.all(gap > 0, axis=0)
        op, orad = op[ok], orad[ok]
    else:
        op, orad = np.zeros((0, dim)), np.zeros(0)
    P = np.vstack([pos, op])
    return ParticleView(P, np.vstack([vel, np.zeros((len(op), dim))]),
                        np.concatenate([R, orad]), np.concatenate([m, orad ** 3]),
                        np.vstack([spin, np.zeros((len(op), 3))]), np.zeros(dim), False, Q, G)


def totals(mass, pos, vel, rad, spin):
    p = (mass[:, None] * vel).sum(axis=0)
    L = (mass[:, None] * cross(pos, vel)).sum(axis=0)
    L += ((Q * mass * rad ** 2)[:, None] * spin).sum(axis=0)
    return float(mass.sum()), p, L


def check(pv, pr):
    rows = pr.parents
    m0, p0, L0 = totals(pv.mass[rows], pv.pos[rows], pv.vel[rows], pv.rad[rows], pv.spin[rows])
    m1, p1, L1 = totals(pr.mass, pr.position, pr.velocity, pr.radius, pr.spin)
    dim = pv.pos.shape[1]
    m1 += pr.debris_mass
    p1 = p1 + pr.debris_momentum[:dim]
    L1 = L1 + pr.debris_angular_momentum
    pscale = float(np.sum(pv.mass[rows] * np.linalg.norm(pv.vel[rows], axis=1)))
    Lscale = pscale * float(np.max(np.linalg.norm(pv.pos[rows], axis=1)) + pv.rad[rows].sum())
    Lscale += float(np.sum(Q * pv.mass[rows] * pv.rad[rows] ** 2
                           * np.linalg.norm(pv.spin[rows], axis=1)))
    assert abs(m1 - m0) <= 4e-16 * m0
    assert np.max(np.abs(p1 - p0)) <= 1e-14 * pscale
    assert np.max(np.abs(L1 - L0)) <= 1e-14 * Lscale
    others = np.setdiff1d(np.arange(len(pv.pos)), rows)
    allp = np.vstack([pv.pos[others], pr.position])
    allr = np.concatenate([pv.rad[others], pr.radius])
    d = np.linalg.norm(allp[:, None] - allp[None], axis=2)
    np.fill_diagonal(d, np.inf)
    # a bounce leaves the pair where it was, touching (to the round-off of its contact time)
    slack = 1.0 - 1e-12 if pr.keeps_ids else 1.0
    assert np.all(d >= slack * (allr[:, None] + allr[None]))
    assert np.all(pr.mass > 0) and pr.debris_mass >= 0


def checked_impacts(rng, rule, count, dim, G, v_scale):
    """``count`` random impacts under ``rule``, each checked (:func:`check`): the regimes seen,
    the impacts that broke the pair (neither kept whole nor merged) and those of them that
    gained kinetic energy."""
    seen, broken, gained = set(), 0, 0
    for _ in range(count):
        pv = impact(rng, dim, G, v_scale)
        pr = fragment(0, 1, pv, rule)
        check(pv, pr)
        seen.add(pr.regime)
        if not pr.keeps_ids and pr.regime != laws.MERGE:
            broken += 1
            gained += pr.kinetic_lost < 0
    return seen, broken, gained


@pytest.mark.parametrize("dim", [2, 3])
def test_leinhardt_stewart_impacts_keep_mass_momentum_and_angular_momentum(dim):
    rng = np.random.default_rng(11 + dim)
    rule = OutcomeRule("leinhardt_stewart", ls.Params(), 2e-3, 8, 1.1)
    seen, broken, gained = checked_impacts(rng, rule, 1200, dim, 1.0, math.sqrt(2.0 * 5.0 / 1.5))
    assert seen == {laws.MERGE, laws.PARTIAL_ACCRETION, laws.HIT_AND_RUN, laws.EROSION,
                    laws.SUPERCATASTROPHIC}
    assert gained <= 0.01 * broken  # see test_the_pieces_carry_the_residual_at_least_energy


@pytest.mark.parametrize("dim", [2, 3])
def test_threshold_impacts_keep_mass_momentum_and_angular_momentum(dim):
    rng = np.random.default_rng(5 + dim)
    rule = OutcomeRule("threshold", th.Params(q_bounce=0.5, q_crater=3.0, q_fragment=10.0,
                                              e=0.3, e_t=0.5), 1e-2, 6, 1.1, ejection_speed=0.5)
    seen, broken, gained = checked_impacts(rng, rule, 800, dim, None, 3.0)
    assert seen == {laws.MERGE, laws.BOUNCE, laws.CRATER, laws.FRAGMENT}
    assert gained <= 0.01 * broken  # see test_the_pieces_carry_the_residual_at_least_energy


def test_pieces_below_the_minimum_mass_are_debris_moving_with_the_centre_of_mass():
    rng = np.random.default_rng(2)
    big = OutcomeRule("leinhardt_stewart", ls.Params(), 1e9, 8, 1.1)
    for _ in range(50):
        pv = impact(rng, 3, 1.0, 20.0, neighbours=False)
        pr = fragment(0, 1, pv, big)
        if pr.regime in (laws.EROSION, laws.SUPERCATASTROPHIC, laws.PARTIAL_ACCRETION):
            M = pv.mass[:2].sum()
            V = (pv.mass[:2, None] * pv.vel[:2]).sum(axis=0) / M
            assert len(pr.mass) == 1 and pr.debris_mass == pytest.approx(M - pr.mass[0],
                                                                        rel=1e-15)
            np.testing.assert_allclose(pr.debris_momentum, pr.debris_mass * V, rtol=1e-15)
            check(pv, pr)


def test_fragments_leave_the_largest_remnant_faster_than_their_escape_speed():
    """Radially, at the rule's multiple of their mutual escape speed."""
    rng = np.random.default_rng(4)
    rule = OutcomeRule("leinhardt_stewart", ls.Params(), 1e-4, 8, 1.1)
    n = 0
    for _ in range(300):
        pv = impact(rng, 3, 1.0, 30.0, neighbours=False)
        pr = fragment(0, 1, pv, rule)
        if pr.keeps_ids:  # a hit-and-run that leaves both whole: no fragments
            continue
        for k in range(1, len(pr.mass)):
            r = pr.position[k] - pr.position[0]
            u = pr.velocity[k] - pr.velocity[0]
            d = np.linalg.norm(r)
            v_esc = math.sqrt(2.0 * (pr.mass[0] + pr.mass[k]) / d)
            # the common rotation adds ω × r to u, normal to r: the radial speed is kept to
            # the round-off of the velocities it is the difference of
            scale = np.abs(pr.velocity[[0, k]]).max()
            assert abs(u @ r / d - 1.1 * v_esc) <= 1e-13 * scale + 1e-12 * v_esc
            n += 1
    assert n > 100


def test_a_hit_and_run_that_leaves_the_projectile_whole_is_an_elastic_graze():
    # LS2012 §4.4: grazing (b > R_t/(R_t + R_p)) below the erosion energy, and the reverse
    # impact too weak to erode the projectile: both bodies run on, with their ids
    rng = np.random.default_rng(9)
    rule = OutcomeRule("leinhardt_stewart", ls.Params(), 1e-4, 8, 1.1)
    n = 0
    for _ in range(400):
        pv = impact(rng, 3, 1.0, 2.0, neighbours=False)
        pr = fragment(0, 1, pv, rule)
        if not pr.keeps_ids:
            continue
        n += 1
        assert pr.regime == laws.HIT_AND_RUN and pr.parents.tolist() == [0, 1]
        np.testing.assert_array_equal(pr.mass, pv.mass[:2])
        np.testing.assert_array_equal(pr.radius, pv.rad[:2])
        d = pv.pos[1] - pv.pos[0]
        nrm = d / np.linalg.norm(d)
        w0, w1 = pv.vel[1] - pv.vel[0], pr.velocity[1] - pr.velocity[0]
        assert w1 @ nrm == pytest.approx(-(w0 @ nrm), rel=1e-9)  # the normal motion reversed
        np.testing.assert_allclose(w1 - (w1 @ nrm) * nrm, w0 - (w0 @ nrm) * nrm, rtol=1e-12,
                                   atol=1e-12)  # the tangential one kept
        np.testing.assert_array_equal(pr.spin, pv.spin[:2])  # smooth: no torque
        k0 = 0.5 * float(np.sum(pv.mass[:2] * np.sum(pv.vel[:2] ** 2, axis=1)))
        assert abs(pr.kinetic_lost) <= 1e-13 * k0
        check(pv, pr)
    assert n >= 10


@pytest.mark.parametrize("dim", [2, 3])
def test_the_pieces_carry_the_residual_at_least_energy(dim):
    """The angular momentum the pieces' radial motion does not carry is a rigid rotation of
    all of them, ``I_tot ω = L``: it adds no momentum, carries exactly ``L``, and costs
    ``½ ω·L``, the least of any motion that carries ``L`` (perturbing ``ω`` or moving the
    spin elsewhere costs more). Putting it all in the largest remnant's spin, as a compact
    sphere, made 10–17 % of the fragmenting impacts of the tests above gain kinetic energy, by
    up to 3× the impact's; the rigid rotation leaves at most 0.5 % of them gaining (within
    the 1 % they assert), where one or two pieces sit close together."""
    rng = np.random.default_rng(3 + dim)
    for _ in range(200):
        n = int(rng.integers(1, 7))
        m = rng.uniform(0.1, 2.0, n)
        inertia = Q * m * rng.uniform(0.2, 1.0, n) ** 2
        offsets = rng.normal(size=(n, dim)) * 2.0
        L = np.zeros(3)
        if dim == 2:
            L[2] = rng.normal()
        else:
            L[:] = rng.normal(size=3)
        omega, r = _rigid_rotation(L, m, inertia, offsets)
        u = np.cross(np.broadcast_to(omega, (n, 3)), r)
        np.testing.assert_allclose((m[:, None] * u).sum(axis=0), 0.0, atol=1e-13)
        carried = (m[:, None] * np.cross(r, u)).sum(axis=0) + inertia.sum() * omega
        np.testing.assert_allclose(carried, L, atol=1e-13 * (1 + np.abs(L).max()))
        energy = 0.5 * float(np.sum(m * np.sum(u * u, axis=1)) + inertia.sum() * omega @ omega)
        assert energy == pytest.approx(0.5 * float(omega @ L), rel=1e-12)
        assert energy <= 0.5 * float(L @ L) / inertia[0] * (1 + 1e-12)  # all in one spin
        if dim == 3 and n > 1:  # any other rigid rotation that carries L: a spin makes up
            other = omega + rng.normal(size=3) * 0.1
            uo = np.cross(np.broadcast_to(other, (n, 3)), r)
            rest = L - (m[:, None] * np.cross(r, uo)).sum(axis=0) - inertia[1:].sum() * other
            eo = 0.5 * float(np.sum(m * np.sum(uo * uo, axis=1))
                             + inertia[1:].sum() * other @ other + rest @ rest / inertia[0])
            assert energy <= eo * (1 + 1e-12)
