"""Body-level event engine for sticking and bouncing rigid aggregates (compiled kernels).

The moving units are *bodies* (a monomer is a body of one sphere): centre of mass ``X``, velocity
``V``, orientation ``q``, angular momentum ``L`` about ``X`` (world), principal moments ``I``,
mass ``m`` and the bounding radius ``ρ = max_i (|b_i| + r_i)`` about ``X`` (docs/theory.md §6;
:mod:`.rigid` for the conventions). Each body is stored at its own local time ``tloc`` and moves
torque-free: ``X`` on a straight line, ``q`` by :func:`.rotation.free_rotate`.

**Members** live in a pool (CSR-like): body ``b`` owns rows ``start[b] … start[b] + cnt[b]`` of
``pool_off`` (body-frame offsets), ``pool_rad`` and ``pool_sph`` (the sphere's index in the
scene). A merge appends the merged block at ``top`` (:func:`.rigid.merge_kernel` writes it there);
when the pool (capacity ``2N``) is full, live blocks are compacted to the front.

**Prediction** (:func:`predict` over all pairs, ``O(N_bodies)`` per body;
:func:`predict_cells` over the bodies anchored near it in the cell grid of :mod:`.grid`,
``O(1)``, and without moving the body: most of its predictions are refreshes, and turning a
spinning aggregate costs dozens of sines per radian; the same steps for each pair it looks at):

1. Broad phase. Bounding spheres move on straight lines, so two bodies can touch only once their
   bounding spheres do, at the exact :func:`hsim.predict.contact_dt` of the centres with contact
   distance ``ρ_i + ρ_j`` (immediately if they already overlap). For two monomers that is the
   contact itself.
2. Narrow phase. Other pairs, in increasing order of that window's opening and only while it
   opens before the best event found so far, go to :func:`.contact.first_contact_kernel`
   (conservative advancement with a rigorous bound; exact straight lines for bodies that do not
   spin), limited to the best time so far. Through the grid a pair is also left out when its
   window opens at or after the partner's own next event ``ev_t[j]``, and searched only up to
   it: events are processed in time order and every processed event re-predicts its body, so
   ``j`` is re-predicted by then and looks at the pair itself (the last re-prediction of either
   body before a contact is made while the other's event is not earlier than the contact;
   docs/theory.md §6). In :func:`predict_all` a body predicted early in the sweep may see
   a partner's old event; the later of the two decides the pair with the other's new one.
3. Periodic images. The pair is predicted with the minimum image ``D`` of the centres at the
   prediction time. Another image ``D + nL`` can only come within ``ρ_i + ρ_j`` once some
   component has ``|D_k + Δv_k τ| ≥ L_k − ρ_i − ρ_j``, i.e. not before
   ``τ_img = min_k (L_k − ρ_i − ρ_j − sign(Δv_k) D_k)/|Δv_k|``; the body gets a *refresh* event
   (re-prediction, no state change) at the smallest ``τ_img`` over its partners if that comes
   first. This needs ``L_k > 2(ρ_i + ρ_j)`` for every pair that may meet; the engine keeps
   ``L_k ≥ 2(ρ_i + ρ_j) + margin`` over the pairs (:func:`_too_big`; a body larger than
   ``L_k/2`` would also meet its own images) and stops with ``TOO_BIG`` before a merge
   would break it.

**Queue**: one event per body in the calendar queue of :mod:`hsim.engine.calendar` (the sphere
engine's: buckets of a few events' width before a small indexed heap, ties to the lower body
as in :func:`hsim.engine.queue.less`, so the order of the events is that of any exact queue),
with lazy invalidation by version counters (as :mod:`hsim.engine.loop`): an event with partner
``j`` stores ``ver[j]``; when popped with a changed ``ver[j]`` (or ``j`` merged away) it is
stale and the body is re-predicted. A merged-away body keeps an infinite time (in the
calendar's overflow list). The calendar is not part of a checkpoint: it is filed afresh from
``ev_t`` when one is restored, which changes no event's order.

**Reference counts.** :func:`run` and the predictions allocate nothing and are compiled with
``_nrt=False``: numba would otherwise count references on every array each inlined call passes
(dozens per pair looked at; most of a refresh's time). What may allocate sets ``_nrt=True``
itself, as typed copies inherit the flags of their first caller (:mod:`hsim.engine.loop`):
:func:`_contact` takes one block of scratch per call (the merge and the bounce work in it,
:func:`.rigid.merge_in`, :func:`.contact.bounce_in`), and :func:`narrow_phase` puts the
candidates' order and the search's scratch in the free rows of the candidate arrays past ``nc``,
allocating only when they do not fit (the search itself, :func:`.contact.advance_to_contact`,
allocates nothing).

**Events**: at a contact of members ``a`` of body ``i`` and ``b`` of body ``j`` the normal is
``n = (x_b − x_a)/|x_b − x_a|``, the contact point ``P = x_a + r_a/(r_a + r_b) (x_b − x_a)`` and
the normal approach speed ``−u·n`` with ``u`` the contact-point relative velocity
(:func:`.contact.contact_velocity`). Model ``STICK`` merges the bodies
(:func:`.rigid.merge_kernel`: ``M``, ``P`` and ``L`` conserved, the lost kinetic energy added to
``accum[DISSIPATED]``), or, when ``stick_below > 0`` and ``−u·n ≥ stick_below``, bounces them
with ``e``; model ``BOUNCE`` always bounces (:func:`.contact.bounce_kernel`, the inverse-inertia
impulse law, optionally rough with ``e_t``); model ``MODEL_OUTCOME`` (``collisions.model:
outcome``) applies nothing and stops the loop with status ``OUTCOME`` (``report`` holds the time,
the two bodies and their touching members), for :func:`hsim.outcome.apply`.

**Angular momentum in a periodic box.** Unwrapped centres ``Xu`` are kept beside the wrapped
``X``. An interaction across the lattice vector ``s = (Xu_j − Xu_i) − D`` changes the unwrapped
total ``Σ (Xu × mV + L)`` by ``s × J`` (bounce with impulse ``J`` on ``j``) or ``−s × m_j V_j``
(merge); these are summed in ``lcorr``, so ``Σ (Xu × mV + L) − lcorr`` is conserved exactly
by the physics (and equals the plain total in an open box, where ``s = 0``).

**Gravity** (driven by :mod:`.simulation`, kick–drift–kick): :func:`body_forces` sums member
accelerations into a force and a torque per body, :func:`internal_potential` is the potential
energy of the pairs inside bodies. After a kick every event is re-predicted
(:func:`predict_all`; through the grid, each body against its neighbours only).

Array protocol of :func:`run` (capacity ``nb`` bodies = ``N`` spheres)::

    X, Xu, V (nb, 3)  q (nb, 4)  L, I (nb, 3)  m, rho, tloc (nb)  alive, start, cnt, ver (nb) int64
    pool_off (2N, 3)  pool_rad (2N)  pool_sph (2N) int64  owner (N) int64  (sphere → body)
    ev_t (nb)  ev_code, ev_pver, ev_ma, ev_mb (nb) int64
    heap, hpos, bnext, bprev (nb) int32  hkey (nb)  bhead (buckets + 1) int32
    qi (7) int64  qf (2)                                        the calendar (its module)
    box (3)  params (NPARAM)  iparams (NIPARAM) int64  counters (NCOUNT) int64  accum (NACCUM)
    lcorr (3)  report (NREPORT)  scratch: cand_j (nb) int64, cand_tb (nb), cand_d (nb, 3)
"""
import math

import numpy as np
from numba import njit

from hsim.boundary import PERIODIC
from hsim.engine import calendar
from hsim.predict import contact_dt

from .contact import (
    BOUNCE_WORK,
    FOUND,
    STALLED,
    advance_to_contact,
    bounce_in,
    contact_velocity_in,
)
from .grid import (G_LEVELS, G_ON, G_RHO, G_SKIN, ROW, SCRATCH, cell_gap, file_body, layout,
                   min_edge, rebin_all)
from .grid import remove as grid_remove
from ..engine.cells import _span as gspan
from ..engine.cells import _copy_block, _image_select
from ..engine.prefetch import prefetch_row
from ..engine.cells import _wrap_cell as gwrap
from .rigid import MERGE_WORK, merge_in
from .rotation import free_rotate, quat_to_matrix, rotational_energy

# statuses of run()
REACHED, BUDGET, TOO_BIG, NARROW_STALLED, INVALID, OUTCOME = 0, 1, 2, 3, 4, 5
STATUS_NAMES = ("reached", "budget", "too_big", "narrow_stalled", "invalid", "outcome")
# models (OUTCOME: every approaching contact stops the loop for hsim.outcome)
STICK, BOUNCE, MODEL_OUTCOME = 0, 1, 2
# event codes besides a partner index >= 0
REFRESH, NO_EVENT = -1, -2
# params
P_E, P_ET, P_STICK_BELOW, P_TOL, P_THETA, P_MARGIN = range(6)
NPARAM = 6
# iparams
I_MODEL, I_ROUGH, I_DIM, I_BC, I_TOP, I_MAXITER = range(6)
NIPARAM = 6
# counters
(C_EVENTS, C_CONTACTS, C_MERGES, C_BOUNCES, C_REFRESHES, C_STALE, C_NARROW, C_NARROW_ITERS,
 C_COMPACTIONS, C_UNTOUCHED) = range(10)
COUNTER_NAMES = ("events", "contacts", "merges", "bounces", "refreshes", "stale",
                 "narrow_phase_calls", "narrow_phase_iterations", "pool_compactions",
                 "receding_contacts")
NCOUNT = len(COUNTER_NAMES)
# accum
A_DISSIPATED = 0
NACCUM = 1
# a body is re-predicted when its centre has gone this fraction of the skin from its anchor
# (the rest is room for the round-off of its free flight)
SKIN_USE = 1.0 - 2.0 ** -20
# report of TOO_BIG / NARROW_STALLED: time, body i, body j, bounding radius, members
NREPORT = 5


@njit(cache=True, inline="always")
def wrap_coord(x, L, bc):
    """``x`` folded into ``[0, L)`` for periodic boxes (any ``x``), identity otherwise."""
    if bc == PERIODIC:
        x -= L * math.floor(x / L)
        if x >= L:  # round-off of a value a hair below 0
            x = 0.0
    return x


@njit(cache=True, inline="always")
def image(dx, L, bc):
    """Minimum-image displacement ``dx − L round(dx/L)`` (periodic), ``dx`` otherwise."""
    if bc == PERIODIC:
        return dx - L * math.floor(dx / L + 0.5)
    return dx


@njit(cache=True, _nrt=False, forceinline=True)
def advance_body(b, t, X, Xu, V, q, L, I, tloc, box, dim, bc, theta):
    """Free flight of body ``b`` from ``tloc[b]`` to ``t``: ``X += V Δt`` (wrapped), ``Xu`` (not
    wrapped) too, ``q`` by Euler's equations (:func:`.rotation.free_rotate`)."""
    dt = t - tloc[b]
    if dt == 0.0:
        return
    for k in range(dim):
        X[b, k] = wrap_coord(X[b, k] + V[b, k] * dt, box[k], bc)
        Xu[b, k] += V[b, k] * dt
    free_rotate(q[b], L[b], I[b], dt, theta, dim)
    tloc[b] = t


@njit(cache=True)
def bounding_radius(off, rad):
    """``ρ = max_i (|b_i| + r_i)``."""
    r = 0.0
    for i in range(off.shape[0]):
        r = max(r, math.sqrt(off[i, 0] ** 2 + off[i, 1] ** 2 + off[i, 2] ** 2) + rad[i])
    return r


@njit(cache=True, inline="always")
def _pair(i, j, now, xi0, xi1, xi2, X, V, rho, tloc, cnt, box, dim, bc, best, code, bma, bmb,
          nc, cand_j, cand_tb, cand_d, tj):
    """The broad phase of the pair ``(i, j)`` for body ``i``'s prediction at ``now``, ``i``'s
    centre then at ``(xi0, xi1, xi2)`` (module docstring, steps 1 and 3): a monomer pair's
    contact or a periodic-image refresh may lower ``best``, a pair of bounding spheres that
    opens before ``best`` and before ``tj`` becomes a candidate of the narrow phase (its
    minimum-image separation written into the free row ``cand_d[nc]``). ``tj``: a time by which ``j`` is re-predicted anyway (the grid's
    predictions: its next event, module docstring; ``inf`` over all pairs).
    Returns the updated ``(best, code, bma, bmb, nc)``."""
    dtj = now - tloc[j]
    reach = rho[i] + rho[j]
    r2 = 0.0
    b = 0.0
    v2 = 0.0
    timg = np.inf
    for k in range(3):
        cand_d[nc, k] = 0.0
    for k in range(dim):
        xk = xi0 if k == 0 else (xi1 if k == 1 else xi2)
        d = image(X[j, k] + V[j, k] * dtj - xk, box[k], bc)
        dv = V[j, k] - V[i, k]
        cand_d[nc, k] = d
        r2 += d * d
        b += d * dv
        v2 += dv * dv
        if bc == PERIODIC and dv != 0.0:
            lim = (box[k] - reach - (d if dv > 0.0 else -d)) / abs(dv)
            timg = min(timg, lim)
    if now + timg < best:
        best = now + timg
        code = REFRESH
    if cnt[i] == 1 and cnt[j] == 1:  # two spheres: the bounding spheres are the spheres
        tb = contact_dt(r2, b, v2, reach * reach)
        if now + tb < best:
            best = now + tb
            code = j
            bma = 0
            bmb = 0
        return best, code, bma, bmb, nc
    tb = 0.0 if r2 <= reach * reach else contact_dt(r2, b, v2, reach * reach)
    if now + tb < best and now + tb < tj:
        cand_j[nc] = j
        cand_tb[nc] = tb
        nc += 1
    return best, code, bma, bmb, nc


@njit(cache=True, inline="always")
def _argsort(a, n, r):
    """``np.argsort(a[:n])``, the same order: numba's quicksort sorts fewer than 16 entries by
    a stable insertion sort with NaNs last, which this is, in ``r`` (``n`` entries, returned),
    without the partition stack it allocates first (most of its time for the few candidates
    of a prediction)."""
    if n > 15:
        return np.argsort(a[:n])
    for k in range(n):
        r[k] = k
    for k in range(1, n):
        v = r[k]
        x = a[v]
        m = k
        while m > 0:
            y = a[r[m - 1]]
            if not (x < y or (math.isnan(y) and not math.isnan(x))):
                break
            r[m] = r[m - 1]
            m -= 1
        r[m] = v
    return r


@njit(cache=True, inline="always")
def _narrow(i, now, nc, best, code, bma, bmb, X, Xu, V, q, L, I, tloc, start, cnt, pool_off,
            pool_rad, box, params, iparams, counters, cand_j, cand_tb, cand_d, ev_t, advance):
    """The narrow phase of body ``i``'s prediction (module docstring, step 2) over the ``nc``
    candidates, in increasing order of their windows' opening while that comes before ``best``.
    With ``advance`` (the grid's predictions, which leave bodies where they are) ``i`` and each
    candidate are first advanced to ``now`` for good, so that no free flight is integrated
    twice, and the search of a candidate ``j`` ends at its next event ``ev_t[j]`` too (``j`` is
    re-predicted then; module docstring); else ``i`` is at ``now`` already and candidates turn
    in copies.
    Returns the updated ``(best, code, bma, bmb, status)``."""
    dim = iparams[I_DIM]
    bc = iparams[I_BC]
    theta = params[P_THETA]
    status = REACHED
    if nc > 0:
        if advance:
            advance_body(i, now, X, Xu, V, q, L, I, tloc, box, dim, bc, theta)
        # the candidates' rows past nc are free: the order and the search's scratch go
        # there when they fit (an allocation costs as much as a short search step), else
        # into one new block
        nb = cand_j.shape[0]
        if 2 * nc <= nb:
            order = _argsort(cand_tb, nc, cand_j[nc:2 * nc])
        else:
            order = _argsort(cand_tb, nc, np.empty(nc, dtype=np.int64))
        nj = 1
        for o in range(nc):
            nj = max(nj, cnt[cand_j[o]])
        ni4 = 4 * cnt[i]
        need = 7 + ni4 + 4 * nj + 28 + 9
        if nb - nc >= need:
            buf = cand_tb[nc:nc + need]
        else:
            buf = np.empty(need)
        Xj = buf[0:3]
        qj = buf[3:7]
        w1s = buf[7:7 + ni4].reshape((cnt[i], 4))
        w2s = buf[7 + ni4:7 + ni4 + 4 * nj].reshape((nj, 4))
        b0 = 7 + ni4 + 4 * nj
        work = buf[b0:b0 + 28].reshape((7, 4))
        R = buf[b0 + 28:b0 + 37].reshape((3, 3))
        si = start[i]
        offi = pool_off[si:si + cnt[i]]
        radi = pool_rad[si:si + cnt[i]]
        for o in order:
            if not now + cand_tb[o] < best:
                break
            j = cand_j[o]
            if advance:
                advance_body(j, now, X, Xu, V, q, L, I, tloc, box, dim, bc, theta)
            for k in range(3):
                Xj[k] = X[i, k] + cand_d[o, k]
                qj[k] = q[j, k]
            qj[3] = q[j, 3]
            free_rotate(qj, L[j], I[j], now - tloc[j], theta, dim)
            sj = start[j]
            tmax = min(best, ev_t[j]) if advance else best
            st, dt, ma, mb, it = advance_to_contact(
                X[i], V[i], q[i], L[i], I[i], offi, radi, Xj, V[j], qj, L[j], I[j],
                pool_off[sj:sj + cnt[j]], pool_rad[sj:sj + cnt[j]], tmax - now,
                params[P_TOL], theta, dim, iparams[I_MAXITER], w1s, w2s, work, R)
            counters[C_NARROW] += 1
            counters[C_NARROW_ITERS] += it
            if st == STALLED:
                best = now
                code = j
                status = NARROW_STALLED
                break
            if st == FOUND and now + dt < best:
                best = now + dt
                code = j
                bma = ma
                bmb = mb
    return best, code, bma, bmb, status


@njit(cache=True, _nrt=True)
def narrow_phase(i, now, nc, best, code, bma, bmb, X, Xu, V, q, L, I, tloc, start, cnt,
                 pool_off, pool_rad, box, params, iparams, counters, cand_j, cand_tb, cand_d,
                 ev_t, advance):
    """:func:`_narrow` out of line: the one part of a prediction that allocates (so that the
    predictions themselves run without reference counting)."""
    return _narrow(i, now, nc, best, code, bma, bmb, X, Xu, V, q, L, I, tloc, start, cnt,
                   pool_off, pool_rad, box, params, iparams, counters, cand_j, cand_tb, cand_d,
                   ev_t, advance)


@njit(cache=True, inline="always")
def _store(i, best, code, bma, bmb, ver, ev_t, ev_code, ev_pver, ev_ma, ev_mb):
    ev_t[i] = best
    ev_code[i] = code
    ev_ma[i] = bma
    ev_mb[i] = bmb
    if code >= 0:
        ev_pver[i] = ver[code]


@njit(cache=True, _nrt=False, forceinline=True)
def predict(i, now, X, Xu, V, q, L, I, m, rho, tloc, alive, start, cnt, ver,
            pool_off, pool_rad, ev_t, ev_code, ev_pver, ev_ma, ev_mb,
            box, params, iparams, counters, cand_j, cand_tb, cand_d):
    """Set body ``i``'s one event (module docstring): its earliest contact with any body, or a
    periodic-image refresh; ``i`` is first advanced to ``now``. All pairs. Returns
    ``NARROW_STALLED`` if the narrow phase could not decide (``ev_code[i]`` then names the
    partner), else ``REACHED``."""
    dim = iparams[I_DIM]
    bc = iparams[I_BC]
    advance_body(i, now, X, Xu, V, q, L, I, tloc, box, dim, bc, params[P_THETA])
    best = np.inf
    code = NO_EVENT
    bma = -1
    bmb = -1
    nc = 0
    for j in range(X.shape[0]):
        if j == i or alive[j] == 0:
            continue
        best, code, bma, bmb, nc = _pair(i, j, now, X[i, 0], X[i, 1], X[i, 2], X, V, rho, tloc,
                                         cnt, box, dim, bc, best, code, bma, bmb, nc, cand_j,
                                         cand_tb, cand_d, np.inf)
    status = REACHED
    if nc > 0:
        best, code, bma, bmb, status = narrow_phase(i, now, nc, best, code, bma, bmb, X, Xu, V,
                                                    q, L, I, tloc, start, cnt, pool_off,
                                                    pool_rad, box, params, iparams, counters,
                                                    cand_j, cand_tb, cand_d, ev_t, False)
    _store(i, best, code, bma, bmb, ver, ev_t, ev_code, ev_pver, ev_ma, ev_mb)
    return status


@njit(cache=True, inline="always")
def _level_span(x, k, lev, ri, h, gi, gf, bc):
    """The cells along axis ``k`` of level ``lev`` that meet ``[x − ri − h, x + ri + h]``
    (periodic: unwrapped coordinates, the whole axis when they would wrap onto themselves;
    else clamped as the anchors are), as ``(lo, hi, whole)`` with ``whole`` when every cell of
    the axis is scanned once whatever its image. A small body at a coarse level then scans two
    cells per axis, or three, not always three."""
    nc = gi[4 + 5 * lev + k]
    if h == np.inf:
        lo, hi = gspan(0, nc, nc, bc)
        return lo, hi, True
    f = 1 + 6 * lev
    e = gf[f + 3 + k]
    u = (x - gf[f + k]) / e
    w = (ri + h) / e * (1.0 + 2.0 ** -40) + 2.0 ** -40  # round-off never narrows it
    lo = int(math.floor(u - w))
    hi = int(math.floor(u + w))
    if bc == PERIODIC:
        if hi - lo + 1 >= nc:
            return 0, nc - 1, True
        return lo, hi, False
    return min(max(lo, 0), nc - 1), min(max(hi, 0), nc - 1), False


@njit(cache=True, inline="always")
def _axis3(x, k, lev, lo, hi, whole, stride, gi, gf, bc):
    """The first three cells ``lo, lo + 1, lo + 2`` of a span of at most three along axis ``k``
    (:func:`_level_span`): the squared gaps (:func:`.grid.cell_gap`; ``inf`` past ``hi``) and
    the cells' offsets (wrapped coordinate × ``stride``; ``lo``'s past ``hi``). Only axis 0
    on an axis beyond the dimension (``lo = hi = 0``, whole)."""
    nc = gi[4 + 5 * lev + k]
    g0 = cell_gap(x, lo, k, lev, whole, gi, gf, bc)
    o0 = gwrap(lo, nc, bc) * stride
    g1 = np.inf
    o1 = o0
    g2 = np.inf
    o2 = o0
    if hi > lo:
        g1 = cell_gap(x, lo + 1, k, lev, whole, gi, gf, bc)
        o1 = gwrap(lo + 1, nc, bc) * stride
    if hi > lo + 1:
        g2 = cell_gap(x, lo + 2, k, lev, whole, gi, gf, bc)
        o2 = gwrap(lo + 2, nc, bc) * stride
    return g0 * g0, g1 * g1, g2 * g2, o0, o1, o2


@njit(cache=True, inline="always")
def _copy_row(crow, r, d):
    """``crow[d : d + ROW] = crow[r + 1 : r + ROW + 1]``: a cell's entries whatever its count
    (and the next row's count, which fits as ``crow`` ends in the buffer), as one vector copy
    (:func:`hsim.engine.cells._copy_block`, ``ROW = 8``); copied entry by entry, each load
    waited for the store before it."""
    _copy_block(crow, np.uint64(r + 1), crow, np.uint64(d))


@njit(cache=True, inline="always")
def _anchor_d2(anc, j, a0, a1, a2, box, dim, bc):
    """Squared minimum-image distance of anchor ``j`` from ``(a0, a1, a2)`` (the sum of
    :func:`hsim.boundary.min_image` squares, bit for bit, with selects for branches)."""
    d = _image_select(anc[j, 0] - a0, box[0], bc)
    d2 = d * d
    if dim > 1:
        d = _image_select(anc[j, 1] - a1, box[1], bc)
        d2 += d * d
    if dim > 2:
        d = _image_select(anc[j, 2] - a2, box[2], bc)
        d2 += d * d
    return d2


@njit(cache=True, _nrt=False, forceinline=True)
def _gathered(i, m, buf, now, xi0, xi1, xi2, a0, a1, a2, ri, coarse, X, V, rho, tloc, cnt, box,
              dim, bc, best, code, bma, bmb, nc, cand_j, cand_tb, cand_d, ev_t, anc, crow, s):
    """The ``m`` bodies gathered at ``crow[buf:]`` for :func:`predict_cells`: every ``j ≠ i``
    whose anchor lies within ``ρ_i + ρ_j + 2s`` of ``i``'s (``ri = ρ_i + s``; within the
    level's ``coarse`` bound too, which every such anchor is) is kept in order, in one pass
    with no branch on the test, then goes to :func:`_pair`.
    Returns the updated ``(best, code, bma, bmb, nc)``."""
    for u in range(buf, buf + m):  # start every anchor loading: they lie all over memory
        prefetch_row(anc, np.uint64(crow[u]))
    near = buf  # first the level's bound, which needs no radius: most anchors fail it
    for u in range(buf, buf + m):
        j = crow[u]
        d2 = _anchor_d2(anc, np.uint64(j), a0, a1, a2, box, dim, bc)
        crow[near] = j
        near += (d2 < coarse) & (j != i)
    for u in range(buf, near):
        prefetch_row(rho, np.uint64(crow[u]))
    kept = buf
    for u in range(buf, near):
        j = crow[u]
        uj = np.uint64(j)
        d2 = _anchor_d2(anc, uj, a0, a1, a2, box, dim, bc)
        lim = ri + rho[uj] + s
        crow[kept] = j
        kept += d2 < lim * lim
    for u in range(buf, kept):  # and the records the pairs read
        uj = np.uint64(crow[u])
        prefetch_row(X, uj)
        prefetch_row(V, uj)
        prefetch_row(tloc, uj)
        prefetch_row(cnt, uj)
        prefetch_row(ev_t, uj)
    for u in range(buf, kept):
        j = crow[u]
        best, code, bma, bmb, nc = _pair(i, j, now, xi0, xi1, xi2, X, V, rho, tloc, cnt, box, dim,
                                         bc, best, code, bma, bmb, nc, cand_j, cand_tb, cand_d,
                                         ev_t[j])
    return best, code, bma, bmb, nc


@njit(cache=True, _nrt=False, forceinline=True)
def _gather_row(r, k, ng, buf, i, now, xi0, xi1, xi2, a0, a1, a2, ri, coarse, X, V, rho, tloc,
                cnt, box, dim, bc, best, code, bma, bmb, nc, cand_j, cand_tb, cand_d, ev_t,
                anc, crow, s):
    """Copy the row at ``crow[r]`` after the ``ng`` bodies at ``crow[buf:]`` and keep its first
    ``k`` entries, testing the buffer through :func:`_gathered` first when a row might not fit.
    Returns the updated ``(best, code, bma, bmb, nc, ng)``."""
    if ng > SCRATCH - ROW:
        best, code, bma, bmb, nc = _gathered(
            i, ng, buf, now, xi0, xi1, xi2, a0, a1, a2, ri, coarse, X, V, rho, tloc, cnt, box,
            dim, bc, best, code, bma, bmb, nc, cand_j, cand_tb, cand_d, ev_t, anc, crow, s)
        ng = 0
    _copy_row(crow, r, buf + ng)
    return best, code, bma, bmb, nc, ng + k


@njit(cache=True, _nrt=False, forceinline=True)
def _gather_list(c, ng, buf, i, now, xi0, xi1, xi2, a0, a1, a2, ri, coarse, X, V, rho, tloc,
                 cnt, box, dim, bc, best, code, bma, bmb, nc, cand_j, cand_tb, cand_d, ev_t,
                 anc, crow, s, chead, cnext):
    """Gather the list of cell ``c`` (one fuller than its row) after the ``ng`` bodies at
    ``crow[buf:]``, testing the buffer through :func:`_gathered` whenever it is full.
    Returns the updated ``(best, code, bma, bmb, nc, ng)``."""
    j = chead[c]
    while j >= 0:
        if ng == SCRATCH:
            best, code, bma, bmb, nc = _gathered(
                i, ng, buf, now, xi0, xi1, xi2, a0, a1, a2, ri, coarse, X, V, rho, tloc, cnt,
                box, dim, bc, best, code, bma, bmb, nc, cand_j, cand_tb, cand_d, ev_t, anc, crow,
                s)
            ng = 0
        crow[buf + ng] = j
        ng += 1
        j = cnext[j]
    return best, code, bma, bmb, nc, ng


@njit(cache=True, _nrt=False, forceinline=True)
def predict_cells(i, now, X, Xu, V, q, L, I, m, rho, tloc, alive, start, cnt, ver,
                  pool_off, pool_rad, ev_t, ev_code, ev_pver, ev_ma, ev_mb,
                  box, params, iparams, counters, cand_j, cand_tb, cand_d,
                  anc, cellof, cnext, cprev, chead, clev, gi, gf, crow):
    """:func:`predict` through the cell grid (:mod:`.grid`): ``i`` is re-anchored (and filed
    at its level) a skin ahead of where it is at ``now``, ``A_i = x_i + τ V_i`` with
    ``τ = s/|V_i|``, but left at its local time (the narrow phase advances the bodies it needs;
    module docstring); its event is the earliest of its contacts with the bodies whose anchors
    lie within ``ρ_i + ρ_j + 2s``, their periodic-image refreshes and its own re-prediction
    ``2τ`` later (a refresh event): the centre crosses the skin's ball along a diameter, never
    farther than ``s`` from the anchor (:mod:`.grid`)."""
    dim = iparams[I_DIM]
    bc = iparams[I_BC]
    s = gf[G_SKIN]
    v2 = 0.0
    for k in range(dim):
        v2 += V[i, k] * V[i, k]
    best = np.inf
    code = NO_EVENT
    tau = 0.0
    if v2 > 0.0:
        tau = SKIN_USE * s / math.sqrt(v2)
        best = now + 2.0 * tau
        code = REFRESH
    dti = now - tloc[i]
    xi0 = 0.0
    xi1 = 0.0
    xi2 = 0.0
    for k in range(dim):  # where advance_body would put the centre, without turning the body
        x = X[i, k] if dti == 0.0 else wrap_coord(X[i, k] + V[i, k] * dti, box[k], bc)
        anc[i, k] = x if tau == 0.0 else wrap_coord(x + V[i, k] * tau, box[k], bc)
        if k == 0:
            xi0 = x
        elif k == 1:
            xi1 = x
        else:
            xi2 = x
    file_body(i, rho[i], anc[i], dim, bc, gi, gf, chead, cnext, cprev, cellof, clev, crow)
    bma = -1
    bmb = -1
    nc = 0
    ri = rho[i] + s
    top = gi[G_LEVELS] - 1
    a0 = anc[i, 0]
    a1 = anc[i, 1]
    a2 = anc[i, 2]
    buf = crow.shape[0] - SCRATCH
    for lev in range(top + 1):
        b = 4 + 5 * lev
        if gi[b + 4] == 0:
            continue
        # partners at this level reach at most M + s (M its bound of the radii, grid
        # docstring), and at most half its narrowest cell (the top: anything)
        h = gf[G_RHO + lev] + s
        if lev < top:
            h = min(h, 0.5 * min_edge(lev, dim, gf))
        reach = ri + h
        coarse = reach * reach * (1.0 + 2.0 ** -40)  # rho[j] + s <= h at this level
        far = reach * reach * (1.0 + 2.0 ** -30)  # a cell's box at least this far is skipped
        lox, hix, wx = _level_span(a0, 0, lev, ri, h, gi, gf, bc)
        loy, hiy, wy = 0, 0, True
        loz, hiz, wz = 0, 0, True
        if dim > 1:
            loy, hiy, wy = _level_span(a1, 1, lev, ri, h, gi, gf, bc)
        if dim > 2:
            loz, hiz, wz = _level_span(a2, 2, lev, ri, h, gi, gf, bc)
        nx, ny, nz = gi[b], gi[b + 1], gi[b + 2]
        ng = 0  # bodies gathered into the buffer at crow[buf:]
        if hix - lox < 3 and hiy - loy < 3 and hiz - loz < 3:
            # at most three cells per axis, as nearly always: 3^d cells in a fixed pattern,
            # those past the span or too far merely not counted (no branch on either)
            gx0, gx1, gx2, ox0, ox1, ox2 = _axis3(a0, 0, lev, lox, hix, wx, 1, gi, gf, bc)
            gy0, gy1, gy2, oy0, oy1, oy2 = _axis3(a1, 1, lev, loy, hiy, wy, nx, gi, gf, bc)
            gz0, gz1, gz2, oz0, oz1, oz2 = _axis3(a2, 2, lev, loz, hiz, wz, nx * ny, gi, gf,
                                                  bc)
            nzs = 3 if dim > 2 else 1
            nys = 3 if dim > 1 else 1
            for uz in range(nzs):  # start every row loading: the copies below wait on them
                bz = gi[b + 3] + (oz0 if uz == 0 else (oz1 if uz == 1 else oz2))
                for uy in range(nys):
                    by = bz + (oy0 if uy == 0 else (oy1 if uy == 1 else oy2))
                    prefetch_row(crow, np.uint64(ROW * (by + ox0)))
                    prefetch_row(crow, np.uint64(ROW * (by + ox1)))
                    prefetch_row(crow, np.uint64(ROW * (by + ox2)))
            for uz in range(nzs):
                gzz = gz0 if uz == 0 else (gz1 if uz == 1 else gz2)
                bz = gi[b + 3] + (oz0 if uz == 0 else (oz1 if uz == 1 else oz2))
                for uy in range(nys):
                    gyz = gzz + (gy0 if uy == 0 else (gy1 if uy == 1 else gy2))
                    by = bz + (oy0 if uy == 0 else (oy1 if uy == 1 else oy2))
                    for ux in range(3):
                        near = gyz + (gx0 if ux == 0 else (gx1 if ux == 1 else gx2)) < far
                        c = by + (ox0 if ux == 0 else (ox1 if ux == 1 else ox2))
                        r = ROW * c
                        k = crow[r]
                        if k >= ROW and near:  # a fuller cell than its row: its list
                            best, code, bma, bmb, nc, ng = _gather_list(
                                c, ng, buf, i, now, xi0, xi1, xi2, a0, a1, a2, ri, coarse, X,
                                V, rho, tloc, cnt, box, dim, bc, best, code, bma, bmb, nc,
                                cand_j, cand_tb, cand_d, ev_t, anc, crow, s, chead, cnext)
                            continue
                        kept = k if near else 0
                        best, code, bma, bmb, nc, ng = _gather_row(
                            r, kept, ng, buf, i, now, xi0, xi1, xi2, a0, a1, a2, ri,
                            coarse, X, V, rho, tloc, cnt, box, dim, bc, best, code, bma, bmb,
                            nc, cand_j, cand_tb, cand_d, ev_t, anc, crow, s)
            loz, hiz = 0, -1  # done: the general loop below has nothing to do
        for cz in range(loz, hiz + 1):
            gz = cell_gap(a2, cz, 2, lev, wz, gi, gf, bc) if dim > 2 else 0.0
            gz2 = gz * gz
            if gz2 >= far:
                continue
            bz = gwrap(cz, nz, bc) * ny
            for cy in range(loy, hiy + 1):
                gy = cell_gap(a1, cy, 1, lev, wy, gi, gf, bc) if dim > 1 else 0.0
                gyz = gz2 + gy * gy
                if gyz >= far:
                    continue
                by = gi[b + 3] + (bz + gwrap(cy, ny, bc)) * nx
                for cx in range(lox, hix + 1):
                    gx = cell_gap(a0, cx, 0, lev, wx, gi, gf, bc)
                    if gyz + gx * gx >= far:
                        continue
                    c = by + gwrap(cx, nx, bc)
                    r = ROW * c
                    k = crow[r]
                    if k < ROW:
                        best, code, bma, bmb, nc, ng = _gather_row(
                            r, k, ng, buf, i, now, xi0, xi1, xi2, a0, a1, a2, ri, coarse, X, V,
                            rho, tloc, cnt, box, dim, bc, best, code, bma, bmb, nc, cand_j,
                            cand_tb, cand_d, ev_t, anc, crow, s)
                    else:  # a fuller cell than its row: its list
                        best, code, bma, bmb, nc, ng = _gather_list(
                            c, ng, buf, i, now, xi0, xi1, xi2, a0, a1, a2, ri, coarse, X, V,
                            rho, tloc, cnt, box, dim, bc, best, code, bma, bmb, nc, cand_j,
                            cand_tb, cand_d, ev_t, anc, crow, s, chead, cnext)
        best, code, bma, bmb, nc = _gathered(
            i, ng, buf, now, xi0, xi1, xi2, a0, a1, a2, ri, coarse, X, V, rho, tloc, cnt, box,
            dim, bc, best, code, bma, bmb, nc, cand_j, cand_tb, cand_d, ev_t, anc, crow, s)
    status = REACHED
    if nc > 0:
        best, code, bma, bmb, status = narrow_phase(i, now, nc, best, code, bma, bmb, X, Xu, V,
                                                    q, L, I, tloc, start, cnt, pool_off,
                                                    pool_rad, box, params, iparams, counters,
                                                    cand_j, cand_tb, cand_d, ev_t, True)
    _store(i, best, code, bma, bmb, ver, ev_t, ev_code, ev_pver, ev_ma, ev_mb)
    return status


@njit(cache=True, _nrt=False, forceinline=True)
def predict_any(i, now, X, Xu, V, q, L, I, m, rho, tloc, alive, start, cnt, ver,
                pool_off, pool_rad, ev_t, ev_code, ev_pver, ev_ma, ev_mb,
                box, params, iparams, counters, cand_j, cand_tb, cand_d,
                anc, cellof, cnext, cprev, chead, clev, gi, gf, crow):
    """:func:`predict_cells` when the grid is on (``gi[G_ON]``), else :func:`predict`."""
    if gi[G_ON] != 0:
        return predict_cells(i, now, X, Xu, V, q, L, I, m, rho, tloc, alive, start, cnt, ver,
                             pool_off, pool_rad, ev_t, ev_code, ev_pver, ev_ma, ev_mb,
                             box, params, iparams, counters, cand_j, cand_tb, cand_d,
                             anc, cellof, cnext, cprev, chead, clev, gi, gf, crow)
    return predict(i, now, X, Xu, V, q, L, I, m, rho, tloc, alive, start, cnt, ver,
                   pool_off, pool_rad, ev_t, ev_code, ev_pver, ev_ma, ev_mb,
                   box, params, iparams, counters, cand_j, cand_tb, cand_d)


@njit(cache=True)
def predict_all(now, X, Xu, V, q, L, I, m, rho, tloc, alive, start, cnt, ver,
                pool_off, pool_rad, ev_t, ev_code, ev_pver, ev_ma, ev_mb,
                box, params, iparams, counters, cand_j, cand_tb, cand_d, heap, hkey, hpos,
                bnext, bprev, bhead, qi, qf, anc, cellof, cnext, cprev, chead, clev, gi, gf,
                crow):
    """Predict every live body's event at ``now`` and file them all in the calendar queue
    afresh (dead bodies get ``inf``); with the grid on, the levels are laid out afresh (:func:`.grid.layout`, level 0 for the
    smallest body) and every body is filed at its centre now, then re-anchored a skin ahead by
    its own prediction (the later of two bodies in the sweep sees both anchors as they stay).
    Returns ``NARROW_STALLED`` if any prediction stalled, else ``REACHED``."""
    dim = iparams[I_DIM]
    bc = iparams[I_BC]
    if gi[G_ON] != 0:
        r0 = np.inf
        for i in range(X.shape[0]):
            if alive[i] != 0:
                r0 = min(r0, rho[i])
        layout(X, alive, r0, dim, bc, box, gi, gf, chead.shape[0])
        for i in range(X.shape[0]):
            for k in range(dim):
                anc[i, k] = X[i, k]
        rebin_all(anc, rho, alive, dim, bc, gi, gf, chead, cnext, cprev, cellof, clev, crow)
    # a partner not yet predicted in the sweep has no event to leave a pair to: its old one
    # may be stale (an outcome or a kick just changed the bodies)
    for i in range(X.shape[0]):
        ev_t[i] = np.inf
    status = REACHED
    for i in range(X.shape[0]):
        if alive[i] == 0:
            ev_code[i] = NO_EVENT
            continue
        if predict_any(i, now, X, Xu, V, q, L, I, m, rho, tloc, alive, start, cnt, ver,
                       pool_off, pool_rad, ev_t, ev_code, ev_pver, ev_ma, ev_mb,
                       box, params, iparams, counters, cand_j, cand_tb, cand_d,
                       anc, cellof, cnext, cprev, chead, clev, gi, gf, crow) != REACHED:
            status = NARROW_STALLED
    calendar.build(ev_t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf)
    return status


@njit(cache=True)
def compact_pool(alive, start, cnt, pool_off, pool_rad, pool_sph, iparams):
    """Move the live member blocks to the front of the pool (in order of their start, so every
    copy goes down and never overwrites a block not yet moved); sets the new ``top``."""
    nb = alive.shape[0]
    keys = np.empty(nb)
    for b in range(nb):
        keys[b] = start[b] if alive[b] != 0 else np.inf
    order = np.argsort(keys)
    top = 0
    for o in order:
        if alive[o] == 0:
            break
        s = start[o]
        for r in range(cnt[o]):
            for k in range(3):
                pool_off[top + r, k] = pool_off[s + r, k]
            pool_rad[top + r] = pool_rad[s + r]
            pool_sph[top + r] = pool_sph[s + r]
        start[o] = top
        top += cnt[o]
    iparams[I_TOP] = top


@njit(cache=True)
def _too_big(i, j, rn, box, dim, margin, rho, alive):
    """Whether a body of bounding radius ``rn`` merged from ``i`` and ``j`` breaks minimum
    images in the periodic box (module docstring, step 3): every pair that may meet needs
    ``L_k ≥ 2 (ρ_a + ρ_b) + margin``, and the new body meets every other (and its own images,
    ``L_k ≥ 2 ρ_n + margin``). The quick sufficient test ``L_k ≥ 4 ρ_n + margin`` holds until
    some body is a quarter of the box; past it the largest other body ``ρ_2`` decides,
    ``L_k ≥ 2 (ρ_n + ρ_2) + margin`` (an O(N) scan, for the few merges that big)."""
    quick = True
    for k in range(dim):
        if not box[k] >= 4.0 * rn + margin:
            quick = False
    if quick:
        return False
    r2 = 0.0
    for b in range(alive.shape[0]):
        if alive[b] != 0 and b != i and b != j:
            r2 = max(r2, rho[b])
    for k in range(dim):
        if not box[k] >= 2.0 * (rn + r2) + margin:
            return True
    return False


@njit(cache=True)
def _cross_add(a, b, f, out):
    """``out += f (a × b)``."""
    out[0] += f * (a[1] * b[2] - a[2] * b[1])
    out[1] += f * (a[2] * b[0] - a[0] * b[2])
    out[2] += f * (a[0] * b[1] - a[1] * b[0])


@njit(cache=True, _nrt=True)
def _contact(i, j, t, X, Xu, V, q, L, I, m, rho, tloc, alive, start, cnt, ver,
             pool_off, pool_rad, pool_sph, owner, ev_ma, ev_mb, box, params, iparams,
             counters, accum, lcorr, report, heap, hkey, hpos, bnext, bprev, bhead, qi, qf,
             ev_t):
    """Resolve the contact of body ``i`` (member ``ev_ma[i]``) with body ``j`` (member
    ``ev_mb[i]``) at ``t``: stick or bounce (module docstring). Returns ``(status, keep, gone)``
    with ``gone = -1`` for a bounce."""
    dim = iparams[I_DIM]
    bc = iparams[I_BC]
    theta = params[P_THETA]
    advance_body(i, t, X, Xu, V, q, L, I, tloc, box, dim, bc, theta)
    advance_body(j, t, X, Xu, V, q, L, I, tloc, box, dim, bc, theta)
    # one block for the scratch below and the merge's (an allocation costs a few short steps)
    buf = np.zeros(64 + max(MERGE_WORK, BOUNCE_WORK))
    Xj = buf[0:3]  # j's centre in i's image
    s = buf[3:6]  # lattice vector between the unwrapped centres and that image
    for k in range(dim):
        d = image(X[j, k] - X[i, k], box[k], bc)
        Xj[k] = X[i, k] + d
        if bc == PERIODIC:  # an exact lattice vector (Xu and X differ by round-off too)
            s[k] = box[k] * math.floor(((Xu[j, k] - Xu[i, k]) - d) / box[k] + 0.5)
    R = buf[6:15].reshape((3, 3))
    xa = buf[15:18]
    xb = buf[18:21]
    ra_i = start[i] + ev_ma[i]
    rb_j = start[j] + ev_mb[i]
    quat_to_matrix(q[i], R)
    for a in range(3):
        xa[a] = X[i, a] + (R[a, 0] * pool_off[ra_i, 0] + R[a, 1] * pool_off[ra_i, 1]
                           + R[a, 2] * pool_off[ra_i, 2])
    quat_to_matrix(q[j], R)
    for a in range(3):
        xb[a] = Xj[a] + (R[a, 0] * pool_off[rb_j, 0] + R[a, 1] * pool_off[rb_j, 1]
                         + R[a, 2] * pool_off[rb_j, 2])
    rvec = buf[21:24]
    dist = 0.0
    for a in range(3):
        rvec[a] = xb[a] - xa[a]
        dist += rvec[a] * rvec[a]
    dist = math.sqrt(dist)
    n = buf[24:27]
    P = buf[27:30]
    fa = pool_rad[ra_i] / (pool_rad[ra_i] + pool_rad[rb_j])
    for a in range(dim):
        n[a] = rvec[a] / dist
        P[a] = xa[a] + fa * rvec[a]
    u = buf[30:33]
    contact_velocity_in(X[i], V[i], q[i], L[i], I[i], Xj, V[j], q[j], L[j], I[j], P, u, R)
    un = u[0] * n[0] + u[1] * n[1] + u[2] * n[2]
    counters[C_CONTACTS] += 1
    counters[C_EVENTS] += 1
    ver[i] += 1
    ver[j] += 1
    if un >= 0.0:  # touching but not approaching (round-off of a grazing contact): nothing to do
        counters[C_UNTOUCHED] += 1
        return REACHED, i, -1
    if iparams[I_MODEL] == MODEL_OUTCOME:  # the outcome step decides: nothing applied here
        report[0] = t
        report[1] = i
        report[2] = j
        report[3] = ev_ma[i]
        report[4] = ev_mb[i]
        ver[i] -= 1
        ver[j] -= 1
        counters[C_CONTACTS] -= 1
        counters[C_EVENTS] -= 1
        return OUTCOME, i, j
    stick = iparams[I_MODEL] == STICK and not (params[P_STICK_BELOW] > 0.0
                                                and -un >= params[P_STICK_BELOW])
    if not stick:
        Vj0 = buf[33:36]
        for a in range(3):
            Vj0[a] = V[j, a]
        lost, _ = bounce_in(X[i], V[i], q[i], L[i], I[i], m[i], Xj, V[j], q[j], L[j], I[j],
                            m[j], P, n, params[P_E], iparams[I_ROUGH] != 0, params[P_ET], dim,
                            buf[64:64 + BOUNCE_WORK])
        accum[A_DISSIPATED] += lost
        J = buf[36:39]
        for a in range(3):
            J[a] = m[j] * (V[j, a] - Vj0[a])
        _cross_add(s, J, 1.0, lcorr)
        counters[C_BOUNCES] += 1
        return REACHED, i, -1
    keep = min(i, j)
    gone = max(i, j)
    ni = cnt[i]
    nj = cnt[j]
    nn = ni + nj
    if iparams[I_TOP] + nn > pool_off.shape[0]:
        compact_pool(alive, start, cnt, pool_off, pool_rad, pool_sph, iparams)
        counters[C_COMPACTIONS] += 1
    top = iparams[I_TOP]
    Xn = buf[39:42]
    Vn = buf[42:45]
    qn = buf[45:49]
    Ln = buf[49:52]
    In = buf[52:55]
    si = start[i]
    sj = start[j]
    lost = merge_in(X[i], V[i], q[i], L[i], I[i], m[i], pool_off[si:si + ni], Xj, V[j],
                    q[j], L[j], I[j], m[j], pool_off[sj:sj + nj], dim,
                    Xn, Vn, qn, Ln, In, pool_off[top:top + nn],
                    buf[64:64 + MERGE_WORK].reshape((6, 3, 3)))
    for r in range(ni):
        pool_rad[top + r] = pool_rad[si + r]
        pool_sph[top + r] = pool_sph[si + r]
    for r in range(nj):
        pool_rad[top + ni + r] = pool_rad[sj + r]
        pool_sph[top + ni + r] = pool_sph[sj + r]
    rn = bounding_radius(pool_off[top:top + nn], pool_rad[top:top + nn])
    if bc == PERIODIC and _too_big(i, j, rn, box, dim, params[P_MARGIN], rho, alive):
        report[0] = t
        report[1] = i
        report[2] = j
        report[3] = rn
        report[4] = nn
        ver[i] -= 1  # nothing was applied: the bodies are as predicted
        ver[j] -= 1
        counters[C_CONTACTS] -= 1
        counters[C_EVENTS] -= 1
        return TOO_BIG, i, j
    _cross_add(s, V[j], -m[j], lcorr)
    mt = m[i] + m[j]
    for k in range(3):
        Xu[keep, k] = (m[i] * Xu[i, k] + m[j] * (Xu[i, k] + (Xj[k] - X[i, k]))) / mt
        X[keep, k] = wrap_coord(Xn[k], box[k], bc) if k < dim else 0.0
        V[keep, k] = Vn[k]
        L[keep, k] = Ln[k]
        I[keep, k] = In[k]
        q[keep, k] = qn[k]
    q[keep, 3] = qn[3]
    m[keep] = mt
    rho[keep] = rn
    start[keep] = top
    cnt[keep] = nn
    iparams[I_TOP] = top + nn
    for r in range(nn):
        owner[pool_sph[top + r]] = keep
    alive[gone] = 0
    cnt[gone] = 0
    tloc[keep] = t
    ev_t[gone] = np.inf
    calendar.update(gone, np.inf, heap, hkey, hpos, bnext, bprev, bhead, qi, qf)
    accum[A_DISSIPATED] += lost
    counters[C_MERGES] += 1
    return REACHED, keep, gone


@njit(cache=True, _nrt=False)
def run(X, Xu, V, q, L, I, m, rho, tloc, alive, start, cnt, ver,
        pool_off, pool_rad, pool_sph, owner,
        ev_t, ev_code, ev_pver, ev_ma, ev_mb, heap, hkey, hpos, bnext, bprev, bhead, qi, qf,
        box, params, iparams, counters, accum, lcorr, report, cand_j, cand_tb, cand_d,
        anc, cellof, cnext, cprev, chead, clev, gi, gf, crow, elog, elog_n, t_end, budget):
    """Process events in time order while they come before ``t_end`` and fewer than ``budget``
    contacts have been resolved. Returns ``REACHED``, ``BUDGET``, ``OUTCOME`` (model
    ``MODEL_OUTCOME``: a contact for the outcome step, nothing applied, ``report`` says which),
    ``TOO_BIG`` (a merge would
    make a body too big for the periodic box; nothing applied, ``report`` says which),
    ``NARROW_STALLED`` (the narrow phase could not decide; ``report`` says which pair) or
    ``INVALID`` (a non-finite event time). With the grid on (:mod:`.grid`) a merged-away
    body leaves its cell (the merged one moves to its level when it is predicted).
    The first ``len(elog)`` contacts are logged as rows ``(t, i, j)`` (``elog_n[0]`` of them).
    """
    dim = iparams[I_DIM]
    bc = iparams[I_BC]
    done = 0
    while True:
        i = calendar.top(ev_t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf)
        if i < 0:  # no body slot at all
            return REACHED
        t = hkey[0]
        if math.isnan(t):
            return INVALID
        if done >= budget:  # before the time: a spent budget ends the run though no event is left
            return BUDGET
        if not t < t_end:
            return REACHED
        code = ev_code[i]
        again = i
        other = -1
        if code >= 0:
            j = code
            if alive[j] == 0 or ver[j] != ev_pver[i]:
                counters[C_STALE] += 1
            else:
                st, keep, gone = _contact(i, j, t, X, Xu, V, q, L, I, m, rho, tloc, alive, start,
                                          cnt, ver, pool_off, pool_rad, pool_sph, owner, ev_ma,
                                          ev_mb, box, params, iparams, counters, accum, lcorr,
                                          report, heap, hkey, hpos, bnext, bprev, bhead, qi,
                                          qf, ev_t)
                if st != REACHED:
                    return st
                done += 1
                nlog = elog_n[0]
                if nlog < elog.shape[0]:
                    elog[nlog, 0] = t
                    elog[nlog, 1] = i
                    elog[nlog, 2] = j
                    elog_n[0] = nlog + 1
                again = keep
                if gone < 0:
                    other = j
                elif gi[G_ON] != 0:
                    grid_remove(gone, chead, cnext, cprev, cellof, clev, gi, crow)
        else:
            counters[C_REFRESHES] += 1
        for u in range(1, 3):  # the next event's body is one of these: start its records
            if u < qi[calendar.HSIZE]:
                h = np.uint64(heap[u])
                prefetch_row(X, h)
                prefetch_row(V, h)
                prefetch_row(anc, h)
                prefetch_row(tloc, h)
                prefetch_row(rho, h)
                prefetch_row(ev_code, h)
        for b in (again, other):
            if b < 0:
                continue
            st = predict_any(b, t, X, Xu, V, q, L, I, m, rho, tloc, alive, start, cnt, ver,
                             pool_off, pool_rad, ev_t, ev_code, ev_pver, ev_ma, ev_mb,
                             box, params, iparams, counters, cand_j, cand_tb, cand_d,
                             anc, cellof, cnext, cprev, chead, clev, gi, gf, crow)
            if st != REACHED:
                report[0] = t
                report[1] = b
                report[2] = ev_code[b]
                return st
            calendar.update(b, ev_t[b], heap, hkey, hpos, bnext, bprev, bhead, qi, qf)


@njit(cache=True)
def sync_all(t, X, Xu, V, q, L, I, tloc, alive, box, params, iparams):
    """Advance every live body to ``t``."""
    for b in range(X.shape[0]):
        if alive[b] != 0:
            advance_body(b, t, X, Xu, V, q, L, I, tloc, box, iparams[I_DIM], iparams[I_BC],
                         params[P_THETA])


@njit(cache=True)
def member_state(X, V, q, L, I, alive, start, cnt, pool_off, pool_sph, pos, vel):
    """World positions ``X + R b_i`` and velocities ``V + ω × R b_i`` of every sphere into
    ``pos``, ``vel`` (``(N, 3)``, rows by sphere index); bodies must be synchronised."""
    R = np.empty((3, 3))
    w = np.empty(3)
    Lb = np.empty(3)
    for b in range(X.shape[0]):
        if alive[b] == 0:
            continue
        quat_to_matrix(q[b], R)
        for a in range(3):  # ω = R I⁻¹ Rᵀ L
            Lb[a] = (R[0, a] * L[b, 0] + R[1, a] * L[b, 1] + R[2, a] * L[b, 2]) / I[b, a]
        for a in range(3):
            w[a] = R[a, 0] * Lb[0] + R[a, 1] * Lb[1] + R[a, 2] * Lb[2]
        for r in range(start[b], start[b] + cnt[b]):
            sph = pool_sph[r]
            for a in range(3):
                pos[sph, a] = X[b, a] + (R[a, 0] * pool_off[r, 0] + R[a, 1] * pool_off[r, 1]
                                         + R[a, 2] * pool_off[r, 2])
            d0 = pos[sph, 0] - X[b, 0]
            d1 = pos[sph, 1] - X[b, 1]
            d2 = pos[sph, 2] - X[b, 2]
            vel[sph, 0] = V[b, 0] + w[1] * d2 - w[2] * d1
            vel[sph, 1] = V[b, 1] + w[2] * d0 - w[0] * d2
            vel[sph, 2] = V[b, 2] + w[0] * d1 - w[1] * d0


@njit(cache=True)
def rotational_energies(q, L, I, alive):
    """``½ Σ L_b,k²/I_k`` per body (0 for dead bodies)."""
    out = np.zeros(q.shape[0])
    for b in range(q.shape[0]):
        if alive[b] != 0:
            out[b] = rotational_energy(q[b], L[b], I[b])
    return out


@njit(cache=True)
def max_member_overlap(pos, rad, owner, box, dim, bc):
    """Largest ``1 − |x_j − x_i|/(r_i + r_j)`` over sphere pairs of *different* bodies (minimum
    image), 0 if none overlap; all pairs, ``O(N²)`` (a test and diagnostics tool)."""
    worst = 0.0
    n = pos.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            if owner[i] == owner[j]:
                continue
            d2 = 0.0
            for k in range(dim):
                d = image(pos[j, k] - pos[i, k], box[k], bc)
                d2 += d * d
            s = rad[i] + rad[j]
            if d2 < s * s:
                ov = 1.0 - math.sqrt(d2) / s
                worst = max(worst, ov)
    return worst


@njit(cache=True)
def body_forces(pos, acc, mass, X, alive, start, cnt, pool_sph, F, T):
    """Gravity summed over each body's members (docs/theory.md §7, pkdgrav's rigid aggregates):
    ``F_b = Σ_k m_k a_k`` and the torque about the centre of mass
    ``τ_b = Σ_k (x_k − X_b) × m_k a_k``, ``k`` over the members of ``b``. ``pos``, ``acc``:
    ``(N, 3)`` member positions and accelerations by sphere index (bodies synchronised);
    ``F``, ``T``: ``(nb, 3)`` outputs (zero rows for dead bodies). Pairs inside one body add
    nothing analytically (central forces) and round-off only numerically."""
    for b in range(X.shape[0]):
        for k in range(3):
            F[b, k] = 0.0
            T[b, k] = 0.0
        if alive[b] == 0:
            continue
        for r in range(start[b], start[b] + cnt[b]):
            s = pool_sph[r]
            f0 = mass[s] * acc[s, 0]
            f1 = mass[s] * acc[s, 1]
            f2 = mass[s] * acc[s, 2]
            d0 = pos[s, 0] - X[b, 0]
            d1 = pos[s, 1] - X[b, 1]
            d2 = pos[s, 2] - X[b, 2]
            F[b, 0] += f0
            F[b, 1] += f1
            F[b, 2] += f2
            T[b, 0] += d1 * f2 - d2 * f1
            T[b, 1] += d2 * f0 - d0 * f2
            T[b, 2] += d0 * f1 - d1 * f0


@njit(cache=True)
def internal_potential(pos, mass, alive, start, cnt, pool_sph, G):
    """``W_int = −G Σ_b Σ_{k<l ∈ b} m_k m_l / |x_k − x_l|``: the potential energy of the pairs
    inside rigid bodies (constant between merges; a merge moves the pairs between the two
    bodies from the inter-body potential into it). ``O(Σ_b n_b²)``."""
    w = 0.0
    for b in range(alive.shape[0]):
        if alive[b] == 0:
            continue
        s0 = start[b]
        s1 = s0 + cnt[b]
        for r in range(s0, s1):
            k = pool_sph[r]
            for u in range(r + 1, s1):
                j = pool_sph[u]
                d2 = ((pos[j, 0] - pos[k, 0]) ** 2 + (pos[j, 1] - pos[k, 1]) ** 2
                      + (pos[j, 2] - pos[k, 2]) ** 2)
                w -= mass[k] * mass[j] / math.sqrt(d2)
    return G * w
