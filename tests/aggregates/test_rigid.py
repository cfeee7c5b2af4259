"""Merging and bouncing in caller-given scratch (hsim.aggregates.rigid, hsim.aggregates.contact;
docs/theory.md §6).

- :func:`.rigid.merge_in` (the engine's merge, in a block of scratch it reuses) writes what
  :func:`.rigid.merge_kernel` writes, bit for bit, whatever the scratch held before (filled
  with NaNs here: a value read before it is written would show), and conserves mass, momentum
  and angular momentum;
- :func:`.contact.contact_velocity_in` is :func:`.contact.contact_velocity` bit for bit, and
  :func:`.contact.bounce_in` (the engine's bounce, in the same block) is
  :func:`.contact.bounce_kernel` bit for bit, smooth and rough, 2D and 3D, momentum kept.
"""
import numpy as np

from hsim.aggregates import RigidBody, bpca
from hsim.aggregates.contact import (BOUNCE_WORK, bounce_in, bounce_kernel, contact_velocity,
                                     contact_velocity_in)
from hsim.aggregates.rigid import MERGE_WORK, merge_in, merge_kernel


def _body(rng, n, dim, spin):
    x = bpca(n, dim, a=0.5, seed=int(rng.integers(1 << 30))) if n > 1 else np.zeros((1, dim))
    w = (rng.normal(size=3) if dim == 3 else rng.normal(size=1)) * spin
    return RigidBody.from_spheres(x + rng.normal(size=dim) * 3.0, radii=0.5, masses=1.0,
                                  velocity=rng.normal(size=dim), spin=w)


def _state(b):
    return (b.position, b.velocity, b.quaternion, b.angular_momentum, b.inertia, b.mass,
            b.offsets)


def test_merge_in_scratch_is_the_allocating_merge_bit_for_bit():
    rng = np.random.default_rng(8)
    for trial in range(150):
        dim = 2 if trial % 4 == 0 else 3
        a = _body(rng, int(rng.integers(1, 6)), dim, float(trial % 3 != 0))
        b = _body(rng, int(rng.integers(1, 6)), dim, float(trial % 2))
        n = a.n_members + b.n_members
        out1 = [np.empty(3), np.empty(3), np.empty(4), np.empty(3), np.empty(3), np.empty((n, 3))]
        out2 = [np.full(x.shape, np.nan) for x in out1]
        lost1 = merge_kernel(*_state(a), *_state(b), dim, *out1)
        work = np.full(MERGE_WORK, np.nan).reshape((6, 3, 3))
        lost2 = merge_in(*_state(a), *_state(b), dim, *out2, work)
        assert lost1 == lost2
        for x, y in zip(out1, out2):
            assert np.array_equal(x, y)
        X, V, q, L, I, off = out2
        M = a.mass + b.mass
        assert np.allclose(M * V, a.mass * a.velocity + b.mass * b.velocity, atol=1e-12)
        Ltot = a.total_angular_momentum(X) + b.total_angular_momentum(X)
        assert np.allclose(L, Ltot, atol=1e-11)
        assert lost2 >= -1e-12  # sticking never gains energy


def test_scratch_contact_velocity_is_the_allocating_one_bit_for_bit():
    rng = np.random.default_rng(2)
    for trial in range(100):
        a = _body(rng, int(rng.integers(1, 5)), 3, 1.0)
        b = _body(rng, int(rng.integers(1, 5)), 3, float(trial % 2))
        P = 0.5 * (a.position + b.position) + rng.normal(size=3) * 0.1
        args = (a.position, a.velocity, a.quaternion, a.angular_momentum, a.inertia,
                b.position, b.velocity, b.quaternion, b.angular_momentum, b.inertia, P)
        u1 = np.empty(3)
        u2 = np.full(3, np.nan)
        contact_velocity(*args, u1)
        contact_velocity_in(*args, u2, np.full((3, 3), np.nan))
        assert np.array_equal(u1, u2)
        assert np.isfinite(u2).all()


def test_scratch_bounce_is_the_allocating_bounce_bit_for_bit():
    rng = np.random.default_rng(12)
    for trial in range(120):
        dim = 2 if trial % 3 == 0 else 3
        a = _body(rng, int(rng.integers(1, 5)), dim, 1.0)
        b = _body(rng, int(rng.integers(1, 5)), dim, float(trial % 2))
        n = b.position - a.position
        n /= np.linalg.norm(n)
        P = 0.5 * (a.position + b.position)
        b.velocity = a.velocity - n * rng.uniform(0.5, 2.0)  # approaching
        rough = trial % 2 == 0
        law = (0.7, rough, -0.4 if rough else 1.0, dim)
        s1 = [a.velocity.copy(), a.angular_momentum.copy(), b.velocity.copy(),
              b.angular_momentum.copy()]
        s2 = [x.copy() for x in s1]
        r1 = bounce_kernel(a.position, s1[0], a.quaternion, s1[1], a.inertia, a.mass,
                           b.position, s1[2], b.quaternion, s1[3], b.inertia, b.mass, P, n, *law)
        r2 = bounce_in(a.position, s2[0], a.quaternion, s2[1], a.inertia, a.mass,
                       b.position, s2[2], b.quaternion, s2[3], b.inertia, b.mass, P, n, *law,
                       np.full(BOUNCE_WORK, np.nan))
        assert r1 == r2 and r2[1] < 0.0
        for x, y in zip(s1, s2):
            assert np.array_equal(x, y)
        p0 = a.mass * a.velocity + b.mass * b.velocity
        assert np.allclose(a.mass * s2[0] + b.mass * s2[2], p0, atol=1e-12)
