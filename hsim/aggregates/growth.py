"""Growth studies: ballistic particle–cluster (BPCA) and cluster–cluster (BCCA) aggregation.

docs/theory.md §6. Monomers are spheres of radius ``a`` that stick where they first touch; the
aggregate is rigid. The mass–radius relation ``N = k0 (R_g/a)^D`` defines the fractal dimension
``D`` and prefactor ``k0``, with the radius of gyration of the monomer centres

    ``R_g² = (1/N) Σ_i |x_i − x_c|²``

(the convention of Mukai et al. 1992, Okuzumi et al. 2009 and Tazaki et al. 2016; adding the
monomers' own ``(3/5) a²`` would change ``k0`` at small ``N`` only).

- :func:`bpca`: monomers arrive one by one on uniformly random straight lines aimed uniformly at
  the cluster's cross-section. The first ``m`` monomers of a BPCA aggregate *are* the aggregate
  at size ``m``, so one run gives every size ``2^k ≤ N``.
- :func:`bcca`: ``2^K`` monomers are paired level by level; at each level two clusters of equal
  size collide with a random relative orientation, a random direction and a random impact
  parameter (uniform over the cross-section of their bounding spheres, redrawn on a miss).
  Every cluster formed at level ``k`` is an independent sample of size ``2^k``.
- :func:`growth_ensemble` collects ``R_g`` per size over an ensemble and :func:`fit_fractal`
  fits ``ln N = ln k0 + D ⟨ln(R_g/a)⟩`` over a size range, with bootstrap errors.

Example::

    from hsim.aggregates import growth_ensemble, fit_fractal
    sizes, rg = growth_ensemble("bcca", dim=3, n_max=1024, ensemble=16, seed=1)
    fit = fit_fractal(sizes, rg, n_min=16)
    print(fit.D, fit.k0)
"""
from dataclasses import dataclass

import numpy as np

from . import ballistic
from .rigid import RigidBody, _bad

__all__ = ["bpca", "bcca", "radius_of_gyration", "growth_ensemble", "fit_fractal", "FractalFit",
           "to_rigid_body"]

KINDS = ("bpca", "bcca")


def _check(n, dim, a, power_of_two=False):
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        raise _bad("n", n, "an integer ≥ 1")
    if power_of_two and n & (n - 1):
        raise _bad("n", n, "a power of two (BCCA pairs equal clusters)")
    if dim not in (2, 3):
        raise _bad("dim", dim, "2 or 3")
    if not (np.isfinite(a) and a > 0):
        raise _bad("a", a, "a positive finite monomer radius")


def _seed_int(seed):
    return int(np.random.SeedSequence(seed).generate_state(1, dtype=np.uint32)[0])


def bpca(n, dim=3, a=1.0, seed=None):
    """A BPCA aggregate of ``n`` monomers of radius ``a``: positions ``(n, dim)`` in order of
    arrival (the first monomer at the origin)."""
    _check(n, dim, a)
    pos = np.empty((n, 3))
    ballistic.seed(_seed_int(seed))
    ballistic.bpca_kernel(int(n), int(dim), float(a), pos)
    return pos[:, :dim].copy()


def bcca(n, dim=3, a=1.0, seed=None, return_levels=False):
    """A BCCA aggregate of ``n = 2^K`` monomers of radius ``a``: positions ``(n, dim)`` about
    the centre of mass. With ``return_levels``, also ``rg`` (``(K + 1, n)``): ``rg[k, c]`` is
    ``R_g`` of the ``c``-th intermediate cluster of size ``2^k`` (``c < n/2^k``)."""
    _check(n, dim, a, power_of_two=True)
    K = int(n).bit_length() - 1
    pos = np.empty((n, 3))
    rg = np.zeros((K + 1, n))
    ballistic.seed(_seed_int(seed))
    ballistic.bcca_kernel(K, int(dim), float(a), pos, rg, False)
    out = pos[:, :dim].copy()
    return (out, rg) if return_levels else out


def radius_of_gyration(positions):
    """``R_g = sqrt((1/N) Σ |x_i − x_c|²)`` of the monomer centres ``positions`` (``(N, d)``)."""
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 2 or p.shape[0] < 1:
        raise _bad("positions", positions, "an array of shape (N, d) with N ≥ 1")
    return float(np.sqrt(np.mean(np.sum((p - p.mean(axis=0)) ** 2, axis=1))))


def to_rigid_body(positions, a=1.0, **kw):
    """The aggregate as a :class:`~hsim.aggregates.rigid.RigidBody` (keywords go to
    :meth:`RigidBody.from_spheres`)."""
    return RigidBody.from_spheres(positions, radii=a, **kw)


def growth_ensemble(kind, dim, n_max, ensemble, a=1.0, seed=0, n_min=2):
    """``R_g`` samples per size ``N = 2^k`` (``n_min ≤ N ≤ n_max``) over ``ensemble`` runs.

    Returns ``(sizes, rg)``, with ``rg[N]`` an array of samples: BPCA gives one per run and size
    (the run's prefix of ``N`` monomers), BCCA ``ensemble · n_max/N`` (every cluster of that
    size formed in every run). Run ``r`` uses seed ``(seed, r)``.
    """
    if kind not in KINDS:
        raise _bad("kind", kind, f"one of {KINDS}")
    _check(n_max, dim, a, power_of_two=True)
    if not isinstance(ensemble, (int, np.integer)) or ensemble < 1:
        raise _bad("ensemble", ensemble, "an integer ≥ 1")
    K = int(n_max).bit_length() - 1
    sizes = [1 << k for k in range(K + 1) if (1 << k) >= max(n_min, 2)]
    rg = {N: [] for N in sizes}
    for r in range(ensemble):
        s = [seed, r] if np.ndim(seed) == 0 else list(seed) + [r]
        if kind == "bpca":
            pos = bpca(n_max, dim, a, s)
            p3 = np.zeros((n_max, 3))
            p3[:, :dim] = pos
            for N in sizes:
                rg[N].append(ballistic.radius_of_gyration_kernel(p3, 0, N))
        else:
            _, levels = bcca(n_max, dim, a, s, return_levels=True)
            for N in sizes:
                k = N.bit_length() - 1
                rg[N].extend(levels[k, :n_max >> k])
    return np.array(sizes), {N: np.array(v) for N, v in rg.items()}


@dataclass(frozen=True)
class FractalFit:
    """``N = k0 (R_g/a)^D`` fitted over ``n_lo ≤ N ≤ n_hi``; ``*_err``: bootstrap standard
    errors over the ensemble; ``points``: number of sizes used."""
    D: float
    k0: float
    D_err: float
    k0_err: float
    n_lo: int
    n_hi: int
    points: int


def _fit(x, y):
    A = np.vstack([x, np.ones_like(x)]).T
    (D, c), *_ = np.linalg.lstsq(A, y, rcond=None)
    return D, c


def fit_fractal(sizes, rg, a=1.0, n_min=None, n_max=None, bootstrap=200, seed=0):
    """Least-squares fit of ``ln N = ln k0 + D ⟨ln(R_g/a)⟩`` over the sizes in
    ``[n_min, n_max]``, ``⟨·⟩`` the ensemble mean at each size (``rg`` as returned by
    :func:`growth_ensemble`). Errors: standard deviation over ``bootstrap`` resamplings of each
    size's ensemble."""
    sizes = np.asarray(sizes)
    lo = sizes.min() if n_min is None else n_min
    hi = sizes.max() if n_max is None else n_max
    use = [int(N) for N in sizes if lo <= N <= hi]
    if len(use) < 2:
        raise _bad("n_min/n_max", (n_min, n_max), f"a range holding at least two of {list(sizes)}")
    x = np.array([np.mean(np.log(rg[N] / a)) for N in use])
    y = np.log(np.array(use, dtype=float))
    D, c = _fit(x, y)
    rng = np.random.default_rng(seed)
    boot = []
    for _ in range(bootstrap):
        xb = np.array([np.mean(np.log(rng.choice(rg[N], size=len(rg[N])) / a)) for N in use])
        boot.append(_fit(xb, y))
    boot = np.array(boot)
    return FractalFit(float(D), float(np.exp(c)), float(boot[:, 0].std()),
                      float(np.exp(boot[:, 1]).std()), min(use), max(use), len(use))
