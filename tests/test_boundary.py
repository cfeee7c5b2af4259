"""The shearing sheet's boundary kernels (docs/theory.md §8)."""
import math

import numpy as np

from hsim.boundary import SH_ASPECT, SH_BAND, SH_RATE, SHEAR_STRAY, fold_y, slide_deadline


def test_the_y_fold_gives_the_bits_of_its_formula_everywhere():
    rng = np.random.default_rng(3)
    Ly = 37.3
    ys = np.concatenate([rng.uniform(-3 * Ly, 3 * Ly, 4000),
                         np.array([0.25, -0.25, 0.5, -0.5]) * Ly,
                         np.nextafter(np.array([0.25, -0.25]) * Ly, 0.0), [0.0, -0.0]])
    for y in ys:
        want = y - Ly * math.floor(y / Ly + 0.5)
        got = fold_y(float(y), Ly)
        assert np.float64(got).tobytes() == np.float64(want).tobytes(), y
        assert -0.5 * Ly <= got < 0.5 * Ly



def test_near_the_radial_edge_stray_and_slide_stay_within_the_skins():
    """A pair unlisted at the later anchor time ``T`` lies outside ``E(s_i + s_j) ⊕ B(R_i + R_j)``
    (``E(s)`` the stray ellipsoid, ``q s`` long in y); until the sooner deadline each may stray
    ``α E(s)`` and the images slide ``w (t − T)`` in y, which stays inside ``E(s_i + s_j)`` when
    ``α q (s_i + s_j) + w (t − T) ≤ q (s_i + s_j)``."""
    L = np.zeros(8)
    L[0], L[1], L[SH_RATE], L[SH_BAND] = 100.0, 100.0, 150.0, 3.0
    rng = np.random.default_rng(4)
    for q in (1.0, 2.0, 8.0):
        L[SH_ASPECT] = q
        for _ in range(200):
            s = rng.uniform(0.1, 3.0, 2)
            T = rng.uniform(0.0, 10.0)
            ends = [slide_deadline(T, 49.0, 1.0 + si, si, L) for si in s]
            assert all(np.isfinite(ends))
            slid = L[SH_RATE] * (min(ends) - T)
            assert SHEAR_STRAY * q * s.sum() + slid <= q * s.sum() * (1 + 1e-12)
    assert slide_deadline(0.0, 0.0, 2.0, 1.0, L) == math.inf  # far from the edges: none
