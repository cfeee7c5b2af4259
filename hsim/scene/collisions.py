"""The ``collisions`` section: one model per member, chosen by ``model``.

``elastic`` (default), ``restitution`` and ``rough`` (smooth or rough spheres, with a constant
``e`` or a law ``e(v_n)``: :class:`PowerLaw`, :class:`Viscoelastic`), ``user`` (a kernel of
one's own), ``merge`` (spheres that merge on contact), ``outcome`` (merging, bouncing or
fragmenting by a collision law, :mod:`hsim.laws`), and the rigid-aggregate models ``stick``
and ``aggregate_bounce`` of the body engine (:mod:`hsim.aggregates`). The rules that need the
rest of the scene (the dimension, the default wall restitution) are functions here, called by
:class:`hsim.scene.Scene`.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, field_validator

from hsim.errors import MISSING, SceneError

from .section import _resolve, _Section


class Elastic(_Section):
    """Elastic collisions of smooth spheres (e = 1)."""

    model: Literal["elastic"] = "elastic"


_E_WORDS = ("a number in [0, 1], or a law such as {law: power, v_c: 0.0077, exponent: -0.234} "
            "or {law: viscoelastic, v_star: 1.0}")
_LAW_WORDS = "one of power, viscoelastic"


class PowerLaw(_Section):
    """Bridges, Hatzes & Lin (1984): ``e(v_n) = (v_n/v_c)^exponent`` above ``v_c``, ``1`` below.

    Planetary-ring ice: ``v_c = 0.0077 cm/s`` (in the scene's units), ``exponent = −0.234``.
    """

    law: Literal["power"] = Field("power", description=_LAW_WORDS)
    v_c: float = Field(gt=0, description="a positive speed below which e = 1")
    exponent: float = Field(-0.234, lt=0, description="a negative number (Bridges' ice: -0.234)")


class Viscoelastic(_Section):
    """Viscoelastic spheres (Brilliantov et al. 1996; Schwager & Pöschel 1998, PRE 57, 650).

    ``e(v_n) = 1 − C1 x + C2 x²`` with ``x = (v_n/v_star)^(1/5)``, ``C1 = 1.15344`` and
    ``C2 = (3/5) C1² = 0.79826``, so ``1 − e ∝ v_n^(1/5)`` at small speed. In material terms
    ``v_star = (A κ^(2/5))^(−5)`` (``A``: dissipative constant; ``κ = (3/2)^(3/2) Y √R_eff /
    (m_eff (1 − ν²))``). The two-term series holds for ``v_n ≪ v_star``; past its minimum
    (``e = 7/12`` at ``v_n ≈ 0.196 v_star``) ``e`` is held at ``7/12``
    (:func:`hsim.resolvers.normal_restitution`).
    """

    law: Literal["viscoelastic"] = Field("viscoelastic", description=_LAW_WORDS)
    v_star: float = Field(gt=0, description="a positive speed scale v_star")


class _UnknownLaw(BaseModel):
    """Where a mapping without a known ``law`` goes, so its error names ``e.law`` (never valid)."""

    model_config = ConfigDict(extra="allow")
    law: Any = Field(description=_LAW_WORDS)

    @field_validator("law")
    @classmethod
    def _unknown(cls, value: Any) -> Any:
        raise ValueError(_LAW_WORDS)


def _law_tag(value: Any) -> str:
    """Which member of :data:`Coefficient` a value is meant for: a law by its ``law`` key, a
    mapping without a known law to :class:`_UnknownLaw`, anything else to the number.
    """
    if isinstance(value, (PowerLaw, Viscoelastic)):
        return value.law
    if isinstance(value, Mapping):
        law = value.get("law")
        return law if law in ("power", "viscoelastic") else "unknown-law"
    return "number"


Coefficient = Annotated[
    Annotated[float, Field(ge=0, le=1), Tag("number")] | Annotated[PowerLaw, Tag("power")]
    | Annotated[Viscoelastic, Tag("viscoelastic")] | Annotated[_UnknownLaw, Tag("unknown-law")],
    Discriminator(_law_tag)]
"""A restitution coefficient: a number in [0, 1] or a law ``e(v_n)``."""


class Restitution(_Section):
    """Smooth spheres with a normal coefficient of restitution ``e``: a number, or a law ``e(v_n)``
    (:class:`PowerLaw`, :class:`Viscoelastic`). ``min_speed``: a collision whose normal approach
    speed is below it is elastic (pkdgrav's floor for resting contacts; also for ``rough``).
    """

    model: Literal["restitution"] = "restitution"
    e: Coefficient = Field(description=_E_WORDS)
    min_speed: float | None = Field(
        None, gt=0, description="a positive speed below which collisions are elastic (pkdgrav)")


class Rough(_Section):
    """Rough spinning spheres (:class:`hsim.resolvers.Rough`, docs/theory.md §2), with exactly one
    tangential convention:

    - ``beta`` (Walton): ``u_t' = −β u_t``, ``−1`` smooth, ``+1`` perfectly rough;
    - ``e_t`` (pkdgrav, Richardson 1994): ``u_t' = e_t u_t``, i.e. ``β = −e_t``;
    - ``mu`` and ``beta0`` (Coulomb-limited Walton):
      ``β = min(β0, −1 + μ (1 + e)(1 + 1/q)|u_n|/|u_t|)``.

    ``e`` is the normal restitution (a number or a law, as for ``restitution``);
    ``inertia_factor`` is ``q`` in ``I = q m R²``, by default 2/5 (solid spheres) in 3D and 1/2
    (solid disks) in 2D. There is no rough model in 1D. Walls stay smooth (``box.e``).
    """

    model: Literal["rough"] = "rough"
    e: Coefficient = Field(description=_E_WORDS)
    beta: float | None = Field(None, ge=-1, le=1,
                               description="a number in [-1, 1] (Walton: u_t' = -beta u_t)")
    e_t: float | None = Field(None, ge=-1, le=1,
                              description="a number in [-1, 1] (pkdgrav: u_t' = e_t u_t)")
    mu: float | None = Field(None, ge=0, description="a friction coefficient >= 0")
    beta0: float | None = Field(None, ge=-1, le=1,
                                description="a number in [-1, 1] (Walton's beta below the "
                                            "Coulomb limit)")
    inertia_factor: float | None = Field(
        None, gt=0, le=1, description="a number in (0, 1]: q in I = q m R² (default 2/5 in 3D, "
                                      "1/2 in 2D)")
    min_speed: float | None = Field(
        None, gt=0, description="a positive speed below which collisions are elastic (pkdgrav)")


class UserCollision(_Section):
    """A user collision kernel ``"package.module:function"`` with numeric ``params``."""

    model: Literal["user"] = "user"
    kernel: str = Field(pattern=r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$",
                        description='a kernel named "package.module:function"')
    params: list[float] = Field(default_factory=list, description="a list of numbers")


class Merge(_Section):
    """Spheres that merge on contact (pkdgrav's perfect merging; Richardson et al. 2000).

    A pair merges when its impact speed ``|v_j − v_i|`` is below the mutual escape speed
    ``√(2G(m_i + m_j)/(R_i + R_j))`` (``G`` from the ``gravity`` section), or at every contact
    with ``merge: always``; otherwise it bounces with restitution ``e``. The merged sphere sits
    at the centre of mass with the summed mass and volume (area in 2D, length in 1D), the
    centre-of-mass velocity and, as spin, the pair's total angular momentum about that centre
    (``I = q m R²``, ``inertia_factor`` q as for ``rough``). Should it overlap a neighbour, that
    one joins the merger too, until nothing overlaps. Open and periodic boxes only.
    """

    model: Literal["merge"] = "merge"
    e: Coefficient = Field(0.0, description=_E_WORDS)
    merge: Literal["escape", "always"] = Field(
        "escape", description="one of escape (below the mutual escape speed), always")
    inertia_factor: float | None = Field(
        None, gt=0, le=1, description="a number in (0, 1]: q in I = q m R² (default 2/5 in 3D, "
                                      "1/2 in 2D)")


class Outcome(_Section):
    """Collisions decided by an outcome law (:mod:`hsim.laws`; docs/guide/collisions.md).

    Every contact stops the event loop; the law chooses, from the impact speed, the impact
    parameter, the masses and the radii, whether the pair merges, bounces, or breaks into a
    largest remnant, a second remnant and power-law fragments (:class:`hsim.outcome.Fragmentation`).
    Pieces below ``min_fragment_mass`` join a debris reservoir (mass and momentum reported).

    - ``law: leinhardt_stewart`` (Leinhardt & Stewart 2012): ``c_star``, ``mu_bar``, ``eta``,
      ``rho1`` (1 g cm⁻³ in the scene's units); needs a ``gravity`` section;
    - ``law: threshold``: ``q_bounce < q_crater < q_fragment`` (thresholds of the reduced specific
      impact energy ``Q_R``), with the bounce's ``e`` and ``e_t``.

    Both: ``fragment_slope`` (β of ``N(>D) ∝ D^−β``), ``max_fragments``, ``ejection`` (fragments
    leave at this multiple of their mutual escape speed) or ``ejection_speed`` (a set speed;
    needed without gravity), ``inertia_factor`` and ``max_particles`` (the most bodies a run may
    ever have, originals and pieces; default four times the initial count).

    ``rigid: true`` (implied by ``particles[*].body``) runs on the rigid-body engine
    (:mod:`hsim.aggregates.outcomes`): merging bodies stick into rigid aggregates, bouncing ones
    take the aggregate impulse law, fragmenting ones become single-sphere pieces.
    """

    model: Literal["outcome"] = "outcome"
    law: Literal["leinhardt_stewart", "threshold"] = Field(
        description="one of leinhardt_stewart, threshold")
    min_fragment_mass: float = Field(gt=0, description="a positive mass: lighter pieces are "
                                                       "debris")
    fragment_slope: float = Field(2.85, gt=0, lt=3, description="a number in (0, 3): beta of "
                                                                "N(>D) ~ D^-beta")
    max_fragments: int = Field(8, ge=0, le=1000, description="a whole number in [0, 1000]")
    ejection: float = Field(1.1, ge=1, description="a number >= 1: the fragments' speed in "
                                                   "mutual escape speeds")
    ejection_speed: float | None = Field(None, gt=0, description="a positive speed")
    c_star: float = Field(1.9, gt=0, description="a positive number (LS2012 c*)")
    mu_bar: float = Field(0.36, gt=0, lt=1, description="a number in (0, 1) (LS2012 mu-bar)")
    eta: float = Field(-1.5, lt=0, description="a negative number (LS2012 Eq. 44)")
    rho1: float = Field(1.0, gt=0, description="a positive density: 1 g/cm^3 in the scene's "
                                               "units")
    q_bounce: float | None = Field(None, ge=0, description="a specific energy >= 0")
    q_crater: float | None = Field(None, ge=0, description="a specific energy >= 0")
    q_fragment: float | None = Field(None, ge=0, description="a specific energy >= 0")
    e: float = Field(0.5, ge=0, le=1, description="a number in [0, 1]")
    e_t: float = Field(1.0, ge=-1, le=1, description="a number in [-1, 1] (pkdgrav: "
                                                     "u_t' = e_t u_t)")
    inertia_factor: float | None = Field(
        None, gt=0, le=1, description="a number in (0, 1]: q in I = q m R² (default 2/5 in 3D, "
                                      "1/2 in 2D)")
    max_particles: int | None = Field(None, ge=2, description="a whole number >= 2")
    rigid: bool = Field(False, description="true or false: run on the rigid-body engine, "
                                           "where merging bodies stick into rigid aggregates")


_THRESHOLDS = ("q_bounce", "q_crater", "q_fragment")


def check_outcome(c: Outcome, dimension: int, gravity: Any, box_kind: str) -> None:
    """Rules of the ``outcome`` model that need the rest of the scene (raises with the key)."""
    if dimension == 1:
        raise SceneError("collisions.model", "outcome",
                         "dimension 2 or 3 (fragments are placed around the impact)")
    if box_kind == "walls":
        raise SceneError("box.kind", "walls", "open or periodic (collisions.model outcome: a "
                                              "remnant could cross a wall)")
    if c.law == "threshold":
        for key in _THRESHOLDS:
            if getattr(c, key) is None:
                raise SceneError(f"collisions.{key}", MISSING,
                                 "a specific energy >= 0 (law threshold needs q_bounce < "
                                 "q_crater < q_fragment)")
        for low, high in zip(_THRESHOLDS, _THRESHOLDS[1:]):
            if not getattr(c, low) < getattr(c, high):
                raise SceneError(f"collisions.{high}", getattr(c, high),
                                 f"a specific energy above {low} = {getattr(c, low)!r} "
                                 "(q_bounce < q_crater < q_fragment)")
        if gravity is None and c.ejection_speed is None:
            raise SceneError("collisions.ejection_speed", MISSING,
                             "a positive speed (without gravity there is no escape speed to "
                             "set the fragments' speed)")
        return
    for key in _THRESHOLDS:
        if getattr(c, key) is not None:
            raise SceneError(f"collisions.{key}", getattr(c, key),
                             "no thresholds with law leinhardt_stewart (they go with law "
                             "threshold)")
    if gravity is None:
        raise SceneError("collisions.law", "leinhardt_stewart",
                         "a gravity section beside it (Q*_RD scales with G), or law threshold")


def check_min_fragment_mass(c: Outcome, mass) -> None:
    """The minimum fragment mass may not exceed the lightest initial particle."""
    smallest = float(min(mass)) if len(mass) else float("inf")
    if c.min_fragment_mass > smallest:
        raise SceneError("collisions.min_fragment_mass", c.min_fragment_mass,
                         f"at most the lightest particle's mass {smallest!r}")


# --- rigid aggregates (the body engine, hsim.aggregates) -------------------------------


class Stick(_Section):
    """Bodies stick at first contact into rigid aggregates (Richardson 1995; docs/theory.md §6):
    mass, momentum and angular momentum are conserved, the lost kinetic energy is dissipated.

    With ``stick_below`` (a speed) a contact sticks only when its normal approach speed at the
    contact point is below it, and bounces with restitution ``e`` otherwise. ``inertia_factor``:
    ``q`` of a member sphere's own ``I = q m r²`` (default 2/5 in 3D, 1/2 in 2D).
    """

    model: Literal["stick"] = "stick"
    stick_below: float | None = Field(
        None, gt=0, description="a positive speed: stick below it, bounce with e above it")
    e: float | None = Field(
        None, ge=0, le=1, validate_default=True,
        description="a number in [0, 1] beside stick_below (the restitution of contacts at or "
                    "above it), and no e without stick_below")
    inertia_factor: float | None = Field(
        None, gt=0, le=1, description="a number in (0, 1]: q in I = q m r² of a member sphere")

    @field_validator("e")
    @classmethod
    def _e_with_stick_below(cls, e: float | None, info: Any) -> float | None:
        if (e is None) != (info.data.get("stick_below") is None):
            raise ValueError("e goes with stick_below")
        return e


class AggregateBounce(_Section):
    """Rigid bodies bounce with the impulse law that uses each body's inverse inertia tensor
    (docs/theory.md §6; :func:`hsim.aggregates.contact.bounce`): normal restitution ``e`` and,
    optionally, the rough law with tangential restitution ``e_t`` (pkdgrav convention).
    """

    model: Literal["aggregate_bounce"] = "aggregate_bounce"
    e: float = Field(ge=0, le=1, description="a number in [0, 1]")
    e_t: float | None = Field(None, ge=-1, le=1,
                              description="a number in [-1, 1] (pkdgrav: u_t' = e_t u_t)")
    inertia_factor: float | None = Field(
        None, gt=0, le=1, description="a number in (0, 1]: q in I = q m r² of a member sphere")


Collisions = Annotated[Elastic | Restitution | Rough | UserCollision | Merge | Outcome | Stick
                       | AggregateBounce, Field(discriminator="model")]


def _one_convention(c: Rough) -> None:
    """Exactly one of ``beta``, ``e_t`` or ``mu`` with ``beta0`` (raises with the key path)."""
    one = "exactly one of beta (Walton), e_t (pkdgrav) or mu with beta0 (Coulomb)"
    if c.beta is None and c.e_t is None and c.mu is None and c.beta0 is None:
        raise SceneError("collisions.beta", MISSING, one)
    if c.beta is not None and c.e_t is not None:
        raise SceneError("collisions.e_t", c.e_t, f"no e_t beside beta ({one})")
    if c.mu is not None or c.beta0 is not None:
        for key in ("beta", "e_t"):
            if getattr(c, key) is not None:
                raise SceneError(f"collisions.{key}", getattr(c, key),
                                 f"no {key} beside mu/beta0 ({one})")
        if c.mu is None:
            raise SceneError("collisions.mu", MISSING,
                             "a friction coefficient >= 0 beside beta0 (Coulomb needs both)")
        if c.beta0 is None:
            raise SceneError("collisions.beta0", MISSING,
                             "a number in [-1, 1] beside mu (Coulomb needs both)")


def restitution_of(collisions: Elastic | Restitution | Rough | UserCollision) -> float:
    """The default wall restitution: the collisions' constant ``e``, or 1 for models without one.

    Walls are smooth with a constant ``e`` whatever the model; a velocity-dependent law gives
    them none, so such scenes must set ``box.e``.
    """
    if not isinstance(collisions, (Restitution, Rough)):
        return 1.0
    if isinstance(collisions.e, BaseModel):
        raise SceneError("box.e", MISSING,
                         "a number in [0, 1]: walls are smooth with a constant restitution and "
                         "collisions.e is a velocity-dependent law, so give box.e")
    return collisions.e


def resolve_collisions(collisions: Any, dimension: int) -> None:
    """Rules of the ``collisions`` section checked with the whole scene: the rough model takes
    exactly one tangential convention, has no 1D form, and its ``inertia_factor`` defaults to
    2/5 (solid spheres, 3D) or 1/2 (solid disks, 2D).
    """
    if isinstance(collisions, (Merge, Outcome)):
        if collisions.inertia_factor is None:
            _resolve(collisions, inertia_factor=0.5 if dimension == 2 else 0.4)
        return
    if not isinstance(collisions, Rough):
        return
    _one_convention(collisions)
    if dimension == 1:
        raise SceneError("collisions.model", "rough",
                         "elastic, restitution or user in 1D (rough spheres need a tangent "
                         "plane: dimension 2 or 3)")
    if collisions.inertia_factor is None:
        _resolve(collisions, inertia_factor=0.5 if dimension == 2 else 0.4)
