"""The prefetch hint: it reaches LLVM as ``llvm.prefetch`` and changes nothing it touches, and
the loop's prefetching two events ahead changes no event."""
import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

import hsim
from hsim.engine import fast
from hsim.engine.prefetch import prefetch_row


@njit
def _touch_rows(a, rows):
    for r in rows:
        prefetch_row(a, r)
    return a[rows[0], 0]


@pytest.mark.parametrize("layout", ["C", "strided view"])
def test_prefetch_is_emitted_and_changes_nothing(layout):
    rec = np.arange(40.0).reshape(5, 8)
    a = rec if layout == "C" else rec[:, 1:4]  # a strided view, as System.pos is
    before = a.copy()
    rows = np.array([4, 0, 2], np.int32)
    assert _touch_rows(a, rows) == before[4, 0]
    assert np.array_equal(a, before)
    ir = _touch_rows.inspect_llvm(_touch_rows.signatures[-1])
    assert "llvm.prefetch" in ir


@njit
def _touch_items(a, items):
    for k in items:
        prefetch_row(a, k)
    return a[items[0]]


def test_prefetch_of_a_1d_field_view_changes_nothing():
    # the event records' fields are 1D views with a 32-byte stride (FastEngine's ev_t, ver, ...)
    rec = np.zeros(6, np.dtype([("t", "f8"), ("code", "i4"), ("ver", "i4"), ("pad", "i4", 4)]))
    rec["ver"] = np.arange(6)
    ver = rec["ver"]
    assert ver.strides[0] == 32
    before = rec.copy()
    assert _touch_items(ver, np.array([5, 0, 3], np.int32)) == 5
    assert np.array_equal(rec, before)
    assert "llvm.prefetch" in _touch_items.inspect_llvm(_touch_items.signatures[-1])


def test_prefetch_refuses_a_3d_array():
    with pytest.raises(TypingError):
        _touch_rows(np.zeros((4, 2, 2)), np.array([1]))


DEEP_CASES = [(3, "periodic", "elastic", 400), (2, "walls", "restitution", 300),
              (1, "periodic", "restitution", 80)]


@pytest.mark.parametrize("dim, box, model, n", DEEP_CASES,
                         ids=["-".join(map(str, c[:3])) for c in DEEP_CASES])
def test_prefetching_two_events_ahead_changes_no_event(make_gas, monkeypatch, dim, box, model,
                                                       n):
    """Large systems prefetch the next event's neighbours and partner a whole event ahead
    (``FastEngine.deep``); forced on for a small gas, the run is the same bit for bit: the
    collision log, the state, the counters and the accumulators."""
    scene = make_gas(dim, box, model, n=n, e=0.9)
    runs = {}
    for deep in (False, True):
        if deep:
            monkeypatch.setattr(fast, "DEEP_PREFETCH", 0)
        sim = hsim.Simulation(scene, log_capacity=20 * n)
        assert sim.engine.deep is deep
        assert sim.run(events=15 * n) == "max_events"
        runs[deep] = sim
    a, b = runs[False], runs[True]
    assert len(a.collision_log) == a.diagnostics()["collisions"] > 10 * n
    assert a.collision_log == b.collision_log
    for key in ("position", "velocity", "collisions"):
        assert np.array_equal(a.state[key], b.state[key]), key
    assert np.array_equal(a.system.counters, b.system.counters)
    assert np.array_equal(a.system.accum, b.system.accum)
