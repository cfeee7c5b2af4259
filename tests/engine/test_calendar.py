"""The calendar event queue (hsim.engine.calendar) against a brute-force minimum.

Whatever the bucket width, the queue must hand out events in exact ``(t, i)`` order, ties to
the lower index, as the reference engine's sorted queue does (docs/theory.md §1 on event order).
"""
import numpy as np
import pytest
from numba import njit

from hsim.engine import calendar


@njit(cache=True)
def _pop_update(ev_t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf, new_t, partner, pt):
    """One engine-like step: take the top, give it (and maybe a partner) a new time."""
    i = calendar.top(ev_t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf)
    t = hkey[0]
    ev_t[i] = new_t
    calendar.update(i, new_t, heap, hkey, hpos, bnext, bprev, bhead, qi, qf)
    if partner >= 0 and partner != i:
        ev_t[partner] = pt
        calendar.update(partner, pt, heap, hkey, hpos, bnext, bprev, bhead, qi, qf)
    return i, t


def make(ev_t):
    n = ev_t.shape[0]
    q = dict(heap=np.zeros(n, np.int32), hkey=np.zeros(n), hpos=np.zeros(n, np.int32),
             bnext=np.zeros(n, np.int32), bprev=np.zeros(n, np.int32),
             bhead=np.zeros(calendar.n_buckets(n) + 1, np.int32), qi=np.zeros(7, np.int64),
             qf=np.zeros(2))
    calendar.build(ev_t, *q.values())
    return q


def brute_top(ev_t):
    """``(t, i)``-minimum, ties to the lower index (NaN-free keys)."""
    order = np.lexsort((np.arange(ev_t.shape[0]), ev_t))
    return int(order[0]), float(ev_t[order[0]])


CASES = {"spread": 1, "ties": 2, "far": 3, "bursts": 4, "slowing": 5}


@pytest.mark.parametrize("case", CASES)
def test_calendar_pops_in_exact_time_then_index_order(case):
    rng = np.random.default_rng(CASES[case])
    n = 300
    ev_t = rng.exponential(1.0, n)
    if case == "ties":
        ev_t = np.round(ev_t * 4) / 4  # many equal keys
    q = make(ev_t)
    inverse_width = q["qf"][1]
    now = 0.0
    for step in range(20000):
        want_i, want_t = brute_top(ev_t)
        dt = rng.exponential(1.0)
        if case == "ties":
            dt = np.round(dt * 4) / 4
        elif case == "far" and rng.random() < 0.1:
            dt = [1e3, 1e9, np.inf][rng.integers(3)]  # overflow and infinite times
        elif case == "bursts" and rng.random() < 0.5:
            dt = rng.random() * 1e-9  # many events inside one bucket
        elif case == "slowing":
            dt *= 1.002 ** step  # events thin out 10^17-fold: the width must be renewed
        partner = int(rng.integers(n)) if rng.random() < 0.7 else -1
        pt = max(ev_t[partner], want_t) * (1 - 1e-3 * rng.random()) if partner >= 0 else 0.0
        if rng.random() < 0.5:  # later: out of the heap's interior, if it was there
            pt = want_t + (np.round(rng.exponential(4.0)) / 4 if case == "ties" else dt)
        pt = max(pt, want_t)  # never into the past
        i, t = _pop_update(ev_t, *q.values(), want_t + dt, partner, pt)
        assert (i, t) == (want_i, want_t), step
        assert t >= now
        now = t
        if not np.isfinite(ev_t).any():
            break
    # every particle is filed exactly once: heap entries plus list entries
    listed = sum(1 for i in range(n) if q["hpos"][i] < 0)
    assert q["qi"][calendar.HSIZE] + listed == n
    if case == "slowing":  # the width was renewed to the spacing of the late events
        assert q["qf"][1] < inverse_width * 1e-10


def test_calendar_with_only_infinite_times_reports_infinity():
    ev_t = np.full(5, np.inf)
    q = make(ev_t)
    i = calendar.top(ev_t, *q.values())
    assert i == 0 and q["hkey"][0] == np.inf


def test_calendar_jumps_over_empty_buckets_to_a_distant_event():
    ev_t = np.array([0.0, 1.0, 2.0, 1e12])
    q = make(ev_t)
    order = []
    for _ in range(4):
        i, t = _pop_update(ev_t, *q.values(), np.inf, -1, 0.0)
        order.append((i, t))
    assert order == [(0, 0.0), (1, 1.0), (2, 2.0), (3, 1e12)]


def test_zero_width_buckets_degenerate_to_one_heap():
    ev_t = np.zeros(4)
    q = make(ev_t)  # all events now: the mean horizon and so the width are zero
    assert q["qf"][1] == 0.0
    got = [_pop_update(ev_t, *q.values(), np.inf, -1, 0.0) for _ in range(4)]
    assert got == [(0, 0.0), (1, 0.0), (2, 0.0), (3, 0.0)]


def test_the_list_count_is_a_power_of_two_covering_span_horizons():
    """A bucket's list is its number masked by ``nb − 1``, which is ``b mod nb`` only for a
    power of two; ``build`` refuses any other count."""
    for n in (1, 100, 128, 129, 10_000, 10 ** 6):
        nb = calendar.n_buckets(n)
        want = calendar.SPAN * n / calendar.FILL
        assert nb & (nb - 1) == 0 and nb >= want and (nb < 2 * want or nb == calendar.MIN_BUCKETS)
    ev_t = np.ones(10)
    q = make(ev_t)
    q["bhead"] = np.zeros(13 + 1, np.int32)
    with pytest.raises(ValueError, match="power of two"):
        calendar.build(ev_t, *q.values())
