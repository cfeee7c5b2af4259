"""Run diagnostics: conserved quantities, counters and the largest overlap."""
import numpy as np
from numba import njit

from .boundary import min_image
from .engine.events import ACCUM_NAMES, COUNTER_NAMES


@njit(cache=True)
def max_overlap_pairs(p, rad, L, dim, bc, nl, nn):
    """Largest ``1 − r/(R_i + R_j)`` over listed pairs (0 if none overlap)."""
    worst = 0.0
    for i in range(p.shape[0]):
        for q in range(nn[i]):
            j = nl[i, q]
            if j <= i:
                continue
            r2 = 0.0
            for k in range(dim):
                d = min_image(p[j, k] - p[i, k], L[k], bc)
                r2 += d * d
            s = rad[i] + rad[j]
            if r2 < s * s:
                worst = max(worst, 1.0 - np.sqrt(r2) / s)
    return worst


def kinetic_energy(system):
    """``Σ m v²/2`` (translational)."""
    return float(0.5 * np.sum(system.mass[:, None] * system.vel ** 2))


def momentum(system):
    """Total linear momentum ``Σ m v`` (length ``d``)."""
    return (system.mass[:, None] * system.vel).sum(axis=0)


def angular_momentum(system, p):
    """Orbital angular momentum ``Σ m x × v`` about the origin at positions ``p``.

    ``0`` in 1D, the ``z`` component in 2D, a 3-vector in 3D.
    """
    mv = system.mass[:, None] * system.vel
    if system.dim == 1:
        return 0.0
    if system.dim == 2:
        return float(np.sum(p[:, 0] * mv[:, 1] - p[:, 1] * mv[:, 0]))
    return np.cross(p, mv).sum(axis=0)


def snapshot(system, engine, t_rel):
    """The diagnostics dictionary at origin-relative time ``t_rel``."""
    p = system.positions_at(t_rel)
    d = {
        "kinetic_energy": kinetic_energy(system),
        "momentum": momentum(system),
        "angular_momentum": angular_momentum(system, p),
        "max_overlap": engine.max_overlap(p),
    }
    d.update({k: int(v) for k, v in zip(COUNTER_NAMES, system.counters)})
    d.update({k: float(v) for k, v in zip(ACCUM_NAMES, system.accum)})
    return d
