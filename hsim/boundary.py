"""Boundary kinds and their kernels: minimum image, wrapping and wall contact.

Every boundary kind supplies the same small protocol, written once and selected by an integer code
that the compiled event loop freezes as a compile-time constant (so an open scene never executes a
single image or wall instruction):

- ``min_image(dx, L, bc)``: displacement component folded to the nearest image (periodic only);
- ``wrap(x, L, bc)``: a coordinate folded into ``[0, L)`` (periodic only);
- ``wall_time(...)`` / ``reflect_wall(...)``: the hard-wall event of a sphere in a walled box.

The shearing sheet (``SHEAR``, Hill's frame: x radial, y azimuthal, z vertical) moves whole
particles between images, so its kernels take vectors: :func:`shear_pair` (the image of a pair,
displacement and relative velocity), :func:`shear_fold` (a particle folded into the box, its
velocity with it), :func:`shear_point` (a point folded) and :func:`slide_deadline`. Their
``L`` is the sheet's kernel array :func:`sheet_array` (docs/theory.md §8).
"""
import numpy as np
from numba import njit

OPEN, PERIODIC, WALLS, SHEAR = 0, 1, 2, 3
KINDS = {"open": OPEN, "periodic": PERIODIC, "walls": WALLS, "shearing_sheet": SHEAR}
Q_SHEAR = 1.5  # the Keplerian shear: the flow is v_y = −(3/2) Ω x
# The sheet's kernel array: the edges (Lz = 0 for an open z), then these slots
SH_RATE, SH_SHIFT, SH_BAND, SH_ASPECT, SH_YREACH = 3, 4, 5, 6, 7
# The aspect ``q`` of the region a particle may stray in before its refresh: the ellipsoid
# ``d_x² + (d_y/q)² + d_z² ≤ s²`` about its anchor, ``q`` times as long in y, along which the
# shear flow carries it (hsim.predict.refresh_time; hsim.engine.system._sheet_skin for the
# measured choice). A power of two (``d_y/q`` is exact); a box
# too short in y for it takes a smaller one (hsim.engine.system.sheet_aspect).
SHEAR_ASPECT = 8.0
# The fraction ``α`` of its skin that a particle near the radial boundary may stray from its
# anchor; its anchor's image slides the rest (slide_deadline). Led ``a α s`` ahead
# (hsim.engine.events.anchor_point, ``a`` the sheet's lead 0.9) it flies ``(1 + a) α s`` at about
# ``w/2`` in ``2 (1 + a) α s / w``; the slide allows ``2 (1 − α) s / w``: equal at
# ``α = 1/(2 + a)``. Against ``α = 1/2`` without a lead, a patch of N = 4000 at τ = 0.25 made
# 7 % fewer refreshes and ran 6 % faster.
SHEAR_STRAY = 1.0 / 2.9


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


def sheet_array(Lx, Ly, Lz, omega, band):
    """The kernel array of a shearing sheet: ``[Lx, Ly, Lz, w, S₀, b, q, g]``.

    ``w = (3/2) Ω Lx`` is the speed at which the images across the radial boundary slide in y,
    ``S₀`` the shift of the outer image at the time origin (set by :func:`set_shift`), ``b`` the
    largest reach ``R + skin`` (the band along the radial boundary whose particles have
    neighbours across it), ``q`` the aspect of the stray region (:data:`SHEAR_ASPECT`) and ``g``
the factor from a reach ``R + s`` to the y reach ``R + q s`` (at least, for every particle;
:func:`hsim.engine.cells.sheet_collect`); both are 1 until the system sets them.
``Lz = 0`` leaves z open; ``Lz > 0`` makes it periodic.
    """
    return np.array([Lx, Ly, Lz, Q_SHEAR * omega * Lx, 0.0, band, 1.0, 1.0], dtype=np.float64)


def set_shift(L, t_abs):
    """Put the image shift at absolute time ``t_abs``, ``S = w t mod Ly``, into ``L``."""
    L[SH_SHIFT] = float(np.fmod(L[SH_RATE] * t_abs, L[1]))


@njit(cache=True, _nrt=False, inline="always")
def shift_at(t, L):
    """The y shift ``S(t) = S₀ + w t`` of the outer image at origin-relative time ``t``: the image
    of a particle at ``(x, y)`` across the outer radial boundary is at ``(x + Lx, y − S)`` and
    moves ``w`` slower in y (unreduced; :func:`fold_y` reduces)."""
    return L[SH_SHIFT] + L[SH_RATE] * t


@njit(cache=True, _nrt=False, inline="always")
def fold_y(y, Ly):
    """``y`` folded into ``[−Ly/2, Ly/2)`` (any ``y``).

    Inside ``|y| < Ly/4`` the floor is 0, so the fold returns ``y`` itself, bit for bit; there
    it skips the division (the sheet's neighbour search folds every candidate's ``dy``: the
    refreshes of a ring patch ran 4–5 % faster)."""
    if abs(y) < 0.25 * Ly:
        return y
    return y - Ly * np.floor(y / Ly + 0.5)


@njit(cache=True, _nrt=False, inline="always")
def shear_pair(dx, dy, dz, dvy, t, L):
    """The nearest image of a pair in the sheet: ``(dx, dy, dz, dvy)`` of ``j`` relative to ``i``
    at time ``t``, both as stored (any image). Across the radial boundary ``j``'s image at
    ``x_j ∓ Lx`` is at ``y_j ± S(t)`` and moves ``±w`` in y relative to ``j``; then y and (if
    periodic) z are folded. The same bits, negated, for ``(j, i)``."""
    Lx = L[0]
    if dx > 0.5 * Lx:
        dx -= Lx
        dy += shift_at(t, L)
        dvy += L[SH_RATE]
    elif dx < -0.5 * Lx:
        dx += Lx
        dy -= shift_at(t, L)
        dvy -= L[SH_RATE]
    dy = fold_y(dy, L[1])
    if L[2] > 0.0:
        dz = dz - L[2] * np.floor(dz / L[2] + 0.5)
    return dx, dy, dz, dvy


@njit(cache=True, _nrt=False, inline="always")
def shear_fold(x, y, z, vy, t, L):
    """A particle at ``(x, y, z)`` with azimuthal velocity ``vy`` at time ``t``, folded into the
    box ``[−Lx/2, Lx/2) × [−Ly/2, Ly/2)`` (× ``[−Lz/2, Lz/2)`` if z is periodic): across the
    radial boundary it becomes its own image, ``y ± S(t)``, ``vy ± w``. The same particle, so
    every prediction made for it stays valid."""
    Lx = L[0]
    if x >= 0.5 * Lx:
        x -= Lx
        y += shift_at(t, L)
        vy += L[SH_RATE]
    elif x < -0.5 * Lx:
        x += Lx
        y -= shift_at(t, L)
        vy -= L[SH_RATE]
    y = fold_y(y, L[1])
    if L[2] > 0.0:
        z = z - L[2] * np.floor(z / L[2] + 0.5)
    return x, y, z, vy


@njit(cache=True, _nrt=False, inline="always")
def slide_deadline(t, ax, reach_i, skin_i, L):
    """The re-anchor deadline of a particle anchored at ``t`` with radial anchor coordinate
    ``ax``: ``t + 2 (1 − α) q skin/w`` (``α`` = :data:`SHEAR_STRAY`, ``q`` the aspect
    ``L[SH_ASPECT]``) if it may have neighbours across the radial boundary
    (``|ax| > Lx/2 − reach_i − b``), else ``inf``.

    Such a particle may stray only ``α`` of its stray ellipsoid from its anchor
    (:func:`hsim.predict.refresh_time`), and the image of its anchor slides (in y)
    ``w·(t' − t)/2 ≤ (1 − α) q skin`` before the deadline. For a pair listed at the later of
    their anchor times ``T`` the slide ``δ ≤ (1 − α) q (s_i + s_j)`` and the strays
    ``α E(s_i + s_j)`` stay inside ``E(s_i + s_j)`` (a point of the one plus a y offset of at
    most ``(1 − α)`` of the other's y semi-axis is a convex combination of two points of it),
    which the list test covers: the pair cannot touch unlisted through a sliding image
    (docs/theory.md §8).
    """
    if abs(ax) > 0.5 * L[0] - reach_i - L[SH_BAND]:
        return t + 2.0 * (1.0 - SHEAR_STRAY) * L[SH_ASPECT] * skin_i / L[SH_RATE]
    return np.inf


@njit(cache=True)
def sheet_max_overlap(p, rad, L, t, nl, nn):
    """Largest ``1 − r/(R_i + R_j)`` in the sheet over positions ``p`` at origin-relative time
    ``t`` (nearest images with the shift ``S(t)``), over the listed pairs ``nl``/``nn`` (0 if
    none overlap)."""
    worst = 0.0
    for i in range(p.shape[0]):
        for q in range(nn[i]):
            worst = max(worst, _sheet_overlap(i, nl[i, q], p, rad, L, t))
    return worst


@njit(cache=True)
def sheet_max_overlap_all(p, rad, L, t):
    """:func:`sheet_max_overlap` over all pairs."""
    worst = 0.0
    for i in range(p.shape[0]):
        for j in range(i + 1, p.shape[0]):
            worst = max(worst, _sheet_overlap(i, j, p, rad, L, t))
    return worst


@njit(cache=True, inline="always")
def _sheet_overlap(i, j, p, rad, L, t):
    dim = p.shape[1]
    dz = p[j, 2] - p[i, 2] if dim > 2 else 0.0
    dx, dy, dz, _ = shear_pair(p[j, 0] - p[i, 0], p[j, 1] - p[i, 1], dz, 0.0, t, L)
    return 1.0 - np.sqrt(dx * dx + dy * dy + dz * dz) / (rad[i] + rad[j])


@njit(cache=True)
def sheet_displacements(pos, anchor, L):
    """``pos − anchor`` at the nearest image, row by row, both at time 0."""
    n, dim = pos.shape
    d = np.zeros((n, dim))
    for i in range(n):
        dz = pos[i, 2] - anchor[i, 2] if dim > 2 else 0.0
        dx, dy, dz, _ = shear_pair(pos[i, 0] - anchor[i, 0], pos[i, 1] - anchor[i, 1], dz, 0.0,
                                   0.0, L)
        d[i, 0] = dx
        d[i, 1] = dy
        if dim > 2:
            d[i, 2] = dz
    return d


@njit(cache=True, _nrt=False, inline="always")
def image_speed(a, b, pos, L):
    """The y velocity of ``b``'s image nearest ``a`` less ``b``'s own (``0`` or ``±w``), both at
    one time: a collision across the radial boundary is resolved with it added to ``b``'s
    velocity, and taken off after (the laws see the relative velocity of the touching images)."""
    dx = pos[b, 0] - pos[a, 0]
    if dx > 0.5 * L[0]:
        return L[SH_RATE]
    if dx < -0.5 * L[0]:
        return -L[SH_RATE]
    return 0.0
