"""Large arrays straight from the operating system: glibc's mmap threshold, fixed.

glibc serves each allocation above its mmap threshold (128 KiB at start) with a mapping of its
own, which goes back to the system when freed. But it raises the threshold to the size of any
such block freed, up to 32 MiB: once the generator's lattice and melt engine are freed, the
engine's arrays are carved from the heap, partly over pages the freed ones left resident and
partly on fresh ones, in proportions that depend on the order and sizes of every earlier
allocation. The peak RSS of a run then moved by ~3 MB at N = 10^5 (30 bytes a particle) with
changes that allocate nothing more (NumPy's traced peak the same to 0.01 MB). With the
threshold fixed, every array of 128 KiB or more is a mapping of its own, so the peak RSS is
the memory in use: 332–333 bytes a particle from N = 10^4 to 10^5 (η = 0.5) instead of
386–415 (``benchmarks/bench_edmd.py``'s measure).

A threshold set by the user (``MALLOC_MMAP_THRESHOLD_``) is left alone, and so is every
other C library (the call exists on glibc only).
"""
import ctypes
import os

M_MMAP_THRESHOLD = -3  # mallopt's parameter number (malloc.h)
THRESHOLD = 128 * 1024  # glibc's initial value


def fix_mmap_threshold():
    """Fix glibc's mmap threshold at :data:`THRESHOLD` (``mallopt``); True if it was set."""
    if "MALLOC_MMAP_THRESHOLD_" in os.environ:
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    return mallopt(M_MMAP_THRESHOLD, THRESHOLD) == 1
