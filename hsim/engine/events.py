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

from ..boundary import PERIODIC, min_image, wrap

# counters[...] slots
EVENTS, COLLISIONS, WALL_EVENTS, REFRESHES, STALE, MERGES = range(6)
COUNTER_NAMES = ("events", "collisions", "wall_events", "refreshes", "stale_events", "merges")
# accum[...] slots
# energy_merged: potential energy that merged spheres took inside (hsim.merge); 0 otherwise
DISSIPATED, VIRIAL, MERGED_ENERGY = range(3)
ACCUM_NAMES = ("energy_dissipated", "virial", "energy_merged")

# Status returned by a call of an engine's event loop.
# MERGED: the next event is a contact that merges (the ``merge`` model); nothing of it is
# applied, it stays first in the queue for the driver (:mod:`hsim.merge`).
# GROW, GROW_CELLS: a neighbour list, or the row of a cell of the fast engine's grid, needs
# more room; nothing of the event was applied.
REACHED, BUDGET, GROW, INVALID, COLLAPSED, MERGED, GROW_CELLS = range(7)
NO_END = 2 ** 62  # an ``events_end`` that no run reaches


@njit(cache=True, _nrt=False)
def advance(i, t, pos, vel, tloc, L, dim, bc):
    """Move particle ``i`` on its straight line to time ``t`` and make ``t`` its local time."""
    dt = t - tloc[i]
    for k in range(dim):
        pos[i, k] = wrap(pos[i, k] + vel[i, k] * dt, L[k], bc)
    tloc[i] = t


@njit(cache=True, _nrt=False)
def contact_normal(i, j, pos, L, dim, bc, n):
    """Unit normal from ``i`` to ``j`` into ``n`` (both at the same local time); returns distance."""
    r2 = 0.0
    for k in range(dim):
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
    ``lead = 0`` is the position, bit for bit.
    """
    dt = t - tloc[i]
    ahead = 0.0
    if lead > 0.0:
        v2 = 0.0
        for k in range(dim):
            v2 += vel[i, k] * vel[i, k]
        if v2 > 0.0:
            ahead = lead * skin[i] / np.sqrt(v2)
    for k in range(dim):
        x = pos[i, k] + vel[i, k] * dt
        if ahead > 0.0:
            x += vel[i, k] * ahead
        p[k] = wrap(x, L[k], bc)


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
        for k in range(pos.shape[1]):
            x = pos[i, k] + vel[i, k] * dt
            if bc == PERIODIC:
                x -= L[k] * np.floor(x / L[k])
            out[i, k] = x
