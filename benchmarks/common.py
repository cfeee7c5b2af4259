"""What the benchmarks share: process settings, the benchmark gas and an overlap count.

A benchmark script runs from this folder (``python benchmarks/<name>.py``), so Python finds
this module beside it. Nothing here is part of hsim.
"""
import math

import numba
import numpy as np


def fix_mmap_threshold():
    """Fix glibc's mmap threshold (:func:`hsim._malloc.fix_mmap_threshold`, as the ``hsim``
    command does), so that the peak RSS is the memory in use; True if it was set. Imported here,
    from the hsim the benchmark runs (a checkout compared with ``--against`` brings its own)."""
    from hsim._malloc import fix_mmap_threshold as fix
    return fix()


def gas(n, phi, dim=3, seed=1):
    """The benchmark scene: ``n`` elastic spheres (disks) of radius 1/2 and mass 1 at packing
    fraction ``phi`` and temperature 1 in a periodic box, run without an end time."""
    return {
        "dimension": dim, "box": {"kind": "periodic"},
        "particles": {"generate": {"n": int(n), "packing_fraction": phi, "temperature": 1.0,
                                   "seed": seed}, "radius": 0.5, "mass": 1.0},
        "collisions": {"model": "elastic"}, "run": {"until": 1e9}}


def count_overlaps(position, radius, box=None, tol=1e-9):
    """``(pairs, depth)``: the pairs closer than ``(1 − tol)(R_i + R_j)`` and the largest
    ``1 − r/(R_i + R_j)`` among them (0 if none), in O(N) on a cell grid.

    ``box``: the side lengths of a periodic box (minimum image), or None for no images.
    """
    pos = np.ascontiguousarray(position, dtype=np.float64)
    rad = np.ascontiguousarray(radius, dtype=np.float64)
    if len(pos) < 2:
        return 0, 0.0
    periodic = box is not None
    size = np.ascontiguousarray(box if periodic else np.zeros(pos.shape[1]), dtype=np.float64)
    if periodic:
        pos = pos - size * np.floor(pos / size)
    n, depth = _count_overlaps(pos, rad, size, periodic, tol)
    return int(n), float(depth)


@numba.njit(cache=True)
def _count_overlaps(pos, rad, box, periodic, tol):
    """Cells ``2 max(R)`` wide (at least), so an overlapping pair sits in the same or adjacent
    cells; particles are sorted by linear cell key and each looks up its 3^d neighbour cells by
    binary search. In a periodic box with fewer than 3 cells along an axis every pair is
    compared. Open boxes clamp coordinates beyond 2^20 cells per axis (monotone: no pair lost)."""
    n, d = pos.shape
    w = 2.0 * rad.max()
    lo = np.zeros(d)
    m = np.ones(3, np.int64)
    brute = False
    for k in range(d):
        if periodic:
            m[k] = np.int64(box[k] / w)
            brute = brute or m[k] < 3
        else:
            lo[k] = pos[:, k].min()
            m[k] = min(np.int64((pos[:, k].max() - lo[k]) / w) + 1, np.int64(1) << 20)
    count = 0
    depth = 0.0
    if brute:
        for i in range(n):
            for j in range(i + 1, n):
                count, depth = _pair(pos, rad, box, periodic, tol, i, j, count, depth)
        return count, depth
    c = np.zeros((n, 3), np.int64)
    keys = np.empty(n, np.int64)
    for i in range(n):
        for k in range(d):
            width = box[k] / m[k] if periodic else w
            c[i, k] = min(np.int64((pos[i, k] - lo[k]) / width), m[k] - 1)
        keys[i] = (c[i, 0] * m[1] + c[i, 1]) * m[2] + c[i, 2]
    order = np.argsort(keys)
    sk = keys[order]
    span = np.zeros(3, np.int64)
    for k in range(d):
        span[k] = 1
    for a in range(n):
        i = order[a]
        for dx in range(-span[0], span[0] + 1):
            cx = _wrap(c[i, 0] + dx, m[0], periodic)
            if cx < 0:
                continue
            for dy in range(-span[1], span[1] + 1):
                cy = _wrap(c[i, 1] + dy, m[1], periodic)
                if cy < 0:
                    continue
                for dz in range(-span[2], span[2] + 1):
                    cz = _wrap(c[i, 2] + dz, m[2], periodic)
                    if cz < 0:
                        continue
                    key = (cx * m[1] + cy) * m[2] + cz
                    b = np.searchsorted(sk, key)
                    while b < n and sk[b] == key:
                        j = order[b]
                        b += 1
                        if j > i:
                            count, depth = _pair(pos, rad, box, periodic, tol, i, j, count,
                                                 depth)
    return count, depth


@numba.njit(cache=True)
def _pair(pos, rad, box, periodic, tol, i, j, count, depth):
    """Add pair ``(i, j)`` to the count if it overlaps."""
    s = rad[i] + rad[j]
    d2 = 0.0
    for k in range(pos.shape[1]):
        x = pos[i, k] - pos[j, k]
        if periodic:
            x -= box[k] * np.rint(x / box[k])
        d2 += x * x
    if d2 < ((1.0 - tol) * s) ** 2:
        count += 1
        depth = max(depth, 1.0 - math.sqrt(d2) / s)
    return count, depth


@numba.njit(cache=True)
def _wrap(cell, m, periodic):
    """The cell index along one axis: wrapped in a periodic box, −1 outside an open one."""
    if periodic:
        return cell % m
    return cell if 0 <= cell < m else -1
