"""Indexed binary min-heap of particles keyed by their next event time (one event per particle).

``heap[k]`` is the particle in slot ``k`` and ``hkey[k]`` its event time, stored beside it so that
sifting reads contiguous memory instead of chasing particles; ``hpos[i]`` is particle ``i``'s slot.
Ties go to the lower particle index, as in the reference engine's ``(t, i, code)`` order.
Updating one particle's key is O(log N); the top is ``heap[0]``.
"""
import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def less(ka, a, kb, b):
    """``(ka, a) < (kb, b)``: the earlier time first, ties to the lower particle index."""
    return ka < kb or (ka == kb and a < b)


@njit(cache=True, inline="always")
def sift_up(k, heap, hkey, hpos):
    """Move the entry at slot ``k`` towards the root until its parent is smaller."""
    i = heap[k]
    ki = hkey[k]
    while k > 0:
        parent = (k - 1) >> 1
        p = heap[parent]
        kp = hkey[parent]
        if not less(ki, i, kp, p):
            break
        heap[k] = p
        hkey[k] = kp
        hpos[np.uint32(p)] = k  # particles are never negative: no wraparound
        k = parent
    heap[k] = i
    hkey[k] = ki
    hpos[np.uint32(i)] = k


@njit(cache=True, inline="always")
def sift_down(k, heap, hkey, hpos, n):
    """Move the entry at slot ``k`` of the first ``n`` towards the leaves until both children
    are larger."""
    i = heap[k]
    ki = hkey[k]
    while True:
        c = 2 * k + 1
        if c >= n:
            break
        if c + 1 < n and less(hkey[c + 1], heap[c + 1], hkey[c], heap[c]):
            c += 1
        if not less(hkey[c], heap[c], ki, i):
            break
        child = heap[c]
        heap[k] = child
        hkey[k] = hkey[c]
        hpos[np.uint32(child)] = k
        k = c
    heap[k] = i
    hkey[k] = ki
    hpos[np.uint32(i)] = k


@njit(cache=True, inline="always")
def resift(k, heap, hkey, hpos, n):
    """Restore heap order among the first ``n`` slots after the entry at slot ``k`` changed."""
    p = (k - 1) >> 1
    if k > 0 and less(hkey[k], heap[k], hkey[p], heap[p]):
        sift_up(k, heap, hkey, hpos)
    else:
        sift_down(k, heap, hkey, hpos, n)


@njit(cache=True, inline="always")
def update(i, t, heap, hkey, hpos):
    """Give particle ``i`` the key ``t`` and restore heap order."""
    k = hpos[i]
    hkey[k] = t
    resift(k, heap, hkey, hpos, heap.shape[0])


@njit(cache=True)
def build(heap, hkey, hpos, key):
    """Heapify all particles with keys ``key`` (Floyd's O(N) construction)."""
    n = heap.shape[0]
    for i in range(n):
        heap[i] = i
        hkey[i] = key[i]
        hpos[i] = i
    for k in range(n // 2 - 1, -1, -1):
        sift_down(k, heap, hkey, hpos, n)
