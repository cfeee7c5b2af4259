"""The public API: :class:`Simulation`, the driver between system events.

A run alternates between the compiled (or reference) event loop and the Python driver. The
driver owns a timeline of *system events* (frames, checkpoints, the end of the run); the engine
processes collisions until the next one, then everyone is synchronised to that exact time, the
time origin is re-based there and the queue is rebuilt. A run resumed from a checkpoint therefore
continues from exactly the bits of the uninterrupted run.

Example::

    sim = hsim.Simulation.from_yaml("configs/three_ball_collapse.yaml")
    sim.run(until=5.0)
    print(sim.diagnostics()["collisions"])
"""
import math
import time as _time

import numpy as np

from . import diagnostics as diag
from . import merge as merging
from .boundary import OPEN, PERIODIC
from .collapse import CollapseError, CollapseRule
from .errors import SimulationError
from .predict import any_contact_ahead
from .engine.events import (ACCUM_NAMES, BUDGET, COLLAPSED, COLLISIONS, COUNTER_NAMES, DISSIPATED,
                            EVENTS, INVALID, MERGED, MERGED_ENERGY, MERGES, NO_END, VIRIAL)
from .engine.fast import FastEngine
from .engine.reference import ReferenceEngine
from .engine.system import System
from .leapfrog import Leapfrog
from .resolvers import MERGE, make_resolver
from .scene import Scene, build_particles, load_scene

ENGINES = {"fast": FastEngine, "reference": ReferenceEngine}
CHUNK = 1_000_000  # most events per call of the loop between progress updates (no sync, no effect)
STALL = 1e-12  # a chunk of events spanning less than this many diameter-crossing times stalls
OBSERVABLES = ("kinetic_energy", "momentum", "collisions", "energy_dissipated")
AGGREGATE_MODELS = ("stick", "aggregate_bounce")  # run by hsim.aggregates.simulation


class Simulation:
    """An event-driven hard-sphere simulation of one scene.

    ``Simulation(scene)`` takes a scene mapping, a YAML path or a :class:`~hsim.scene.Scene`;
    ``engine`` (``"fast"`` or ``"reference"``) overrides ``scene.engine``; ``resolver`` replaces
    the model named in ``collisions`` (e.g. a :class:`~hsim.resolvers.UserKernel`);
    ``log_capacity`` records the first collisions as ``(i, j, t)`` in :attr:`collision_log`.

    :attr:`ids` holds the original index of the particle in each row of :attr:`system`: the
    fast engine keeps its rows in spatial order (:mod:`hsim.engine.order`), and with
    ``collisions.model: merge`` the number of particles falls as spheres merge
    (:mod:`hsim.merge`). :attr:`state`, frames, checkpoints and the collision log are by id, one
    row per original particle in frames and checkpoints (id −1 once merged away).
    """

    def __new__(cls, scene=None, **kwargs):
        """Scenes of rigid aggregates (``collisions.model: stick | aggregate_bounce``) run on
        the body engine: ``Simulation(scene)`` is then an
        :class:`~hsim.aggregates.simulation.AggregateSimulation` with the same surface."""
        if cls is Simulation:
            loaded = scene if isinstance(scene, Scene) else load_scene(scene)
            if loaded.collisions.model in AGGREGATE_MODELS:
                from .aggregates.simulation import AggregateSimulation
                return AggregateSimulation(loaded, **kwargs)
            sim = super().__new__(cls)
            sim._loaded = loaded  # validated once: __init__ takes it instead of loading again
            return sim
        return super().__new__(cls)

    def __init__(self, scene, *, engine=None, resolver=None, log_capacity=0, _checkpoint=None):
        loaded = self.__dict__.pop("_loaded", None)
        self.scene = loaded if loaded is not None else (
            scene if isinstance(scene, Scene) else load_scene(scene))
        self.resolver = resolver or make_resolver(self._collisions_config())
        self.log_capacity = log_capacity
        self.system = self._system(_checkpoint)
        name = engine or self.scene.engine
        if name not in ENGINES:
            raise ValueError(f"engine: got {name!r}; expected one of {', '.join(ENGINES)}")
        self.engine_name = name
        self.collapse = self._collapse_rule(_checkpoint)
        self._resume_order(_checkpoint)
        self.engine = ENGINES[name](self.system, self.resolver, log_capacity=log_capacity,
                                    collapse=self.collapse, rows=self._rows_rule(_checkpoint))
        self.collapse_report = None
        self.gravity = Leapfrog(self.scene.gravity, self.system) if self.scene.gravity else None
        self.time = 0.0
        self._keeps_anchors = True  # checkpoints carry anchors (not in files of older hsim)
        self._keeps_order = True  # ... and the engine's row order (idem)
        self.frame = 0
        self.status = "ready"
        self.wall_s = 0.0
        self.cpu_s = 0.0
        self._writer = None
        if _checkpoint is None:
            self.energy_initial = diag.total_energy(self.system, self.resolver)  # + spin
            if self.gravity is not None:
                self.energy_initial += self.gravity.potential_energy(self._positions())
            self.momentum_initial = diag.momentum(self.system)
        else:
            self._restore(_checkpoint)

    # -- construction ------------------------------------------------------------------------
    def _collisions_config(self):
        cfg = self.scene.collisions.model_dump()
        if cfg["model"] == "merge" and self.scene.gravity is not None:
            cfg["G"] = self.scene.gravity.G
        return cfg

    def _rows_rule(self, ckpt):
        """How the fast engine orders its rows (:class:`~hsim.engine.fast.FastEngine`): sorted,
        but a resumed run starts in its checkpoint's order, and merging spheres keep theirs by
        id (a merger takes the lowest id and sums its members in id order)."""
        if self.merges:
            return "fixed"
        return "sort" if ckpt is None else "kept"

    @property
    def merges(self):
        """True when spheres may merge (the ``merge`` model): the particle count can fall."""
        return self.resolver.kernel_id == MERGE

    @classmethod
    def from_yaml(cls, path, overrides=(), **kwargs):
        """Load a scene file, apply ``key=value`` overrides, build the simulation."""
        return cls(load_scene(path, overrides), **kwargs)

    @classmethod
    def from_checkpoint(cls, path, **kwargs):
        """Continue from a checkpoint file, or from the last checkpoint inside an H5MD file."""
        from .io.checkpoint import load_checkpoint
        ckpt = load_checkpoint(path)
        return cls(load_scene(_yaml_mapping(ckpt["scene_yaml"])), _checkpoint=ckpt, **kwargs)

    def _system(self, ckpt):
        sc = self.scene
        e_wall = sc.box.e if sc.box.kind == "walls" else 1.0
        spin = None
        if ckpt is None:
            p = build_particles(sc)
            pos, vel, rad, mass, box = p.position, p.velocity, p.radius, p.mass, p.box_size
            if self.resolver.needs_spin:
                spin = np.zeros((len(pos), 3))
            self.n_initial = len(pos)
            ids = None
        else:
            pos, vel, rad, mass = (ckpt[k] for k in ("position", "velocity", "radius", "mass"))
            box = None if sc.box.kind == "open" else np.asarray(sc.box.size, float)
            if self.resolver.needs_spin:
                spin = ckpt["per_particle"]["spin"]
            self.n_initial = len(pos)
            ids = None
            if "id" in ckpt["per_particle"]:  # merging scenes: rows of merged-away spheres
                present = ckpt["per_particle"]["id"] >= 0
                ids = ckpt["per_particle"]["id"][present]
                pos, vel, rad, mass = (a[present] for a in (pos, vel, rad, mass))
                spin = None if spin is None else spin[present]
        system = System.from_particles(sc.dimension, sc.box.kind, box, pos, vel, rad, mass,
                                       e_wall=e_wall, spin=spin)
        if ids is not None:
            system.ids[:] = ids
        if ckpt is not None and "anchor" in ckpt["per_particle"]:  # older ones: anchors at pos
            system.take_anchors(ckpt["per_particle"]["anchor"][self._present_rows(ckpt)])
        if ckpt is not None:
            system.ncoll[:] = ckpt["per_particle"]["ncoll"][self._present_rows(ckpt)]
        return system

    def _resume_order(self, ckpt):
        """Put the rows, all restored by id, into the engine order the checkpoint kept (files of
        an older hsim kept none: rows by id, as that hsim had them)."""
        if ckpt is not None and "engine_row" in ckpt["per_particle"]:
            self.system.permute(_engine_order(ckpt["per_particle"]["engine_row"]
                                              [self._present_rows(ckpt)]))

    @property
    def ids(self):
        """The original index of the particle in each row of :attr:`system`."""
        return self.system.ids

    def _collapse_rule(self, ckpt):
        """The scene's collapse handling, or None when it switches nothing on (no cost then).

        The default detection window depends on the initial velocities, so it is resolved into
        the scene here (and travels with it into checkpoints).
        """
        cfg = self.scene.collapse
        min_speed = getattr(self.scene.collisions, "min_speed", None)
        if not (cfg.detect or cfg.tc is not None or cfg.min_travel is not None
                or min_speed is not None):
            return None
        rule = CollapseRule(cfg, self.system, self.resolver, min_speed)
        if cfg.window is None:
            self.scene = self.scene.model_copy(
                update={"collapse": cfg.model_copy(update={"window": rule.window})})
        self.system.enable_collapse(rule.mode)
        if ckpt is not None:
            rows = self._present_rows(ckpt)
            self.system.cstate[:] = ckpt["per_particle"]["collapse_times"][rows]
            self.system.cint[:] = ckpt["per_particle"]["collapse_counts"][rows]
        return rule

    @staticmethod
    def _present_rows(ckpt):
        """The checkpoint rows that hold particles (all, unless spheres merged away)."""
        ids = ckpt["per_particle"].get("id")
        return slice(None) if ids is None else ids >= 0

    def _restore(self, ckpt):
        s = self.system
        for k, name in enumerate(COUNTER_NAMES):
            s.counters[k] = ckpt["counters"][name]
        for k, name in enumerate(ACCUM_NAMES):
            s.accum[k] = ckpt["accumulators"][name]
        acc = ckpt["accumulators"]
        self.energy_initial = acc["energy_initial"]
        self.momentum_initial = np.array([acc[f"momentum_initial_{k}"] for k in range(s.dim)])
        self.wall_s, self.cpu_s = acc["wall_s"], acc["cpu_s"]
        self.time = float(ckpt["time"])
        self.frame = int(ckpt["step"])
        self.engine.origin = self.time
        self.engine.sorted_at = int(acc.get("sorted_at", s.counters[COLLISIONS]))
        if self.gravity is not None:
            self.gravity.restore(acc)

    # -- state -------------------------------------------------------------------------------
    @property
    def state(self):
        """Read-only arrays of the current particle state (positions at :attr:`time`), by id.

        ``id`` is each particle's index in the initial state: row ``k`` is particle ``k`` unless
        spheres merged, and then the rows are the particles left, in increasing id.
        """
        s = self.system
        arrays = {"position": s.positions_at(self.time - self.engine.origin),
                  "velocity": s.vel, "radius": s.rad, "mass": s.mass, "collisions": s.ncoll,
                  "id": s.ids}
        if not s.identity_order:
            by_id = np.argsort(s.ids, kind="stable")
            arrays = {k: v[by_id] for k, v in arrays.items()}
        return {k: _frozen(v) for k, v in arrays.items()}

    @property
    def collision_log(self):
        """The first ``log_capacity`` collisions as ``(i, j, t)``: particle ids ``i < j``."""
        return self.engine.log

    def diagnostics(self):
        """Energy, momenta, counters, dissipated energy and the largest overlap, now.

        ``max_overlap`` is the largest ``1 − r/(R_i + R_j)`` over all pairs (0 if none overlap).
        """
        d = diag.snapshot(self.system, self.engine, self.time - self.engine.origin)
        d["time"] = self.time
        if self.gravity is not None:
            d["potential_energy"] = self.gravity.potential_energy(self._positions())
            d["total_energy"] = d.get("total_energy", d["kinetic_energy"]) + d["potential_energy"]
        d.update(self.observables())
        return d

    def _positions(self):
        """Contiguous positions now (for the gravity kernels)."""
        return np.ascontiguousarray(self.system.positions_at(self.time - self.engine.origin))

    # -- running -----------------------------------------------------------------------------
    def run(self, until=None, events=None, progress=None):
        """Run to absolute time ``until`` and/or for ``events`` more collisions and wall events.

        Frames and checkpoints of the scene's ``output`` are written on the way at their exact
        times. ``progress`` is an optional callable ``progress(sim)`` called between chunks.
        Returns the final status: ``completed`` (reached ``until``), ``max_events``,
        ``free_flight`` (no ``until``, and no event can ever happen again: in an open box no
        pair can touch, or nothing moves at all) or
        ``collapsed`` (an inelastic collapse was detected: :attr:`collapse_report` says where;
        under ``collapse.action: error`` a :class:`~hsim.collapse.CollapseError` is raised).
        """
        if until is None and events is None:
            raise ValueError("run: give until=<time> and/or events=<count>")
        t_end = math.inf if until is None else float(until)
        if not t_end >= self.time:
            raise ValueError(f"run.until: got {until!r}; expected a time >= the current {self.time}")
        budget_end = math.inf if events is None else self.system.counters[EVENTS] + int(events)
        wall0, cpu0 = _time.perf_counter(), _time.process_time()
        try:
            status = self._drive(t_end, budget_end, progress)
        finally:
            self.wall_s += _time.perf_counter() - wall0
            self.cpu_s += _time.process_time() - cpu0
        self.status = status
        return status

    def _drive(self, t_end, budget_end, progress):
        s = self.system
        if self.gravity is not None and not self.gravity.open:
            self.gravity.open_step(self.time, self._positions())
            self.engine.rebuild()
        while True:
            t_sys, kinds = self._next_system_event(t_end)
            before = s.counters[EVENTS]
            t_before = float(s.tloc.max(initial=0.0))
            chunk = min(CHUNK, max(10_000, 20 * s.n))  # small systems check free flight soon
            # the loop stops at the budget's last collision or wall event itself: returning for
            # the driver to count them cost a call per few events where refreshes outnumber them
            events_end = NO_END if budget_end == math.inf else int(budget_end)
            status = self.engine.run(t_sys - self.engine.origin, chunk, events_end)
            if status == COLLAPSED:
                return self._collapsed()
            if status == MERGED:
                self._merge()
                if s.counters[EVENTS] >= budget_end:
                    return "max_events"
                s = self.system
                continue
            if status == INVALID:
                raise SimulationError(f"non-finite event time after {s.counters[EVENTS]} events "
                                      f"at t ≈ {self.engine.origin + float(s.tloc.max()):.17g}")
            if progress is not None:
                progress(self)
            if status == BUDGET:
                if s.counters[EVENTS] >= budget_end:
                    self._sync(self.engine.origin + float(s.tloc.max()), light=True)
                    return "max_events"
                if s.counters[EVENTS] == before and t_sys == math.inf and self._free_flight():
                    self._sync(self.engine.origin + float(s.tloc.max()), light=True)
                    return "free_flight"
                self._check_stall(chunk, t_before)  # a whole chunk of events ran
                continue
            if kinds == {"kick"}:
                self._kick(t_sys)
                continue
            if t_sys == math.inf:  # REACHED at t = inf: no event is left, ever
                self._sync(self.engine.origin + float(s.tloc.max(initial=0.0)), light=True)
                return "free_flight"
            kick = "kick" in kinds
            # frames and checkpoints take the full sync: fresh anchors spare refreshes for a
            # while (N = 10^5, η = 0.4: the next 10 collisions per particle take 130 ms less,
            # the rebuild 53 ms more); the end of a run alone takes the light one
            self._sync(t_sys, rebuild=not kick, light=kinds == {"end"})
            if kick:
                self.gravity.close_step(self._positions())
            self._system_event(kinds)
            if kick and "end" not in kinds:
                self.gravity.open_step(self.time, self._positions())
            if kick:
                self.engine.rebuild()
            if "end" in kinds:
                return "completed"

    def _kick(self, t_abs):
        """A kick alone: close the step and open the next one, re-predicting only the events.

        Everyone stays within its skin of its anchor, so cells and neighbour lists remain valid
        (a kick that falls on a frame or checkpoint takes the full sync instead).
        """
        self.engine.rebase(t_abs)
        self.time = t_abs
        pos = np.ascontiguousarray(self.system.pos)
        self.gravity.close_step(pos)
        self.gravity.open_step(t_abs, pos)
        self.engine.repredict()

    def _merge(self):
        """Sync at the merging contact, merge (:mod:`hsim.merge`), rebuild system and engine.

        Mass, momentum and angular momentum are kept exactly; the kinetic energy lost is
        dissipated, the potential taken inside the merged sphere goes to ``energy_merged``.
        """
        a, b, t = self.engine.pending_merge()
        self._sync(self.engine.origin + t, rebuild=False)
        s = self.system
        periodic = s.bc == PERIODIC
        body = merging.merge_group(a, b, s.pos, s.vel, s.rad, s.mass, s.spin,
                                   self.resolver.inertia_factor, s.L, periodic)
        if self.gravity is not None:
            s.accum[MERGED_ENERGY] -= merging.potential_change(body, s.pos, s.mass,
                                                               self.gravity.G)
        s.accum[DISSIPATED] += body.kinetic_lost
        s.counters[MERGES] += len(body.members) - 1
        s.counters[EVENTS] += 1
        first = body.members[0]
        s.pos[first], s.vel[first], s.spin[first] = body.position, body.velocity, body.spin
        s.rad[first], s.mass[first] = body.radius, body.mass
        s.ncoll[first] = int(np.sum(s.ncoll[body.members])) + 1
        keep = merging.compact(body, s.n)
        cstate, cint = s.cstate, s.cint
        if cstate.shape[0]:
            cstate, cint = cstate[keep].copy(), cint[keep].copy()
            cstate[np.searchsorted(keep, first)] = 0.0
            cint[np.searchsorted(keep, first)] = 0
        new = System(dim=s.dim, bc=s.bc, L=s.L, pos=s.pos[keep], vel=s.vel[keep],
                     rad=s.rad[keep], mass=s.mass[keep], e_wall=s.e_wall, spin=s.spin[keep],
                     ncoll=s.ncoll[keep], cstate=cstate, cint=cint, ids=s.ids[keep],
                     counters=s.counters, accum=s.accum)
        old = self.engine
        self.system = new
        self.engine = ENGINES[self.engine_name](new, self.resolver,
                                                log_capacity=self.log_capacity,
                                                collapse=self.collapse, rows="fixed")
        self.engine.origin = old.origin
        self.engine.inherit_log(old)
        if self.gravity is not None:
            self.gravity.system = new

    def _collapsed(self):
        """Sync at the collapse, keep its report; raise under ``collapse.action: error``."""
        s = self.system
        report = self.collapse.report(s, self.engine.origin)
        for key in ("trigger", "partner"):  # rows, named by id
            report[key] = int(s.ids[report[key]])
        report["particles"] = sorted(int(s.ids[k]) for k in report["particles"])
        self.collapse_report = report
        self._sync(self.collapse_report["time"])
        if self.collapse.action == "error":
            self.status = "collapsed"
            raise CollapseError(self.collapse_report)
        return "collapsed"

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

    def _check_stall(self, chunk, t_before):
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
        if t_after - t_before < STALL * scale:
            t_abs = self.engine.origin + t_after
            self._sync(t_abs)
            self.status = "stalled"
            raise SimulationError(
                f"stalled at t = {t_abs:.17g}: {chunk} events took {t_after - t_before:.3g} "
                f"(less than {STALL:g} of the diameter-crossing time {scale:.3g}); spheres "
                "locked in contact (e.g. a ring or lattice at contact) pass velocities round "
                "without time advancing. Start from a state with gaps, or use restitution < 1.")

    def _sync(self, t_abs, rebuild=True, light=False):
        """The engine's full ``sync`` at ``t_abs``, or its ``sync_light`` (anchors, cells and lists
        kept): the state either leaves is all in a checkpoint, anchors included."""
        if light:
            self.engine.sync_light(t_abs)
        else:
            self.engine.sync(t_abs, rebuild=rebuild)
        self.time = t_abs

    def _next_system_event(self, t_end):
        """The next system time after ``self.time`` and what happens there."""
        times = {"end": t_end}
        if self.gravity is not None:
            times["kick"] = self.gravity.next_kick
        out = self.scene.output
        if self._writer is not None and out is not None:
            times["frame"] = (self.frame + 1) * out.every
            k = max(1, round(out.checkpoint_every / out.every))  # checkpoints fall on frames
            times["checkpoint"] = (self.frame // k + 1) * k * out.every
        if "kick" in times:  # a kick a hair from a frame or the end happens there (1e-9 of a step)
            tol = 1e-9 * self.gravity.step
            for name, v in times.items():
                if name != "kick" and abs(times["kick"] - v) <= tol:
                    times["kick"] = v
                    self.gravity.next_kick = v
        t = min(times.values())
        return t, {name for name, v in times.items() if v == t}

    def _system_event(self, kinds):
        if self._writer is None:
            return
        if "frame" in kinds or "checkpoint" in kinds:
            self.frame += 1 if "frame" in kinds else 0
            self._write_frame()
        if "checkpoint" in kinds:
            self._writer.write_checkpoint(self.checkpoint())

    # -- output ------------------------------------------------------------------------------
    def attach_output(self, path=None, resume=False):
        """Open the scene's H5MD trajectory (or ``path``) and write the current frame."""
        from .io.h5md import H5MDWriter
        out = self.scene.output
        if out is None:
            raise ValueError("output: the scene has no output section (give path and every)")
        s = self.system
        rows = self._rows
        path = path or out.path
        if resume:
            self._keeps_anchors = _file_keeps(path, "anchor")
            self._keeps_order = _file_keeps(path, "engine_row")
            if not self._keeps_order:
                self.engine.pin_order()
        self._writer = H5MDWriter(
            path, scene_yaml=self.scene.to_yaml(), dimension=s.dim,
            box_kind=self.scene.box.kind,
            box_size=None if self.scene.box.kind == "open" else s.L,
            mass=rows(s.mass), radius=rows(s.rad), ids=rows(self.ids, -1),
            observables={k: (s.dim,) if k == "momentum" else () for k in self._observables()},
            checkpoint_template=self.checkpoint(), resume=resume,
            per_frame={"id": (), "mass": (), "radius": ()} if self.merges else None)
        if not resume:
            self._write_frame()
            self._writer.write_checkpoint(self.checkpoint())

    def _observables(self):
        """The observables written with every frame (the energy terms the scene has)."""
        extra = ("potential_energy", "total_energy") if self.gravity is not None else ()
        return OBSERVABLES + extra

    def close(self):
        """Flush and close the trajectory file, if any."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def _write_frame(self):
        d = self.diagnostics()
        obs = {k: d[k] for k in self._observables()}
        s = self.system
        rows = self._rows  # system rows to one row per id
        per_frame = None
        if self.merges:
            per_frame = {"id": rows(self.ids, -1), "mass": rows(s.mass), "radius": rows(s.rad)}
        self._writer.write_frame(self.frame, self.time,
                                 rows(s.positions_at(self.time - self.engine.origin)),
                                 rows(s.vel), obs, per_frame)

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
        """The full state as a checkpoint dictionary (:mod:`hsim.io.checkpoint`).

        Taken after a sync, so that ``Simulation.from_checkpoint`` continues bit for bit. A file of
        an older hsim has no anchors in its checkpoints: for it, a full sync re-anchors everyone
        at the positions first, as the run resumed from it will start.
        """
        if not self._keeps_anchors:
            self._sync(self.time)
        s = self.system
        acc = {name: float(s.accum[k]) for k, name in enumerate(ACCUM_NAMES)}
        acc["energy_initial"] = float(self.energy_initial)
        acc.update({f"momentum_initial_{k}": float(v) for k, v in enumerate(self.momentum_initial)})
        acc["wall_s"], acc["cpu_s"] = float(self.wall_s), float(self.cpu_s)
        if self._keeps_order:
            acc["sorted_at"] = float(self.engine.sorted_at)
        if self.gravity is not None:
            acc.update(self.gravity.state())
        rows = self._rows
        return {
            "time": float(self.time), "step": int(self.frame),
            "position": rows(s.positions_at(self.time - self.engine.origin)),
            "velocity": rows(s.vel.copy()),
            "radius": rows(s.rad.copy()), "mass": rows(s.mass.copy()),
            "scene_yaml": self.scene.to_yaml(),
            "counters": {name: int(s.counters[k]) for k, name in enumerate(COUNTER_NAMES)},
            "accumulators": acc,
            "per_particle": self._per_particle(),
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
        if self._keeps_order:  # the row order decides ties of simultaneous events
            arrays["engine_row"] = rows(np.arange(s.n), -1)
        return arrays

    def save_checkpoint(self, path):
        """Write a standalone checkpoint file (atomically: a crash never leaves a torn file)."""
        from .io.checkpoint import save_checkpoint
        save_checkpoint(path, self.checkpoint())

    def summary(self):
        """The run summary (the names later tools rely on; never rename them)."""
        d = self.diagnostics()
        e_final = d["total_energy"]  # translational + rotational
        scale = float(np.sum(self.system.mass * np.linalg.norm(self.system.vel, axis=1))) or 1.0
        drift = float(np.max(np.abs(d["momentum"] - self.momentum_initial), initial=0.0)) / scale
        coll = int(self.system.counters[COLLISIONS])
        return {
            "status": self.status, "time": self.time, "events": d["events"],
            "collisions": coll, "wall_s": self.wall_s, "cpu_s": self.cpu_s,
            "collisions_per_s": coll / self.cpu_s if self.cpu_s > 0 else 0.0,
            "energy_initial": self.energy_initial, "energy_final": e_final,
            "energy_dissipated": d["energy_dissipated"],
            "relative_energy_change": (e_final - self.energy_initial) / abs(self.energy_initial)
            if self.energy_initial else 0.0,
            # what the integrator and round-off lost: dissipation (and merging) accounted for
            "energy_error": (e_final + d["energy_dissipated"] + d["energy_merged"]
                             - self.energy_initial)
            / abs(self.energy_initial) if self.energy_initial else 0.0,
            "potential_energy": d.get("potential_energy"),
            "momentum_drift": drift, "max_overlap": d["max_overlap"],
            "n_particles": self.system.n, "engine": self.engine_name,
            "wall_events": d["wall_events"], "refreshes": d["refreshes"],
            "merges": d["merges"],
            **{k: d[k] for k in ("temperature", "collision_rate", "pressure", "compressibility")},
            "collapse": self.collapse_report,
        }

    def observables(self):
        """Thermodynamic observables of the run so far (REFERENCE.md §4).

        - ``temperature``: ``Σ m v²/(N d)`` now, per translational degree of freedom;
        - ``collision_rate``: ``ω = 2 C/(N t)``, collisions per particle per unit time (each
          collision counts for both partners), over the run from ``t = 0``;
        - ``pressure``: ``P = (N T + Σ_coll σ|Δp| /(d t))/V`` from the collision virial over the
          run, with the kinetic part from the final ``T`` (exact for elastic runs, where ``T`` is
          conserved); ``None`` for an open box, which has no volume;
        - ``compressibility``: ``Z = PV/(N T)`` (``None`` when ``P`` is).
        """
        s = self.system
        n, t = s.n, self.time
        temp = float(np.sum(s.mass[:, None] * s.vel ** 2) / (n * s.dim)) if n else 0.0
        rate = 2.0 * float(s.counters[COLLISIONS]) / (n * t) if n and t > 0 else 0.0
        pressure = z = None
        if s.bc != OPEN and n and t > 0:
            volume = float(np.prod(s.L))
            pressure = (n * temp + float(s.accum[VIRIAL]) / (s.dim * t)) / volume
            z = pressure * volume / (n * temp) if temp > 0 else None
        return {"temperature": temp, "collision_rate": rate, "pressure": pressure,
                "compressibility": z}


def _frozen(a):
    a = np.asarray(a).view()
    a.flags.writeable = False
    return a


def _yaml_mapping(text):
    import yaml
    return yaml.safe_load(text)


def _file_keeps(path, name):
    """Whether the checkpoints of the trajectory at ``path`` carry the per-particle ``name``
    (``anchor``, ``engine_row``: any but a file of an hsim from before they did; a missing or
    unreadable file is the writer's to refuse)."""
    from .io.checkpoint import GROUP, open_for_read
    try:
        with open_for_read(path) as f:
            return GROUP not in f or name in f[GROUP]["per_particle"]
    except (OSError, ValueError, KeyError):
        return True


def _engine_order(engine_row):
    """The permutation that puts the particles of a checkpoint (by id) into their engine rows."""
    engine_row = np.asarray(engine_row, dtype=np.int64)
    n = len(engine_row)
    if not np.array_equal(np.sort(engine_row), np.arange(n)):
        raise ValueError(f"checkpoint per_particle/engine_row: got {engine_row[:8].tolist()}...; "
                         f"expected a permutation of 0..{n - 1} (a damaged or edited checkpoint)")
    return np.argsort(engine_row)
