"""Collision resolvers (hsim.resolvers): the restitution kernel's physics and the user-kernel hook.

REFERENCE.md §2: with ``u = v2 − v1``, ``n`` the unit normal from 1 to 2 and ``μ = m1 m2/M``,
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
    with pytest.raises(ValueError, match="not a numba.njit"):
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
