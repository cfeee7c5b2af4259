"""The sphere engine: a :class:`~hsim.engine.system.System` and its event loop, behind the
engine protocol (:mod:`hsim.engine.protocol`).

:class:`SphereEngine` runs every collision model but the rigid aggregates: it owns the system
(particle rows), the loop that processes its events (:class:`~hsim.engine.fast.FastEngine` or
:class:`~hsim.engine.reference.ReferenceEngine`, :attr:`SphereEngine.loop`), the resolver, the
collapse rule and the kick of self-gravity and external fields (:class:`hsim.leapfrog.Kick`).

Rows and ids: the fast loop keeps its rows in spatial order (:mod:`hsim.engine.order`), and with
``collisions.model: merge`` the number of rows falls as spheres merge (:mod:`hsim.outcome`).
With ``collisions.model: outcome`` every contact is an outcome
(:class:`hsim.outcome.Fragmentation`): rows may also be added (remnants and fragments, with new
ids up to the run's capacity, the rows of its frames and checkpoints), and :attr:`SphereEngine.genealogy` logs every event
(:mod:`hsim.genealogy`).
:attr:`SphereEngine.ids` holds the original index of the particle in each row; the state,
frames, checkpoints and the collision log are by id, one row per original particle in frames
and checkpoints (id −1 once merged away).

Attributes of the loop (``origin``, ``nn``, ``sorted_at``, ``rebuild`` ...) are reachable on
the engine itself, for tools that inspect it.
"""
import math

import numpy as np

from .. import diagnostics as diag
from ..boundary import OPEN, PERIODIC, Q_SHEAR, SHEAR, WALLS, set_shift, sheet_array
from ..collapse import CollapseRule
from ..errors import SceneError, SimulationError
from ..leapfrog import build_kick
from ..genealogy import Genealogy
from ..outcome import Fragmentation, Merger, OutcomeRule, ParticleView, Products
from ..predict import any_contact_ahead
from ..scene.resolve import collapse_on, collisions_config
from ..resolvers import MERGE, make_resolver
from ..resolvers import Merge as MergeResolver
from . import protocol as P
from .events import (ACCUM_NAMES, SHEET_ACCUM_NAMES, BUDGET, COLLAPSED, COLLISIONS, COUNTER_NAMES, DISSIPATED,
                     EVENTS, INVALID, MERGED, MERGED_ENERGY, MERGES, NO_END, VIRIAL)
from .fast import FastEngine
from .reference import ReferenceEngine
from .system import System

LOOPS = {"fast": FastEngine, "reference": ReferenceEngine}
DEBRIS_NAMES = ("mass", "px", "py", "pz", "lx", "ly", "lz")  # the debris reservoir's totals
CHUNK = 1_000_000  # most events per call of the loop between progress updates (no sync, no effect)
STALL = 1e-12  # a chunk of events spanning less than this many diameter-crossing times stalls
OBSERVABLES = ("kinetic_energy", "momentum", "collisions", "energy_dissipated")
SPIN_OBSERVABLES = ("rotational_energy", "T_rot")


class SphereEngine:
    """Hard spheres of one scene (module docstring).

    ``SphereEngine(scene, particles, checkpoint=None, *, loop=None, resolver=None,
    log_capacity=0)``: ``particles`` is the scene's :class:`~hsim.scene.ParticleData` (``None``
    when continuing from ``checkpoint``, a checkpoint dict); ``loop`` (``"fast"`` or
    ``"reference"``) overrides ``scene.engine``; ``resolver`` replaces the model named in
    ``collisions`` (e.g. a :class:`~hsim.resolvers.UserKernel`); ``log_capacity`` records the
    first collisions as ``(i, j, t)`` in :attr:`collision_log`.
    """

    observe_every = None  # spheres keep no records of their own between frames
    writing = False  # a trajectory is attached (set by the driver)

    def __init__(self, scene, particles, checkpoint=None, *, loop=None, resolver=None,
                 log_capacity=0):
        self.scene = scene
        self.outcome_rule = None
        if resolver is None and scene.collisions.model == "outcome":
            # every contact stops the loop (merge "always"); the outcome step decides
            resolver = MergeResolver(0.0, "always", None, scene.collisions.inertia_factor)
            self.outcome_rule = OutcomeRule.from_scene(scene.collisions)
        self.resolver = resolver or make_resolver(collisions_config(scene))
        self.log_capacity = log_capacity
        ckpt = checkpoint
        self.system = self._system(particles, ckpt)
        self._start_genealogy(ckpt)
        name = loop or scene.engine
        if name not in LOOPS:
            raise ValueError(f"engine: got {name!r}; expected one of {', '.join(LOOPS)}")
        self.name = name
        self.collapse = self._collapse_rule(ckpt)
        self._resume_order(ckpt)
        self.loop = LOOPS[name](self.system, self.resolver, log_capacity=log_capacity,
                                collapse=self.collapse, rows=self._rows_rule(ckpt))
        self.collapse_report = None
        self.kick = build_kick(scene)  # self-gravity, fields and Hill's forces; None without
        self.gravity = self.kick if scene.gravity is not None else None
        self.time = 0.0
        self._keeps_anchors = True  # checkpoints carry anchors (not in files of older hsim)
        self._keeps_order = True  # ... and the loop's row order (idem)
        self._pending = None
        if ckpt is None:
            self.energy_initial = diag.total_energy(self.system, self.resolver)  # + spin
            if self.kick is not None:
                self.energy_initial += self._potential(self._positions(), 0.0)
            self.momentum_initial = diag.momentum(self.system)
            self.momentum_scale = self._momentum_scale()
        else:
            self.restore(ckpt)

    def _momentum_scale(self):
        """The scale momentum drift is measured against, fixed at the start of a run:
        ``√(2 M (K + |W|))``, the total mass times the r.m.s. speed of the kinetic energy plus
        the virial speed of the potential (``W`` of self-gravity and fields, else 0), so that a
        cold cloud has one too (``1`` for a system at rest without either)."""
        s = self.system
        k = diag.kinetic_energy(s)
        w = abs(self._potential(self._positions(), self.time)) if self.kick else 0.0
        return math.sqrt(2.0 * float(np.sum(s.mass)) * (k + w)) or 1.0

    def __getattr__(self, name):
        """Attributes of the event loop (``origin``, ``nn``, ``rebuild`` ...), for inspection."""
        if name.startswith("__") or name == "loop":
            raise AttributeError(name)
        return getattr(self.loop, name)

    # -- construction ------------------------------------------------------------------------
    @staticmethod
    def check(scene, **options):
        """Nothing to refuse before the particles are built (the loop name is checked after)."""

    @property
    def merges(self):
        """True when spheres may merge (the ``merge`` model): the particle count can fall."""
        return self.resolver.kernel_id == MERGE

    def _rows_rule(self, ckpt):
        """How the fast loop orders its rows (:class:`~hsim.engine.fast.FastEngine`): sorted, but
        a resumed run starts in its checkpoint's order, and merging spheres keep theirs by id
        (a merger takes the lowest id and sums its members in id order)."""
        if self.merges:
            return "fixed"
        return "sort" if ckpt is None else "kept"

    def _system(self, particles, ckpt):
        sc = self.scene
        e_wall = sc.box.e if sc.box.kind == "walls" else 1.0
        spin = None
        ids = None
        if ckpt is None:
            p = particles
            pos, vel, rad, mass, box = p.position, p.velocity, p.radius, p.mass, p.box_size
            if self.resolver.needs_spin:
                spin = (np.zeros((len(pos), 3)) if p.spin is None
                        else np.array(p.spin, dtype=np.float64))
        else:
            pos, vel, rad, mass = (ckpt[k] for k in ("position", "velocity", "radius", "mass"))
            box = None if sc.box.kind == "open" else np.asarray(sc.box.size, float)
            if self.resolver.needs_spin:
                spin = ckpt["per_particle"]["spin"]
            if "id" in ckpt["per_particle"]:  # merging scenes: rows of merged-away spheres
                present = ckpt["per_particle"]["id"] >= 0
                ids = ckpt["per_particle"]["id"][present]
                pos, vel, rad, mass = (a[present] for a in (pos, vel, rad, mass))
                spin = None if spin is None else spin[present]
        self.n_initial = len(pos) if ckpt is None else len(ckpt["position"])
        if sc.box.kind == "shearing_sheet":
            box, pos, vel = _sheet_box(sc, pos, vel, ckpt is None)
        bulk = None  # a resumed run keeps its skin: its checkpoint's, or none (older files)
        if ckpt is not None:
            bulk = float(ckpt["accumulators"].get("bulk_skin", 0.0))
        system = System.from_particles(sc.dimension, sc.box.kind, box, pos, vel, rad, mass,
                                       e_wall=e_wall, spin=spin, bulk_skin=bulk)
        if ids is not None:
            system.ids[:] = ids
        if ckpt is not None and system.bc == SHEAR:  # before the anchors are checked against
            set_shift(system.L, float(ckpt["time"]))  # their images, and the loop predicts
        if ckpt is not None and "anchor" in ckpt["per_particle"]:  # older ones: anchors at pos
            system.take_anchors(ckpt["per_particle"]["anchor"][present_rows(ckpt)])
        if ckpt is not None:
            system.ncoll[:] = ckpt["per_particle"]["ncoll"][present_rows(ckpt)]
        if ckpt is not None and system.bc == SHEAR:
            system.slide[:] = ckpt["per_particle"]["slide"][present_rows(ckpt)]
        return system

    def _start_genealogy(self, ckpt):
        """The genealogy and debris of an ``outcome`` run (nothing for other models): a new log
        with room for ``collisions.max_particles`` ids (default four times the initial count),
        or the checkpoint's."""
        self.genealogy = None
        self.debris = None
        if self.outcome_rule is None:
            return
        c = self.scene.collisions
        if ckpt is None:
            from ..scene.collisions import check_min_fragment_mass
            from ..errors import SceneError
            mass = self.system.mass
            check_min_fragment_mass(c, mass)
            capacity = c.max_particles or 4 * len(mass)
            if capacity < len(mass):
                raise SceneError("collisions.max_particles", c.max_particles,
                                 f"at least the initial particle count {len(mass)}")
            self.genealogy = Genealogy.start(mass, capacity)
            self.n_initial = capacity
            self.debris = np.zeros(7)  # mass, momentum (3), angular momentum (3)
        else:
            self.genealogy = Genealogy.from_checkpoint(ckpt)
            acc = ckpt["accumulators"]
            self.debris = np.array([acc[f"debris_{k}"] for k in DEBRIS_NAMES])

    def _resume_order(self, ckpt):
        """Put the rows, all restored by id, into the loop order the checkpoint kept (files of
        an older hsim kept none: rows by id, as that hsim had them)."""
        if ckpt is not None and "engine_row" in ckpt["per_particle"]:
            self.system.permute(_engine_order(ckpt["per_particle"]["engine_row"]
                                              [present_rows(ckpt)]))

    def _collapse_rule(self, ckpt):
        """The scene's collapse handling, or None when it switches nothing on (no cost then).
        The window is the scene's, resolved before (:func:`hsim.scene.resolve.resolve`)."""
        if not collapse_on(self.scene):
            return None
        rule = CollapseRule(self.scene.collapse, self.system, self.resolver,
                            getattr(self.scene.collisions, "min_speed", None))
        self.system.enable_collapse(rule.mode)
        if ckpt is not None:
            rows = present_rows(ckpt)
            self.system.cstate[:] = ckpt["per_particle"]["collapse_times"][rows]
            self.system.cint[:] = ckpt["per_particle"]["collapse_counts"][rows]
        return rule

    def restore(self, ckpt):
        """Take the counters, accumulators, times and leapfrog state of checkpoint ``ckpt``
        (the particle arrays were read when the system was built)."""
        s = self.system
        for k, name in enumerate(COUNTER_NAMES):
            s.counters[k] = ckpt["counters"][name]
        for k, name in enumerate(self._accum_names()):
            s.accum[k] = ckpt["accumulators"][name]
        acc = ckpt["accumulators"]
        self.energy_initial = acc["energy_initial"]
        self.momentum_initial = np.array([acc[f"momentum_initial_{k}"] for k in range(s.dim)])
        self.time = float(ckpt["time"])
        self.loop.origin = self.time
        # files of an older hsim have no momentum scale: it is taken from their state (at the
        # checkpoint's time rather than at the start of the run)
        self.momentum_scale = (acc["momentum_reference"] if "momentum_reference" in acc
                               else self._momentum_scale())
        self.loop.sorted_at = int(acc.get("sorted_at", s.counters[COLLISIONS]))
        if self.kick is not None:
            self.kick.restore(acc)

    # -- state -------------------------------------------------------------------------------
    @property
    def ids(self):
        """The original index of the particle in each row of :attr:`system`."""
        return self.system.ids

    @property
    def state(self):
        """Read-only arrays of the current particle state (positions at :attr:`time`), by id.

        ``id`` is each particle's index in the initial state: row ``k`` is particle ``k`` unless
        spheres merged, and then the rows are the particles left, in increasing id. With spin
        (rough and merging spheres) ``spin`` is each one's angular velocity ``(N, 3)`` (2D:
        ``(0, 0, ω_z)``). With gravity, ``velocity`` is the drift velocity of the open step
        (:meth:`synchronised` closes its half-kick).
        """
        s = self.system
        arrays = {"position": s.positions_at(self.time - self.loop.origin),
                  "velocity": s.vel, "radius": s.rad, "mass": s.mass, "collisions": s.ncoll,
                  "id": s.ids}
        if s.spin.shape[0]:
            arrays["spin"] = s.spin
        if not s.identity_order:
            by_id = np.argsort(s.ids, kind="stable")
            arrays = {k: v[by_id] for k, v in arrays.items()}
        return {k: _frozen(v) for k, v in arrays.items()}

    @property
    def collision_log(self):
        """The first ``log_capacity`` collisions as ``(i, j, t)``: particle ids ``i < j``."""
        return self.loop.log

    def counts(self):
        """``{events, collisions}`` so far (cheap)."""
        c = self.system.counters
        return {"events": int(c[EVENTS]), "collisions": int(c[COLLISIONS])}

    def budget_count(self):
        """What ``run(events=n)`` counts: collisions and wall events."""
        return self.system.counters[EVENTS]

    def synchronised(self, t=None):
        """``(position, velocity)`` at absolute time ``t`` (default :attr:`time`), in copies:
        the particles need not be synchronised there. With gravity the velocities are those of
        a synchronised point of the kick–drift–kick step: inside a step opened at ``t₀`` with
        ``v(t₀) + a h/2``, ``v(t) = v + a(x(t)) (t − t₀ − h/2)``, which at the step's end is its
        closing half-kick exactly (``docs/theory.md`` §7); closed steps need nothing."""
        t = self.time if t is None else t
        s = self.system
        pos = np.ascontiguousarray(s.positions_at(t - self.loop.origin))
        k = self.kick
        vel = s.velocities_at(t - self.loop.origin) if s.bc == SHEAR else s.vel
        if k is None or not k.open:
            return pos, vel
        return pos, k.synchronised(t, pos, vel, s.mass)

    def _potential(self, pos, t):
        """The potential energy of the kick's terms (self-gravity and fields) at ``t``."""
        return self.kick.potential_energy(pos, self.system.mass, t)

    def diagnostics(self, overlap=True, t=None):
        """Energy, momenta, counters, dissipated energy and the largest overlap, at absolute time
        ``t`` (default :attr:`time`), from the synchronised velocities (:meth:`synchronised`).

        ``max_overlap`` is the largest ``1 − r/(R_i + R_j)`` over all pairs (0 if none overlap;
        always computed: the listed pairs are cheap).
        """
        t = self.time if t is None else t
        pos, vel = self.synchronised(t)
        self.loop.overlap_time = t - self.loop.origin  # the sheet's images at the positions' time
        d = diag.snapshot(self.system, self.loop, t - self.loop.origin, pos, vel)
        d["time"] = t
        if self.kick is not None:
            d["potential_energy"] = self._potential(pos, t)
            d["total_energy"] = d.get("total_energy", d["kinetic_energy"]) + d["potential_energy"]
            if self.kick.moving:  # the energy fields on paths gave the particles so far
                d["field_work"] = self.kick.work(pos, self.system.mass, t)
        d.update(self.observables(t, vel))
        if self.system.bc == SHEAR:  # the ring observables: only sheets pay for them
            d.update(diag.sheet_observables(self.system, pos, vel, self.scene.box.omega, t,
                                            self._sheet_G()))
            d.update({k: float(self.system.accum[len(ACCUM_NAMES) + q])
                      for q, k in enumerate(SHEET_ACCUM_NAMES)})
            d["shear_work"] += self._pending_fold_work(t)
        if self.debris is not None:  # the outcome model's debris reservoir
            d["debris_mass"] = float(self.debris[0])
            d["debris_momentum"] = self.debris[1:1 + self.system.dim].copy()
        return d

    def _accum_names(self):
        """The accumulators this run keeps: a sheet's two more (``shear_work``,
        ``collisional_flux``) after the others, in their slots."""
        return ACCUM_NAMES + (SHEET_ACCUM_NAMES if self.system.bc == SHEAR else ())

    def _pending_fold_work(self, t):
        """The shear's work at the folds of particles that crossed the radial boundary by
        ``t`` but are stored unfolded until their next event or sync (``Σ m Δ(v_y²)/2``)."""
        s = self.system
        vy = s.velocities_at(t - self.loop.origin)[:, 1]
        moved = vy != s.vel[:, 1]
        return float(0.5 * np.sum(s.mass[moved] * (vy[moved] ** 2 - s.vel[moved, 1] ** 2)))

    def _sheet_G(self):
        """The gravitational constant of a sheet's self-gravity (``None`` without)."""
        return None if self.scene.gravity is None else float(self.scene.gravity.G)

    def observables(self, t=None, vel=None):
        """Thermodynamic observables of the run so far (``docs/theory.md`` §4).

        - ``temperature``: ``Σ m v²/(N d)`` now, per translational degree of freedom;
        - ``collision_rate``: ``ω = 2 C/(N t)``, collisions per particle per unit time (each
          collision counts for both partners), over the run from ``t = 0``;
        - ``pressure``: ``P = (N T + Σ_coll σ|Δp| /(d t))/V`` from the collision virial over the
          run, with the kinetic part from the final ``T`` (exact for elastic runs, where ``T`` is
          conserved); ``None`` for an open box, which has no volume;
        - ``compressibility``: ``Z = PV/(N T)`` (``None`` when ``P`` is).
        """
        s = self.system
        n = s.n
        t = self.time if t is None else t
        vel = s.vel if vel is None else vel
        temp = float(np.sum(s.mass[:, None] * vel ** 2) / (n * s.dim)) if n else 0.0
        rate = 2.0 * float(s.counters[COLLISIONS]) / (n * t) if n and t > 0 else 0.0
        pressure = z = None
        if s.bc not in (OPEN, SHEAR) and n and t > 0:
            volume = float(np.prod(s.L))
            pressure = (n * temp + float(s.accum[VIRIAL]) / (s.dim * t)) / volume
            z = pressure * volume / (n * temp) if temp > 0 else None
        return {"temperature": temp, "collision_rate": rate, "pressure": pressure,
                "compressibility": z}

    def summary(self, status, wall_s, cpu_s):
        """The run summary (the names later tools rely on; never rename them).

        Energies are taken at a synchronised point of the gravity step (:meth:`diagnostics`).
        ``momentum_drift`` is ``max_k |P_k − P_0,k|`` over the scale fixed at the start
        (:meth:`_momentum_scale`), the debris' momentum counted in ``P`` (``outcome`` runs,
        which also report ``debris_mass``); ``None`` between walls or in external fields, which
        do not conserve momentum (``momentum_conserved`` says which). With fields, the potential
        energy includes theirs, ``energy_error`` discounts the work of fields on paths
        (``field_work``), and ``kick_step_min``/``kick_step_last`` are the smallest and the
        last kick step. A shearing sheet's ``energy_error`` discounts the shear's work
        (``shear_work``: at radial crossings and in collisions across the radial boundary, the
        viscous heating ``(3/2) Ω P_xy Lx Ly`` integrated), and its ``ring`` holds the ring
        observables and the units."""
        d = self.diagnostics()
        e_final = d["total_energy"]  # translational + rotational
        e0 = self.energy_initial
        fields = self.kick.fields if self.kick is not None else []
        # walls, fields and the Coriolis force of a sheet take momentum
        conserved = self.system.bc not in (WALLS, SHEAR) and not fields
        work = d.get("field_work", 0.0)
        drift = None
        if conserved:
            p = d["momentum"] + d.get("debris_momentum", 0.0)  # the debris' share accounted
            drift = float(np.max(np.abs(p - self.momentum_initial),
                                 initial=0.0)) / self.momentum_scale
        coll = int(self.system.counters[COLLISIONS])
        return {
            "status": status, "time": self.time, "events": d["events"],
            "collisions": coll, "wall_s": wall_s, "cpu_s": cpu_s,  # the rate: the driver's
            "energy_initial": e0, "energy_final": e_final,
            "energy_dissipated": d["energy_dissipated"],
            "relative_energy_change": (e_final - e0) / abs(e0) if e0 else 0.0,
            # what the integrator and round-off lost: dissipation (and merging) accounted for
            "energy_error": (e_final + d["energy_dissipated"] + d["energy_merged"] - work
                             - d.get("shear_work", 0.0) - e0)
            / abs(e0) if e0 else 0.0,
            "potential_energy": d.get("potential_energy"),
            "momentum_drift": drift, "momentum_conserved": conserved,
            "max_overlap": d["max_overlap"],
            "n_particles": self.system.n, "engine": self.name,
            "wall_events": d["wall_events"], "refreshes": d["refreshes"],
            "merges": d["merges"],
            **{k: d[k] for k in ("temperature", "collision_rate", "pressure", "compressibility")},
            "collapse": self.collapse_report,
            **({} if self.genealogy is None else {
                "debris_mass": d["debris_mass"], "outcomes": self.genealogy.n_events,
                "bounces": self.genealogy.bounces}),
            **(self._kick_report(work) if fields else {}),
            **({"ring": self._ring_report(d), "shear_work": d["shear_work"]}
               if self.system.bc == SHEAR else {}),
        }

    def _ring_report(self, d):
        """The summary's ring observables of a sheet (:func:`hsim.diagnostics.
        sheet_observables`) and the units the scene is written in (``box.units``)."""
        names = diag.sheet_observable_shapes(self.system.dim, self.scene.gravity is not None)
        ring = {k: d[k].tolist() if k == "dispersion_tensor" else d[k] for k in names}
        s = self.system
        if self.time > 0:  # the collisional stress and viscosity over the run
            area = float(s.L[0] * s.L[1])
            ring["P_xy_coll"] = d["collisional_flux"] / (self.time * area)
            ring["nu_coll"] = ring["P_xy_coll"] / (1.5 * self.scene.box.omega
                                                   * float(s.mass.sum()) / area)
        ring["units"] = self.scene.box.units
        return ring

    def _kick_report(self, work):
        """The summary's kick steps (and field work) with fields."""
        k = self.kick
        report = {"kick_step_min": k.min_step if k.kicks or k.open else None,
                  "kick_step_last": k.step if k.kicks or k.open else None}
        if k.moving:
            report["field_work"] = work
        return report

    def _positions(self):
        """Contiguous positions now (for the gravity kernels)."""
        return np.ascontiguousarray(self.system.positions_at(self.time - self.loop.origin))

    # -- advancing ---------------------------------------------------------------------------
    def start(self):
        """Before a run: open the kick step a run that ended on a kick left closed."""
        if self.kick is not None and not self.kick.open:
            self.kick_open(P.FULL)

    def record(self):
        """The end of a run: spheres keep no records of their own."""

    def advance(self, t_stop, budget_end):
        """One chunk of events before absolute ``t_stop`` (protocol, :mod:`.protocol`)."""
        s = self.system
        self._before = s.counters[EVENTS]
        self._t_before = float(s.tloc.max(initial=0.0))
        self._chunk = min(CHUNK, max(10_000, 20 * s.n))  # small systems check free flight soon
        # the loop stops at the budget's last collision or wall event itself: returning for
        # the driver to count them cost a call per few events where refreshes outnumber them
        events_end = NO_END if budget_end == math.inf else int(budget_end)
        status = self.loop.run(t_stop - self.loop.origin, self._chunk, events_end)
        if status == COLLAPSED:
            self._collapsed()
            return P.COLLAPSED
        if status == MERGED:
            a, b, t = self.loop.pending_merge()
            if self.outcome_rule is not None:
                self._pending = Fragmentation(a, b, self.loop.origin + t, self.outcome_rule)
            else:
                self._pending = Merger(a, b, self.loop.origin + t)
            return P.OUTCOME
        if status == INVALID:
            raise SimulationError(f"non-finite event time after {s.counters[EVENTS]} events "
                                  f"at t ≈ {self.loop.origin + float(s.tloc.max()):.17g}")
        return P.CHUNK if status == BUDGET else P.REACHED

    def chunk_done(self, t_stop):
        """After a chunk: :data:`~.protocol.FREE_FLIGHT` (synchronised) if nothing can ever
        happen again, else None; raises if the chunk took no time (:meth:`_check_stall`)."""
        s = self.system
        if s.counters[EVENTS] == self._before and t_stop == math.inf and self._free_flight():
            self.stop_at_last_event()
            return P.FREE_FLIGHT
        self._check_stall()  # a whole chunk of events ran
        return None

    def stop_at_last_event(self):
        """Synchronise (light sync) at the last event processed."""
        self.sync(self.loop.origin + float(self.system.tloc.max(initial=0.0)), P.LIGHT)

    def outcome(self):
        """The pending outcome of an :data:`~.protocol.OUTCOME` status (a :class:`Merger`)."""
        return self._pending

    def _collapsed(self):
        """Sync at the collapse and keep its report (particles named by id)."""
        s = self.system
        report = self.collapse.report(s, self.loop.origin)
        for key in ("trigger", "partner"):  # rows, named by id
            report[key] = int(s.ids[report[key]])
        report["particles"] = sorted(int(s.ids[k]) for k in report["particles"])
        self.collapse_report = report
        self.sync(report["time"], P.FULL)

    def _free_flight(self):
        """No pair will ever touch again (checked only after a chunk without any collision).

        In an open box no pair is approaching on a colliding course; in a periodic box nothing
        moves relative to anything else; between walls nothing moves at all.
        """
        s = self.system
        if s.bc == OPEN:
            return not any_contact_ahead(s.pos, s.vel, s.tloc, s.rad, s.L, s.dim, s.bc)
        if s.bc == PERIODIC:
            return s.n <= 1 or bool(np.all(s.vel == s.vel[0]))
        return not np.any(s.vel)

    def _check_stall(self):
        """Raise if a whole chunk of events took no time: spheres locked in contact.

        A ring or lattice of spheres at contact can pass velocities round at dt = 0 for ever
        (or at ~1e-19 apart), which no collapse rule catches for elastic models. A chunk (at
        least 20 events per particle) spanning less than 1e-12 of the time to cross a diameter
        at the r.m.s. speed is that, not physics; the run stops there and says so.
        """
        s = self.system
        t_after = float(s.tloc.max(initial=0.0))
        v2 = float(np.mean(np.sum(s.vel ** 2, axis=1))) if s.n else 0.0
        if v2 == 0.0:
            return
        scale = 2.0 * float(s.rad.min()) / math.sqrt(v2)
        if t_after - self._t_before < STALL * scale:
            t_abs = self.loop.origin + t_after
            self.sync(t_abs, P.FULL)
            err = SimulationError(
                f"stalled at t = {t_abs:.17g}: {self._chunk} events took "
                f"{t_after - self._t_before:.3g} (less than {STALL:g} of the diameter-crossing "
                f"time {scale:.3g}); spheres locked in contact (e.g. a ring or lattice at "
                "contact) pass velocities round without time advancing. Start from a state with "
                "gaps, or use restitution < 1.")
            err.status = "stalled"
            raise err

    def sync(self, t_abs, mode=P.FULL):
        """Everyone to absolute time ``t_abs`` in sync ``mode`` (:mod:`.protocol`): the loop's
        full ``sync`` (``HOLD``: without predicting), its ``sync_light``, or its ``rebase``
        (``KICK``). The state each leaves is all in a checkpoint, anchors included."""
        if mode == P.LIGHT:
            self.loop.sync_light(t_abs)
        elif mode == P.KICK:
            self.loop.rebase(t_abs)
        else:
            self.loop.sync(t_abs, rebuild=mode == P.FULL)
        self.time = t_abs

    # -- kicks (self-gravity and fields) -------------------------------------------------------
    def _kick_positions(self, mode):
        # after a re-base alone (a kick) the rows hold the positions now
        if mode == P.KICK:
            return np.ascontiguousarray(self.system.pos)
        return self._positions()

    def kick_close(self, mode):
        """The closing half-kick of the open step (synchronised in ``mode``)."""
        s = self.system
        lost = self.kick.close_step(self.time, self._kick_positions(mode), s.vel, s.mass, s.rad)
        if lost:  # resting contacts (gravity.contacts: rest) stopped separations
            s.accum[DISSIPATED] += lost

    def kick_open(self, mode, reopen=True):
        """Open the next gravity step (unless ``reopen`` is False) and predict afresh: only the
        events after a kick alone (cells and lists stay valid, :meth:`sync` ``KICK``), everything
        otherwise."""
        if reopen:
            s = self.system
            lost = self.kick.open_step(self.time, self._kick_positions(mode), s.vel, s.mass,
                                       s.rad)
            if lost:
                s.accum[DISSIPATED] += lost
        if mode == P.KICK:
            self.loop.repredict()
        else:
            self.loop.rebuild()

    # -- outcomes (hsim.outcome) --------------------------------------------------------------
    def particles(self):
        """The synchronised rows an outcome reads (:class:`hsim.outcome.ParticleView`), with
        the scene's fields and the time (their potential's change is booked; inside a kick
        step the velocities get the fields' share of the synchronisation,
        :meth:`_field_synchronised`)."""
        s = self.system
        fields = self._outcome_fields()
        return ParticleView(s.pos, self._field_synchronised(fields, s.pos, s.vel, 1.0), s.rad,
                            s.mass, s.spin, s.L, s.bc == PERIODIC, self.resolver.inertia_factor,
                            None if self.gravity is None else self.gravity.G,
                            fields=fields, time=self.time)

    def _field_synchronised(self, fields, pos, vel, sign):
        """``vel`` with the fields' share of the synchronisation (:meth:`synchronised`), ``v +
        sign · a_f(x) (t − t₀ − h/2)`` at ``pos`` inside an open kick step (a copy; ``vel``
        itself otherwise). An outcome reads the rows with ``sign = 1``, so that the kinetic
        energy it books as lost (the debris' included) is the one the diagnostics see, and its
        new rows go back with ``sign = −1``: the closing kick then ends them where a
        synchronised point would. The fields act on each row alone, so the other rows keep
        their synchronised velocities; self-gravity's share is left as it was."""
        k = self.kick
        if not fields or not k.open:
            return vel
        h = sign * (0.5 * k.step - (k.next_kick - self.time))
        v = np.array(vel, dtype=np.float64)
        pos = np.ascontiguousarray(pos, dtype=np.float64)
        for term in fields:
            term.kick(pos, v, None, self.time, h)
        return v

    def _outcome_fields(self):
        """The scene's external fields among the kick's terms, whose ``Σ m Φ`` an outcome
        books (:func:`hsim.outcome.potential_change`); empty without (nothing is imported)."""
        if not getattr(self.scene, "fields", None):
            return ()
        from .. import fields
        return fields.of_kick(self.kick)

    def _keep_field_work(self, fields, pos_before, mass_before, pos_after, mass_after):
        """Keep the work of fields on paths so far (:meth:`hsim.leapfrog.Kick.work`) as it was
        across an outcome at ``t`` inside an open kick step: that work is taken at the rows
        then, ``Σ m [Φ(x, t) − Φ(x, t₀)]``, and the outcome takes no time. So ``field_work``
        loses ``ΔW_f(t) − ΔW_f(t₀)`` (:func:`hsim.fields.potential_change` of the changed rows),
        which also leaves the step's closing trapezoid the work of the old rows up to ``t`` and
        of the new ones after it, to first order."""
        k = self.kick
        moving = [f for f in fields if f.time_dependent]
        if not moving or not k.open:
            return
        from ..fields import potential_change
        t0 = k.next_kick - k.step
        rows = (np.ascontiguousarray(pos_before), np.ascontiguousarray(mass_before),
                np.ascontiguousarray(pos_after), np.ascontiguousarray(mass_after))
        k.field_work -= (potential_change(moving, *rows, self.time)
                         - potential_change(moving, *rows, t0))

    def replace(self, r):
        """Take replacement ``r`` (:class:`hsim.outcome.Replacement`): account for its energy,
        compact the rows and build the system and loop afresh (mass, momentum and angular
        momentum are kept exactly; the kinetic energy lost is dissipated, the change of
        potential energy, self-gravity's and the fields', goes to ``energy_merged``:
        :func:`hsim.outcome.potential_change`)."""
        if isinstance(r, Products):
            self._replace_products(r)
            return
        s = self.system
        body = r.body
        if r.potential_change is not None:
            s.accum[MERGED_ENERGY] -= r.potential_change
        s.accum[DISSIPATED] += body.kinetic_lost
        s.counters[MERGES] += len(body.members) - 1
        s.counters[EVENTS] += 1
        first = body.members[0]
        fields = self._outcome_fields()
        if fields:
            self._keep_field_work(fields, s.pos[body.members], s.mass[body.members],
                                  body.position[None, :], np.array([body.mass]))
        s.pos[first], s.spin[first] = body.position, body.spin
        s.vel[first] = self._field_synchronised(fields, body.position[None, :],
                                                body.velocity[None, :], -1.0)[0]
        s.rad[first], s.mass[first] = body.radius, body.mass
        s.ncoll[first] = int(np.sum(s.ncoll[body.members])) + 1
        keep = r.keep
        cstate, cint = s.cstate, s.cint
        if cstate.shape[0]:
            cstate, cint = cstate[keep].copy(), cint[keep].copy()
            cstate[np.searchsorted(keep, first)] = 0.0
            cint[np.searchsorted(keep, first)] = 0
        new = System(dim=s.dim, bc=s.bc, L=s.L, pos=s.pos[keep], vel=s.vel[keep],
                     rad=s.rad[keep], mass=s.mass[keep], e_wall=s.e_wall, spin=s.spin[keep],
                     ncoll=s.ncoll[keep], cstate=cstate, cint=cint, ids=s.ids[keep],
                     counters=s.counters, accum=s.accum, bulk_skin=s.bulk_skin)
        self._take_system(new)

    def _replace_products(self, r):
        """Take the :class:`hsim.outcome.Products` of an ``outcome`` contact: a bounce changes
        the two rows' velocities and spins; anything else removes the parents' rows, appends
        the children's with new ids, logs the event in :attr:`genealogy` and adds the debris."""
        s = self.system
        if r.potential_change is not None:
            s.accum[MERGED_ENERGY] -= r.potential_change
        s.accum[DISSIPATED] += r.kinetic_lost
        s.counters[EVENTS] += 1
        g = self.genealogy
        fields = self._outcome_fields()
        if r.keeps_ids:
            s.vel[r.parents] = self._field_synchronised(fields, s.pos[r.parents], r.velocity,
                                                        -1.0)
            s.spin[r.parents] = r.spin
            s.ncoll[r.parents] += 1
            g.record_kept(self.time, r.regime, r.speed, r.angle_deg, s.ids[r.parents])
            keep = np.arange(s.n)
            children = 0
        else:
            if fields:
                self._keep_field_work(fields, s.pos[r.parents], s.mass[r.parents], r.position,
                                      r.mass)
            ids = g.new_ids(len(r.mass))
            if ids is None:
                self._too_big(f"{len(r.mass)} new ids beyond the run's",
                              g.capacity)
            g.record(self.time, r.regime, r.speed, r.angle_deg, s.ids[r.parents], ids, r.mass,
                     r.debris_mass, r.debris_momentum, r.debris_angular_momentum)
            self.debris += np.concatenate([[r.debris_mass], r.debris_momentum,
                                           r.debris_angular_momentum])
            if r.regime == 0:
                s.counters[MERGES] += len(r.parents) - 1
            keep = np.setdiff1d(np.arange(s.n), r.parents, assume_unique=True)
            children = len(r.mass)
        cat = np.concatenate
        k = children
        ncoll = np.full(k, int(np.sum(s.ncoll[r.parents])) + 1, dtype=s.ncoll.dtype)
        cstate, cint = s.cstate, s.cint
        if cstate.shape[0]:
            cstate = cat([cstate[keep], np.zeros((k, *cstate.shape[1:]), cstate.dtype)])
            cint = cat([cint[keep], np.zeros((k, *cint.shape[1:]), cint.dtype)])
        vel = self._field_synchronised(fields, r.position[:k], r.velocity[:k], -1.0)
        new = System(dim=s.dim, bc=s.bc, L=s.L, pos=cat([s.pos[keep], r.position[:k]]),
                     vel=cat([s.vel[keep], vel]), rad=cat([s.rad[keep], r.radius[:k]]),
                     mass=cat([s.mass[keep], r.mass[:k]]), e_wall=s.e_wall,
                     spin=cat([s.spin[keep], r.spin[:k]]), ncoll=cat([s.ncoll[keep], ncoll]),
                     cstate=cstate, cint=cint,
                     ids=cat([s.ids[keep], ids if k else np.zeros(0, s.ids.dtype)]).astype(
                         s.ids.dtype), counters=s.counters, accum=s.accum,
                     bulk_skin=s.bulk_skin)
        self._take_system(new)

    def _too_big(self, what, capacity):
        err = SimulationError(
            f"t = {self.time:.17g}: the outcome needs {what} {capacity} "
            "(collisions.max_particles: the most ids); raise it")
        err.status = "too_big"
        raise err

    def _take_system(self, new):
        """Run on with system ``new`` (after an outcome): a loop built afresh, in fixed rows."""
        old = self.loop
        self.system = new
        self.loop = LOOPS[self.name](new, self.resolver, log_capacity=self.log_capacity,
                                     collapse=self.collapse, rows="fixed")
        self.loop.origin = old.origin
        self.loop.inherit_log(old)
        self._pending = None

    # -- output and checkpoints --------------------------------------------------------------
    def output_layout(self):
        """The H5MD writer's layout of this run (:class:`hsim.io.h5md.H5MDWriter` keywords)."""
        s = self.system
        rows = self._rows
        observables = {k: (s.dim,) if k == "momentum" else () for k in self._observables()}
        box_size = None if self.scene.box.kind == "open" else s.edges
        sheet = {}
        if s.bc == SHEAR:  # [Lx, Ly], with Lz if z is periodic; Ω in the box group
            box_size = s.L[:3] if s.dim == 3 and s.L[2] > 0 else s.L[:2]
            observables.update(diag.sheet_observable_shapes(s.dim, self.scene.gravity is not None))
            sheet = {"omega": self.scene.box.omega}
        return dict(dimension=s.dim, box_kind=self.scene.box.kind, box_size=box_size,
                    mass=rows(s.mass), radius=rows(s.rad), ids=rows(self.ids, -1),
                    observables=observables, per_frame=self._per_frame_layout(), **sheet)

    def _per_frame_layout(self):
        """Per-particle arrays of every frame: ``spin`` (3 components) for spinning spheres,
        and ``id``, ``mass``, ``radius`` for merging ones; ``None`` for neither."""
        layout = {}
        if self.system.spin.shape[0]:
            layout["spin"] = (3,)
        if self.merges:
            layout.update({"id": (), "mass": (), "radius": ()})
        return layout or None

    def resume_output(self, path):
        """Continue the trajectory at ``path``: write checkpoints as its others are (a file of
        an older hsim has no anchors and no row order in them)."""
        self._keeps_anchors = _file_keeps(path, "anchor")
        self._keeps_order = _file_keeps(path, "engine_row")
        if not self._keeps_order:
            self.loop.pin_order()

    def _observables(self):
        """The observables written with every frame (the energy terms the scene has)."""
        extra = ("potential_energy", "total_energy") if self.kick is not None else ()
        spin = SPIN_OBSERVABLES if self.system.spin.shape[0] and self.system.dim > 1 else ()
        return OBSERVABLES + spin + extra

    def frame_data(self, t=None):
        """``(position, velocity, observables, per_frame)`` of a frame at absolute time ``t``
        (default :attr:`time`), one row per id. The particles need not be synchronised at ``t``:
        everything is computed in copies (:meth:`synchronised`), nothing is written back, so a
        frame never changes the trajectory."""
        t = self.time if t is None else t
        pos, vel = self.synchronised(t)
        d = self.diagnostics(t=t)
        s = self.system
        names = self._observables()
        if s.bc == SHEAR:
            names += tuple(diag.sheet_observable_shapes(s.dim, self.scene.gravity is not None))
        obs = {k: d[k] for k in names}
        rows = self._rows  # system rows to one row per id
        per_frame = {}
        if s.spin.shape[0]:
            per_frame["spin"] = rows(s.spin)
        if self.merges:
            per_frame.update({"id": rows(self.ids, -1), "mass": rows(s.mass),
                              "radius": rows(s.rad)})
        return rows(pos), rows(vel), obs, per_frame or None

    def _rows(self, a, fill=np.nan):
        """Per-particle ``a`` (by row) in one row per original particle, row ``k`` for id ``k``
        (``fill`` for merged-away ones); ``a`` itself while each row holds its own id."""
        a = np.asarray(a)
        if not self.merges and self.system.identity_order:
            return a
        out = np.full((self.n_initial, *a.shape[1:]), fill,
                      dtype=np.int64 if isinstance(fill, int) else np.float64)
        out[self.ids] = a
        return out

    def checkpoint(self):
        """The engine's state as a checkpoint dict (:mod:`hsim.io.checkpoint`; the driver adds
        ``step``, ``wall_s`` and ``cpu_s``).

        Taken after a sync, so that a resumed run continues bit for bit. A file of an older hsim
        has no anchors in its checkpoints: for it, a full sync re-anchors everyone at the
        positions first, as the run resumed from it will start.
        """
        if not self._keeps_anchors:
            self.sync(self.time, P.FULL)
        s = self.system
        acc = {name: float(s.accum[k]) for k, name in enumerate(self._accum_names())}
        acc["energy_initial"] = float(self.energy_initial)
        acc.update({f"momentum_initial_{k}": float(v) for k, v in enumerate(self.momentum_initial)})
        acc["momentum_reference"] = float(self.momentum_scale)
        if self._keeps_order:
            acc["sorted_at"] = float(self.loop.sorted_at)
        if s.bulk_skin > 0.0:  # an open box's bulk-flow skin (System.bulk_skin), kept on resuming
            acc["bulk_skin"] = float(s.bulk_skin)
        if self.kick is not None:
            acc.update(self.kick.state())
        counters = {name: int(s.counters[k]) for k, name in enumerate(COUNTER_NAMES)}
        if self.genealogy is not None:
            acc.update({f"debris_{k}": float(v) for k, v in zip(DEBRIS_NAMES, self.debris)})
            counters.update(self.genealogy.checkpoint_counters())
        rows = self._rows
        log = {} if self.genealogy is None else {"log": self.genealogy.checkpoint_log()}
        return {
            "time": float(self.time),
            "position": rows(s.positions_at(self.time - self.loop.origin)),
            "velocity": rows(s.vel.copy()),
            "radius": rows(s.rad.copy()), "mass": rows(s.mass.copy()),
            "scene_yaml": self.scene.to_yaml(),
            "counters": counters,
            "accumulators": acc,
            "per_particle": self._per_particle(),
            **log,
        }

    def _per_particle(self):
        """Per-particle state beyond x, v, R, m that a resumed run needs (spin only if used)."""
        s = self.system
        rows = self._rows
        # the anchors set the future refresh events (and so the round-off of the history): a
        # resumed run takes them over, so that it continues after a light sync bit for bit
        arrays = {"ncoll": rows(s.ncoll, -1)}
        if self._keeps_anchors:
            arrays["anchor"] = rows(s.anchor.copy())
        if s.spin.shape[0]:
            arrays["spin"] = rows(s.spin.copy())
        if s.cstate.shape[0]:
            arrays["collapse_times"] = rows(s.cstate.copy())
            arrays["collapse_counts"] = rows(s.cint, -1)
        if self.merges:
            arrays["id"] = rows(self.ids, -1)
        if self.genealogy is not None:
            arrays.update(self.genealogy.checkpoint_arrays())
        if s.bc == SHEAR:  # the re-anchor deadlines set future refreshes
            arrays["slide"] = rows(s.slide.copy())
        if self._keeps_order:  # the row order decides ties of simultaneous events
            arrays["engine_row"] = rows(np.arange(s.n), -1)
        return arrays

    @property
    def live_time(self):
        """The absolute time of the latest event processed (read-only, O(N)): between syncs
        :attr:`time` stays at the last one while the event loop runs on; a progress bar
        shows this."""
        return max(self.time, self.loop.origin + float(self.system.tloc.max(initial=0.0)))


def _sheet_box(scene, pos, vel, fresh):
    """The sheet's kernel array (:func:`hsim.boundary.sheet_array`), its positions, folded into
    the box in y (and a periodic z), and velocities. A fresh scene's particle outside the radial
    range ``[−Lx/2, Lx/2)`` is refused; a generated gas (made in ``[0, Lx) × [0, Ly)``, its
    velocities peculiar) is centred and given the shear flow ``v_y = −(3/2) Ω x`` (a ring patch,
:func:`hsim.rings.patch.ring_patch`, is made centred and with the flow)."""
    box = scene.box
    Lx, Ly = (float(v) for v in box.size)
    Lz = 0.0 if box.z == "open" else float(box.z[0])
    pos = np.array(pos, dtype=np.float64)
    vel = np.array(vel, dtype=np.float64)
    gen = scene.groups[0].generate
    if fresh and gen is not None and gen.kind != "ring_patch":  # a ring patch comes centred
        pos[:, :2] -= 0.5 * np.array([Lx, Ly])
        vel[:, 1] += -Q_SHEAR * box.omega * pos[:, 0]
    if fresh:
        bad = np.flatnonzero(~((pos[:, 0] >= -0.5 * Lx) & (pos[:, 0] < 0.5 * Lx)))
        if bad.size:
            k = int(bad[0])
            raise SceneError("particles.position", pos[k].tolist(),
                             f"x in the radial range [-Lx/2, Lx/2) = [{-0.5 * Lx:g}, {0.5 * Lx:g}) "
                             f"of the shearing sheet (particle {k})")
    pos[:, 1] -= Ly * np.floor(pos[:, 1] / Ly + 0.5)
    if scene.dimension > 2 and Lz > 0:
        pos[:, 2] -= Lz * np.floor(pos[:, 2] / Lz + 0.5)
    return sheet_array(Lx, Ly, Lz, box.omega, 0.0), pos, vel


def present_rows(ckpt):
    """The checkpoint rows that hold particles (all, unless spheres merged away)."""
    ids = ckpt["per_particle"].get("id")
    return slice(None) if ids is None else ids >= 0


def _frozen(a):
    a = np.asarray(a).view()
    a.flags.writeable = False
    return a


def _file_keeps(path, name):
    """Whether the checkpoints of the trajectory at ``path`` carry the per-particle ``name``
    (``anchor``, ``engine_row``: any but a file of an hsim from before they did; a missing or
    unreadable file is the writer's to refuse)."""
    from ..io.checkpoint import GROUP, open_for_read
    try:
        with open_for_read(path) as f:
            return GROUP not in f or name in f[GROUP]["per_particle"]
    except (OSError, ValueError, KeyError):
        return True


def _engine_order(engine_row):
    """The permutation that puts the particles of a checkpoint (by id) into their loop rows."""
    engine_row = np.asarray(engine_row, dtype=np.int64)
    n = len(engine_row)
    if not np.array_equal(np.sort(engine_row), np.arange(n)):
        raise ValueError(f"checkpoint per_particle/engine_row: got {engine_row[:8].tolist()}...; "
                         f"expected a permutation of 0..{n - 1} (a damaged or edited checkpoint)")
    return np.argsort(engine_row)
