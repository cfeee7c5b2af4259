"""The allocation-free first-contact search and the rotation shortcuts it runs on
(hsim.aggregates.contact, hsim.aggregates.rotation; docs/theory.md §6).

- :func:`advance_to_contact` in caller-given scratch (as the engine's narrow phase reuses it for
  every candidate of a prediction, with rows to spare) returns exactly what the allocating
  :func:`first_contact_kernel` returns: the same status, members, iterations and time bit for bit;
- ``(cos(α/2), sin(α/2))`` of :func:`.rotation._half_cs` are the library's values bit for bit, also
  below ``2^-27`` where it returns ``(1, α/2)`` without calling them;
- :func:`free_rotate` turns a near-symmetric top (moments equal to round-off, as merged dimers
  have) and a triaxial body as the exact torque-free motion: energy and ``|L_b|`` kept.
"""
import math

import numpy as np
from numba import njit

from hsim.aggregates import RigidBody, bpca
from hsim.aggregates.contact import FOUND, advance_to_contact, first_contact_kernel
from hsim.aggregates.rotation import _half_cs, free_rotate, rotational_energy


@njit(cache=True)
def _library_cs(angle):
    return math.cos(0.5 * angle), math.sin(0.5 * angle)


def _body(rng, n, spin_scale):
    x = bpca(n, 3, a=0.5, seed=int(rng.integers(1 << 30)))
    b = RigidBody.from_spheres(x, radii=0.5, masses=1.0, velocity=rng.normal(size=3))
    b.angular_momentum = b.inertia_world() @ (rng.normal(size=3) * spin_scale)
    return b


def _args(a, b, t_max):
    return (a.position, a.velocity, a.quaternion, a.angular_momentum, a.inertia, a.offsets,
            a.radii, b.position, b.velocity, b.quaternion, b.angular_momentum, b.inertia,
            b.offsets, b.radii, t_max, 1e-11, 0.25, 3, 1_000_000)


def test_scratch_search_is_the_allocating_kernel_bit_for_bit():
    rng = np.random.default_rng(5)
    w1 = np.full((25, 4), np.nan)  # more rows than any body: only the first n are used
    w2 = np.full((25, 4), np.nan)
    work = np.full((7, 4), np.nan)
    R = np.full((3, 3), np.nan)
    found = 0
    for trial in range(300):
        a = _body(rng, int(rng.integers(1, 13)), rng.uniform(0.0, 2.0) * (trial % 5 != 0))
        b = _body(rng, int(rng.integers(1, 13)), rng.uniform(0.0, 2.0))
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        reach = a.bounding_radius() + b.bounding_radius()
        b.position = a.position + d * (reach + rng.uniform(0.0, 2.0)) + rng.normal(size=3) * 0.5
        b.velocity = a.velocity - d * rng.uniform(0.2, 2.0)
        args = _args(a, b, 20.0)
        before = [x.copy() for x in args[:14]]
        ref = first_contact_kernel(*args)
        got = advance_to_contact(*args, w1, w2, work, R)
        assert got == ref  # floats compared exactly
        found += ref[0] == FOUND
        for x, y in zip(args[:14], before):
            assert np.array_equal(x, y)
    assert found > 50


def test_half_angle_cosine_and_sine_are_the_library_values():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-1, 1, 20_000) * 10.0 ** rng.integers(-30, 3, 20_000),
                        [0.0, -0.0, 2.0 ** -26, -2.0 ** -26, np.nextafter(2.0 ** -26, 0.0)]])
    for angle in x:
        assert _half_cs(angle) == _library_cs(angle), angle


def test_free_rotation_of_near_symmetric_and_triaxial_tops_keeps_the_invariants():
    rng = np.random.default_rng(9)
    for I in (np.array([0.2, 0.7, 0.7 + 4e-16]), np.array([0.3, 0.55, 0.8])):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        L = rng.normal(size=3)
        e0 = rotational_energy(q, L, I)
        steps = free_rotate(q, L, I, 40.0, 0.25, 3)
        assert steps > 1
        assert abs(rotational_energy(q, L, I) / e0 - 1.0) < 1e-13
        assert abs(np.linalg.norm(q) - 1.0) < 1e-15
