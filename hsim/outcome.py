"""Collision outcomes that change the particle set, applied in one place.

An engine that stops on such a contact (status :data:`hsim.engine.protocol.OUTCOME`) describes
it as an outcome object (``engine.outcome()``); :func:`apply` is the one step that carries it
out, for any engine that offers ``sync``, ``particles`` and ``replace``:

1. everyone is synchronised at the contact (``engine.sync(outcome.time, HOLD)``: the engine is
   rebuilt afterwards, so no prediction is made now);
2. the outcome computes the new particles from the synchronised ones
   (:meth:`Merger.replacement`: the merged sphere of :mod:`hsim.merge`);
3. the engine takes the replacement (``engine.replace``): it accounts for the energy, compacts
   its rows and builds its collision queue afresh.

Today's outcome is the perfect merger (:class:`Merger`, the ``merge`` model; Richardson et al.
2000); a fragmenting contact is one more outcome class with its own ``replacement``.
"""
from dataclasses import dataclass

import numpy as np

from . import merge as merging
from .engine.protocol import HOLD


@dataclass(frozen=True)
class ParticleView:
    """The synchronised particle arrays an outcome reads (rows of the engine), and the
    constants it needs: the box ``L`` (periodic or not), the inertia factor ``q`` of
    ``I = q m R²`` and the gravitational constant ``G`` (``None`` without gravity)."""

    pos: np.ndarray
    vel: np.ndarray
    rad: np.ndarray
    mass: np.ndarray
    spin: np.ndarray
    L: np.ndarray
    periodic: bool
    inertia_factor: float
    G: float | None


@dataclass(frozen=True)
class Replacement:
    """Spheres ``body.members`` replaced by ``body`` (in the row of the first member); ``keep``
    are the rows left; ``potential_change`` is ``W_after − W_before`` (``None`` without
    gravity), counted as ``energy_merged``."""

    body: merging.MergedBody
    keep: np.ndarray
    potential_change: float | None


@dataclass(frozen=True)
class Merger:
    """Rows ``a`` and ``b`` touch at absolute time ``time`` and merge (with every sphere the
    merged one overlaps: :func:`hsim.merge.merge_group`)."""

    a: int
    b: int
    time: float

    def replacement(self, p):
        """The merged sphere of the synchronised particles ``p`` (:class:`ParticleView`)."""
        body = merging.merge_group(self.a, self.b, p.pos, p.vel, p.rad, p.mass, p.spin,
                                   p.inertia_factor, p.L, p.periodic)
        dw = None if p.G is None else merging.potential_change(body, p.pos, p.mass, p.G)
        return Replacement(body, merging.compact(body, len(p.pos)), dw)


def apply(engine, outcome):
    """Carry out ``outcome`` on ``engine``: sync at it, compute the new particles, hand them
    over (module docstring)."""
    engine.sync(outcome.time, HOLD)
    engine.replace(outcome.replacement(engine.particles()))
