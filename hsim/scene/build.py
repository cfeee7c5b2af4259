"""The scene's particle arrays, made (generated, read or taken as given) and checked.

:func:`build_particles` turns a validated scene's ``particles`` section into
:class:`ParticleData`: explicit ``position``/``velocity``, a generated gas or cloud
(:mod:`hsim.generate`), or the last frame of an H5MD file (``from``). The arrays are checked
before anything runs: shapes and lengths, finite positive radii and masses, representable
coordinates and speeds (:mod:`hsim.scene.limits`), spheres inside walls and no overlaps.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from hsim.errors import SceneError, short_repr
from hsim.generate import engine_melt, random_gas, uniform_sphere, wrap_periodic
from hsim.overlap import first_overlap

from .errors import counted
from .limits import MAX_EXTENT, MAX_SPEED, check_periodic_box

if TYPE_CHECKING:
    from .schema import Scene

_OVERLAP_TOLERANCE = 1e-12  # relative gap below which two spheres overlap


@dataclass(frozen=True)
class ParticleData:
    """Checked initial particle arrays, ready for an engine.

    Attributes:
        position: (N, d) float64, C-contiguous; periodic positions lie in ``[0, L)``.
        velocity: (N, d) float64, C-contiguous.
        radius: (N,) float64, all > 0.
        mass: (N,) float64, all > 0.
        box_size: (d,) float64 side lengths, or None for an open box.
    """

    position: np.ndarray
    velocity: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    box_size: np.ndarray | None

    @property
    def n(self) -> int:
        """Number of particles."""
        return len(self.position)

    @property
    def dimension(self) -> int:
        """Number of spatial dimensions."""
        return self.position.shape[1]


def build_particles(scene: Scene) -> ParticleData:
    """The scene's particle arrays, checked before anything runs.

    Generates (``generate``) or reads (``from``) the particles if the scene asks, then checks
    shapes and lengths, finite positive radii and masses, spheres inside walls and overlaps
    (touching is fine; a gap below ``-1e-12 (R_i + R_j)`` is not). Periodic positions are
    wrapped into ``[0, L)``.

    Raises:
        SceneError: naming the offending key path, e.g. ``particles.position[7]``.
    """
    d = scene.dimension
    position, velocity, radius, mass = _source_arrays(scene)
    position = _rows("particles.position", position, d)
    velocity = _rows("particles.velocity", velocity, d)
    n = len(position)
    if len(velocity) != n:
        raise SceneError("particles.velocity", velocity.tolist(),
                         f"{n} rows, one per row of particles.position (got {len(velocity)})")
    radius = _per_particle("particles.radius", radius, n)
    mass = _per_particle("particles.mass", mass, n)
    _check_representable(position, velocity, radius)
    box = None if scene.box.kind == "open" else np.array(scene.box.size, dtype=np.float64)
    if scene.box.kind == "periodic":
        check_periodic_box(box, float(radius.max()), scene.engine)
        position = np.ascontiguousarray(wrap_periodic(position, box))
    elif scene.box.kind == "walls":
        _check_inside_walls(position, radius, box)
    _check_no_overlap(position, radius, box if scene.box.kind == "periodic" else None)
    return ParticleData(position, velocity, radius, mass, box)


def _source_arrays(scene: Scene) -> tuple[Any, Any, Any, Any]:
    """Raw position, velocity, radius and mass from the scene's particle source."""
    particles = scene.particles
    if particles.generate is not None and particles.generate.kind == "uniform_sphere":
        g = particles.generate
        position, velocity = uniform_sphere(g.n, g.packing_fraction, g.temperature,
                                            particles.radius, particles.mass, scene.dimension,
                                            g.seed)
        return position, velocity, particles.radius, particles.mass
    if particles.generate is not None:
        g = particles.generate
        position, velocity, _ = random_gas(
            g.n, g.packing_fraction, g.temperature, particles.radius, particles.mass,
            scene.dimension, scene.box.kind, scene.box.size, g.seed,
            melt=engine_melt(scene.dimension, scene.box.kind, g.melt))
        return position, velocity, particles.radius, particles.mass
    if particles.from_ is not None:
        frame = _read_frame(particles.from_)
        return frame["position"], frame["velocity"], frame["radius"], frame["mass"]
    return particles.position, particles.velocity, particles.radius, particles.mass


def _read_frame(path: str) -> Mapping[str, Any]:
    """The last trajectory frame of an H5MD file."""
    from hsim.io.h5md import read_last_frame  # lazy: the scene must import without h5py code

    try:
        return read_last_frame(path)
    except (OSError, KeyError, ValueError) as err:  # unreadable, not H5MD, or no frames
        raise SceneError("particles.from", path,
                         f"an H5MD file with a particles trajectory frame ({err})") from None


def _rows(path: str, data: Any, d: int) -> np.ndarray:
    """An (N, d) float64 array of finite numbers, N >= 1."""
    if len(data) == 0:
        raise SceneError(path, data,
                         f"at least one particle: N >= 1 rows of {counted(d, 'number')}")
    try:
        array = np.array(data, dtype=np.float64)
    except (ValueError, TypeError):
        array = None
    if array is None or array.ndim != 2 or array.shape[1] != d:
        bad = next((i for i, row in enumerate(data) if np.ndim(row) != 1 or len(row) != d), 0)
        raise SceneError(path, data, f"N rows of {counted(d, 'number')} (dimension: {d}); "
                                     f"row {bad} is {short_repr(data[bad])}")
    bad = np.flatnonzero(~np.isfinite(array).all(axis=1))
    if bad.size:
        i = int(bad[0])
        raise SceneError(f"{path}[{i}]", array[i].tolist(), counted(d, "finite number"))
    return np.ascontiguousarray(array)


def _per_particle(path: str, value: Any, n: int) -> np.ndarray:
    """An (N,) float64 array of finite positive numbers from one number or N of them."""
    array = np.array(value, dtype=np.float64)
    if array.ndim == 0:
        array = np.full(n, float(array))
    elif array.shape != (n,):
        raise SceneError(path, value,
                         f"a single number or one per particle ({n} values, got {array.size})")
    bad = np.flatnonzero(~(np.isfinite(array) & (array > 0.0)))
    if bad.size:
        i = int(bad[0])
        raise SceneError(f"{path}[{i}]", float(array[i]), "a finite number > 0")
    return array


def _check_representable(position: np.ndarray, velocity: np.ndarray, radius: np.ndarray) -> None:
    """Coordinates within :data:`MAX_EXTENT` smallest diameters of the origin and speed
    components below :data:`MAX_SPEED`, so that contacts and ``|v|²`` stay resolvable."""
    reach = MAX_EXTENT * 2.0 * float(radius.min())
    bad = np.flatnonzero((np.abs(position) > reach).any(axis=1))
    if bad.size:
        i = int(bad[0])
        raise SceneError(f"particles.position[{i}]", position[i].tolist(),
                         f"coordinates within {MAX_EXTENT:g} diameters of the smallest sphere "
                         f"of the origin (|x| <= {reach:g}): beyond that double precision no "
                         "longer resolves a contact")
    bad = np.flatnonzero((np.abs(velocity) > MAX_SPEED).any(axis=1))
    if bad.size:
        i = int(bad[0])
        raise SceneError(f"particles.velocity[{i}]", velocity[i].tolist(),
                         f"components of magnitude at most {MAX_SPEED:g} (squared speeds and "
                         "their sums must stay finite)")


def _check_inside_walls(position: np.ndarray, radius: np.ndarray, box: np.ndarray) -> None:
    """Every sphere must lie inside the walls: ``R <= x <= L - R`` on every axis.

    Like overlaps, a sphere past a wall by round-off (``1e-12 R``) is accepted: the engines
    treat it as touching, and it bounces at once if it moves outward.
    """
    r = radius[:, None]
    slack = _OVERLAP_TOLERANCE * r
    bad = np.flatnonzero(((position - r < -slack) | (position + r > box + slack)).any(axis=1))
    if bad.size:
        i = int(bad[0])
        raise SceneError(f"particles.position[{i}]", position[i].tolist(),
                         f"a sphere inside the walls: {radius[i]:g} <= x <= L - {radius[i]:g} "
                         f"on every axis for radius {radius[i]:g} and box.size {box.tolist()}")


def _check_no_overlap(position: np.ndarray, radius: np.ndarray, box: np.ndarray | None) -> None:
    """No two spheres may overlap (minimum image in a periodic box)."""
    found = first_overlap(position, radius, box, tolerance=_OVERLAP_TOLERANCE)
    if found is not None:
        i, j, overlap = found
        raise SceneError(
            f"particles.position[{i}]", position[i].tolist(),
            f"no overlapping spheres, but sphere {i} overlaps sphere {j} at "
            f"{position[j].tolist()} by {overlap:.6g} (contact distance "
            f"{radius[i] + radius[j]:.6g})")
