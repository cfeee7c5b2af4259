"""Merging in caller-given scratch (hsim.aggregates.rigid, hsim.aggregates.contact;
docs/theory.md §6).

- :func:`.rigid.merge_in` (the engine's merge, in a block of scratch it reuses) writes what
  :func:`.rigid.merge_kernel` writes, bit for bit, whatever the scratch held before (filled
  with NaNs here: a value read before it is written would show), and conserves mass, momentum
  and angular momentum;
- :func:`.contact.contact_velocity_in` is :func:`.contact.contact_velocity` bit for bit.
"""
import numpy as np

from hsim.aggregates import RigidBody, bpca
from hsim.aggregates.contact import contact_velocity, contact_velocity_in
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
