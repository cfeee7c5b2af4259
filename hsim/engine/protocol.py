"""The engine protocol: what :class:`hsim.Simulation` asks of the engine it owns.

One :class:`~hsim.Simulation` drives one engine, chosen from the scene: the sphere engine
(:class:`hsim.engine.spheres.SphereEngine`, every model but ``stick`` and ``aggregate_bounce``)
or the rigid-body engine (:class:`hsim.aggregates.bodies.BodyEngine`). The driver owns the
schedule of system events (:mod:`hsim.schedule`), the trajectory writer and the wall clock; the
engine owns the particles, the collision queue, the gravity leapfrog and every number a
checkpoint needs. Everything the driver does goes through the methods below, so a new engine is
one new class with these methods, and a new system event is one new object in the schedule.

Advancing::

    status = engine.advance(t_stop, budget_end)

processes collisions (and wall, refresh ... events) of absolute time below ``t_stop``, at most
until ``engine.budget_count()`` reaches ``budget_end``, for one chunk, and returns one of the
statuses here: :data:`CHUNK` (the chunk ended before ``t_stop``: call again),
:data:`REACHED` (everything before ``t_stop`` is done; nobody is synchronised yet),
:data:`OUTCOME` (a contact changes the particle set: ``engine.outcome()`` says how, and
:func:`hsim.outcome.apply` applies it), :data:`COLLAPSED` (an inelastic collapse: the engine is
synchronised at it and ``engine.collapse_report`` says where). Errors (a stalled run, a
non-finite event time, an aggregate too big for its box) raise
:class:`~hsim.errors.SimulationError` with a ``status`` attribute.

After a chunk, ``engine.chunk_done(t_stop)`` returns :data:`FREE_FLIGHT` (synchronised: no
event can ever happen again) or ``None``; ``engine.stop_at_last_event()`` synchronises everyone
at the last event processed (the end of a run by its event budget, or of one with nothing left).

At a system event the driver calls ``engine.sync(t, mode)`` with one of the sync modes here,
then the events' actions (``engine.kick_close(mode)``, ``engine.observe()``, frames from
``engine.frame_data(t)``, checkpoints from ``engine.checkpoint()``), then
``engine.kick_open(mode, reopen)`` if a gravity kick is among them.

The other methods and attributes:

- ``time`` (absolute time of the last synchronisation), ``live_time`` (read-only: the
  absolute time of the latest event processed, which runs ahead of ``time`` between syncs;
  what progress shows), ``name`` (as in the summary),
  ``gravity`` (the leapfrog's step state, :class:`hsim.leapfrog.KickClock`, or ``None``),
  ``observe_every`` (time between :meth:`observe` records, or ``None``);
- ``start()`` before a run (opens a closed gravity step), ``record()`` at its end;
- ``budget_count()``: what ``run(events=n)`` counts;
- ``state``, ``diagnostics(overlap=True, t=None)`` (at ``t``, default the last sync: with
  gravity, at a synchronised point of the step), ``summary(status, wall_s, cpu_s)``,
  ``counts()`` (``events`` and ``collisions``, cheaply);
- ``output_layout()`` (what the H5MD writer is opened with), ``resume_output(path)``,
  ``frame_data(t)`` (positions, velocities, observables, per-frame extras at ``t``, computed
  in copies: a frame synchronises nobody);
- ``checkpoint()`` and ``restore(ckpt)``: the whole state, bit for bit (:mod:`hsim.io.checkpoint`).
"""

# -- what advance() returns -------------------------------------------------------------------
REACHED = "reached"  # every event before the stop time is done (not synchronised yet)
CHUNK = "chunk"  # a chunk of events ran out before the stop time
OUTCOME = "outcome"  # a contact changes the particle set: engine.outcome() says how
COLLAPSED = "collapsed"  # an inelastic collapse was detected (engine synchronised there)

# -- final statuses of a run ------------------------------------------------------------------
COMPLETED = "completed"
MAX_EVENTS = "max_events"
FREE_FLIGHT = "free_flight"

# -- sync modes at a system event (hsim.schedule.sync_mode picks one) -------------------------
FULL = "full"  # advance everyone, re-anchor, rebuild cells and lists, predict afresh
LIGHT = "light"  # advance everyone and predict afresh, keeping anchors, cells and lists
HOLD = "hold"  # as FULL, but leave the prediction to the kick that follows
KICK = "kick"  # advance and re-base only (a kick alone): the kick re-predicts, lists kept
