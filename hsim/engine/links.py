"""Intrusive doubly linked lists over particle indices: many lists, each particle in at most one.

``head[k]`` is the first particle of list ``k`` (−1 if empty); ``nxt``/``prv`` link particles
(−1 at the ends). Used for the cells of the neighbour grid and the buckets of the calendar queue.
"""
from numba import njit


@njit(cache=True, inline="always")
def push(i, k, head, nxt, prv):
    """Put particle ``i`` at the front of list ``k``."""
    h = head[k]
    nxt[i] = h
    prv[i] = -1
    if h >= 0:
        prv[h] = i
    head[k] = i


@njit(cache=True, inline="always")
def unlink(i, k, head, nxt, prv):
    """Take particle ``i`` out of list ``k``, which holds it."""
    a = prv[i]
    b = nxt[i]
    if a >= 0:
        nxt[a] = b
    else:
        head[k] = b
    if b >= 0:
        prv[b] = a
