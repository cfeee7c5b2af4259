"""What happens at an event, shared by the fast and the reference engine.

Both engines apply events through these kernels, in the same order, so that their floating-point
histories are identical and the reference engine can check the fast one event by event.

Event codes of particle ``i`` in a system of ``N`` particles and dimension ``d``:
``0 ≤ code < N`` a collision with particle ``code``; ``N + w`` (``0 ≤ w < 2d``) wall ``w``;
``N + 2d`` a refresh (the particle has moved ``skin`` from its anchor). Ties in time are broken
by the lower particle index, then the lower code.
"""
import numpy as np
from numba import njit

from ..boundary import (PERIODIC, SH_ASPECT, SH_BAND, SHEAR, SHEAR_STRAY, min_image,
                        shear_fold, shear_pair, slide_deadline, wrap)

# counters[...] slots
EVENTS, COLLISIONS, WALL_EVENTS, REFRESHES, STALE, MERGES = range(6)
COUNTER_NAMES = ("events", "collisions", "wall_events", "refreshes", "stale_events", "merges")
# accum[...] slots
# energy_merged: potential energy that merged spheres took inside (hsim.merge); 0 otherwise
DISSIPATED, VIRIAL, MERGED_ENERGY = range(3)
ACCUM_NAMES = ("energy_dissipated", "virial", "energy_merged")
# A shearing sheet's two more slots (reported and checkpointed for sheets only):
# shear_work: the energy the shear gave the patch, at radial crossings (m w u_y each) and in
# collisions across the radial boundary (docs/theory.md, shear-periodic images);
# collisional_flux: Σ_collisions J_y (x_i − x_j), the collisional flux of y momentum in +x
# (Wisdom & Tremaine 1988; hsim.rings.diagnostics.collisional_stress).
SHEAR_WORK, COLL_FLUX = range(3, 5)
SHEET_ACCUM_NAMES = ("shear_work", "collisional_flux")
N_ACCUM = len(ACCUM_NAMES) + len(SHEET_ACCUM_NAMES)

# Status returned by a call of an engine's event loop.
# MERGED: the next event is a contact that merges (the ``merge`` model); nothing of it is
# applied, it stays first in the queue for the driver (:mod:`hsim.merge`).
# GROW, GROW_CELLS: a neighbour list, or the row of a cell of the fast engine's grid, needs
# more room; nothing of the event was applied.
REACHED, BUDGET, GROW, INVALID, COLLAPSED, MERGED, GROW_CELLS = range(7)
NO_END = 2 ** 62  # an ``events_end`` that no run reaches


@njit(cache=True, _nrt=False)
def advance(i, t, pos, vel, tloc, L, dim, bc):
    """Move particle ``i`` on its straight line to time ``t`` and make ``t`` its local time.

    Returns the change of ``v_y²/2`` a fold across the sheet's radial boundary made (``v_y ± w``:
    times ``m_i`` it is the shear's work ``± m w u_y``, ``u_y`` the peculiar azimuthal velocity
    at the boundary); 0 in other boxes."""
    dt = t - tloc[i]
    if bc == SHEAR:  # folded as a whole: across the radial boundary y and v_y change too
        x = pos[i, 0] + vel[i, 0] * dt
        y = pos[i, 1] + vel[i, 1] * dt
        z = pos[i, 2] + vel[i, 2] * dt if dim > 2 else 0.0
        vy0 = vel[i, 1]
        x, y, z, vy = shear_fold(x, y, z, vy0, t, L)
        pos[i, 0] = x
        pos[i, 1] = y
        vel[i, 1] = vy
        if dim > 2:
            pos[i, 2] = z
        tloc[i] = t
        return 0.5 * (vy * vy - vy0 * vy0) if vy != vy0 else 0.0
    for k in range(dim):
        pos[i, k] = wrap(pos[i, k] + vel[i, k] * dt, L[k], bc)
    tloc[i] = t
    return 0.0


@njit(cache=True, _nrt=False)
def contact_normal(i, j, pos, L, dim, bc, n, t):
    """Unit normal from ``i`` to ``j`` into ``n`` (both at the same local time ``t``, which only
    the shearing sheet's image shift reads); returns distance."""
    r2 = 0.0
    if bc == SHEAR:
        dz = pos[j, 2] - pos[i, 2] if dim > 2 else 0.0
        dx, dy, dz, _ = shear_pair(pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1], dz, 0.0,
                                   t, L)
        n[0] = dx
        n[1] = dy
        if dim > 2:
            n[2] = dz
    for k in range(dim):
        if bc != SHEAR:
            n[k] = min_image(pos[j, k] - pos[i, k], L[k], bc)
        r2 += n[k] * n[k]
    r = np.sqrt(r2)
    inv = 1.0 / r
    for k in range(dim):
        n[k] *= inv
    return r


@njit(cache=True, _nrt=False)
def normal_speed(j, vel, n, dim):
    """``v_j · n``."""
    s = 0.0
    for k in range(dim):
        s += vel[j, k] * n[k]
    return s


@njit(cache=True, _nrt=False)
def virial(a, b, r, va, vb, vel, mass, n, dim):
    """The collision virial ``r |Δp_n|`` of a contact at distance ``r`` along ``n`` (from ``a``
    to ``b``), whose normal speeds were ``va`` and ``vb`` before: ``r (m_b Δv_b − m_a Δv_a)·n/2``.

    Both halves are the same momentum; taking both makes the bits symmetric in ``a`` and ``b``
    (swapping them negates ``n`` and both differences exactly), so the fast engine's row order,
    which decides which particle is ``a``, does not reach the pressure.
    """
    db = normal_speed(b, vel, n, dim) - vb
    da = normal_speed(a, vel, n, dim) - va
    return 0.5 * r * (mass[b] * db - mass[a] * da)


@njit(cache=True, _nrt=False, forceinline=True)  # into the loop with cells.refresh
def anchor_point(i, t, pos, vel, tloc, skin, lead, L, dim, bc, p):
    """Where particle ``i`` is re-anchored at time ``t``: ``lead·skin_i`` ahead of its position
    along its velocity, into ``p``.

    The refresh comes when ``i`` is ``skin_i`` from its anchor. An anchor at its position lets
    ``i`` fly ``skin_i`` before the next one; one ``a·skin_i`` ahead (``0 ≤ a < 1``) lets it fly
    ``(1 + a) skin_i`` on a straight line, and a dilute gas flies straight for about a skin.
    ``lead = 0`` is the position, bit for bit. In the shearing sheet the distances are those of
    the stray ellipsoid (``d_y`` over ``q``, :func:`hsim.predict.refresh_time`): the lead is
    ``a`` of its extent along the velocity.
    """
    dt = t - tloc[i]
    ahead = 0.0
    if lead > 0.0:
        v2 = 0.0
        for k in range(dim):
            v = vel[i, k]
            if bc == SHEAR and k == 1:  # the stray ellipsoid's metric (hsim.predict.refresh_time)
                v = v / L[SH_ASPECT]
            v2 += v * v
        if v2 > 0.0:
            ahead = lead * skin[i] / np.sqrt(v2)
    if bc == SHEAR:
        # the shear flow carries a particle straight for many skins: it is anchored ahead,
        # by the fraction SHEAR_STRAY of that where the anchor would lie in the radial band
        # (L[SH_BAND] is at least its reach), whose particles may stray only that fraction of
        # their skin (slide_deadline)
        x = pos[i, 0] + vel[i, 0] * dt
        if ahead > 0.0 and abs(x + vel[i, 0] * ahead) > 0.5 * L[0] - 2.0 * L[SH_BAND]:
            ahead *= SHEAR_STRAY
        z = pos[i, 2] + vel[i, 2] * (dt + ahead) if dim > 2 else 0.0
        x, y, z, _ = shear_fold(x + vel[i, 0] * ahead, pos[i, 1] + vel[i, 1] * (dt + ahead), z,
                                0.0, t, L)
        p[0] = x
        p[1] = y
        if dim > 2:
            p[2] = z
        return
    for k in range(dim):
        x = pos[i, k] + vel[i, k] * dt
        if ahead > 0.0:
            x += vel[i, k] * ahead
        p[k] = wrap(x, L[k], bc)


@njit(cache=True, _nrt=False)
def sheet_collision(a, b, r, n, vby, shift, vel, mass, accum):
    """A sheet's accumulators after the collision of ``a`` and ``b`` at distance ``r`` along
    the unit normal ``n`` (from ``a`` to ``b``), ``b``'s y velocity ``vby`` before (at its
    image's velocity, ``shift`` faster than its own): the impulse on ``a`` is
    ``J = −m_b Δv_b``, so the flux gains ``J_y (x_a − x_b) = m_b Δv_b,y r n_x``; across the
    boundary the shear's work is ``−shift m_b Δv_b,y`` (the energy of ``b`` changes by its
    image's less ``shift`` times its momentum change)."""
    dp = mass[b] * (vel[b, 1] - vby)
    accum[COLL_FLUX] += dp * r * n[0]
    if shift != 0.0:
        accum[SHEAR_WORK] -= shift * dp


@njit(cache=True)
def sync_all(t, pos, vel, tloc, anchor, skin, lead, L, dim, bc):
    """Advance every particle to ``t``, re-base the time origin there and re-anchor everyone
    (at :func:`anchor_point`).

    The full sync, before a rebuild: at frames and checkpoints (fresh anchors spare refreshes
    for a while), merges and collapses; the end of a run takes the light one, :func:`rebase_all`.
    """
    for i in range(pos.shape[0]):
        anchor_point(i, t, pos, vel, tloc, skin, lead, L, dim, bc, anchor[i])
        advance(i, t, pos, vel, tloc, L, dim, bc)
        tloc[i] = 0.0


@njit(cache=True)
def rebase_all(t, pos, vel, tloc, L, dim, bc):
    """Advance every particle to ``t`` and re-base the time origin there, keeping the anchors.

    The light sync (ends of runs, gravity kicks): neighbour lists stay valid (everyone is
    still within its skin of its anchor), so only the predictions are redone.
    """
    for i in range(pos.shape[0]):
        advance(i, t, pos, vel, tloc, L, dim, bc)
        tloc[i] = 0.0


@njit(cache=True)
def positions_at(t, pos, vel, tloc, L, bc, out):
    """``out = pos + vel (t − tloc)``, folded into ``[0, L)`` by ``x − L ⌊x/L⌋`` when periodic.

    The same operations, in the same order, as the NumPy expression, so the same bits, but
    without its temporaries: at N = 10^5 those set the peak memory of a run's diagnostics.
    """
    for i in range(pos.shape[0]):
        dt = t - tloc[i]
        if bc == SHEAR:
            sheet_state_at(i, t, pos, vel, tloc, L, out, out, False)
            continue
        for k in range(pos.shape[1]):
            x = pos[i, k] + vel[i, k] * dt
            if bc == PERIODIC:
                x -= L[k] * np.floor(x / L[k])
            out[i, k] = x


@njit(cache=True, _nrt=False)
def sheet_state_at(i, t, pos, vel, tloc, L, out, vout, with_vel):
    """Row ``i`` of the sheet's positions (into ``out``) and, ``with_vel``, velocities (into
    ``vout``) at time ``t``, folded into the box as :func:`advance` folds."""
    dim = pos.shape[1]
    dt = t - tloc[i]
    z = pos[i, 2] + vel[i, 2] * dt if dim > 2 else 0.0
    x, y, z, vy = shear_fold(pos[i, 0] + vel[i, 0] * dt, pos[i, 1] + vel[i, 1] * dt, z,
                             vel[i, 1], t, L)
    out[i, 0] = x
    out[i, 1] = y
    if dim > 2:
        out[i, 2] = z
    if with_vel:
        for k in range(dim):
            vout[i, k] = vel[i, k]
        vout[i, 1] = vy


@njit(cache=True)
def sheet_states_at(t, pos, vel, tloc, L, out, vout):
    """Positions and velocities of every particle of a sheet at time ``t`` (copies)."""
    for i in range(pos.shape[0]):
        sheet_state_at(i, t, pos, vel, tloc, L, out, vout, True)


@njit(cache=True)
def set_slides(t, anchor, reach, skin, L, slide):
    """Every particle of a sheet anchored at ``t``: its re-anchor deadline
    (:func:`hsim.boundary.slide_deadline`)."""
    for i in range(anchor.shape[0]):
        slide[i] = slide_deadline(t, anchor[i, 0], reach[i], skin[i], L)
