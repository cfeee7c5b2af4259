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

Two outcome classes: the perfect merger (:class:`Merger`, the ``merge`` model; Richardson et
al. 2000) and the outcome chosen by a collision law (:class:`Fragmentation`, the ``outcome``
model: :mod:`hsim.laws`), whose :class:`Products` may merge, bounce, or replace the pair by a
largest remnant, a second remnant and fragments, with the rest in a debris reservoir.

Rigid bodies go through the same steps (:mod:`hsim.aggregates.outcomes`): the engine's view
(``rigid``) has a row per body, the law decides from the bodies' masses, centre-of-mass
velocities, volume-equivalent radii and the contact normal of their touching members, and a
merger or a bounce comes back as a :class:`RigidContact` that the engine resolves with its
rigid-body kernels, a fragmenting impact as :class:`Products` of single-sphere pieces.
"""
import math
from dataclasses import dataclass, field

import numpy as np

from . import laws
from . import merge as merging
from .engine.protocol import HOLD
from .laws import leinhardt_stewart as ls
from .laws import threshold as th


@dataclass(frozen=True)
class ParticleView:
    """The synchronised particle arrays an outcome reads (rows of the engine), and the
    constants it needs: the box ``L`` (periodic or not), the inertia factor ``q`` of
    ``I = q m R²``, the gravitational constant ``G`` (``None`` without gravity), and the
    scene's external ``fields`` (kick terms of :mod:`hsim.fields`; empty without) with the
    absolute ``time`` of the view, at which their potential is taken (with fields, the sphere
    engine's ``vel`` inside a kick step are synchronised by the fields' share of the kick:
    :meth:`hsim.engine.spheres.SphereEngine.particles`).

    A rigid-body engine's view (:meth:`hsim.aggregates.bodies.BodyEngine.particles`) has a row
    per body slot: its centre of mass, velocity, volume-equivalent radius
    ``R = (Σ r_k^d)^{1/d}`` over its members, mass and spin, and sets ``rigid``, the bodies'
    own ``spin_momentum`` (angular momentum about the centre of mass) and ``rotational_energy``
    (which ``q m R² ω`` would not give for an aggregate), and ``obstacles``: every member
    sphere as ``(position, radius, row of its body)``, which new pieces must not overlap."""

    pos: np.ndarray
    vel: np.ndarray
    rad: np.ndarray
    mass: np.ndarray
    spin: np.ndarray
    L: np.ndarray
    periodic: bool
    inertia_factor: float
    G: float | None
    rigid: bool = False
    spin_momentum: np.ndarray | None = None
    rotational_energy: np.ndarray | None = None
    obstacles: tuple | None = None
    fields: tuple = ()
    time: float = 0.0


@dataclass(frozen=True)
class Replacement:
    """Spheres ``body.members`` replaced by ``body`` (in the row of the first member); ``keep``
    are the rows left; ``potential_change`` is ``W_after − W_before`` of self-gravity and the
    fields (:func:`potential_change`; ``None`` without either), counted as ``energy_merged``."""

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
        dw = potential_change(p, body.members, body.position[None, :], np.array([body.mass]),
                              lambda: merging.potential_change(body, p.pos, p.mass, p.G))
        return Replacement(body, merging.compact(body, len(p.pos)), dw)


@dataclass(frozen=True)
class OutcomeRule:
    """The ``outcome`` model's settings as the outcome step uses them (:class:`hsim.scene.Outcome`).

    ``law`` is ``"leinhardt_stewart"`` or ``"threshold"`` with its parameter record ``params``
    (:class:`hsim.laws.leinhardt_stewart.Params`, :class:`hsim.laws.threshold.Params`);
    ``min_fragment_mass``: smaller pieces are debris; ``max_fragments``: at most this many
    power-law fragments after the second remnant; ``ejection``: the fragments leave the largest
    remnant at this multiple of their mutual escape speed ``√(2G(M_lr + m)/d)`` from their place
    at distance ``d``, or at ``ejection_speed`` when it is given (needed without gravity).
    """

    law: str
    params: object
    min_fragment_mass: float
    max_fragments: int = 8
    ejection: float = 1.1
    ejection_speed: float | None = None

    @classmethod
    def from_scene(cls, c):
        """The rule of a scene's ``collisions`` section (an :class:`hsim.scene.Outcome`)."""
        slope = c.fragment_slope
        if c.law == "leinhardt_stewart":
            params = ls.Params(c_star=c.c_star, mu_bar=c.mu_bar, eta=c.eta,
                               fragment_slope=slope, rho1=c.rho1)
        else:
            params = th.Params(q_bounce=c.q_bounce, q_crater=c.q_crater,
                               q_fragment=c.q_fragment, e=c.e, e_t=c.e_t,
                               fragment_slope=slope)
        return cls(c.law, params, c.min_fragment_mass, c.max_fragments, c.ejection,
                   c.ejection_speed)

    def decide(self, m1, m2, R1, R2, v_imp, b, G):
        """The law's :class:`~hsim.laws.LawResult` for one impact."""
        fn = ls.leinhardt_stewart if self.law == "leinhardt_stewart" else th.threshold
        return fn(m1, m2, R1, R2, v_imp, b, 0.0 if G is None else G, self.params)


@dataclass
class Products:
    """What a :class:`Fragmentation` makes of rows ``parents``: the ``children`` (arrays with a
    row each: ``position``, ``velocity``, ``radius``, ``mass``, ``spin``), the debris
    (``debris_mass``, its ``debris_momentum`` (d,) and ``debris_angular_momentum`` (3,) about the
    origin), the kinetic energy lost (translational + rotational, counted as dissipated),
    ``potential_change`` (self-gravity's and the fields', :func:`potential_change`; ``None``
    without either) and the impact's ``regime``, ``speed`` and
    ``angle_deg``. ``keeps_ids`` (a bounce): the children are the parents, in order, with their
    ids; otherwise every child is a new body with a new id."""

    parents: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    spin: np.ndarray
    kinetic_lost: float
    regime: int
    speed: float
    angle_deg: float
    debris_mass: float = 0.0
    debris_momentum: np.ndarray = field(default_factory=lambda: np.zeros(3))
    debris_angular_momentum: np.ndarray = field(default_factory=lambda: np.zeros(3))
    potential_change: float | None = None
    keeps_ids: bool = False


@dataclass(frozen=True)
class RigidContact:
    """An outcome a rigid-body engine carries out with its own contact kernels
    (:meth:`hsim.aggregates.bodies.BodyEngine.replace`): bodies ``a`` and ``b`` stick into one
    rigid aggregate (``stick``: mass, momentum and angular momentum kept, Richardson 1995) or
    bounce with the aggregate impulse law, normal restitution ``e`` and tangential ``e_t``
    (``e_t = 1``: smooth); ``regime``, ``speed`` and ``angle_deg`` as in :class:`Products`."""

    a: int
    b: int
    stick: bool
    e: float
    e_t: float
    regime: int
    speed: float
    angle_deg: float


@dataclass(frozen=True)
class Fragmentation:
    """Rows ``a`` and ``b`` touch at absolute time ``time``; ``rule`` (:class:`OutcomeRule`)
    decides what becomes of them (:func:`fragment`). ``normal``: the unit normal of the
    touching surfaces from ``a`` to ``b`` when it is not the line of centres (rigid bodies:
    the line of centres of the two member spheres in contact)."""

    a: int
    b: int
    time: float
    rule: OutcomeRule
    normal: np.ndarray | None = None

    def replacement(self, p):
        """The :class:`Products` (or, for rigid bodies that stick or bounce, the
        :class:`RigidContact`) of the synchronised particles ``p`` (:class:`ParticleView`)."""
        return fragment(self.a, self.b, p, self.rule, self.normal)


def impact_geometry(a, b, p, normal=None):
    """``(d, w, speed, b_imp)``: the separation ``x_b − x_a`` (minimum image), the relative
    velocity ``v_b − v_a``, its length and the impact parameter ``b = |d × w|/(|d||w|)`` (the
    sine of the angle between the line of centres and the relative velocity: 0 head-on).
    With a contact ``normal`` (rigid bodies) ``b = |n × w|/|w|``: the sine of the angle between
    the normal of the touching member spheres and the relative velocity of the centres of
    mass."""
    d = merging._separations(p.pos[a], p.pos[b][None, :], p.L, p.periodic)[0]
    w = p.vel[b] - p.vel[a]
    speed = float(np.sqrt(w @ w))
    line = d if normal is None else np.asarray(normal, float)[:len(d)]
    dist = float(np.sqrt(line @ line))
    if speed == 0.0 or dist == 0.0:
        return d, w, speed, 0.0
    cross = merging._cross3(line[None, :], w[None, :], len(d))[0]
    return d, w, speed, min(float(np.sqrt(cross @ cross)) / (dist * speed), 1.0)


def fragment(a, b, p, rule, normal=None):
    """The outcome of the contact of rows ``a`` and ``b`` under ``rule`` (docs/guide/collisions.md).

    The law (:meth:`OutcomeRule.decide`) picks the regime and the remnant masses from the
    impact speed, the impact parameter, the masses and the radii. A merger is
    :func:`hsim.merge.merge_group`; a bounce is the rough-sphere impulse with the law's ``e`` and
    ``e_t``; otherwise the pair becomes the largest remnant, the second remnant and the
    power-law fragments (:func:`hsim.laws.fragment_masses`), placed without overlap
    (:func:`_place`) and moving apart (:func:`_kinematics`); pieces below ``min_fragment_mass``
    and pieces that find no room are debris, moving with the pair's centre of mass with its
    mass share of the pair's angular momentum about it (their kinetic energy leaves with them
    and is counted in the energy lost). Mass,
    linear momentum and total angular momentum (orbital + spin, debris included) are kept to
    round-off: the residual angular momentum is a rigid rotation of the pieces, which spin with
    it (the remnant's spin from the impact).

    Rigid bodies (``p.rigid``) are decided alike, from their masses, equivalent radii, the
    velocities of their centres of mass and the contact ``normal``; a merger or a bounce is a
    :class:`RigidContact` for the engine's kernels, a fragmenting impact replaces both bodies by
    single-sphere pieces placed clear of every member sphere of every other body.
    """
    d, w, speed, b_imp = impact_geometry(a, b, p, normal)
    angle = math.degrees(math.asin(b_imp))
    res = rule.decide(float(p.mass[a]), float(p.mass[b]), float(p.rad[a]), float(p.rad[b]),
                      speed, b_imp, p.G)
    whole = _kept_whole(res, rule)
    if p.rigid:
        return _rigid(a, b, d, w, p, rule, res, speed, angle, whole)
    if res.regime == laws.MERGE:
        return _merged(a, b, p, res.regime, speed, angle)
    if whole is not None:
        return _bounced(a, b, d, p, *whole, speed, angle)
    return _broken(a, b, d, w, p, rule, res, speed, angle) or _merged(a, b, p, laws.MERGE,
                                                                      speed, angle)


def _kept_whole(res, rule):
    """``(e, e_t, regime)`` of an impact both bodies survive whole, or None: the threshold
    law's bounce (its ``e``, ``e_t``), or a hit-and-run that leaves the projectile whole too,
    the smooth elastic graze (``e = e_t = 1``)."""
    if res.regime == laws.BOUNCE:
        return rule.params.e, rule.params.e_t, laws.BOUNCE
    if res.regime == laws.HIT_AND_RUN and res.m_rest == 0.0:
        return 1.0, 1.0, laws.HIT_AND_RUN
    return None


def _rigid(a, b, d, w, p, rule, res, speed, angle, whole):
    """The outcome of a contact of rigid bodies (:func:`fragment`): a :class:`RigidContact`
    for a merger (and for a fragmenting impact whose largest remnant finds no room) or an
    impact both survive whole (``whole``, :func:`_kept_whole`), else the :class:`Products` of
    :func:`_broken`."""
    if whole is not None:
        e, e_t, regime = whole
        return RigidContact(a, b, False, e, e_t, regime, speed, angle)
    if res.regime != laws.MERGE:
        products = _broken(a, b, d, w, p, rule, res, speed, angle)
        if products is not None:
            return products
    return RigidContact(a, b, True, 0.0, 0.0, laws.MERGE, speed, angle)


def _merged(a, b, p, regime, speed, angle):
    """Products of a perfect merger (:func:`hsim.merge.merge_group`)."""
    body = merging.merge_group(a, b, p.pos, p.vel, p.rad, p.mass, p.spin, p.inertia_factor,
                               p.L, p.periodic)
    dw = potential_change(p, body.members, body.position[None, :], np.array([body.mass]),
                          lambda: merging.potential_change(body, p.pos, p.mass, p.G))
    return Products(body.members, body.position[None, :], body.velocity[None, :],
                    np.array([body.radius]), np.array([body.mass]), body.spin[None, :],
                    body.kinetic_lost, regime, speed, angle, potential_change=dw)


def _bounced(a, b, d, p, e, e_t, regime, speed, angle):
    """Products of an impact the bodies survive whole (``keeps_ids``): the rough-sphere impulse
    (:func:`hsim.resolvers.rough_kernel`) with normal restitution ``e`` and tangential ``e_t``
    (``β = −e_t``), leaving the pair receding (:func:`hsim.merge.recede`). The threshold law's
    bounce takes its ``e`` and ``e_t``; a hit-and-run that leaves the projectile whole
    (Leinhardt & Stewart 2012 §4.4: both bodies run on) is the smooth elastic graze, ``e = 1``,
    ``e_t = 1``, which keeps the kinetic energy and deflects only the normal motion."""
    from .boundary import OPEN, PERIODIC
    from .resolvers import CONSTANT_LAW, rough_kernel
    rows = np.array([a, b])
    pos = p.pos[rows].copy()
    vel = p.vel[rows].copy()
    spin = p.spin[rows].copy()
    mass, rad = p.mass[rows].copy(), p.rad[rows].copy()
    n = d / float(np.sqrt(d @ d))
    kp = np.array([CONSTANT_LAW, e, 0.0, -e_t, np.inf, p.inertia_factor])
    lost = rough_kernel(0, 1, n, vel, spin, mass, rad, kp)
    lost += merging.recede(0, 1, n, pos, vel, np.zeros(2), rad, mass, np.asarray(p.L, float),
                           pos.shape[1], PERIODIC if p.periodic else OPEN)
    return Products(rows, pos, vel, rad, mass, spin, float(lost), regime, speed, angle,
                    keeps_ids=True)


def _broken(a, b, d, w, p, rule, res, speed, angle):
    """Products of a fragmenting impact, or None when the largest remnant has no room (then
    the pair merges instead, with whatever it overlaps)."""
    dim = p.pos.shape[1]
    rows = np.array([a, b])
    m = p.mass[rows]
    M = float(m.sum())
    t_row, p_row = (a, b) if res.target == 0 else (b, a)
    masses, radii, debris = _pieces(p, rule, res, t_row, p_row, M)
    X = p.pos[a] + (m[1] / M) * d  # the pair's centre of mass
    V = (m[:, None] * p.vel[rows]).sum(axis=0) / M
    run = w if res.target == 0 else -w  # the projectile's motion relative to the target
    offsets, placed = _place(X, run, masses, radii, p, rows)
    if offsets is None:
        return None
    debris += float(np.sum(masses[~placed]))
    masses, radii, offsets = masses[placed], radii[placed], offsets[placed]
    vel, spin, l_share = _kinematics(masses, radii, offsets, V, p, rows, rule, d, m, debris)
    pos = X + offsets
    if p.periodic:
        pos -= p.L * np.floor(pos / p.L)
    inertia = p.inertia_factor * masses * radii ** 2
    k_before = 0.5 * float(np.sum(m * np.sum(p.vel[rows] ** 2, axis=1)))
    if p.rotational_energy is None:
        k_before += 0.5 * float(np.sum(p.inertia_factor * m * p.rad[rows] ** 2
                                       * np.sum(p.spin[rows] ** 2, axis=1)))
    else:
        k_before += float(np.sum(p.rotational_energy[rows]))
    k_after = 0.5 * float(np.sum(masses * np.sum(vel ** 2, axis=1)))
    k_after += 0.5 * float(np.sum(inertia * np.sum(spin ** 2, axis=1)))
    p_debris = np.zeros(3)
    p_debris[:dim] = debris * V
    l_debris = merging._cross3(X[None, :], (debris * V)[None, :], dim)[0] + l_share
    # rigid bodies: the engine books W over the member spheres (hsim.aggregates.outcomes)
    dw = None if p.rigid else potential_change(p, rows, pos, masses,
                                               lambda: _potential_change(rows, pos, masses, p))
    return Products(rows, pos, vel, radii, masses, spin, k_before - k_after, res.regime, speed,
                    angle, debris, p_debris, l_debris, dw)


def _pieces(p, rule, res, t_row, p_row, M):
    """``(masses, radii, debris)`` of the bodies a fragmenting impact makes: the largest
    remnant first, then the second remnant and the fragments, with the debris mass. Radii keep
    the pair's mean density (in hit-and-run: the target's and the projectile's own)."""
    dim = p.pos.shape[1]
    masses = [res.m_lr]
    debris = 0.0
    fragments = []
    if res.m_slr >= rule.min_fragment_mass and res.m_slr > 0.0:
        masses.append(res.m_slr)
        fragments, debris = laws.fragment_masses(res.m_slr, res.m_rest,
                                                 rule.params.fragment_slope,
                                                 rule.min_fragment_mass, rule.max_fragments)
    else:
        debris = res.m_slr + res.m_rest
    masses = np.array(masses + fragments)
    if res.regime == laws.HIT_AND_RUN:
        radii = p.rad[p_row] * (masses / p.mass[p_row]) ** (1.0 / dim)
        radii[0] = p.rad[t_row]
    else:
        r_pair = float(np.sum(p.rad[[t_row, p_row]] ** dim) ** (1.0 / dim))
        radii = r_pair * (masses / M) ** (1.0 / dim)
    return masses, radii, debris


def _directions(n, axis, dim):
    """``n`` unit vectors spread over the circle (2D) or sphere (3D, a Fibonacci lattice), the
    first along ``axis``."""
    axis = np.asarray(axis, float)
    norm = float(np.sqrt(axis @ axis))
    if norm == 0.0:
        axis = np.zeros(dim)
        axis[0] = 1.0
    else:
        axis = axis / norm
    if dim == 2:
        phi = math.atan2(axis[1], axis[0]) + 2.0 * math.pi * np.arange(n) / n
        return np.stack([np.cos(phi), np.sin(phi)], axis=1)
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    z[0] = 1.0
    r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    u = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    return u @ _rotation_to(axis).T


def _rotation_to(axis):
    """The rotation matrix taking ``ẑ`` to the unit vector ``axis`` (Rodrigues)."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ axis)
    if c > 1.0 - 1e-12:
        return np.eye(3)
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(z, axis)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


PLACE_TRIES = 24
GAP = 1.02  # the shell clears the largest remnant and each piece its neighbours by 2 %


def _place(X, run, masses, radii, p, rows):
    """Offsets from ``X`` of the pieces: the largest remnant near ``X``, the others on a shell
    around it (the second remnant along ``run``), the whole set shifted so that its centre of
    mass is ``X`` (so that moving it keeps the orbital angular momentum the pair had), such
    that no two pieces overlap and none overlaps a sphere outside ``rows``; the shell grows and
    turns until they fit.

    Returns ``(offsets, placed)``: when no shell of ``PLACE_TRIES`` fits, the largest remnant
    alone at ``X`` (the other pieces become debris); ``(None, None)`` when even it overlaps
    another sphere.
    """
    dim = p.pos.shape[1]
    n = len(radii)
    opos, orad = _obstacles(p, rows)
    alone = np.zeros(n, bool)
    alone[0] = True
    if n > 1:
        shell = GAP * (radii[0] + radii[1:].max())
        for attempt in range(PLACE_TRIES):
            trial = np.zeros((n, dim))
            trial[1:] = shell * _directions(n - 1, _turned(run, attempt, dim), dim)
            trial -= (masses[:, None] * trial).sum(axis=0) / masses.sum()
            if _pieces_apart(trial, radii) and not any(
                    _overlaps(X + trial[k], radii[k], opos, orad, p).any() for k in range(n)):
                return trial, np.ones(n, bool)
            shell *= 1.25
    if _overlaps(X, radii[0], opos, orad, p).any():
        return None, None
    return np.zeros((n, dim)), alone


def _obstacles(p, rows):
    """The spheres new pieces must clear: the rows other than ``rows``, or, for rigid bodies,
    the member spheres of every body other than ``rows``."""
    if p.obstacles is None:
        others = np.setdiff1d(np.arange(len(p.pos)), rows, assume_unique=True)
        return p.pos[others], p.rad[others]
    pos, rad, body = p.obstacles
    keep = ~np.isin(body, rows)
    return pos[keep], rad[keep]


def _turned(run, attempt, dim):
    """The shell's first direction for attempt ``attempt``: ``run``, then turned a little."""
    if attempt == 0:
        return run
    turn = np.zeros(dim)
    turn[attempt % dim] = 0.37 * attempt
    return np.asarray(run, float) / (np.linalg.norm(run) or 1.0) + turn


def _overlaps(x, r, opos, orad, p):
    """Which spheres ``(opos, orad)`` a sphere of radius ``r`` at ``x`` would overlap."""
    if len(opos) == 0:
        return np.zeros(0, bool)
    dd = merging._separations(x, opos, p.L, p.periodic)
    reach = orad + r
    return np.sum(dd * dd, axis=1) < reach * reach


def _pieces_apart(offsets, radii):
    """No two pieces overlap."""
    diff = offsets[:, None, :] - offsets[None, :, :]
    dist2 = np.sum(diff * diff, axis=2)
    reach = radii[:, None] + radii[None, :]
    np.fill_diagonal(dist2, np.inf)
    return bool(np.all(dist2 >= reach * reach))


def _kinematics(masses, radii, offsets, V, p, rows, rule, d, m, debris):
    """Velocities and spins of the pieces, and the debris' share of the angular momentum.

    Each piece leaves the largest remnant radially at the rule's ejection speed; the common
    recoil keeps ``Σ m v = M V`` (the debris moves with ``V``). Of the pair's angular momentum
    about its centre of mass ``X`` (orbits and spins), the debris carries its mass share
    ``(M_d/M) L_X``; what the pieces' orbits about ``X`` do not carry of the rest they carry
    as one rigid rotation (:func:`_rigid_rotation`), the least kinetic energy that keeps the
    total (orbital + spin, debris included)."""
    dim = p.pos.shape[1]
    n = len(masses)
    u = np.zeros((n, dim))
    for k in range(1, n):
        r = offsets[k] - offsets[0]  # from the largest remnant
        dist = float(np.sqrt(r @ r))
        if rule.ejection_speed is not None:
            speed = rule.ejection_speed
        else:
            speed = rule.ejection * math.sqrt(2.0 * (p.G or 0.0) * (masses[0] + masses[k]) / dist)
        u[k] = speed * r / dist
    u -= (masses[:, None] * u).sum(axis=0) / masses.sum()
    vel = V + u
    # angular momentum about X before: the pair's orbits (about their centre of mass) + spins
    r_rel = np.stack([-(m[1] / m.sum()) * d, (m[0] / m.sum()) * d])
    w_rel = p.vel[rows] - V
    L = (m[:, None] * merging._cross3(r_rel, w_rel, dim)).sum(axis=0)
    if p.spin_momentum is None:
        L += ((p.inertia_factor * m * p.rad[rows] ** 2)[:, None] * p.spin[rows]).sum(axis=0)
    else:
        L += p.spin_momentum[rows].sum(axis=0)
    share = (debris / float(m.sum())) * L if dim > 1 else np.zeros(3)
    # ... after: the debris' share, and Σ m_k s_k × (V + u_k) (the debris sits at X)
    L = L - share - (masses[:, None] * merging._cross3(offsets, vel, dim)).sum(axis=0)
    spin = np.zeros((n, 3))
    if dim > 1:
        omega, r = _rigid_rotation(L, masses, p.inertia_factor * masses * radii ** 2, offsets)
        spin[:] = omega
        vel = vel + merging._cross3(np.broadcast_to(omega, (n, 3)), r, 3)[:, :dim]
    return vel, spin, share


def _rigid_rotation(L, masses, inertia, offsets):
    """``(ω, r)``: the rotation ``ω`` of the pieces as one rigid body about their centre of mass
    that carries the angular momentum ``L`` (``I_tot ω = L``, with
    ``I_tot = Σ m_k (|r_k|² 1 − r_k r_kᵀ) + Σ I_k 1``, ``r_k`` the offsets from that centre),
    and the ``r_k`` (3D vectors). Every piece then moves ``ω × r_k`` more and spins ``ω``: the
    momentum is unchanged (``Σ m_k r_k = 0``), and of every motion that carries ``L`` this costs
    the least kinetic energy, ``½ L·I_tot⁻¹ L`` (docs/theory.md §10)."""
    n, dim = offsets.shape
    r = np.zeros((n, 3))
    r[:, :dim] = offsets - (masses[:, None] * offsets).sum(axis=0) / masses.sum()
    r2 = np.sum(r * r, axis=1)
    tensor = (np.eye(3) * float(np.sum(masses * r2 + inertia))
              - np.einsum("k,ki,kj->ij", masses, r, r))
    omega = np.zeros(3)
    if dim == 2:
        omega[2] = L[2] / tensor[2, 2]
    else:
        omega = np.linalg.solve(tensor, L)
    return omega, r


def _potential_change(rows, pos, masses, p):
    """``W_after − W_before`` of the point-mass sum when ``rows`` become ``masses`` at ``pos``
    (the debris leaves the sum). O(N k)."""
    others = np.setdiff1d(np.arange(len(p.pos)), rows, assume_unique=True)
    G = p.G

    def pairs(x, mm):
        w = 0.0
        for k in range(len(mm)):
            if others.size:
                r = np.linalg.norm(p.pos[others] - x[k], axis=1)
                w -= G * mm[k] * float(np.sum(p.mass[others] / r))
            for k2 in range(k + 1, len(mm)):
                w -= G * mm[k] * mm[k2] / float(np.linalg.norm(x[k2] - x[k]))
        return w

    return pairs(pos, masses) - pairs(p.pos[rows], p.mass[rows])


def potential_change(p, rows, pos, masses, self_gravity):
    """``W_after − W_before`` when the rows ``rows`` of the view ``p`` become the particles
    ``masses`` at ``pos`` (the debris leaves), booked by the engine as ``energy_merged`` so
    that ``K + W + dissipated + merged − field work`` stays at the integrator's error:

    - self-gravity's change of ``W = −G Σ m_i m_j / r_ij`` (``self_gravity()``, called only
      with gravity: :func:`hsim.merge.potential_change` for a merger, :func:`_potential_change`
      for pieces);
    - the fields' change of ``Σ m Φ(x, t)`` at the view's time (:func:`hsim.fields.
      potential_change`, O(k)), only with fields: mass moved to the centre of mass, pieces
      placed around it, debris gone.

    ``None`` with neither (nothing is booked)."""
    dw = None if p.G is None else self_gravity()
    if p.fields:
        from .fields import potential_change as field_change
        df = field_change(p.fields, p.pos[rows], p.mass[rows], np.ascontiguousarray(pos),
                          np.asarray(masses, dtype=np.float64), p.time)
        dw = df if dw is None else dw + df
    return dw


def apply(engine, outcome):
    """Carry out ``outcome`` on ``engine``: sync at it, compute the new particles, hand them
    over (module docstring)."""
    engine.sync(outcome.time, HOLD)
    engine.replace(outcome.replacement(engine.particles()))
