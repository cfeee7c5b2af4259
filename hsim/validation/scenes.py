"""Scenes and run helpers shared by the validation sections (units σ = m = T0 = 1)."""
from __future__ import annotations

import math
import time

import numpy as np

import hsim
from .. import theory

SIGMA = 1.0  # diameter; radius 0.5, mass 1, T0 = 1 throughout
EPS = float(np.finfo(float).eps)


def gas_scene(n, phi, dim, seed, collisions=None, melt=5) -> dict:
    """A periodic gas of ``n`` unit spheres at packing fraction ``phi`` and ``T = 1``, built on a
    lattice and melted for ``melt`` collisions per particle by the generator."""
    return {"dimension": dim, "box": {"kind": "periodic"},
            "particles": {"generate": {"n": n, "packing_fraction": phi, "temperature": 1.0,
                                       "seed": seed, "melt": melt},
                          "radius": SIGMA / 2, "mass": 1.0},
            "collisions": collisions or {"model": "elastic"}, "run": {"until": 1e12}}


def explicit_scene(dim, box, x, v, radius=SIGMA / 2, mass=1.0, collisions=None) -> dict:
    """A scene of given positions ``x`` and velocities ``v``."""
    return {"dimension": dim, "box": box,
            "particles": {"position": np.asarray(x, float).tolist(),
                          "velocity": np.asarray(v, float).tolist(),
                          "radius": radius, "mass": mass},
            "collisions": collisions or {"model": "elastic"}, "run": {"until": 1e12}}


def explicit(dim, box, x, v, radius=SIGMA / 2, mass=1.0, collisions=None, **kw):
    """A :class:`hsim.Simulation` of :func:`explicit_scene`; ``kw`` go to the Simulation."""
    return hsim.Simulation(explicit_scene(dim, box, x, v, radius, mass, collisions), **kw)


def thermal(n, dim, seed, mass=1.0) -> np.ndarray:
    """Maxwell velocities at ``T = 1`` of ``n`` particles of ``mass``, total momentum zero."""
    rng = np.random.default_rng(seed)
    mass = np.broadcast_to(np.asarray(mass, float), (n,))
    v = rng.normal(size=(n, dim)) / np.sqrt(mass)[:, None]
    return v - (mass[:, None] * v).sum(axis=0) / mass.sum()


def fcc(cells, eta) -> tuple[np.ndarray, float]:
    """An fcc crystal of ``cells³`` unit cells of unit spheres at packing fraction ``eta``:
    positions and the side of the cubic box."""
    a = (4 * math.pi / 6 / eta) ** (1 / 3)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]) + 0.25
    grid = np.stack(np.meshgrid(*[np.arange(cells)] * 3, indexing="ij"), -1).reshape(-1, 1, 3)
    return (grid + basis).reshape(-1, 3) * a, cells * a


def box_side(n, phi, dim) -> float:
    """Side of the cubic (square) box of ``n`` unit spheres (disks) at packing fraction ``phi``."""
    unit = math.pi / 6 if dim == 3 else math.pi / 4  # volume of a sphere of diameter 1
    return (n * unit / phi) ** (1 / dim)


def phi_for_box(n, dim, e, fraction) -> float:
    """The packing fraction at which an ``n``-particle cube is ``fraction`` of the clustering
    length :func:`hsim.theory.clustering_length` (bisection in ``log φ``)."""
    lo, hi = 1e-8, 0.3
    for _ in range(100):
        mid = math.sqrt(lo * hi)
        if box_side(n, mid, dim) / theory.clustering_length(mid, dim, e, SIGMA) > fraction:
            hi = mid
        else:
            lo = mid
    return math.sqrt(lo * hi)


def run_limited(sim, wall_limit, until=None, events=None, chunk=200_000) -> str:
    """``sim.run`` in chunks of ``chunk`` events against a wall-clock limit.

    Returns the final status, or ``"stalled"`` if the limit passed first (a run that cannot
    advance, e.g. a jammed lattice, is reported instead of hanging the validation).
    """
    t0 = time.perf_counter()
    done = 0
    while True:
        step = chunk if events is None else min(chunk, events - done)
        before = sim.summary()["events"]
        status = sim.run(until=until, events=step)
        done += sim.summary()["events"] - before
        if status != "max_events" or (events is not None and done >= events):
            return status
        if time.perf_counter() - t0 > wall_limit:
            return "stalled"
