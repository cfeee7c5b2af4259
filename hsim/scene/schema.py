"""The scene's schema: one pydantic model per section, and the rules across sections.

A :class:`Scene` holds a :class:`Box`, :class:`Particles` (one group or a list of groups, each
explicit, :class:`Generate` or ``from`` a file), a ``collisions`` member
(:mod:`hsim.scene.collisions`), :class:`Run`, an optional :class:`Output`, :class:`Collapse`
and an optional :class:`Gravity`. Validating a scene also resolves the defaults that depend on
other sections (the generated box, the wall restitution, the rough model's inertia factor,
collapse detection, the checkpoint interval), so the scene is final once built. Every optional
top-level key (:data:`OPTIONAL_SECTIONS`) set to ``null`` is the same as absent.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal

import yaml
from pydantic import (BaseModel, Discriminator, Field, Tag, ValidationInfo, field_validator,
                      model_validator)

from hsim.errors import MISSING, SceneError

from .detection import Detection, check_detection, detection_of
from .collisions import (AggregateBounce, Collisions, Elastic, Merge, Outcome, Rough, Stick,
                         UserCollision, check_outcome, resolve_collisions, restitution_of)
from .errors import counted
from .fields import Fields
from .limits import (check_box_holds_spheres, check_generate, check_periodic_box, check_sheet_box,
                     generated_box)
from .section import _resolve, _Section

DEFAULT_RADIUS = 0.5
DEFAULT_MASS = 1.0

PositiveFloat = Annotated[float, Field(gt=0)]
Rows = list[list[float]]


# --- box ---------------------------------------------------------------------------------


class Box(_Section):
    """The simulation box.

    ``open``: unbounded, no wall events and no images. ``periodic``: minimum image in a box of
    side lengths ``size``. ``walls``: hard walls at 0 and L on every axis, restitution ``e``.
    ``shearing_sheet``: a patch of a planetary ring in Hill's frame rotating at ``omega``
    (x radial, y azimuthal, z vertical; docs/theory.md §8), ``size`` its
    ``[Lx, Ly]``, centred: ``x ∈ [−Lx/2, Lx/2)``, ``y ∈ [−Ly/2, Ly/2)``, the shear flow
    ``v_y = −(3/2) Ω x``. Its radial edges are shear-periodic, the azimuthal ones periodic;
    ``z`` (3D) is ``open`` or ``[Lz]`` (periodic, centred). Hill's forces act in kicks of
    ``2π/(Ω·steps_per_orbit)``. ``units`` says what the sheet's numbers are in: ``si``
    (default) or ``r_omega`` (the particle radius R and 1/Ω as units of length and time); the
    run summary reports it.
    """

    kind: Literal["open", "periodic", "walls", "shearing_sheet"] = Field(
        "open", description="one of open, periodic, walls, shearing_sheet")
    size: list[PositiveFloat] | None = Field(
        None, description="a list of `dimension` positive side lengths ([Lx, Ly] for a "
                          "shearing sheet)")
    e: float | None = Field(None, ge=0, le=1, description="a number in [0, 1]")
    omega: float | None = Field(None, gt=0, description="a positive orbital frequency Ω")
    z: Literal["open"] | list[PositiveFloat] | None = Field(
        None, description="open, or [Lz] (a periodic vertical extent)")
    steps_per_orbit: int | None = Field(
        None, ge=4, description="a whole number >= 4 of Hill kicks per orbit 2π/Ω")
    units: Literal["si", "r_omega"] | None = Field(
        None, description="si, or r_omega (lengths in particle radii R, times in 1/Ω)")

    @model_validator(mode="after")
    def _fits_kind(self) -> Box:
        if self.kind == "open" and self.size is not None:
            raise SceneError("size", self.size,
                             "no size for an open box (use kind: periodic or walls to bound it)")
        if self.kind != "walls" and self.e is not None:
            raise SceneError("e", self.e, "no e unless kind is walls (it is the wall restitution)")
        if self.kind == "shearing_sheet":
            if self.omega is None:
                raise SceneError("omega", MISSING, "a positive orbital frequency Ω (required "
                                                   "for a shearing sheet)")
            if isinstance(self.z, list) and len(self.z) != 1:
                raise SceneError("z", self.z, "open, or one vertical extent [Lz]")
            _resolve(self, z=self.z or "open", steps_per_orbit=self.steps_per_orbit
                     or SHEET_STEPS_PER_ORBIT, units=self.units or "si")
        else:
            for key in ("omega", "z", "steps_per_orbit", "units"):
                if getattr(self, key) is not None:
                    raise SceneError(key, getattr(self, key),
                                     f"no {key} unless kind is shearing_sheet")
        return self


SHEET_STEPS_PER_ORBIT = 100  # Hill kicks per orbit by default: an epicycle's phase error 1e-3


# --- particles ---------------------------------------------------------------------------


class Generate(_Section):
    """Generated initial state (see :mod:`hsim.generate`): ``random_gas`` fills a periodic or
    walled box; ``uniform_sphere`` fills a ball in an open box (a cloud for self-gravity);
    ``rubble_pile`` builds a settled body of spheres held by self-gravity in an open box
    (:func:`hsim.generate.rubble_pile`: ``shape`` sphere or ellipsoid with ``axes``,
    ``bulk_density``, optional ``spin_period`` about ``spin_axis``; the masses follow from the
    bulk density); ``compress`` grows spheres in a periodic or walled box to
    ``packing_fraction`` (:mod:`hsim.compress`: ``growth_rate``, and ``polydispersity`` or
    ``radii``)."""

    kind: Literal["random_gas", "uniform_sphere", "rubble_pile", "compress"] = Field(
        "random_gas",
        description="one of random_gas, uniform_sphere, rubble_pile, compress, ring_patch")
    n: int = Field(gt=0, description="a whole number of particles >= 1")
    packing_fraction: float | None = Field(None, gt=0, lt=1, description="a number in (0, 1)")
    temperature: float | None = Field(None, ge=0, description="a number >= 0")
    seed: int = Field(0, ge=0, description="a whole number >= 0")
    melt: int | None = Field(None, ge=0, le=10_000, description="a whole number of collisions "
                             "per particle in [0, 10000] (default 5)")
    shape: Literal["sphere", "ellipsoid"] | None = Field(
        None, description="one of sphere, ellipsoid")
    axes: list[PositiveFloat] | None = Field(
        None, description="three positive semi-axes [a, b, c] (their ratios)")
    bulk_density: PositiveFloat | None = Field(
        None, description="a positive mass per volume of the body")
    spin_period: PositiveFloat | None = Field(None, description="a positive rotation period")
    spin_axis: list[float] | None = Field(None, description="a non-zero 3-vector")
    growth_rate: float | None = Field(None, gt=0, description="a number > 0")
    polydispersity: float | None = Field(None, ge=0, le=0.3, description="a number in [0, 0.3]")
    radii: list[PositiveFloat] | None = Field(
        None, min_length=1, description="a list of positive numbers (multiples of radius)")

    @model_validator(mode="after")
    def _keys_of_kind(self) -> Generate:
        from hsim.compress import resolve_generate  # the compress kind's own keys
        resolve_generate(self)
        if self.kind == "rubble_pile":
            self._check_rubble_pile()
            return self
        for key in ("packing_fraction", "temperature"):
            if getattr(self, key) is None:
                expected = "a number in (0, 1)" if key == "packing_fraction" else "a number >= 0"
                raise SceneError(key, MISSING, f"{expected} (required)")
        for key in _RUBBLE_KEYS:
            if getattr(self, key) is not None:
                raise SceneError(key, getattr(self, key),
                                 f"no {key} for kind {self.kind} (it goes with rubble_pile)")
        if self.melt is None:
            _resolve(self, melt=DEFAULT_MELT)
        return self

    def _check_rubble_pile(self) -> None:
        for key in ("packing_fraction", "temperature", "melt"):
            if getattr(self, key) is not None:
                raise SceneError(key, getattr(self, key),
                                 f"no {key} for kind rubble_pile (the settled pile sets its "
                                 "packing, and it starts at rest)")
        if self.bulk_density is None:
            raise SceneError("bulk_density", MISSING, "a positive mass per volume (required "
                                                      "for kind rubble_pile)")
        shape = self.shape or "sphere"
        if shape == "ellipsoid" and (self.axes is None or len(self.axes) != 3):
            raise SceneError("axes", MISSING if self.axes is None else self.axes,
                             "three positive semi-axes [a, b, c] for shape ellipsoid")
        if shape == "sphere" and self.axes is not None:
            raise SceneError("axes", self.axes, "no axes for shape sphere (or shape: ellipsoid)")
        if self.spin_axis is not None:
            if self.spin_period is None:
                raise SceneError("spin_axis", self.spin_axis, "no spin_axis without spin_period")
            if len(self.spin_axis) != 3 or not any(self.spin_axis):
                raise SceneError("spin_axis", self.spin_axis, "a non-zero 3-vector")
        _resolve(self, shape=shape)
        if self.spin_period is not None and self.spin_axis is None:
            _resolve(self, spin_axis=[0.0, 0.0, 1.0])


DEFAULT_MELT = 5  # collisions per particle of a generated gas's melt
_RUBBLE_KEYS = ("shape", "axes", "bulk_density", "spin_period", "spin_axis")


class RingPatch(_Section):
    """A ring patch in a shearing-sheet box (:mod:`hsim.rings.patch`): radii (the group's
    ``radius``, a number or a size law) drawn until the dynamical ``optical_depth`` τ is met,
    masses from ``surface_density`` Σ or ``particle_density`` ρ_p (exactly one), positions
    uniform without overlap (z Gaussian of width c/Ω in 3D), velocities the shear flow
    ``−(3/2) Ω x ŷ`` plus Gaussian peculiar velocities of ``dispersion`` c per component (in
    units of ⟨R⟩Ω, or ``dispersion_units: absolute``)."""

    kind: Literal["ring_patch"] = Field(description="ring_patch")
    optical_depth: float = Field(gt=0, lt=1, description="a number in (0, 1)")
    surface_density: PositiveFloat | None = Field(None, description="a positive mass per area")
    particle_density: PositiveFloat | None = Field(
        None, description="a positive mass per volume (the spheres' internal density)")
    dispersion: float = Field(1.0, ge=0, description="a number >= 0 (units: dispersion_units)")
    dispersion_units: Literal["R_omega", "absolute"] = Field(
        "R_omega", description="one of R_omega, absolute")
    seed: int = Field(0, ge=0, description="a whole number >= 0")

    def check_density(self, where: str) -> None:
        """Exactly one of ``surface_density`` and ``particle_density``."""
        if self.surface_density is not None and self.particle_density is not None:
            raise SceneError(f"{where}.generate.particle_density", self.particle_density,
                             "no particle_density beside surface_density (one sets the other)")
        if self.surface_density is None and self.particle_density is None:
            raise SceneError(f"{where}.generate.surface_density", MISSING,
                             "a positive surface_density or particle_density (one of them)")


class PlanetesimalDisk(_Section):
    """A heliocentric swarm (:mod:`hsim.disk`) about the scene's ``central_mass`` field: ``n``
    equal planetesimals of ``total_mass/n``, semi-major axes in ``[a_min, a_max]`` from the
    surface density ``Σ ∝ a^−slope``, Rayleigh eccentricities and inclinations of root mean
    squares ``e_rms`` and ``i_rms`` (default ``e_rms/2``; 0 in 2D), radii of ``bulk_density``
    enlarged by ``radius_factor`` f."""

    kind: Literal["planetesimal_disk"] = Field(description="planetesimal_disk")
    n: int = Field(gt=0, description="a whole number of planetesimals >= 1")
    a_min: PositiveFloat = Field(description="a positive semi-major axis (the inner edge)")
    a_max: PositiveFloat = Field(description="a semi-major axis above a_min (the outer edge)")
    slope: float = Field(1.5, description="a finite number p (Σ ∝ a^−p; 1.5: the minimum-mass "
                                          "solar nebula)")
    total_mass: PositiveFloat = Field(description="a positive mass of the whole swarm")
    bulk_density: PositiveFloat = Field(description="a positive mass per volume of a "
                                                    "planetesimal")
    e_rms: float = Field(0.0, ge=0, lt=0.5, description="an rms eccentricity in [0, 0.5)")
    i_rms: float | None = Field(None, ge=0, lt=0.5, description="an rms inclination in radians "
                                                                "in [0, 0.5) (default e_rms/2)")
    radius_factor: float = Field(1.0, ge=1, description="a radius enlargement f >= 1")
    seed: int = Field(0, ge=0, description="a whole number >= 0")

    @model_validator(mode="after")
    def _ordered(self) -> PlanetesimalDisk:
        if self.a_max <= self.a_min:
            raise SceneError("a_max", self.a_max, f"a semi-major axis above a_min ({self.a_min:g})")
        if not math.isfinite(self.slope):
            raise SceneError("slope", self.slope, "a finite number p (Σ ∝ a^−p)")
        if self.i_rms is None:
            _resolve(self, i_rms=self.e_rms / 2)
        return self

    def check_scene(self, where: str, d: int, box: Box, fields: list | None) -> None:
        """An open box in 2D or 3D (no inclinations in 2D) and a ``central_mass`` to orbit."""
        key = f"{where}.generate"
        if box.kind != "open":
            raise SceneError("box.kind", box.kind, f"open ({key}.kind planetesimal_disk orbits "
                                                   "a central mass)")
        if d not in (2, 3):
            raise SceneError(f"{key}.kind", "planetesimal_disk",
                             "random_gas in 1D (planetesimal_disk needs dimension 2 or 3)")
        if d == 2 and self.i_rms:
            raise SceneError(f"{key}.i_rms", self.i_rms, "0 in 2D (the orbits lie in the plane)")
        if not any(f.kind == "central_mass" for f in fields or ()):
            raise SceneError("fields", MISSING if not fields else [f.kind for f in fields],
                             f"a central_mass field ({key}.kind planetesimal_disk takes GM from "
                             "it)")


def _generate_tag(value: Any) -> str:
    """``kind: ring_patch`` goes to :class:`RingPatch`, ``planetesimal_disk`` to
    :class:`PlanetesimalDisk`, anything else to :class:`Generate`.

    (The tags are not identifiers, so error locations never read them as keys.)
    """
    kind = value.get("kind") if isinstance(value, Mapping) else getattr(value, "kind", None)
    if kind == "planetesimal_disk":
        return "planetesimal-disk"
    return "ring-patch" if kind == "ring_patch" else "gas-cloud-pile"


AnyGenerate = Annotated[Annotated[Generate, Tag("gas-cloud-pile")]
                        | Annotated[RingPatch, Tag("ring-patch")]
                        | Annotated[PlanetesimalDisk, Tag("planetesimal-disk")],
                        Discriminator(_generate_tag)]
"""``generate``: a gas or a cloud (:class:`Generate`), a ring patch (:class:`RingPatch`) or a
planetesimal swarm (:class:`PlanetesimalDisk`)."""


class SizeLaw(_Section):
    """A size distribution ``dN/dR ∝ R^−slope`` on ``[min, max]`` (:mod:`hsim.rings.sizes`)."""

    law: Literal["power"] = Field(description="power (dN/dR ∝ R^−slope)")
    min: PositiveFloat = Field(description="a positive radius (the smallest)")
    max: PositiveFloat = Field(description="a positive radius >= min (the largest)")
    slope: float = Field(description="a finite number q (dN/dR ∝ R^−q; about 3 in Saturn's rings)")

    @field_validator("max")
    @classmethod
    def _ordered(cls, value: float, info: ValidationInfo) -> float:
        if "min" in info.data and value < info.data["min"]:
            raise ValueError("max below min")
        return value

    def power_law(self):
        """The :class:`hsim.rings.sizes.PowerLaw` it describes."""
        from hsim.rings.sizes import PowerLaw
        return PowerLaw(self.min, self.max, self.slope)


def _radius_tag(value: Any) -> str:
    """A mapping with ``law`` is a size law; a list is one radius per particle; else a number.

    (The tags are not identifiers, so error locations never read them as keys.)
    """
    if isinstance(value, SizeLaw) or isinstance(value, Mapping) and "law" in value:
        return "size-law"
    return "per-particle" if isinstance(value, list) else "one-number"


Radius = Annotated[Annotated[PositiveFloat, Tag("one-number")]
                   | Annotated[list[PositiveFloat], Tag("per-particle")]
                   | Annotated[SizeLaw, Tag("size-law")],
                   Discriminator(_radius_tag)]
"""``radius``: a number, one per particle, or a size law ``{law: power, min, max, slope}``
(with ``generate.kind ring_patch``)."""


_SPIN_WORDS = ("a finite angular velocity for the group or a list of one per particle: in 3D "
               "a 3-vector [wx, wy, wz], in 2D a number (the spin about z)")


class Particles(_Section):
    """One group of initial particles, from exactly one source: ``position`` + ``velocity``,
    ``generate`` or ``from`` (the last frame of an H5MD file, radii and masses included).

    ``particles`` is one such mapping or a list of them (groups, concatenated in order). Each
    group may move its particles: ``offset`` is added to every position, ``bulk_velocity`` to
    every velocity. ``spin`` gives angular velocities (one for the group, or one per particle:
    3-vectors in 3D, numbers about z in 2D, none in 1D). ``body`` puts the whole group into one
    rigid body of that id (``stick``/``aggregate_bounce``); the group's ``spin`` is then the
    body's: it turns rigidly about the group's centre of mass (:func:`build_particles`).
    """

    position: Rows | None = Field(None, description="a list of N rows of `dimension` numbers")
    velocity: Rows | None = Field(None, description="a list of N rows of `dimension` numbers")
    radius: Radius | None = Field(
        None, description="a positive number, or a list of one per particle")
    mass: PositiveFloat | list[PositiveFloat] | None = Field(
        None, description="a positive number, or a list of one per particle")
    generate: AnyGenerate | None = Field(
        None, description="a mapping such as {n: 1000, packing_fraction: 0.3, temperature: 1.0}")
    from_: str | None = Field(None, alias="from", min_length=1,
                              description="the path of an H5MD file")
    offset: list[float] | None = Field(
        None, description="a list of `dimension` numbers added to every position of the group")
    bulk_velocity: list[float] | None = Field(
        None, description="a list of `dimension` numbers added to every velocity of the group")
    spin: float | list[float] | Rows | None = Field(None, description=_SPIN_WORDS)
    body: int | None = Field(None, ge=0, description="a whole number >= 0: the id of the rigid "
                                                     "body the group's particles form")

    @model_validator(mode="after")
    def _one_source(self) -> Particles:
        sources = [key for key, value in
                   (("position", self.position), ("generate", self.generate), ("from", self.from_))
                   if value is not None]
        if not sources:
            raise SceneError("position", MISSING,
                             "a particle source: position (with velocity), generate or from")
        if len(sources) > 1:
            value = getattr(self, _field_name(sources[1]))
            if isinstance(value, BaseModel):
                value = value.model_dump()
            raise SceneError(sources[1], value,
                             f"only one of position, generate, from (got {', '.join(sources)})")
        if self.velocity is not None and self.position is None:
            raise SceneError("velocity", self.velocity, "no velocity without position")
        if self.position is not None and self.velocity is None:
            raise SceneError("velocity", MISSING,
                             "a list of N rows of `dimension` numbers, one per position row")
        ring = isinstance(self.generate, RingPatch)
        if isinstance(self.radius, SizeLaw) and not ring:
            raise SceneError("radius", self.radius.model_dump(),
                             "a positive number or a list of them (a size law draws radii only "
                             "for generate.kind ring_patch)")
        if ring:
            if self.mass is not None:
                raise SceneError("mass", self.mass, "no mass beside generate.kind ring_patch "
                                                    "(surface_density or particle_density sets it)")
            if isinstance(self.radius, list):
                raise SceneError("radius", self.radius, "a positive number or a size law "
                                                        "beside generate.kind ring_patch")
            _resolve(self, radius=DEFAULT_RADIUS if self.radius is None else self.radius)
        elif self.from_ is not None:
            self._reject_beside("from", "the file has them")
        elif isinstance(self.generate, PlanetesimalDisk):
            self._reject_beside("generate.kind planetesimal_disk",
                                "total_mass, bulk_density and radius_factor set them")
        else:
            if self.generate is not None:
                self._reject_lists_beside_generate()
            if self.generate is not None and self.generate.kind == "rubble_pile":
                if self.mass is not None:
                    raise SceneError("mass", self.mass, "no mass beside generate.kind "
                                     "rubble_pile (generate.bulk_density sets the masses)")
                _resolve(self, radius=DEFAULT_RADIUS if self.radius is None else self.radius)
                return self
            _resolve(self, radius=DEFAULT_RADIUS if self.radius is None else self.radius,
                     mass=DEFAULT_MASS if self.mass is None else self.mass)
        return self

    def _reject_beside(self, source: str, why: str) -> None:
        for key in ("radius", "mass"):
            if getattr(self, key) is not None:
                raise SceneError(key, getattr(self, key), f"no {key} beside {source} ({why})")

    def _reject_lists_beside_generate(self) -> None:
        for key in ("radius", "mass"):
            if isinstance(getattr(self, key), list):
                raise SceneError(key, getattr(self, key),
                                 "a single positive number beside generate (equal spheres)")

    def max_radius(self) -> float | None:
        """The largest radius, or None when the radii are in a file."""
        if self.radius is None:
            return None
        if isinstance(self.radius, SizeLaw):
            return self.radius.max
        return max(self.radius) if isinstance(self.radius, list) else self.radius

    def min_radius(self) -> float | None:
        """The smallest radius, or None when the radii are in a file."""
        if self.radius is None:
            return None
        if isinstance(self.radius, SizeLaw):
            return self.radius.min
        return min(self.radius) if isinstance(self.radius, list) else self.radius

    def check_dimension(self, where: str, d: int) -> None:
        """``offset``, ``bulk_velocity`` and the form of ``spin`` against the dimension, and a
        single spin beside ``body`` (the number of per-particle spins is checked with the
        arrays)."""
        for key in ("offset", "bulk_velocity"):
            value = getattr(self, key)
            if value is not None and len(value) != d:
                raise SceneError(f"{where}.{key}", value,
                                 f"a list of {counted(d, 'number')} (dimension: {d})")
        spin = self.spin
        if spin is None:
            return
        if d == 1:
            raise SceneError(f"{where}.spin", spin,
                             "no spin in 1D (a sphere on a line has no plane to turn in)")
        rows = isinstance(spin, list) and bool(spin) and isinstance(spin[0], list)
        if d == 2 and rows:
            raise SceneError(f"{where}.spin[0]", spin[0],
                             "a number in 2D: the spin about z (spin is a number for the group, "
                             "or a list of one number per particle)")
        if d == 3 and not rows:
            if not isinstance(spin, list):
                raise SceneError(f"{where}.spin", spin,
                                 "a 3-vector [wx, wy, wz] in 3D (or a list of one per particle)")
            if len(spin) != 3:
                raise SceneError(f"{where}.spin", spin,
                                 f"a 3-vector [wx, wy, wz] in 3D (got {len(spin)} numbers), or "
                                 "a list of one 3-vector per particle")
        if d == 3 and rows:
            bad = next((i for i, row in enumerate(spin) if len(row) != 3), None)
            if bad is not None:
                raise SceneError(f"{where}.spin[{bad}]", spin[bad],
                                 "a 3-vector [wx, wy, wz] per particle in 3D")
        if self.body is not None and (rows or d == 2 and isinstance(spin, list)):
            raise SceneError(f"{where}.spin", spin,
                             "one angular velocity for the group beside body (a rigid body "
                             f"turns as one: {'a 3-vector' if d == 3 else 'a number'})")


def _field_name(key: str) -> str:
    return "from_" if key == "from" else key


# --- run and output ----------------------------------------------------------------------


class Run(_Section):
    """When to stop (``until`` a time, after ``max_events``, or whichever comes first)."""

    until: float | None = Field(None, gt=0, description="a positive end time")
    max_events: int | None = Field(None, gt=0, description="a whole number of events >= 1")
    seed: int = Field(0, ge=0, description="a whole number >= 0")

    @model_validator(mode="after")
    def _has_end(self) -> Run:
        if self.until is None and self.max_events is None:
            raise SceneError("until", MISSING,
                             "a positive end time (run needs until, max_events or both)")
        return self


class Output(_Section):
    """Trajectory file: a frame every ``every`` time units, a checkpoint every
    ``checkpoint_every`` (default ``run.until / 10``, or ``10 * every`` without ``until``).
    """

    path: str = Field(min_length=1, description="a file path")
    every: float = Field(gt=0, description="a positive time between frames")
    checkpoint_every: float | None = Field(
        None, gt=0, description="a positive time between checkpoints")


# --- gravity -----------------------------------------------------------------------------


class GravityStep(_Section):
    """An adaptive kick step: ``eta`` times the dynamical time ``1/√(G ρ_max)``, per kick."""

    eta: float = Field(gt=0, description="a positive fraction of the dynamical time")


class Gravity(_Section):
    """Self-gravity by kick–drift–kick leapfrog between events (docs/theory.md §7).

    Kicks of ``dt`` (a time, or ``{eta: ...}``) from Barnes–Hut (``tree``, opening angle
    ``theta``) or direct summation; collisions stay exact during each drift. ``contacts: rest``
    lets resting contacts take up each half-kick (:mod:`hsim.contacts`, sphere engine). In a
    shearing sheet the sum runs over ``ghosts`` rings of shear-shifted copies of the box, with the
    pull of the sheet beyond them if ``background`` (:class:`hsim.gravity.sheet.SheetGravityTerm`).
    """

    G: float = Field(1.0, gt=0, description="a positive gravitational constant")
    method: Literal["tree", "direct"] = Field("tree", description="one of tree, direct")
    theta: float = Field(0.5, gt=0, le=1.5, description="an opening angle in (0, 1.5]")
    dt: PositiveFloat | GravityStep = Field(
        description="a positive kick step, or {eta: 0.03} (a fraction of the dynamical time)")
    ghosts: int | None = Field(
        None, ge=1, description="a whole number >= 1 of shear-shifted ghost boxes on each side "
                                "(a shearing sheet's self-gravity)")
    contacts: Literal["none", "rest"] = Field(
        "none", description="none, or rest (resting contacts take up the kick, hsim.contacts: "
                            "sphere engine, no shearing sheet)")
    background: bool | None = Field(
        None, description="true or false: add the pull of the sheet beyond the ghost boxes, "
                          "smoothed to its mean density (a shearing sheet's self-gravity)")


# --- inelastic collapse ------------------------------------------------------------------


class Collapse(_Section):
    """Inelastic collapse: detect it, and stop, raise or regularise (:mod:`hsim.collapse`).

    ``detect`` defaults to on for inelastic models (off for elastic ones, which cannot
    collapse). A collapse is ``burst`` consecutive *degenerate* collisions of one particle: each
    within ``window`` of its previous one (default ``1e-9 σ_min/v_rms`` of the initial state),
    after closing a gap below ``gap_floor`` times ``|x|_∞ + σ`` since then (round-off gaps), or
    with a normal approach speed below ``speed_floor`` times the pair's speeds. ``action``:
    ``stop`` ends the run with status ``collapsed``, ``error`` raises, ``tc`` applies the TC
    model from the start: a collision is elastic if either partner collided less than ``tc``
    before (Luding & McNamara 1998) or, pkdgrav's variant, travelled less than ``min_travel``
    radii since its last collision. Detection stays on under ``tc`` as a safety net.
    """

    detect: bool | None = Field(None, description="true or false")
    action: Literal["stop", "tc", "error"] = Field("stop", description="one of stop, tc, error")
    tc: float | None = Field(None, gt=0, description="a positive time")
    min_travel: float | None = Field(None, gt=0, description="a positive number of radii")
    burst: int = Field(10, ge=2, description="a whole number of collisions >= 2")
    window: float | None = Field(None, ge=0, description="a time >= 0")
    speed_floor: float = Field(1e-9, ge=0, lt=1, description="a number in [0, 1)")
    gap_floor: float = Field(1e-12, ge=0, lt=1, description="a number in [0, 1)")

    @model_validator(mode="after")
    def _tc_fits_action(self) -> Collapse:
        regularised = self.tc is not None or self.min_travel is not None
        if self.action == "tc" and not regularised:
            raise SceneError("tc", MISSING,
                             "a positive time tc and/or min_travel (a number of radii) for action tc")
        if self.action != "tc" and regularised:
            key = "tc" if self.tc is not None else "min_travel"
            raise SceneError(key, getattr(self, key), f"no {key} unless action is tc")
        return self


def _check_ring_patch(box: Box, d: int, where: str) -> None:
    """A ring patch lives in a shearing sheet (its Ω and size), in 2D or 3D."""
    if box.kind != "shearing_sheet":
        raise SceneError("box.kind", box.kind,
                         f"shearing_sheet ({where}.generate.kind ring_patch is a patch of the "
                         "sheet: it takes Ω and the size from the box)")
    if d not in (2, 3):
        raise SceneError(f"{where}.generate.kind", "ring_patch",
                         "random_gas in 1D (ring_patch needs dimension 2 or 3)")


def collapse_by_default(collisions: Any) -> bool:
    """Detection is on by default for every model that can lose energy (all but e = 1).

    Not for merging spheres: a pair approaching slower than its escape speed merges (with
    ``merge: always`` every pair does), so the bounces of a collapse, whose speeds go to zero,
    cannot happen.
    """
    if isinstance(collisions, (Elastic, Merge, Outcome, Stick, AggregateBounce)):
        return False  # (the body engine of aggregates has no collapse rule)
    return getattr(collisions, "e", None) != 1


# --- scene -------------------------------------------------------------------------------


def _groups_tag(value: Any) -> str:
    """A list of groups goes to the list member, anything else to the single group.

    (The tags are not identifiers, so error locations never read them as keys.)
    """
    return "list-of-groups" if isinstance(value, list) else "one-group"


ParticleGroups = Annotated[Annotated[Particles, Tag("one-group")]
                           | Annotated[list[Particles], Tag("list-of-groups")],
                           Discriminator(_groups_tag)]
"""``particles``: one group (a mapping) or a list of groups."""

OPTIONAL_SECTIONS = ("name", "engine", "box", "collisions", "output", "collapse", "gravity",
                     "fields", "detection")
"""Top-level keys that may be absent; ``null`` means the same: the default (or none)."""

_SPIN_MODELS = (Rough, Merge, Outcome, Stick, AggregateBounce, UserCollision)
_BODY_MODELS = (Stick, AggregateBounce)


class Scene(_Section):
    """A whole scene (see the module docstring for the YAML form)."""

    name: str | None = Field(None, description="a text label")
    dimension: int = Field(ge=1, le=3, description="one of 1, 2, 3")  # int: Literal takes True
    engine: Literal["fast", "reference"] = Field("fast", description="one of fast, reference")
    box: Box = Field(default_factory=Box,
                     description="a mapping such as {kind: periodic, size: [10.0, 10.0]}")
    particles: ParticleGroups = Field(
        description="a mapping with position and velocity, generate or from, or a list of "
                    "such mappings (groups)")
    collisions: Collisions = Field(default_factory=Elastic,
                                   description="a mapping such as {model: restitution, e: 0.5}")
    run: Run = Field(description="a mapping such as {until: 10.0}")
    output: Output | None = Field(None, description="a mapping such as {path: out.h5, every: 0.1}")
    collapse: Collapse = Field(default_factory=Collapse,
                               description="a mapping such as {action: tc, tc: 1e-6}")
    gravity: Gravity | None = Field(None,
                                    description="a mapping such as {G: 1.0, method: tree, dt: 0.01}")
    fields: Fields = Field(None, description="a list of fields such as [{kind: uniform, g: [0, -1]}]")
    detection: Detection | None = Field(
        None, description="foresight or hindsight, or a mapping such as {method: hindsight}")

    @field_validator("detection", mode="before")
    @classmethod
    def _detection_word(cls, value: Any) -> Any:
        """``detection: hindsight`` is ``{method: hindsight}`` (:mod:`hsim.scene.detection`)."""
        return detection_of(value)

    @model_validator(mode="before")
    @classmethod
    def _null_is_absent(cls, data: Any) -> Any:
        """An optional section set to null is absent: its default applies (one rule for all)."""
        if isinstance(data, Mapping):
            return {key: value for key, value in data.items()
                    if not (value is None and key in OPTIONAL_SECTIONS)}
        return data

    @property
    def groups(self) -> list[Particles]:
        """The particle groups in order (one for a single ``particles`` mapping)."""
        return list(self.particles) if isinstance(self.particles, list) else [self.particles]

    def group_key(self, index: int) -> str:
        """The key path of group ``index``: ``particles``, or ``particles[index]`` in a list."""
        return f"particles[{index}]" if isinstance(self.particles, list) else "particles"

    @model_validator(mode="after")
    def _consistent(self) -> Scene:
        if isinstance(self.particles, list) and not self.particles:
            raise SceneError("particles", [], "a mapping, or a list of at least one group")
        resolve_collisions(self.collisions, self.dimension)
        self._check_groups()
        self._resolve_box()
        if self.collapse.detect is None:
            _resolve(self.collapse, detect=collapse_by_default(self.collisions))
        if self.box.kind == "shearing_sheet":
            if self.gravity is not None and self.gravity.contacts == "rest":
                raise SceneError("gravity.contacts", "rest", "none in a shearing_sheet box "
                                 "(resting contacts across its periodic edges are not found)")
            self._check_sheet()
        elif self.gravity is not None and self.gravity.ghosts is not None:
            raise SceneError("gravity.ghosts", self.gravity.ghosts,
                             "no ghosts unless box.kind is shearing_sheet")
        elif self.gravity is not None and self.gravity.background is not None:
            raise SceneError("gravity.background", self.gravity.background,
                             "no background unless box.kind is shearing_sheet")
        if self.gravity is not None and self.box.kind != "shearing_sheet":
            if self.box.kind == "periodic":
                raise SceneError("gravity", self.gravity.model_dump(),
                                 "no gravity in a periodic box (open or walls; periodic "
                                 "self-gravity needs Ewald sums, which hsim does not do)")
            if self.dimension == 1:
                raise SceneError("gravity", self.gravity.model_dump(),
                                 "no gravity in 1D (dimension 2 or 3)")
        if isinstance(self.collisions, Merge):
            self._check_merge()
        if isinstance(self.collisions, Outcome):
            check_outcome(self.collisions, self.dimension, self.gravity, self.box.kind)
        largest = self._radius_extent()[0]
        if self.box.kind == "periodic" and largest is not None:
            check_periodic_box(self.box.size, largest, self.engine)
        check_detection(self)
        if self.output is not None and self.output.checkpoint_every is None:
            every = self.run.until / 10 if self.run.until is not None else 10 * self.output.every
            _resolve(self.output, checkpoint_every=every)
        return self

    def _check_groups(self) -> None:
        """Per group: vectors of the dimension; spins and bodies only for models that use
        them; distinct body ids; a random gas only on its own (it fills the whole box)."""
        model = self.collisions.model
        bodies: dict[int, int] = {}
        groups = self.groups
        for k, group in enumerate(groups):
            where = self.group_key(k)
            group.check_dimension(where, self.dimension)
            if group.spin is not None and not isinstance(self.collisions, _SPIN_MODELS):
                raise SceneError(f"{where}.spin", group.spin,
                                 f"no spin for collisions.model {model} (smooth spheres neither "
                                 "use nor change spin, so it would be ignored): spin goes with "
                                 "rough, merge, stick, aggregate_bounce or user")
            if group.body is not None:
                if not isinstance(self.collisions, _BODY_MODELS + (Outcome,)):
                    raise SceneError(f"{where}.body", group.body,
                                     f"no body for collisions.model {model}: rigid bodies go "
                                     "with stick, aggregate_bounce or outcome")
                if group.body in bodies:
                    other = self.group_key(bodies[group.body])
                    raise SceneError(f"{where}.body", group.body,
                                     f"a body id no other group has ({other} has "
                                     f"{group.body}): one group per body")
                bodies[group.body] = k
            generate = group.generate
            if generate is not None and generate.kind == "ring_patch" and len(groups) > 1:
                raise SceneError(f"{where}.generate.kind", "ring_patch",
                                 "ring_patch as the only group (a ring patch fills the whole "
                                 "shearing sheet)")
            if (generate is not None and generate.kind in ("random_gas", "compress")
                    and len(groups) > 1):
                what = "a random gas" if generate.kind == "random_gas" else "a compressed gas"
                raise SceneError(f"{where}.generate.kind", generate.kind,
                                 f"uniform_sphere, or {generate.kind} as the only group ({what} "
                                 "fills the whole box and sets its size, so no group fits beside "
                                 "it)")

    def _radius_extent(self) -> tuple[float | None, float | None]:
        """The largest and smallest radius the scene states (None if all are in files)."""
        largest = [r for g in self.groups if (r := g.max_radius()) is not None]
        smallest = [r for g in self.groups if (r := g.min_radius()) is not None]
        return (max(largest) if largest else None, min(smallest) if smallest else None)

    def _check_sheet(self) -> None:
        """A shearing sheet: 2D or 3D, spheres that collide (no merging, no bodies), a random
        gas only in 2D, a z extent only in 3D, a box of at least
        :data:`~hsim.scene.limits.SHEET_MIN_DIAMETERS` largest diameters; with gravity, its
        ghost boxes named (``gravity.ghosts``) and z open."""
        box = self.box
        if self.dimension == 1:
            raise SceneError("box.kind", box.kind, "open, periodic or walls in 1D (a shearing "
                                                   "sheet has dimension 2 or 3)")
        if self.dimension == 2 and box.z != "open":
            raise SceneError("box.z", box.z, "open (or absent) in 2D: the sheet is a monolayer")
        if isinstance(self.collisions, (Merge, Stick, AggregateBounce)):
            raise SceneError("collisions.model", self.collisions.model,
                             "elastic, restitution, rough or user in a shearing sheet")
        if self.gravity is not None:
            if self.gravity.ghosts is None:
                raise SceneError("gravity.ghosts", MISSING,
                                 "a whole number >= 1 of ghost boxes (required for gravity in a "
                                 "shearing sheet)")
            if box.z != "open":
                raise SceneError("box.z", box.z,
                                 "open (or absent) for gravity in a shearing sheet (the ghost "
                                 "boxes are copies in x and y only)")
        largest = self._radius_extent()[0]
        if box.size is not None and largest is not None:
            check_sheet_box(box.size, box.z, largest)

    def _check_merge(self) -> None:
        """Merging needs room (no walls) and, for the escape criterion, a ``G``."""
        if self.box.kind == "walls":
            raise SceneError("box.kind", "walls", "open or periodic (collisions.model merge: a "
                                                  "merged sphere could cross a wall)")
        if self.collisions.merge == "escape" and self.gravity is None:
            raise SceneError("collisions.merge", "escape",
                             "always, or a gravity section (the escape speed needs G)")
        if isinstance(self.collisions.e, BaseModel):
            raise SceneError("collisions.e", self.collisions.e.model_dump(),
                             "a number in [0, 1] (merge bounces with a constant restitution)")

    def _resolve_box(self) -> None:
        """The box for the combined groups: a random gas (the only group) sets its size; a
        uniform sphere needs an open box; otherwise a bounded box needs its size."""
        box, d = self.box, self.dimension
        gas = None
        for k, group in enumerate(self.groups):
            generate, where = group.generate, self.group_key(k)
            if generate is None:
                continue
            if isinstance(generate, RingPatch):
                generate.check_density(where)
                _check_ring_patch(box, d, where)
                continue
            if isinstance(generate, PlanetesimalDisk):
                generate.check_scene(where, d, box, self.fields)
                continue
            check_generate(generate, group.radius, group.mass, where)
            if generate.kind in ("random_gas", "compress"):
                gas = (generate, group.radius, where)
                continue
            if box.kind != "open":
                what = ("an open cloud" if generate.kind == "uniform_sphere"
                        else "a body held by its own gravity")
                raise SceneError("box.kind", box.kind,
                                 f"open ({where}.generate.kind {generate.kind} is {what})")
            if generate.kind == "rubble_pile" and d != 3:
                raise SceneError(f"{where}.generate.kind", generate.kind,
                                 f"{'random_gas' if d == 1 else 'random_gas or uniform_sphere'} "
                                 f"in {d}D (rubble_pile is 3D)")
            if d == 1:
                raise SceneError(f"{where}.generate.kind", generate.kind,
                                 "random_gas in 1D (uniform_sphere needs dimension 2 or 3)")
        if gas is not None and box.kind == "open":
            raise SceneError("box.kind", box.kind,
                             f"periodic or walls ({gas[2]}.generate needs a bounded box)")
        if box.kind == "open":
            return
        if box.kind == "shearing_sheet":
            self._resolve_sheet_box(gas)
            return
        if box.size is not None and len(box.size) != d:
            raise SceneError("box.size", box.size,
                             f"a list of {counted(d, 'positive side length')} (one per dimension)")
        if box.size is not None:
            check_box_holds_spheres(box.size, box.kind, *self._radius_extent(), self.engine)
        if gas is not None and gas[0].kind == "compress":
            from hsim.compress import scene_box
            _resolve(box, size=scene_box(gas[0], gas[1], d, box.kind, box.size, gas[2]).tolist())
        elif gas is not None:
            size = generated_box(gas[0], gas[1], d, box.size, gas[2])
            _resolve(box, size=size.tolist())
        elif box.size is None:
            raise SceneError("box.size", MISSING, f"a list of {counted(d, 'positive side length')} "
                                                  f"(required for a {box.kind} box)")
        if box.kind == "walls" and box.e is None:
            _resolve(box, e=restitution_of(self.collisions))

    def _resolve_sheet_box(self, gas) -> None:
        """The sheet's ``[Lx, Ly]``: given, or (a 2D random gas) derived from its φ."""
        box = self.box
        if box.size is not None and len(box.size) != 2:
            raise SceneError("box.size", box.size, "[Lx, Ly]: the radial and azimuthal edges "
                                                   "of a shearing sheet")
        if gas is not None:
            if self.dimension != 2:
                raise SceneError(f"{gas[2]}.generate.kind", "random_gas",
                                 "explicit particles or a file in a 3D shearing sheet (the "
                                 "random gas fills a 2D sheet only)")
            size = generated_box(gas[0], gas[1], 2, box.size, gas[2])
            _resolve(box, size=size.tolist())
        elif box.size is None:
            raise SceneError("box.size", MISSING, "[Lx, Ly] (required for a shearing sheet)")

    def to_dict(self) -> dict[str, Any]:
        """The fully resolved scene as plain data; ``load_scene(scene.to_dict()) == scene``."""
        return self.model_dump(mode="python", by_alias=True, exclude_none=True)

    def to_yaml(self) -> str:
        """The fully resolved scene as YAML text (the form ``load_scene`` reads)."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None)
