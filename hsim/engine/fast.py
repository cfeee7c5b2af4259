"""The fast engine: the Python front of the compiled event loop (:mod:`hsim.engine.loop`).

It owns the event, queue and neighbour-search arrays, sizes the cell grid, grows the neighbour
lists when the loop asks for room, and re-predicts everything at a sync. The physics arrays live
in the shared :class:`~hsim.engine.system.System`, whose rows it keeps in spatial order
(:mod:`hsim.engine.order`): sorted when it starts, and again at a sync once
:data:`~hsim.engine.order.RESORT` collisions per particle have passed since the last sort.

The order changes no event: the neighbour lists are sets, the pair time, the built-in
resolvers and the collision virial are symmetric in their two particles bit for bit, and the
queue orders by time; only events at exactly the same time (as in symmetric, hand-built
states) go to the lower row. Below :data:`~hsim.engine.order.SORT_MIN` particles, where order
costs nothing, rows stay as given, so small systems resolve such ties by id, as the reference
engine does.
"""
import numpy as np

from ..boundary import OPEN, PERIODIC, SH_YREACH, SHEAR, WALLS, sheet_max_overlap
from ..resolvers import USER
from . import calendar, cells, order
from .base import Engine
from .events import COLLISIONS, EVENTS, GROW, GROW_CELLS, NO_END, REACHED, REFRESHES, STALE
from .system import aligned_zeros
from ..diagnostics import max_overlap_pairs
from .loop import make_loop, predictor

MAX_CELLS_PER_PARTICLE = 4
ROW_SLOTS = 16  # most cell-row slots per particle before the grid is made coarser
REGRID_MARGIN = 0.5  # an open grid made afresh mid-run reaches this far past the anchors
# From this many particles the loop prefetches two events ahead (hsim.engine.prefetch): their
# records (~340 bytes each) no longer fit in the caches. Below, it only costs instructions
# (0.96x at N = 10^4, eta = 0.2).
DEEP_PREFETCH = 1 << 16
ROWS = ("sort", "kept", "fixed")  # sorted now and at syncs; as given now; as given for good
EVENT_RECORD = np.dtype([("t", "f8"), ("code", "i4"), ("pver", "i4"), ("ver", "i4"),
                         ("hpos", "i4"), ("spare", "i4", 2)])  # 32 bytes: two per cache line


class FastEngine(Engine):
    """Event-driven dynamics of a :class:`~hsim.engine.system.System` in one compiled loop."""

    def __init__(self, system, resolver, log_capacity=0, collapse=None, rows="sort"):
        s = self.s = system
        if rows not in ROWS:
            raise ValueError(f"rows: got {rows!r}; expected one of {', '.join(ROWS)}")
        self.sorts = rows != "fixed"
        self.log_i = np.zeros(log_capacity, np.int64)  # rows as logged, ids once named
        self.log_j = np.zeros(log_capacity, np.int64)
        self.log_t = np.zeros(log_capacity, np.float64)
        self._log_named = 0  # log entries already given by particle id
        self.sorted_at = int(s.counters[COLLISIONS])
        if rows == "sort":
            self._sort()  # before the engine's own arrays exist: they do not move
        self.resolver = resolver
        self.collapse = collapse
        user = resolver.kernel if resolver.kernel_id == USER else None
        mode = collapse.mode if collapse is not None else 0
        self._run = make_loop(s.dim, s.bc, resolver.kernel_id, user, mode)
        self._predict_all = predictor(s.dim, s.bc)
        self._build_all = cells.list_builder(s.dim, s.bc)
        if collapse is None:
            self._cparams, self._tc_params, self._creport = np.zeros(7), resolver.params, np.zeros(8)
        else:
            self._cparams, self._tc_params = collapse.params, collapse.elastic_params
            self._creport = collapse.raw
        n = s.n
        # One 32-byte record per particle for its event and queue bookkeeping: an event reads
        # and writes most of these fields together, so at large N they cost one cache miss.
        ev = aligned_zeros(n, 4).view(EVENT_RECORD).reshape(n)
        ev["t"] = np.inf
        self.ev_t, self.ev_code, self.ev_pver = ev["t"], ev["code"], ev["pver"]
        self.ver = ev["ver"]  # versions wrap harmlessly: only equality matters
        self.hpos = ev["hpos"]
        # The bucket lists' links are arrays of their own: emptying a bucket into the heap walks
        # its list, one dependent load per event, and 4 bytes per particle keep that walk in
        # cache where the records (8x the size) did not
        self.bnext = np.zeros(n, np.int32)
        self.bprev = np.zeros(n, np.int32)
        self.heap = np.zeros(n, np.int32)
        self.hkey = np.zeros(n)
        self.bhead = np.zeros(calendar.n_buckets(n) + 1, np.int32)
        self.qi = np.zeros(7, np.int64)
        self.qf = np.zeros(2)
        self.nn = np.zeros(n, np.int32)
        self.cellof = np.zeros(n, np.int32)
        self.stamp = np.zeros(n, np.int64)
        self.tag = np.zeros(1, np.int64)
        self.cap = 16
        self.work = np.zeros((2, s.dim))
        self.deep = n >= DEEP_PREFETCH
        self._candidates(256)  # grown by rebuild if a cell's surroundings hold more
        self.rebuild()
        self.run(0.0, 0)  # compile (or load from the on-disk cache) before the clock starts
        cells.spread_rows(self._nl_flat, 0, self.cap, self.cap, self.nn)  # and _grow's kernel
        cells.bin_all(s.anchor, s.dim, s.bc, self.gi, self.gf, self.ccount, self.crow,
                      self.cellof)  # and _grow_cells' (binning afresh changes nothing)

    # -- set-up ------------------------------------------------------------------------------
    def _grid(self, limit=None, margin=0.0):
        """Cell grid over the anchors: edges ≥ the largest neighbour distance, at most ``limit``
        cells (default: 4 per particle); an open grid reaches ``margin`` of its extent past the
        anchors on every side. Its rows start empty."""
        s = self.s
        reach = float(s.reach.max()) if s.n else 1.0
        cmin = 2.0 * reach
        gi = np.ones(3, np.int64)
        gf = np.zeros(7)
        gf[3:6] = 1.0
        gf[6] = reach
        if s.bc == SHEAR:  # centred in x and y; one layer in z (a thin sheet)
            lo = np.zeros(s.dim)
            ext = np.ones(s.dim)
            lo[:2] = -0.5 * s.L[:2]
            ext[:2] = s.L[:2]
        elif s.bc in (PERIODIC, WALLS):
            lo = np.zeros(s.dim)
            ext = s.L.copy()
        else:
            lo = s.anchor.min(axis=0)
            ext = np.maximum(s.anchor.max(axis=0) - lo, cmin)
            lo = lo - margin * ext
            ext = ext * (1.0 + 2.0 * margin)
        if s.bc == SHEAR:  # the sheet reaches g times as far in y (cells.sheet_collect)
            cmin = np.full(s.dim, cmin)
            cmin[1] *= s.L[SH_YREACH]
        nc = np.maximum(np.floor(ext / cmin), 1).astype(np.int64)
        if s.bc == SHEAR and s.dim > 2:
            nc[2] = 1
        if limit is None:
            limit = MAX_CELLS_PER_PARTICLE * max(s.n, 1)
        while np.prod(nc) > limit and np.any(nc > 1):
            nc = np.maximum(nc // 2, 1)
        gi[:s.dim] = nc
        gf[:s.dim] = lo
        gf[3:3 + s.dim] = ext / nc
        self.gi, self.gf, self._margin = gi, gf, margin
        self._rows(int(np.prod(nc)), cells.BLOCK)

    def _rows(self, ncell, width):
        """Empty cell rows: ``ncell`` of ``width`` slots (a multiple of ``cells.BLOCK``), and the
        scan's buffer, which holds at least two rows."""
        self.ccount = np.zeros(ncell, np.int32)
        self.crow = None  # free the old rows first
        self.crow = np.zeros((ncell, width), np.int32)
        self.cbuf = np.zeros((2, max(256, 2 * width)), np.int32)
        self.abuf = np.zeros((self.s.dim + 1, self.cbuf.shape[1]))  # their anchors and reaches

    def _fit_rows(self, most, least=cells.BLOCK):
        """Rows of at least ``least`` slots and room for ``most`` particles a cell (the count of
        the last ``cells.bin_all``; any count is safe when ``least`` differs from the rows'
        width, as they are then laid and binned afresh), binned afresh until every cell fits.

        In an open grid, rows that would hold more than ``ROW_SLOTS`` slots a particle take a
        coarser grid instead: clumps far apart leave most of its cells empty and crowd a few.
        (In a box, a row's count is bounded by how many spheres pack into a cell, and the
        neighbour lists of so dense a crowd take more room than the rows.)"""
        s = self.s
        while True:
            width = max(least, _blocks(most))
            ncell = self.ccount.shape[0]
            if s.bc == OPEN and ncell > 1 and ncell * width > ROW_SLOTS * s.n + 4096:
                self._grid(limit=max(ncell // 2, 1), margin=self._margin)
            elif width != self.crow.shape[1]:
                self._rows(ncell, width)
            else:
                return
            most = cells.bin_all(s.anchor, s.dim, s.bc, self.gi, self.gf, self.ccount, self.crow,
                                 self.cellof)

    def _grow_cells(self):
        """Room for a particle that moves into a full cell (status ``GROW_CELLS``).

        An open grid with anchors past its edge (which crowd its edge cells) is laid afresh over
        them, with a margin so that a spreading cloud needs few of these; otherwise the rows
        are widened by half. Cells are only an index of the anchors: no neighbour list and no
        event changes.
        """
        s = self.s
        d = s.dim
        hi = self.gf[:d] + self.gi[:d] * self.gf[3:3 + d]
        if s.bc == OPEN and np.any((s.anchor < self.gf[:d]) | (s.anchor >= hi)):
            self._grid(margin=REGRID_MARGIN)
            self._fit_rows(cells.bin_all(s.anchor, d, s.bc, self.gi, self.gf, self.ccount,
                                         self.crow, self.cellof))
        else:  # rows of a new width: _fit_rows lays them and bins afresh
            self._fit_rows(0, least=_blocks(1.5 * self.crow.shape[1]))

    def rebuild(self):
        """Grid, neighbour lists, predictions and heap from scratch (at start and every sync)."""
        s = self.s
        self._grid()
        start = np.zeros(self.ccount.shape[0] + 1, np.int32)  # the counting sort of build_all
        order = np.zeros(s.n, np.int32)
        while True:
            self.nl = None  # free the old lists first: two at once would set the peak memory
            self._nl_flat = None
            self._nl_flat = np.zeros(s.n * self.cap, np.int32)
            self.nl = self._nl_flat.reshape(s.n, self.cap)
            need, room, most = self._build_all(
                s.anchor, s.reach, s.L, self.gi, self.gf, self.ccount, self.crow, self.cellof,
                self.nl, self.nn, start, order, self._cand, self._cidx, self._ok,
                np.zeros(self.cap + 1, np.int32))
            if s.bc == SHEAR and most > self.crow.shape[1]:
                # the sheet's lists are read from the cell rows, which must hold every anchor
                # first (a row's count goes on past its room: reading it would run off the row)
                self._fit_rows(most)
            elif room > self._cidx.shape[0]:
                self._candidates(room)
            elif need <= self.cap:
                break
            self.cap = max(self.cap, need + 4)
        self._fit_rows(most)
        self.scratch = np.zeros(self.cap + 1, np.int32)  # + collect's spare slot
        self._predict_all(s.pos, s.vel, s.tloc, s.rad, s.L, s.anchor, s.skin, self.ev_t,
                          self.ev_code, self.ev_pver, self.ver, self.nl, self.nn, s.slide)
        self._file_events()

    def _candidates(self, room):
        """Buffers for ``room`` gathered candidates of :func:`~hsim.engine.cells.list_builder`."""
        self._cand = np.zeros((self.s.dim + 1, room))
        self._cidx = np.zeros(room, np.int32)
        self._ok = np.zeros(room, np.uint8)

    def repredict(self):
        """Predictions and heap afresh, on the current cells and neighbour lists (after a kick)."""
        s = self.s
        self._predict_all(s.pos, s.vel, s.tloc, s.rad, s.L, s.anchor, s.skin, self.ev_t,
                          self.ev_code, self.ev_pver, self.ver, self.nl, self.nn, s.slide)
        self._file_events()

    def _file_events(self):
        calendar.build(self.ev_t, self.heap, self.hkey, self.hpos, self.bnext, self.bprev,
                       self.bhead, self.qi, self.qf)

    def _grow(self):
        """Widen every neighbour-list row in place, at the peak memory of the wider lists alone.

        ``ndarray.resize`` reallocates the flat buffer (glibc's ``realloc`` of a large block
        remaps its pages instead of copying them), then the rows are moved apart in place. A
        grown copy beside the old lists would hold both at once and set the run's peak RSS.
        """
        n, old = self.s.n, self.cap
        self.cap = int(old * 1.5) + 4
        flat = self._nl_flat
        self.nl = None  # the only other reference: resize must not leave a view dangling
        flat.resize(n * self.cap, refcheck=False)
        cells.spread_rows(flat, n, old, self.cap, self.nn)
        self.nl = flat.reshape(n, self.cap)
        self.scratch = np.zeros(self.cap + 1, np.int32)  # + collect's spare slot

    # -- spatial order ---------------------------------------------------------------------
    def _sort(self):
        """Put the rows in Morton order (:func:`~hsim.engine.order.system_order`) if there are
        :data:`~hsim.engine.order.SORT_MIN` of them; True if any moved, and then the caller
        rebuilds the engine's arrays."""
        s = self.s
        self.sorted_at = int(s.counters[COLLISIONS])
        if s.n < order.SORT_MIN:
            return False
        rows = order.system_order(s)
        if not np.any(rows != np.arange(s.n)):
            return False
        self._name_log()
        s.permute(rows)
        return True

    def _resort_due(self):
        return self.sorts and self.s.n >= order.SORT_MIN and 2 * (
            int(self.s.counters[COLLISIONS]) - self.sorted_at) >= order.RESORT * self.s.n

    def pin_order(self):
        """Rows by id from now on, never sorted again (for a trajectory file of an hsim that kept
        no engine order in its checkpoints). Call it at a sync."""
        self.sorts = False
        if not self.s.identity_order:
            self._name_log()
            self.s.permute(np.argsort(self.s.ids, kind="stable"))
            self.rebuild()

    def sync(self, t_abs, rebuild=True):
        """The full sync (:meth:`Engine.sync`), sorting the rows first when a sort is due."""
        super().sync(t_abs, rebuild=False)
        if rebuild:
            if self._resort_due():
                self._sort()
            self.rebuild()

    def sync_light(self, t_abs):
        """The light sync (:meth:`Engine.sync_light`); when a sort is due, the rows are sorted and
        the lists rebuilt from the kept anchors (the same sets, so the same events)."""
        self.rebase(t_abs)
        if self._resort_due() and self._sort():
            self.rebuild()
        else:
            self.repredict()

    # -- dynamics --------------------------------------------------------------------------
    def run(self, t_end, budget, events_end=NO_END):
        """Process events with ``t < t_end``, at most ``budget`` of any kind, until the count of
        collisions and wall events reaches ``events_end``; returns a status."""
        s = self.s
        if s.n == 0:
            return REACHED
        popped = _popped(s.counters)
        while True:
            # the budget counts the events popped across retries after a GROW, so that how
            # often the lists grow never changes where a run stops
            left = int(budget) - (_popped(s.counters) - popped)
            status = self._run(
                s.rec, s.mass, s.spin, self.resolver.params, s.L,
                s.e_wall, s.anchor, s.skin, s.reach, s.lead,
                self.ev_t, self.ev_code, self.ev_pver, self.ver, s.ncoll,
                self.heap, self.hkey, self.hpos, self.bnext, self.bprev, self.bhead, self.qi,
                self.qf,
                self.nl, self.nn, self.scratch, self.stamp, self.tag, self.gi, self.gf,
                self.ccount, self.crow, self.cellof, self.cbuf, self.abuf,
                s.cstate, s.cint, self._cparams, self._tc_params, self._creport,
                s.counters, s.accum, self.log_i, self.log_j, self.log_t, self.work, self.origin,
                float(t_end), left, int(events_end), self.deep, s.slide)
            if status == GROW:
                self._grow()
            elif status == GROW_CELLS:
                self._grow_cells()
            else:
                return status

    def inherit_log(self, old):
        """Continue the collision log of ``old``, the engine this one replaces (after a merge)."""
        old._name_log()
        self.log_i[:], self.log_j[:], self.log_t[:] = old.log_i, old.log_j, old.log_t
        self._log_named = old._log_named

    def _name_log(self):
        """Give the entries the loop logged (rows) by particle id, lower id first; called before
        rows move (a sort, a merge) and when the log is read."""
        m = min(int(self.s.counters[COLLISIONS]), self.log_i.shape[0])
        k = self._log_named
        if m > k:
            a, b = self.s.ids[self.log_i[k:m]], self.s.ids[self.log_j[k:m]]
            self.log_i[k:m], self.log_j[k:m] = np.minimum(a, b), np.maximum(a, b)
        self._log_named = m

    def pending_merge(self):
        """``(i, j, t)`` of the merging contact a ``MERGED`` status left first in the heap."""
        i = int(self.heap[0])
        j = int(self.ev_code[i])
        return min(i, j), max(i, j), float(self.hkey[0])

    @property
    def log(self):
        """The first ``log_capacity`` collisions as ``(i, j, t)``: particle ids ``i < j`` and
        absolute times."""
        self._name_log()
        m = self._log_named
        return list(zip(self.log_i[:m].tolist(), self.log_j[:m].tolist(), self.log_t[:m].tolist()))

    def max_overlap(self, p):
        """Largest overlap at positions ``p``; listed pairs suffice, as unlisted ones cannot touch."""
        s = self.s
        if s.bc == SHEAR:
            return sheet_max_overlap(p, s.rad, s.L, self.overlap_time, self.nl, self.nn)
        return max_overlap_pairs(p, s.rad, s.L, s.dim, s.bc, self.nl, self.nn)


def _popped(counters):
    """Events the loop has taken off the queue: collisions and wall events, refreshes and
    stale events (its ``done``)."""
    return int(counters[EVENTS] + counters[REFRESHES] + counters[STALE])


def _blocks(slots):
    """``slots`` rounded up to whole blocks of ``cells.BLOCK`` (at least one)."""
    return max(1, int(np.ceil(slots / cells.BLOCK))) * cells.BLOCK
