"""Boundary kinds and their kernels: minimum image, wrapping and wall contact.

Every boundary kind supplies the same small protocol, written once and selected by an integer code
that the compiled event loop freezes as a compile-time constant (so an open scene never executes a
single image or wall instruction):

- ``min_image(dx, L, bc)``: displacement component folded to the nearest image (periodic only);
- ``wrap(x, L, bc)``: a coordinate folded into ``[0, L)`` (periodic only);
- ``wall_time(...)`` / ``reflect_wall(...)``: the hard-wall event of a sphere in a walled box.
"""
import numpy as np
from numba import njit

OPEN, PERIODIC, WALLS = 0, 1, 2
KINDS = {"open": OPEN, "periodic": PERIODIC, "walls": WALLS}


@njit(cache=True, _nrt=False)
def min_image(dx, L, bc):
    """Nearest-image displacement for periodic boxes, ``dx`` otherwise.

    Valid for ``|dx| < 3L/2``, which holds for every displacement hsim forms: positions are
    kept in ``[0, L)`` and no particle strays further than its skin before a refresh. Two
    compares instead of a division make image work nearly free away from the box edge.
    """
    if bc == PERIODIC:
        if dx > 0.5 * L:
            return dx - L
        if dx < -0.5 * L:
            return dx + L
    return dx


@njit(cache=True, _nrt=False)
def wrap(x, L, bc):
    """Fold ``x`` into ``[0, L)`` for periodic boxes (valid for ``−L ≤ x < 2L``); identity else."""
    if bc == PERIODIC:
        if x >= L:
            x -= L
        elif x < 0.0:
            x += L
            if x >= L:  # x a few ulp below zero rounds up to exactly L
                x = 0.0
    return x


@njit(cache=True, _nrt=False)
def wall_time(i, pos, vel, tloc, rad, L, dim):
    """Earliest time sphere ``i`` touches a wall of the box ``[0, L]^d``; returns ``(t, code)``.

    ``code = 2k`` for the lower wall of axis ``k`` and ``2k + 1`` for the upper one. A sphere already
    touching or past a wall and moving outward hits it at once (``dt = 0``), mirroring the
    invalid-state rule of pair contacts (docs/theory.md §1).
    """
    best = np.inf
    code = -1
    R = rad[i]
    for k in range(dim):
        v = vel[i, k]
        if v > 0.0:
            dt = (L[k] - R - pos[i, k]) / v
            c = 2 * k + 1
        elif v < 0.0:
            dt = (R - pos[i, k]) / v
            c = 2 * k
        else:
            continue
        if dt < 0.0:
            dt = 0.0
        if dt < best:
            best = dt
            code = c
    return tloc[i] + best, code


@njit(cache=True, _nrt=False)
def reflect_wall(i, code, vel, mass, e_wall):
    """Reflect the normal velocity of sphere ``i`` off wall ``code``: ``v_n → −e v_n``.

    Returns the kinetic energy dissipated, ``(m/2)(1 − e²) v_n²``.
    """
    k = code // 2
    v = vel[i, k]
    vel[i, k] = -e_wall * v
    return 0.5 * mass[i] * (1.0 - e_wall * e_wall) * v * v
