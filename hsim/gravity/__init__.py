"""Self-gravity: a Barnes–Hut tree and direct summation behind one small front.

Newtonian gravity between point masses, with no softening (hard spheres never overlap, and two
touching spheres attract exactly like point masses)::

    a_i = G Σ_{j≠i} m_j (x_j − x_i)/|x_j − x_i|³        W = −G Σ_{i<j} m_i m_j/|x_i − x_j|

Positions are ``(N, d)`` with ``d = 2`` or ``3``, and distinct (two particles at one point have
an infinite force, by either method). In 2D the force is the same 1/r² law within the plane
(not the logarithmic potential of 2D gravity). Methods, chosen by name:

- ``"tree"``: Barnes–Hut octree (quadtree in 2D) with monopole + quadrupole moments and the
  opening criterion ``r > s/θ + δ``, walked per group of particles; see :mod:`hsim.gravity.tree`.
  Measured RMS relative force errors (``benchmarks/bench_gravity.py``; 3D, N = 10⁴–10⁶, uniform
  ball and Plummer sphere): 3e-5–1.5e-4 at θ = 0.3, 1.5–4.5e-4 at θ = 0.5, 0.6–2e-3 at θ = 0.7,
  1.5–7e-3 at θ = 1; about twice that in 2D.
- ``"direct"``: exact O(N²) summation (:mod:`hsim.gravity.direct`), the reference.

Example::

    from hsim import gravity
    acc = gravity.accelerations(pos, mass, G=1.0, method="tree", theta=0.5)   # (N, d)
    W = gravity.potential_energy(pos, mass, G=1.0)
    dt = 0.03 * gravity.dynamical_time(pos, mass, G=1.0)   # dt: {eta: 0.03}

To reuse one tree for several quantities, ``tree = gravity.build_tree(pos, mass)`` and pass
``tree=tree``. Everything runs serially and deterministically by default; ``parallel=True``
spreads the tree walk over numba's threads and gives the same bits.
"""
import math
import numbers

import numpy as np

from . import direct, tree as _tree
from .tree import Tree

__all__ = ["METHODS", "Tree", "build_tree", "accelerations", "potential_energy",
           "accelerations_and_potential_energy", "max_density", "dynamical_time"]

METHODS = ("tree", "direct")
MIN_COUNT = 32
"""Fewest particles of a tree cell that :func:`max_density` trusts.

With 8, the Poisson scatter of a small cell's count makes the maximum grow with N: measured
2.4–11× the true density of a uniform ball for N = 10³–10⁵, against 1.3–1.6× with 32.
"""


def _bad(name, value, expected):
    from ..errors import short_repr
    return ValueError(f"{name}: got {short_repr(value)}; expected {expected}")


def _positions(pos):
    """``pos`` as a float64 ``(N, d)`` array, d = 2 or 3, all finite."""
    try:
        p = np.asarray(pos, dtype=np.float64)
    except (TypeError, ValueError):
        raise _bad("pos", pos, "an (N, 2) or (N, 3) array of numbers") from None
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise _bad("pos", f"an array of shape {p.shape}", "shape (N, 2) or (N, 3)")
    bad = np.flatnonzero(~np.isfinite(p).all(axis=1))
    if bad.size:
        raise _bad(f"pos[{bad[0]}]", p[bad[0]].tolist(), "finite coordinates")
    return p


def _masses(mass, n):
    """``mass`` (a number or ``(N,)``) as a float64 ``(N,)`` array, all positive and finite."""
    try:
        m = np.asarray(mass, dtype=np.float64)
    except (TypeError, ValueError):
        raise _bad("mass", mass, "a positive number or an (N,) array of them") from None
    if m.ndim == 0:
        m = np.full(n, float(m))
        if n and not (math.isfinite(m[0]) and m[0] > 0):
            raise _bad("mass", float(mass), "a positive finite number")
        return m
    if m.shape != (n,):
        raise _bad("mass", f"an array of shape {m.shape}", f"shape ({n},), one per position")
    bad = np.flatnonzero(~(np.isfinite(m) & (m > 0)))
    if bad.size:
        raise _bad(f"mass[{bad[0]}]", float(m[bad[0]]), "a positive finite number")
    return np.ascontiguousarray(m)


def _number(name, value, lo, hi, lo_open=True, hi_open=False):
    """A real number in the interval, or an error naming the argument."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        v = float(value)
        ok = (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        interval = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        raise _bad(name, value, f"a number in {interval}")
    return float(value)


def _args(pos, mass, G, method, theta):
    p = _positions(pos)
    m = _masses(mass, p.shape[0])
    G = _number("G", G, 0.0, math.inf, hi_open=True)
    if method not in METHODS:
        raise _bad("method", method, " or ".join(repr(x) for x in METHODS))
    theta = _number("theta", theta, 0.0, 1.0)
    return p, m, G, theta


def _check_tree(tree, p):
    if not isinstance(tree, Tree):
        raise _bad("tree", tree, "a Tree from hsim.gravity.build_tree")
    if tree.pos.shape[0] != p.shape[0] or tree.dim != p.shape[1]:
        raise _bad("tree", f"a tree of {tree.pos.shape[0]} particles in {tree.dim}D",
                   f"the tree of these {p.shape[0]} positions in {p.shape[1]}D")


def _pad3(p):
    if p.shape[1] == 3:
        return np.ascontiguousarray(p)
    q = np.zeros((p.shape[0], 3))
    q[:, :2] = p
    return q


def build_tree(pos, mass, leaf_size=_tree.LEAF_SIZE, group_size=_tree.GROUP_SIZE):
    """The Barnes–Hut :class:`~hsim.gravity.tree.Tree` of ``pos`` ``(N, d)`` with ``mass``.

    ``leaf_size``: most particles in a leaf cell; ``group_size``: most particles that share one
    tree walk. The defaults are the measured optimum (``benchmarks/bench_gravity.py``).
    """
    p = _positions(pos)
    m = _masses(mass, p.shape[0])
    for name, v in (("leaf_size", leaf_size), ("group_size", group_size)):
        if not isinstance(v, numbers.Integral) or isinstance(v, bool) or v < 1:
            raise _bad(name, v, "an integer ≥ 1")
    return _tree.build(p, m, int(leaf_size), int(group_size))


def _field(pos, mass, G, method, theta, tree, parallel, want_pot):
    """``(acc (N, d), W)``; ``W`` is 0.0 unless ``want_pot``."""
    p, m, G, theta = _args(pos, mass, G, method, theta)
    n, d = p.shape
    if n < 2:
        return np.zeros((n, d)), 0.0
    if method == "direct":
        p3 = _pad3(p)
        acc = direct.accelerations(p3, m, G)[:, :d]
        return acc, (direct.potential_energy(p3, m, G) if want_pot else 0.0)
    if tree is None:
        tree = _tree.build(p, m)
    else:
        _check_tree(tree, p)
    a, phi = _tree.evaluate(tree, theta, G, want_pot, bool(parallel))
    acc = np.empty((n, d))
    acc[tree.order] = a[:, :d]
    return acc, (0.5 * float(np.dot(tree.mass, phi)) if want_pot else 0.0)


def accelerations(pos, mass, G=1.0, method="tree", theta=0.5, tree=None, parallel=False):
    """Gravitational accelerations ``(N, d)`` of every particle from all the others.

    Args:
        pos: ``(N, d)`` positions, d = 2 or 3. mass: a number or ``(N,)`` positive masses.
        G: gravitational constant (> 0). method: ``"tree"`` or ``"direct"``.
        theta: opening angle in ``(0, 1]`` (tree only). tree: a :func:`build_tree` of the same
            positions, to reuse. parallel: spread the tree walk over threads (same result).

    ``N = 0`` or ``1`` gives zeros: a particle never acts on itself.
    """
    return _field(pos, mass, G, method, theta, tree, parallel, False)[0]


def potential_energy(pos, mass, G=1.0, method="tree", theta=0.5, tree=None, parallel=False):
    """Total potential energy ``W = −G Σ_{i<j} m_i m_j / r_ij``.

    The tree evaluates ``W = ½ Σ_i m_i φ_i`` with each ``φ_i`` from the same monopole +
    quadrupole cells as its force (approximate, to the same θ). Arguments as :func:`accelerations`.
    """
    return _field(pos, mass, G, method, theta, tree, parallel, True)[1]


def accelerations_and_potential_energy(pos, mass, G=1.0, method="tree", theta=0.5, tree=None,
                                       parallel=False):
    """``(accelerations (N, d), W)`` from one tree walk; arguments as :func:`accelerations`."""
    return _field(pos, mass, G, method, theta, tree, parallel, True)


def max_density(pos, mass, min_count=MIN_COUNT, tree=None):
    """Robust peak density: the largest ``M/s³`` over tree cells holding ≥ ``min_count`` particles.

    ``s`` is the side of the smallest Morton-grid cell (cube, or square in 2D) that holds the
    cell's particles and ``M`` their mass. Requiring ``min_count`` particles (default
    :data:`MIN_COUNT` = 32) keeps a close pair or a chance clump from setting the density; the
    estimate is then within a factor ~1.5 of the true peak of smooth distributions (uniform
    ball: 1.3–1.6× for N = 10³–10⁵; Plummer core: 0.7–1.2×). With fewer than ``min_count``
    particles the root cell (all of them) is used; with fewer than 2 the density is 0. In 2D
    ``M/s³`` is the density of the cube standing on the square cell, which sets the orbital
    frequency ``√(GM/s³)``.
    """
    p = _positions(pos)
    m = _masses(mass, p.shape[0])
    if not isinstance(min_count, numbers.Integral) or isinstance(min_count, bool) \
            or min_count < 2:
        raise _bad("min_count", min_count, "an integer ≥ 2")
    n = p.shape[0]
    if n < 2:
        return 0.0
    if tree is None:
        tree = _tree.build(p, m)
    else:
        _check_tree(tree, p)
    return float(_tree.max_density(tree.mom, tree.size, tree.start, tree.end,
                                   min(int(min_count), n)))


def dynamical_time(pos, mass, G=1.0, min_count=MIN_COUNT, tree=None):
    """``1/√(G ρ_max)`` with ``ρ_max`` from :func:`max_density`; ``inf`` for fewer than 2 particles.

    A kick step ``dt: {eta: η}`` is ``η · dynamical_time(...)``, recomputed at each kick.
    """
    G = _number("G", G, 0.0, math.inf, hi_open=True)
    rho = max_density(pos, mass, min_count, tree)
    return math.inf if rho == 0.0 else 1.0 / math.sqrt(G * rho)
