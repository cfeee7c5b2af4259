"""Statistics of the validation: standard errors of correlated series, the Maxwell test and
the structure factor that tells a melted gas from a lattice."""
from __future__ import annotations

import math

import numpy as np


def reblock(x) -> list[tuple[int, int, float]]:
    """Flyvbjerg & Petersen (1989, J. Chem. Phys. 91, 461) blocking of the series ``x``:
    ``(block length B, number of blocks, standard error of the mean)`` for ``B = 1, 2, 4, …``
    while at least two blocks are left, the blocks of each level being the pair means of
    the last. For correlated data the standard error grows with ``B`` until the blocks are
    longer than the correlation time, then stays on a plateau."""
    x = np.asarray(x, float)
    levels, length = [], 1
    while len(x) >= 2:
        levels.append((length, len(x), float(np.std(x, ddof=1) / math.sqrt(len(x)))))
        half = len(x) // 2
        x = 0.5 * (x[:2 * half:2] + x[1:2 * half:2])
        length *= 2
    return levels


def blocked_standard_error(x, min_blocks: int = 16) -> dict:
    """The standard error of the mean of a correlated series ``x``, by :func:`reblock`.

    The plateau of Flyvbjerg & Petersen, read conservatively: the largest estimate over the
    block lengths that leave at least ``min_blocks`` blocks. Returns ``{"se", "naive_se",
    "block", "blocks", "converged", "levels"}``: ``naive_se`` treats the samples as
    independent, ``block`` and ``blocks`` are the level chosen, ``converged`` says that the
    longest admissible blocks agree with it within twice their own error
    ``se/√(2(blocks − 1))`` (else the series is short for its correlation time), ``levels``
    is the whole curve.
    """
    levels = reblock(x)
    usable = [level for level in levels if level[1] >= min_blocks] or levels[:1]
    block, blocks, se = max(usable, key=lambda level: level[2])
    last_se, last_blocks = usable[-1][2], usable[-1][1]
    converged = se - last_se <= 2 * last_se / math.sqrt(2 * max(last_blocks - 1, 1))
    return {"se": se, "naive_se": levels[0][2], "block": block, "blocks": blocks,
            "converged": bool(converged), "levels": [list(level) for level in levels]}


def ratio_standard_error(a, b) -> dict:
    """:func:`blocked_standard_error` of the ratio of sums ``R = Σa/Σb`` of two series
    sampled together (a rate ``collisions/time``, a mean ``impulse/collisions``), to first
    order: that of the mean of ``(a_i − R b_i)/b̄``. Adds ``"value": R``."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    value = float(a.sum() / b.sum())
    out = blocked_standard_error((a - value * b) / b.mean())
    out["value"] = value
    return out


def ks_normal(samples) -> tuple[float, float]:
    """Kolmogorov–Smirnov distance of ``samples`` from the standard normal law, and its p-value
    (with Stephens' 1970 finite-n correction)."""
    x = np.sort(np.asarray(samples, float).ravel())
    n = len(x)
    cdf = 0.5 * (1 + np.array([math.erf(v / math.sqrt(2)) for v in x]))
    d = max(float(np.max(np.arange(1, n + 1) / n - cdf)), float(np.max(cdf - np.arange(n) / n)))
    lam = (math.sqrt(n) + 0.12 + 0.11 / math.sqrt(n)) * d
    p = 2 * sum((-1) ** (k - 1) * math.exp(-2 * k * k * lam * lam) for k in range(1, 101))
    return d, min(max(p, 0.0), 1.0)


def ks_critical(n: int) -> float:
    """The 0.1 % critical value of the Kolmogorov–Smirnov distance, ``1.949/√n``."""
    return 1.949 / math.sqrt(n)


def bragg_peak(pos, box, kmin: float = 5.0, kmax: float = 9.0) -> float:
    """Largest ``S(k)/N = |Σ exp(i k·x)|²/N²`` over ``k = 2π m/L`` with kmin ≤ |k|σ ≤ kmax.

    A lattice commensurate with the box (hsim's generator) has Bragg peaks on these k; a fluid
    has ``S(k) = O(1)``, i.e. ``S/N = O(1/N)``. Half of k-space suffices (S(−k) = S(k)).
    """
    pos = np.asarray(pos, float)
    n, dim = pos.shape
    box = np.asarray(box, float)
    mmax = np.ceil(kmax * box / (2 * np.pi)).astype(int)
    axes = [np.arange(-m, m + 1) for m in mmax]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, dim)
    k = 2 * np.pi * grid / box
    norm = np.linalg.norm(k, axis=1)
    first = grid[:, 0] > 0
    for j in range(1, dim):  # lexicographic half space
        first |= np.all(grid[:, :j] == 0, axis=1) & (grid[:, j] > 0)
    k = k[first & (norm >= kmin) & (norm <= kmax)]
    best = 0.0
    for chunk in np.array_split(k, max(1, len(k) // 512)):
        phase = pos @ chunk.T
        s = np.cos(phase).sum(axis=0) ** 2 + np.sin(phase).sum(axis=0) ** 2
        best = max(best, float(s.max()) / n ** 2)
    return best
