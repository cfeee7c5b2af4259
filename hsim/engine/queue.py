"""Indexed binary min-heap of particles keyed by their next event time (one event per particle).

``heap[k]`` is a particle, ``hpos[i]`` where particle ``i`` sits, ``key[i]`` its event time. Ties
go to the lower particle index, as in the reference engine's ``(t, i, code)`` order. Updating one
particle's key is O(log N); the top is ``heap[0]``.
"""
from numba import njit


@njit(cache=True, inline="always")
def _less(a, b, key):
    ka = key[a]
    kb = key[b]
    return ka < kb or (ka == kb and a < b)


@njit(cache=True)
def sift_up(k, heap, hpos, key):
    """Move the entry at slot ``k`` towards the root until its parent is smaller."""
    i = heap[k]
    while k > 0:
        parent = (k - 1) >> 1
        p = heap[parent]
        if not _less(i, p, key):
            break
        heap[k] = p
        hpos[p] = k
        k = parent
    heap[k] = i
    hpos[i] = k


@njit(cache=True)
def sift_down(k, heap, hpos, key):
    """Move the entry at slot ``k`` towards the leaves until both children are larger."""
    n = heap.shape[0]
    i = heap[k]
    while True:
        c = 2 * k + 1
        if c >= n:
            break
        if c + 1 < n and _less(heap[c + 1], heap[c], key):
            c += 1
        child = heap[c]
        if not _less(child, i, key):
            break
        heap[k] = child
        hpos[child] = k
        k = c
    heap[k] = i
    hpos[i] = k


@njit(cache=True)
def update(i, heap, hpos, key):
    """Restore heap order after ``key[i]`` changed."""
    k = hpos[i]
    if k > 0 and _less(i, heap[(k - 1) >> 1], key):
        sift_up(k, heap, hpos, key)
    else:
        sift_down(k, heap, hpos, key)


@njit(cache=True)
def build(heap, hpos, key):
    """Heapify all particles (Floyd's O(N) construction)."""
    n = heap.shape[0]
    for i in range(n):
        heap[i] = i
        hpos[i] = i
    for k in range(n // 2 - 1, -1, -1):
        sift_down(k, heap, hpos, key)
