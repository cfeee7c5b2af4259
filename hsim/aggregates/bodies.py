"""The rigid-body engine: sticking or bouncing aggregates behind the engine protocol.

Scenes whose ``collisions.model`` is ``stick`` or ``aggregate_bounce`` run on bodies, not
spheres (:mod:`.engine`, the compiled kernels): every sphere starts as a monomer body, sticking
contacts merge bodies into rigid aggregates (mass, momentum and angular momentum conserved;
Richardson 1995, ``docs/theory.md`` §6), bouncing contacts use the inverse-inertia impulse law,
and between events bodies move torque-free. :class:`BodyEngine` implements
:mod:`hsim.engine.protocol` on the arrays of :class:`BodyArrays`; :class:`hsim.Simulation`
drives it as it drives spheres.

**Checkpoints** (:meth:`BodyEngine.checkpoint`, :mod:`hsim.io.checkpoint`) hold the engine's
whole state verbatim: every body array, the member pool (``2N`` rows stored as
``(N, 2, ...)``), the predicted events, the counters and parameters, as per-particle
``agg_<name>``. A run resumed from one therefore continues bit for bit: a checkpoint is taken
at a system time, and the pending predictions made before it are the ones the uninterrupted
run goes on with (the calendar queue is filed afresh from them: it pops every event in the
order of ``(t, body)``, however it is filed). The end of a run (``run(until=t)`` at a time no
other system event syncs at, or a run by event count) synchronises nobody: every body stays at its last
event, where the uninterrupted run has it too (a drift from ``t₁`` to ``t`` and then on to
``t₂`` rounds otherwise than one from ``t₁`` to ``t₂``), and what is reported at ``t`` (state,
bodies, diagnostics, frames, the checkpoint's ``position`` and ``velocity``) is computed in a
copy synchronised there (:meth:`BodyEngine._now`). So a run stopped, checkpointed and resumed
at any time, or just run on, is the uninterrupted run bit for bit (but for a stop within
``10⁻⁹`` of a step from a kick: the schedule moves that kick onto the stop, :mod:`hsim.schedule`);
a checkpoint of an older hsim, synchronised at its stop, continues as it did. The cluster-size
history of a resumed run starts at the checkpoint (the H5MD frames keep the body ids of every
frame).

**Gravity** (``gravity: {G, method, theta, dt}``, open box; ``docs/theory.md`` §7, Richardson et
al. 2000): kick–drift–kick. At a kick every member sphere ``k`` gets ``a_k`` from
:func:`hsim.gravity.accelerations` (members carry their own masses), summed per body into
``F_b = Σ m_k a_k`` and ``τ_b = Σ (x_k − X_b) × m_k a_k`` (:func:`.engine.body_forces`); the
half-kick is ``V_b += F_b/m_b · h/2``, ``L_b += τ_b · h/2`` (world frame). The drift between kicks
is the event engine: exact contacts, torque-free rotation. This is the splitting of
Dullweber, Leimkuhler & McLachlan (1997) with exact free flights, so the energy error is
``O(h²)``. The potential energy reported is the inter-body one,
``W = −G Σ_{k<l, different bodies} m_k m_l/r_kl``; the pairs inside bodies
(``internal_potential_energy``) are constant between merges, and a merge moves the pairs
between the two bodies from ``W`` into it, so the conserved total is
``K + W + W_int + E_dissipated``. With ``collisions.model: outcome`` the kicks skip the free
sphere rows, and a fragmenting impact books its change of ``W + W_int`` (and of the fields'
potential) as ``energy_merged``, which the total adds (:mod:`.outcomes`).

Example::

    import hsim
    sim = hsim.Simulation("configs/aggregation_gas.yaml")
    sim.run(until=20.0)
    print(sim.summary()["largest_cluster"], sim.engine.cluster_size_distribution()[-1]["mean_size"])
"""
import math
from dataclasses import dataclass, fields, replace

import numpy as np

from hsim.boundary import KINDS, PERIODIC
from hsim.engine import calendar
from hsim.engine import protocol as P
from hsim.errors import SceneError, SimulationError
from hsim.leapfrog import build_kick

from . import engine as E
from .grid import G_ON, G_SKIN, MAX_LEVELS, NGF, NGI, crow_size
from .outcomes import BodyOutcomes, check_outcome_scene, pad_particles
from .rotation import THETA_STEP

MODELS = ("stick", "aggregate_bounce")
CHUNK = 200_000  # contacts per call of the compiled loop between progress calls
MAX_ITER = 1_000_000  # conservative-advancement steps before the narrow phase gives up
OBSERVABLES = ("kinetic_energy", "rotational_energy", "momentum", "energy_dissipated",
               "n_bodies", "largest_cluster", "energy_error", "angular_momentum_error")
GRAVITY_OBSERVABLES = ("potential_energy", "internal_potential_energy", "total_energy")
# fields a checkpoint stores verbatim as agg_<name>: one row per body slot (N of them) ...
# (the calendar queue is filed afresh from ev_t; files of an older hsim also hold a heap)
BODY_ARRAYS = ("X", "Xu", "V", "q", "L", "I", "m", "rho", "tloc", "alive", "start", "cnt", "ver",
               "owner", "ev_t", "ev_code", "ev_pver", "ev_ma", "ev_mb")
# ... and the member pool, 2N rows, stored as (N, 2, ...)
POOL_ARRAYS = ("pool_off", "pool_rad", "pool_sph")
# the calendar queue's arrays, in its kernels' order after ev_t (not state: filed afresh)
QUEUE_ARRAYS = ("heap", "hkey", "hpos", "bnext", "bprev", "bhead", "qi", "qf")
GRAVITY_STATE = ("gravity_step", "gravity_next_kick", "gravity_open", "gravity_kicks")
BROAD_PHASES = ("all_pairs", "cells")
# from this many spheres broad_phase=None predicts through the cell grid; below it over all
# pairs (the regression scenes, N <= 300, keep the history they were recorded with)
CELLS_FROM = 512


@dataclass
class BodyArrays:
    """Every array of the body engine (:mod:`.engine`'s array protocol), for ``N`` spheres and
    as many body slots. Vectors have 3 columns (``z = 0`` in 2D); int arrays are int64 unless
    marked."""

    # -- bodies, one row per slot
    X: np.ndarray  # (N, 3) centre of mass, wrapped into a periodic box
    Xu: np.ndarray  # (N, 3) centre of mass, unwrapped (angular momentum bookkeeping)
    V: np.ndarray  # (N, 3) velocity of the centre of mass
    q: np.ndarray  # (N, 4) orientation quaternion, body → world
    L: np.ndarray  # (N, 3) angular momentum about the centre of mass (world frame)
    I: np.ndarray  # (N, 3) principal moments of inertia
    m: np.ndarray  # (N,) mass
    rho: np.ndarray  # (N,) bounding radius about the centre of mass
    tloc: np.ndarray  # (N,) local time the body's state is at
    alive: np.ndarray  # (N,) 1 for a live body, 0 for a slot merged away
    start: np.ndarray  # (N,) first pool row of the body's members
    cnt: np.ndarray  # (N,) number of members
    ver: np.ndarray  # (N,) version, bumped at every change (lazy invalidation)
    # -- member pool, 2N rows (a merged block is appended at iparams[I_TOP])
    pool_off: np.ndarray  # (2N, 3) member offsets in the body frame
    pool_rad: np.ndarray  # (2N,) member radii
    pool_sph: np.ndarray  # (2N,) member sphere index (-1 for an empty row)
    owner: np.ndarray  # (N,) the body each sphere belongs to
    # -- predicted events and the calendar queue (hsim.engine.calendar)
    ev_t: np.ndarray  # (N,) time of the body's next event
    ev_code: np.ndarray  # (N,) partner body, or REFRESH / NO_EVENT
    ev_pver: np.ndarray  # (N,) the partner's version when predicted
    ev_ma: np.ndarray  # (N,) member of this body in the contact
    ev_mb: np.ndarray  # (N,) member of the partner in the contact
    heap: np.ndarray  # (N,) int32 the current bucket's heap of body slots
    hkey: np.ndarray  # (N,) its keys (event times)
    hpos: np.ndarray  # (N,) int32 each slot's place in the heap, or -1 - its list
    bnext: np.ndarray  # (N,) int32 the next slot in its bucket's list
    bprev: np.ndarray  # (N,) int32 the previous one
    bhead: np.ndarray  # (calendar.n_buckets(N) + 1,) int32 each list's first slot
    qi: np.ndarray  # (7,) int64 the calendar's sizes and current bucket
    qf: np.ndarray  # (2,) its origin and inverse bucket width
    # -- box, parameters and accounting
    box: np.ndarray  # (3,) periodic side lengths (ones for an open box)
    params: np.ndarray  # (NPARAM,) e, e_t, stick_below, tolerance, rotation step, margin
    iparams: np.ndarray  # (NIPARAM,) model, rough, dimension, boundary, pool top, max iterations
    counters: np.ndarray  # (NCOUNT,) int64, named by engine.COUNTER_NAMES
    accum: np.ndarray  # (NACCUM,) dissipated energy
    lcorr: np.ndarray  # (3,) angular momentum of interactions across periodic images
    report: np.ndarray  # (NREPORT,) where a TOO_BIG or NARROW_STALLED status happened
    # -- scratch of the narrow phase
    cand_j: np.ndarray  # (N,) candidate partners
    cand_tb: np.ndarray  # (N,) their broad-phase times
    cand_d: np.ndarray  # (N, 3) their minimum-image separations
    # -- the cell grid of bodies (.grid; one-entry arrays when predictions go over all pairs)
    anc: np.ndarray  # (N, 3) anchors: the centres at the bodies' last predictions
    cellof: np.ndarray  # (N,) the cell of each body's anchor (-1 for none)
    cnext: np.ndarray  # (N,) the next body in its cell's list (-1 at the end)
    cprev: np.ndarray  # (N,) the previous body in its cell's list (-1 at the head)
    chead: np.ndarray  # (n_cells,) the first body of each cell (-1 for an empty cell)
    clev: np.ndarray  # (N,) the level of each body's cell (-1 for none)
    gi: np.ndarray  # (grid.NGI,) int64 the switch, the levels, cells per axis, offsets, counts
    gf: np.ndarray  # (grid.NGF,) the skin, each level's origin and cell edges
    crow: np.ndarray  # (grid.crow_size(n_cells),) int32 the cells' lists as rows, a buffer
    # -- the contact log: the first len(elog) contacts as rows (t, i, j)
    elog: np.ndarray  # (K, 3)
    elog_n: np.ndarray  # (1,) int64 contacts logged

    @classmethod
    def monomers(cls, position, velocity, radius, mass, dim, kappa, n_cells=0, log=0):
        """Every sphere a body of its own, at rest in its frame (no events predicted yet);
        ``n_cells > 0`` turns the cell grid on with room for that many cells, ``log`` is the
        capacity of the contact log."""
        n = len(position)
        rows = n if n_cells else 1
        gi = np.zeros(NGI, dtype=np.int64)
        gi[G_ON] = 1 if n_cells else 0
        grid = dict(anc=np.zeros((rows, 3)), cellof=np.full(rows, -1, dtype=np.int64),
                    cnext=np.full(rows, -1, dtype=np.int64),
                    cprev=np.full(rows, -1, dtype=np.int64),
                    chead=np.full(max(n_cells, 1), -1, dtype=np.int64),
                    clev=np.full(rows, -1, dtype=np.int64), gi=gi, gf=np.zeros(NGF),
                    crow=np.zeros(crow_size(max(n_cells, 1)), dtype=np.int32),
                    elog=np.zeros((log, 3)), elog_n=np.zeros(1, dtype=np.int64))
        X = np.zeros((n, 3))
        X[:, :dim] = position
        V = np.zeros((n, 3))
        V[:, :dim] = velocity
        q = np.zeros((n, 4))
        q[:, 0] = 1.0
        pool_rad = np.zeros(2 * n)
        pool_rad[:n] = radius
        pool_sph = np.full(2 * n, -1, dtype=np.int64)
        pool_sph[:n] = np.arange(n)
        ints = {k: np.zeros(n, dtype=np.int64)
                for k in ("ev_code", "ev_pver", "ev_ma", "ev_mb")}
        return cls(
            X=X, Xu=X.copy(), V=V, q=q, L=np.zeros((n, 3)),
            I=np.repeat((kappa * mass * radius ** 2)[:, None], 3, axis=1),
            m=mass.copy(), rho=radius.copy(), tloc=np.zeros(n),
            alive=np.ones(n, dtype=np.int64), start=np.arange(n, dtype=np.int64),
            cnt=np.ones(n, dtype=np.int64), ver=np.zeros(n, dtype=np.int64),
            pool_off=np.zeros((2 * n, 3)), pool_rad=pool_rad, pool_sph=pool_sph,
            owner=np.arange(n, dtype=np.int64), ev_t=np.full(n, np.inf), hkey=np.zeros(n),
            heap=np.zeros(n, dtype=np.int32), hpos=np.zeros(n, dtype=np.int32),
            bnext=np.zeros(n, dtype=np.int32), bprev=np.zeros(n, dtype=np.int32),
            bhead=np.full(calendar.n_buckets(n) + 1, -1, dtype=np.int32),
            qi=np.zeros(7, dtype=np.int64), qf=np.zeros(2),
            box=np.ones(3), params=np.zeros(E.NPARAM),
            iparams=np.zeros(E.NIPARAM, dtype=np.int64),
            counters=np.zeros(E.NCOUNT, dtype=np.int64), accum=np.zeros(E.NACCUM),
            lcorr=np.zeros(3), report=np.zeros(E.NREPORT), cand_j=np.zeros(n, dtype=np.int64),
            cand_tb=np.zeros(n), cand_d=np.zeros((n, 3)), **ints, **grid)

    def run_args(self):
        """The arrays of :func:`.engine.run`, in its order (every field)."""
        return tuple(getattr(self, f.name) for f in fields(self))

    def predict_args(self):
        """The arrays of :func:`.engine.predict_all` after ``now``."""
        return (self.X, self.Xu, self.V, self.q, self.L, self.I, self.m, self.rho, self.tloc,
                self.alive, self.start, self.cnt, self.ver, self.pool_off, self.pool_rad,
                self.ev_t, self.ev_code, self.ev_pver, self.ev_ma, self.ev_mb, self.box,
                self.params, self.iparams, self.counters, self.cand_j, self.cand_tb, self.cand_d
                ) + self.queue_args() + self.grid_args()

    def queue_args(self):
        """The arrays of the calendar queue (:mod:`hsim.engine.calendar`), in its order after
        ``ev_t``."""
        return tuple(getattr(self, k) for k in QUEUE_ARRAYS)

    def file_events(self):
        """File every body's event in the calendar afresh (:func:`.calendar.build`)."""
        calendar.build(self.ev_t, *self.queue_args())

    def grid_args(self):
        """The arrays of the cell grid, in the order of the compiled kernels."""
        return (self.anc, self.cellof, self.cnext, self.cprev, self.chead, self.clev, self.gi,
                self.gf, self.crow)

    def sync_args(self):
        """The arrays of :func:`.engine.sync_all` after ``t``."""
        return (self.X, self.Xu, self.V, self.q, self.L, self.I, self.tloc, self.alive,
                self.box, self.params, self.iparams)

    def member_args(self):
        """The arrays of :func:`.engine.member_state` before ``pos, vel``."""
        return (self.X, self.V, self.q, self.L, self.I, self.alive, self.start, self.cnt,
                self.pool_off, self.pool_sph)


class BodyEngine(BodyOutcomes):
    """Rigid aggregates of one scene (module docstring).

    ``BodyEngine(scene, particles, checkpoint=None, *, loop=None, resolver=None,
    log_capacity=0, observe_every=None, broad_phase=None, cell_skin=None, contact_log=0)``:
    ``scene`` has ``collisions.model`` ``stick`` or
    ``aggregate_bounce``, dimension 2 or 3 and an open or periodic box; ``particles`` its
    :class:`~hsim.scene.ParticleData` (``None`` when continuing from ``checkpoint``). ``loop``
    may only be ``None`` or ``"fast"`` (there is one body engine); ``resolver`` and
    ``log_capacity`` must stay at their defaults. ``observe_every``: time between records of
    :meth:`cluster_size_distribution` (default ``output.every``, else ``run.until/50``; a
    resumed run keeps the value of the run it continues). ``broad_phase``: ``"cells"``
    predicts through the cell grid of :mod:`.grid` (``O(1)`` bodies per prediction),
    ``"all_pairs"`` over every body (``O(N_bodies)``); ``None`` takes what a checkpoint was
    written with, else cells from :data:`CELLS_FROM` spheres. Both give the same contacts; the
    round-off of their free flights differs (:meth:`contact_log`). ``cell_skin``: the skin
    ``s`` of the grid (default :func:`default_skin`). ``contact_log``: log the first that many
    contacts (:meth:`contact_log`).
    """

    name = "aggregate"
    free_rows = False  # an outcome run: rows no body holds (mass 0) are skipped by the kicks
    writing = False  # a trajectory is attached (set by the driver): set_gravity refuses then

    def __init__(self, scene, particles, checkpoint=None, *, loop=None, resolver=None,
                 log_capacity=0, observe_every=None, broad_phase=None, cell_skin=None,
                 contact_log=0):
        self.check(scene, loop=loop, resolver=resolver, log_capacity=log_capacity,
                   broad_phase=broad_phase, cell_skin=cell_skin, contact_log=contact_log)
        self._grid_opts = (broad_phase, cell_skin, int(contact_log))
        self.scene = sc = scene
        self.kick = _body_kick(sc)  # self-gravity and fields; None without either
        self.gravity = self.kick if sc.gravity is not None else None
        self.time = 0.0
        self.observations = 0
        self._history = []
        ck = checkpoint
        outcome = sc.collisions.model == "outcome"  # hsim.aggregates.outcomes
        self.free_rows = outcome  # rows no body holds: the kicks pass them by
        if ck is None and outcome:
            p = particles
            n0 = len(p.position)
            pos, vel, rad, mass, body, spin = pad_particles(p, self._outcome_capacity(sc, n0))
            self._build(pos, vel, rad, mass, p.box_size, predict=False,
                        cells=self._use_cells(n0))
            self._seed_bodies(body, spin, pos, vel)
            self._kill_padding(n0)
            self._predict_all(0.0)
        elif ck is None:
            p = particles
            seeded = p.body is not None or p.spin is not None
            self._build(p.position, p.velocity, p.radius, p.mass, p.box_size,
                        predict=not seeded, cells=self._use_cells(len(p.position)))
            if seeded:
                self._seed_bodies(p.body, p.spin, p.position, p.velocity)
                self._predict_all(0.0)
        else:
            if "agg_X" not in ck["per_particle"]:
                raise ValueError(f"checkpoint: no per-particle agg_X for a scene of collisions."
                                 f"model {sc.collisions.model} (not written by an aggregate run)")
            acc = ck["accumulators"]
            box = (None if sc.box.kind != "periodic"
                   else np.array([acc[f"box_{k}"] for k in range(sc.dimension)]))
            recorded = ck["counters"].get("grid_on")
            cells = (self._use_cells(len(ck["position"])) if broad_phase is not None
                     or recorded is None else bool(recorded))
            self._build(ck["position"], ck["velocity"], ck["radius"], ck["mass"], box,
                        predict=False, cells=cells)
            self.restore(ck)
            if outcome:
                self._start_outcome(ck)
            if self.momentum_scale is None:
                self.momentum_scale = 1.0  # until the state's own is known
                self.momentum_scale = self._momentum_reference(self.diagnostics(overlap=False))
            if observe_every is None:
                observe_every = None if math.isnan(acc["observe_every"]) else acc["observe_every"]
        if observe_every is None and ck is None:
            observe_every = (sc.output.every if sc.output is not None else
                             sc.run.until / 50 if sc.run.until is not None else None)
        if observe_every is not None and not (math.isfinite(observe_every)
                                              and observe_every > 0):
            raise ValueError(f"observe_every: got {observe_every!r}; expected a positive time")
        self.observe_every = observe_every
        if ck is None and outcome:
            self._start_outcome(None)
        if ck is None:
            d = self.diagnostics(overlap=False)
            self.energy_initial = d["total_energy"]
            self.momentum_initial = d["momentum"].copy()
            self.angular_momentum_initial = d["angular_momentum"].copy()
            self._p_scale = d["momentum_scale"]
            self._l_scale = d["angular_momentum_scale"]
            self.momentum_scale = self._momentum_reference(d)
        self.record()

    def _momentum_reference(self, d):
        """The scale of ``momentum_drift``, fixed at the start: ``√(2 M (K + |W|))`` (kinetic
        energy ``K``, potential ``W`` with gravity), nonzero for a cold cloud; ``1`` at rest
        without gravity (:meth:`hsim.engine.spheres.SphereEngine._momentum_scale`)."""
        w = abs(d.get("potential_energy", 0.0)) + abs(d.get("internal_potential_energy", 0.0))
        return math.sqrt(2.0 * float(np.sum(self.sphere_mass)) * (d["kinetic_energy"] + w)) or 1.0

    # -- construction ------------------------------------------------------------------------
    @staticmethod
    def check(scene, loop=None, resolver=None, log_capacity=0, observe_every=None,
              broad_phase=None, cell_skin=None, contact_log=0):
        """Refuse what the body engine cannot run (before any particle is built), naming the key."""
        sc = scene
        if broad_phase is not None and broad_phase not in BROAD_PHASES:
            raise ValueError(f"broad_phase: got {broad_phase!r}; expected all_pairs, cells or "
                             "None")
        if cell_skin is not None and not (isinstance(cell_skin, (int, float))
                                          and math.isfinite(cell_skin) and cell_skin > 0):
            raise ValueError(f"cell_skin: got {cell_skin!r}; expected a positive length")
        if not (isinstance(contact_log, int) and contact_log >= 0):
            raise ValueError(f"contact_log: got {contact_log!r}; expected a count >= 0")
        c = sc.collisions
        if c.model == "outcome":
            check_outcome_scene(sc)
        elif c.model not in MODELS:
            raise SceneError("collisions.model", c.model, "stick, aggregate_bounce or outcome "
                             "for the body engine (other models run on spheres)")
        if loop not in (None, "fast"):
            raise ValueError(f"engine: got {loop!r}; expected fast (the one aggregate engine)")
        if resolver is not None:
            raise ValueError(f"resolver: got {resolver!r}; expected None (aggregates take their "
                             "collision law from collisions.model)")
        if log_capacity:
            raise ValueError(f"log_capacity: got {log_capacity!r}; expected 0 (no collision log "
                             "for aggregates)")
        if sc.dimension == 1:
            raise SceneError("dimension", 1, f"2 or 3 for collisions.model {c.model} (rigid "
                             "aggregates need a plane or space to spin in)")
        if sc.box.kind == "walls":
            raise SceneError("box.kind", "walls", f"open or periodic for collisions.model "
                             f"{c.model}")
        if sc.gravity is not None and sc.box.kind != "open":  # the scene refuses periodic too
            raise SceneError("gravity", sc.gravity.model_dump(),
                             f"an open box for gravity with collisions.model {c.model}")
        _refuse_contacts(sc)

    def _build(self, position, velocity, radius, mass, box_size, predict=True, cells=False):
        sc = self.scene
        dim = sc.dimension
        position = np.asarray(position, dtype=np.float64)
        n = len(position)
        radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,))
        mass = np.broadcast_to(np.asarray(mass, dtype=np.float64), (n,))
        self.n = n
        self.dim = dim
        self.bc = KINDS[sc.box.kind]
        kappa = getattr(sc.collisions, "inertia_factor", None)
        kappa = (0.4 if dim == 3 else 0.5) if kappa is None else float(kappa)
        self.kappa = kappa
        self.sphere_radius = np.ascontiguousarray(radius, dtype=np.float64)
        self.sphere_mass = np.ascontiguousarray(mass, dtype=np.float64)
        self.cells = cells
        a = self.a = BodyArrays.monomers(position, velocity, self.sphere_radius,
                                         self.sphere_mass, dim, kappa,
                                         n_cells=2 * n + 2 * MAX_LEVELS if cells else 0,
                                         log=self._grid_opts[2])
        if sc.box.kind == "periodic":
            a.box[:dim] = box_size
        if cells:
            skin = self._grid_opts[1]
            a.gf[G_SKIN] = (default_skin(position, self.sphere_radius,
                                         a.box[:dim] if sc.box.kind == "periodic" else None)
                            if skin is None else float(skin))
        r_min = float(self.sphere_radius.min())
        self.margin = 2.0 * float(self.sphere_radius.max())
        a.params[E.P_TOL] = 1e-10 * r_min
        a.params[E.P_THETA] = THETA_STEP
        a.params[E.P_MARGIN] = self.margin
        a.iparams[E.I_DIM] = dim
        a.iparams[E.I_BC] = self.bc
        a.iparams[E.I_TOP] = n
        a.iparams[E.I_MAXITER] = MAX_ITER
        self._set_law(sc.collisions)
        if self.bc == PERIODIC:
            need = 4.0 * float(self.sphere_radius.max()) + self.margin
            if np.any(a.box[:dim] <= need):
                raise SceneError("box.size", a.box[:dim].tolist(),
                                 f"sides > 4 x the largest radius + a diameter = {need:.6g} "
                                 "(aggregates need room for their images)")
        if predict:
            self._predict_all(0.0)

    def _seed_bodies(self, body, spin, position, velocity):
        """Start from the scene's rigid bodies (``particles.body``: spheres of one id form one
        body) and spins (``particles.spin``, world ``ω`` per sphere). Per body: mass
        ``M = Σ m``, centre of mass, the inertia tensor of its members (principal frame,
        :meth:`.rigid.RigidBody.from_spheres`), ``V = Σ m v / M`` and, about the centre of mass,
        ``L = Σ m r × v + Σ κ m R² ω`` (``docs/theory.md`` §6). The body's slot is its lowest
        sphere index, as for bodies that grow by sticking."""
        from .rigid import RigidBody
        a, n, dim, kappa = self.a, self.n, self.dim, self.kappa
        r, m = self.sphere_radius, self.sphere_mass
        p3 = np.zeros((n, 3))
        p3[:, :dim] = position
        v3 = np.zeros((n, 3))
        v3[:, :dim] = velocity
        w = np.zeros((n, 3)) if spin is None else np.asarray(spin, dtype=np.float64)
        ids = np.arange(n) if body is None else np.asarray(body)
        groups = {}
        for i, b in enumerate(ids.tolist()):
            groups.setdefault(b, []).append(i)
        a.alive[:] = 0
        a.cnt[:] = 0
        a.pool_sph[:] = -1
        row = 0
        for members in sorted(groups.values()):
            k = np.array(members)
            slot = members[0]
            mk = m[k]
            M = float(mk.sum())
            if len(k) == 1:
                X, q, off = p3[slot].copy(), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros((1, 3))
                inertia = np.full(3, kappa * m[slot] * r[slot] ** 2)
            else:
                rb = RigidBody.from_spheres(p3[k, :dim], radii=r[k], masses=mk,
                                            inertia_factor=kappa)
                X, q, off, inertia = rb.position, rb.quaternion, rb.offsets, rb.inertia
            V = (mk[:, None] * v3[k]).sum(axis=0) / M
            L = (np.cross(p3[k] - X, mk[:, None] * v3[k]).sum(axis=0)
                 + ((kappa * mk * r[k] ** 2)[:, None] * w[k]).sum(axis=0))
            if dim == 2:
                L[:2] = 0.0
            if self.bc == PERIODIC:
                X = X.copy()
                X[:dim] = np.mod(X[:dim], a.box[:dim])
            a.X[slot], a.Xu[slot], a.V[slot], a.q[slot] = X, X, V, q
            a.L[slot], a.I[slot], a.m[slot] = L, inertia, M
            a.rho[slot] = float(np.max(np.linalg.norm(off, axis=1) + r[k]))
            a.alive[slot], a.start[slot], a.cnt[slot] = 1, row, len(k)
            a.pool_off[row:row + len(k)] = off
            a.pool_rad[row:row + len(k)] = r[k]
            a.pool_sph[row:row + len(k)] = k
            a.owner[k] = slot
            row += len(k)
        a.iparams[E.I_TOP] = row

    def _use_cells(self, n):
        """Whether to predict through the cell grid (the ``broad_phase`` option)."""
        bp = self._grid_opts[0]
        return bp == "cells" if bp is not None else n >= CELLS_FROM

    def contact_log(self):
        """The contacts logged so far (the ``contact_log`` option): ``(t, i, j)`` arrays, the
        time and the two body slots in the order the event was predicted."""
        a = self.a
        k = int(a.elog_n[0])
        return a.elog[:k, 0].copy(), a.elog[:k, 1].astype(np.int64), a.elog[:k, 2].astype(
            np.int64)

    def _predict_all(self, now):
        """Predict every body's event at ``now`` (all synchronised there) and file them in the
        queue afresh."""
        st = E.predict_all(now, *self.a.predict_args())
        if st != E.REACHED:
            raise SimulationError(f"the narrow phase stalled while predicting every body's "
                                  f"event at t = {now:.17g}")

    def restore(self, ck):
        """Put the engine state of checkpoint ``ck`` back (the arrays were just allocated)."""
        a = self.a
        pp, cnt, acc = ck["per_particle"], ck["counters"], ck["accumulators"]
        for k in BODY_ARRAYS + POOL_ARRAYS:
            arr = getattr(a, k)
            arr[...] = np.asarray(pp[f"agg_{k}"]).reshape(arr.shape)
        for k, name in enumerate(E.COUNTER_NAMES):
            a.counters[k] = cnt[name]
        for k in range(E.NIPARAM):
            a.iparams[k] = cnt[f"iparam_{k}"]
        for k in range(E.NPARAM):
            a.params[k] = acc[f"param_{k}"]
        for k in range(3):
            a.lcorr[k] = acc[f"lcorr_{k}"]
        a.accum[E.A_DISSIPATED] = acc["energy_dissipated"]
        a.file_events()
        if self.cells:
            self._restore_grid(ck)
        self.margin = float(a.params[E.P_MARGIN])
        self.observations = int(cnt["observations"])
        self.energy_initial = acc["energy_initial"]
        self.momentum_initial = np.array([acc[f"momentum_initial_{k}"]
                                          for k in range(self.dim)])
        self.angular_momentum_initial = np.array([acc[f"angular_momentum_initial_{k}"]
                                                  for k in range(3)])
        self._p_scale = acc["momentum_scale"]
        self._l_scale = acc["angular_momentum_scale"]
        self.time = float(ck["time"])
        # files of an older hsim have none: the scale of their state at the checkpoint
        self.momentum_scale = (acc["momentum_reference"] if "momentum_reference" in acc
                               else None)
        if self.kick is not None:
            self.kick.restore(acc)

    def _restore_grid(self, ck):
        """The grid of checkpoint ``ck`` back (anchors, cells, skin), or, for a file of an
        all-pairs run, a grid laid out now and every event predicted afresh."""
        a = self.a
        cnt, acc = ck["counters"], ck["accumulators"]
        if cnt.get("grid_on") == 1:
            a.anc[...] = ck["per_particle"]["agg_anc"]
            for k in range(NGI):
                a.gi[k] = cnt[f"grid_gi_{k}"]
            for k in range(NGF):
                a.gf[k] = acc.get(f"grid_gf_{k}", 0.0)  # older files: no radius bounds
            E.rebin_all(a.anc, a.rho, a.alive, self.dim, self.bc, a.gi, a.gf, a.chead, a.cnext,
                        a.cprev, a.cellof, a.clev, a.crow)
        else:
            E.sync_all(float(ck["time"]), *a.sync_args())
            self._predict_all(float(ck["time"]))

    def set_collisions(self, collisions):
        """Switch the contact law from now on, e.g. grow aggregates with ``stick``, then let them
        bounce: ``sim.engine.set_collisions({"model": "aggregate_bounce", "e": 1.0})``.
        ``collisions`` is a ``collisions`` mapping, validated like the scene's (``SceneError``
        naming the key); the inertia factor cannot change (the bodies are built)."""
        from hsim.scene import load_scene
        data = self.scene.to_dict()
        data["collisions"] = collisions
        scene = load_scene(data)
        c = scene.collisions
        if c.model not in MODELS:
            raise SceneError("collisions.model", c.model, "stick or aggregate_bounce")
        kappa = getattr(c, "inertia_factor", None)
        if kappa is not None and kappa != self.kappa:
            raise SceneError("collisions.inertia_factor", kappa,
                             f"the bodies' inertia factor {self.kappa} (or nothing)")
        self.scene = scene
        self._set_law(c)

    def set_gravity(self, gravity):
        """Switch self-gravity on from now on, e.g. grow aggregates first and then let them
        orbit: ``sim.engine.set_gravity({"G": 1.0, "method": "direct", "dt": 0.01})``.
        ``gravity`` is a ``gravity`` mapping, validated like the scene's (open box). The first
        kick happens at the next run. The initial energy gains the potential energy now, so that
        ``energy_error`` goes on measuring ``K + W + W_int + E_dissipated`` against its start.
        Only a run without gravity and without an attached trajectory (whose observables are
        fixed) can switch."""
        from hsim.scene import load_scene
        if self.gravity is not None:
            raise ValueError("set_gravity: the run has gravity already (it cannot change "
                             "mid-run)")
        if self.kick is not None:
            raise ValueError("set_gravity: the run has fields (its kick cannot change mid-run)")
        if self.writing:
            raise ValueError("set_gravity: a trajectory is attached (its observables have no "
                             "potential energy); call it before attach_output")
        data = self.scene.to_dict()
        data["gravity"] = gravity
        scene = load_scene(data)
        if scene.box.kind != "open":
            raise SceneError("gravity", scene.gravity.model_dump(),
                             f"an open box for gravity with collisions.model "
                             f"{scene.collisions.model}")
        _refuse_contacts(scene)
        g = _body_kick(scene)
        pos, _ = self._members(self._now())
        self.energy_initial += g.potential_energy(*self._kick_rows(pos), self.time)
        self.scene = scene
        self.kick = self.gravity = g

    def _set_law(self, c):
        params, iparams = self.a.params, self.a.iparams
        iparams[E.I_ROUGH] = 0
        params[E.P_ET] = 0.0
        params[E.P_STICK_BELOW] = 0.0
        if c.model == "outcome":
            iparams[E.I_MODEL] = E.MODEL_OUTCOME
        elif c.model == "stick":
            iparams[E.I_MODEL] = E.STICK
            params[E.P_STICK_BELOW] = c.stick_below or 0.0
            params[E.P_E] = 1.0 if c.e is None else c.e
        else:
            iparams[E.I_MODEL] = E.BOUNCE
            params[E.P_E] = c.e
            if c.e_t is not None:
                iparams[E.I_ROUGH] = 1
                params[E.P_ET] = c.e_t

    # -- state -------------------------------------------------------------------------------
    @property
    def n_bodies(self):
        """Number of bodies (monomers and aggregates) now."""
        return int(self.a.alive.sum())

    @property
    def state(self):
        """Read-only sphere state now: ``position``, ``velocity`` (``(N, d)``: member centres and
        their velocities ``V + ω × R b``), ``radius``, ``mass`` and ``body`` (the id of the body
        each sphere belongs to: the lowest sphere index that ever merged into it, stable in
        time)."""
        pos, vel = self._members(self._now())
        arrays = {"position": pos[:, :self.dim], "velocity": vel[:, :self.dim],
                  "radius": self.sphere_radius, "mass": self.sphere_mass,
                  "body": self.a.owner}
        return {k: _frozen(np.array(v)) for k, v in arrays.items()}

    @property
    def bodies(self):
        """Read-only body state now, one row per live body: ``id``, ``position`` (centre of
        mass, wrapped), ``velocity``, ``quaternion`` (body → world), ``angular_momentum`` (about
        the centre of mass), ``spin`` (``ω = R I⁻¹ Rᵀ L``), ``inertia`` (principal moments),
        ``mass``, ``n_members``, ``bounding_radius``, ``radius_of_gyration`` (of the member
        centres, mass-weighted: ``R_g² = Σ m_k |x_k − X|²/M``, ``docs/theory.md`` §6). Vectors
        have 3 columns (``z = 0`` in 2D)."""
        a = self._now()
        ids = np.flatnonzero(a.alive)
        cnt = a.cnt[ids]
        first = np.cumsum(cnt) - cnt  # each body's first row among the rows of all of them
        rows = np.arange(int(cnt.sum())) + np.repeat(a.start[ids] - first, cnt)
        w = self.sphere_mass[a.pool_sph[rows]] * np.sum(a.pool_off[rows] ** 2, axis=1)
        rg = (np.sqrt(np.add.reduceat(w, first) / a.m[ids]) if len(ids)
              else np.zeros(0))
        spins = np.array([_spin(a.q[b], a.L[b], a.I[b]) for b in ids]).reshape(-1, 3)
        arrays = {"id": ids, "position": a.X[ids], "velocity": a.V[ids],
                  "quaternion": a.q[ids], "angular_momentum": a.L[ids], "spin": spins,
                  "inertia": a.I[ids], "mass": a.m[ids], "n_members": a.cnt[ids],
                  "bounding_radius": a.rho[ids], "radius_of_gyration": rg}
        return {k: _frozen(np.array(v)) for k, v in arrays.items()}

    def _members(self, a=None):
        a = self.a if a is None else a
        pos = np.zeros((self.n, 3))
        vel = np.zeros((self.n, 3))
        E.member_state(*a.member_args(), pos, vel)
        return pos, vel

    def _synchronised(self):
        """Whether every live body is at :attr:`time` (not after the end of a run, which leaves
        them at their last events, :meth:`sync`)."""
        a = self.a
        return bool(np.all(a.tloc[a.alive != 0] == self.time))

    def _now(self):
        """The body arrays at :attr:`time`: the engine's own when every body is there, else a
        copy synchronised there (the engine's are left at their last events)."""
        return self.a if self._synchronised() else self._copy_at(self.time)

    def _copy_at(self, t):
        """A copy of the body arrays with every live body advanced to absolute time ``t``."""
        a = self.a
        c = replace(a, X=a.X.copy(), Xu=a.Xu.copy(), V=a.V.copy(), q=a.q.copy(),
                    L=a.L.copy(), I=a.I.copy(), tloc=a.tloc.copy())
        E.sync_all(t, *c.sync_args())
        return c

    def _at(self, t):
        """The body arrays at absolute time ``t`` in a copy (the engine's own are left as they
        are, so a frame never changes the trajectory); with an open gravity step, its
        velocities and angular momenta at a synchronised point of it:
        ``V + F/m (t − t₀ − h/2)``, ``L + τ (t − t₀ − h/2)`` (``docs/theory.md`` §7)."""
        if t == self.time and (self.kick is None or not self.kick.open):
            return self._now()
        c = self._copy_at(t)
        g = self.kick
        if g is not None and g.open:
            pos, _ = self._members(c)
            F, T = self._body_forces(pos, t, c)
            h = 0.5 * g.step - (g.next_kick - t)
            live = c.alive != 0
            c.V[live] += F[live] / c.m[live, None] * h
            c.L[live] += T[live] * h
        return c

    def cluster_sizes(self):
        """``{size: count}`` of the live bodies now (size = number of member spheres)."""
        a = self.a
        sizes, counts = np.unique(a.cnt[a.alive != 0], return_counts=True)
        return {int(s): int(k) for s, k in zip(sizes, counts)}

    def cluster_size_distribution(self):
        """The cluster sizes recorded at ``t = 0``, at every ``observe_every`` and at the end of
        each run: a list of ``{time, n_bodies, sizes ({size: count}), mean_size
        (N/n_bodies), weighted_mean_size (Σ s²/Σ s), largest}``."""
        return [dict(h, sizes=dict(h["sizes"])) for h in self._history]

    def observe(self):
        """The observation system event (:class:`hsim.schedule.Observation`): count, record."""
        self.observations += 1
        self.record()

    def record(self):
        """Record the cluster sizes now (replacing a record at the same time)."""
        sizes = self.cluster_sizes()
        s = np.array(list(sizes), dtype=float)
        k = np.array(list(sizes.values()), dtype=float)
        rec = {"time": self.time, "n_bodies": int(k.sum()), "sizes": sizes,
               "mean_size": float((s * k).sum() / k.sum()),
               "weighted_mean_size": float((s * s * k).sum() / (s * k).sum()),
               "largest": int(s.max())}
        if self._history and self._history[-1]["time"] == self.time:
            self._history[-1] = rec
        else:
            self._history.append(rec)

    def counts(self):
        """``{events, collisions}`` so far (collisions are contacts: merges and bounces)."""
        c = self.a.counters
        return {"events": int(c[E.C_EVENTS]), "collisions": int(c[E.C_CONTACTS])}

    def budget_count(self):
        """What ``run(events=n)`` counts: contacts (merges and bounces)."""
        return int(self.a.counters[E.C_CONTACTS])

    def diagnostics(self, overlap=True, t=None):
        """Energies, momenta and their errors, counters and the largest overlap, now.

        ``kinetic_energy`` is translational + rotational; ``total_energy`` is that plus, with
        gravity, ``potential_energy`` (between bodies) and ``internal_potential_energy`` (inside
        bodies; module docstring); ``energy_error`` is
        ``(E_total + E_dissipated + E_merged − E_field_work − E_0)/|E_0|`` (``energy_merged``
        of an outcome run, :mod:`.outcomes`; the work of fields on paths).
        ``angular_momentum`` is the total orbital + spin angular momentum about the origin
        (3-vector; in a periodic box of unwrapped centres, less the image bookkeeping of
        :mod:`.engine`), and ``angular_momentum_error`` is ``max_k |L_k − L_0,k|`` over
        ``Σ_b |X_b × m_b V_b| + |L_b|`` (the larger of its value at the start and now);
        ``momentum_drift`` is ``max_k |P_k − P_0,k|`` over the scale fixed at the start
        (:meth:`_momentum_reference`).
        ``max_overlap`` is the largest ``1 − r/(r_i + r_j)`` over spheres of different bodies
        (all pairs, skipped with ``overlap=False``). Everything is taken at absolute time ``t``
        (default :attr:`time`) from the synchronised step (:meth:`_at`).
        """
        t = self.time if t is None else t
        a = self._at(t)
        alive = a.alive != 0
        m, V, X, L = a.m[alive], a.V[alive], a.Xu[alive], a.L[alive]
        ke_t = float(0.5 * np.sum(m * np.sum(V * V, axis=1)))
        ke_r = float(E.rotational_energies(a.q, a.L, a.I, a.alive).sum())
        P_ = (m[:, None] * V).sum(axis=0)[:self.dim]
        orb = np.cross(X, m[:, None] * V)
        Lt = orb.sum(axis=0) + L.sum(axis=0) - a.lcorr
        p_scale = float(np.sum(m * np.linalg.norm(V, axis=1)))
        l_scale = float(np.sum(np.linalg.norm(orb, axis=1) + np.linalg.norm(L, axis=1)))
        cnt = a.counters
        d = {"time": t, "kinetic_energy": ke_t + ke_r,
             "translational_energy": ke_t, "rotational_energy": ke_r,
             "energy_dissipated": float(a.accum[E.A_DISSIPATED]),
             "momentum": P_, "angular_momentum": Lt,
             "momentum_scale": p_scale, "angular_momentum_scale": l_scale,
             "n_bodies": int(alive.sum()), "largest_cluster": int(a.cnt[alive].max()),
             **{name: int(cnt[k]) for k, name in enumerate(E.COUNTER_NAMES)}}
        d["collisions"] = d["contacts"]
        self._outcome_diagnostics(d)
        P_, Lt = d["momentum"], d["angular_momentum"]
        d["total_energy"] = d["kinetic_energy"]
        pos = None
        k = self.kick
        if k is not None:
            pos, _ = self._members(a)
            w_all = k.potential_energy(*self._kick_rows(pos, a), t)
            w_int = 0.0 if self.gravity is None else float(E.internal_potential(
                pos, self.sphere_mass, a.alive, a.start, a.cnt, a.pool_sph, self.gravity.G))
            d["potential_energy"] = w_all - w_int
            d["internal_potential_energy"] = w_int
            d["total_energy"] = d["kinetic_energy"] + w_all
            d["gravity_kicks"] = k.kicks
            d["gravity_step"] = k.step
            if k.moving:  # the energy fields on paths gave the spheres so far
                d["field_work"] = k.work(*self._kick_rows(pos, a), t)
        if hasattr(self, "energy_initial"):
            e0 = self.energy_initial
            e_net = (d["total_energy"] + d["energy_dissipated"] + d.get("energy_merged", 0.0)
                     - d.get("field_work", 0.0))
            d["energy_error"] = (e_net - e0) / abs(e0) if e0 else 0.0
            d["momentum_drift"] = (float(np.max(np.abs(P_ - self.momentum_initial), initial=0.0))
                                   / self.momentum_scale)
            d["angular_momentum_error"] = (
                float(np.max(np.abs(Lt - self.angular_momentum_initial)))
                / (max(self._l_scale, l_scale) or 1.0))
        if overlap:
            if pos is None:
                pos, _ = self._members(a)
            held = self._held(a)
            d["max_overlap"] = float(E.max_member_overlap(
                pos[held], self.sphere_radius[held], a.owner[held], a.box, self.dim, self.bc))
        return d

    def summary(self, status, wall_s, cpu_s):
        """The run summary: the keys of the sphere engine's that apply, plus ``n_bodies``,
        ``largest_cluster``, ``cluster_sizes`` ({size: count}), ``merges``, ``bounces``,
        ``angular_momentum_error`` and ``energy_error`` (:meth:`diagnostics`; ``energy_final``
        is the total energy, with gravity's potential terms)."""
        d = self.diagnostics()
        coll = d["contacts"]
        e0 = self.energy_initial
        e1 = d["total_energy"]
        nb = d["n_bodies"]
        alive = self.a.alive != 0
        mv2 = float(np.sum(self.a.m[alive] * np.sum(self.a.V[alive] ** 2, axis=1)))
        s = {
            "status": status, "time": self.time, "events": d["events"],
            "collisions": coll, "wall_s": wall_s, "cpu_s": cpu_s,  # the rate: the driver's
            "energy_initial": e0, "energy_final": e1,
            "energy_dissipated": d["energy_dissipated"],
            "relative_energy_change": (e1 - e0) / abs(e0) if e0 else 0.0,
            "energy_error": d["energy_error"], "potential_energy": d.get("potential_energy"),
            "momentum_drift": d["momentum_drift"],
            "momentum_conserved": self.kick is None or not self.kick.fields,  # fields take it
            "max_overlap": d["max_overlap"],
            "n_particles": self.n, "engine": self.name, "wall_events": 0,
            "refreshes": d["refreshes"],
            "temperature": mv2 / (nb * self.dim) if nb else 0.0,  # per body
            "collision_rate": 2.0 * coll / (self.n * self.time) if self.time > 0 else 0.0,
            "pressure": None, "compressibility": None, "collapse": None,
            "n_bodies": nb, "largest_cluster": d["largest_cluster"],
            "cluster_sizes": self.cluster_sizes(), "merges": d["merges"],
            "bounces": d["bounces"], "angular_momentum_error": d["angular_momentum_error"],
        }
        self._outcome_summary(s)
        return s

    # -- advancing ---------------------------------------------------------------------------
    def start(self):
        """Before a run: open the kick step a run that ended on a kick left closed (or one
        :meth:`set_gravity` switched on), at bodies synchronised at :attr:`time`."""
        if self.kick is not None and not self.kick.open:
            E.sync_all(self.time, *self.a.sync_args())
            self.kick_open(P.FULL)

    def advance(self, t_stop, budget_end):
        """One chunk of contacts before absolute ``t_stop`` (protocol, :mod:`hsim.engine.protocol`).
        Raises :class:`~hsim.errors.SimulationError` if a growing aggregate no longer fits the
        periodic box (status ``too_big``) or the contact search cannot decide (``stalled``)."""
        a = self.a
        budget = int(min(CHUNK, budget_end - self.budget_count()))
        st = E.run(*a.run_args(), t_stop, budget)
        if st == E.TOO_BIG:
            self._too_big()
        if st == E.NARROW_STALLED:
            t = float(a.report[0])
            self.sync(t)
            err = SimulationError(
                f"contact search stalled at t = {t:.17g}: {MAX_ITER} conservative-advancement "
                f"steps between bodies {int(a.report[1])} and {int(a.report[2])} "
                "without deciding")
            err.status = "stalled"
            raise err
        if st == E.INVALID:
            raise SimulationError(f"non-finite event time after "
                                  f"{int(a.counters[E.C_EVENTS])} events")
        if st == E.OUTCOME:
            return self._stopped()
        return P.CHUNK if st == E.BUDGET else P.REACHED

    def chunk_done(self, t_stop):
        """After a chunk: bodies always find their last event in the queue (``None``)."""
        return None

    def stop_at_last_event(self):
        """The run ends at the last event processed: :attr:`time` goes there, every body stays
        at its own last event (as :meth:`sync` in mode ``LIGHT``)."""
        a = self.a
        self.sync(max(self.time, float(a.tloc[a.alive != 0].max())), P.LIGHT)

    def sync(self, t, mode=P.FULL):
        """Every body to absolute time ``t`` (one sync for every mode: bodies keep no lists),
        except in mode ``LIGHT``, the end of a run alone: then only :attr:`time` goes to ``t``
        and the bodies stay at their last events, so that the run goes on (or resumes from its
        checkpoint) as if it had not stopped (module docstring); what is reported at ``t`` is
        computed in a synchronised copy (:meth:`_now`)."""
        if mode != P.LIGHT:
            E.sync_all(t, *self.a.sync_args())
        self.time = t

    def _too_big(self):
        a = self.a
        t, i, j, rho, nn = (float(x) for x in a.report)
        self.sync(t)
        box = a.box[:self.dim]
        others = (a.alive != 0) & (np.arange(self.n) != int(i)) & (np.arange(self.n) != int(j))
        r2 = float(a.rho[others].max(initial=0.0))
        err = SimulationError(
            f"at t = {t:.17g} bodies {int(i)} and {int(j)} would stick into an aggregate of "
            f"{int(nn)} spheres with bounding radius {rho:.6g}, too big for the periodic box "
            f"{box.tolist()}: every side must exceed 2 x (its bounding radius + the largest "
            f"other, {r2:.6g}) + {self.margin:.6g} = {2 * (rho + r2) + self.margin:.6g} "
            "(minimum images). Use a bigger box (fewer spheres per volume) or an earlier "
            "run.until.")
        err.status = "too_big"
        raise err

    # -- kicks (self-gravity and fields) -------------------------------------------------------
    def _body_forces(self, pos, t, a=None):
        """``(F, τ)`` per body slot from the member accelerations at ``pos`` ``(N, 3)`` at
        time ``t`` (the sum over the kick's terms, on the rows of :meth:`_kick_rows`)."""
        a = self.a if a is None else a
        acc = np.zeros((self.n, 3))
        acc[self._held(a), :self.dim] = self.kick.accelerations(*self._kick_rows(pos, a), t)
        F = np.zeros((self.n, 3))
        T = np.zeros((self.n, 3))
        E.body_forces(pos, acc, self.sphere_mass, a.X, a.alive, a.start, a.cnt, a.pool_sph, F, T)
        return F, T

    def _kick_rows(self, pos, a=None):
        """``(positions (n, d), masses)`` of the spheres the kick terms act on: every row, or,
        in a run with free rows (:attr:`free_rows`), the rows a body holds (a free row has mass
        0 at the origin: it pulls nothing, has no place in a tree or a step rule, and a body
        sums no acceleration of it)."""
        held = self._held(self.a if a is None else a)
        return pos[held, :self.dim], self.sphere_mass[held]

    def _held(self, a):
        """The sphere rows a body holds: every row (a slice, no copy), or in a run with free
        rows (:attr:`free_rows`) the mask ``owner >= 0``."""
        return a.owner >= 0 if self.free_rows else slice(None)

    def _kick(self, F, T, h):
        """``V_b += F_b/m_b · h``, ``L_b += τ_b · h`` for every live body."""
        a = self.a
        live = a.alive != 0
        a.V[live] += F[live] / a.m[live, None] * h
        a.L[live] += T[live] * h

    def kick_open(self, mode, reopen=True):
        """Half-kick with the forces at the current positions (bodies synchronised), choose
        the step, schedule its closing kick and re-predict every event (nothing when the run
        ends on the kick: the next run opens the step)."""
        if not reopen:
            return
        g = self.kick
        pos, _ = self._members()
        F, T = g.cached if g.cached is not None else self._body_forces(pos, self.time)
        g.cached = None
        g.begin_step(self.time, *self._kick_rows(pos))
        self._kick(F, T, 0.5 * g.step)
        self._predict_all(self.time)

    def kick_close(self, mode):
        """The closing half-kick of the open step (forces kept for the next opening; the
        events are re-predicted when the next step opens)."""
        g = self.kick
        pos, _ = self._members()
        F, T = self._body_forces(pos, self.time)
        g.cached = (F, T)
        self._kick(F, T, 0.5 * g.step)
        g.end_step(self.time, *self._kick_rows(pos))

    # -- output and checkpoints --------------------------------------------------------------
    def output_layout(self):
        """The H5MD writer's layout: besides sphere positions and velocities every frame holds
        per-sphere ``body`` (id), ``body_position`` (its body's centre of mass),
        ``orientation`` (its body's quaternion, body → world) and ``spin`` (its body's ``ω``),
        and the observables of :data:`OBSERVABLES` (with gravity also
        :data:`GRAVITY_OBSERVABLES`)."""
        box = None if self.bc != PERIODIC else self.a.box[:self.dim].copy()
        return dict(dimension=self.dim, box_kind=self.scene.box.kind, box_size=box,
                    mass=self.sphere_mass, radius=self.sphere_radius, ids=np.arange(self.n),
                    observables={k: (self.dim,) if k == "momentum" else ()
                                 for k in self._observables()},
                    per_frame={"body": (), "body_position": (3,), "orientation": (4,),
                               "spin": (3,), **self._outcome_frame_layout()})

    def resume_output(self, path):
        """Continue the trajectory at ``path`` (its checkpoints are of this layout)."""

    def _observables(self):
        return OBSERVABLES + (GRAVITY_OBSERVABLES if self.kick is not None else ())

    def frame_data(self, t=None):
        """``(position, velocity, observables, per_frame)`` of a frame at absolute time ``t``
        (default :attr:`time`), computed in a copy (:meth:`_at`)."""
        t = self.time if t is None else t
        d = self.diagnostics(overlap=False, t=t)
        obs = {k: d[k] for k in self._observables()}
        a = self._at(t)
        owner = a.owner
        spins = np.zeros((self.n, 3))
        for b in np.flatnonzero(a.alive):
            spins[owner == b] = _spin(a.q[b], a.L[b], a.I[b])
        pos, vel = self._members(a)
        return (pos[:, :self.dim], vel[:, :self.dim], obs,
                {"body": owner, "body_position": a.X[owner], "orientation": a.q[owner],
                 "spin": spins, **self._outcome_frame(owner)})

    def checkpoint(self):
        """The engine's state as a checkpoint dict (:mod:`hsim.io.checkpoint`; the driver adds
        ``step``, ``wall_s`` and ``cpu_s``), taken at a system time.

        ``position``/``velocity`` are the member spheres' at :attr:`time` (:meth:`_now`: at the
        end of a run the bodies themselves stay at their last events, which the arrays keep);
        ``per_particle`` holds every engine array ``agg_<name>`` of :data:`BODY_ARRAYS` (one
        row per body slot) and :data:`POOL_ARRAYS` (``2N`` rows as ``(N, 2, ...)``);
        ``counters`` the engine counters, ``iparam_<k>`` and ``observations``; ``accumulators``
        the dissipated energy, the image bookkeeping ``lcorr_<k>``, ``param_<k>``, ``box_<k>``,
        the initial invariants and their scales, ``observe_every`` (NaN for none) and the
        leapfrog's :data:`GRAVITY_STATE` (zeros without gravity, so every file has one schema).
        """
        a = self.a
        n = self.n
        pos, vel = self._members(self._now())
        pp = {f"agg_{k}": getattr(a, k).copy() for k in BODY_ARRAYS}
        for k in POOL_ARRAYS:
            arr = getattr(a, k)
            pp[f"agg_{k}"] = arr.reshape((n, 2) + arr.shape[1:]).copy()
        counters = {name: int(a.counters[k]) for k, name in enumerate(E.COUNTER_NAMES)}
        counters.update({f"iparam_{k}": int(v) for k, v in enumerate(a.iparams)})
        counters["observations"] = int(self.observations)
        counters["grid_on"] = int(self.cells)
        counters.update({f"grid_gi_{k}": int(v) for k, v in enumerate(a.gi)})
        pp["agg_anc"] = a.anc.copy() if self.cells else np.zeros((n, 3))
        acc = {"energy_dissipated": float(a.accum[E.A_DISSIPATED])}
        acc.update({f"param_{k}": float(v) for k, v in enumerate(a.params)})
        acc.update({f"lcorr_{k}": float(v) for k, v in enumerate(a.lcorr)})
        acc.update({f"box_{k}": float(v) for k, v in enumerate(a.box)})
        acc["energy_initial"] = float(self.energy_initial)
        acc.update({f"momentum_initial_{k}": float(v)
                    for k, v in enumerate(self.momentum_initial)})
        acc.update({f"angular_momentum_initial_{k}": float(v)
                    for k, v in enumerate(self.angular_momentum_initial)})
        acc["momentum_scale"] = float(self._p_scale)
        acc["momentum_reference"] = float(self.momentum_scale)
        acc["angular_momentum_scale"] = float(self._l_scale)
        acc.update({f"grid_gf_{k}": float(v) for k, v in enumerate(a.gf)})
        acc["observe_every"] = math.nan if self.observe_every is None else float(
            self.observe_every)
        acc.update(self.kick.state() if self.kick is not None
                   else dict.fromkeys(GRAVITY_STATE, 0.0))
        ck = {
            "time": float(self.time),
            "position": pos[:, :self.dim].copy(), "velocity": vel[:, :self.dim].copy(),
            "radius": self.sphere_radius.copy(), "mass": self.sphere_mass.copy(),
            "scene_yaml": self.scene.to_yaml(), "counters": counters, "accumulators": acc,
            "per_particle": pp,
        }
        self._outcome_checkpoint(ck)
        return ck

    @property
    def live_time(self):
        """The absolute time of the latest event processed (read-only, O(N)): between syncs
        :attr:`time` stays at the last one while the event loop runs on; a progress bar
        shows this."""
        a = self.a
        return max(self.time, float(a.tloc[a.alive != 0].max(initial=self.time)))


def default_skin(position, radius, box):
    """The grid's skin when none is given: half the mean spacing of the spheres,
    ``s = ½ (V/N)^(1/d)`` (``V`` the periodic box, else the bounding box of the spheres), and at
    least the largest radius. Wider skins mean fewer re-predictions, narrower ones fewer bodies
    per prediction; in dilute gases this one sits near the fastest
    (benchmarks/bench_aggregates.py)."""
    position = np.asarray(position, dtype=np.float64)
    n, dim = position.shape
    r = float(np.max(radius))
    side = (np.asarray(box, dtype=np.float64) if box is not None
            else np.maximum(np.ptp(position, axis=0), 2.0 * r))
    return max(r, 0.5 * (float(np.prod(side)) / n) ** (1.0 / dim))


def _body_kick(scene):
    """The kick of an aggregate run (:func:`hsim.leapfrog.build_kick`, ``None`` without gravity
    and fields) plus ``cached``, the forces of the last closing kick (reused by the next opening
    at the same positions). The kicks themselves are :meth:`BodyEngine.kick_open` and
    :meth:`BodyEngine.kick_close`, which act on bodies with the terms' accelerations."""
    kick = build_kick(scene)
    if kick is not None:
        kick.cached = None
    return kick


def _refuse_contacts(scene):
    """Resting contacts in the kick (``gravity.contacts: rest``, :mod:`hsim.contacts`) act on
    spheres; the body engine kicks bodies and has none."""
    if scene.gravity is not None and scene.gravity.contacts != "none":
        raise SceneError("gravity.contacts", scene.gravity.contacts,
                         f"none for collisions.model {scene.collisions.model} (resting contacts "
                         "in the kick are for the sphere engine)")


def _spin(q, L, I):
    from .rigid import spin_of
    w = np.empty(3)
    spin_of(q, L, I, w)
    return w


def _frozen(a):
    a = np.asarray(a).view()
    a.flags.writeable = False
    return a
