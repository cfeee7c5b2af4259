"""The narrow phase's order of candidates (hsim.aggregates.engine._argsort): written into
caller-given rows (the free rows of the candidate arrays), it is compiled ``np.argsort``'s
order (numba's quicksort), ties and NaNs included, so the candidates are searched in the same
order as before."""
import numpy as np
from numba import njit

from hsim.aggregates.engine import _argsort


@njit(cache=True)
def _order(a, n, r):
    return _argsort(a, n, r)


@njit(cache=True)
def _numba_argsort(a, n):
    return np.argsort(a[:n])


def test_candidate_order_in_scratch_is_numpys_argsort():
    rng = np.random.default_rng(6)
    for trial in range(400):
        n = int(rng.integers(1, 20))
        a = rng.choice([0.0, 0.5, 1.0, np.inf, np.nan], size=n) if trial % 2 else rng.random(n)
        r = np.full(n, -7, dtype=np.int64)
        got = _order(a, n, r)
        assert np.array_equal(got, _numba_argsort(a, n)), (a, got)
        if n <= 15:
            assert np.array_equal(r, got)  # in the rows given, nothing allocated
