"""Cell grid and symmetric neighbour lists, built around the particles' anchors.

Particles ``i`` and ``j`` are neighbours iff their anchors are closer than
``reach_i + reach_j`` with ``reach = R + skin`` (stored beside the anchor). Because a particle
is refreshed (re-anchored, its list rebuilt) before it strays ``skin_i`` from its anchor, two
particles that are not neighbours cannot touch: this is what lets prediction look at
neighbours only (Smallenburg 2022, arXiv:2201.01100). The
lists are kept symmetric, so a refresh of ``i`` also edits the lists of its old and new neighbours.

Grid parameters: ``gi = [n_x, n_y, n_z]`` cells per axis (1 on unused axes) and
``gf = [o_x, o_y, o_z, c_x, c_y, c_z, reach]`` with the grid origin, the cell edges and
``reach = R_max + skin_max``. Periodic grids wrap; open and walled grids clamp, so a particle
outside the grid sits in an edge cell (clamping never separates two cells that were adjacent).

Each cell keeps its particles in a row of ``crow`` (``ccount[c]`` of its ``crow.shape[1]``
slots, a multiple of :data:`BLOCK`), and ``cellof[i]`` is the cell of ``i``. A scan copies the
rows of the cells it covers into one buffer, a block of eight at a time with no branch on the
count, and tests them all in one pass: walking a linked list per cell instead was a chain of
dependent loads, each cell ending in a mispredicted exit, and the whole scan took 1.3–1.5×
as long (N = 10^4 and 10^5, η = 0.2 and 0.5).
"""
import functools

import numpy as np
from numba import njit

from ..boundary import (PERIODIC, SH_ASPECT, SH_YREACH, SHEAR, fold_y, min_image, shear_pair,
                        shift_at, slide_deadline)
from .prefetch import prefetch_row
from .events import advance, anchor_point

BLOCK = 8  # a cell row's slots come in blocks of eight int32 (one 32-byte copy, _copy_block)
DONE, LISTS_FULL, CELL_FULL = range(3)  # what refresh returns


@njit(cache=True, inline="always")
def cell_coord(x, k, gi, gf, bc):
    """Cell coordinate of coordinate ``x`` along axis ``k``."""
    nc = gi[k]
    c = int(np.floor((x - gf[k]) / gf[3 + k]))
    # the sheet wraps in y only: its radial edges are not one place (the images are shifted)
    if bc == PERIODIC or (bc == SHEAR and k == 1):
        if c < 0 or c >= nc:  # an integer modulo costs tens of cycles; it is rarely needed
            c %= nc
    elif c < 0:
        c = 0
    elif c >= nc:
        c = nc - 1
    return c


@njit(cache=True, inline="always")
def cell_of_point(p, dim, gi, gf, bc):
    """Linear cell index of point ``p``."""
    c = 0
    for k in range(dim - 1, -1, -1):
        c = c * gi[k] + cell_coord(p[k], k, gi, gf, bc)
    return c


@njit(cache=True, inline="always")
def grid_insert(i, c, ccount, crow, cellof):
    """Append particle ``i`` to the row of cell ``c``, which has room."""
    m = ccount[c]
    crow[c, m] = i
    ccount[c] = m + 1
    cellof[i] = c


@njit(cache=True, inline="always")
def grid_remove(i, ccount, crow, cellof):
    """Take particle ``i`` out of its cell's row: the row's last entry takes its slot."""
    c = cellof[i]
    m = ccount[c] - 1
    for q in range(m):
        if crow[c, q] == i:
            crow[c, q] = crow[c, m]
            break
    ccount[c] = m


@njit(cache=True, _nrt=False)
def bin_all(anchor, dim, bc, gi, gf, ccount, crow, cellof):
    """File every particle in the cell of its anchor, in increasing order; returns the fullest
    cell's count. Counts go on past a row's room (nothing is written there): if the result
    exceeds ``crow.shape[1]``, the caller widens the rows and bins again."""
    ccount[:] = 0
    room = crow.shape[1]
    most = 0
    for i in range(anchor.shape[0]):
        c = cell_of_point(anchor[i], dim, gi, gf, bc)
        m = ccount[c]
        if m < room:
            crow[c, m] = i
        ccount[c] = m + 1
        cellof[i] = c
        most = max(most, m + 1)
    return most


@njit(cache=True, inline="always")
def _span(c, r, nc, bc):
    """Cells ``c - r … c + r`` along one axis as ``(lo, hi)``; periodic ones wrap later."""
    if bc == PERIODIC:
        if 2 * r + 1 >= nc:
            return 0, nc - 1
        return c - r, c + r
    return max(c - r, 0), min(c + r, nc - 1)


@njit(cache=True, inline="always")
def _wrap_cell(c, nc, bc):
    """Periodic cell coordinate ``c ∈ [−nc, 2nc)`` folded into ``[0, nc)`` without a division."""
    if bc == PERIODIC:
        if c < 0:
            return c + nc
        if c >= nc:
            return c - nc
    return c


@njit(cache=True, inline="always")
def _axis_span(cc, k, dim, reach_i, gi, gf, bc):
    """Cell range to scan along axis ``k`` around cell coordinate ``cc`` for a particle of
    reach ``reach_i`` (``(0, 0)`` on axes beyond ``dim``)."""
    if k >= dim:
        return 0, 0
    r = int(np.ceil((reach_i + gf[6]) / gf[3 + k]))
    return _span(cc, r, gi[k], bc)


@njit(cache=True, inline="always")
def _cell_spans(cx, cy, cz, dim, reach_i, gi, gf, bc):
    """Cell ranges ``(lox, hix, loy, hiy, loz, hiz)`` a scan around cell ``(cx, cy, cz)`` covers."""
    lox, hix = _axis_span(cx, 0, dim, reach_i, gi, gf, bc)
    loy, hiy = _axis_span(cy, 1, dim, reach_i, gi, gf, bc)
    loz, hiz = _axis_span(cz, 2, dim, reach_i, gi, gf, bc)
    return lox, hix, loy, hiy, loz, hiz


@njit(cache=True, inline="always")
def _spans(p, dim, reach_i, gi, gf, bc):
    """:func:`_cell_spans` around the cell of point ``p``."""
    cx = cell_coord(p[0], 0, gi, gf, bc)
    cy = cell_coord(p[1], 1, gi, gf, bc) if dim > 1 else 0
    cz = cell_coord(p[2], 2, gi, gf, bc) if dim > 2 else 0
    return _cell_spans(cx, cy, cz, dim, reach_i, gi, gf, bc)


@njit(cache=True, inline="always")
def _compact(idx, ok, m, out, count):
    """Append the ``idx[q]`` with ``ok[q]`` (``q < m``) to ``out[count:]``; returns the new count.

    ``out`` holds ``len(out) − 1`` entries and one spare slot: every candidate is written at
    ``out[min(count, len(out) − 1)]`` and kept by advancing ``count``, with no branch on the
    test (it is a coin flip, and mispredicting it cost 8 % of a scan). Counting goes on past
    the room, so a caller can see how much it needs."""
    last = out.shape[0] - 1
    for q in range(m):
        out[min(count, last)] = idx[q]
        count += ok[q]
    return count


@njit(cache=True, _nrt=False, forceinline=True)
def _test(i, m, p, reach_i, anchor, reach, L, dim, bc, cbuf, abuf, out, count):
    """Keep the first ``m`` candidates ``cbuf[0]`` that are not ``i`` and whose anchor is within
    ``reach_i + reach_j`` of ``p``: their anchors and reaches gathered into the columns of
    ``abuf`` (:func:`_gather_anchors`), one branch-free pass of tests into ``cbuf[1]``
    (:func:`_mark`), then :func:`_compact` into ``out[count:]``; returns the new count.

    Inlined by LLVM (``forceinline``) at :func:`collect`'s two call sites, after numba has
    typed it once: numba's own inlining typed the vector loop twice, and the default scene's
    cold start took 38–40 s against 31 s."""
    cand = cbuf[0]
    ok = cbuf[1]
    for q in range(m):  # start every anchor loading first: the rows index all over memory
        prefetch_row(anchor, cand[q])
    row = 8 * (dim + 1)
    if anchor.strides[0] == row and reach.strides[0] == row and anchor.strides[1] == 8:
        # System's (anchor, reach) records: past this test LLVM knows the strides
        _gather_anchors(m, cand, anchor, reach, dim, abuf)
    else:
        _gather_anchors(m, cand, anchor, reach, dim, abuf)
    _mark(i, m, cand, p, L, reach_i, dim, bc, abuf, ok)
    return _compact(cand, ok, m, out, count)


@njit(cache=True, inline="always")
def _gather_anchors(m, cand, anchor, reach, dim, abuf):
    """Columns ``q < m`` of ``abuf``: candidate ``cand[q]``'s anchor (rows ``0 … dim − 1``) and
    reach (row ``dim``), so that :func:`_mark` reads contiguous rows."""
    for q in range(m):
        u = np.uint32(cand[q])  # unsigned: no negative-index wraparound on each load
        for k in range(dim):
            abuf[k, q] = anchor[u, k]
        abuf[dim, q] = reach[u]


@njit(cache=True, inline="always")
def _mark(i, m, cand, p, L, reach_i, dim, bc, abuf, ok):
    """``ok[q]``: whether candidate ``cand[q]`` (``q < m``) is not ``i`` and its anchor
    (``abuf[:dim, q]``) lies within ``reach_i + reach_j`` (``abuf[dim, q]``) of ``p``.

    Plain rows and the minimum image as selects (:func:`_image_select`) make this a loop of
    vector code: with the anchors read through ``cand`` and ``min_image``'s branches it stayed
    scalar, and the whole scan took 1.16–1.20× as long (N = 10^4 and 10^5, η = 0.2 and 0.5)."""
    # p and L as scalars: LLVM cannot tell that the stores into ok leave them alone, and
    # reloaded p[k], L[k] and L[k]/2 for every candidate
    p0, p1, p2 = _first3(p, dim, 0.0)
    L0, L1, L2 = _first3(L, dim, 1.0)
    x = abuf[0]
    y = abuf[min(1, dim)]
    z = abuf[min(2, dim)]
    r = abuf[dim]
    for q in range(m):
        d = _image_select(x[q] - p0, L0, bc)
        d2 = d * d
        if dim > 1:
            d = _image_select(y[q] - p1, L1, bc)
            d2 += d * d
        if dim > 2:
            d = _image_select(z[q] - p2, L2, bc)
            d2 += d * d
        lim = reach_i + r[q]
        ok[q] = (d2 < lim * lim) & (cand[q] != i)


@njit(cache=True, inline="always")
def _image_select(dx, L, bc):
    """:func:`~hsim.boundary.min_image`, bit for bit, as two selects instead of branches (which
    keep a loop from vectorising)."""
    if bc == PERIODIC:
        h = 0.5 * L
        y = dx - L if dx > h else dx
        return dx + L if dx < -h else y
    return dx


@njit(cache=True, inline="always")
def _first3(a, dim, fill):
    """``a[0], a[1], a[2]`` for the first ``dim`` entries, ``fill`` past them."""
    return a[0], a[1] if dim > 1 else fill, a[2] if dim > 2 else fill


@njit(cache=True, inline="always")
def _copy_block(src, a, dst, b):
    """``dst[b : b + 8] = src[a : a + 8]`` (:data:`BLOCK` entries), all loads before all
    stores: LLVM cannot tell that the two never overlap, and copied entry by entry, each load
    waited for the store before it; grouped, the block is one vector load and store (a scan
    1.10× as fast at N = 10^4, η = 0.2)."""
    u1, u2, u3, u4 = np.uint64(1), np.uint64(2), np.uint64(3), np.uint64(4)
    u5, u6, u7 = np.uint64(5), np.uint64(6), np.uint64(7)
    x0, x1, x2, x3 = src[a], src[a + u1], src[a + u2], src[a + u3]
    x4, x5, x6, x7 = src[a + u4], src[a + u5], src[a + u6], src[a + u7]
    dst[b] = x0
    dst[b + u1] = x1
    dst[b + u2] = x2
    dst[b + u3] = x3
    dst[b + u4] = x4
    dst[b + u5] = x5
    dst[b + u6] = x6
    dst[b + u7] = x7


@njit(cache=True, _nrt=False, forceinline=True)
def collect(i, p, anchor, reach, L, dim, bc, gi, gf, ccount, crow, cbuf, abuf, out, t):
    """Write the neighbours of a particle ``i`` anchored at ``p`` into ``out``; returns their count.

    The rows of the cells around ``p`` are copied into ``cbuf[0]`` (``(2, m)`` int32, at least
    two rows' room), whole blocks of :data:`BLOCK`, then tested by :func:`_test`, in batches when
    they fill the buffer (``abuf``: ``(dim + 1, m)`` float64, for their anchors). ``out`` is
    :func:`_compact`'s (a spare slot; the count goes on past the room). ``t`` is the time of the
    search, which only the shearing sheet's sliding images read (:func:`sheet_collect`).
    """
    if bc == SHEAR:
        return sheet_collect(i, p, t, anchor, reach, L, dim, gi, gf, ccount, crow, out)
    reach_i = reach[i]
    lox, hix, loy, hiy, loz, hiz = _spans(p, dim, reach_i, gi, gf, bc)
    for cz in range(loz, hiz + 1):  # start every row loading: the copies below wait on them
        bz = _wrap_cell(cz, gi[2], bc) * gi[1]
        for cy in range(loy, hiy + 1):
            by = (bz + _wrap_cell(cy, gi[1], bc)) * gi[0]
            for cx in range(lox, hix + 1):
                prefetch_row(crow, np.uint64(by + _wrap_cell(cx, gi[0], bc)))
    cand = cbuf[0]
    room = cand.shape[0] - crow.shape[1]  # a row always fits below this
    m = 0
    count = 0
    for cz in range(loz, hiz + 1):
        bz = _wrap_cell(cz, gi[2], bc) * gi[1]
        for cy in range(loy, hiy + 1):
            by = (bz + _wrap_cell(cy, gi[1], bc)) * gi[0]
            for cx in range(lox, hix + 1):
                c = np.uint64(by + _wrap_cell(cx, gi[0], bc))
                if m > room:
                    count = _test(i, m, p, reach_i, anchor, reach, L, dim, bc, cbuf, abuf, out,
                                  count)
                    m = 0
                k = ccount[c]
                um = np.uint64(m)
                for b in range(0, max(k, 1), BLOCK):  # the first block even when empty
                    ub = np.uint64(b)
                    _copy_block(crow[c], ub, cand, um + ub)
                m += k
    return _test(i, m, p, reach_i, anchor, reach, L, dim, bc, cbuf, abuf, out, count)


@functools.cache
def list_builder(DIM, BC):
    """``build_all`` (below) for one (dimension, boundary), cached in-process and on disk."""
    # dim and bc are constants so that the candidate test below compiles to vector code.
    @njit(cache=True, _nrt=False)
    def build_all(anchor, reach, L, gi, gf, ccount, crow, cellof, nl, nn, start, order, cand,
                  cidx, ok, buf):
        """Bin every anchor and build all lists; returns ``(need, room, most)``.

        ``need`` is the longest list and ``room`` the most candidates around one cell: if
        ``need > nl.shape[1]`` or ``room > len(cidx)`` the lists are incomplete, and the caller
        must grow ``nl`` or the candidate buffers (``cand``: (d + 1, room) anchors and reaches,
        ``cidx``, ``ok``) and retry. ``most`` is the fullest cell's count (:func:`bin_all`): if
        it exceeds ``crow.shape[1]`` the caller widens the rows and bins again (the lists are
        complete). ``buf`` has ``nl.shape[1] + 1`` slots, ``start`` one per cell and one more,
        ``order`` one per particle.

        The cells' rows are filled for the refreshes to come. The lists themselves come
        from a counting sort by cell (cell ``c`` holds ``order[start[c]:start[c + 1]]``): the
        anchors of the cells around ``c`` are gathered once into ``cand`` (a row of x-adjacent
        cells is one run of the sort), then every particle of ``c`` is tested against all of them
        in one pass that vectorises, and the kept ones are compacted into its row. The neighbours
        are :func:`collect`'s (the same test, around each particle's own cell).
        """
        n = anchor.shape[0]
        ncell = ccount.shape[0]
        most = bin_all(anchor, DIM, BC, gi, gf, ccount, crow, cellof)
        if BC == SHEAR:  # at the time origin, where a rebuild happens
            if most > crow.shape[1]:  # the lists read the rows: widen them first (the caller)
                return 0, 0, most
            return sheet_build(anchor, reach, L, DIM, gi, gf, ccount, crow, nl, nn, buf), 0, most
        start[0] = 0
        for c in range(ncell):
            start[c + 1] = start[c] + ccount[c]
        # start[c + 1] ends cell c's run; filling each run from its end leaves it at the run's
        # start (members in increasing order), so one shift down gives start[c] = start of c
        for i in range(n - 1, -1, -1):
            c = cellof[i] + 1
            start[c] -= 1
            order[start[c]] = i
        for c in range(ncell):
            start[c] = start[c + 1]
        start[ncell] = n
        cap = nl.shape[1]
        need = 0
        room = 0
        for c in range(ncell):
            if start[c + 1] == start[c]:
                continue
            nb = _gather(c, anchor, reach, DIM, BC, gi, gf, start, order, cand, cidx)
            room = max(room, nb)
            if nb > cidx.shape[0]:
                continue
            for m in range(start[c], start[c + 1]):
                # each particle fills its own row: the test is symmetric (the same bits from
                # either side), so the lists come out symmetric without a store to the partner
                i = order[m]
                count = _select(i, nb, anchor, reach, L, DIM, BC, cand, cidx, ok, buf)
                need = max(need, count)
                q = min(count, cap)
                for k in range(q):
                    nl[i, k] = buf[k]
                nn[i] = q
        return need, room, most

    return build_all


@njit(cache=True, inline="always")
def _gather(c, anchor, reach, dim, bc, gi, gf, start, order, cand, cidx):
    """Copy the anchors and reaches of every particle in the cells a scan around cell ``c``
    covers (for the largest reach) into ``cand``, their indices into ``cidx``; returns their
    count, which goes on past the room (nothing is written there)."""
    cx = c % gi[0]
    cy = (c // gi[0]) % gi[1]
    cz = c // (gi[0] * gi[1])
    lox, hix, loy, hiy, loz, hiz = _cell_spans(cx, cy, cz, dim, gf[6], gi, gf, bc)
    nx = gi[0]
    room = cidx.shape[0]
    nb = 0
    for z in range(loz, hiz + 1):
        bz = _wrap_cell(z, gi[2], bc) * gi[1]
        for y in range(loy, hiy + 1):
            by = (bz + _wrap_cell(y, gi[1], bc)) * nx
            # x cells lox..hix as at most two runs of consecutive cell indices
            a0, a1 = lox, hix
            b0, b1 = 0, -1
            if a0 < 0:  # periodic wrap below: cells nx + a0 .. nx − 1 first
                b0, b1 = 0, a1
                a0, a1 = nx + a0, nx - 1
            elif a1 >= nx:
                b0, b1 = 0, a1 - nx
                a1 = nx - 1
            for r in range(2):
                c0, c1 = (a0, a1) if r == 0 else (b0, b1)
                if c1 < c0:
                    continue
                for m in range(start[by + c0], start[by + c1 + 1]):
                    if nb < room:
                        j = order[m]
                        for k in range(dim):
                            cand[k, nb] = anchor[j, k]
                        cand[dim, nb] = reach[j]
                        cidx[nb] = j
                    nb += 1
    return nb


@njit(cache=True, inline="always")
def _select(i, nb, anchor, reach, L, dim, bc, cand, cidx, ok, out):
    """:func:`_test` for the ``nb`` gathered candidates, into ``out``; returns the count.

    The distance tests are one branch-free pass (vector code), then the kept indices are
    compacted with :func:`collect`'s spare-slot write."""
    reach_i = reach[i]
    for m in range(nb):
        d2 = 0.0
        for k in range(dim):
            d = min_image(cand[k, m] - anchor[i, k], L[k], bc)
            d2 += d * d
        lim = reach_i + cand[dim, m]
        ok[m] = (d2 < lim * lim) & (cidx[m] != i)
    return _compact(cidx, ok, nb, out, 0)


@njit(cache=True, inline="always")
def _drop(j, i, nl, nn):
    """Remove ``i`` from ``j``'s list (order is irrelevant, so swap with the last entry)."""
    uj = np.uint32(j)
    m = nn[uj] - 1
    for q in range(nn[uj]):
        if nl[uj, q] == i:
            nl[uj, q] = nl[uj, m]
            nn[uj] = m
            return


@njit(cache=True, inline="always")
def plan_refresh(i, p, c, anchor, reach, L, dim, bc, gi, gf, ccount, crow, cellof, cbuf, abuf, nl,
                 nn, scratch, stamp, tag, t):
    """Collect ``i``'s new neighbours (anchor ``p`` in cell ``c``) into ``scratch`` without
    changing anything.

    ``scratch`` has ``nl.shape[1] + 1`` slots (the last is :func:`collect`'s spare).

    Returns the count, or ``-LISTS_FULL`` if some list would overflow its capacity
    ``nl.shape[1]``, or ``-CELL_FULL`` if ``i`` moves into a cell whose row is full (both rare,
    both recoverable: the caller makes room and retries). Old neighbours are stamped with
    ``tag`` so that only genuinely new ones need room.
    """
    cap = nl.shape[1]
    if c != cellof[i] and ccount[c] >= crow.shape[1]:
        return -CELL_FULL
    count = collect(i, p, anchor, reach, L, dim, bc, gi, gf, ccount, crow, cbuf, abuf,
                    scratch, t)
    if count > cap:
        return -LISTS_FULL
    # Every old and new neighbour's list row is loaded next (commit_refresh: appended to,
    # searched and dropped from): their indices defeat the hardware prefetcher
    for q in range(nn[i]):
        uj = np.uint32(nl[i, q])  # unsigned: no negative-index wraparound on each access
        stamp[uj] = tag
        prefetch_row(nl, uj)
    for q in range(count):
        uj = np.uint32(scratch[q])
        prefetch_row(nl, uj)
        if stamp[uj] != tag and nn[uj] >= cap:
            return -LISTS_FULL
    return count


@njit(cache=True, inline="always")
def commit_refresh(i, count, p, c, anchor, dim, ccount, crow, cellof, nl, nn, scratch, stamp, tag):
    """Re-anchor ``i`` at ``p``, move it to its new cell ``c`` and install the planned list.

    Old neighbours carry ``stamp == tag`` (from :func:`plan_refresh`). Most stay neighbours, and
    their lists already hold ``i``: only those that leave lose it, and only new ones gain it.
    """
    for k in range(dim):
        anchor[i, k] = p[k]
    if c != cellof[i]:
        grid_remove(i, ccount, crow, cellof)
        grid_insert(i, c, ccount, crow, cellof)
    for q in range(count):
        uj = np.uint32(scratch[q])  # unsigned: no negative-index wraparound on each access
        if stamp[uj] == tag:
            stamp[uj] = -tag  # kept
        else:
            nl[uj, nn[uj]] = i
            nn[uj] += 1
    for q in range(nn[i]):
        j = nl[i, q]
        if stamp[np.uint32(j)] == tag:  # left the shell
            _drop(j, i, nl, nn)
    for q in range(count):
        nl[i, q] = scratch[q]
    nn[i] = count


@njit(cache=True, _nrt=False, forceinline=True)
def refresh(i, t, pos, vel, tloc, L, anchor, reach, skin, lead, p, gi, gf, ccount, crow, cellof,
            cbuf, abuf, nl, nn, scratch, stamp, tag, dim, bc, slide):
    """Advance ``i`` to ``t``, re-anchor it (at :func:`~hsim.engine.events.anchor_point`) and
    rebuild its list; returns :data:`DONE`, or :data:`LISTS_FULL` or :data:`CELL_FULL` when
    a neighbour list or the row of ``i``'s new cell has no room. In the shearing sheet it also
    sets ``i``'s re-anchor deadline ``slide[i]`` (:func:`hsim.boundary.slide_deadline`).

    Nothing changes unless it returns DONE (the caller makes room and retries). numba types
    it once per (dimension, boundary), with ``dim`` and ``bc`` as constants (2.5–3 % faster at
    η = 0.2 than both at run time), and LLVM inlines that one copy into each event loop
    (``forceinline``), with :func:`collect` and :func:`_test`. Called, the refresh alone took
    ~150 words of array arguments on the stack, and with the queue's calls the loop ran 1.17×
    slower at η = 0.2 (N = 10^4); numba's own inlining (``inline="always"``) re-typed them in
    every loop variant and doubled a variant's compile time.
    """
    anchor_point(i, t, pos, vel, tloc, skin, lead, L, dim, bc, p)
    c = cell_of_point(p, dim, gi, gf, bc)
    tag[0] += 1
    count = plan_refresh(i, p, c, anchor, reach, L, dim, bc, gi, gf, ccount, crow, cellof, cbuf,
                         abuf, nl, nn, scratch, stamp, tag[0], t)
    if count < 0:
        return -count
    advance(i, t, pos, vel, tloc, L, dim, bc)
    commit_refresh(i, count, p, c, anchor, dim, ccount, crow, cellof, nl, nn, scratch, stamp,
                   tag[0])
    if bc == SHEAR:
        slide[i] = slide_deadline(t, p[0], reach[i], skin[i], L)
    return DONE


@njit(cache=True)
def spread_rows(flat, n, old, cap, nn):
    """Move neighbour-list row ``i`` from ``flat[i·old:]`` to ``flat[i·cap:]`` (``cap > old``), in
    place: the rows go last first, so that none is overwritten before it moves. Only the ``nn[i]``
    listed entries of each row are moved (the rest of a row is never read)."""
    for i in range(n - 1, 0, -1):
        src = i * old
        dst = i * cap
        for q in range(nn[i] - 1, -1, -1):
            flat[dst + q] = flat[src + q]



@njit(cache=True, inline="always")
def sheet_collect(i, p, t, anchor, reach, L, dim, gi, gf, ccount, crow, out):
    """:func:`collect` in the shearing sheet: the cells within reach of ``p``, where across the
    radial boundary the cells are those of the image, shifted in y by ``±S(t)`` at the search
    time ``t``, and each candidate is tested at its nearest image (:func:`hsim.boundary.shear_pair`).
    In y the reach is ``g`` times longer (``L[SH_YREACH]``, :func:`_sheet_test`). A grid too
    small for distinct cells is scanned whole."""
    reach_i = reach[i]
    nx = gi[0]
    ny = gi[1]
    rx = int(np.ceil((reach_i + gf[6]) / gf[3]))
    ry = int(np.ceil(L[SH_YREACH] * (reach_i + gf[6]) / gf[4]))
    count = 0
    if 2 * rx + 1 >= nx or 2 * ry + 1 >= ny:
        for c in range(nx * ny):
            count = _sheet_test(i, c, p, t, reach_i, anchor, reach, L, dim, ccount, crow, out,
                                count)
        return count
    shift = shift_at(t, L)
    cx0 = cell_coord(p[0], 0, gi, gf, SHEAR)
    for cxu in range(cx0 - rx, cx0 + rx + 1):
        ys = p[1]
        cx = cxu
        if cxu >= nx:  # past the outer edge: the inner cells' image, at y − S
            cx = cxu - nx
            ys = p[1] + shift
        elif cxu < 0:
            cx = cxu + nx
            ys = p[1] - shift
        cy0 = cell_coord(fold_y(ys, L[1]), 1, gi, gf, SHEAR)
        for cyu in range(cy0 - ry, cy0 + ry + 1):
            cy = cyu % ny
            count = _sheet_test(i, cy * nx + cx, p, t, reach_i, anchor, reach, L, dim, ccount,
                                crow, out, count)
    return count


@njit(cache=True, inline="always")
def _sheet_test(i, c, p, t, reach_i, anchor, reach, L, dim, ccount, crow, out, count):
    """Append the particles of cell ``c`` (not ``i``) whose anchors' nearest image at ``t`` may
    bring the two within contact, to ``out`` (:func:`_compact`'s spare slot).

    Each particle strays in its ellipsoid ``E(s) = {d : d_x² + (d_y/q)² + d_z² ≤ s²}`` about
    its anchor (:func:`hsim.predict.refresh_time`); the pair can touch only if the anchors'
    separation lies in ``E(s_i + s_j) ⊕ B(R_i + R_j)``. With ``ℓ = reach_i + reach_j`` that
    set lies in ``d_x² + (d_y/q)² + d_z² < ℓ²`` (scaled by ``1/q`` in y, the ball becomes an
    ellipsoid inside ``B(R_i + R_j)``) and in ``|d_y| < g ℓ`` (its y extent
    ``R_i + R_j + q (s_i + s_j)``, ``g = L[SH_YREACH]``): both are tested. Symmetric in ``i``
    and ``j``, bit for bit (``q`` is a power of two)."""
    last = out.shape[0] - 1
    q = L[SH_ASPECT]
    g = L[SH_YREACH]
    for k in range(ccount[c]):
        j = crow[c, k]
        dz = anchor[j, 2] - p[2] if dim > 2 else 0.0
        dx, dy, dz, _ = shear_pair(anchor[j, 0] - p[0], anchor[j, 1] - p[1], dz, 0.0, t, L)
        lim = reach_i + reach[j]
        dq = dy / q
        if dx * dx + dq * dq + dz * dz < lim * lim and abs(dy) < g * lim and j != i:
            out[min(count, last)] = j
            count += 1
    return count


@njit(cache=True, inline="always")
def sheet_build(anchor, reach, L, dim, gi, gf, ccount, crow, nl, nn, buf):
    """Every list of the sheet from the binned anchors, at time 0 (:func:`sheet_collect`);
    returns the longest (the lists are complete if it fits ``nl``). The test is symmetric, bit
    for bit, so the lists are."""
    cap = nl.shape[1]
    need = 0
    for i in range(anchor.shape[0]):
        count = sheet_collect(i, anchor[i], 0.0, anchor, reach, L, dim, gi, gf, ccount, crow,
                              buf)
        need = max(need, count)
        q = min(count, cap)
        for k in range(q):
            nl[i, k] = buf[k]
        nn[i] = q
    return need
