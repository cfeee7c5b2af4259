"""Rigid aggregates and ballistic growth (hsim.aggregates).

docs/theory.md §6 and the module docstrings of :mod:`hsim.aggregates.rigid`,
:mod:`~hsim.aggregates.contact` and :mod:`~hsim.aggregates.growth`:

- a torque-free rigid body obeys Euler's equations. For ``I1 < I2 < I3`` and ``M² > 2 E I2`` the
  body-frame spin is Landau & Lifshitz's (Mechanics §37) Jacobi-elliptic solution, and the line
  of nodes precesses about ``L`` at ``φ̇ = M (L1²/I1 + L2²/I2)/(L1² + L2²)``. A symmetric top's
  spin turns about its figure axis at ``Ω = (I3 − I1) ω3 / I1`` in the body and its figure axis
  about ``L`` at ``M/I1``;
- sticking conserves mass, momentum and total angular momentum, and the merged spin is
  ``I⁻¹ L``; bouncing with the inverse-inertia impulse law conserves momentum and angular
  momentum and sets ``u_n' = −e u_n`` (smooth: a normal impulse; rough: also ``u_t' = e_t u_t``);
- conservative advancement never lets spinning aggregates interpenetrate;
- BPCA in 2D has ``D = 2`` (docs/theory.md §6).
"""
import math

import numpy as np
import pytest

from hsim.aggregates import (RigidBody, bcca, bounce, bpca, first_contact, fit_fractal,
                             growth_ensemble, merge, min_gap, radius_of_gyration)
from hsim.aggregates import ballistic
from hsim.aggregates.rotation import sym_eigen3

EULER_TOL = 2e-12        # body-frame spin vs the exact solution, relative, 5 periods (2.3e-13)
ENERGY_TOL = 1e-13       # relative energy drift of a free triaxial body (measured ≤ 6.3e-15)
CONSERVATION_TOL = 1e-13  # momentum / angular momentum, relative to the largest term (≤ 4e-16)
OVERLAP_TOL = 1e-9       # largest overlap between aggregates, in monomer radii (1.1e-12)
N_ENC = 10_000           # random encounters of spinning aggregates


def random_quaternion(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def reoriented(body, q):
    """A copy of ``body`` with orientation ``q`` (its members rigidly turned)."""
    b = body.copy()
    b.quaternion = np.array(q, dtype=float)
    return b


def member_inertia(x, radii, masses, kappa):
    """Inertia tensor of solid spheres at world positions ``x`` (``(n, 3)``) about their centre of
    mass, computed here from scratch."""
    com = (masses[:, None] * x).sum(axis=0) / masses.sum()
    d = x - com
    I = np.zeros((3, 3))
    for di, m, r in zip(d, masses, radii):
        I += kappa * m * r * r * np.eye(3) + m * (di @ di * np.eye(3) - np.outer(di, di))
    return I, com


TRIAXIAL = np.array([[0, 0, 0], [2.0, 0, 0], [2, 2.0, 0], [2, 2, 2.0], [4, 2, 2.0]])


# --- free rotation -----------------------------------------------------------------------------

def landau_setup(body, L1=1.0, factor=2.0):
    """Body-frame ``L_b = (L1, 0, L3)`` with ``M² > 2 E I2`` and the constants of the solution."""
    I1, I2, I3 = body.inertia
    L3 = factor * math.sqrt(L1 ** 2 * (I2 - I1) / I1 * I3 / (I3 - I2))
    Lb = np.array([L1, 0.0, L3])
    M2 = Lb @ Lb
    E2 = np.sum(Lb ** 2 / body.inertia)  # 2E
    assert M2 > E2 * I2
    lam = math.sqrt((I3 - I2) * (M2 - E2 * I1) / (I1 * I2 * I3))
    k2 = (I2 - I1) * (E2 * I3 - M2) / ((I3 - I2) * (M2 - E2 * I1))
    amp = np.array([math.sqrt((E2 * I3 - M2) / (I1 * (I3 - I1))),
                    math.sqrt((E2 * I3 - M2) / (I2 * (I3 - I2))),
                    math.sqrt((M2 - E2 * I1) / (I3 * (I3 - I1)))])
    return Lb, lam, k2, amp


def node_angle(body, ex, ey):
    """Precession angle ``φ`` of the body's third axis about ``L`` (ZXZ Euler angles in the
    world frame ``(ex, ey, L̂)``)."""
    e3 = body.rotation_matrix()[:, 2]
    return math.atan2(e3 @ ex, -(e3 @ ey))


def test_free_triaxial_aggregate_follows_the_exact_euler_solution():
    """ω_b(t) against Landau's cn/sn/dn solution and φ(t) against its quadrature, 5 periods."""
    special = pytest.importorskip("scipy.special")
    integrate = pytest.importorskip("scipy.integrate")
    body = RigidBody.from_spheres(TRIAXIAL, radii=1.0)
    I = body.inertia
    assert I[0] < I[1] < I[2]
    Lb0, lam, k2, amp = landau_setup(body)
    body.angular_momentum = body.rotation_matrix() @ Lb0
    L = body.angular_momentum.copy()
    M = np.linalg.norm(L)
    Lhat = L / M
    ex = np.cross(Lhat, [0.3, -0.5, 0.8])
    ex /= np.linalg.norm(ex)
    ey = np.cross(Lhat, ex)
    period = 4 * special.ellipk(k2) / lam

    def exact_Lb(t):
        sn, cn, dn, _ = special.ellipj(lam * t, k2)
        return I * amp * np.array([cn, sn, dn])

    def phidot(t):
        L1, L2, _ = exact_Lb(t)
        return M * (L1 ** 2 / I[0] + L2 ** 2 / I[1]) / (L1 ** 2 + L2 ** 2)

    E0 = body.rotational_energy()
    phi0 = node_angle(body, ex, ey)
    times = np.linspace(0.0, 5 * period, 101)
    spin_err = phi_err = 0.0
    phi_prev, unwrapped, phi_exact = phi0, phi0, phi0
    for t0, t1 in zip(times[:-1], times[1:]):
        body.advance(t1 - t0)
        wb = body.rotation_matrix().T @ body.angular_momentum / I
        exact = exact_Lb(t1) / I
        spin_err = max(spin_err, np.max(np.abs(wb - exact)) / np.linalg.norm(exact))
        phi = node_angle(body, ex, ey)
        unwrapped += (phi - phi_prev + math.pi) % (2 * math.pi) - math.pi
        phi_prev = phi
        phi_exact += integrate.quad(phidot, t0, t1, epsabs=1e-13, epsrel=1e-13, limit=200)[0]
        phi_err = max(phi_err, abs(unwrapped - phi_exact))
    e_err = abs(body.rotational_energy() / E0 - 1)
    print(f"\ntriaxial I={I}: period {period:.4f}; over 5 periods max |ω_b − exact|/|ω| = "
          f"{spin_err:.2e}, max |φ − exact| = {phi_err:.2e} rad, |ΔE/E| = {e_err:.2e}, "
          f"|ΔL| = {np.max(np.abs(body.angular_momentum - L)):.1e}")
    assert spin_err < EULER_TOL
    assert phi_err < EULER_TOL * 10
    assert e_err < ENERGY_TOL
    assert np.array_equal(body.angular_momentum, L)  # world L is an exact invariant


def test_free_rotation_energy_over_a_thousand_radians():
    rng = np.random.default_rng(3)
    body = RigidBody.from_spheres(TRIAXIAL, radii=1.0, spin=rng.normal(size=3))
    E0 = body.rotational_energy()
    wmax = math.sqrt(2 * E0 / body.inertia[0])
    worst = 0.0
    for _ in range(100):
        body.advance(10.0 / wmax * (1 + rng.random()))
        worst = max(worst, abs(body.rotational_energy() / E0 - 1))
    print(f"\n|ΔE/E| over ~1500 rad in 100 flights: {worst:.2e}")
    assert worst < ENERGY_TOL


def test_free_rotation_is_time_reversible_and_splits_consistently():
    """Forward then back returns to the start; one long flight equals many short ones."""
    rng = np.random.default_rng(4)
    body = RigidBody.from_spheres(TRIAXIAL, radii=1.0, spin=rng.normal(size=3) * 2)
    q0 = body.quaternion.copy()
    one = body.copy()
    one.advance(7.3)
    many = body.copy()
    for _ in range(73):
        many.advance(0.1)
    body.advance(7.3)
    body.advance(-7.3)
    assert np.allclose(body.quaternion, q0, atol=1e-12)
    assert np.allclose(np.abs(one.quaternion @ many.quaternion), 1.0, atol=1e-12)


@pytest.mark.parametrize("shape", ["prolate", "oblate"])
def test_symmetric_top_against_its_exact_solution(shape):
    """A chain of 3 spheres (I1 < I2 = I3) or a square of 4 (I1 = I2 < I3): exact symmetry.

    ``(a, b, s)`` cyclic with ``s`` the figure axis: ``ω_a + i ω_b`` turns as ``e^{iΩt}``,
    ``ω_s`` is constant, and the figure axis turns about ``L`` by ``M t/I1``."""
    if shape == "prolate":  # 3 in a row: the long axis has the smallest moment
        x = np.array([[-2.0, 0, 0], [0, 0, 0], [2.0, 0, 0]])
    else:  # a square: the normal has the largest moment
        x = np.array([[1.0, 1, 0], [-1, 1, 0], [-1, -1, 0], [1, -1, 0]])
    body = RigidBody.from_spheres(x, radii=1.0)
    I = body.inertia
    sym = 0 if shape == "prolate" else 2  # the figure axis
    others = [k for k in range(3) if k != sym]
    assert I[others[0]] == I[others[1]]
    I1, I3 = I[others[0]], I[sym]
    rng = np.random.default_rng(5)
    Lb0 = rng.normal(size=3)
    R0 = body.rotation_matrix()
    body.angular_momentum = R0 @ Lb0
    L = body.angular_momentum
    M = np.linalg.norm(L)
    w3 = Lb0[sym] / I3
    Omega = (I3 - I1) * w3 / I1  # body-frame precession rate of ω about the figure axis
    t = 13.7
    steps = body.advance(t)
    assert steps == 1  # exact flow, one step of any length
    wb = body.rotation_matrix().T @ L / I
    w_perp0 = Lb0[others] / I1
    a, b = others  # (a, b, sym) is cyclic for sym = 0 and sym = 2
    ca, sa = math.cos(Omega * t), math.sin(Omega * t)
    expect = np.empty(3)
    expect[sym] = w3
    expect[a] = ca * w_perp0[0] - sa * w_perp0[1]
    expect[b] = sa * w_perp0[0] + ca * w_perp0[1]
    # figure axis: constant angle to L, precessing about L at M/I1
    e_sym0 = R0[:, sym]
    e_sym = body.rotation_matrix()[:, sym]
    Lhat = L / M
    beta = M / I1 * t
    rot = (math.cos(beta) * e_sym0 + math.sin(beta) * np.cross(Lhat, e_sym0)
           + (1 - math.cos(beta)) * (Lhat @ e_sym0) * Lhat)
    err_w = np.max(np.abs(wb - expect)) / np.linalg.norm(expect)
    err_axis = np.max(np.abs(e_sym - rot))
    print(f"\n{shape} top: |ω_b − exact|/|ω| = {err_w:.1e}, figure axis error {err_axis:.1e}")
    assert err_w < 1e-14  # the exact flow: round-off only (measured ≤ 4e-16)
    assert err_axis < 1e-14


def test_planar_body_turns_rigidly_at_its_spin():
    x = np.array([[0.0, 0], [2, 0], [2, 2], [5, 1]])
    body = RigidBody.from_spheres(x, radii=1.0, velocity=[0.3, -0.1], spin=0.7)
    assert body.angular_momentum[:2].tolist() == [0.0, 0.0]
    x0 = body.member_positions() - body.position[:2]
    body.advance(3.0)
    c, s = math.cos(2.1), math.sin(2.1)
    expect = x0 @ np.array([[c, s], [-s, c]]) + body.position[:2]
    assert np.allclose(body.member_positions(), expect, atol=1e-13)
    assert np.allclose(body.position[:2], x.mean(axis=0) + 3.0 * np.array([0.3, -0.1]))
    assert body.offsets[:, 2].tolist() == [0.0] * 4


def test_jacobi_eigensolver_matches_numpy():
    rng = np.random.default_rng(6)
    for _ in range(200):
        A = rng.normal(size=(3, 3))
        A = A @ A.T + 0.1 * np.eye(3)
        lam = np.empty(3)
        V = np.empty((3, 3))
        sym_eigen3(A, lam, V)
        assert np.allclose(lam, np.linalg.eigvalsh(A), rtol=1e-13, atol=1e-13)
        assert np.allclose(V @ np.diag(lam) @ V.T, A, atol=1e-13 * np.abs(A).max())
        assert np.linalg.det(V) == pytest.approx(1.0, abs=1e-13)


# --- sticking ----------------------------------------------------------------------------------

def random_body(rng, dim, n=None, offset=0.0):
    n = n if n is not None else int(rng.integers(1, 8))
    x = bpca(n, dim, a=0.5, seed=int(rng.integers(1 << 30))) + offset
    spin = rng.normal(size=3) if dim == 3 else float(rng.normal())
    return RigidBody.from_spheres(x, radii=0.5, masses=rng.uniform(0.5, 2.0, n),
                                  velocity=rng.normal(size=dim), spin=spin)


@pytest.mark.parametrize("dim", [2, 3])
def test_sticking_conserves_mass_momentum_and_angular_momentum(dim):
    rng = np.random.default_rng(7 + dim)
    worst_p = worst_l = worst_spin = 0.0
    for trial in range(100):
        a = random_body(rng, dim)
        b = random_body(rng, dim)
        # bring b into contact with a along a straight line (no spin while placing)
        u = rng.normal(size=dim)
        u /= np.linalg.norm(u)
        b = RigidBody.from_spheres(b.member_positions() - b.position[:dim] + a.position[:dim]
                                   - u * (a.bounding_radius() + b.bounding_radius() + 1)
                                   + (rng.random() - 0.5) * 0.5, radii=b.radii,
                                   masses=b.masses, velocity=u)
        still = RigidBody.from_spheres(a.member_positions(), radii=a.radii, masses=a.masses)
        c = first_contact(still, b)
        if c is None:
            continue
        b.advance(c.dt)
        b.velocity = rng.normal(size=3) * (np.arange(3) < dim)
        b.angular_momentum = (rng.normal(size=3) if dim == 3 else
                              np.array([0.0, 0.0, rng.normal()]))
        origin = rng.normal(size=3) * 50 * (np.arange(3) < dim)
        P0 = a.momentum() + b.momentum()
        L0 = a.total_angular_momentum(origin[:dim]) + b.total_angular_momentum(origin[:dim])
        scale_p = a.mass * np.linalg.norm(a.velocity) + b.mass * np.linalg.norm(b.velocity)
        scale_l = sum(np.linalg.norm(x.angular_momentum) + x.mass * np.linalg.norm(
            x.position - origin) * np.linalg.norm(x.velocity) for x in (a, b))
        xa, xb = a.member_positions(), b.member_positions()
        merged, lost = merge(a, b, c)
        assert merged.mass == pytest.approx(a.mass + b.mass, rel=1e-15)
        assert np.allclose(merged.member_positions(), np.vstack([xa, xb]), atol=1e-12)
        worst_p = max(worst_p, np.max(np.abs(merged.momentum() - P0)) / scale_p)
        L1 = merged.total_angular_momentum(origin[:dim])
        worst_l = max(worst_l, np.max(np.abs(L1 - L0)) / scale_l)
        # the spin is I⁻¹ L, with I rebuilt here from the member spheres
        x3 = np.zeros((merged.n_members, 3))
        x3[:, :dim] = merged.member_positions()
        kappa = 0.4 if dim == 3 else 0.5
        I, com = member_inertia(x3, merged.radii, merged.masses, kappa)
        assert np.allclose(com, merged.position, atol=1e-12)
        L_com = (a.total_angular_momentum(com[:dim]) + b.total_angular_momentum(com[:dim]))
        worst_spin = max(worst_spin, np.max(np.abs(I @ merged.spin() - L_com)) / scale_l)
        assert lost >= -1e-12 * (a.kinetic_energy() + b.kinetic_energy())
        if dim == 2:
            assert merged.angular_momentum[:2].tolist() == [0.0, 0.0]
            assert merged.offsets[:, 2].tolist() == [0.0] * merged.n_members
    print(f"\nmerge {dim}D: |ΔP| {worst_p:.1e}, |ΔL| {worst_l:.1e}, |Iω − L| {worst_spin:.1e} "
          "(relative)")
    assert worst_p < CONSERVATION_TOL
    assert worst_l < CONSERVATION_TOL
    assert worst_spin < CONSERVATION_TOL


def test_merge_refuses_bodies_that_do_not_touch():
    a = RigidBody.from_spheres([[0.0, 0, 0]], radii=0.5)
    b = RigidBody.from_spheres([[3.0, 0, 0]], radii=0.5, velocity=[-1, 0, 0])
    c = first_contact(a, b)
    with pytest.raises(ValueError, match="contact: .*expected touching members"):
        merge(a, b, c)


# --- bouncing ----------------------------------------------------------------------------------

def touching_pair(rng, dim):
    """Two random aggregates touching at one member pair, with random velocities and spins."""
    while True:
        a = random_body(rng, dim, n=int(rng.integers(2, 9)))
        b = random_body(rng, dim, n=int(rng.integers(2, 9)))
        u = rng.normal(size=dim)
        u /= np.linalg.norm(u)
        ra, rb = a.bounding_radius(), b.bounding_radius()
        shift = rng.normal(size=dim) * 0.3 * min(ra, rb)
        still_a = RigidBody.from_spheres(a.member_positions(), radii=a.radii, masses=a.masses)
        moving = RigidBody.from_spheres(b.member_positions() - b.position[:dim] + shift
                                        + a.position[:dim] - u * (ra + rb + 1), radii=b.radii,
                                        masses=b.masses, velocity=u)
        c = first_contact(still_a, moving)
        if c is not None:
            break
    moving.advance(c.dt)
    for body, src in ((still_a, a), (moving, b)):
        body.velocity = src.velocity.copy()
        body.angular_momentum = src.angular_momentum.copy()
    return still_a, moving, c


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("e, e_t", [(1.0, None), (0.5, None), (0.0, None), (0.8, 0.3), (1.0, -1.0)])
def test_bounce_conserves_momentum_and_sets_the_restitution(dim, e, e_t):
    """Smooth (``e_t=None``): normal impulse, ``u_n' = −e u_n``; rough: also ``u_t' = e_t u_t``.
    Elastic smooth and elastic perfectly rough contacts conserve energy."""
    from hsim.aggregates.contact import contact_geometry
    rng = np.random.default_rng(int(10 * e + 3 * (e_t or 0) + dim + 20))
    worst_p = worst_l = worst_n = worst_t = worst_e = 0.0
    bounced = 0
    for _ in range(40):
        a, b, c = touching_pair(rng, dim)
        P, n = contact_geometry(a, b, c)

        def contact_velocity():
            return ((b.velocity + np.cross(b.spin(), P - b.position))
                    - (a.velocity + np.cross(a.spin(), P - a.position)))

        u0 = contact_velocity()
        if u0 @ n >= 0:  # make it approach: reverse the relative motion
            for x in (a, b):
                x.velocity = -x.velocity
                x.angular_momentum = -x.angular_momentum
            u0 = contact_velocity()
        origin = rng.normal(size=3) * 30 * (np.arange(3) < dim)
        P0 = a.momentum() + b.momentum()
        L0 = a.total_angular_momentum(origin[:dim]) + b.total_angular_momentum(origin[:dim])
        scale_p = a.mass * np.linalg.norm(a.velocity) + b.mass * np.linalg.norm(b.velocity)
        scale_l = sum(np.linalg.norm(x.angular_momentum) + x.mass * np.linalg.norm(
            x.position - origin) * np.linalg.norm(x.velocity) for x in (a, b))
        E0 = a.kinetic_energy() + b.kinetic_energy()
        pb0 = b.mass * b.velocity.copy()
        lost, un = bounce(a, b, c, e, e_t)
        bounced += 1
        assert un == pytest.approx(u0 @ n, rel=1e-12)
        u1 = contact_velocity()
        worst_p = max(worst_p, np.max(np.abs(a.momentum() + b.momentum() - P0)) / scale_p)
        L1 = a.total_angular_momentum(origin[:dim]) + b.total_angular_momentum(origin[:dim])
        worst_l = max(worst_l, np.max(np.abs(L1 - L0)) / scale_l)
        un0 = u0 @ n
        worst_n = max(worst_n, abs(u1 @ n + e * un0) / np.linalg.norm(u0))
        if e_t is None:  # smooth: the impulse is normal
            J = b.mass * b.velocity - pb0
            worst_t = max(worst_t, np.linalg.norm(J - (J @ n) * n) / scale_p)
        else:
            ut0 = u0 - un0 * n
            ut1 = u1 - (u1 @ n) * n
            worst_t = max(worst_t, np.max(np.abs(ut1 - e_t * ut0)) / np.linalg.norm(u0))
        E1 = a.kinetic_energy() + b.kinetic_energy()
        assert lost == pytest.approx(E0 - E1, abs=1e-12 * E0)
        if e_t is None or e_t == -1.0:
            assert lost >= -1e-12 * E0
        if e == 1.0 and e_t in (None, -1.0):
            worst_e = max(worst_e, abs(E1 / E0 - 1))
    print(f"\nbounce {dim}D e={e} e_t={e_t}: |ΔP| {worst_p:.1e}, |ΔL| {worst_l:.1e}, "
          f"u_n' + e u_n {worst_n:.1e}, tangential {worst_t:.1e}, |ΔE/E| {worst_e:.1e}")
    assert bounced == 40
    assert worst_p < CONSERVATION_TOL
    assert worst_l < CONSERVATION_TOL
    assert worst_n < 1e-12
    assert worst_t < 1e-12
    assert worst_e < 1e-13


# --- spinning aggregates never interpenetrate ----------------------------------------------------

def aggregate_pool(rng, count=60):
    pool = []
    for k in range(count):
        n = int(rng.integers(3, 21))
        x = bpca(n, 3, a=0.5, seed=k) if k % 2 else bcca(1 << int(rng.integers(2, 5)), 3,
                                                         a=0.5, seed=k)
        pool.append(RigidBody.from_spheres(x, radii=0.5))
    return pool


def gap_of(a, b):
    return min_gap(a.position, a.quaternion, a.offsets, a.radii,
                   b.position, b.quaternion, b.offsets, b.radii)[0]


def test_spinning_aggregates_never_interpenetrate():
    """10^4 random encounters of spinning aggregates (3–20 members of radius 0.5): every contact
    found by conservative advancement is bounced and the pair followed until it separates. The
    largest overlap at contacts and at 3 sample times between events stays below 1e-9 radii."""
    rng = np.random.default_rng(11)
    pool = aggregate_pool(rng)
    a_rad = 0.5
    worst = 0.0
    contacts = encounters_hit = 0
    samples = 0
    for enc in range(N_ENC):
        A = reoriented(pool[rng.integers(len(pool))], random_quaternion(rng))
        B = reoriented(pool[rng.integers(len(pool))], random_quaternion(rng))
        ra, rb = A.bounding_radius(), B.bounding_radius()
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        off = rng.normal(size=3)
        off -= (off @ d) * d
        off *= (ra + rb) * math.sqrt(rng.random()) / max(np.linalg.norm(off), 1e-300)
        speed = rng.uniform(0.2, 2.0)
        A.position = rng.normal(size=3)
        A.velocity = rng.normal(size=3) * 0.3
        B.position = A.position + off - d * (ra + rb + 0.5)
        B.velocity = A.velocity + d * speed
        for X in (A, B):  # spins up to a few times the approach rate
            w = rng.normal(size=3) * rng.uniform(0, 3) * speed / max(X.bounding_radius(), 0.5)
            X.angular_momentum = X.inertia_world() @ w
        horizon = 3 * (2 * (ra + rb) + 1) / speed
        t = 0.0
        hit = False
        for event in range(6):
            c = first_contact(A, B, t_max=horizon - t)
            # up to the contact, or (none ahead) over the time it takes to pass each other
            dt = c.dt if c is not None else min(horizon - t, 2 * (ra + rb) / np.linalg.norm(
                B.velocity - A.velocity))
            a2, b2 = A.copy(), B.copy()
            for _ in range(3):  # samples between events, on a path of their own
                a2.advance(dt / 4)
                b2.advance(dt / 4)
                worst = max(worst, -gap_of(a2, b2) / a_rad)
                samples += 1
            if c is None:
                break
            A.advance(c.dt)
            B.advance(c.dt)
            t += c.dt
            worst = max(worst, -gap_of(A, B) / a_rad)
            contacts += 1
            hit = True
            bounce(A, B, c, e=rng.uniform(0.3, 1.0))
        encounters_hit += hit
    print(f"\n10^4 encounters: {encounters_hit} touched, {contacts} contacts, {samples} samples; "
          f"largest overlap {worst:.2e} radii")
    assert encounters_hit > 3000  # the encounters really collide
    assert contacts > encounters_hit
    assert worst < OVERLAP_TOL


def test_advancement_finds_the_first_root_of_the_gap():
    """Against dense sampling plus bisection of the gap along the same free flights."""
    rng = np.random.default_rng(12)
    pool = aggregate_pool(rng, 10)
    checked = 0
    for _ in range(40):
        A = reoriented(pool[rng.integers(len(pool))], random_quaternion(rng))
        B = reoriented(pool[rng.integers(len(pool))], random_quaternion(rng))
        ra, rb = A.bounding_radius(), B.bounding_radius()
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        B.position = A.position - d * (ra + rb + 0.5) + 0.3 * rng.normal(size=3)
        B.velocity = d
        for X in (A, B):
            X.angular_momentum = X.inertia_world() @ (rng.normal(size=3) * 1.5)
        c = first_contact(A, B, t_max=20.0)
        # sample the gap every 0.01 along one incremental flight, then bisect the first bracket
        a2, b2 = A.copy(), B.copy()
        step = 0.01
        k = 0
        prev = (a2.copy(), b2.copy())
        while k * step < 20.0 and gap_of(a2, b2) > 0:
            prev = (a2.copy(), b2.copy())
            a2.advance(step)
            b2.advance(step)
            k += 1
        if gap_of(a2, b2) > 0:
            assert c is None
            continue
        assert c is not None and k > 0
        lo, hi = (k - 1) * step, k * step
        base_a, base_b = prev
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            a3, b3 = base_a.copy(), base_b.copy()
            a3.advance(mid - (k - 1) * step)
            b3.advance(mid - (k - 1) * step)
            lo, hi = (mid, hi) if gap_of(a3, b3) > 0 else (lo, mid)
        assert c.dt == pytest.approx(lo, abs=1e-8)
        checked += 1
    assert checked >= 20


# --- growth -----------------------------------------------------------------------------------

@pytest.mark.parametrize("dim", [2, 3])
def test_grid_first_hit_equals_brute_force(dim):
    x = bpca(600, dim, a=1.0, seed=1)
    pos = np.zeros((600, 3))
    pos[:, :dim] = x
    lo = np.empty(3)
    shape = np.empty(3, dtype=np.int64)
    head, nxt = ballistic._grid_build(pos, 600, 1.0, dim, lo, shape)
    stamp = np.full(head.shape[0], -1, dtype=np.int64)
    rng = np.random.default_rng(2)
    hits = 0
    for shot in range(2000):
        u = rng.normal(size=3)
        if dim == 2:
            u[2] = 0
        u /= np.linalg.norm(u)
        p0 = rng.normal(size=3) * 15
        if dim == 2:
            p0[2] = 0
        s_grid, i_grid = ballistic.first_hit_grid(pos, p0, u, 1.0, lo, shape, head, nxt, stamp,
                                                  shot)
        s_ref, i_ref = ballistic.first_hit_brute(pos, 600, p0, u, 1.0)
        assert (s_grid, i_grid) == (s_ref, i_ref)
        hits += i_ref >= 0
    assert hits > 500


@pytest.mark.parametrize("dim", [2, 3])
def test_bcca_grid_collision_equals_brute_force(dim):
    A = bcca(64, dim, a=1.0, seed=3)
    B = bcca(64, dim, a=1.0, seed=4)
    A3 = np.zeros((64, 3))
    B3 = np.zeros((64, 3))
    A3[:, :dim] = A
    B3[:, :dim] = B
    for s in range(20):
        out_g = np.empty((128, 3))
        out_b = np.empty((128, 3))
        ballistic.seed(s)
        n_g = ballistic.collide_kernel(A3, B3, 1.0, dim, out_g, False)
        ballistic.seed(s)
        n_b = ballistic.collide_kernel(A3, B3, 1.0, dim, out_b, True)
        assert n_g == n_b  # the same draws hit (or miss) in both
        assert np.allclose(out_g, out_b, rtol=0, atol=1e-12 * np.abs(out_b).max())


@pytest.mark.parametrize("kind", ["bpca", "bcca"])
@pytest.mark.parametrize("dim", [2, 3])
def test_aggregates_touch_without_overlap(kind, dim):
    cKDTree = pytest.importorskip("scipy.spatial").cKDTree
    x = bpca(1024, dim, a=1.0, seed=5) if kind == "bpca" else bcca(1024, dim, a=1.0, seed=5)
    pairs = cKDTree(x).query_pairs(2.0 * (1 + 1e-12), output_type="ndarray")
    d = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    assert d.min() > 2.0 * (1 - 1e-12)  # no overlap
    # connected: the contact graph spans all monomers (1023 bonds at least)
    parent = list(range(1024))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in pairs:
        parent[find(i)] = find(j)
    assert len({find(i) for i in range(1024)}) == 1
    if kind == "bpca":  # each monomer touches one that arrived before it
        for m in range(1, 1024):
            assert np.min(np.linalg.norm(x[:m] - x[m], axis=1)) == pytest.approx(2.0, rel=1e-12)


def test_bpca_2d_fractal_dimension_is_two():
    sizes, rg = growth_ensemble("bpca", 2, 1024, 8, seed=21)
    fit = fit_fractal(sizes, rg, n_min=32)
    print(f"\nBPCA 2D, 8 × N ≤ 1024, N ≥ 32: D = {fit.D:.3f} ± {fit.D_err:.3f}, k0 = {fit.k0:.3f}")
    assert abs(fit.D - 2.0) < 0.15


def test_radius_of_gyration_and_prefixes():
    x = bpca(64, 3, seed=1)
    assert radius_of_gyration(x[:2]) == pytest.approx(1.0, rel=1e-12)  # two touching unit spheres
    sizes, rg = growth_ensemble("bpca", 3, 64, 2, seed=[9])
    first = bpca(64, 3, seed=[9, 0])
    assert rg[16][0] == pytest.approx(radius_of_gyration(first[:16]), rel=1e-13)
    sizes, rg = growth_ensemble("bcca", 3, 64, 2, seed=1)
    assert len(rg[8]) == 2 * 8 and len(rg[64]) == 2


def test_bad_input_names_the_field():
    with pytest.raises(ValueError, match=r"n: got 100; expected a power of two"):
        bcca(100, 3)
    with pytest.raises(ValueError, match=r"dim: got 4; expected 2 or 3"):
        bpca(10, 4)
    with pytest.raises(ValueError, match=r"radii\[1\]: got -1.0; expected a positive"):
        RigidBody.from_spheres([[0, 0, 0], [2, 0, 0]], radii=[1.0, -1.0])
    with pytest.raises(ValueError, match=r"e: got 1.5; expected a number in \[0, 1\]"):
        a, b, c = touching_pair(np.random.default_rng(0), 3)
        bounce(a, b, c, 1.5)


def test_a_two_group_scene_starts_with_one_body_of_the_right_invariants():
    """A scene of two groups, the first one rigid body (``body: 3``): one body with its
    members' mass, momentum, angular momentum about its centre and, given a rigid motion, its
    spin; the sphere of the second group stays a monomer with its own spin."""
    import numpy as np

    import hsim
    w = 0.7
    xa = np.array([[1.0, 1.0, 1.0], [2.0, 1.0, 1.0]])
    xb = np.array([[1.5, 1.9, 1.0]])
    x = np.vstack([xa, xb])
    m = np.array([1.0, 1.0, 1.0])
    com = (m[:, None] * x).sum(0) / 3
    vcm = np.array([0.1, -0.2, 0.05])
    omega = np.array([0.0, 0.0, w])
    v = vcm + np.cross(omega, x - com)  # the scene turns the group rigidly about com
    scene = {"dimension": 3, "box": {"kind": "open"},
             "particles": [
                 {"position": x.tolist(), "velocity": [vcm.tolist()] * 3, "radius": 0.5, "body": 3,
                  "spin": omega.tolist()},
                 {"position": [[8.0, 8.0, 8.0]], "velocity": [[0.0, 0.0, 0.0]], "radius": 0.5,
                  "spin": [1.0, 0.0, 0.0]}],
             "collisions": {"model": "stick"}, "run": {"until": 1.0}}
    sim = hsim.Simulation(scene)
    b = sim.engine.bodies
    assert sim.engine.n_bodies == 2 and list(b["n_members"]) == [3, 1]
    kappa = sim.engine.kappa
    assert b["mass"][0] == 3 * 1.0 and np.allclose(b["position"][0], com, atol=1e-15)
    np.testing.assert_allclose(b["velocity"][0], vcm, atol=1e-15)
    L = np.cross(x - com, m[:, None] * v).sum(0) + 3 * kappa * 0.25 * omega
    np.testing.assert_allclose(b["angular_momentum"][0], L, atol=1e-14)
    np.testing.assert_allclose(b["spin"][0], omega, atol=1e-13)  # rigid motion: ω back
    np.testing.assert_allclose(b["spin"][1], [1.0, 0, 0], atol=1e-14)
    np.testing.assert_allclose(sim.state["velocity"][:3], v, atol=1e-13)
    sim.run(until=1.0)  # and it moves on as one body
    assert sim.engine.n_bodies == 2
