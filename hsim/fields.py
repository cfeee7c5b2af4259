"""External fields: kick terms of a given force, beside self-gravity (``docs/theory.md`` §7).

A scene's ``fields:`` (:mod:`hsim.scene.fields`) is a list of these; each is a *kick term* of
the leapfrog (:class:`hsim.leapfrog.Kick`) with the interface every term has:

- ``kick(pos, vel, mass, t, h)``: in place, ``vel += a(pos, t) h`` (a compiled kernel);
- ``potential(pos, mass, t)``: ``Σ_i m_i Φ(x_i, t)`` (a float);
- ``max_step(pos, mass, t)``: the longest kick step the field allows;

and, for the rigid-body engine, ``accelerations(pos, mass, t)``. The fields:

- :class:`PointMass` (``point_mass``, and ``central_mass`` at the origin): ``a = −GM d/(|d|² +
  ε²)^{3/2}``, ``Φ = −GM/√(|d|² + ε²)`` with ``d = x − X``, ``X`` fixed. Its step rule is
  ``η √(r³/GM)`` at the particle closest to ``X`` (``r² = |d|² + ε²``), a fraction of the local
  dynamical time, so the kicks follow a close passage.
- :class:`TidalPointMass` (``point_mass`` with a ``path``): a point mass on a prescribed
  Keplerian path, in the frame falling freely with the body it perturbs. The path is the
  relative orbit of the body's centre of mass about the planet, ``r(t)`` (:func:`flyby_state`,
  :func:`circular_state`); the scene's origin is that centre, so the planet is at ``X(t) =
  −r(t)``, and the frame's acceleration ``−g(0)`` is added to the planet's pull: the field is
  the tidal one, ``a(x) = g(x) − g(0)``, ``Φ(x) = −GM (1/|x − X| − 1/|X| − x·X/|X|³)``,
  ``O(x²)`` near the origin and evaluated without cancellation (:func:`_tidal_terms`). The
  field changes in time: the energy it gives the particles, ``∫ Σ m ∂Φ/∂t dt``, is summed at
  the kicks (:class:`hsim.leapfrog.Kick`, ``field_work``) so that the energy error stays a
  measure of the integrator.
- :class:`Uniform` (``uniform``): ``a = g``, ``Φ = −g·x``. A kick–drift–kick step is exact for
  a constant force, so the field sets no step of its own (only its ``dt``, if given).

Which frame to use for an encounter: with ``point_mass`` at a fixed ``position`` (the planet's
frame) the field is static and the energy is conserved; place the body on its orbit with
:func:`flyby_state` (``offset`` and ``bulk_velocity`` of its group). With ``path`` the body
stays near the origin, where positions keep their round-off small, and the field is tidal.
"""
import math

import numba
import numpy as np

ETA_FIELD = 0.02  # default fraction of the local dynamical time sqrt(r³/GM) per kick


# --- Keplerian paths --------------------------------------------------------------------


def _basis(direction, normal, dim):
    """The orbit's in-plane unit vectors ``(p, s)``: ``p`` towards periapsis, ``s = n̂ × p``
    (the direction of motion there), padded to 3 components and cut back to ``dim``."""
    p = np.zeros(3)
    n = np.array([0.0, 0.0, 1.0])
    p[:len(direction)] = direction
    if normal is not None:
        n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    p = p - np.dot(p, n) * n
    p /= np.linalg.norm(p)
    s = np.cross(n, p)
    return p[:dim], s[:dim]


def kepler_hyperbolic(mean_anomaly, e):
    """The hyperbolic anomaly ``H`` with ``e sinh H − H = M`` (Newton's method from
    ``asinh(M/e)``, which brackets the root; Danby 1988 §6.9), for ``e > 1``."""
    M = float(mean_anomaly)
    if M == 0.0:
        return 0.0
    sign = 1.0 if M > 0 else -1.0
    M = abs(M)
    H = math.asinh(M / e) if M < 6 * e else math.log(2 * M / e + 1.8)
    for _ in range(100):
        f = e * math.sinh(H) - H - M
        dH = f / (e * math.cosh(H) - 1.0)
        H -= dH
        if abs(dH) <= 1e-15 * max(1.0, abs(H)):
            break
    return sign * H


def barker(dt_scaled):
    """``D = tan(ν/2)`` of a parabolic orbit from Barker's equation ``D + D³/3 = τ``, solved
    exactly: ``D = Y − 1/Y`` with ``Y³ = B + √(B² + 1)``, ``B = 3τ/2``."""
    B = 1.5 * abs(float(dt_scaled))
    y3 = B + math.sqrt(B * B + 1.0)
    y = y3 ** (1.0 / 3.0)
    d = y - 1.0 / y
    return d if dt_scaled >= 0 else -d


def flyby_state(GM, q, v_inf, t_peri, t, direction=(1.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0),
                dim=3):
    """``(r, v)``: position and velocity at time ``t`` of a body on a flyby orbit relative to
    the attracting mass ``GM`` (two-body problem, ``docs/theory.md`` §7).

    Periapsis distance ``q`` at time ``t_peri``, speed at infinity ``v_inf`` (``0``: parabolic).
    Hyperbolic: ``a = GM/v_inf²``, ``e = 1 + q v_inf²/GM``, ``n = √(GM/a³)``, Kepler's equation
    ``e sinh H − H = n (t − t_peri)`` (:func:`kepler_hyperbolic`), ``r = a (e − cosh H) p̂ +
    a √(e² − 1) sinh H ŝ``. Parabolic: Barker's equation ``√(2q³/GM) (D + D³/3) = t − t_peri``
    (:func:`barker`), ``r = q (1 − D²) p̂ + 2 q D ŝ``. ``p̂`` is ``direction`` (towards
    periapsis), ``ŝ = n̂ × p̂`` the direction of motion at periapsis (``normal`` the orbit's
    angular momentum axis). For a body approaching a planet, put it (its group's ``offset`` and
    ``bulk_velocity``) at ``flyby_state(GM, q, v_inf, t_peri, 0.0)`` with ``t_peri > 0``.
    """
    p, s = _basis(direction, normal, dim)
    dt = float(t) - float(t_peri)
    if v_inf > 0:
        a = GM / v_inf ** 2
        e = 1.0 + q * v_inf ** 2 / GM
        n = math.sqrt(GM / a ** 3)
        H = kepler_hyperbolic(n * dt, e)
        b = a * math.sqrt(e * e - 1.0)
        Hdot = n / (e * math.cosh(H) - 1.0)
        x, y = a * (e - math.cosh(H)), b * math.sinh(H)
        vx, vy = -a * math.sinh(H) * Hdot, b * math.cosh(H) * Hdot
    else:
        scale = math.sqrt(2.0 * q ** 3 / GM)
        D = barker(dt / scale)
        Ddot = 1.0 / (scale * (1.0 + D * D))
        x, y = q * (1.0 - D * D), 2.0 * q * D
        vx, vy = -2.0 * q * D * Ddot, 2.0 * q * Ddot
    return x * p + y * s, vx * p + vy * s


def circular_state(radius, omega, phase, t, direction=(1.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0),
                   dim=3):
    """``(r, v)`` on a circle of ``radius`` at angular speed ``omega``: at ``t = 0`` the body
    is at angle ``phase`` from ``direction``, moving towards ``n̂ × direction``."""
    p, s = _basis(direction, normal, dim)
    ang = omega * t + phase
    c, sn = math.cos(ang), math.sin(ang)
    return radius * (c * p + sn * s), radius * omega * (-sn * p + c * s)


# --- compiled kernels -------------------------------------------------------------------


@numba.njit(cache=True)
def _point_kick(pos, vel, h, gm, c, eps2):
    n, d = pos.shape
    for i in range(n):
        r2 = eps2
        for k in range(d):
            r2 += (pos[i, k] - c[k]) ** 2
        f = gm * h / (r2 * math.sqrt(r2))
        for k in range(d):
            vel[i, k] -= f * (pos[i, k] - c[k])


@numba.njit(cache=True)
def _point_potential(pos, mass, gm, c, eps2):
    w = 0.0
    for i in range(pos.shape[0]):
        r2 = eps2
        for k in range(pos.shape[1]):
            r2 += (pos[i, k] - c[k]) ** 2
        w -= mass[i] * gm / math.sqrt(r2)
    return w


@numba.njit(cache=True)
def _min_distance2(pos, c, eps2):
    best = np.inf
    for i in range(pos.shape[0]):
        r2 = eps2
        for k in range(pos.shape[1]):
            r2 += (pos[i, k] - c[k]) ** 2
        best = min(best, r2)
    return best


@numba.njit(cache=True)
def _tidal_terms(x, X):
    """``(x·X, |x|², |X|, |d|)`` and the stable pieces of the tidal field at ``x`` of a mass at
    ``X`` (``d = x − X``): ``u = |d| − |X| = (|x|² − 2 x·X)/(|d| + |X|)``, exact to round-off
    however small ``x`` is."""
    xX = 0.0
    x2 = 0.0
    X2 = 0.0
    d2 = 0.0
    for k in range(x.shape[0]):
        xX += x[k] * X[k]
        x2 += x[k] * x[k]
        X2 += X[k] * X[k]
        d2 += (x[k] - X[k]) ** 2
    R = math.sqrt(X2)
    r = math.sqrt(d2)
    u = (x2 - 2.0 * xX) / (r + R)
    return xX, x2, R, r, u


@numba.njit(cache=True)
def _tidal_kick(pos, vel, h, gm, X):
    """``a = −GM [x/|d|³ + X (1/|X|³ − 1/|d|³)]`` with ``1/|X|³ − 1/|d|³ = u (|d|² + |d||X| +
    |X|²)/(|X|³|d|³)``."""
    n, d = pos.shape
    for i in range(n):
        xX, x2, R, r, u = _tidal_terms(pos[i], X)
        r3 = r * r * r
        c = u * (r * r + r * R + R * R) / (R * R * R * r3)
        for k in range(d):
            vel[i, k] -= gm * h * (pos[i, k] / r3 + X[k] * c)


@numba.njit(cache=True)
def _tidal_potential(pos, mass, gm, X):
    """``Φ = −GM (1/|d| − 1/|X| − x·X/|X|³) = GM (u |X|² + x·X |d|)/(|X|³ |d|)``, and with
    ``|d|² + |d||X| − 2|X|² = u (|d| + 2|X|)`` the numerator is ``[x² |X|² + x·X u (|d| +
    2|X|)]/(|d| + |X|)``: both terms are ``O(x²)``, so nothing cancels at small ``x`` (their sum
    is ``−(GM/2)(3 (x·X̂)² − x²)/|X|³`` to leading order)."""
    w = 0.0
    for i in range(pos.shape[0]):
        xX, x2, R, r, u = _tidal_terms(pos[i], X)
        num = (x2 * R * R + xX * u * (r + 2.0 * R)) / (r + R)
        w += mass[i] * gm * num / (R * R * R * r)
    return w


@numba.njit(cache=True)
def _uniform_kick(vel, h, g):
    n, d = vel.shape
    for i in range(n):
        for k in range(d):
            vel[i, k] += g[k] * h


# --- fields -----------------------------------------------------------------------------


def _pad(v, dim):
    out = np.zeros(dim)
    out[:len(v)] = v
    return out


class PointMass:
    """A point mass ``GM`` fixed at ``center`` (module docstring), with softening ``ε`` (0: none),
    step fraction ``eta`` and an optional cap ``dt`` on the step."""

    time_dependent = False

    def __init__(self, GM, center, softening=0.0, eta=ETA_FIELD, dt=None):
        self.GM = float(GM)
        self.center = np.ascontiguousarray(center, dtype=np.float64)
        self.eps2 = float(softening) ** 2
        self.eta = float(eta)
        self.dt = math.inf if dt is None else float(dt)

    def kick(self, pos, vel, mass, t, h):
        """``vel += a(pos) h`` in place."""
        _point_kick(pos, vel, float(h), self.GM, self.center, self.eps2)

    def accelerations(self, pos, mass, t):
        """``a(pos)``, ``(N, d)``."""
        acc = np.zeros(pos.shape)
        _point_kick(pos, acc, 1.0, self.GM, self.center, self.eps2)
        return acc

    def potential(self, pos, mass, t):
        """``−Σ m GM/√(|x − X|² + ε²)``."""
        return float(_point_potential(pos, mass, self.GM, self.center, self.eps2))

    def max_step(self, pos, mass, t):
        """``min(dt, η √(r³/GM))`` at the particle closest to the mass."""
        if not len(pos):
            return self.dt
        r2 = float(_min_distance2(pos, self.center, self.eps2))
        return min(self.dt, self.eta * math.sqrt(r2 ** 1.5 / self.GM))


class TidalPointMass:
    """A point mass ``GM`` on the path ``r(t)`` (``path(t) -> (r, v)``, the body relative to the
    mass), as the tidal field in the body's free-falling frame (module docstring)."""

    time_dependent = True

    def __init__(self, GM, path, eta=ETA_FIELD, dt=None):
        self.GM = float(GM)
        self.path = path
        self.eta = float(eta)
        self.dt = math.inf if dt is None else float(dt)

    def planet(self, t):
        """The mass's position ``X(t) = −r(t)`` in the scene's frame."""
        return np.ascontiguousarray(-self.path(t)[0], dtype=np.float64)

    def kick(self, pos, vel, mass, t, h):
        _tidal_kick(pos, vel, float(h), self.GM, self.planet(t))

    def accelerations(self, pos, mass, t):
        acc = np.zeros(pos.shape)
        _tidal_kick(pos, acc, 1.0, self.GM, self.planet(t))
        return acc

    def potential(self, pos, mass, t):
        return float(_tidal_potential(pos, mass, self.GM, self.planet(t)))

    def max_step(self, pos, mass, t):
        """``min(dt, η √(r³/GM))``, ``r`` the distance from the mass to the closest particle
        (the mass's own orbital time at ``|X|`` if there are none)."""
        X = self.planet(t)
        r2 = float(_min_distance2(pos, X, 0.0)) if len(pos) else float(X @ X)
        return min(self.dt, self.eta * math.sqrt(r2 ** 1.5 / self.GM))


class Uniform:
    """A uniform field ``g`` (``Φ = −g·x``); its step is only the cap ``dt`` (``inf`` if none):
    the kick–drift–kick step is exact for a constant force."""

    time_dependent = False

    def __init__(self, g, dt=None):
        self.g = np.ascontiguousarray(g, dtype=np.float64)
        self.dt = math.inf if dt is None else float(dt)

    def kick(self, pos, vel, mass, t, h):
        _uniform_kick(vel, float(h), self.g)

    def accelerations(self, pos, mass, t):
        return np.broadcast_to(self.g, pos.shape).copy()

    def potential(self, pos, mass, t):
        return -float(np.dot(mass, pos @ self.g)) if len(pos) else 0.0

    def max_step(self, pos, mass, t):
        return self.dt


def _G(cfg, gravity):
    """``G`` of a field given by ``mass``: its own, else the scene's gravity's, else 1."""
    if cfg.G is not None:
        return cfg.G
    return gravity.G if gravity is not None else 1.0


def GM_of(cfg, gravity=None):
    """``GM`` of a ``point_mass`` or ``central_mass`` section."""
    return cfg.GM if cfg.GM is not None else _G(cfg, gravity) * cfg.mass


def path_function(path, GM, dim):
    """``t -> (r, v)`` of a ``path`` section (:mod:`hsim.scene.fields`)."""
    direction = path.direction or [1.0, 0.0, 0.0][:dim]
    normal = path.normal
    if path.kind == "flyby":
        return lambda t: flyby_state(GM, path.q, path.v_inf, path.t_peri, t, direction, normal,
                                     dim)
    omega = (2 * math.pi / path.period if path.period is not None
             else math.sqrt(GM / path.radius ** 3))
    return lambda t: circular_state(path.radius, omega, path.phase, t, direction, normal, dim)


def build(scene):
    """The kick terms of ``scene.fields``, in order (an empty list without fields)."""
    dim = scene.dimension
    terms = []
    for f in scene.fields or ():
        if f.kind == "uniform":
            terms.append(Uniform(f.g, f.dt))
            continue
        GM = GM_of(f, scene.gravity)
        if f.kind == "central_mass":
            terms.append(PointMass(GM, np.zeros(dim), f.softening, f.eta, f.dt))
        elif f.path is not None:
            terms.append(TidalPointMass(GM, path_function(f.path, GM, dim), f.eta, f.dt))
        else:
            terms.append(PointMass(GM, _pad(f.position or (), dim), f.softening, f.eta, f.dt))
    return terms


FIELD_TYPES = (PointMass, TidalPointMass, Uniform)  # the kick terms a scene's fields build


def of_kick(kick):
    """The external fields among the terms of ``kick`` (:class:`hsim.leapfrog.Kick`), as a
    tuple: what an outcome books the ``Σ m Φ`` of (:func:`potential_change`); empty for no
    kick."""
    if kick is None:
        return ()
    return tuple(t for t in kick.terms if isinstance(t, FIELD_TYPES))


def potential_change(terms, pos_before, mass_before, pos_after, mass_after, t):
    """``ΔW_f = Σ_f [Σ_a m_a Φ_f(x_a, t) − Σ_b m_b Φ_f(x_b, t)]``: the change of the fields'
    potential energy at time ``t`` when the particles ``(pos_before, mass_before)`` are
    replaced by ``(pos_after, mass_after)`` (a merger's members by the merged sphere at their
    centre of mass, an impact's pair by its pieces; mass that leaves as debris leaves the
    sum). The fields act on each particle alone, so only the changed rows count: O(k) for
    ``k`` rows (``docs/theory.md`` §7). ``0.0`` for no ``terms``."""
    dw = 0.0
    for term in terms:
        dw += term.potential(pos_after, mass_after, t) - term.potential(pos_before, mass_before, t)
    return dw
