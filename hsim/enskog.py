"""Enskog's contact value and mean free path, as the engine's lead uses them.

The theory lives in :mod:`hsim.theory`; this module keeps the radius-based mean free path
that :func:`hsim.engine.system.choose_lead` asks for (``λ/R`` with the default ``radius=1``).
"""
from .theory import contact_value
from .theory import mean_free_path as _mean_free_path

__all__ = ["contact_value", "mean_free_path"]


def mean_free_path(phi: float, dim: int, radius: float = 1.0) -> float:
    """:func:`hsim.theory.mean_free_path` of spheres (disks) of ``radius`` (diameter
    ``2·radius``), the same float as that function returns for that diameter."""
    return _mean_free_path(phi, dim, sigma=2.0 * radius)
