"""A hierarchical cell grid of bodies keyed on their bounding spheres, around anchors.

Each body ``i`` has an *anchor* ``A_i`` and a *reach* ``ρ_i + s`` with one skin ``s`` for every
body. A body gets a re-prediction event (which re-anchors it) before its centre strays ``s``
from its anchor. The centre moves on a straight line at ``|V_i|``, so the anchor is put a skin
ahead of it, ``A_i = x_i + τ V_i`` with ``τ = s/|V_i|`` (``x_i`` the centre when it was last
predicted): the centre then crosses the ball of radius ``s`` around ``A_i`` along a diameter
and is re-predicted ``2τ`` later, twice as late as from an anchor at ``x_i``, for the same
bodies per prediction (a body at rest is anchored where it is). Two bodies whose anchors lie farther
apart than ``ρ_i + ρ_j + 2s`` (minimum image) therefore cannot touch before one of them is
re-predicted, and a prediction looks only at the bodies whose anchors are closer (Smallenburg
2022, arXiv:2201.01100, for the sphere engine's anchors; :mod:`hsim.engine.cells`). Nothing of
this needs the box size: another periodic image of a neighbour is watched by the image refresh
of :mod:`.engine`, as in the all-pairs search.

**Levels.** Aggregates grow to many monomer sizes, and cells sized to the largest body would
make every monomer look at hundreds of bodies. So the anchors are filed in a hierarchy of grids
(level ``ℓ`` of cells about ``2^ℓ`` times as wide as level 0, whose cells are ``2 (r + s)``
wide for the monomer radius ``r``): a body sits at the lowest level whose cells are at least
``2 (ρ_i + s)`` wide, or at the top level (one cell). A body's partners at level ``ℓ`` then lie
within ``ρ_i + s + e_ℓ/2`` of its anchor (``e_ℓ`` the level's narrowest cell edge), in the
cells up to ``⌈(ρ_i + s + e_ℓ/2)/e_ℓ⌉`` away: the ``3^d`` around its own at its level and
above, more below (a big body meets many small ones). Empty levels are skipped. Periodic
levels span the box; open ones the centres' bounding box when every body is predicted afresh
(:func:`layout`), and anchors outside are clamped into the edge cells (two anchors closer than
``k`` cells are then still at most ``k`` cells apart).

Cells hold doubly linked lists: ``chead[c]`` the first body of cell ``c`` (``-1`` for none),
``cnext``/``cprev`` the neighbours in the list, ``cellof[i]`` the cell of ``i`` (``-1`` when
not filed), ``clev[i]`` its level. The same lists are kept in rows (``crow``, int32, ``ROW``
entries per cell): ``crow[ROW c]`` is the count of cell ``c`` and, while it is at most
``ROW − 1``, the entries after it are the list in its order; a query copies whole rows with no
branch on the count and tests the bodies gathered in one pass (:func:`.engine.predict_cells`),
and walks the list of a fuller cell. Following the lists instead (a chain of dependent loads,
each cell ending in a mispredicted exit) took 1.6× as long per prediction (every body of the
aggregation gas of 10^4 monomers predicted afresh). The last ``SCRATCH`` entries of ``crow``
are the query's buffer. ``gi = [on, levels, ·, ·]`` then per level ``ℓ`` at ``4 + 5ℓ``:
``n_x, n_y, n_z`` (cells per axis, 1 on unused axes), the offset of its cells in ``chead`` and
its number of bodies; ``gf = [s]`` then per level at ``1 + 6ℓ``: origin and cell
edges, then at ``G_RHO + ℓ`` the largest bounding radius ``M_ℓ`` filed at the level since it was
laid out (an upper bound of the radii there: bodies leave and shrink without lowering it)
(``on`` = 1 when the engine predicts through the grid).

**The query.** A body ``i`` looks at level ``ℓ`` only within ``R_ℓ = ρ_i + s + M_ℓ + s`` of its
anchor, since every partner there has ``ρ_j ≤ M_ℓ``, and only at the cells whose box comes that
close (a sphere against the boxes, not the ``3^d`` block around its cell; :func:`cell_gap`).
"""
import math

import numpy as np
from numba import njit

from hsim.boundary import PERIODIC
from hsim.engine.links import push, unlink

G_ON = 0  # gi[G_ON]: predictions go through the grid
G_LEVELS = 1  # gi[G_LEVELS]: number of levels
G_SKIN = 0  # gf[G_SKIN]: the skin s
MAX_LEVELS = 24
NGI = 4 + 5 * MAX_LEVELS
G_RHO = 1 + 6 * MAX_LEVELS  # gf[G_RHO + lev]: the level's bound M_lev of the bounding radii
NGF = G_RHO + MAX_LEVELS
# a cell's box is widened by this fraction of its edge against the round-off of the filing
GAP_SLACK = 2.0 ** -20
ROW = 8  # int32 per cell in crow: the count, then up to ROW - 1 bodies (half a cache line)
SCRATCH = 1024  # entries at the end of crow: the query's buffer of gathered bodies


def crow_size(n_cells):
    """The length of ``crow`` for a grid of room for ``n_cells`` cells."""
    return ROW * n_cells + SCRATCH


@njit(cache=True, inline="always")
def cell_coord(x, k, lev, gi, gf, bc):
    """Cell coordinate at level ``lev`` of coordinate ``x`` along axis ``k`` (wrapped periodic,
    else clamped)."""
    nc = gi[4 + 5 * lev + k]
    f = 1 + 6 * lev
    c = int(math.floor((x - gf[f + k]) / gf[f + 3 + k]))
    if bc == PERIODIC:
        if c < 0 or c >= nc:  # an integer modulo costs tens of cycles; it is rarely needed
            c %= nc
    elif c < 0:
        c = 0
    elif c >= nc:
        c = nc - 1
    return c


@njit(cache=True, _nrt=False)
def cell_of(p, lev, dim, gi, gf, bc):
    """Index in ``chead`` of the cell of point ``p`` at level ``lev``."""
    b = 4 + 5 * lev
    c = 0
    for k in range(dim - 1, -1, -1):
        c = c * gi[b + k] + cell_coord(p[k], k, lev, gi, gf, bc)
    return gi[b + 3] + c


@njit(cache=True, _nrt=False)
def level_of(r, dim, gi, gf):
    """The level of a body of bounding radius ``r``: the lowest whose cells are at least
    ``2 (r + s)`` wide, else the top one."""
    need = 2.0 * (r + gf[G_SKIN])
    top = gi[G_LEVELS] - 1
    for lev in range(top):
        if min_edge(lev, dim, gf) >= need:
            return lev
    return top


@njit(cache=True, inline="always")
def min_edge(lev, dim, gf):
    """The narrowest cell edge at level ``lev``."""
    f = 1 + 6 * lev + 3
    e = gf[f]
    for k in range(1, dim):
        e = min(e, gf[f + k])
    return e


@njit(cache=True, _nrt=False, forceinline=True)
def insert(i, c, lev, chead, cnext, cprev, cellof, clev, gi, crow):
    """File body ``i`` at the head of cell ``c`` (of level ``lev``), in its list and row."""
    push(i, c, chead, cnext, cprev)
    cellof[i] = c
    clev[i] = lev
    gi[4 + 5 * lev + 4] += 1
    r = ROW * c
    k = crow[r]
    if k < ROW - 1:
        for u in range(r + k, r, -1):
            crow[u + 1] = crow[u]
        crow[r + 1] = i
    crow[r] = k + 1


@njit(cache=True, _nrt=False, forceinline=True)
def remove(i, chead, cnext, cprev, cellof, clev, gi, crow):
    """Take body ``i`` out of its cell's list and row (nothing if it is not filed)."""
    c = cellof[i]
    if c < 0:
        return
    unlink(i, c, chead, cnext, cprev)
    cellof[i] = -1
    gi[4 + 5 * clev[i] + 4] -= 1
    clev[i] = -1
    r = ROW * c
    k = crow[r]
    crow[r] = k - 1
    if k < ROW:
        u = r + 1
        while crow[u] != i:
            u += 1
        for v in range(u, r + k):
            crow[v] = crow[v + 1]
    elif k == ROW:  # the list fits the row again
        j = chead[c]
        for u in range(r + 1, r + ROW):
            crow[u] = j
            j = cnext[j]


@njit(cache=True, _nrt=False, forceinline=True)
def file_body(i, rho_i, p, dim, bc, gi, gf, chead, cnext, cprev, cellof, clev, crow):
    """Move body ``i`` (bounding radius ``rho_i``, anchored at ``p``) to its level and cell."""
    lev = level_of(rho_i, dim, gi, gf)
    if rho_i > gf[G_RHO + lev]:
        gf[G_RHO + lev] = rho_i
    c = cell_of(p, lev, dim, gi, gf, bc)
    if c != cellof[i]:
        remove(i, chead, cnext, cprev, cellof, clev, gi, crow)
        insert(i, c, lev, chead, cnext, cprev, cellof, clev, gi, crow)


@njit(cache=True)
def rebin_all(anc, rho, alive, dim, bc, gi, gf, chead, cnext, cprev, cellof, clev, crow):
    """File every live body in the cell of its anchor at its level (in decreasing index order,
    so that every list runs in increasing index order); each level's bound ``M_ℓ`` takes in
    the radii filed (a grid restored from a checkpoint keeps the bounds it had)."""
    chead[:] = -1
    crow[:] = 0
    for lev in range(gi[G_LEVELS]):
        gi[4 + 5 * lev + 4] = 0
    for i in range(anc.shape[0] - 1, -1, -1):
        cellof[i] = -1
        clev[i] = -1
        if alive[i] != 0:
            lev = level_of(rho[i], dim, gi, gf)
            if rho[i] > gf[G_RHO + lev]:
                gf[G_RHO + lev] = rho[i]
            insert(i, cell_of(anc[i], lev, dim, gi, gf, bc), lev, chead, cnext, cprev, cellof,
                   clev, gi, crow)


@njit(cache=True)
def layout(X, alive, r0, dim, bc, box, gi, gf, cap):
    """Lay the levels out: level 0 of cells at least ``2 (r0 + s)`` wide, each next level twice
    as wide, up to one cell, over the box (periodic) or the centres' bounding box (open); at most
    ``cap`` cells in all (``chead``'s length); every level's bound ``M_ℓ`` starts at 0."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for i in range(X.shape[0]):
        if alive[i] != 0:
            for k in range(dim):
                lo[k] = min(lo[k], X[i, k])
                hi[k] = max(hi[k], X[i, k])
    span = np.zeros(3)
    for k in range(dim):
        if bc == PERIODIC:
            lo[k] = 0.0
            span[k] = box[k]
        elif not lo[k] <= hi[k]:
            lo[k] = 0.0
        else:
            span[k] = hi[k] - lo[k]
    for lev in range(MAX_LEVELS):
        gf[G_RHO + lev] = 0.0
    per = max(1, int(math.floor((0.5 * cap) ** (1.0 / dim))))
    edge = 2.0 * (r0 + gf[G_SKIN])
    off = 0
    lev = 0
    while True:
        b = 4 + 5 * lev
        f = 1 + 6 * lev
        cells = 1
        top = True
        for k in range(3):
            if k >= dim:
                gi[b + k] = 1
                gf[f + k] = 0.0
                gf[f + 3 + k] = 1.0
                continue
            n = max(1, min(int(math.floor(span[k] / edge)), per))
            gi[b + k] = n
            gf[f + k] = lo[k]
            gf[f + 3 + k] = span[k] / n if bc == PERIODIC else max(edge, span[k] / n)
            cells *= n
            top = top and n == 1
        gi[b + 3] = off
        gi[b + 4] = 0
        off += cells
        lev += 1
        if top or lev == MAX_LEVELS:
            break
        edge *= 2.0
        per = max(1, per // 2)
    gi[G_LEVELS] = lev
    return off


@njit(cache=True, inline="always")
def cell_gap(x, c, k, lev, whole, gi, gf, bc):
    """How far coordinate ``x`` lies outside the slab of cell ``c`` (unwrapped) along axis ``k``
    of level ``lev``, the slab widened by ``GAP_SLACK`` of its edge against round-off: a lower
    bound of ``|x − y|`` for every ``y`` filed in the cell (the image of ``y`` in ``c``,
    periodic). 0 along an axis scanned ``whole`` (every cell once, whatever the image) and
    beyond the edge cells of an open level, which hold the anchors clamped into them."""
    if whole:
        return 0.0
    f = 1 + 6 * lev
    e = gf[f + 3 + k]
    lo = gf[f + k] + c * e - GAP_SLACK * e
    hi = lo + (1.0 + 2.0 * GAP_SLACK) * e
    if bc != PERIODIC:
        if c <= 0:
            lo = -np.inf
        if c >= gi[4 + 5 * lev + k] - 1:
            hi = np.inf
    if x < lo:
        return lo - x
    if x > hi:
        return x - hi
    return 0.0
