"""Foresight: when do two spheres on straight lines touch, and when must a particle be refreshed.

All predictions are pure functions of the two particles' stored states ``(x, v, t_local)``. The
pair time is evaluated from the later of the two local times, whoever asks and whenever, so the
fast engine and the reference engine produce bit-identical event times (docs/theory.md §1).
"""
import numpy as np
from numba import njit

from .boundary import SH_ASPECT, SHEAR, SHEAR_STRAY, min_image, shear_pair


@njit(cache=True, _nrt=False)
def contact_dt(r2, b, v2, s2):
    """Stable time to contact of two spheres (Bannerman et al. 2014; docs/theory.md §1).

    With ``b = r·v`` and ``c = r² − s²``: no event if ``b ≥ 0`` or ``b² − v²c ≤ 0``; otherwise
    ``dt = c / (−b + sqrt(b² − v² c))``, which does not cancel when ``r² ≈ s²``. Overlapping (or
    touching) and approaching collides now, ``dt = 0``; overlapping and receding gets no event.
    """
    if b >= 0.0:
        return np.inf
    c = r2 - s2
    if c <= 0.0:
        return 0.0
    disc = b * b - v2 * c
    if disc <= 0.0:
        return np.inf
    return c / (-b + np.sqrt(disc))


@njit(cache=True, inline="always")
def _relative(i, j, pos, vel, tloc, L, dim, bc, current=False):
    """``(t0, r², r·v, v²)`` of ``j`` relative to ``i`` at ``t0 = max(t_i, t_j)``, minimum image.

    ``current`` (a compile-time constant) promises ``t_i ≥ t_j``, as for a particle just moved
    to the time of its event: then ``t0 = t_i`` and ``i`` is not advanced, which is the same
    bits (``x + v·0 = x``) for fewer operations and registers.
    """
    if current:
        t0 = tloc[i]
    else:
        t0 = max(tloc[i], tloc[j])
    dti = t0 - tloc[i]
    dtj = t0 - tloc[j]
    if bc == SHEAR:
        r2, b, v2 = _sheet_relative(i, j, dti, dtj, t0, pos, vel, L, dim, 1.0)
        return t0, r2, b, v2
    r2 = 0.0
    b = 0.0
    v2 = 0.0
    for k in range(dim):
        if current:
            xi = pos[i, k]
        else:
            xi = pos[i, k] + vel[i, k] * dti
        dx = min_image((pos[j, k] + vel[j, k] * dtj) - xi, L[k], bc)
        dv = vel[j, k] - vel[i, k]
        r2 += dx * dx
        b += dx * dv
        v2 += dv * dv
    return t0, r2, b, v2


@njit(cache=True, inline="always")
def _sheet_relative(i, j, dti, dtj, t0, pos, vel, L, dim, scale):
    """``(r², r·v, v²)`` of ``j``'s nearest image relative to ``i`` in the shearing sheet at
    ``t0`` (:func:`hsim.boundary.shear_pair`: across the radial boundary the image is shifted
    and moves at the shear offset; the relative motion stays a straight line). The relative
    velocity is divided by ``scale`` (1, or :func:`_scaled_contact_dt`'s largest component)."""
    dx = (pos[j, 0] + vel[j, 0] * dtj) - (pos[i, 0] + vel[i, 0] * dti)
    dy = (pos[j, 1] + vel[j, 1] * dtj) - (pos[i, 1] + vel[i, 1] * dti)
    dz = 0.0
    dvz = 0.0
    if dim > 2:
        dz = (pos[j, 2] + vel[j, 2] * dtj) - (pos[i, 2] + vel[i, 2] * dti)
        dvz = vel[j, 2] - vel[i, 2]
    dx, dy, dz, dvy = shear_pair(dx, dy, dz, vel[j, 1] - vel[i, 1], t0, L)
    dvx = vel[j, 0] - vel[i, 0]
    if scale != 1.0:
        dvx /= scale
        dvy /= scale
        dvz /= scale
    r2 = dx * dx + dy * dy + dz * dz
    b = dx * dvx + dy * dvy + dz * dvz
    v2 = dvx * dvx + dvy * dvy + dvz * dvz
    return r2, b, v2


@njit(cache=True, inline="always")
def pair_time(i, j, pos, vel, tloc, rad, L, dim, bc):
    """Absolute (origin-relative) contact time of spheres ``i`` and ``j``, or ``inf``.

    Both are advanced to ``t0 = max(t_i, t_j)`` and the minimum image at ``t0`` is used; the
    caller guarantees (by refresh events) that no other image can be reached first.
    """
    t0, r2, b, v2 = _relative(i, j, pos, vel, tloc, L, dim, bc)
    s = rad[i] + rad[j]
    dt = contact_dt(r2, b, v2, s * s)
    if dt == np.inf and v2 < TINY_V2 and b <= 0.0:  # speeds whose squares underflow: rescale
        dt = _scaled_contact_dt(i, j, pos, vel, t0 - tloc[i], t0 - tloc[j], s, L, dim, bc)
    return t0 + dt


@njit(cache=True, inline="always")
def pair_time_before(i, j, best, pos, vel, tloc, rad, L, dim, bc):
    """:func:`pair_time` bit for bit, or ``inf`` when that time is certainly later than ``best``.

    The root is skipped (Smallenburg 2022) when even the lower bound ``dt ≥ c/(−2b)`` (the
    denominator ``−b + √(b² − v²c)`` is at most ``−2b``) lies beyond ``best``. The bound is
    widened by a relative 1e-10 and by :func:`skip_slack` ``(best)``, more than the rounding of
    both sides and of ``t0 + dt``, so a time that would have tied with or beaten ``best`` is
    never skipped.
    """
    return pair_time_within(i, j, best, skip_slack(best), 0.0, pos, vel, tloc, rad, L, dim, bc,
                            False)


@njit(cache=True, _nrt=False)
def skip_slack(best):
    """The absolute widening ``1e-15 |best| + 1e-300`` of :func:`pair_time_before`'s bound."""
    return abs(best) * 1e-15 + 1e-300


@njit(cache=True, _nrt=False)
def skip_bound(best, t0, slack):
    """``−2h`` for the horizon ``h = (best − t0)(1 + 1e-10) + slack``, how far past ``t0`` a root
    may lie and not be skipped: the factor of :func:`pair_bound`'s test ``c > −2b·h``, formed
    once per ``best`` so that each pair pays one multiply (``b·(−2h)`` is ``(−2b)·h`` bit for
    bit: doubling is exact)."""
    return -2.0 * ((best - t0) * (1.0 + 1e-10) + slack)


@njit(cache=True, inline="always")
def pair_time_within(i, j, best, slack, bound, pos, vel, tloc, rad, L, dim, bc, current):
    """:func:`pair_time_before` with its slack ``skip_slack(best)`` given, which a prediction
    computes once for all its pairs, and ``current`` as in :func:`_relative` (constants).

    With ``current`` every pair starts from ``t0 = t_i``, so the caller also gives the bound
    ``bound = skip_bound(best, t_i, slack)``, computed only when ``best`` changes;
    otherwise ``bound`` is unused and the bound is formed per pair.
    """
    skipped, t0, r2, b, v2, s = pair_bound(i, j, best, slack, bound, pos, vel, tloc, rad, L,
                                           dim, bc, current)
    if skipped:
        return np.inf
    return pair_root(i, j, t0, r2, b, v2, s, pos, vel, tloc, L, dim, bc)


@njit(cache=True, inline="always")
def pair_bound(i, j, best, slack, bound, pos, vel, tloc, rad, L, dim, bc, current):
    """The first half of :func:`pair_time_within`: ``(skipped, t0, r², b, v², s)``, where
    ``skipped`` says that the pair's time is certainly later than ``best`` (its root need not
    be taken) and the rest is what :func:`pair_root` takes. A loop over pairs goes straight to
    the next one when ``skipped``, with no time to compare."""
    t0, r2, b, v2 = _relative(i, j, pos, vel, tloc, L, dim, bc, current)
    s = rad[i] + rad[j]
    if not current:
        bound = skip_bound(best, t0, slack)
    # One test rejects receding pairs too: for b ≥ 0 the right side is ≤ 0 < c (apart from
    # touching pairs and b = 0 with best = inf, which contact_dt sends to inf). A separate
    # b ≥ 0 test is a coin-flip branch, mispredicted for half of all pairs. Speeds whose
    # squares underflow are never skipped: pair_root rescues them.
    skipped = (r2 - s * s > b * bound) & (v2 >= TINY_V2)
    return skipped, t0, r2, b, v2, s


@njit(cache=True, inline="always")
def pair_root(i, j, t0, r2, b, v2, s, pos, vel, tloc, L, dim, bc):
    """The second half of :func:`pair_time_within`: ``t0 + dt`` from :func:`pair_bound`'s
    ``(t0, r², b, v², s)``, with :func:`pair_time`'s rescue of speeds whose squares underflow."""
    dt = contact_dt(r2, b, v2, s * s)
    # pair_time's rescue, written out: calling pair_time doubled the compile time, and a shared
    # helper cost 8 % in the event loop (one run, N = 10^4, eta = 0.5)
    if v2 < TINY_V2 and dt == np.inf and b <= 0.0:
        dt = _scaled_contact_dt(i, j, pos, vel, t0 - tloc[i], t0 - tloc[j], s, L, dim, bc)
    return t0 + dt


TINY_V2 = 1e-280  # below this |v|², b² and v² c lose digits or underflow to zero


@njit(cache=True, _nrt=False)
def _scaled_contact_dt(i, j, pos, vel, dti, dtj, s, L, dim, bc):
    """:func:`contact_dt` with the relative velocity scaled to unit size first.

    For relative speeds below ~1e-140, ``b²`` and ``v² c`` underflow and an approaching pair
    would get no event; with ``v = w v̂`` the contact time is ``dt(v̂)/w``, computed without
    underflow (rare: only the end of a collapse's velocity iteration gets here).
    """
    w = 0.0
    for k in range(dim):
        w = max(w, abs(vel[j, k] - vel[i, k]))
    if bc == SHEAR:  # not rescued: the image offset needs the pair's time (which this lacks)
        return np.inf  # and sheets do not collapse to relative speeds of 1e-140
    if w == 0.0:
        return np.inf
    r2 = 0.0
    b = 0.0
    v2 = 0.0
    for k in range(dim):
        dx = min_image((pos[j, k] + vel[j, k] * dtj) - (pos[i, k] + vel[i, k] * dti), L[k], bc)
        dv = (vel[j, k] - vel[i, k]) / w
        r2 += dx * dx
        b += dx * dv
        v2 += dv * dv
    return contact_dt(r2, b, v2, s * s) / w


@njit(cache=True, _nrt=False)
def refresh_time(i, pos, vel, tloc, anchor, skin, L, dim, bc, slide):
    """Time at which particle ``i`` is ``skin[i]`` away from its anchor (last refresh point).

    Solves ``|d + v t| = skin`` for the exit root, ``t = (−b + √D)/v²`` or, for ``b > 0``,
    ``t = −c/(b + √D)`` so that nothing cancels; ``d`` is the displacement at ``t_local``.

    In the shearing sheet (``slide`` its deadlines, :func:`hsim.boundary.slide_deadline`) a
    particle strays in an ellipsoid ``q`` times as long in y (``q`` =
    :data:`hsim.boundary.SHEAR_ASPECT` or less, ``L[SH_ASPECT]``); one with a finite deadline
    only ``α`` of it (``α`` = :data:`hsim.boundary.SHEAR_STRAY`), and is refreshed at its
    deadline if that is sooner; ``d`` and ``v`` are those of the nearest image of its anchor.
    """
    if bc == SHEAR:
        return _sheet_refresh_time(i, pos, vel, tloc, anchor, skin, L, dim, slide)
    d2 = 0.0
    b = 0.0
    v2 = 0.0
    for k in range(dim):
        d = min_image(pos[i, k] - anchor[i, k], L[k], bc)
        v = vel[i, k]
        d2 += d * d
        b += d * v
        v2 += v * v
    return _exit_time(tloc[i], d2, b, v2, skin[i])


@njit(cache=True, _nrt=False, inline="always")
def _sheet_refresh_time(i, pos, vel, tloc, anchor, skin, L, dim, slide):
    """:func:`refresh_time` in the shearing sheet: the exit from the ellipsoid
    ``d_x² + (d_y/q)² + d_z² = s²`` (``q`` = ``L[SH_ASPECT]``, a power of two: the scaled
    coordinates are exact), the sphere's root in ``(d_x, d_y/q, d_z)``."""
    dz = pos[i, 2] - anchor[i, 2] if dim > 2 else 0.0
    dx, dy, dz, vy = shear_pair(pos[i, 0] - anchor[i, 0], pos[i, 1] - anchor[i, 1], dz,
                                vel[i, 1], tloc[i], L)
    dy = dy / L[SH_ASPECT]
    vy = vy / L[SH_ASPECT]
    vx = vel[i, 0]
    vz = vel[i, 2] if dim > 2 else 0.0
    d2 = dx * dx + dy * dy + dz * dz
    b = dx * vx + dy * vy + dz * vz
    v2 = vx * vx + vy * vy + vz * vz
    deadline = slide[i]
    if deadline < np.inf:
        return min(_exit_time(tloc[i], d2, b, v2, SHEAR_STRAY * skin[i]),
                   max(deadline, tloc[i]))
    return _exit_time(tloc[i], d2, b, v2, skin[i])


@njit(cache=True, _nrt=False, inline="always")
def _exit_time(t, d2, b, v2, skin):
    """``t`` plus the exit root of ``|d + v u| = skin`` (:func:`refresh_time`)."""
    if v2 == 0.0:
        return np.inf
    c = d2 - skin * skin
    disc = b * b - v2 * c
    if disc < 0.0:
        disc = 0.0
    if b > 0.0:
        dt = -c / (b + np.sqrt(disc))
    else:
        dt = (-b + np.sqrt(disc)) / v2
    if dt < 0.0:
        dt = 0.0
    return t + dt


@njit(cache=True)
def pair_times_with(i, pos, vel, tloc, rad, L, dim, bc):
    """``pair_time`` of ``i`` with every particle (``inf`` with itself), each as ``(lo, hi)``."""
    n = pos.shape[0]
    out = np.full(n, np.inf)
    for j in range(n):
        if j < i:
            out[j] = pair_time(j, i, pos, vel, tloc, rad, L, dim, bc)
        elif j > i:
            out[j] = pair_time(i, j, pos, vel, tloc, rad, L, dim, bc)
    return out


@njit(cache=True)
def any_contact_ahead(pos, vel, tloc, rad, L, dim, bc):
    """Whether any pair can still touch (all pairs, O(N²)); used to end free flight in open boxes."""
    n = pos.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            if pair_time(i, j, pos, vel, tloc, rad, L, dim, bc) < np.inf:
                return True
    return False
