"""Collision outcomes on rigid bodies: the body engine's side of :mod:`hsim.outcome`.

With ``collisions.model: outcome`` on rigid bodies (``particles[*].body``, or ``rigid: true``)
every approaching contact stops the compiled loop with status ``OUTCOME`` (model
``MODEL_OUTCOME`` of :mod:`.engine`: nothing is applied in the loop), and
:func:`hsim.outcome.apply` carries it out through the same steps as for spheres:

1. every body is synchronised at the contact (``sync(t, HOLD)``);
2. the outcome law decides from the two bodies as :meth:`BodyOutcomes.particles` shows them:
   total masses, velocities of the centres of mass, volume-equivalent radii
   ``R = (Σ_k r_k^d)^{1/d}`` over the members (the radius of one sphere of the body's volume,
   ``d`` the dimension) and the impact angle between the contact normal of the two touching
   member spheres and the relative velocity of the centres of mass;
3. :meth:`BodyOutcomes.replace` takes the result: a merger sticks the two bodies into one rigid
   aggregate with the ``stick`` kernel (:func:`hsim.aggregates.rigid.merge_kernel`: mass,
   momentum and angular momentum kept, the kinetic energy lost dissipated), a bounce is the
   aggregate impulse law (:func:`hsim.aggregates.contact.bounce_kernel`) with the law's ``e``
   and ``e_t``, and a fragmenting impact replaces both bodies by single-sphere bodies (largest
   remnant, second remnant, fragments: :func:`hsim.outcome.fragment`), placed clear of every
   member sphere, with the pair's mass, momentum and total angular momentum (the residual in
   the largest remnant's spin) and the debris reservoir as for spheres. Every event is
   logged in :attr:`BodyOutcomes.genealogy`, by body: ids ``0 … B₀ − 1`` are the initial
   bodies in slot order (their spheres are the scene's particles), every merged body and
   piece gets a new id.

The engine then predicts every body afresh (and lays its cell grid out again). Sphere rows are
fixed at the run's capacity ``collisions.max_particles`` (default four times the initial
count), so that frames and checkpoints keep one shape: a row no body holds has ``owner`` −1,
mass and radius 0; a new piece takes a free row, and its body the slot of that row (the slot
of a body is always the row of one of its spheres, so a free row's slot is free). The kicks of
self-gravity and fields act on the held rows only (:meth:`~hsim.aggregates.bodies.BodyEngine.
_kick_rows`): a free row pulls nothing, gets no acceleration and has no place in a tree or a
step rule.

**Potential energy** (``gravity``, ``fields``; ``docs/theory.md`` §7, §10). The potential
``W = −G Σ_{k<l} m_k m_l/r_kl + Σ_k m_k Φ(x_k)`` is a sum over member spheres. A merger or a
bounce leaves every sphere where it is, so ``W`` keeps its value (a merger moves the pairs
between the two bodies from ``potential_energy`` into ``internal_potential_energy``). A
fragmenting impact replaces the members of both bodies by pieces at new places, with new
masses, and some mass leaves as debris, so ``W`` jumps by
``ΔW = W_after − W_before``, taken by the kick's own method over every held sphere at the
impact (what the diagnostics report, self-gravity's pairs inside the parents included);
``energy_merged −= ΔW``, as the sphere engine books a merger's, so that
``K + W + E_dissipated + E_merged`` changes only by the integrator's error. Checkpoints carry
``energy_merged``.
"""
import numpy as np

from hsim.engine import protocol as P
from hsim.errors import SceneError, SimulationError
from hsim.genealogy import Genealogy
from hsim.outcome import Fragmentation, OutcomeRule, ParticleView, RigidContact

from . import engine as E

DEBRIS_NAMES = ("mass", "px", "py", "pz", "lx", "ly", "lz")  # the debris reservoir's totals


def check_outcome_scene(scene):
    """What the body engine refuses of an ``outcome`` scene (the key named)."""
    if scene.box.kind != "open":
        raise SceneError("box.kind", scene.box.kind, "open for collisions.model outcome on "
                         "rigid bodies (pieces are placed in an open box)")


def pad_particles(p, capacity):
    """``(position, velocity, radius, mass, body, spin)`` of particles ``p`` padded to
    ``capacity`` rows; the padding rows are singleton bodies of unit mass and radius at the
    origin, killed after seeding (:meth:`BodyOutcomes._kill_padding`)."""
    n = len(p.position)
    extra = capacity - n
    dim = p.position.shape[1]

    def pad(x, fill, shape=()):
        x = np.broadcast_to(np.asarray(x, dtype=np.float64), (n,) + shape)
        return np.concatenate([x, np.full((extra,) + shape, fill)])

    body = np.arange(capacity) if p.body is None else np.concatenate(
        [np.asarray(p.body), np.max(p.body) + 1 + np.arange(extra)])
    spin = None if p.spin is None else pad(p.spin, 0.0, (3,))
    return (pad(p.position, 0.0, (dim,)), pad(p.velocity, 0.0, (dim,)), pad(p.radius, 1.0),
            pad(p.mass, 1.0), body, spin)


class BodyOutcomes:
    """The outcome step's methods of :class:`hsim.aggregates.bodies.BodyEngine` (module
    docstring): :meth:`outcome`, :meth:`particles`, :meth:`replace`, and the genealogy."""

    outcome_rule = None
    genealogy = None
    debris = None
    energy_merged = 0.0  # −ΔW of the fragmenting impacts so far (module docstring)
    _pending = None

    # -- construction ------------------------------------------------------------------------
    def _outcome_capacity(self, scene, n):
        c = scene.collisions
        capacity = c.max_particles or 4 * n
        if capacity < n:
            raise SceneError("collisions.max_particles", c.max_particles,
                             f"at least the initial particle count {n}")
        return capacity

    def _kill_padding(self, n_live):
        """Rows ``n_live …`` of a fresh run are free: no body, mass and radius 0."""
        a = self.a
        self.sphere_mass = np.array(self.sphere_mass)  # rows change as pieces come and go
        self.sphere_radius = np.array(self.sphere_radius)
        dead = np.arange(n_live, self.n)
        a.alive[dead] = 0
        a.cnt[dead] = 0
        a.owner[dead] = -1
        a.pool_sph[a.iparams[E.I_TOP] - len(dead):a.iparams[E.I_TOP]] = -1
        a.iparams[E.I_TOP] -= len(dead)
        for k in ("X", "Xu", "V", "L"):
            getattr(a, k)[dead] = 0.0
        a.m[dead] = 0.0
        a.rho[dead] = 0.0
        self.sphere_mass[dead] = 0.0
        self.sphere_radius[dead] = 0.0
        a.params[E.P_TOL] = 1e-10 * float(self.sphere_radius[:n_live].min())

    def _start_outcome(self, ckpt):
        """The rule, genealogy and debris of an ``outcome`` run (a new log over the initial
        bodies in slot order, or the checkpoint's)."""
        self.outcome_rule = OutcomeRule.from_scene(self.scene.collisions)
        a = self.a
        if ckpt is None:
            from hsim.scene.collisions import check_min_fragment_mass
            check_min_fragment_mass(self.scene.collisions, self.sphere_mass[a.owner >= 0])
            live = np.flatnonzero(a.alive)
            self.genealogy = Genealogy.start(a.m[live], self.n)
            self.gid = np.full(self.n, -1, dtype=np.int64)
            self.gid[live] = np.arange(len(live))
            self.debris = np.zeros(7)
            self.energy_merged = 0.0
        else:
            self.genealogy = Genealogy.from_checkpoint(ckpt)
            self.gid = np.array(ckpt["per_particle"]["agg_gid"], dtype=np.int64)
            acc = ckpt["accumulators"]
            self.debris = np.array([acc[f"debris_{k}"] for k in DEBRIS_NAMES])
            self.energy_merged = float(acc.get("energy_merged", 0.0))  # none: no gravity
            self.sphere_mass = np.array(self.sphere_mass)  # rows change as pieces come and go
            self.sphere_radius = np.array(self.sphere_radius)

    # -- the outcome step --------------------------------------------------------------------
    def _stopped(self):
        """The loop stopped at a contact (``report``: time, bodies, members): the pending
        :class:`hsim.outcome.Fragmentation` with the members' contact normal."""
        a = self.a
        t, i, j, ma, mb = (float(x) for x in a.report)
        i, j, ma, mb = int(i), int(j), int(ma), int(mb)
        pos, _ = self._members()
        d = pos[a.pool_sph[a.start[j] + mb]] - pos[a.pool_sph[a.start[i] + ma]]
        self._pending = Fragmentation(i, j, t, self.outcome_rule, d / float(np.sqrt(d @ d)))
        return P.OUTCOME

    def outcome(self):
        """The pending outcome of an :data:`~hsim.engine.protocol.OUTCOME` status."""
        return self._pending

    def particles(self):
        """The synchronised bodies as the outcome law sees them (:class:`hsim.outcome.
        ParticleView`, a row per body slot; module docstring), with every member sphere as
        obstacles."""
        a, dim = self.a, self.dim
        live = np.flatnonzero(a.alive)
        req = np.zeros(self.n)
        spin = np.zeros((self.n, 3))
        from .bodies import _spin
        for b in live:
            r = a.pool_rad[a.start[b]:a.start[b] + a.cnt[b]]
            req[b] = float(np.sum(r ** dim)) ** (1.0 / dim)
            spin[b] = _spin(a.q[b], a.L[b], a.I[b])
        pos, _ = self._members()
        held = a.owner >= 0
        return ParticleView(a.X[:, :dim].copy(), a.V[:, :dim].copy(), req, a.m.copy(), spin,
                            np.ones(dim), False, self.kappa,
                            None if self.gravity is None else self.gravity.G, rigid=True,
                            spin_momentum=a.L.copy(),
                            rotational_energy=E.rotational_energies(a.q, a.L, a.I, a.alive),
                            obstacles=(pos[held, :dim], self.sphere_radius[held],
                                       a.owner[held]))

    def replace(self, r):
        """Take the outcome ``r``: a :class:`hsim.outcome.RigidContact` (stick or bounce by the
        compiled contact kernel) or the :class:`hsim.outcome.Products` of a fragmenting impact
        (module docstring); log it, then predict every body afresh."""
        if isinstance(r, RigidContact):
            self._rigid_contact(r)  # the spheres stay where they are: W keeps its value
        elif self.kick is None:
            self._fragments(r)
        else:
            w_before = self._potential()
            self._fragments(r)
            self.energy_merged -= self._potential() - w_before
        self._pending = None
        self._predict_all(self.time)

    def _rigid_contact(self, r):
        """Stick or bounce bodies ``r.a``, ``r.b`` with :func:`.engine._contact` under model
        ``STICK`` or ``BOUNCE`` (the law's ``e``, ``e_t``), then back to ``MODEL_OUTCOME``."""
        a = self.a
        saved = a.params.copy(), a.iparams.copy()
        a.params[E.P_STICK_BELOW] = 0.0
        a.params[E.P_E] = r.e
        a.params[E.P_ET] = r.e_t
        a.iparams[E.I_MODEL] = E.STICK if r.stick else E.BOUNCE
        a.iparams[E.I_ROUGH] = int(not r.stick and r.e_t != 1.0)
        gid = self.gid
        parents = np.array([gid[r.a], gid[r.b]])
        st, keep, gone = E._contact(
            r.a, r.b, self.time, a.X, a.Xu, a.V, a.q, a.L, a.I, a.m, a.rho, a.tloc, a.alive,
            a.start, a.cnt, a.ver, a.pool_off, a.pool_rad, a.pool_sph, a.owner, a.ev_ma,
            a.ev_mb, a.box, a.params, a.iparams, a.counters, a.accum, a.lcorr, a.report,
            *a.queue_args(), a.ev_t)
        top = a.iparams[E.I_TOP]
        a.params[:], a.iparams[:] = saved
        a.iparams[E.I_TOP] = top
        if st != E.REACHED:
            self._too_big()
        g = self.genealogy
        if gone < 0:
            g.record_kept(self.time, r.regime, r.speed, r.angle_deg, parents)
            return
        ids = self._new_ids(1)
        g.record(self.time, r.regime, r.speed, r.angle_deg, parents, ids, [a.m[keep]], 0.0,
                 np.zeros(3), np.zeros(3))
        gid[gone] = -1
        gid[keep] = ids[0]

    def _potential(self):
        """``W`` of every held sphere now, self-gravity's pairs and the fields' ``Σ m Φ``, by
        the kick's own method (what :meth:`diagnostics` reports; bodies synchronised)."""
        pos, _ = self._members()
        return self.kick.potential_energy(*self._kick_rows(pos), self.time)

    def _new_ids(self, k):
        ids = self.genealogy.new_ids(k)
        if ids is None:
            self._no_room(f"{k} new ids beyond the run's")
        return ids

    def _no_room(self, what):
        err = SimulationError(f"t = {self.time:.17g}: the outcome needs {what} "
                              f"{self.n} (collisions.max_particles); raise it")
        err.status = "too_big"
        raise err

    def _fragments(self, r):
        """Replace bodies ``r.parents`` by the single-sphere bodies of :class:`Products` ``r``
        (each in a free sphere row and its slot), book the energy lost and the debris."""
        a, dim, kappa = self.a, self.dim, self.kappa
        k = len(r.mass)
        gid = self.gid
        parents = gid[r.parents].copy()
        for b in r.parents:
            rows = slice(a.start[b], a.start[b] + a.cnt[b])
            sph = a.pool_sph[rows].copy()
            a.owner[sph] = -1
            self.sphere_mass[sph] = 0.0
            self.sphere_radius[sph] = 0.0
            a.pool_sph[rows] = -1
            a.alive[b] = 0
            a.cnt[b] = 0
            a.ver[b] += 1
            gid[b] = -1
        free = np.flatnonzero(a.owner < 0)[:k]
        if len(free) < k:
            self._no_room(f"{k} sphere rows beyond the run's")
        ids = self._new_ids(k)
        if a.iparams[E.I_TOP] + k > len(a.pool_sph):
            E.compact_pool(a.alive, a.start, a.cnt, a.pool_off, a.pool_rad, a.pool_sph,
                           a.iparams)
            a.counters[E.C_COMPACTIONS] += 1
        top = int(a.iparams[E.I_TOP])
        for c, s in enumerate(free):
            m, rad = float(r.mass[c]), float(r.radius[c])
            a.X[s] = a.Xu[s] = a.V[s] = 0.0
            a.X[s, :dim] = a.Xu[s, :dim] = r.position[c]
            a.V[s, :dim] = r.velocity[c]
            a.q[s] = (1.0, 0.0, 0.0, 0.0)
            a.I[s] = kappa * m * rad ** 2
            a.L[s] = a.I[s] * r.spin[c]
            a.m[s], a.rho[s], a.tloc[s] = m, rad, self.time
            a.alive[s], a.start[s], a.cnt[s] = 1, top + c, 1
            a.ver[s] += 1
            a.pool_off[top + c] = 0.0
            a.pool_rad[top + c] = rad
            a.pool_sph[top + c] = s
            a.owner[s] = s
            self.sphere_mass[s] = m
            self.sphere_radius[s] = rad
            gid[s] = ids[c]
        a.iparams[E.I_TOP] = top + k
        a.accum[E.A_DISSIPATED] += r.kinetic_lost
        a.counters[E.C_CONTACTS] += 1
        a.counters[E.C_EVENTS] += 1
        self.genealogy.record(self.time, r.regime, r.speed, r.angle_deg, parents, ids, r.mass,
                              r.debris_mass, r.debris_momentum, r.debris_angular_momentum)
        self.debris += np.concatenate([[r.debris_mass], r.debris_momentum,
                                       r.debris_angular_momentum])

    # -- reports and checkpoints -------------------------------------------------------------
    def _outcome_diagnostics(self, d):
        """The debris' momentum and angular momentum counted in the totals, its mass reported
        (a fragmenting impact's pieces and debris carry the pair's)."""
        if self.debris is None:
            return
        d["momentum"] = d["momentum"] + self.debris[1:1 + self.dim]
        d["angular_momentum"] = d["angular_momentum"] + self.debris[4:7]
        d["debris_mass"] = float(self.debris[0])
        d["energy_merged"] = self.energy_merged

    def _outcome_summary(self, s):
        if self.genealogy is not None:
            s.update(debris_mass=float(self.debris[0]), outcomes=self.genealogy.n_events,
                     outcome_bounces=self.genealogy.bounces)

    def _outcome_checkpoint(self, ck):
        """The genealogy, the body ids of its log and the debris in checkpoint ``ck``."""
        if self.genealogy is None:
            return
        g = self.genealogy
        ck["per_particle"].update(g.checkpoint_arrays())
        ck["per_particle"]["agg_gid"] = self.gid.copy()
        ck["counters"].update(g.checkpoint_counters())
        ck["accumulators"].update({f"debris_{k}": float(v)
                                   for k, v in zip(DEBRIS_NAMES, self.debris)})
        ck["accumulators"]["energy_merged"] = float(self.energy_merged)
        ck["log"] = g.checkpoint_log()

    def _outcome_frame_layout(self):
        """Per-frame arrays of an ``outcome`` run: each sphere row's ``id`` (the genealogy id
        of its body, −1 for a free row), ``mass`` and ``radius`` (0 for a free row)."""
        return {} if self.genealogy is None else {"id": (), "mass": (), "radius": ()}

    def _outcome_frame(self, owner):
        if self.genealogy is None:
            return {}
        ids = np.where(owner >= 0, self.gid[np.maximum(owner, 0)], -1)
        return {"id": ids, "mass": self.sphere_mass.copy(),
                "radius": self.sphere_radius.copy()}

    def genealogy_ids(self):
        """The genealogy id of every live body slot (−1 for a free slot)."""
        return None if self.genealogy is None else self.gid.copy()
