"""Free rotation's short cuts give the bits of the full formulas (hsim.aggregates.rotation;
docs/theory.md §6).

- a body turn below ``|α/2| = 2^-27`` (:func:`.rotation._body_turn`, the turns of a
  near-symmetric top's ``H_R`` and of a dimer's ``H_S`` body turn) leaves out the products with
  ``c = 1`` and ``cos α``: ``s² < 2^-54`` makes ``1 − s²`` round to 1, so the result is the full
  formula's with ``(c, s) = (1, α/2)`` bit for bit, on every axis, up to the threshold;
- the in-place eigen-solve of a merge (:func:`.rotation.principal_frame_in`) is
  :func:`.rotation.principal_frame` bit for bit, whatever its scratch held.
"""
import math

import numpy as np
from numba import njit

from hsim.aggregates.rotation import _body_turn, principal_frame, principal_frame_in


@njit(cache=True)
def _full_turn(q0, q1, q2, q3, l0, l1, l2, axis, angle):
    """The body turn as written for any angle, with the half-angle pair ``(1, α/2)``."""
    c = 1.0
    s = 0.5 * angle
    ca = c * c - s * s
    sa = 2.0 * s * c
    if axis == 0:
        return (q0 * c - q1 * s, q1 * c + q0 * s, q2 * c + q3 * s, q3 * c - q2 * s,
                l0, ca * l1 + sa * l2, -sa * l1 + ca * l2)
    if axis == 1:
        return (q0 * c - q2 * s, q1 * c - q3 * s, q2 * c + q0 * s, q3 * c + q1 * s,
                -sa * l2 + ca * l0, l1, ca * l2 + sa * l0)
    return (q0 * c - q3 * s, q1 * c + q2 * s, q2 * c - q1 * s, q3 * c + q0 * s,
            ca * l0 + sa * l1, -sa * l0 + ca * l1, l2)


@njit(cache=True)
def _turn(q0, q1, q2, q3, l0, l1, l2, axis, angle):
    return _body_turn(q0, q1, q2, q3, l0, l1, l2, axis, angle)


def test_tiny_body_turns_are_the_full_formula_bit_for_bit():
    rng = np.random.default_rng(11)
    edge = np.nextafter(2.0 ** -26, 0.0)  # the largest angle of the short form
    angles = np.concatenate([rng.uniform(-1, 1, 3000) * 2.0 ** -26
                             * 10.0 ** -rng.integers(0, 300, 3000),
                             [0.0, -0.0, edge, -edge, 5e-324]])
    for k, angle in enumerate(angles):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        if k % 7 == 0:
            q[rng.integers(4)] = 0.0
        lb = rng.normal(size=3) * 10.0 ** rng.integers(-20, 3)
        axis = k % 3
        got = _turn(*q, *lb, axis, angle)
        ref = _full_turn(*q, *lb, axis, angle)
        assert np.array_equal(np.array(got).view(np.int64), np.array(ref).view(np.int64)), angle


def test_body_turns_above_the_threshold_still_turn():
    # at 2^-26 the library's pair is taken: the turn is a rotation by the angle
    q0, q1, q2, q3, l0, l1, l2 = _turn(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0, 0.5)
    assert math.isclose(l1, math.cos(0.5), rel_tol=1e-15)
    assert math.isclose(l2, -math.sin(0.5), rel_tol=1e-15)
    assert math.isclose(q0, math.cos(0.25), rel_tol=1e-15)


def test_in_place_principal_frame_is_the_allocating_one_bit_for_bit():
    rng = np.random.default_rng(4)
    for trial in range(200):
        M = rng.normal(size=(3, 3))
        A = M @ M.T + 0.1 * np.eye(3)
        if trial % 4 == 0:  # a dimer-like tensor: two moments equal up to round-off
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
            A = 0.2 * np.eye(3) + 0.5 * (np.eye(3) - np.outer(d, d))
        dim = 2 if trial % 5 == 0 else 3
        if dim == 2:
            A[0, 2] = A[2, 0] = A[1, 2] = A[2, 1] = 0.0
        ev, V = np.empty(3), np.empty((3, 3))
        principal_frame(A.copy(), dim, ev, V)
        ev2, V2, S = np.full(3, np.nan), np.full((3, 3), np.nan), np.full((3, 3), np.nan)
        principal_frame_in(A.copy(), dim, ev2, V2, S)
        assert np.array_equal(ev, ev2) and np.array_equal(V, V2)
