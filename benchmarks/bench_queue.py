"""The event queues: the indexed binary heap against the calendar queue, in one process.

An engine-internal micro-benchmark of ``hsim.engine.queue`` and ``hsim.engine.calendar``
(compiled kernels called directly), so it runs only against a matching hsim.

The classic "hold" model of an event-driven run with one event per particle: each step takes
the earliest event and gives that particle a new time (an exponential delay, mean 1), and does
the same for one other particle, as a collision re-predicts both partners. Both queues replay
the same random stream and must hand out the same ``(i, t)`` sequence; the script checks that,
then prints nanoseconds per step and the ratio, measured in the same process.

    python benchmarks/bench_queue.py [--steps-per-particle 20] [--n 10000 100000 1000000]
"""
import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # idle BLAS threads spin and bill CPU time
import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

from hsim.engine import calendar, queue  # noqa: E402


# No reference counting, as in the event loop: with it, numba counts references to every array
# the inlined queue code touches, which costs more than the queue itself
@njit(cache=True, _nrt=False)
def hold_heap(ev_t, heap, hkey, hpos, delays, partners, out):
    for s in range(delays.shape[0]):
        i = heap[0]
        t = hkey[0]
        out[s] = i
        ev_t[i] = t + delays[s, 0]
        queue.update(i, ev_t[i], heap, hkey, hpos)
        j = partners[s]
        if j != i:
            ev_t[j] = t + delays[s, 1]
            queue.update(j, ev_t[j], heap, hkey, hpos)


@njit(cache=True, _nrt=False)
def hold_calendar(ev_t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf, delays, partners, out):
    for s in range(delays.shape[0]):
        i = calendar.top(ev_t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf)
        t = hkey[0]
        out[s] = i
        ev_t[i] = t + delays[s, 0]
        calendar.update(i, ev_t[i], heap, hkey, hpos, bnext, bprev, bhead, qi, qf)
        j = partners[s]
        if j != i:
            ev_t[j] = t + delays[s, 1]
            calendar.update(j, ev_t[j], heap, hkey, hpos, bnext, bprev, bhead, qi, qf)


def run(n, steps, seed=1):
    """``(ns per step heap, ns per step calendar)`` for ``n`` particles."""
    rng = np.random.default_rng(seed)
    start = rng.exponential(1.0, n)
    delays = rng.exponential(1.0, (steps, 2))
    partners = rng.integers(0, n, steps)
    result, orders = [], []
    for kind in ("heap", "calendar"):
        ev_t = start.copy()
        heap, hkey, hpos = np.zeros(n, np.int32), np.zeros(n), np.zeros(n, np.int32)
        out = np.zeros(steps, np.int64)
        if kind == "heap":
            queue.build(heap, hkey, hpos, ev_t)
            args = (ev_t, heap, hkey, hpos)
            f = hold_heap
        else:
            bnext, bprev = np.zeros(n, np.int32), np.zeros(n, np.int32)
            bhead = np.zeros(calendar.n_buckets(n) + 1, np.int32)
            qi, qf = np.zeros(7, np.int64), np.zeros(2)
            calendar.build(ev_t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf)
            args = (ev_t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf)
            f = hold_calendar
        f(*(a.copy() for a in args), delays[:10], partners[:10], out[:10])  # compile
        t0 = time.process_time()
        f(*args, delays, partners, out)
        result.append((time.process_time() - t0) / steps * 1e9)
        orders.append(out)
    if not np.array_equal(orders[0], orders[1]):
        raise SystemExit(f"n={n}: the heap and the calendar disagree on the event order")
    return result


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--steps-per-particle", type=int, default=20)
    args = ap.parse_args()
    print(f"{'N':>8} {'heap ns/step':>13} {'calendar ns/step':>17} {'heap/calendar':>14}")
    for n in args.n:
        h, c = run(n, args.steps_per_particle * n)
        print(f"{n:>8} {h:>13.0f} {c:>17.0f} {h / c:>14.2f}")


if __name__ == "__main__":
    main()
