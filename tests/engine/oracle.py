"""An independent event-driven oracle for small hard-sphere systems, in plain Python.

Written from the formulas of docs/theory.md §1–§2 and nothing else of hsim (no numba, no
import from hsim at all), so that it can check what the two engines share: the contact
prediction, the boundaries and the collision rules.

- **Drift.** Straight lines. Each particle keeps ``(x, v, t_own)``, its state at its own last
  event, and is advanced on demand, ``x(t) = x + v (t − t_own)`` (§1, lazy updates).
- **Contact time** (§1; Bannerman et al. 2014). With ``r = x_j − x_i``, ``v = v_j − v_i``,
  ``s = R_i + R_j``, ``b = r·v`` and ``c = r² − s²``: no event if ``b ≥ 0`` or
  ``b² − v² c ≤ 0``; else ``dt = c / (−b + √(b² − v² c))``; overlapping and approaching collide
  now (``dt = 0``), never at a negative time.
- **Boundaries.** Open; periodic (every one of the ``3^d`` nearest images of a partner is
  tried, and the contact normal is the minimum image at contact); hard walls of the box
  ``[0, L]^d`` met when ``x_k = R`` or ``x_k = L_k − R``, reflecting ``v_k → −e_wall v_k``.
- **Collisions** (§2). Smooth spheres: ``Δv_i = (1 + e)(m_j/M) u_n``, ``Δv_j = −(m_i/m_j) Δv_i``.
  Rough spheres (pkdgrav, Richardson 1994): contact velocity
  ``u = (v_j − v_i) − R_i (ω_i × n) − R_j (ω_j × n)``, ``p = (1 + e_n) u_n + β(1 − e_t) u_t``
  with ``β = 1/(1 + αμ)``, ``α = (1/q)(1/m_i + 1/m_j)`` (``I = q m R²``; ``q = 2/5`` gives
  ``α = (5/2)(1/m_i + 1/m_j)`` and ``β = 2/7``), then ``v_i += (m_j/M) p``,
  ``v_j −= (m_i/M) p``, ``ω_{i,j} += (R/I) μ β (1 − e_t)(n × u)``.
- **Event loop.** Brute force: every pair and every wall time is kept in a table; the earliest
  entry is found by scanning the whole table; after an event the entries of the particles it
  changed are computed again.

Spins are three-vectors in every dimension (only ``ω_z`` can change in 2D). Times are absolute.
"""
import itertools
import math

INF = math.inf


def contact_dt(r, v, s):
    """Time until two spheres at separation ``r`` with relative velocity ``v`` touch (§1)."""
    b = sum(a * w for a, w in zip(r, v))
    if b >= 0.0:
        return INF
    c = sum(a * a for a in r) - s * s
    if c <= 0.0:
        return 0.0  # overlapping (or touching) and approaching: now
    v2 = sum(w * w for w in v)
    disc = b * b - v2 * c
    if disc <= 0.0:
        return INF
    return c / (-b + math.sqrt(disc))


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def pad3(a):
    return list(a) + [0.0] * (3 - len(a))


class Oracle:
    """Exact (to round-off) dynamics of a few tens of spheres.

    ``box`` is ``"open"``, ``"periodic"`` or ``"walls"`` (``size`` the side lengths). The
    collision law is smooth with restitution ``e`` unless ``e_t`` is given (rough, with
    ``inertia_factor`` q). ``e_wall`` defaults to ``e``. Run with :meth:`run`; read
    :attr:`log` (``(i, j, t)``, ``i < j``), :meth:`positions`, :attr:`vel`, :attr:`spin`,
    :attr:`collisions`, :attr:`wall_events` and :attr:`dissipated`.
    """

    def __init__(self, position, velocity, radius, mass, box="open", size=None, e=1.0,
                 e_t=None, inertia_factor=0.4, e_wall=None, spin=None):
        self.x = [list(map(float, p)) for p in position]
        self.vel = [list(map(float, u)) for u in velocity]
        self.n, self.dim = len(self.x), len(self.x[0])
        self.rad = _per_particle(radius, self.n)
        self.mass = _per_particle(mass, self.n)
        self.box = box
        self.L = [float(a) for a in size] if size is not None else None
        self.e, self.e_t, self.q = float(e), e_t, float(inertia_factor)
        self.e_wall = self.e if e_wall is None else float(e_wall)
        self.spin = [pad3(w) for w in spin] if spin is not None else [[0.0] * 3] * self.n
        self.spin = [list(w) for w in self.spin]
        self.t_own = [0.0] * self.n
        self.t = 0.0
        self.log = []
        self.collisions = self.wall_events = 0
        self.dissipated = 0.0
        if box == "periodic":
            self.images = list(itertools.product((-1.0, 0.0, 1.0), repeat=self.dim))
        self.pair = {}
        self.wall = [(INF, -1)] * self.n
        for i in range(self.n):
            self._predict_wall(i)
            for j in range(i + 1, self.n):
                self._predict_pair(i, j)

    # -- kinematics ---------------------------------------------------------------------------
    def _at(self, i, t):
        dt = t - self.t_own[i]
        return [a + w * dt for a, w in zip(self.x[i], self.vel[i])]

    def _move(self, i, t):
        """Advance particle ``i`` to ``t`` and make that its own time (wrapped if periodic)."""
        x = self._at(i, t)
        if self.box == "periodic":
            x = [a % side for a, side in zip(x, self.L)]
        self.x[i], self.t_own[i] = x, t

    def positions(self, t=None):
        """All positions at ``t`` (default: the time of the last event), wrapped if periodic."""
        t = self.t if t is None else t
        out = [self._at(i, t) for i in range(self.n)]
        if self.box == "periodic":
            out = [[a % side for a, side in zip(x, self.L)] for x in out]
        return out

    def _separation(self, i, j, t):
        """``x_j − x_i`` at ``t``, minimum image if periodic."""
        d = [b - a for a, b in zip(self._at(i, t), self._at(j, t))]
        if self.box == "periodic":
            d = [a - side * round(a / side) for a, side in zip(d, self.L)]
        return d

    # -- prediction ---------------------------------------------------------------------------
    def _predict_pair(self, i, j):
        t0 = max(self.t_own[i], self.t_own[j], self.t)
        r = self._separation(i, j, t0)
        v = [b - a for a, b in zip(self.vel[i], self.vel[j])]
        s = self.rad[i] + self.rad[j]
        if self.box == "periodic":
            dt = min(contact_dt([a + k * side for a, k, side in zip(r, shift, self.L)], v, s)
                     for shift in self.images)
        else:
            dt = contact_dt(r, v, s)
        self.pair[i, j] = t0 + dt

    def _predict_wall(self, i):
        if self.box != "walls":
            return
        best = (INF, -1)
        x, R = self._at(i, self.t), self.rad[i]
        for k, (a, w) in enumerate(zip(x, self.vel[i])):
            if w > 0.0:
                dt = (self.L[k] - R - a) / w
            elif w < 0.0:
                dt = (R - a) / w
            else:
                continue
            best = min(best, (self.t + max(dt, 0.0), k))
        self.wall[i] = best

    def _renew(self, changed):
        for i in changed:
            self._predict_wall(i)
            for j in range(self.n):
                if j != i:
                    self._predict_pair(min(i, j), max(i, j))

    # -- resolution ---------------------------------------------------------------------------
    def _collide(self, i, j):
        d = self._separation(i, j, self.t)
        r = math.sqrt(sum(a * a for a in d))
        n = pad3([a / r for a in d])
        mi, mj = self.mass[i], self.mass[j]
        M = mi + mj
        mu = mi * mj / M
        vi, vj = pad3(self.vel[i]), pad3(self.vel[j])
        wi, wj = self.spin[i], self.spin[j]
        Ri, Rj = self.rad[i], self.rad[j]
        g = [b - a for a, b in zip(vi, vj)]
        if self.e_t is not None:
            wn_i, wn_j = cross(wi, n), cross(wj, n)
            g = [a - Ri * b - Rj * c for a, b, c in zip(g, wn_i, wn_j)]
        gn = sum(a * b for a, b in zip(g, n))
        if gn >= 0.0:
            return
        un = [gn * a for a in n]
        ut = [a - b for a, b in zip(g, un)]
        p = [(1.0 + self.e) * a for a in un]
        lost_t = 0.0
        if self.e_t is not None:
            alpha = (1.0 / self.q) * (1.0 / mi + 1.0 / mj)
            beta = 1.0 / (1.0 + alpha * mu)
            p = [a + beta * (1.0 - self.e_t) * b for a, b in zip(p, ut)]
            torque = [mu * beta * (1.0 - self.e_t) * a for a in cross(n, g)]
            for w, R, m in ((wi, Ri, mi), (wj, Rj, mj)):
                inertia = self.q * m * R * R
                for k in range(3):
                    w[k] += (R / inertia) * torque[k]
            lost_t = beta * (1.0 - self.e_t ** 2) * sum(a * a for a in ut)
        self.vel[i] = [a + (mj / M) * b for a, b in zip(vi, p)][:self.dim]
        self.vel[j] = [a - (mi / M) * b for a, b in zip(vj, p)][:self.dim]
        self.dissipated += 0.5 * mu * ((1.0 - self.e ** 2) * gn * gn + lost_t)

    def _reflect(self, i, k):
        w = self.vel[i][k]
        self.vel[i][k] = -self.e_wall * w
        self.dissipated += 0.5 * self.mass[i] * (1.0 - self.e_wall ** 2) * w * w

    # -- loop ---------------------------------------------------------------------------------
    def run(self, until=INF, collisions=None):
        """Process events up to time ``until`` or until ``collisions`` collisions in all."""
        while collisions is None or self.collisions < collisions:
            t_pair, (i, j) = min(((t, key) for key, t in self.pair.items()),
                                 default=(INF, (-1, -1)))
            t_wall, w = min(((self.wall[k][0], k) for k in range(self.n)), default=(INF, -1))
            t_next = min(t_pair, t_wall)
            if t_next >= until or t_next == INF:
                self.t = until
                return self
            self.t = t_next
            if t_pair <= t_wall:
                self._move(i, t_next)
                self._move(j, t_next)
                self._collide(i, j)
                self.collisions += 1
                self.log.append((i, j, t_next))
                self._renew((i, j))
            else:
                self._move(w, t_next)
                self._reflect(w, self.wall[w][1])
                self.wall_events += 1
                self._renew((w,))
        return self

    def next_event_time(self):
        """The time of the next event (collision or wall), without processing it."""
        return min(min(self.pair.values(), default=INF), min(t for t, _ in self.wall))

    def kinetic_energy(self):
        """Translational plus rotational kinetic energy (``I = q m R²``)."""
        e = sum(0.5 * m * sum(a * a for a in u) for m, u in zip(self.mass, self.vel))
        if self.e_t is not None:
            e += sum(0.5 * self.q * m * R * R * sum(a * a for a in w)
                     for m, R, w in zip(self.mass, self.rad, self.spin))
        return e


def _per_particle(value, n):
    if isinstance(value, (int, float)):
        return [float(value)] * n
    return [float(a) for a in value]
