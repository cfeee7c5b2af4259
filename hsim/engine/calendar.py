"""Calendar event queue of particles keyed by their next event time (one event per particle).

The scheme of Smallenburg (2022, arXiv:2201.01100), on arrays. Time is cut into buckets of width
``w`` from a ``base``; bucket number ``B(t) = ⌊(t − base)/w⌋`` is monotone in ``t`` (every
rounded step is), so bucket order never contradicts time order. Events with ``B(t) ≤ cur``, the
current bucket, sit in a small indexed binary heap (:mod:`hsim.engine.queue`), which orders them
exactly, ties to the lower index as in the reference engine. Events of the next ``nb − 1``
buckets sit unsorted in doubly linked lists, one per bucket (``B mod nb``); later ones in an
overflow list that is re-filed once per ``nb`` buckets. With ``w`` a few events' spacing, an
update is O(1): unlink, then push onto a list. numba types ``top`` and ``update`` once, and
LLVM inlines that copy into every loop variant (``forceinline``; see :mod:`hsim.engine.loop`).

Arrays (owned by :class:`hsim.engine.fast.FastEngine`)::

    heap, hkey (n)   the current bucket's heap: particle and key per slot, ``qi[HSIZE]`` in use
    hpos (n)         heap slot of each particle, or ``−1 − k`` when it is in list ``k``
    bnext, bprev (n) list links; ``bhead (nb + 1)`` the list heads, ``bhead[nb]`` the overflow
    qi  int64        [heap size, current bucket, nb, particles in lists, next overflow re-file,
                      buckets stepped and ``top`` calls since the last build]
    qf  float64      [base, 1/w]
"""
import numpy as np
from numba import njit

from . import links
from .queue import resift, sift_up

HSIZE, CUR, NB, LISTED, REFILE, STEPS, CALLS = range(7)
FILL = 8.0  # events per bucket near the front (bench_edmd, N = 1e4 and 1e5: 1-8 within 3 %)
SPAN = 4.0  # the lists cover at least SPAN mean event horizons; later events overflow
MIN_BUCKETS = 16
_FAR = 2 ** 62  # the bucket of an infinite (or absurdly late) time


@njit(cache=True, inline="always")
def bucket(t, qf):
    """``⌊(t − base)/w⌋``, clamped to ``[−1, 2^62]``; NaN goes to the heap (bucket −1)."""
    x = (t - qf[0]) * qf[1]
    if not x < 4.0e18:
        return _FAR if x == x else -1
    if x < 0.0:
        return -1
    return np.int64(x)


@njit(cache=True, inline="always")
def _heap_push(i, t, heap, hkey, hpos, qi):
    k = qi[HSIZE]
    qi[HSIZE] = k + 1
    heap[k] = i
    hkey[k] = t
    sift_up(k, heap, hkey, hpos)


@njit(cache=True, inline="always")
def _heap_remove(k, heap, hkey, hpos, qi):
    """Remove the entry at slot ``k``: the last entry takes its place and is sifted."""
    m = qi[HSIZE] - 1
    qi[HSIZE] = m
    if k == m:
        return
    last = heap[m]
    heap[k] = last
    hkey[k] = hkey[m]
    hpos[last] = k
    resift(k, heap, hkey, hpos, m)


@njit(cache=True, inline="always")
def insert(i, t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf):
    """File particle ``i`` (in no structure) under time ``t``."""
    b = bucket(t, qf)
    cur = qi[CUR]
    nb = qi[NB]
    if b <= cur:
        _heap_push(i, t, heap, hkey, hpos, qi)
    elif b - cur < nb:
        k = b & (nb - 1)  # b % nb, as nb is a power of two (a division costs tens of cycles)
        links.push(i, k, bhead, bnext, bprev)
        hpos[i] = -1 - k
        qi[LISTED] += 1
    else:
        links.push(i, nb, bhead, bnext, bprev)
        hpos[i] = -1 - nb


@njit(cache=True, inline="always")
def remove(i, heap, hkey, hpos, bnext, bprev, bhead, qi):
    """Take particle ``i`` out of whichever structure holds it."""
    k = hpos[i]
    if k >= 0:
        _heap_remove(k, heap, hkey, hpos, qi)
    else:
        k = -1 - k
        links.unlink(i, k, bhead, bnext, bprev)
        if k < qi[NB]:
            qi[LISTED] -= 1


@njit(cache=True, _nrt=False, forceinline=True)  # LLVM inlines it: see hsim.engine.loop
def update(i, t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf):
    """Give particle ``i`` the key ``t``: in place if it stays in the heap, else re-filed."""
    ui = np.uint32(i)  # unsigned: no negative-index wraparound on each access
    k = hpos[ui]
    if k >= 0 and bucket(t, qf) <= qi[CUR]:
        hkey[k] = t
        resift(k, heap, hkey, hpos, qi[HSIZE])
        return
    remove(ui, heap, hkey, hpos, bnext, bprev, bhead, qi)
    insert(ui, t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf)


@njit(cache=True, inline="always")
def _refile_overflow(ev_t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf):
    """Re-file every overflow entry: those now within ``nb`` buckets move to lists or the heap."""
    nb = qi[NB]
    j = bhead[nb]
    bhead[nb] = -1
    while j >= 0:
        nxt = bnext[j]
        insert(j, ev_t[j], heap, hkey, hpos, bnext, bprev, bhead, qi, qf)
        j = nxt
    qi[REFILE] = qi[CUR] + nb


@njit(cache=True, inline="always")
def _overflow_min_bucket(ev_t, bnext, bhead, qi, qf):
    best = _FAR
    j = bhead[qi[NB]]
    while j >= 0:
        best = min(best, bucket(ev_t[j], qf))
        j = bnext[j]
    return best


@njit(cache=True, _nrt=False, forceinline=True)  # likewise
def top(ev_t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf):
    """The particle with the earliest event ``(t, i)``, moving buckets into the heap as needed.

    Returns −1 only for an empty queue. With nothing listed, the calendar jumps straight to
    the overflow's earliest bucket instead of stepping through empty ones. When events have
    thinned out (more than ``2 nb`` buckets stepped, and four per event), the width is chosen
    afresh (:func:`build`), at a cost of O(n) per ``2 nb`` buckets stepped.
    """
    nb = qi[NB]
    qi[CALLS] += 1
    while qi[HSIZE] == 0:
        if qi[LISTED] == 0:
            if bhead[nb] < 0:
                return -1
            far = _overflow_min_bucket(ev_t, bnext, bhead, qi, qf)
            qi[CUR] = far if far < _FAR else _FAR
            _refile_overflow(ev_t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf)
            continue  # the overflow's earliest events are in the heap now (infinite ones too)
        qi[STEPS] += 1
        if qi[STEPS] > 2 * nb + 4 * qi[CALLS]:
            build(ev_t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf)
            continue
        qi[CUR] += 1
        if qi[CUR] >= qi[REFILE]:
            _refile_overflow(ev_t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf)
        k = qi[CUR] & (nb - 1)  # % nb
        j = bhead[k]
        bhead[k] = -1
        while j >= 0:
            uj = np.uint32(j)
            nxt = bnext[uj]
            qi[LISTED] -= 1
            _heap_push(uj, ev_t[uj], heap, hkey, hpos, qi)
            j = nxt
    return heap[0]


@njit(cache=True, _nrt=False)  # reference counts on the inlined inserts cost 3.7x (10^6)
def build(ev_t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf):
    """File every particle afresh; the bucket width is FILL events at the mean event rate.

    ``w = FILL · ⟨t_ev − t_first⟩ / m`` over the ``m`` finite events (particles with none,
    such as the body slots merged away, would otherwise narrow the buckets as if they were
    due); buckets start at the earliest, ``t_first``.
    """
    n = ev_t.shape[0]
    nb = bhead.shape[0] - 1
    if nb < 1 or nb & (nb - 1) != 0:
        raise ValueError("calendar.build: the list count len(bhead) - 1 must be a power of two")
    first = np.inf
    for i in range(n):
        first = min(first, ev_t[i])
    total = 0.0
    m = 0
    for i in range(n):
        t = ev_t[i]
        if t < np.inf:
            total += t - first
            m += 1
    w = FILL * max(total / max(m, 1), 0.0) / max(m, 1)
    qf[0] = first if first < np.inf else 0.0
    qf[1] = 1.0 / w if w > 0.0 else 0.0  # w = 0: everything in one bucket (the heap)
    bhead[:] = -1
    qi[HSIZE] = 0
    qi[CUR] = 0
    qi[NB] = nb
    qi[LISTED] = 0
    qi[REFILE] = nb
    qi[STEPS] = 0
    qi[CALLS] = 0
    for i in range(n):
        insert(i, ev_t[i], heap, hkey, hpos, bnext, bprev, bhead, qi, qf)


def n_buckets(n):
    """List count: the power of two at or above ``SPAN·n/FILL``, so that the lists span
    ``SPAN``–``2 SPAN`` mean event horizons at ``FILL`` events per bucket (a power of two makes
    a bucket's list a mask of its number, not a division)."""
    return max(MIN_BUCKETS, 1 << (int(np.ceil(SPAN * n / FILL)) - 1).bit_length())
