"""The public API: :class:`Simulation`, one driver for every engine.

A run alternates between the engine's event loop and this driver. The driver owns the schedule
of *system events* (:mod:`hsim.schedule`: frames, checkpoints, observations, gravity kicks, the
end of the run); the engine processes collisions until the next one, then everyone is
synchronised to that exact time. A run resumed from a checkpoint therefore continues from
exactly the bits of the uninterrupted run.

The engine is chosen from the scene (:func:`engine_class`): spheres
(:class:`hsim.engine.spheres.SphereEngine`) or rigid aggregates for ``collisions.model: stick |
aggregate_bounce`` (:class:`hsim.aggregates.bodies.BodyEngine`); both follow
:mod:`hsim.engine.protocol`.

Example::

    sim = hsim.Simulation.from_yaml("configs/three_ball_collapse.yaml")
    sim.run(until=5.0)
    print(sim.diagnostics()["collisions"])
"""
import contextlib
import math
import signal
import threading
import time as _time

import numpy as np

from . import outcome as outcomes
from . import schedule
from .collapse import CollapseError
from .disk import radius_factor
from .engine import protocol as P
from .errors import SimulationError
from .scene.detection import is_hindsight
from .scene.resolve import on_bodies, resolve
from .scene import Scene, build_particles, load_scene

INTERRUPTED = "interrupted"  # the status of a run stopped by request_stop() or a signal


def engine_class(scene):
    """The engine class that runs ``scene``: bodies for the aggregate models, steps for
    ``detection: hindsight`` (:mod:`hsim.engine.hindsight`), else spheres."""
    if is_hindsight(scene):
        from .engine.hindsight import HindsightEngine
        return HindsightEngine
    if on_bodies(scene):
        from .aggregates.bodies import BodyEngine
        return BodyEngine
    from .engine.spheres import SphereEngine
    return SphereEngine


class Simulation:
    """An event-driven simulation of one scene.

    ``Simulation(scene)`` takes a scene mapping, a YAML path or a :class:`~hsim.scene.Scene`.
    Keywords go to the engine: ``engine`` (``"fast"`` or ``"reference"``) overrides
    ``scene.engine``; ``resolver`` replaces the model named in ``collisions`` (e.g. a
    :class:`~hsim.resolvers.UserKernel`); ``log_capacity`` records the first collisions as
    ``(i, j, t)`` in :attr:`collision_log`; ``observe_every`` sets the time between the
    cluster-size records of aggregates.

    :attr:`engine` is the engine of the run (:mod:`hsim.engine.protocol`). Its own names are
    reachable on the simulation too: for spheres ``system``, ``ids``, ``resolver``,
    ``collapse``, ``collapse_report``, ``merges``, ``gravity``, ``collision_log``; for
    aggregates ``bodies``, ``n_bodies``, ``cluster_sizes``, ``cluster_size_distribution``,
    ``set_collisions``, ``set_gravity``, ``observe_every``.
    """

    stopped_by = None  # what stopped the last run early: a signal number, "request", or None
    _stop = None  # a stop requested of the run in progress (request_stop)

    def __init__(self, scene, *, engine=None, _checkpoint=None, **engine_options):
        scene = scene if isinstance(scene, Scene) else load_scene(scene)
        ckpt = _checkpoint
        cls = engine_class(scene)
        cls.check(scene, loop=engine, **engine_options)
        particles = None
        clock = _CompileClock()
        with clock:  # generating a gas and building the engine compile (or load) kernels
            if ckpt is None:
                particles = build_particles(scene)
                scene = resolve(scene, particles)
            else:
                scene = resolve(scene, _CheckpointParticles(ckpt))
            self.engine = cls(scene, particles, ckpt, loop=engine, **engine_options)
        self._engine_options = dict(engine_options, engine=engine)
        self.frame = 0  # frames written (the H5MD step of the last one)
        self.frame_grid = 0  # the last k of the frame grid k · output.every passed
        self.status = "ready"
        self.wall_s = 0.0
        self.cpu_s = 0.0
        self.compile_s = clock.seconds  # compiling in building, compile() and runs
        self._run_compile_s = 0.0  # the part of compile_s inside runs (and so in cpu_s)
        self._writer = None
        self._frame_t = self._checkpoint_t = None  # times of the last frame and checkpoint
        if ckpt is not None:
            acc = ckpt["accumulators"]
            self.wall_s, self.cpu_s = acc["wall_s"], acc["cpu_s"]
            self.compile_s += acc.get("compile_s", 0.0)
            self._run_compile_s = acc.get("run_compile_s", 0.0)
            self.frame = int(ckpt["step"])
            self.frame_grid = int(acc.get("frame_grid", self.frame))
            self._frame_t = self._checkpoint_t = float(ckpt["time"])  # its frame is written

    def __getattr__(self, name):
        """The engine's own names (class docstring)."""
        if name.startswith("__") or name == "engine":
            raise AttributeError(name)
        return getattr(self.engine, name)

    @property
    def scene(self):
        """The resolved scene of the run (:func:`hsim.scene.resolve.resolve`)."""
        return self.engine.scene

    @property
    def time(self):
        """The absolute time everyone is synchronised at."""
        return self.engine.time

    @property
    def engine_name(self):
        """The engine's name as in the summary (``fast``, ``reference`` or ``aggregate``)."""
        return self.engine.name

    @classmethod
    def from_yaml(cls, path, overrides=(), **kwargs):
        """Load a scene file, apply ``key=value`` overrides, build the simulation."""
        return cls(load_scene(path, overrides), **kwargs)

    @classmethod
    def from_checkpoint(cls, path, **kwargs):
        """Continue from a checkpoint file, or from the last checkpoint inside an H5MD file; the
        run then goes on bit for bit as the one that wrote it. A file of another checkpoint
        format version is refused, naming it (:func:`hsim.io.checkpoint.check_format`)."""
        from .io.checkpoint import load_checkpoint
        ckpt = load_checkpoint(path)
        return cls(load_scene(_yaml_mapping(ckpt["scene_yaml"])), _checkpoint=ckpt, **kwargs)

    # -- state -------------------------------------------------------------------------------
    @property
    def state(self):
        """Read-only arrays of the current particle state (:attr:`engine` ``.state``)."""
        return self.engine.state

    def diagnostics(self, overlap=True):
        """Energies, momenta, counters, dissipated energy and (unless ``overlap=False`` lets
        the engine skip it) the largest overlap, now (:attr:`engine` ``.diagnostics``)."""
        return self.engine.diagnostics(overlap=overlap)

    def summary(self):
        """The run summary (the names later tools rely on; never rename them).

        ``compile_s`` is the time spent compiling (or loading from numba's cache) the kernels
        of this scene kind: in building the simulation, in :meth:`compile` and in runs;
        ``cpu_s`` is the runs' CPU time and ``collisions_per_s`` counts the runs alone, without
        the compiling inside them."""
        d = self.engine.summary(self.status, self.wall_s, self.cpu_s)
        run_s = self.cpu_s - self._run_compile_s
        d["compile_s"] = self.compile_s
        d["collisions_per_s"] = d["collisions"] / run_s if run_s > 0 else 0.0
        groups = self.scene.groups
        f = radius_factor(groups[0].generate) if len(groups) == 1 else None
        if f is not None:  # an enlarged swarm: its collision rate is ~f² the physical one
            d["radius_factor"] = f
        return d

    def compile(self):
        """Compile the kernels this scene kind needs (the first use of a kind compiles them, or
        loads them from numba's cache), before :meth:`run`; returns the seconds it took.

        A copy of the simulation runs a few events from a checkpoint of this one (which is left
        as it was); the time goes to ``compile_s`` (:meth:`summary`), not to the run's rate.
        """
        clock = _CompileClock()
        with clock:
            _warm_up(Simulation(self.scene, _checkpoint=self.checkpoint(),
                                **self._engine_options))
        self.compile_s += clock.seconds
        return clock.seconds

    # -- running -----------------------------------------------------------------------------
    def run(self, until=None, events=None, progress=None, *, signals=(signal.SIGINT,)):
        """Run to absolute time ``until`` and/or for ``events`` more collisions (for spheres
        collisions and wall events, for aggregates contacts).

        Frames and checkpoints of the scene's ``output`` are written on the way at their exact
        times. ``progress`` is an optional callable ``progress(sim)`` called between chunks,
        at least about every 0.25 s of wall time (the driver cuts the engine's work at
        simulated times chosen for that, which changes nothing of the history: ``_Pace``);
        ``sim.engine.live_time`` is then the time of the latest event (``sim.time`` stays at
        the last sync).
        Returns the final status: ``completed`` (reached ``until``), ``max_events``,
        ``free_flight`` (no ``until``, and no event can ever happen again), ``collapsed`` (an
        inelastic collapse was detected: :attr:`collapse_report` says where; under
        ``collapse.action: error`` a :class:`~hsim.collapse.CollapseError` is raised) or
        ``interrupted``. Other failures raise :class:`~hsim.errors.SimulationError` (status
        ``stalled`` or ``too_big``).

        **Stopping.** :meth:`request_stop` (from a progress callback, another thread or a
        signal handler) or one of ``signals`` (default Ctrl-C: SIGINT; its KeyboardInterrupt
        becomes this clean stop; a handler is installed only in the main thread, only for the
        run, and not over a signal that is ignored) stops the run at the next chunk boundary,
        never inside the compiled loop: the run then ends after the next collision as a run by
        event count ends there (synchronised at that collision), so that stopping it after
        ``k`` events in all is the same as ``run(until, events=k)``, bit for bit. An attached
        trajectory gets a checkpoint there (no frame: the frames stay those of the cadence),
        and :attr:`stopped_by` says what stopped it. On the sphere engine, like every
        checkpoint, that sync shapes the bits of what follows: the run continued (or resumed
        from the file) is the one that stopped at that event. The rigid-body engine ends a run
        without syncing (its bodies stay at their last events), so there the run continued or
        resumed is the one that never stopped.

        One run, in order::

            engine.start()                         # open a gravity step left closed
            loop:
                if a stop is requested: budget = one more collision (status interrupted)
                t, due = schedule.next()           # end, observation, frame, checkpoint, kick
                t_stop = pace.stop(t)              # t, or a cut before it (~0.25 s of wall)
                status = engine.advance(t_stop, budget)  # collisions before t_stop, one chunk
                if status is COLLAPSED: return collapsed (or raise)
                if status is OUTCOME: outcome.apply(engine, engine.outcome())  # e.g. merge
                progress(sim)
                if status is OUTCOME:
                    if the budget is spent: return max_events (or interrupted)
                    continue
                if status is CHUNK:
                    if the budget is spent: engine.stop_at_last_event(); return max_events
                    if engine.chunk_done(t) is FREE_FLIGHT: return free_flight
                    continue
                if t_stop < t: continue            # a cut: nothing synchronised
                if t is inf: engine.stop_at_last_event(); return free_flight
                engine.sync(t, schedule.sync_mode(due))
                for event in due: event.before()   # kick: closing half-kick
                for event in due: event.fire()     # observe, write frame, write checkpoint
                for event in due: event.after()    # kick: open the next step, predict afresh
                if end in due: return completed
            finally: engine.record()               # aggregates record their cluster sizes
            store the end: its frame and checkpoint (unless written there already)
        """
        if until is None and events is None:
            raise ValueError("run: give until=<time> and/or events=<count>")
        t_end = math.inf if until is None else float(until)
        if not t_end >= self.time:
            raise ValueError(f"run.until: got {until!r}; expected a time >= the current "
                             f"{self.time}")
        budget_end = math.inf if events is None else self.engine.budget_count() + int(events)
        wall0, cpu0 = _time.perf_counter(), _time.process_time()
        self.stopped_by = None
        clock = _CompileClock()
        try:
            with self._stop_on(signals), clock:
                status = self._drive(schedule.build(self, t_end), budget_end, progress)
        except SimulationError as err:
            self.status = getattr(err, "status", "collapsed" if isinstance(err, CollapseError)
                                  else self.status)
            raise
        finally:
            self.wall_s += _time.perf_counter() - wall0
            self.cpu_s += _time.process_time() - cpu0
            self.compile_s += clock.seconds
            self._run_compile_s += clock.seconds
            self.engine.record()
            self.stopped_by, self._stop = self._stop, None
        self.status = status
        self._write_end()  # an interrupted run too: it stops as run(events=k) stops
        return status

    def request_stop(self, reason="request"):
        """Ask the run in progress to stop at its next chunk boundary (:meth:`run`); safe to
        call from a signal handler or another thread. A request made before :meth:`run` stops
        that run at its first chunk boundary. ``reason`` ends up in :attr:`stopped_by`."""
        if self._stop is None:
            self._stop = reason

    @contextlib.contextmanager
    def _stop_on(self, signals):
        """Turn ``signals`` into :meth:`request_stop` while the block runs (main thread only;
        signals that are ignored, e.g. SIGINT of a background job, stay ignored)."""
        old = {}
        if threading.current_thread() is threading.main_thread():
            for sig in signals:
                if signal.getsignal(sig) is not signal.SIG_IGN:
                    old[sig] = signal.signal(sig, lambda signum, frame: self.request_stop(signum))
        try:
            yield
        finally:
            for sig, handler in old.items():
                signal.signal(sig, handler)

    def _drive(self, queue, budget_end, progress):
        engine = self.engine
        engine.start()
        pace = _Pace(engine.live_time)
        budget, stopping = budget_end, False
        while True:
            if self._stop is not None and not stopping:
                # end as a run by event count does, one collision on: the same bits as
                # run(events=k) with k the count it then stopped at
                stopping = True
                budget = min(budget_end, engine.budget_count() + 1)
            t_sys, due = queue.next(self)
            t_stop = pace.stop(t_sys)
            wall0 = _time.perf_counter()
            status = engine.advance(t_stop, budget)
            if status == P.COLLAPSED:
                if engine.collapse.action == "error":
                    raise CollapseError(engine.collapse_report)
                return P.COLLAPSED
            if status == P.OUTCOME:
                outcomes.apply(engine, engine.outcome())
            pace.update(t_stop if status == P.REACHED else engine.live_time,
                        _time.perf_counter() - wall0)
            if progress is not None:
                progress(self)
            if status == P.OUTCOME:
                if engine.budget_count() >= budget:
                    return self._budget_spent(budget_end)
                continue
            if status == P.CHUNK:
                if engine.budget_count() >= budget:
                    engine.stop_at_last_event()
                    return self._budget_spent(budget_end)
                if engine.chunk_done(t_sys) == P.FREE_FLIGHT:
                    return P.FREE_FLIGHT
                continue
            if t_stop < t_sys:  # a cut of the pace (_Pace): nothing to synchronise, go on
                continue
            if t_sys == math.inf:  # REACHED at t = inf: no event is left, ever
                engine.stop_at_last_event()
                return P.FREE_FLIGHT
            # checkpoints take the full sync: fresh anchors spare refreshes for a while; the end
            # of a run alone takes the light one; frames none (hsim.schedule.sync_mode)
            mode = schedule.sync_mode(due)
            if mode is not None:
                engine.sync(t_sys, mode)
            for ev in due.values():
                ev.before(self, due)
            for ev in due.values():
                ev.fire(self, due)
            for ev in due.values():
                ev.after(self, due)
            if "end" in due:
                return P.COMPLETED

    def _budget_spent(self, budget_end):
        """The status of a run whose budget is spent: ``max_events``, or ``interrupted`` when
        the budget was the one event a stop request leaves."""
        return P.MAX_EVENTS if self.engine.budget_count() >= budget_end else INTERRUPTED

    # -- output ------------------------------------------------------------------------------
    def attach_output(self, path=None, resume=False):
        """Open the scene's H5MD trajectory (or ``path``), write the current frame and a
        checkpoint; then frames every ``output.every`` and checkpoints every
        ``output.checkpoint_every`` (on frames).

        ``resume=True`` continues a file this run was restored from
        (``Simulation.from_checkpoint(path)``): the frames after its last checkpoint are
        dropped and written again, identically.
        """
        from .io.h5md import H5MDWriter
        out = self.scene.output
        if out is None:
            raise ValueError("output: the scene has no output section (give path and every)")
        path = path or out.path
        if resume:
            self.engine.resume_output(path)
        self._writer = H5MDWriter(path, scene_yaml=self.scene.to_yaml(),
                                  checkpoint_template=self.checkpoint(), resume=resume,
                                  **self.engine.output_layout())
        self.engine.writing = True
        if not resume:
            self._write_frame(self.time, step=self.frame)
            self._write_checkpoint()

    def close(self):
        """Flush and close the trajectory file, if any."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            self.engine.writing = False

    def _write_frame(self, t, step=None):
        """Write the frame at absolute time ``t`` as ``step`` (default: the next one); the engine
        need not be synchronised there (``engine.frame_data(t)`` computes it in a copy)."""
        self.frame = self.frame + 1 if step is None else step
        pos, vel, obs, per_frame = self.engine.frame_data(t)
        self._writer.write_frame(self.frame, t, pos, vel, obs, per_frame)
        self._frame_t = t

    def _write_checkpoint(self):
        self._writer.write_checkpoint(self.checkpoint())
        self._checkpoint_t = self.time

    def _write_end(self):
        """The end of a run is always stored: its frame and its checkpoint, unless the schedule
        wrote them at this time already. The frame grid then skips a point a rounding away."""
        if self._writer is None:
            return
        t = self.time
        if self._frame_t != t:
            self._write_frame(t)
        if self._checkpoint_t != t:
            self._write_checkpoint()
        every = self.scene.output.every
        while (self.frame_grid + 1) * every <= t + 1e-9 * every:
            self.frame_grid += 1

    def checkpoint(self):
        """The full state as a checkpoint dictionary (:mod:`hsim.io.checkpoint`), taken after a
        sync, so that :meth:`from_checkpoint` continues bit for bit."""
        ckpt = self.engine.checkpoint()
        ckpt["step"] = int(self.frame)
        acc = ckpt["accumulators"]
        acc["wall_s"] = float(self.wall_s)
        acc["cpu_s"] = float(self.cpu_s)
        acc["compile_s"] = float(self.compile_s)
        acc["run_compile_s"] = float(self._run_compile_s)
        acc["frame_grid"] = float(self.frame_grid)
        return ckpt

    def save_checkpoint(self, path):
        """Write a standalone checkpoint file (atomically: a crash never leaves a torn file)."""
        from .io.checkpoint import save_checkpoint
        save_checkpoint(path, self.checkpoint())


class _Pace:
    """Where the driver cuts the engine's work, so that it has control back (for ``progress``
    and stop requests) about every :attr:`TARGET_S` of wall time, whatever a chunk of events
    costs: the engine is told to stop :attr:`span` of simulated time past what is done
    (:attr:`frontier`), the span set from the simulated time the last call covered per second
    of wall time (and growing at most :attr:`GROWTH`-fold per call, from a first span of
    :attr:`FIRST` of the way to the first system event).

    A cut is a ``REACHED`` before the next system event: nobody is synchronised there and the
    loop goes on from the very same state, so cuts never change the history
    (``tests/test_interrupt.py`` runs regression scenes with cuts everywhere). Runs with no
    finite stop (by event count alone) are not cut: there a whole chunk without events is how
    free flight is found, and the chunks must stay where they are.
    """

    TARGET_S = 0.25  # wall time between two returns of the engine
    GROWTH = 8.0

    FIRST = 1e-6  # the first span, as a fraction of the way to the first system event

    def __init__(self, t0):
        self.frontier = t0  # everything before it is done
        self.span = None

    def stop(self, t_sys):
        """The stop time of the next call: ``t_sys`` (the next system event), or a cut before."""
        if t_sys == math.inf:
            return t_sys
        if self.span is None:
            self.span = self.FIRST * (t_sys - self.frontier)
        t = self.frontier + self.span
        return t if self.frontier < t < t_sys else t_sys

    def update(self, frontier, wall_s):
        """After a call that took ``wall_s`` and did everything before ``frontier``."""
        covered = frontier - self.frontier
        self.frontier = frontier
        if covered > 0 and wall_s > 0:
            self.span = min(covered / wall_s * self.TARGET_S, self.GROWTH * covered)


_WARM_UP_EVENTS = 20  # events the copy of :meth:`Simulation.compile` runs


def _warm_up(sim):
    """Run ``sim`` (a copy) for a few events and, with a kick, past its first kick."""
    until = math.inf
    if sim.engine.kick is not None:
        sim.engine.start()  # opens the first step: its kick is then known
        g = sim.engine.kick
        until = g.next_kick + 0.5 * g.step
    sim.run(until=until, events=_WARM_UP_EVENTS)


class _CompileClock:
    """Seconds spent in numba's compiler lock (compiling, or loading a kernel from the cache)
    while the ``with`` block runs."""

    def __enter__(self):
        from numba.core import event
        self._listener = event.TimingListener()
        event.register("numba:compiler_lock", self._listener)
        return self

    def __exit__(self, *exc):
        from numba.core import event
        event.unregister("numba:compiler_lock", self._listener)
        return False

    @property
    def seconds(self):
        return self._listener.duration if self._listener.done else 0.0


class _CheckpointParticles:
    """The initial-particle fields :func:`hsim.scene.resolve.resolve` reads, from a checkpoint (the
    particles present, by id): a scene written before its defaults were resolved."""

    def __init__(self, ckpt):
        ids = ckpt["per_particle"].get("id")
        rows = slice(None) if ids is None else np.asarray(ids) >= 0
        self.velocity = np.asarray(ckpt["velocity"])[rows]
        self.radius = np.asarray(ckpt["radius"])[rows]


def _yaml_mapping(text):
    import yaml
    return yaml.safe_load(text)
