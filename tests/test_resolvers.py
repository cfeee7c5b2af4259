"""Collision resolvers (hsim.resolvers): the restitution kernel's physics and the user-kernel hook.

docs/theory.md §2: with ``u = v2 − v1``, ``n`` the unit normal from 1 to 2 and ``μ = m1 m2/M``,
``Δv1 = (1 + e)(m2/M)(u·n) n``, ``Δv2 = −(m1/m2) Δv1``, so ``u·n → −e u·n``, the tangential
velocities are unchanged and ``ΔE = −(μ/2)(1 − e²)(u·n)²``. Every resolver conserves linear
momentum and angular momentum about any origin.
"""
from fractions import Fraction

import numpy as np
import pytest

import hsim
from hsim.resolvers import (RESTITUTION, USER, Elastic, Restitution, UserKernel, make_resolver,
                            restitution_kernel)
from user_kernels import counting_restitution

EPS = np.finfo(float).eps
NO_SPIN = np.zeros((0, 3))


def exact_kinetic_energy(mass, vel):
    """``Σ m v²/2`` of these float arrays, exactly."""
    return sum(Fraction(float(m)) * Fraction(float(c)) ** 2
               for m, row in zip(mass, vel) for c in row) / 2


def angular_momentum(mass, x, vel):
    """Orbital ``Σ m x × v`` (the z component in 2D)."""
    if x.shape[1] == 2:
        return np.array([np.sum(mass * (x[:, 0] * vel[:, 1] - x[:, 1] * vel[:, 0]))])
    return np.sum(mass[:, None] * np.cross(x, vel), axis=0)


def random_contacts(dim, count, seed, e=None):
    """Random approaching contacts: ``(x, vel, mass, radius, n, e)`` with ``x[1] − x[0] = s n``.

    Masses span a factor of about 50, speeds two decades; the origin is far from the contact.
    """
    rng = np.random.default_rng(seed)
    for _ in range(count):
        mass = rng.lognormal(0.0, 1.0, 2)
        radius = rng.uniform(0.1, 2.0, 2)
        n = rng.normal(size=dim)
        n /= np.linalg.norm(n)
        x = np.empty((2, dim))
        x[0] = rng.normal(size=dim) * 10.0
        x[1] = x[0] + (radius[0] + radius[1]) * n
        vel = rng.normal(size=(2, dim)) * rng.lognormal(0.0, 1.0)
        if (vel[1] - vel[0]) @ n >= 0.0:  # make them approach
            vel = vel[::-1].copy()
        yield x, vel, mass, radius, n, (rng.uniform(0.0, 1.0) if e is None else e)


def collide(vel, mass, radius, n, e):
    after = vel.copy()
    de = restitution_kernel(0, 1, n, after, NO_SPIN, mass, radius, np.array([e]))
    return after, de


# --- the restitution kernel ------------------------------------------------------------------

@pytest.mark.parametrize("dim", [2, 3])
def test_restitution_conserves_linear_momentum(dim):
    worst = 0.0
    for x, vel, mass, radius, n, e in random_contacts(dim, 2000, seed=dim):
        after, _ = collide(vel, mass, radius, n, e)
        p0 = (mass[:, None] * vel).sum(axis=0)
        p1 = (mass[:, None] * after).sum(axis=0)
        scale = np.sum(mass * np.linalg.norm(vel, axis=1))
        worst = max(worst, np.max(np.abs(p1 - p0)) / scale)
    assert worst < 1e-15


@pytest.mark.parametrize("dim", [2, 3])
def test_restitution_conserves_angular_momentum_about_any_origin(dim):
    rng = np.random.default_rng(100 + dim)
    worst = 0.0
    for x, vel, mass, radius, n, e in random_contacts(dim, 1000, seed=10 + dim):
        after, _ = collide(vel, mass, radius, n, e)
        for origin in (np.zeros(dim), rng.normal(size=dim) * 30.0, x[0], x[1]):
            xr = x - origin
            l0 = angular_momentum(mass, xr, vel)
            l1 = angular_momentum(mass, xr, after)
            scale = np.sum(mass * np.linalg.norm(xr, axis=1) * np.linalg.norm(vel, axis=1))
            worst = max(worst, np.max(np.abs(l1 - l0)) / scale)
    assert worst < 1e-13


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_normal_relative_velocity_reverses_times_e_and_tangential_is_unchanged(dim):
    for x, vel, mass, radius, n, e in random_contacts(dim, 1000, seed=20 + dim):
        after, _ = collide(vel, mass, radius, n, e)
        u0, u1 = vel[1] - vel[0], after[1] - after[0]
        vmax = max(np.abs(vel).max(), np.abs(after).max())
        assert u1 @ n == pytest.approx(-e * (u0 @ n), abs=4 * dim * EPS * vmax)
        for k in range(2):  # each sphere's tangential velocity, not only the relative one
            t0 = vel[k] - (vel[k] @ n) * n
            t1 = after[k] - (after[k] @ n) * n
            np.testing.assert_allclose(t1, t0, rtol=0, atol=8 * EPS * np.abs(vel).max())


@pytest.mark.parametrize("dim", [2, 3])
def test_energy_loss_is_half_mu_one_minus_e2_un2_and_is_returned(dim):
    for x, vel, mass, radius, n, e in random_contacts(dim, 1000, seed=30 + dim):
        after, de = collide(vel, mass, radius, n, e)
        mu = mass[0] * mass[1] / (mass[0] + mass[1])
        un = (vel[1] - vel[0]) @ n
        expected = 0.5 * mu * (1.0 - e * e) * un * un
        assert de == pytest.approx(expected, rel=1e-14, abs=1e-300)
        e0 = exact_kinetic_energy(mass, vel)
        lost = float(e0 - exact_kinetic_energy(mass, after))
        # the actual loss of the float velocities, to the rounding of those velocities
        assert lost == pytest.approx(expected, abs=1e-14 * float(e0))


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_elastic_collision_conserves_energy_to_round_off(dim):
    """e = 1: no energy is reported lost, and the exact energy of the rounded velocities moves by
    no more than the first-order rounding bound of the update ``v' = fl(v + fl(fl(J/m) n))``.

    That bound is ``Σ m |v'| (ε/2 |v'| + 2ε |Δv|)`` per component, plus ``2μ u_n² (| |n|² − 1 |
    + (d + 3) ε)`` from the rounded normal and impulse. Relative to the pair's energy it reaches
    about 11ε (2.5e-15) at mass ratios near 50 and 7ε at ratios below 4, so a flat 1e-15 would
    reject a correctly rounded kernel; a wrong one is off by O(1).
    """
    worst_ratio = worst_rel = 0.0
    for x, vel, mass, radius, n, e in random_contacts(dim, 1500, seed=40 + dim, e=1.0):
        after, de = collide(vel, mass, radius, n, e)
        assert de == 0.0
        e0 = exact_kinetic_energy(mass, vel)
        err = abs(float(exact_kinetic_energy(mass, after) - e0))
        mu = mass[0] * mass[1] / (mass[0] + mass[1])
        un = (vel[1] - vel[0]) @ n
        n2 = abs(float(sum(Fraction(float(c)) ** 2 for c in n) - 1))
        dv, v1 = np.abs(after - vel), np.abs(after)
        bound = (2 * mu * un * un * (n2 + (dim + 3) * EPS)
                 + np.sum(mass[:, None] * v1 * (0.5 * EPS * v1 + 2 * EPS * dv)))
        worst_ratio = max(worst_ratio, err / bound)
        worst_rel = max(worst_rel, err / float(e0))
    assert worst_ratio <= 1.0
    assert worst_rel < 16 * EPS
    assert worst_rel > 0.0  # not trivially unchanged: the velocities did change


def test_restitution_e_zero_makes_the_normal_velocities_equal():
    vel = np.array([[1.0, 0.5], [-2.0, 0.25]])
    mass = np.array([1.0, 3.0])
    after, de = collide(vel, mass, np.ones(2), np.array([1.0, 0.0]), 0.0)
    assert after[0, 0] == pytest.approx(after[1, 0], abs=1e-15)
    assert after[0, 0] == pytest.approx((1.0 - 6.0) / 4.0, abs=1e-15)  # centre-of-mass velocity
    np.testing.assert_array_equal(after[:, 1], vel[:, 1])
    assert de == pytest.approx(0.5 * 0.75 * 9.0, rel=1e-15)


def test_head_on_equal_masses_elastic_swap_velocities():
    vel = np.array([[1.5], [-0.5]])
    after, de = collide(vel, np.ones(2), np.ones(2), np.array([1.0]), 1.0)
    np.testing.assert_array_equal(after, [[-0.5], [1.5]])
    assert de == 0.0


def test_receding_contact_is_left_alone():
    vel = np.array([[-1.0, 0.3], [1.0, 0.2]])
    after, de = collide(vel, np.ones(2), np.ones(2), np.array([1.0, 0.0]), 0.5)
    np.testing.assert_array_equal(after, vel)
    assert de == 0.0


def test_kernel_acts_only_on_i_and_j():
    rng = np.random.default_rng(3)
    vel = rng.normal(size=(5, 3))
    n = np.array([0.0, 0.0, 1.0])
    vel[1, 2], vel[3, 2] = 1.0, -1.0
    before = vel.copy()
    restitution_kernel(1, 3, n, vel, NO_SPIN, np.ones(5), np.ones(5), np.array([0.7]))
    np.testing.assert_array_equal(vel[[0, 2, 4]], before[[0, 2, 4]])
    assert vel[1, 2] == pytest.approx(1.0 - 1.7, abs=1e-15)
    assert vel[3, 2] == pytest.approx(-1.0 + 1.7, abs=1e-15)


# --- resolver objects ------------------------------------------------------------------------

def test_resolver_objects_and_make_resolver():
    el = Elastic()
    assert el.kernel_id == RESTITUTION and el.params.tolist() == [1.0] and el.restitution == 1.0
    re = Restitution(0.25)
    assert re.kernel_id == RESTITUTION and re.params.tolist() == [0.25]
    assert re.restitution == 0.25 and "0.25" in re.describe()
    assert isinstance(make_resolver({"model": "elastic"}), Elastic)
    made = make_resolver({"model": "restitution", "e": 0.3})
    assert isinstance(made, Restitution) and made.params.tolist() == [0.3]
    user = make_resolver({"model": "user", "kernel": "user_kernels:counting_restitution",
                          "params": [0.5, 0.0]})
    assert isinstance(user, UserKernel) and user.kernel_id == USER
    assert user.kernel is counting_restitution and user.params.tolist() == [0.5, 0.0]
    assert user.restitution == 1.0
    with pytest.raises(ValueError, match="collisions.model"):
        make_resolver({"model": "sticky"})
    with pytest.raises(ValueError, match="collisions.kernel"):
        UserKernel("user_kernels.counting_restitution")
    with pytest.raises(ValueError, match="a numba.njit function"):
        UserKernel("math:sqrt")


def test_resolve_calls_the_kernel_on_the_arrays():
    vel = np.array([[1.0], [-1.0]])
    de = Restitution(0.5).resolve(0, 1, np.array([1.0]), vel, NO_SPIN, np.ones(2), np.ones(2))
    np.testing.assert_allclose(vel, [[-0.5], [0.5]], rtol=0, atol=1e-15)
    assert de == pytest.approx(0.25 * 0.75 * 4.0, rel=1e-15)


# --- a user kernel in both engines -----------------------------------------------------------

EVENTS = 1500


@pytest.mark.parametrize("engine", ["fast", "reference"])
def test_user_kernel_reproduces_the_builtin_restitution(make_gas, engine):
    """The user kernel must actually run (it counts its calls) and give the built-in history."""
    scene = make_gas(2, "periodic", "restitution", n=40, seed=3, e=0.8)
    builtin = hsim.Simulation(scene, engine=engine, log_capacity=EVENTS)
    assert builtin.run(events=EVENTS) == "max_events"
    user = UserKernel(counting_restitution, [0.8, 0.0])
    sim = hsim.Simulation(scene, engine=engine, resolver=user, log_capacity=EVENTS)
    assert sim.run(events=EVENTS) == "max_events"
    assert user.params[1] == EVENTS  # one call per collision, no more, no fewer
    assert len(sim.collision_log) == EVENTS
    assert sim.collision_log == builtin.collision_log
    np.testing.assert_array_equal(sim.state["position"], builtin.state["position"])
    np.testing.assert_array_equal(sim.state["velocity"], builtin.state["velocity"])
    d, b = sim.diagnostics(), builtin.diagnostics()
    assert d["energy_dissipated"] == b["energy_dissipated"] > 0.0
    # and the energy balance closes: initial = final + dissipated
    assert d["kinetic_energy"] + d["energy_dissipated"] == pytest.approx(
        sim.energy_initial, rel=1e-12)


def test_user_kernel_named_in_a_scene_matches_across_engines(make_gas):
    scene = make_gas(2, "periodic", n=40, seed=4)
    scene["collisions"] = {"model": "user", "kernel": "user_kernels:counting_restitution",
                           "params": [0.9, 0.0]}
    logs = {}
    for engine in ("fast", "reference"):
        sim = hsim.Simulation(scene, engine=engine, log_capacity=500)
        assert isinstance(sim.resolver, UserKernel)
        sim.run(events=500)
        assert sim.resolver.params[1] == 500
        logs[engine] = sim.collision_log
    assert logs["fast"] == logs["reference"]
    restitution = dict(scene, collisions={"model": "restitution", "e": 0.9})
    sim = hsim.Simulation(restitution, log_capacity=500)
    sim.run(events=500)
    assert sim.collision_log == logs["fast"]


# --- rough spheres and velocity-dependent restitution (docs/theory.md §2) ----------------------
#
# Notation of the rough tests: ``n`` from sphere 0 to sphere 1, ``I = q m R²``, contact-point
# relative velocity ``u = (v1 − v0) − (R0 ω0 + R1 ω1) × n``, Walton's ``u_t' = −β u_t``.

from hsim.resolvers import (POWER_LAW, RESTITUTION_LAW, ROUGH, VISCOELASTIC_C1,  # noqa: E402
                            Rough, VelocityRestitution, builtin_kernel, normal_restitution,
                            restitution_params)

POWER = {"law": "power", "v_c": 0.3, "exponent": -0.234}
VISCO = {"law": "viscoelastic", "v_star": 40.0}


def pad3(a):
    """Vectors padded with zeros to 3 components (2D rows → 3D rows)."""
    a = np.atleast_2d(a)
    return np.hstack([a, np.zeros((a.shape[0], 3 - a.shape[1]))])


def rough_contacts(dim, count, seed, spin_scale=1.0):
    """Random approaching contacts with spins: ``(x, vel, spin, mass, radius, n)``.

    As :func:`random_contacts`, plus angular velocities comparable to ``|v|/R`` (z only in 2D).
    """
    rng = np.random.default_rng(seed)
    for x, vel, mass, radius, n, _ in random_contacts(dim, count, seed):
        spin = rng.normal(size=(2, 3)) * spin_scale * np.abs(vel).max() / radius[:, None]
        if dim == 2:
            spin[:, :2] = 0.0
        yield x, vel, spin, mass, radius, n


def contact_velocity(vel, spin, radius, n):
    """``u = (v1 − v0) − (R0 ω0 + R1 ω1) × n`` as a 3-vector."""
    v, n3 = pad3(vel), pad3(n)[0]
    return v[1] - v[0] - np.cross(radius[0] * spin[0] + radius[1] * spin[1], n3)


def collide_with(resolver, vel, spin, mass, radius, n):
    v, w = vel.copy(), spin.copy()
    de = resolver.resolve(0, 1, n, v, w, mass, radius)
    return v, w, de


def total_angular_momentum(mass, x, vel, spin, inertia):
    """``Σ m x × v + Σ I ω`` (3-vector; in 2D only z is non-zero)."""
    return np.sum(mass[:, None] * np.cross(pad3(x), pad3(vel)), axis=0) + np.sum(
        inertia[:, None] * spin, axis=0)


def exact_total_energy(mass, vel, spin, inertia):
    """``Σ m v²/2 + Σ I ω²/2`` of the float arrays, exactly."""
    rot = sum(Fraction(float(i)) * Fraction(float(c)) ** 2
              for i, row in zip(inertia, spin) for c in row) / 2
    return exact_kinetic_energy(mass, vel) + rot


SPINNING = {
    "walton": lambda: Rough(0.8, beta=0.4),
    "pkdgrav": lambda: Rough(0.5, e_t=0.3),
    "coulomb": lambda: Rough(0.9, mu=0.2, beta0=0.6),
    "perfectly_rough": lambda: Rough(1.0, beta=1.0),
    "rough_power_law": lambda: Rough(POWER, beta=0.7, inertia_factor=0.5),
    "rough_viscoelastic": lambda: Rough(VISCO, mu=0.5, beta0=1.0),
}
SMOOTH = {
    "restitution": lambda: Restitution(0.6),
    "power_law": lambda: VelocityRestitution(POWER),
    "viscoelastic": lambda: VelocityRestitution(VISCO),
}


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("name", list(SPINNING) + list(SMOOTH))
def test_every_resolver_conserves_momentum_and_total_angular_momentum(name, dim):
    """Σ m v and Σ m x × v + Σ I ω (about the origin, a far point and both centres) are
    conserved to 1e-13 of ``Σ m |v|`` and ``Σ (m |x| |v| + I |ω|)``."""
    resolver = {**SPINNING, **SMOOTH}[name]()
    rng = np.random.default_rng(7 + dim)
    worst_p = worst_l = 0.0
    for x, vel, spin, mass, radius, n in rough_contacts(dim, 200, seed=60 + dim):
        if not resolver.needs_spin:
            spin = np.zeros((0, 3))
        inertia = (resolver.moments_of_inertia(mass, radius) if resolver.needs_spin
                   else np.zeros(2))
        v1, w1, _ = collide_with(resolver, vel, spin, mass, radius, n)
        if not resolver.needs_spin:
            spin = w1 = np.zeros((2, 3))
        p_scale = np.sum(mass * np.linalg.norm(vel, axis=1))
        dp = (mass[:, None] * (v1 - vel)).sum(axis=0)
        worst_p = max(worst_p, np.max(np.abs(dp)) / p_scale)
        for origin in (np.zeros(dim), rng.normal(size=dim) * 30.0, x[0], x[1]):
            xr = x - origin
            l0 = total_angular_momentum(mass, xr, vel, spin, inertia)
            l1 = total_angular_momentum(mass, xr, v1, w1, inertia)
            scale = np.sum(mass * np.linalg.norm(xr, axis=1) * np.linalg.norm(vel, axis=1)
                           + inertia * np.linalg.norm(spin, axis=1) + mass * radius
                           * np.linalg.norm(vel, axis=1))
            worst_l = max(worst_l, np.max(np.abs(l1 - l0)) / scale)
    assert worst_p < 1e-15
    assert worst_l < 1e-13


@pytest.mark.parametrize("dim", [2, 3])
def test_rough_spin_changes_are_not_trivially_zero_and_orbital_alone_is_not_conserved(dim):
    """The spin part matters: without it Σ m x × v changes by O(1) of its scale."""
    resolver = Rough(0.8, beta=0.4)
    changed = 0.0
    for x, vel, spin, mass, radius, n in rough_contacts(dim, 50, seed=5):
        v1, w1, _ = collide_with(resolver, vel, spin, mass, radius, n)
        inertia = resolver.moments_of_inertia(mass, radius)
        dl_orb = total_angular_momentum(mass, x, v1, 0 * w1, inertia) - total_angular_momentum(
            mass, x, vel, 0 * spin, inertia)
        scale = np.sum(mass * radius * np.linalg.norm(vel, axis=1))
        changed = max(changed, np.max(np.abs(dl_orb)) / scale)
    assert changed > 0.1


def reference_pkdgrav(vel, spin, mass, radius, n, e_n, e_t):
    """docs/theory.md §2's pkdgrav update, written out literally for solid spheres."""
    v, w, n3 = pad3(vel), spin.copy(), pad3(n)[0]
    m1, m2 = mass
    big_m = m1 + m2
    mu = m1 * m2 / big_m
    u = (v[1] - v[0]) + radius[1] * np.cross(n3, w[1]) - radius[0] * np.cross(w[0], n3)
    u_n = (u @ n3) * n3
    u_t = u - u_n
    alpha = 2.5 * (1 / m1 + 1 / m2)
    beta = 1 / (1 + alpha * mu)
    p = (1 + e_n) * u_n + beta * (1 - e_t) * u_t
    q = mu * beta * (1 - e_t) * np.cross(n3, u)
    v[0] += m2 / big_m * p
    v[1] -= m1 / big_m * p
    inertia = 0.4 * mass * radius ** 2
    w[0] += radius[0] / inertia[0] * q
    w[1] += radius[1] / inertia[1] * q
    de = 0.5 * mu * ((1 - e_n ** 2) * (u @ n3) ** 2 + (2 / 7) * (1 - e_t ** 2) * (u_t @ u_t))
    return v[:, :vel.shape[1]], w, de


@pytest.mark.parametrize("dim", [2, 3])
def test_rough_kernel_is_the_reference_pkdgrav_update(dim):
    rng = np.random.default_rng(40 + dim)
    for x, vel, spin, mass, radius, n in rough_contacts(dim, 300, seed=80 + dim):
        e_n, e_t = rng.uniform(0, 1), rng.uniform(-1, 1)
        v1, w1, de = collide_with(Rough(e_n, e_t=e_t), vel, spin, mass, radius, n)
        v2, w2, de2 = reference_pkdgrav(vel, spin, mass, radius, n, e_n, e_t)
        scale_v = np.abs(vel).max() + np.abs(spin * radius[:, None]).max()
        np.testing.assert_allclose(v1, v2, rtol=0, atol=1e-13 * scale_v)
        np.testing.assert_allclose(w1 * radius[:, None], w2 * radius[:, None], rtol=0,
                                   atol=1e-13 * scale_v)
        assert de == pytest.approx(de2, rel=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("q", [0.4, 0.5, 2.0 / 3.0])
def test_rough_contact_velocity_rules_and_energy_loss(dim, q):
    """``u_n' = −e u_n``, ``u_t' = −β u_t``; the energy lost (exactly, from the float states)
    is ``(μ/2)[(1 − e²) u_n² + q/(1 + q) (1 − β²) |u_t|²]`` (docs/theory.md §2, 2/7 for q = 2/5),
    and is what the kernel returns."""
    rng = np.random.default_rng(int(100 * q) + dim)
    for x, vel, spin, mass, radius, n in rough_contacts(dim, 150, seed=90 + dim):
        e, beta = rng.uniform(0, 1), rng.uniform(-1, 1)
        resolver = Rough(e, beta=beta, inertia_factor=q)
        v1, w1, de = collide_with(resolver, vel, spin, mass, radius, n)
        n3 = pad3(n)[0]
        u0, u1 = contact_velocity(vel, spin, radius, n), contact_velocity(v1, w1, radius, n)
        un0, un1 = u0 @ n3, u1 @ n3
        ut0, ut1 = u0 - un0 * n3, u1 - un1 * n3
        scale = np.linalg.norm(u0) + np.abs(pad3(vel)).max()
        assert un1 == pytest.approx(-e * un0, abs=1e-14 * scale)
        np.testing.assert_allclose(ut1, -beta * ut0, rtol=0, atol=1e-14 * scale)
        mu = mass[0] * mass[1] / mass.sum()
        expected = 0.5 * mu * ((1 - e * e) * un0 ** 2 + q / (1 + q) * (1 - beta ** 2) * (ut0 @ ut0))
        assert de == pytest.approx(expected, rel=1e-12, abs=1e-300)
        inertia = resolver.moments_of_inertia(mass, radius)
        e0 = exact_total_energy(mass, vel, spin, inertia)
        lost = float(e0 - exact_total_energy(mass, v1, w1, inertia))
        assert lost == pytest.approx(expected, abs=1e-13 * float(e0))


@pytest.mark.parametrize("dim", [2, 3])
def test_perfectly_rough_elastic_conserves_energy_to_round_off(dim):
    """``e = 1, β = 1`` (pkdgrav ``e_t = −1``): nothing is reported lost, the exact energy of the
    rounded state moves by a few ulp, and the contact velocity is fully reversed."""
    worst = 0.0
    for x, vel, spin, mass, radius, n in rough_contacts(dim, 400, seed=110 + dim):
        resolver = Rough(1.0, e_t=-1.0)
        v1, w1, de = collide_with(resolver, vel, spin, mass, radius, n)
        assert de == 0.0
        inertia = resolver.moments_of_inertia(mass, radius)
        e0 = exact_total_energy(mass, vel, spin, inertia)
        worst = max(worst, abs(float(exact_total_energy(mass, v1, w1, inertia) - e0)) / float(e0))
        u0, u1 = contact_velocity(vel, spin, radius, n), contact_velocity(v1, w1, radius, n)
        np.testing.assert_allclose(u1, -u0, rtol=0, atol=1e-13 * np.linalg.norm(u0))
    assert 0.0 < worst < 64 * EPS


@pytest.mark.parametrize("dim", [2, 3])
def test_smooth_limit_of_the_rough_kernel_is_the_restitution_kernel(dim):
    """β = −1 (e_t = +1): no tangential impulse, spins untouched, velocities as for smooth."""
    for x, vel, spin, mass, radius, n in rough_contacts(dim, 200, seed=120 + dim):
        v1, w1, de = collide_with(Rough(0.7, beta=-1.0), vel, spin, mass, radius, n)
        v2, de2 = collide(vel, mass, radius, n, 0.7)
        np.testing.assert_array_equal(w1, spin)
        np.testing.assert_allclose(v1, v2, rtol=0, atol=4 * EPS * np.abs(vel).max())
        assert de == pytest.approx(de2, rel=1e-13)


def test_rough_kernel_in_2d_uses_only_the_z_spin_and_keeps_velocities_in_the_plane():
    vel = np.array([[1.0, 0.0], [-1.0, 0.5]])
    spin = np.array([[7.0, -3.0, 2.0], [5.0, 11.0, 1.0]])  # x, y ignored in 2D
    v1, w1, _ = collide_with(Rough(0.9, beta=0.5, inertia_factor=0.5), vel, spin, np.ones(2),
                             np.full(2, 0.5), np.array([1.0, 0.0]))
    np.testing.assert_array_equal(w1[:, :2], spin[:, :2])
    assert w1[0, 2] != spin[0, 2] and w1[1, 2] != spin[1, 2]
    # u_t = (v1 − v0)_y − (R0 ω0z + R1 ω1z)(ẑ × x̂)_y = 0.5 − 1.5 = −1, and becomes −β u_t
    u0 = contact_velocity(vel, np.where([[0, 0, 1]], spin, 0.0), np.full(2, 0.5),
                          np.array([1.0, 0.0]))
    u1 = contact_velocity(v1, np.where([[0, 0, 1]], w1, 0.0), np.full(2, 0.5),
                          np.array([1.0, 0.0]))
    assert u1[1] == pytest.approx(-0.5 * u0[1], abs=1e-15) and u0[1] != 0.0


def test_rough_kernel_in_1d_is_the_smooth_update():
    vel = np.array([[1.0], [-2.0]])
    spin = np.zeros((2, 3))
    v1, w1, de = collide_with(Rough(0.5, beta=1.0), vel, spin, np.ones(2), np.ones(2),
                              np.array([1.0]))
    v2, de2 = collide(vel, np.ones(2), np.ones(2), np.array([1.0]), 0.5)
    np.testing.assert_array_equal(v1, v2)
    np.testing.assert_array_equal(w1, spin)
    assert de == de2


@pytest.mark.parametrize("dim", [2, 3])
def test_coulomb_friction_caps_the_tangential_impulse(dim):
    """Walton with friction: ``|P_t| ≤ μ |P_n|``; sticking contacts get ``β0``, sliding ones
    ``|P_t| = μ |P_n|`` with ``β = −1 + μ (1 + e)(1 + 1/q)|u_n|/|u_t|`` (docs/theory.md §2)."""
    mu_f, beta0, e, q = 0.3, 0.6, 0.8, 0.4
    resolver = Rough(e, mu=mu_f, beta0=beta0)
    regimes = {"stick": 0, "slide": 0}
    for x, vel, spin, mass, radius, n in rough_contacts(dim, 400, seed=130 + dim):
        v1, w1, de = collide_with(resolver, vel, spin, mass, radius, n)
        n3 = pad3(n)[0]
        impulse = mass[0] * (pad3(v1)[0] - pad3(vel)[0])  # on sphere 0
        p_n = impulse @ n3
        p_t = np.linalg.norm(impulse - p_n * n3)
        assert p_t <= mu_f * abs(p_n) * (1 + 1e-12)
        u0, u1 = contact_velocity(vel, spin, radius, n), contact_velocity(v1, w1, radius, n)
        g_n, ut0, ut1 = abs(u0 @ n3), u0 - (u0 @ n3) * n3, u1 - (u1 @ n3) * n3
        g_t = np.linalg.norm(ut0)
        beta = min(beta0, -1 + mu_f * (1 + e) * (1 + 1 / q) * g_n / g_t)
        np.testing.assert_allclose(ut1, -beta * ut0, rtol=0, atol=1e-13 * np.linalg.norm(u0))
        if beta == beta0:
            regimes["stick"] += 1
        else:
            regimes["slide"] += 1
            assert p_t == pytest.approx(mu_f * abs(p_n), rel=1e-12)
        red_mu = mass[0] * mass[1] / mass.sum()
        expected = 0.5 * red_mu * ((1 - e * e) * g_n ** 2
                                   + q / (1 + q) * (1 - beta ** 2) * g_t ** 2)
        assert de == pytest.approx(expected, rel=1e-12)
    assert min(regimes.values()) > 50  # both regimes were exercised


def test_zero_friction_is_smooth():
    for x, vel, spin, mass, radius, n in rough_contacts(3, 100, seed=140):
        v1, w1, _ = collide_with(Rough(0.8, mu=0.0, beta0=1.0), vel, spin, mass, radius, n)
        np.testing.assert_array_equal(w1, spin)


# --- restitution laws ------------------------------------------------------------------------

def e_of(law, speed):
    return normal_restitution(restitution_params(law), speed)


def test_power_law_is_bridges():
    """``e = (v/v_c)^γ`` above ``v_c``, 1 at and below it (Bridges, Hatzes & Lin 1984)."""
    assert e_of(POWER, 0.1) == 1.0 and e_of(POWER, 0.3) == 1.0
    for v in (0.31, 1.0, 30.0, 3e4):
        assert e_of(POWER, v) == pytest.approx((v / 0.3) ** -0.234, rel=1e-15)
    ice = {"law": "power", "v_c": 0.0077}  # cm/s; exponent defaults to −0.234
    assert e_of(ice, 1.0) == pytest.approx(0.0077 ** 0.234, rel=1e-15)  # e(1 cm/s) = 0.32
    assert restitution_params(ice).tolist() == [POWER_LAW, 0.0077, -0.234]


def test_viscoelastic_law_is_the_schwager_poeschel_series():
    """``1 − e = C1 x − (3/5) C1² x²`` with ``x = (v/v*)^(1/5)``; so ``1 − e ∝ v^(1/5)`` at small
    ``v``: 32 times the speed doubles ``1 − e`` (Brilliantov et al. 1996)."""
    assert VISCOELASTIC_C1 == pytest.approx(1.15344, abs=1e-5)
    for v in (1e-9, 1e-6, 1e-3, 0.1, 5.0):
        x = (v / 40.0) ** 0.2
        assert e_of(VISCO, v) == pytest.approx(1 - 1.15344 * x + 0.79826 * x * x, abs=1e-5 * x)
    small = 4e-8
    ratio = (1 - e_of(VISCO, 32 * small)) / (1 - e_of(VISCO, small))
    assert ratio == pytest.approx(2.0, rel=0.02)
    speeds = np.geomspace(1e-8, 100.0, 200)
    values = np.array([e_of(VISCO, v) for v in speeds])
    assert np.all(np.diff(values) <= 0.0) and values[0] < 1.0  # never rises with speed
    assert values[-1] == pytest.approx(7 / 12, rel=1e-12)  # held at the series' minimum


@pytest.mark.parametrize("law", [POWER, VISCO])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_velocity_dependent_restitution_reverses_u_n_times_e_of_the_impact_speed(law, dim):
    resolver = VelocityRestitution(law)
    assert resolver.kernel_id == RESTITUTION_LAW and not resolver.needs_spin
    seen = set()
    for x, vel, mass, radius, n, _ in random_contacts(dim, 300, seed=150 + dim):
        v1, _, de = collide_with(resolver, vel, NO_SPIN, mass, radius, n)
        un0 = (vel[1] - vel[0]) @ n
        e = e_of(law, abs(un0))
        seen.add(e == 1.0)
        scale = max(np.abs(vel).max(), np.abs(v1).max())
        # rounding: each of 2d updated components, the impulse (1 + e)μ u_n and e(v) itself
        assert (v1[1] - v1[0]) @ n == pytest.approx(-e * un0, abs=8 * dim * EPS * scale)
        mu = mass[0] * mass[1] / mass.sum()
        # 1 − e² cancels as e → 1: an ulp of e (the kernel's inlined e(v) against this call,
        # and u_n summed in another order) moves it by 2 EPS/(1 − e²), 1e-14 at e = 0.985
        rel = 1e-14 + (8 * EPS / (1 - e * e) if e < 1.0 else 0.0)
        assert de == pytest.approx(0.5 * mu * (1 - e * e) * un0 ** 2, rel=rel, abs=1e-300)
    if law is POWER:
        assert seen == {True, False}  # speeds below and above v_c were both met


def test_builtin_kernel_dispatches_the_new_ids():
    vel = np.array([[1.0, 0.2, 0.0], [-1.0, 0.0, 0.3]])
    spin = np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 0.0]])
    n = np.array([1.0, 0.0, 0.0])
    m, r = np.ones(2), np.full(2, 0.5)
    for kernel_id, resolver in ((ROUGH, Rough(0.7, beta=0.3)),
                                (RESTITUTION_LAW, VelocityRestitution(POWER))):
        w = spin if resolver.needs_spin else NO_SPIN
        a_v, a_w = vel.copy(), w.copy()
        b_v, b_w = vel.copy(), w.copy()
        de_a = builtin_kernel(kernel_id, 0, 1, n, a_v, a_w, m, r, resolver.params)
        de_b = resolver.resolve(0, 1, n, b_v, b_w, m, r)
        assert de_a == de_b > 0.0
        np.testing.assert_array_equal(a_v, b_v)
        np.testing.assert_array_equal(a_w, b_w)


# --- the new resolver objects ----------------------------------------------------------------

def test_rough_resolver_conventions_and_make_resolver():
    walton = Rough(0.9, beta=0.5)
    assert walton.kernel_id == ROUGH and walton.needs_spin and walton.beta == 0.5
    assert walton.friction == np.inf and walton.inertia_factor == 0.4
    assert walton.restitution == 0.9 and "beta=0.5" in walton.describe()
    pkd = Rough(0.9, e_t=-0.5)
    np.testing.assert_array_equal(pkd.params, walton.params)  # e_t = −β
    assert "e_t=-0.5" in pkd.describe()
    coulomb = Rough(0.9, mu=0.25, beta0=0.4, inertia_factor=0.5)
    assert coulomb.params.tolist() == [0.0, 0.9, 0.0, 0.4, 0.25, 0.5]
    np.testing.assert_allclose(coulomb.moments_of_inertia([2.0], [3.0]), [9.0])
    assert coulomb.elastic_params().tolist() == [0.0, 1.0, 0.0, -1.0, np.inf, 0.5]
    made = make_resolver({"model": "rough", "e": POWER, "beta": None, "e_t": -0.2, "mu": None,
                          "beta0": None, "inertia_factor": 0.5})
    assert isinstance(made, Rough) and made.params.tolist() == [POWER_LAW, 0.3, -0.234, 0.2,
                                                                np.inf, 0.5]
    law = make_resolver({"model": "restitution", "e": VISCO})
    assert isinstance(law, VelocityRestitution) and "viscoelastic" in law.describe()
    assert law.elastic_params().tolist() == [0.0, 1.0, 0.0]
    assert isinstance(make_resolver({"model": "restitution", "e": 0.5}), Restitution)


@pytest.mark.parametrize("kwargs, key", [
    ({"e": 0.9}, "collisions: got none"),
    ({"e": 0.9, "beta": 0.5, "e_t": 0.1}, "exactly one"),
    ({"e": 0.9, "beta": 0.5, "mu": 0.1, "beta0": 0.2}, "exactly one"),
    ({"e": 0.9, "mu": 0.1}, "collisions.beta0"),
    ({"e": 0.9, "beta0": 0.1}, "collisions.mu"),
    ({"e": 0.9, "mu": -0.1, "beta0": 0.1}, "collisions.mu"),
    ({"e": 0.9, "beta": 1.5}, "collisions.beta"),
    ({"e": 0.9, "e_t": -1.5}, "collisions.e_t"),
    ({"e": 1.2, "beta": 0.5}, "collisions.e:"),
    ({"e": 0.9, "beta": 0.5, "inertia_factor": 0.0}, "collisions.inertia_factor"),
    ({"e": {"law": "power"}, "beta": 0.5}, "collisions.e.v_c"),
    ({"e": {"law": "power", "v_c": 1.0, "exponent": 0.1}, "beta": 0.5}, "collisions.e.exponent"),
    ({"e": {"law": "viscoelastic", "v_star": 0.0}, "beta": 0.5}, "collisions.e.v_star"),
    ({"e": {"law": "cubic"}, "beta": 0.5}, "collisions.e.law"),
    ({"e": {"law": "viscoelastic", "v_star": 1.0, "v_c": 1.0}, "beta": 0.5}, "unexpected keys"),
])
def test_rough_resolver_rejects_bad_parameters_naming_them(kwargs, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        Rough(**kwargs)
