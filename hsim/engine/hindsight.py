"""Hindsight detection, for comparison with the event engine (``detection: hindsight``).

The event engine predicts every contact and resolves it at its exact time (foresight). The
usual alternative in N-body codes (Richardson et al. 2000, pkdgrav's predecessors; REBOUND's
``collision: tree``) is hindsight: the particles move in fixed steps and contacts are looked for
afterwards, as overlaps. :class:`HindsightEngine` is that method behind the same engine protocol
(:mod:`hsim.engine.protocol`), with the same kick terms (self-gravity, fields:
:func:`hsim.leapfrog.build_kick`) and the same impulse (:func:`hsim.resolvers.restitution_kernel`),
so that the two can be compared on one scene in one code.

A step of length ``h`` (kick–drift–kick, ``docs/theory.md`` §7 and §12)::

    v += a(x) h/2                        # opening half-kick
    x += v h                             # drift, straight lines, nobody looks
    pairs = overlapping pairs (cell grid, O(N))
    for (i, j) in pairs, approaching:    # u_n = (v_j − v_i)·n < 0, n from i to j
        J = (1 + e) μ u_n;  v_i += J n/m_i;  v_j −= J n/m_j     # collisions
    for (i, j) in pairs, still overlapping by δ = R_i + R_j − r:
        x_i −= δ n m_j/(m_i + m_j);  x_j += δ n m_i/(m_i + m_j)   # pushed apart
    v += a(x) h/2                        # closing half-kick

The push keeps the centre of mass and touches no velocity, so momentum is conserved exactly as
in the collisions; the potential energy it changes is part of the method's energy error.
Overlaps are counted when found (``overlaps_found``) and after the push (``overlaps_left``:
pushes along chains leave some). With ``collapse: {action: tc}`` a collision of a particle that
collided less than ``tc`` before is elastic, as in the event engine. With ``collisions.model:
merge`` an approaching overlapping pair below its mutual escape speed (or any, ``merge:
always``) merges instead, through the shared outcome step (:func:`hsim.outcome.apply` with a
:class:`hsim.outcome.Merger`, which also takes in every sphere the merged one overlaps), one
merger at a time before the other pairs collide; rows then fall, ids stay (one row per original
particle in frames and checkpoints, id −1 once merged away).

**The step.** ``gravity.dt`` (or ``detection.dt`` without kick terms), the foresight run's kick
step; or, with ``detection.aarseth`` = η, Aarseth's criterion (Aarseth 1985, "Direct methods
for N-body simulations", in *Multiple Time Scales*, eds. Brackbill & Cohen, p. 377)::

    Δt = min_i √(η (|a||ä| + |ȧ|²) / (|ȧ||a⃛| + |ä|²))

with the derivatives of each particle's acceleration those of the cubic through its last four
accelerations (one per kick, :func:`derivatives`), capped by the kick step and allowed to grow
at most twofold per step; the first three steps take the kick step.

**Missed collisions** (``detection.count_missed``): a pair whose straight paths during a drift
came closer than contact, but which neither overlapped at its start nor at its end, collided
and was never seen: the event engine resolves every such contact. They are counted per drift
(a pair that passes through itself on two drifts counts twice). Candidates are the pairs
whose spheres, inflated by half their drift ``|v| h/2`` about the mid-drift positions, overlap
(a superset: :func:`swept_misses`). The time of the counts that are not part of the method
(this audit, and the recount of the overlaps left after each push) is kept apart
(``audit_wall_s``, ``audit_cpu_s``) so that it can be taken out of the method's cost.
"""
import math
import time as _time

import numba
import numpy as np

from ..errors import SceneError
from ..leapfrog import Kick, build_kick
from ..overlap import _cell_table, _neighbour_slot
from .. import outcome as outcomes
from ..resolvers import (MERGE, RESTITUTION_LAW, make_resolver, merges, restitution_kernel,
                         restitution_law_kernel)
from ..scene.resolve import collisions_config
from . import protocol as P

OVERLAP_TOL = 1e-12  # a pair closer than (1 − tol)(R_i + R_j) overlaps
GROWTH = 2.0  # the Aarseth step grows at most this much per step
COUNTERS = ("collisions", "merges", "overlaps_found", "overlaps_left", "overlaps_left_max",
            "missed", "steps")
ACCUMS = ("energy_dissipated", "energy_merged", "depth_max", "audit_wall_s", "audit_cpu_s")
OBSERVABLES = ("kinetic_energy", "momentum", "collisions", "energy_dissipated",
               "potential_energy", "total_energy")


# --- kernels -----------------------------------------------------------------------------

@numba.njit(cache=True)
def _separation(pos, i, j, box, periodic, dx):
    """``x_j − x_i`` into ``dx`` (minimum image when periodic); returns ``|x_j − x_i|²``."""
    r2 = 0.0
    for k in range(pos.shape[1]):
        d = pos[j, k] - pos[i, k]
        if periodic:
            if d > 0.5 * box[k]:
                d -= box[k]
            elif d < -0.5 * box[k]:
                d += box[k]
        dx[k] = d
        r2 += d * d
    return r2


@numba.njit(cache=True)
def overlapping_pairs(position, radius, box, periodic, tolerance):
    """Every pair ``(i, j)``, ``i < j``, closer than ``(R_i + R_j)(1 − tolerance)``, sorted.

    The cell grid of :mod:`hsim.overlap` (cells at least ``2 max(R)`` wide, about two per
    sphere, minimum image when periodic; periodic positions in ``[0, L)``): each sphere is
    compared with the spheres of the 3^d cells around it. Returns an ``(M, 2)`` array."""
    n, d = position.shape
    out = np.empty((max(16, 2 * n), 2), dtype=np.int64)
    m = 0
    if n < 2:
        return out[:0]
    coords, start, order, counts, strides, table_size, exact = _cell_table(position, radius,
                                                                           box, periodic)
    dx = np.empty(d)
    for a in range(n):
        i = order[a]
        for offset in range(3 ** d):
            s = _neighbour_slot(coords, i, offset, counts, strides, table_size, exact, periodic)
            if s < 0:
                continue
            for b in range(start[s], start[s + 1]):
                j = order[b]
                if j <= i:
                    continue
                r2 = _separation(position, i, j, box, periodic, dx)
                limit = (radius[i] + radius[j]) * (1.0 - tolerance)
                if r2 < limit * limit:
                    if m == out.shape[0]:
                        grown = np.empty((2 * m, 2), dtype=np.int64)
                        grown[:m] = out
                        out = grown
                    out[m, 0] = i
                    out[m, 1] = j
                    m += 1
    # a periodic axis of fewer than 3 cells visits a cell twice: sort, then drop repeats
    key = out[:m, 0] * n + out[:m, 1]
    o = np.argsort(key)
    pairs = np.empty((m, 2), dtype=np.int64)
    q = 0
    for r in range(m):
        if q > 0 and key[o[r]] == pairs[q - 1, 0] * n + pairs[q - 1, 1]:
            continue
        pairs[q, 0] = out[o[r], 0]
        pairs[q, 1] = out[o[r], 1]
        q += 1
    return pairs[:q]


@numba.njit(cache=True)
def collide_pairs(pairs, pos, vel, rad, mass, box, periodic, law, params, elastic, tc, last, t,
                  ncoll):
    """Resolve the approaching pairs among ``pairs`` (in order) with the scene's impulse on the
    line of centres: :func:`~hsim.resolvers.restitution_kernel` (``law`` False) or
    :func:`~hsim.resolvers.restitution_law_kernel`, with ``elastic`` parameters for a partner
    that collided less than ``tc`` before ``t`` (``tc <= 0``: no TC rule). Returns
    ``(collisions, energy lost, deepest overlap 1 − r/(R_i + R_j))``."""
    d = pos.shape[1]
    dx = np.empty(d)
    nrm = np.empty(d)
    spin = np.zeros((0, 3))
    count = 0
    lost = 0.0
    depth = 0.0
    for p in range(pairs.shape[0]):
        i, j = pairs[p, 0], pairs[p, 1]
        r = math.sqrt(_separation(pos, i, j, box, periodic, dx))
        sigma = rad[i] + rad[j]
        depth = max(depth, 1.0 - r / sigma)
        if r == 0.0:
            continue  # no line of centres: the push below separates them along x
        un = 0.0
        for k in range(d):
            nrm[k] = dx[k] / r
            un += (vel[j, k] - vel[i, k]) * nrm[k]
        if un >= 0.0:
            continue
        use = params
        if tc > 0.0 and (t - last[i] < tc or t - last[j] < tc):
            use = elastic
        if law:
            lost += restitution_law_kernel(i, j, nrm, vel, spin, mass, rad, use)
        else:
            lost += restitution_kernel(i, j, nrm, vel, spin, mass, rad, use)
        last[i] = t
        last[j] = t
        ncoll[i] += 1
        ncoll[j] += 1
        count += 1
    return count, lost, depth


@numba.njit(cache=True)
def first_merging(pairs, pos, vel, rad, mass, box, periodic, params):
    """The first pair of ``pairs`` that approaches and merges under the ``merge`` model's
    ``params`` (:func:`hsim.resolvers.merges`: below the mutual escape speed, or always), or
    −1."""
    d = pos.shape[1]
    dx = np.empty(d)
    for p in range(pairs.shape[0]):
        i, j = pairs[p, 0], pairs[p, 1]
        _separation(pos, i, j, box, periodic, dx)
        un = 0.0
        for k in range(d):
            un += (vel[j, k] - vel[i, k]) * dx[k]
        if un < 0.0 and merges(i, j, vel, mass, rad, params, d):
            return p
    return -1


@numba.njit(cache=True)
def push_apart(pairs, pos, rad, mass, box, periodic):
    """Move every pair of ``pairs`` that still overlaps (by ``δ = R_i + R_j − r``) apart along
    its line of centres, mass-weighted: ``x_i −= δ n m_j/M``, ``x_j += δ n m_i/M``, which keeps
    the pair's centre of mass (coincident centres part along x). Returns the pairs moved."""
    d = pos.shape[1]
    dx = np.empty(d)
    moved = 0
    for p in range(pairs.shape[0]):
        i, j = pairs[p, 0], pairs[p, 1]
        r = math.sqrt(_separation(pos, i, j, box, periodic, dx))
        delta = rad[i] + rad[j] - r
        if delta <= 0.0:
            continue
        if r == 0.0:
            dx[:] = 0.0
            dx[0] = 1.0
            r = 1.0
        total = mass[i] + mass[j]
        for k in range(d):
            n = dx[k] / r
            pos[i, k] -= delta * n * (mass[j] / total)
            pos[j, k] += delta * n * (mass[i] / total)
        moved += 1
    return moved


@numba.njit(cache=True)
def swept_misses(candidates, x0, vel, h, rad, box, periodic, tolerance):
    """Pairs of ``candidates`` that came closer than ``(R_i + R_j)(1 − tolerance)`` on their
    straight paths ``x0 + v s``, ``s ∈ [0, h]``, but overlapped neither at ``s = 0`` nor at
    ``s = h``: collisions the step never saw. The closest approach of ``d(s) = d0 + u s`` is at
    ``s* = −d0·u/|u|²`` (clamped to the step)."""
    d = x0.shape[1]
    dx = np.empty(d)
    missed = 0
    for p in range(candidates.shape[0]):
        i, j = candidates[p, 0], candidates[p, 1]
        _separation(x0, i, j, box, periodic, dx)
        limit = (rad[i] + rad[j]) * (1.0 - tolerance)
        lim2 = limit * limit
        d0u = 0.0
        u2 = 0.0
        r0 = 0.0
        r1 = 0.0
        for k in range(d):
            u = vel[j, k] - vel[i, k]
            d0u += dx[k] * u
            u2 += u * u
            r0 += dx[k] * dx[k]
            e = dx[k] + u * h
            r1 += e * e
        if r0 < lim2 or r1 < lim2 or u2 == 0.0:
            continue
        s = min(max(-d0u / u2, 0.0), h)
        rmin = 0.0
        for k in range(d):
            e = dx[k] + (vel[j, k] - vel[i, k]) * s
            rmin += e * e
        if rmin < lim2:
            missed += 1
    return missed


@numba.njit(cache=True)
def derivatives(ts, acc):
    """``(ȧ, ä, a⃛)`` at the newest time ``ts[3]`` of the cubic through the accelerations
    ``acc[k]`` at times ``ts[k]`` (``k = 0..3``, oldest first; unequal spacing allowed), from
    Newton's divided differences: with ``h1 = t3 − t2``, ``h2 = t3 − t1`` and the differences
    ``D1 = f[t3, t2]``, ``D2 = f[t3, t2, t1]``, ``D3 = f[t3, t2, t1, t0]``,
    ``ȧ = D1 + D2 h1 + D3 h1 h2``, ``ä = 2 D2 + 2 D3 (h1 + h2)``, ``a⃛ = 6 D3``."""
    t0, t1, t2, t3 = ts[0], ts[1], ts[2], ts[3]
    d32 = (acc[3] - acc[2]) / (t3 - t2)
    d21 = (acc[2] - acc[1]) / (t2 - t1)
    d10 = (acc[1] - acc[0]) / (t1 - t0)
    d321 = (d32 - d21) / (t3 - t1)
    d210 = (d21 - d10) / (t2 - t0)
    d3210 = (d321 - d210) / (t3 - t0)
    h1 = t3 - t2
    h2 = t3 - t1
    jerk = d32 + d321 * h1 + d3210 * (h1 * h2)
    snap = 2.0 * d321 + 2.0 * d3210 * (h1 + h2)
    crackle = 6.0 * d3210
    return jerk, snap, crackle


@numba.njit(cache=True)
def aarseth_step(a, jerk, snap, crackle, eta):
    """``min_i √(η (|a||ä| + |ȧ|²)/(|ȧ||a⃛| + |ä|²))`` over the particles (rows), ``inf``
    where a particle's denominator vanishes (Aarseth 1985)."""
    best = np.inf
    for i in range(a.shape[0]):
        na = 0.0
        nj = 0.0
        ns = 0.0
        nc = 0.0
        for k in range(a.shape[1]):
            na += a[i, k] * a[i, k]
            nj += jerk[i, k] * jerk[i, k]
            ns += snap[i, k] * snap[i, k]
            nc += crackle[i, k] * crackle[i, k]
        na, nj, ns, nc = math.sqrt(na), math.sqrt(nj), math.sqrt(ns), math.sqrt(nc)
        den = nj * nc + ns * ns
        if den > 0.0:
            best = min(best, math.sqrt(eta * (na * ns + nj * nj) / den))
    return best


# --- step rules as kick terms ------------------------------------------------------------

class FixedStep:
    """A kick term without force whose step is ``dt``: the step of a hindsight run without
    gravity or fields (``detection.dt``)."""

    time_dependent = False

    def __init__(self, dt):
        self.dt = float(dt)

    def kick(self, pos, vel, mass, t, h):
        """No force."""

    def accelerations(self, pos, mass, t=None):
        return np.zeros_like(pos)

    def potential(self, pos, mass, t=None):
        return 0.0

    def max_step(self, pos, mass, t=None):
        return self.dt


class AarsethStep(FixedStep):
    """Aarseth's step criterion as a kick term without force (module docstring): ``record``
    the total acceleration at every kick; ``max_step`` is then the criterion over the last four
    (``inf`` before there are four), at most :data:`GROWTH` times the last step."""

    def __init__(self, eta):
        super().__init__(math.inf)
        self.eta = float(eta)
        self.times = []
        self.accs = []
        self.last = math.inf

    def record(self, t, acc):
        """The acceleration ``acc`` of every particle at kick time ``t``."""
        if self.times and t <= self.times[-1]:
            self.times.pop()
            self.accs.pop()
        self.times.append(float(t))
        self.accs.append(np.array(acc, dtype=np.float64))
        del self.times[:-4], self.accs[:-4]

    def max_step(self, pos, mass, t=None):
        if len(self.times) < 4 or any(a.shape != self.accs[-1].shape for a in self.accs):
            return math.inf
        jerk, snap, crackle = derivatives(np.array(self.times), np.stack(self.accs))
        step = aarseth_step(self.accs[-1], jerk, snap, crackle, self.eta)
        step = min(step, GROWTH * self.last)
        self.last = step
        return step


# --- the engine --------------------------------------------------------------------------

class HindsightEngine:
    """Steps with overlaps found afterwards (module docstring), behind the engine protocol.

    ``HindsightEngine(scene, particles, checkpoint=None)``. The counters ``overlaps_found``,
    ``overlaps_left`` (after the last step's push), ``overlaps_left_max``, ``missed`` and
    ``steps``, and the deepest overlap found ``depth_max``, are in :meth:`diagnostics` and
    :meth:`summary`.
    """

    name = "hindsight"
    observe_every = None
    writing = False
    collapse = None  # no event sequence to watch: collapse detection does not apply
    collapse_report = None

    def __init__(self, scene, particles, checkpoint=None, *, loop=None, **options):
        self.scene = scene
        det = scene.detection
        self.resolver = make_resolver(collisions_config(scene))
        self._law = self.resolver.kernel_id == RESTITUTION_LAW
        self._elastic = np.ascontiguousarray(self.resolver.elastic_params(), dtype=np.float64)
        c = scene.collapse
        self._tc = float(c.tc) if c.action == "tc" and c.tc is not None else 0.0
        self.kick = build_kick(scene) or Kick([FixedStep(det.dt)])
        self.aarseth = None
        if det.aarseth is not None:
            self.aarseth = AarsethStep(det.aarseth)
            self.kick.terms.append(self.aarseth)
        self.gravity = self.kick
        self._audit = bool(det.count_missed)
        box = scene.box
        self.periodic = box.kind == "periodic"
        self.dim = scene.dimension
        self.box = (np.asarray(box.size, dtype=np.float64) if self.periodic
                    else np.zeros(self.dim))
        src = particles if checkpoint is None else None
        get = (lambda k: getattr(src, k)) if src is not None else (lambda k: checkpoint[k])
        self.pos = np.array(get("position"), dtype=np.float64)
        self.vel = np.array(get("velocity"), dtype=np.float64)
        self.rad = np.array(get("radius"), dtype=np.float64)
        self.mass = np.array(get("mass"), dtype=np.float64)
        self._wrap()
        self.merges = self.resolver.kernel_id == MERGE
        n = len(self.mass)
        self.n_initial = n
        self._ids = np.arange(n)
        self.spin = np.zeros((n if self.merges else 0, 3))
        if self.merges and src is not None and getattr(src, "spin", None) is not None:
            self.spin = np.ascontiguousarray(src.spin, dtype=np.float64).reshape(n, 3)
        if checkpoint is not None and "id" in checkpoint["per_particle"]:
            present = np.asarray(checkpoint["per_particle"]["id"]) >= 0
            self._ids = np.asarray(checkpoint["per_particle"]["id"])[present]
            self.pos, self.vel, self.rad, self.mass = (a[present] for a in (
                self.pos, self.vel, self.rad, self.mass))
            self.spin = np.array(checkpoint["per_particle"]["spin"])[present]
        self.ncoll = np.zeros(len(self.mass), dtype=np.int64)
        self.last = np.full(len(self.mass), -np.inf)
        self.counters = dict.fromkeys(COUNTERS, 0)
        self.accum = dict.fromkeys(ACCUMS, 0.0)
        self.time = 0.0
        self._t0 = 0.0  # the positions are those at _t0; they drift with vel
        self._acc = None  # (time, acc) of the last force evaluation at the positions now
        if checkpoint is None:
            self.energy_initial = self._energy(self.pos, self.vel, 0.0) + self._rotational()
            self.momentum_initial = self.mass @ self.vel
            k = 0.5 * float(np.sum(self.mass[:, None] * self.vel ** 2))
            w = abs(self.kick.potential_energy(self.pos, self.mass, 0.0))
            self.momentum_scale = math.sqrt(2.0 * float(self.mass.sum()) * (k + w)) or 1.0
        else:
            self.restore(checkpoint)

    @staticmethod
    def check(scene, loop=None, **options):
        """Refuse the engine options the hindsight engine has no use for."""
        if loop not in (None, "fast"):
            raise SceneError("engine", loop, "fast (the default) with detection: hindsight")
        given = [k for k, v in options.items() if v not in (None, 0)]
        if given:
            raise ValueError(f"{given[0]}: not available with detection: hindsight "
                             "(the event engine's option)")

    # -- helpers -----------------------------------------------------------------------------
    @property
    def n(self):
        """The spheres now (rows)."""
        return len(self.mass)

    def _rotational(self):
        """``Σ q m R² |ω|²/2`` of merged spheres' spins (0 without)."""
        if not self.spin.shape[0]:
            return 0.0
        q = self.resolver.inertia_factor
        return 0.5 * float(np.sum(q * self.mass * self.rad ** 2 * np.sum(self.spin ** 2, axis=1)))

    def _wrap(self):
        if self.periodic:
            self.pos -= self.box * np.floor(self.pos / self.box)

    def _energy(self, pos, vel, t):
        k = 0.5 * float(np.sum(self.mass[:, None] * vel ** 2))
        return k + self.kick.potential_energy(pos, self.mass, t)

    def _positions_at(self, t):
        x = self.pos + self.vel * (t - self._t0)
        if self.periodic:
            x -= self.box * np.floor(x / self.box)
        return x

    def _drift_to(self, t):
        """Everyone to ``t`` on straight lines (the missed collisions of the way audited)."""
        h = t - self._t0
        if h == 0.0:
            return
        if self._audit:
            self._count_missed(h)
        self.pos += self.vel * h
        self._wrap()
        self._t0 = t
        self._acc = None

    def _count_missed(self, h):
        w0, c0 = _time.perf_counter(), _time.process_time()
        mid = self._positions_at(self._t0 + 0.5 * h)
        reach = self.rad + 0.5 * h * np.sqrt(np.sum(self.vel ** 2, axis=1))
        cand = overlapping_pairs(mid, reach, self.box, self.periodic, 0.0)
        self.counters["missed"] += int(swept_misses(cand, self.pos, self.vel, h, self.rad,
                                                    self.box, self.periodic, OVERLAP_TOL))
        self.accum["audit_wall_s"] += _time.perf_counter() - w0
        self.accum["audit_cpu_s"] += _time.process_time() - c0

    def _pairs(self, pos=None):
        return overlapping_pairs(self.pos if pos is None else pos, self.rad, self.box,
                                 self.periodic, OVERLAP_TOL)

    def _detect(self, t):
        """After a drift: collisions of the overlapping approaching pairs, then the push."""
        pairs = self._pairs()
        c = self.counters
        c["steps"] += 1
        c["overlaps_found"] += len(pairs)
        while self.merges and len(pairs):
            p = first_merging(pairs, self.pos, self.vel, self.rad, self.mass, self.box,
                              self.periodic, self.resolver.params)
            if p < 0:
                break
            outcomes.apply(self, outcomes.Merger(int(pairs[p, 0]), int(pairs[p, 1]), t))
            pairs = self._pairs()
        if len(pairs) == 0:
            c["overlaps_left"] = 0
            return
        count, lost, depth = collide_pairs(pairs, self.pos, self.vel, self.rad, self.mass,
                                           self.box, self.periodic, self._law,
                                           self.resolver.params, self._elastic, self._tc,
                                           self.last, t, self.ncoll)
        c["collisions"] += int(count)
        self.accum["energy_dissipated"] += float(lost)
        self.accum["depth_max"] = max(self.accum["depth_max"], float(depth))
        push_apart(pairs, self.pos, self.rad, self.mass, self.box, self.periodic)
        self._wrap()
        self._acc = None
        w0, c0 = _time.perf_counter(), _time.process_time()  # a count, not the method: audit
        c["overlaps_left"] = len(self._pairs())
        c["overlaps_left_max"] = max(c["overlaps_left_max"], c["overlaps_left"])
        self.accum["audit_wall_s"] += _time.perf_counter() - w0
        self.accum["audit_cpu_s"] += _time.process_time() - c0

    def _accelerations(self, t):
        if self._acc is None or self._acc[0] != t:
            self._acc = (t, self.kick.accelerations(np.ascontiguousarray(self.pos), self.mass, t))
        return self._acc[1]

    # -- the protocol: advancing -------------------------------------------------------------
    def start(self):
        """Before a run: open the step a run that ended on a kick left closed."""
        if not self.kick.open:
            self.kick_open(P.FULL)

    def record(self):
        """Nothing to record at the end of a run."""

    def budget_count(self):
        """What ``run(events=n)`` counts: collisions."""
        return self.counters["collisions"]

    def counts(self):
        """``{events, collisions}`` so far (a collision is the only event)."""
        n = self.counters["collisions"]
        return {"events": n, "collisions": n}

    def advance(self, t_stop, budget_end):
        """Nothing happens between kicks but straight drifts, which are done at the syncs:
        ``REACHED`` (``CHUNK`` once the collision budget is spent)."""
        if self.budget_count() >= budget_end:
            return P.CHUNK
        self._live = max(getattr(self, "_live", self.time), t_stop)
        return P.REACHED

    def chunk_done(self, t_stop):
        """Never free flight: the steps go on."""
        return None

    def stop_at_last_event(self):
        """Synchronised already at the last kick (collisions happen only there)."""
        self.sync(self.time, P.LIGHT)

    def sync(self, t, mode=P.FULL):
        """Everyone to absolute time ``t`` (every mode alike: there are no predictions)."""
        self._drift_to(t)
        self.time = t

    def kick_close(self, mode):
        """The end of a drift: collisions and pushes (:meth:`_detect`), then the closing
        half-kick with the accelerations at the pushed positions."""
        t = self.time
        self._detect(t)
        acc = self._accelerations(t)
        self.vel += acc * (0.5 * self.kick.step)
        self.kick.end_step(t, self.pos, self.mass)

    def kick_open(self, mode, reopen=True):
        """Choose the next step (the kick step, or Aarseth's) and apply its opening half-kick."""
        if not reopen:
            return
        t = self.time
        acc = self._accelerations(t)
        if self.aarseth is not None:
            self.aarseth.record(t, acc)
        self.kick.begin_step(t, self.pos, self.mass)
        if self.aarseth is not None:
            self.aarseth.last = self.kick.step
        self.vel += acc * (0.5 * self.kick.step)

    def outcome(self):
        """No outcomes: the hindsight engine resolves restitution models only."""
        return None

    @property
    def live_time(self):
        """The time the driver has let the drift reach (it is carried out at the next sync)."""
        return max(self.time, getattr(self, "_live", self.time))

    # -- the protocol: state -----------------------------------------------------------------
    @property
    def ids(self):
        """The original index of the particle in each row (ascending)."""
        return self._ids

    @property
    def state(self):
        """Read-only arrays of the particles at :attr:`time` (velocities: the drift's), one
        row per particle left, by id; ``spin`` with ``merge``."""
        arrays = {"position": self._positions_at(self.time), "velocity": self.vel.copy(),
                  "radius": self.rad.copy(), "mass": self.mass.copy(),
                  "collisions": self.ncoll.copy(), "id": self._ids.copy()}
        if self.spin.shape[0]:
            arrays["spin"] = self.spin.copy()
        for a in arrays.values():
            a.flags.writeable = False
        return arrays

    def _rows(self, a, fill=np.nan):
        """Per-row ``a`` as one row per original particle (``fill`` for merged-away ones)."""
        a = np.asarray(a)
        if len(a) == self.n_initial:
            return a.copy()
        out = np.full((self.n_initial, *a.shape[1:]), fill,
                      dtype=np.int64 if isinstance(fill, int) else np.float64)
        out[self._ids] = a
        return out

    def synchronised(self, t=None):
        """``(position, velocity)`` at ``t`` in copies, the velocities at a synchronised point
        of the open step (:meth:`hsim.leapfrog.Kick.synchronised`)."""
        t = self.time if t is None else t
        pos = np.ascontiguousarray(self._positions_at(t))
        if not self.kick.open:
            return pos, self.vel.copy()
        return pos, self.kick.synchronised(t, pos, self.vel, self.mass)

    def diagnostics(self, overlap=True, t=None):
        """Energies, momentum, counters and the largest overlap now (or at ``t``)."""
        t = self.time if t is None else t
        pos, vel = self.synchronised(t)
        kinetic = 0.5 * float(np.sum(self.mass[:, None] * vel ** 2))
        rotational = self._rotational()
        potential = self.kick.potential_energy(pos, self.mass, t)
        depth = 0.0
        if overlap:
            pairs = self._pairs(pos)
            if len(pairs):
                dx = pos[pairs[:, 1]] - pos[pairs[:, 0]]
                if self.periodic:
                    dx -= self.box * np.round(dx / self.box)
                r = np.sqrt(np.sum(dx * dx, axis=1))
                depth = float(np.max(1.0 - r / (self.rad[pairs[:, 0]] + self.rad[pairs[:, 1]])))
        n = self.counters["collisions"]
        d = {"time": t, "kinetic_energy": kinetic, "rotational_energy": rotational,
             "potential_energy": potential, "total_energy": kinetic + rotational + potential,
             "momentum": self.mass @ vel, "max_overlap": depth, "events": n,
             "wall_events": 0, "refreshes": 0, "stale_events": 0, "virial": 0.0}
        d.update(self.counters)
        d.update(self.accum)
        d["field_work"] = self.kick.work(pos, self.mass, t)
        temp = float(np.sum(self.mass[:, None] * vel ** 2) / (self.n * self.dim))
        d.update({"temperature": temp,
                  "collision_rate": 2.0 * n / (self.n * t) if t > 0 else 0.0,
                  "pressure": None, "compressibility": None})
        return d

    def summary(self, status, wall_s, cpu_s):
        """The run summary: the sphere engine's names, and the hindsight counters."""
        d = self.diagnostics()
        e0 = self.energy_initial
        e = d["total_energy"]
        fields = bool(getattr(self.scene, "fields", None))
        drift = None
        if not fields:
            drift = float(np.max(np.abs(d["momentum"] - self.momentum_initial),
                                 initial=0.0)) / self.momentum_scale
        k = self.kick
        out = {
            "status": status, "time": self.time, "events": d["events"],
            "collisions": d["collisions"], "wall_s": wall_s, "cpu_s": cpu_s,
            "energy_initial": e0, "energy_final": e,
            "energy_dissipated": d["energy_dissipated"],
            "relative_energy_change": (e - e0) / abs(e0) if e0 else 0.0,
            "energy_error": (e + d["energy_dissipated"] + d["energy_merged"] - d["field_work"]
                             - e0) / abs(e0) if e0 else 0.0,
            "potential_energy": d["potential_energy"], "momentum_drift": drift,
            "momentum_conserved": not fields, "max_overlap": d["max_overlap"],
            "n_particles": self.n, "engine": self.name, "detection": "hindsight",
            "wall_events": 0, "refreshes": 0,
            **{key: d[key] for key in ("temperature", "collision_rate", "pressure",
                                       "compressibility")},
            "collapse": None,
            "kick_step_min": k.min_step if k.kicks or k.open else None,
            "kick_step_last": k.step if k.kicks or k.open else None,
        }
        out.update(self.counters)
        out.update(self.accum)
        return out

    # -- output and checkpoints --------------------------------------------------------------
    def output_layout(self):
        """The H5MD writer's layout (:class:`hsim.io.h5md.H5MDWriter` keywords)."""
        observables = {key: (self.dim,) if key == "momentum" else () for key in OBSERVABLES}
        per_frame = {"spin": (3,), "id": (), "mass": (), "radius": ()} if self.merges else None
        return dict(dimension=self.dim, box_kind=self.scene.box.kind,
                    box_size=self.box if self.periodic else None, mass=self._rows(self.mass),
                    radius=self._rows(self.rad), ids=self._rows(self._ids, -1),
                    observables=observables, per_frame=per_frame)

    def resume_output(self, path):
        """Nothing to adapt: every checkpoint of this engine has the same names."""

    def frame_data(self, t=None):
        """``(position, velocity, observables, None)`` at ``t``, in copies."""
        t = self.time if t is None else t
        pos, vel = self.synchronised(t)
        d = self.diagnostics(overlap=False, t=t)
        per_frame = None
        if self.merges:
            per_frame = {"spin": self._rows(self.spin), "id": self._rows(self._ids, -1),
                         "mass": self._rows(self.mass), "radius": self._rows(self.rad)}
        obs = {key: d[key] for key in OBSERVABLES}
        return self._rows(pos), self._rows(vel), obs, per_frame

    def checkpoint(self):
        """The whole state (:mod:`hsim.io.checkpoint`), after a sync."""
        acc = {f"hindsight_{key}": float(v) for key, v in self.accum.items()}
        acc["energy_initial"] = float(self.energy_initial)
        acc.update({f"momentum_initial_{k}": float(v)
                    for k, v in enumerate(self.momentum_initial)})
        acc["momentum_reference"] = float(self.momentum_scale)
        acc.update(self.kick.state())
        rows = self._rows
        per = {"ncoll": rows(self.ncoll, -1), "last_collision": rows(self.last)}
        if self.merges:
            per["id"] = rows(self._ids, -1)
            per["spin"] = rows(self.spin)
        if self.aarseth is not None:
            acc["aarseth_last"] = float(self.aarseth.last)
            for q, (t, a) in enumerate(zip(self.aarseth.times, self.aarseth.accs)):
                acc[f"aarseth_t{q}"] = t
                per[f"aarseth_acc{q}"] = rows(a)
        return {"time": float(self.time), "position": rows(self._positions_at(self.time)),
                "velocity": rows(self.vel), "radius": rows(self.rad),
                "mass": rows(self.mass), "scene_yaml": self.scene.to_yaml(),
                "counters": {key: int(v) for key, v in self.counters.items()},
                "accumulators": acc, "per_particle": per}

    def restore(self, ckpt):
        """Continue from checkpoint ``ckpt`` (the particle arrays were read already)."""
        acc = ckpt["accumulators"]
        self.counters.update({key: int(ckpt["counters"][key]) for key in COUNTERS})
        self.accum.update({key: float(acc[f"hindsight_{key}"]) for key in ACCUMS})
        self.energy_initial = acc["energy_initial"]
        self.momentum_initial = np.array([acc[f"momentum_initial_{k}"]
                                          for k in range(self.dim)])
        self.momentum_scale = acc["momentum_reference"]
        self.time = self._t0 = float(ckpt["time"])
        ids = ckpt["per_particle"].get("id")
        rows = slice(None) if ids is None else np.asarray(ids) >= 0
        self.ncoll[:] = ckpt["per_particle"]["ncoll"][rows]
        self.last[:] = ckpt["per_particle"]["last_collision"][rows]
        self.kick.restore(acc)
        if self.aarseth is not None:
            self.aarseth.last = acc["aarseth_last"]
            q = 0
            while f"aarseth_t{q}" in acc:
                self.aarseth.record(acc[f"aarseth_t{q}"],
                                    ckpt["per_particle"][f"aarseth_acc{q}"][rows])
                q += 1

    # -- outcomes (hsim.outcome) --------------------------------------------------------------
    def particles(self):
        """The rows an outcome reads (:class:`hsim.outcome.ParticleView`), synchronised, with
        the scene's external fields, whose ``Σ m Φ`` a merger books."""
        G = None if self.scene.gravity is None else float(self.scene.gravity.G)
        fields = ()
        if getattr(self.scene, "fields", None):
            from .. import fields as F
            fields = F.of_kick(self.kick)
        return outcomes.ParticleView(self.pos, self.vel, self.rad, self.mass, self.spin,
                                     self.box, self.periodic, self.resolver.inertia_factor, G,
                                     fields=fields, time=self.time)

    def replace(self, r):
        """Take a :class:`hsim.outcome.Replacement` (a merger): the merged sphere in the row of
        its first member, the others' rows dropped; the kinetic energy lost is dissipated, the
        potential taken inside goes to ``energy_merged`` (mass, momentum and angular momentum
        are the merged sphere's exactly, :func:`hsim.merge.merged_body`)."""
        body, keep = r.body, r.keep
        if r.potential_change is not None:
            self.accum["energy_merged"] -= r.potential_change
        self.accum["energy_dissipated"] += body.kinetic_lost
        self.counters["merges"] += len(body.members) - 1
        first = body.members[0]
        m = self.mass[body.members]
        if self.aarseth is not None:  # the merged sphere's past: its members' mean pull
            for a in self.aarseth.accs:
                if len(a) == self.n:
                    a[first] = m @ a[body.members] / m.sum()
            self.aarseth.accs = [a[keep] if len(a) == self.n else a for a in self.aarseth.accs]
        self.pos[first], self.vel[first], self.spin[first] = (body.position, body.velocity,
                                                              body.spin)
        self.rad[first], self.mass[first] = body.radius, body.mass
        self.ncoll[first] = int(np.sum(self.ncoll[body.members])) + 1
        self.last[first] = self.time
        for name in ("pos", "vel", "spin", "rad", "mass", "ncoll", "last", "_ids"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[keep]))
        self._acc = None
