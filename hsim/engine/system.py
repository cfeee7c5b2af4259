"""The particle system as plain arrays, shared by both engines and by checkpoints."""
from dataclasses import dataclass, field

import numpy as np

from ..boundary import (KINDS, OPEN, PERIODIC, SH_ASPECT, SH_BAND, SH_YREACH, SHEAR,
                        SHEAR_ASPECT)
from ..theory import mean_free_path
from .collapse import new_state
from .events import COUNTER_NAMES, N_ACCUM, positions_at, set_slides, sheet_states_at

SKIN = 0.6  # the least refresh distance, in radii (2D, 3D): neighbour shell 1.6 (R_i + R_j)
NEIGHBOURS = 10.0  # below the density where SKIN gives this many neighbours, widen the shell
OPEN_SKIN = 0.5  # open boxes and 1D lines (in 1D, DILUTE_SKIN below φ = 0.3)
DILUTE_SKIN = 0.8
LEAD_PATHS = 1.2  # anchors lead by this many mean free paths (2D, 3D bounded boxes) ...
MAX_LEAD = 0.9  # ... but never more than this fraction of the skin,
MIN_LEAD = 0.2  # and not at all if they would lead by less (caged particles turn back)
SHEAR_LEAD = 0.9  # the sheet's: the shear flow carries a particle straight for many skins
BULK_FLOW = 4.0  # open boxes: a bulk flow when speeds exceed this many times the neighbours' spread
BULK_LEAD = 0.9  # ... which carries each particle straight for many skins, as the sheet's shear
BULK_MIN = 4 * int(NEIGHBOURS)  # ... judged from at least this many particles
BULK_SAMPLES = 256  # ... of which at most this many are sampled (every k-th row)


@dataclass
class System:
    """Particle arrays at their own local times, relative to a time origin.

    ``pos``, ``vel``, ``tloc`` and ``rad`` are strided views of one record per particle
    (:func:`particle_records`), so that predicting against a neighbour touches one cache line;
    ``rec`` is that array, which the fast engine's loop takes whole.

    ``pos[i]`` is particle ``i``'s position at origin-relative time ``tloc[i]``; ``anchor[i]`` is
    where it was last refreshed to (``lead·skin[i]`` ahead of where it then was, along its
    velocity: :func:`hsim.engine.events.anchor_point`); ``skin[i]`` is how far it may move from
    there before the next refresh event; ``reach[i] = rad[i] + skin[i]``, kept beside the anchor
    in one record, so that a candidate of the neighbour search is one cache line (at N = 10^5
    this halved a scan).
    ``L`` is the box edge per axis (ones for open boxes, where it is unused); for the shearing
    sheet it is the kernel array of :func:`hsim.boundary.sheet_array` (edges ``L[:dim]``, the
    image shift and its rate), and ``slide[i]`` is particle ``i``'s re-anchor deadline
    (:func:`hsim.boundary.slide_deadline`; no rows in other boxes).
    ``ids[i]`` names the particle in row ``i``: its index in the initial state. The fast engine
    keeps the rows in spatial order (:mod:`hsim.engine.order`, :meth:`permute`), and merging
    spheres drop rows; what leaves the engine (state, frames, checkpoints, the collision log,
    collapse reports) is given by id.
    """

    dim: int
    bc: int
    L: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    rad: np.ndarray
    mass: np.ndarray
    e_wall: float = 1.0
    tloc: np.ndarray = None
    anchor: np.ndarray = None
    skin: np.ndarray = None
    lead: float = None  # anchors are set lead·skin ahead (events.anchor_point)
    bulk_skin: float = None  # open boxes: the bulk-flow skin factor (bulk_skin_factor), 0: none
    reach: np.ndarray = None  # set from rad and skin
    spin: np.ndarray = None
    ncoll: np.ndarray = None
    cstate: np.ndarray = None  # collapse bookkeeping (hsim.engine.collapse); no rows if unused
    cint: np.ndarray = None
    ids: np.ndarray = None
    slide: np.ndarray = None
    counters: np.ndarray = field(default_factory=lambda: np.zeros(len(COUNTER_NAMES), np.int64))
    accum: np.ndarray = field(default_factory=lambda: np.zeros(N_ACCUM, np.float64))

    def __post_init__(self):
        n = len(self.pos)
        self.L = np.ascontiguousarray(self.L, dtype=np.float64)
        rec = particle_records(n, self.dim)
        d = self.dim
        # Views into one record per particle: a neighbour's x, v, t and R share a cache line.
        pos, vel, tloc, rad = rec[:, :d], rec[:, d:2 * d], rec[:, 2 * d], rec[:, 2 * d + 1]
        pos[:] = self.pos
        vel[:] = self.vel
        rad[:] = self.rad
        tloc[:] = 0.0 if self.tloc is None else self.tloc
        self.pos, self.vel, self.tloc, self.rad = pos, vel, tloc, rad
        self.rec = rec
        self.mass = np.array(self.mass, dtype=np.float64)  # its own: permute moves rows in place
        if self.bulk_skin is None:
            self.bulk_skin = (bulk_skin_factor(self.pos, self.vel, self.rad)
                              if self.bc == OPEN and self.skin is None else 0.0)
        if self.skin is None:
            self.skin = (self.bulk_skin * self.rad if self.bulk_skin > 0.0
                         else choose_skin(self.rad, self.L, self.bc))
        if self.lead is None:
            self.lead = (BULK_LEAD if self.bulk_skin > 0.0
                         else choose_lead(self.rad, self.skin, self.L, self.bc))
        # Anchor and reach R + skin side by side: a neighbour-search candidate is one record.
        nrec = aligned_zeros(n, d + 1)
        nrec[:, :d] = self.pos if self.anchor is None else self.anchor
        nrec[:, d] = self.rad + self.skin
        self.anchor, self.reach = nrec[:, :d], nrec[:, d]
        if self.spin is None:
            self.spin = np.zeros((0, 3))
        if self.ncoll is None:
            self.ncoll = np.zeros(n, np.int64)
        if self.cstate is None:
            self.cstate, self.cint = new_state(n, 0)
        self.ids = np.arange(n) if self.ids is None else np.array(self.ids, dtype=np.int64)
        if self.bc == SHEAR:
            self.L[SH_BAND] = float(self.reach.max(initial=0.0))
            self.L[SH_ASPECT], self.L[SH_YREACH] = sheet_aspect(self.rad, self.skin, self.L)
            if self.slide is None:  # anchored now, at time 0
                self.slide = np.empty(n)
                set_slides(0.0, self.anchor, self.reach, self.skin, self.L, self.slide)
        else:
            self.slide = np.zeros(0)

    def permute(self, order):
        """Move row ``order[k]`` of every per-particle array to row ``k``, in place.

        Column by column, so that the extra memory is one column (8 bytes per particle), not a
        copy of a record: at N = 10^6 the peak memory of a run is set by its arrays.
        """
        order = np.asarray(order)
        for a in self._per_particle():
            if a.ndim == 1:
                a[:] = a[order]
            else:
                for c in range(a.shape[1]):
                    a[:, c] = a[order, c]

    def _per_particle(self):
        arrays = [self.pos, self.vel, self.tloc, self.rad, self.mass, self.anchor, self.reach,
                  self.skin, self.ncoll, self.ids]
        arrays += [a for a in (self.spin, self.cstate, self.cint, self.slide) if a.shape[0]]
        return arrays

    @property
    def identity_order(self):
        """True when row ``i`` holds particle ``i`` (no sort and no merge has moved a row)."""
        return bool(np.all(self.ids == np.arange(self.n)))

    def take_anchors(self, anchor):
        """Set the anchors (from a checkpoint); each must lie within its skin of its position.

        A refresh event comes before a particle strays ``skin`` from its anchor, so a valid
        state never has one further (beyond round-off); one that does would let unlisted pairs
        touch unseen, so it is refused, naming the particle.
        """
        anchor = np.asarray(anchor, dtype=np.float64)
        if anchor.shape != self.anchor.shape:
            raise ValueError(f"checkpoint per_particle/anchor: shape {anchor.shape}, expected "
                             f"{self.anchor.shape}")
        d = anchor - self.pos
        if self.bc == PERIODIC:
            d -= self.L * np.round(d / self.L)
        elif self.bc == SHEAR:  # the anchors' nearest images (positions at time 0)
            from ..boundary import sheet_displacements
            d = sheet_displacements(self.pos, anchor, self.L)
            d[:, 1] /= self.L[SH_ASPECT]  # the stray ellipsoid's metric (predict.refresh_time)
        dist = np.sqrt(np.sum(d * d, axis=1))
        bad = np.flatnonzero(~(dist <= self.skin * (1.0 + 1e-9) + 1e-12 * self.rad))
        if bad.size:
            k = int(bad[0])
            raise ValueError(f"checkpoint per_particle/anchor: particle {k} is {dist[k]:.6g} from "
                             f"its anchor; expected at most its skin {self.skin[k]:.6g} (a damaged "
                             "or edited checkpoint)")
        self.anchor[:] = anchor

    def enable_collapse(self, mode):
        """Allocate the per-particle collapse bookkeeping for a non-zero collapse ``mode``."""
        self.cstate, self.cint = new_state(self.n, mode)

    @property
    def n(self):
        return self.pos.shape[0]

    @classmethod
    def from_particles(cls, dim, box_kind, box_size, pos, vel, rad, mass, e_wall=1.0, spin=None,
                       bulk_skin=None):
        """Build a system from validated particle arrays (see :func:`hsim.scene.build_particles`).

        ``spin`` is an ``(N, 3)`` array of angular velocities, or ``None`` for a model without
        spin (the system then holds a ``(0, 3)`` array and pays nothing for it). ``bulk_skin``
        is an open box's bulk-flow skin factor (:func:`bulk_skin_factor`; ``None``: chosen from
        the state, as at the start of a run; a resumed run takes its checkpoint's).
        """
        L = np.ones(dim) if box_size is None else np.asarray(box_size, float)
        if spin is not None:
            spin = np.ascontiguousarray(spin, dtype=np.float64).reshape(len(pos), 3)
        return cls(dim=dim, bc=KINDS[box_kind], L=L, pos=pos, vel=vel, rad=rad, mass=mass,
                   e_wall=e_wall, spin=spin, bulk_skin=bulk_skin)

    def positions_at(self, t):
        """Positions of all particles at origin-relative time ``t`` (wrapped for periodic boxes)."""
        p = np.empty((self.n, self.dim))
        positions_at(float(t), self.pos, self.vel, self.tloc, self.L, self.bc, p)
        return p

    def velocities_at(self, t):
        """Velocities at origin-relative time ``t`` that go with :meth:`positions_at`: the stored
        ones, but in the sheet those of the image each particle is folded to (a copy then)."""
        if self.bc != SHEAR:
            return self.vel
        p = np.empty((self.n, self.dim))
        v = np.empty((self.n, self.dim))
        sheet_states_at(float(t), self.pos, self.vel, self.tloc, self.L, p, v)
        return v

    @property
    def edges(self):
        """The box edges, one per axis (the sheet's ``L`` holds more)."""
        return self.L[:self.dim]


def particle_records(n, dim):
    """A zeroed ``(n, 2d + 2)`` float64 array whose rows start on 64-byte cache-line boundaries."""
    return aligned_zeros(n, 2 * dim + 2)


def aligned_zeros(n, width):
    """A zeroed ``(n, width)`` float64 array starting on a 64-byte cache-line boundary."""
    raw = np.zeros(n * width + 8)
    start = (-raw.ctypes.data % 64) // 8
    return raw[start:start + n * width].reshape(n, width)


def packing_fraction(rad, L):
    """``Σ v_d R^d / V`` for a bounded box of edges ``L``."""
    d = len(L)
    unit = {1: 2.0, 2: np.pi, 3: 4.0 * np.pi / 3.0}[d]
    return float(unit * np.sum(rad ** d) / np.prod(L))


def choose_skin(rad, L, bc):
    """Refresh distance per particle, ``f·R_i``, shrunk for small boxes.

    In a bounded box of packing fraction φ, ``i`` lists the anchors within about ``2R(1 + f)``:
    ``φ (2(1 + f))^d`` of them. In 2D and 3D ``f = (NEIGHBOURS/φ)^{1/d}/2 − 1``, at least
    ``SKIN``, keeps that near ten: a narrow shell in a dilute gas costs a refresh (a cell scan)
    per ``f R`` of flight, 135 per collision at φ = 0.01 in 2D with ``f = 0.8``. Measured at
    N = 10^4 (elastic, periodic), the best rates came at 6–12 neighbours from φ = 0.01 to 0.45
    in 2D and 0.02 to 0.2 in 3D, where this rule gains up to 8× (2D, φ = 0.01) over ``f = 0.8``.
    The floor ``SKIN`` is set at η = 0.4–0.5 in 3D, in steady state: 0.6 against 0.5 gave
    +2–7 % at N = 10^4 (η = 0.4), +2.3 % at 10^5, none at 10^4 (η = 0.5), and 0.7 +11 % at 10^6,
    where a refresh (a scan of random memory) costs ~5 µs, but −3 % at 10^4 (η = 0.5). Open
    boxes keep ``OPEN_SKIN`` (unless in a bulk flow: :func:`bulk_skin_factor`); a 1D particle
    only ever meets its two neighbours on the line, and keeps its old rule. (The refreshes set
    where a pair's last prediction is made, and at grazing incidence the root's discriminant
    cancels there: 0.6 instead of 0.5 in open boxes moved the
    extreme tests' contact times by 1e-11 and the three-ball collapse time by 3e-8, past their
    tolerances, so the open and 1D values stay the ones those tests were measured with.)

    The minimum image taken at prediction time is the colliding image only while
    ``2 R_max + 4 skin_max < L/2`` (docs/theory.md §1 on images); the scene schema refuses boxes
    below ``L = 8 R_max``, and here the skin is reduced to keep a 10 % margin for the rest.
    """
    rad = np.asarray(rad, float)
    if rad.size == 0:
        return np.zeros(0)
    if bc == SHEAR:
        return _sheet_skin(rad, L)
    f = OPEN_SKIN
    if bc != OPEN:
        phi = packing_fraction(rad, L)
        if len(L) == 1:
            f = DILUTE_SKIN if phi < 0.3 else OPEN_SKIN
        elif phi > 0.0:
            f = max(SKIN, (NEIGHBOURS / phi) ** (1.0 / len(L)) / 2.0 - 1.0)
    if bc == PERIODIC:
        rmax = rad.max()
        f = min(f, 0.9 * (L.min() / 2 - 2 * rmax) / (4 * rmax))
        if f <= 0:
            raise ValueError(f"box.size: got {L.tolist()}; expected every edge > {4 * rmax:g} "
                             "(twice the largest diameter) for minimum-image periodic contacts")
    return f * rad


def bulk_skin_factor(pos, vel, rad):
    """The skin factor ``f`` of an open box whose particles move in a bulk flow, or 0 (none).

    In an open box the skin is ``OPEN_SKIN·R`` (:func:`choose_skin`), and a particle is
    refreshed after each ``(1 + lead)·0.5 R`` of flight. Where the particles all move fast
    together and slowly against their neighbours (a planetesimal swarm on near-circular
    orbits, a cluster in flight), that is a refresh per half radius of the bulk motion while the
    neighbours stay put about each other: at N = 300, f = 20 about the Sun, 9 million refreshes
    an orbit against 13 collisions. There the skin is sized as in a bounded box, for about
    ``NEIGHBOURS`` anchors within the shell ``2R(1 + f)``: ``f = d₁₀/(2R) − 1`` (at least
    ``OPEN_SKIN``), ``d₁₀`` the distance to the tenth-nearest particle, and anchors lead by
    ``BULK_LEAD`` (the flow carries a particle straight for many skins).

    It is a bulk flow when ``|v_i|`` exceeds ``BULK_FLOW`` times the r.m.s. speed of the ten
    nearest particles relative to ``i``, at the median over up to ``BULK_SAMPLES`` sampled
    particles (every k-th row, so the choice is a function of the state alone); ``f`` is the
    median of the samples' values. A gas at rest or in random motion (ratio about 0.7) or a
    cold cloud (no speed) is not one, and keeps the open-box rule; nor are fewer than
    ``BULK_MIN`` particles, or 1D lines.
    """
    pos = np.asarray(pos, float)
    vel = np.asarray(vel, float)
    rad = np.asarray(rad, float)
    n = len(pos)
    k = int(NEIGHBOURS)
    if n < BULK_MIN or pos.shape[1] == 1 or not np.all(rad > 0):
        return 0.0
    rows = np.arange(0, n, -(-n // BULK_SAMPLES))
    order = np.argsort(pos[:, 0], kind="stable")
    xs = pos[order, 0]
    w = (xs[-1] - xs[0]) * k / n  # a slab holding about 2k rows if they spread evenly in x
    ratio = np.empty(len(rows))
    f = np.empty(len(rows))
    for c, i in enumerate(rows):
        near, dk2 = _nearest(pos, order, xs, i, k, w)
        dv = vel[near] - vel[i]
        spread = np.sqrt(np.mean(np.sum(dv * dv, axis=1)))
        speed = np.sqrt(np.sum(vel[i] ** 2))
        ratio[c] = speed / spread if speed > 0 and spread > 0 else (np.inf if speed > 0 else 0.0)
        f[c] = np.sqrt(dk2) / (2.0 * rad[i]) - 1.0
    if not np.median(ratio) > BULK_FLOW:
        return 0.0
    return float(max(OPEN_SKIN, np.median(f)))


def _nearest(pos, order, xs, i, k, w):
    """``(rows, d²)``: the ``k`` rows nearest to row ``i`` (not ``i``) and the squared distance
    of the farthest of them, from the rows of a slab ``|x − x_i| ≤ w`` (``order`` sorts the
    rows by x, ``xs`` their x), doubled until the ``k``-th lies within ``w``: a row outside is
    then farther than every one found."""
    n = len(xs)
    while True:
        lo = np.searchsorted(xs, pos[i, 0] - w, "left")
        hi = np.searchsorted(xs, pos[i, 0] + w, "right")
        if hi - lo > k or hi - lo == n:
            cand = order[lo:hi]
            d2 = np.sum((pos[cand] - pos[i]) ** 2, axis=1)
            d2[cand == i] = np.inf
            near = np.argpartition(d2, k - 1)[:k]
            dk2 = float(d2[near].max())
            if dk2 <= w * w or hi - lo == n:
                return cand[near], dk2
        w *= 2.0


def choose_lead(rad, skin, L, bc):
    """Fraction ``a`` of its skin that a particle is anchored ahead of itself, along its velocity
    (:func:`hsim.engine.events.anchor_point`): ``a = min(MAX_LEAD, LEAD_PATHS·λ/(f R))``.

    A particle keeps its direction for about a mean free path ``λ``, so an anchor that far
    ahead puts the middle of its skin sphere where it is going, not where it is. ``λ`` is
    Enskog's (:func:`hsim.theory.mean_free_path`). Measured at N = 10^4 (elastic, periodic), the
    ``a`` with the fewest refreshes per collision fell from 0.9 to 0 as the collisions per skin
    of flight, ``f R/λ``, rose from 1.1 to 8, close to ``1.2 λ/(f R)``; the fewest were 24–41 %
    below those of ``a = 0`` at φ ≤ 0.2 and 10–23 % at η = 0.3–0.4 (3D) and φ = 0.4 (2D).
    Where that gives less than ``MIN_LEAD`` (η = 0.5 in 3D, φ = 0.7 in 2D: dense, largely
    crystalline gases whose particles rattle in cages), any lead cost refreshes (+1–5 % at
    ``a`` = 0.08–0.25), so there is none. Open boxes (no density) and 1D lines keep ``a = 0``.
    In the shearing sheet the shear flow carries a particle straight for many skins between
    collisions, so it leads by ``SHEAR_LEAD`` (anchors near the radial edges excepted,
    :func:`hsim.engine.events.anchor_point`): at N = 4000, τ = 0.25, the refreshes per orbit
    fell from 1.09 to 0.67 million and the CPU time per orbit by 29 %.
    """
    rad = np.asarray(rad, float)
    if bc == SHEAR and rad.size:
        return SHEAR_LEAD
    if bc in (OPEN, SHEAR) or len(L) == 1 or rad.size == 0:
        return 0.0
    phi = min(packing_fraction(rad, L), 0.99)
    if phi <= 0.0:
        return 0.0
    path = mean_free_path(phi, len(L), sigma=2.0)  # λ/R: spheres of radius 1
    f = float(np.max(np.asarray(skin, float) / rad)) if np.all(rad > 0) else 0.0
    if f <= 0.0:
        return 0.0
    a = min(MAX_LEAD, LEAD_PATHS * path / f)
    return float(a) if a >= MIN_LEAD else 0.0


def _sheet_skin(rad, L):
    """:func:`choose_skin` for the shearing sheet: ``f`` from the surface filling ``φ`` of the
    ``Lx × Ly`` patch (the sheet's neighbours lie around it in a thin layer), ``f ≥ SKIN``,
    within the same minimum-image margin on both edges of the patch.

    A particle strays in an ellipsoid ``q`` = :data:`hsim.boundary.SHEAR_ASPECT` times as long
    in y as its skin (:func:`sheet_aspect`), and lists the anchors within about
    ``2R(1 + f)`` in x and ``2R(1 + q f)`` in y: ``4 φ (1 + f)(1 + q f)`` of them, which ``f``
    keeps near ``NEIGHBOURS``. Measured at N = 4000, τ = 0.25 (no gravity, 100 kicks an
    orbit): against the round skin of ``f = 2.16``, ``q = 8`` and ``f = 0.6–0.8`` made 2.3–3×
    fewer refreshes and ran 2× faster; ``q = 4`` or 16 and ``f`` from 0.6 to 1 were within
    15 % of that."""
    phi = float(np.pi * np.sum(rad ** 2) / (L[0] * L[1]))
    q = SHEAR_ASPECT
    f = SKIN
    if phi > 0:  # the root of 4 φ (1 + f)(1 + q f) = NEIGHBOURS
        c = 1.0 - NEIGHBOURS / (4.0 * phi)
        f = max(SKIN, (-(1.0 + q) + np.sqrt((1.0 + q) ** 2 - 4.0 * q * c)) / (2.0 * q))
    rmax = rad.max()
    f = min(f, 0.9 * (min(L[0], L[1]) / 2 - 2 * rmax) / (4 * rmax))
    if f <= 0:
        raise ValueError(f"box.size: got {L[:2].tolist()}; expected both edges > {4 * rmax:g} "
                         "(twice the largest diameter) for the sheet's minimum images")
    return f * rad


def sheet_aspect(rad, skin, L):
    """The sheet's stray aspect ``q`` and y-reach factor ``g`` (:func:`hsim.boundary.sheet_array`).

    ``q`` is :data:`hsim.boundary.SHEAR_ASPECT`, halved while a listed pair could span half the
    box in y: its anchors lie within ``g (reach_i + reach_j)`` in y and each particle strays
    ``q s`` from its own, and ``2 g reach_max + 2 q s_max`` must stay below ``0.9 Ly/2`` for the
    nearest image to be the one that touches (the margin of :func:`choose_skin`; ``q = 1``
    is its rule). ``g = max_i (R_i + q s_i)/(R_i + s_i)``, rounded up.
    """
    rad = np.asarray(rad, float)
    skin = np.asarray(skin, float)
    if rad.size == 0:
        return 1.0, 1.0
    reach = rad + skin
    q = SHEAR_ASPECT
    while True:
        g = float(np.max((rad + q * skin) / reach)) * (1.0 + 1e-12) if np.all(reach > 0) else 1.0
        if q <= 1.0 or 2.0 * g * reach.max() + 2.0 * q * skin.max() <= 0.45 * L[1]:
            return q, max(g, 1.0)
        q *= 0.5
