"""Collision resolvers: plain objects chosen by ``collisions.model``, each carrying a compiled kernel.

Kernel protocol (the same for built-in and user kernels)::

    @numba.njit
    def kernel(i, j, n, vel, spin, mass, radius, params) -> float

- ``i, j``: the two particles, touching; ``n``: unit normal from ``i`` to ``j`` (length ``d``);
- ``vel``: ``(N, d)`` velocities, updated in place; ``spin``: ``(N, 3)`` angular velocities, or a
  ``(0, 3)`` array when the model needs no spin (so smooth scenes allocate none);
- ``mass, radius``: ``(N,)`` arrays; ``params``: the model's ``float64`` parameter vector;
- returns the kinetic energy dissipated (``≥ 0`` for physical models).

A kernel must conserve linear momentum and total angular momentum; the engines supply everything
else (advancing to contact, counters, the virial). Velocity-dependent restitution fits by reading
``u·n`` inside the kernel; spin by using ``spin``; sticking gets its own engine hook later.

Built-in models (docs/theory.md §2):

- ``restitution`` (``RESTITUTION``): smooth spheres, constant ``e``;
- ``restitution`` with a law (``RESTITUTION_LAW``): smooth spheres, ``e(v_n)`` (power or
  viscoelastic, see :func:`normal_restitution`);
- ``rough`` (``ROUGH``): spinning frictional spheres, Walton's ``β`` (or pkdgrav's
  ``e_t = −β``), optionally Coulomb-capped, with constant or velocity-dependent ``e``
  (:func:`rough_kernel`). Spin is a 3-vector; in 2D only its ``z`` component is used.
- ``merge`` (``MERGE``): pairs below the escape speed (or all, ``merge: always``) merge, which
  the engines hand to the driver (:func:`merges`, :mod:`hsim.merge`); the rest bounce with a
  constant ``e`` (the restitution kernel).

Parameter vectors of the built-ins start with three numbers ``[law, a, b]`` describing ``e``
(:func:`restitution_params`); ``rough`` appends ``[β0, μ_f, q]`` (``μ_f = inf``: no cap).
"""
import importlib
import math
from collections.abc import Mapping

import numpy as np
from numba import njit

# Built-in kernel ids, frozen into the compiled loop as constants.
RESTITUTION = 0
USER = 1
RESTITUTION_LAW = 2
ROUGH = 3
MERGE = 4

# Restitution laws: the first entry of a built-in parameter vector (stored as a float).
CONSTANT_LAW = 0.0
POWER_LAW = 1.0
VISCOELASTIC_LAW = 2.0
LAWS = {"constant": CONSTANT_LAW, "power": POWER_LAW, "viscoelastic": VISCOELASTIC_LAW}

# Viscoelastic spheres (Schwager & Pöschel 1998, PRE 57, 650; Brilliantov et al. 1996):
# e = 1 − C1 x + C2 x² + O(x³), x = (v_n/v*)^(1/5), with C1 = Γ(3/5)√π / (2^(1/5) 5^(2/5) Γ(21/10))
# = 1.15344 and C2 = (3/5) C1² = 0.79826. The series has its minimum e = 7/12 at x = 1/(1.2 C1).
VISCOELASTIC_C1 = math.gamma(0.6) * math.sqrt(math.pi) / (2 ** 0.2 * 5 ** 0.4 * math.gamma(2.1))
VISCOELASTIC_C2 = 0.6 * VISCOELASTIC_C1 ** 2
VISCOELASTIC_X_MIN = 1.0 / (1.2 * VISCOELASTIC_C1)
VISCOELASTIC_E_MIN = 7.0 / 12.0

# Moments of inertia I = q m R²: solid spheres (3D) and solid disks (2D) by default.
SOLID_SPHERE = 0.4
SOLID_DISK = 0.5


@njit(cache=True, inline="always")
def restitution_kernel(i, j, n, vel, spin, mass, radius, params):
    """Smooth spheres with normal restitution ``e = params[0]`` (docs/theory.md §2, review Eq. 3).

    Impulse ``J = (1 + e) μ u_n`` with ``u_n = (v_j − v_i)·n`` and ``μ = m_i m_j/(m_i + m_j)``:
    ``v_i += (J/m_i) n``, ``v_j −= (J/m_j) n``. Energy lost: ``(μ/2)(1 − e²) u_n²``.
    """
    e = params[0]
    dim = n.shape[0]
    un = 0.0
    for k in range(dim):
        un += (vel[j, k] - vel[i, k]) * n[k]
    if un >= 0.0:
        return 0.0
    mi = mass[i]
    mj = mass[j]
    mu = mi * mj / (mi + mj)
    J = (1.0 + e) * mu * un
    for k in range(dim):
        vel[i, k] += (J / mi) * n[k]
        vel[j, k] -= (J / mj) * n[k]
    return 0.5 * mu * (1.0 - e * e) * un * un


@njit(cache=True, inline="always")
def normal_restitution(params, speed):
    """The normal restitution ``e`` at normal impact speed ``speed = |u·n|`` (``params[:3]``).

    - constant (``params[0] = 0``): ``e = params[1]``;
    - power (``1``; Bridges, Hatzes & Lin 1984): ``e = (v_n/v_c)^γ`` above ``v_c = params[1]``
      and ``e = 1`` below it, with ``γ = params[2] < 0`` (ice: ``γ = −0.234``,
      ``v_c = 0.0077 cm/s``);
    - viscoelastic (``2``; Brilliantov et al. 1996, Schwager & Pöschel 1998): with
      ``x = (v_n/v*)^(1/5)`` and ``v* = params[1]``, ``e = 1 − C1 x + C2 x²``, ``C1 = 1.15344``,
      ``C2 = (3/5) C1²``; so ``1 − e ∝ v_n^(1/5)`` at small ``v_n``. In material terms
      ``v* = (A κ^(2/5))^(−5)`` with ``A`` the dissipative constant and
      ``κ = (3/2)^(3/2) Y √R_eff / (m_eff (1 − ν²))``. The two-term series is valid while
      ``x`` is small; past its minimum (``e = 7/12`` at ``v_n ≈ 0.196 v*``) it would rise
      again, so ``e`` is held at ``7/12`` there: keep impacts well below ``0.2 v*``.
    """
    law = params[0]
    if law == CONSTANT_LAW:
        return params[1]
    if law == POWER_LAW:
        if speed <= params[1]:
            return 1.0
        return (speed / params[1]) ** params[2]
    x = (speed / params[1]) ** 0.2
    if x >= VISCOELASTIC_X_MIN:
        return VISCOELASTIC_E_MIN
    return 1.0 - VISCOELASTIC_C1 * x + VISCOELASTIC_C2 * x * x


@njit(cache=True, inline="always")
def restitution_law_kernel(i, j, n, vel, spin, mass, radius, params):
    """Smooth spheres with velocity-dependent restitution ``e(|u_n|)`` (:func:`normal_restitution`).

    The update is that of :func:`restitution_kernel` with ``e`` evaluated at the impact speed:
    ``J = (1 + e) μ u_n``, ``v_i += (J/m_i) n``, ``v_j −= (J/m_j) n``; energy lost
    ``(μ/2)(1 − e²) u_n²``.
    """
    dim = n.shape[0]
    un = 0.0
    for k in range(dim):
        un += (vel[j, k] - vel[i, k]) * n[k]
    if un >= 0.0:
        return 0.0
    e = normal_restitution(params, -un)
    mi = mass[i]
    mj = mass[j]
    mu = mi * mj / (mi + mj)
    J = (1.0 + e) * mu * un
    for k in range(dim):
        vel[i, k] += (J / mi) * n[k]
        vel[j, k] -= (J / mj) * n[k]
    return 0.5 * mu * (1.0 - e * e) * un * un


@njit(cache=True, inline="always")
def rough_kernel(i, j, n, vel, spin, mass, radius, params):
    """Rough spinning spheres: Walton's tangential restitution ``β``, optionally Coulomb-capped.

    docs/theory.md §2 (Walton 1993; Luding et al. 1998; pkdgrav's ``e_t = −β``, Richardson 1994).
    With ``n`` from ``i`` to ``j``, ``I = q m R²`` and ``W = R_i ω_i + R_j ω_j``, the relative
    velocity of the contact points is ``u = (v_j − v_i) − W × n``, ``u_n = (u·n) n`` and
    ``u_t = u − u_n``. With ``μ = m_i m_j/(m_i + m_j)`` and ``k = q/(1 + q)`` (``2/7`` for solid
    spheres) the impulse on ``i`` is

        ``P = (1 + e) μ u_n + (1 + β) μ k u_t``,

    ``v_i += P/m_i``, ``v_j −= P/m_j``, ``ω_i += R_i (n × P)/I_i``, ``ω_j += R_j (n × P)/I_j``, so
    that ``u_n' = −e u_n`` and ``u_t' = −β u_t``: ``β = −1`` is smooth, ``β = 1`` perfectly
    rough. Coulomb friction ``μ_f`` caps the tangential impulse at ``μ_f |P_n|``:
    ``β = min(β0, −1 + μ_f (1 + e)(1 + 1/q)|u_n|/|u_t|)``. Energy lost:
    ``(μ/2)[(1 − e²) u_n² + k (1 − β²) |u_t|²]``.

    ``params = [law, a, b, β0, μ_f, q]``; ``e`` comes from :func:`normal_restitution`. In 2D
    only ``ω_z`` takes part (``ω × n`` stays in the plane); in 1D there is no tangent and the
    update is the smooth one. Spin ``(N, 3)`` must have a row per particle.
    """
    dim = n.shape[0]
    nx = n[0]
    ny = n[1] if dim > 1 else 0.0
    nz = n[2] if dim > 2 else 0.0
    vx = vel[j, 0] - vel[i, 0]
    vy = vel[j, 1] - vel[i, 1] if dim > 1 else 0.0
    vz = vel[j, 2] - vel[i, 2] if dim > 2 else 0.0
    un = vx * nx + vy * ny + vz * nz
    if un >= 0.0:
        return 0.0
    e = normal_restitution(params, -un)
    ri = radius[i]
    rj = radius[j]
    wx = 0.0
    wy = 0.0
    wz = 0.0
    if dim == 3:
        wx = ri * spin[i, 0] + rj * spin[j, 0]
        wy = ri * spin[i, 1] + rj * spin[j, 1]
    if dim > 1:
        wz = ri * spin[i, 2] + rj * spin[j, 2]
    # tangential contact velocity u_t = (v_j − v_i) − u_n n − W × n
    tx = vx - un * nx - (wy * nz - wz * ny)
    ty = vy - un * ny - (wz * nx - wx * nz)
    tz = vz - un * nz - (wx * ny - wy * nx)
    gt2 = tx * tx + ty * ty + tz * tz
    beta = params[3]
    mu_f = params[4]
    q = params[5]
    k = q / (1.0 + q)
    if mu_f < np.inf and gt2 > 0.0:
        cap = -1.0 + mu_f * (1.0 + e) * (-un) / (k * np.sqrt(gt2))
        if cap < beta:
            beta = cap
    mi = mass[i]
    mj = mass[j]
    mu = mi * mj / (mi + mj)
    jn = (1.0 + e) * mu * un
    jt = (1.0 + beta) * mu * k
    px = jn * nx + jt * tx
    py = jn * ny + jt * ty
    pz = jn * nz + jt * tz
    si = 1.0 / (q * mi * ri)  # Δω = R (n × P)/I = (n × P)/(q m R)
    sj = 1.0 / (q * mj * rj)
    vel[i, 0] += px / mi
    vel[j, 0] -= px / mj
    if dim > 1:
        vel[i, 1] += py / mi
        vel[j, 1] -= py / mj
        # n × P = jt (n × u_t): the normal part of P exerts no torque
        az = jt * (nx * ty - ny * tx)
        spin[i, 2] += az * si
        spin[j, 2] += az * sj
    if dim > 2:
        vel[i, 2] += pz / mi
        vel[j, 2] -= pz / mj
        ax = jt * (ny * tz - nz * ty)
        ay = jt * (nz * tx - nx * tz)
        spin[i, 0] += ax * si
        spin[i, 1] += ay * si
        spin[j, 0] += ax * sj
        spin[j, 1] += ay * sj
    return 0.5 * mu * ((1.0 - e * e) * un * un + k * (1.0 - beta * beta) * gt2)


@njit(cache=True, inline="always")
def builtin_kernel(kernel_id, i, j, n, vel, spin, mass, radius, params):
    """Apply the built-in kernel ``kernel_id`` (a compile-time constant in the fast loop).

    Every built-in model adds one branch here; with ``kernel_id`` frozen into the loop the other
    branches are pruned, so a scene compiles only its own kernel.
    """
    if kernel_id == RESTITUTION:
        return restitution_kernel(i, j, n, vel, spin, mass, radius, params)
    if kernel_id == RESTITUTION_LAW:
        return restitution_law_kernel(i, j, n, vel, spin, mass, radius, params)
    if kernel_id == ROUGH:
        return rough_kernel(i, j, n, vel, spin, mass, radius, params)
    if kernel_id == MERGE:
        return restitution_kernel(i, j, n, vel, spin, mass, radius, params)
    return 0.0


@njit(cache=True, inline="always")
def merges(i, j, vel, mass, radius, params, dim):
    """Whether touching ``i`` and ``j`` merge under the ``merge`` model's ``params``.

    ``params = [e, 2G, q]``: they merge when ``|v_j − v_i|² < 2G (m_i + m_j)/(R_i + R_j)``
    (below the mutual escape speed; Richardson et al. 2000), always when ``2G < 0``.
    """
    two_g = params[1]
    if two_g < 0.0:
        return True
    v2 = 0.0
    for k in range(dim):
        d = vel[j, k] - vel[i, k]
        v2 += d * d
    return v2 * (radius[i] + radius[j]) < two_g * (mass[i] + mass[j])


class Resolver:
    """A collision model: a name, a compiled kernel and its parameter vector.

    ``resolve`` applies the kernel to one contact; the reference engine calls it directly and the
    fast engine compiles ``kernel`` into its loop (built-ins by ``kernel_id``, user kernels by
    closure).
    """

    name = "resolver"
    kernel_id = USER
    needs_spin = False

    def __init__(self, kernel, params):
        self.kernel = kernel
        self.params = np.ascontiguousarray(params, dtype=np.float64)

    def resolve(self, i, j, n, vel, spin, mass, radius):
        """Resolve the contact of ``i`` and ``j`` with unit normal ``n``; returns energy lost."""
        return self.kernel(i, j, n, vel, spin, mass, radius, self.params)

    @property
    def restitution(self):
        """Normal restitution used for walls by default (1 if the model has no ``e``)."""
        return 1.0

    def elastic_params(self):
        """Parameters that make this model's kernel elastic (for the TC rule), or None."""
        return None

    def moments_of_inertia(self, mass, radius):
        """Per-particle moments of inertia ``I`` for the spin diagnostics (``None``: no spin)."""
        return None

    def describe(self):
        """One line for ``hsim check``."""
        return self.name


class Elastic(Resolver):
    """Elastic smooth spheres: restitution with ``e = 1`` (no energy lost)."""

    name = "elastic"
    kernel_id = RESTITUTION

    def __init__(self):
        super().__init__(restitution_kernel, [1.0])

    def elastic_params(self):
        return self.params


class Restitution(Resolver):
    """Smooth spheres with a constant normal coefficient of restitution ``e`` in ``[0, 1]``."""

    name = "restitution"
    kernel_id = RESTITUTION

    def __init__(self, e):
        super().__init__(restitution_kernel, [e])

    def elastic_params(self):
        return np.array([1.0])

    @property
    def restitution(self):
        return float(self.params[0])

    def describe(self):
        return f"restitution e={self.params[0]:g}"


class VelocityRestitution(Resolver):
    """Smooth spheres with a velocity-dependent restitution law ``e(v_n)``.

    ``law`` is a mapping as in the scene: ``{law: power, v_c: ..., exponent: -0.234}`` (Bridges
    et al. 1984) or ``{law: viscoelastic, v_star: ...}`` (see :func:`normal_restitution`).
    """

    name = "restitution"
    kernel_id = RESTITUTION_LAW

    def __init__(self, law):
        super().__init__(restitution_law_kernel, restitution_params(law))

    def elastic_params(self):
        return np.array([CONSTANT_LAW, 1.0, 0.0])

    @property
    def restitution(self):
        return 1.0  # every law tends to e = 1 at low speed; walls need their own box.e

    def describe(self):
        return f"restitution e={describe_law(self.params)}"


class Rough(Resolver):
    """Rough spinning spheres (:func:`rough_kernel`), in one of docs/theory.md §2's conventions.

    Give exactly one of ``beta`` (Walton: ``u_t' = −β u_t``, ``β ∈ [−1, 1]``, −1 smooth, +1
    perfectly rough), ``e_t`` (pkdgrav: ``u_t' = e_t u_t``, so ``β = −e_t``) or ``mu`` with
    ``beta0`` (Walton with Coulomb friction: ``β = min(β0, −1 + μ (1 + e)(1 + 1/q)|u_n|/|u_t|)``).
    ``e`` is a number or a law mapping (:class:`VelocityRestitution`); ``inertia_factor`` is
    ``q`` in ``I = q m R²`` (2/5 solid spheres; the scene defaults to 1/2, solid disks, in 2D).
    The kernel always works with Walton's ``β``.

    Example::

        Rough(e=0.9, beta=0.5)             # Walton
        Rough(e=0.9, e_t=-0.5)             # the same, pkdgrav convention
        Rough(e=0.9, mu=0.25, beta0=0.4)   # Coulomb-limited Walton
    """

    name = "rough"
    kernel_id = ROUGH
    needs_spin = True

    def __init__(self, e, beta=None, e_t=None, mu=None, beta0=None, inertia_factor=SOLID_SPHERE):
        beta0, mu = _tangential(beta, e_t, mu, beta0)
        q = float(inertia_factor)
        if not 0.0 < q <= 1.0:
            raise ValueError(f"collisions.inertia_factor: got {inertia_factor!r}; expected a "
                             f"number in (0, 1] (q in I = q m R²)")
        self.convention = ("walton" if beta is not None else "pkdgrav" if e_t is not None
                           else "coulomb")
        super().__init__(rough_kernel, list(restitution_params(e)) + [beta0, mu, q])

    def elastic_params(self):
        """Elastic and smooth (``e = 1``, ``β = −1``): no energy lost, spins untouched."""
        return np.array([CONSTANT_LAW, 1.0, 0.0, -1.0, np.inf, self.inertia_factor])

    @property
    def beta(self):
        """Walton's tangential restitution ``β`` (the cap ``β0`` with Coulomb friction)."""
        return float(self.params[3])

    @property
    def friction(self):
        """Coulomb friction coefficient ``μ_f`` (``inf``: no cap)."""
        return float(self.params[4])

    @property
    def inertia_factor(self):
        """``q`` in ``I = q m R²``."""
        return float(self.params[5])

    @property
    def restitution(self):
        return float(self.params[1]) if self.params[0] == CONSTANT_LAW else 1.0

    def moments_of_inertia(self, mass, radius):
        """``I = q m R²`` per particle."""
        return self.inertia_factor * np.asarray(mass) * np.asarray(radius) ** 2

    def describe(self):
        if self.convention == "coulomb":
            tangential = f"mu={self.friction:g} beta0={self.beta:g}"
        elif self.convention == "pkdgrav":
            tangential = f"e_t={-self.beta:g} (Walton beta={self.beta:g})"
        else:
            tangential = f"beta={self.beta:g} (Walton)"
        return (f"rough e={describe_law(self.params)} {tangential} "
                f"inertia_factor={self.inertia_factor:g}")


def _tangential(beta, e_t, mu, beta0):
    """``(β0, μ_f)`` from exactly one tangential convention (see :class:`Rough`)."""
    given = [name for name, v in (("beta", beta), ("e_t", e_t), ("mu", mu), ("beta0", beta0))
             if v is not None]
    coulomb = mu is not None or beta0 is not None
    if not given or (coulomb and (beta is not None or e_t is not None)) or (
            beta is not None and e_t is not None):
        raise ValueError(f"collisions: got {', '.join(given) or 'none'} of beta, e_t, mu/beta0; "
                         f"expected exactly one of beta (Walton), e_t (pkdgrav) or mu with beta0")
    if coulomb:
        if mu is None or beta0 is None:
            missing = "mu" if mu is None else "beta0"
            raise ValueError(f"collisions.{missing}: got nothing; expected a number "
                             f"(Coulomb friction needs both mu and beta0)")
        if not float(mu) >= 0.0:
            raise ValueError(f"collisions.mu: got {mu!r}; expected a number >= 0")
        name, value, b, mu = "beta0", beta0, float(beta0), float(mu)
    elif beta is not None:
        name, value, b, mu = "beta", beta, float(beta), np.inf
    else:
        name, value, b, mu = "e_t", e_t, -float(e_t), np.inf
    if not -1.0 <= b <= 1.0:
        raise ValueError(f"collisions.{name}: got {value!r}; expected a number in [-1, 1]")
    return b, mu


def restitution_params(e):
    """``[law, a, b]`` for a restitution given as a number or a law mapping.

    ``0.9`` → ``[0, 0.9, 0]``; ``{law: power, v_c: v, exponent: γ}`` → ``[1, v, γ]``
    (``exponent`` defaults to Bridges' −0.234); ``{law: viscoelastic, v_star: v}`` → ``[2, v, 0]``.
    A scene's law section (:class:`hsim.scene.PowerLaw`, ...) works as its mapping.
    """
    if hasattr(e, "model_dump"):
        e = e.model_dump()
    if not isinstance(e, Mapping):
        value = float(e)
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"collisions.e: got {e!r}; expected a number in [0, 1]")
        return np.array([CONSTANT_LAW, value, 0.0])
    e = dict(e)
    law = e.pop("law", None)
    if law == "power":
        if "v_c" not in e:
            raise ValueError("collisions.e.v_c: got nothing; expected a speed > 0")
        v_c, exponent = float(e.pop("v_c")), float(e.pop("exponent", -0.234))
        if not v_c > 0.0:
            raise ValueError(f"collisions.e.v_c: got {v_c!r}; expected a speed > 0")
        if not exponent < 0.0:
            raise ValueError(f"collisions.e.exponent: got {exponent!r}; expected a number < 0")
        params = [POWER_LAW, v_c, exponent]
    elif law == "viscoelastic":
        if "v_star" not in e:
            raise ValueError("collisions.e.v_star: got nothing; expected a speed > 0")
        v_star = float(e.pop("v_star"))
        if not v_star > 0.0:
            raise ValueError(f"collisions.e.v_star: got {v_star!r}; expected a speed > 0")
        params = [VISCOELASTIC_LAW, v_star, 0.0]
    else:
        raise ValueError(f"collisions.e.law: got {law!r}; expected power or viscoelastic")
    if e:
        raise ValueError(f"collisions.e: got unexpected keys {sorted(e)}; expected only the "
                         f"keys of law {law}")
    return np.array(params)


def describe_law(params):
    """``0.9``, ``power(v_c=0.0077, exponent=-0.234)`` or ``viscoelastic(v_star=...)``."""
    if params[0] == CONSTANT_LAW:
        return f"{params[1]:g}"
    if params[0] == POWER_LAW:
        return f"power(v_c={params[1]:g}, exponent={params[2]:g})"
    return f"viscoelastic(v_star={params[1]:g})"


class Merge(Resolver):
    """Merging spheres (:class:`hsim.scene.Merge`): ``params = [e, 2G or −1 (always), q]``.

    Bounces use the restitution kernel with ``e = params[0]``; merges are done by the driver
    (:func:`hsim.merge.merge_group`), which needs the spins to keep angular momentum.
    """

    name = "merge"
    kernel_id = MERGE
    needs_spin = True

    def __init__(self, e=0.0, merge="escape", G=None, inertia_factor=SOLID_SPHERE):
        if merge == "escape" and G is None:
            raise ValueError("collisions.merge: got 'escape' without gravity; expected always, "
                             "or a gravity section (the escape speed needs G)")
        two_g = -1.0 if merge == "always" else 2.0 * float(G)
        super().__init__(restitution_kernel, [float(e), two_g, float(inertia_factor)])
        self.always = merge == "always"

    def elastic_params(self):
        return np.array([1.0, self.params[1], self.params[2]])

    @property
    def restitution(self):
        return float(self.params[0])

    @property
    def inertia_factor(self):
        return float(self.params[2])

    def moments_of_inertia(self, mass, radius):
        return self.params[2] * mass * radius ** 2

    def describe(self):
        when = "always" if self.always else "below the escape speed"
        return f"merge {when}, else restitution e={self.params[0]:g}"


class UserKernel(Resolver):
    """A user-supplied ``@numba.njit`` kernel following the protocol in this module's docstring.

    Chosen in a scene by ``{model: user, kernel: "package.module:function", params: [...]}`` or
    in Python by passing the dispatcher itself. It is compiled into the fast loop per process
    (numba cannot cache a loop closed over a foreign dispatcher).
    """

    name = "user"
    kernel_id = USER

    def __init__(self, kernel, params=(), restitution=1.0):
        if isinstance(kernel, str):
            kernel = _import_kernel(kernel)
        super().__init__(kernel, np.asarray(params, dtype=np.float64).reshape(-1))
        self._wall_e = float(restitution)

    @property
    def restitution(self):
        return self._wall_e

    def describe(self):
        return f"user kernel {getattr(self.kernel, '__name__', self.kernel)!s}"


def _import_kernel(spec):
    """The ``@njit`` function named ``"package.module:function"``; SceneError if there is none."""
    from .errors import SceneError
    module, _, attr = spec.partition(":")
    if not attr:
        raise SceneError("collisions.kernel", spec, "a kernel named 'package.module:function'")
    try:
        fn = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as err:
        raise SceneError("collisions.kernel", spec,
                         f"an importable numba.njit function ({err})") from None
    if not hasattr(fn, "py_func"):
        raise SceneError("collisions.kernel", spec, "a numba.njit function (this one is not)")
    return fn


def make_resolver(cfg):
    """Build the resolver named by a ``collisions`` config mapping (``{'model': ..., ...}``)."""
    cfg = dict(cfg)
    model = cfg.pop("model")
    cfg.pop("min_speed", None)  # an engine rule (hsim.collapse), not part of the kernel
    if model == "elastic":
        return Elastic()
    if model == "restitution":
        e = cfg["e"]
        return VelocityRestitution(e) if isinstance(e, Mapping) else Restitution(e)
    if model == "rough":
        return Rough(cfg.pop("e"), **{k: v for k, v in cfg.items() if v is not None})
    if model == "user":
        return UserKernel(cfg["kernel"], cfg.get("params", ()), cfg.get("e", 1.0))
    if model == "merge":
        return Merge(cfg.get("e", 0.0), cfg.get("merge", "escape"), cfg.get("G"),
                     cfg.get("inertia_factor") or SOLID_SPHERE)
    raise ValueError(f"collisions.model: got {model!r}; expected elastic, restitution, rough, "
                     f"user or merge")
