"""Contact between rigid aggregates: first-contact time (conservative advancement) and bounce.

**First contact** (:func:`first_contact`, kernel :func:`first_contact_kernel`). Members of a
spinning aggregate move on curves, so the earliest root of ``g(t) = min_ij (|x_j(t) − x_i(t)| −
r_i − r_j)`` is found by conservative advancement (docs/theory.md §6), which never steps past a
contact of the exact torque-free motion:

1. Bounding spheres (``|b_i| + r_i ≤ ρ`` about each centre of mass) move on straight lines, so
   until they touch nothing can; their touching time is the exact straight-line
   :func:`hsim.predict.contact_dt`, and bounding spheres that are apart and receding mean no
   contact ever.
2. Inside, every member pair ``p`` gets a rigorous second-order bound. With ``r = x_j − x_i``,
   ``d²|r|/dt² = (|ṙ|² − (r̂·ṙ)²)/|r| + r̂·r̈ ≥ −|r̈|`` and, torque-free,
   ``|r̈| ≤ A_1 |b_i| + A_2 |b_j|``, ``A = |ω̇|_max + ω_max²``, ``ω_max = sqrt(2E/I_1) ≥ |ω(t)|``,
   ``|ω̇| = |I⁻¹(L_b × ω_b)| ≤ |L| ω_max / I_1``. Hence
   ``g_p(t + τ) ≥ g_p + ġ_p τ − ½ A_p τ²`` and the pair cannot touch before
   ``τ_p = 2 g_p / (−ġ_p + sqrt(ġ_p² + 2 A_p g_p))``; the step is ``min_p τ_p``. Near an
   approaching contact this converges quadratically; it is exact for ``A = 0``-members.
3. A pair is in contact when ``g_p ≤ tol`` and ``ġ_p < 0`` (approaching). Touching pairs that
   separate (just after a bounce) never stop the advance.

The bounds hold for the exact torque-free motion; the numerical rotation
(:func:`.rotation.free_rotate`) follows it to ~1e-14 of a radius per radian, which is the only
slack (measured as the largest overlap in ``tests/test_aggregates.py``: ~1e-12 radii). Bodies
that do not spin use the exact straight-line formula for every member pair.
:func:`advance_to_contact` is the same search in caller-given scratch arrays (it allocates
nothing, so it runs without reference counting; the engine's narrow phase reuses one set for
all candidates of a prediction); :func:`bounce_in` and :func:`contact_velocity_in` are the
bounce and the contact velocity in caller-given scratch likewise. The pair loop is
``O(n_1 n_2)`` per step, which suits aggregates of up to a few hundred members; larger ones
would want a bounding-volume tree per body.

**Bounce** (:func:`bounce`, kernel :func:`bounce_kernel`; docs/theory.md §6). With the contact point
``P``, the unit normal ``n`` from body 1 to body 2, ``c_i = P − X_i`` and world inverse inertia
tensors ``I_i⁻¹ = R_i diag(1/I) R_iᵀ``, the contact-point relative velocity is
``u = (V_2 + ω_2 × c_2) − (V_1 + ω_1 × c_1)``. An impulse ``J`` on body 2 (``−J`` on body 1)
changes it by ``K J`` with

    ``K = (1/m_1 + 1/m_2) 𝟙 − [c_1]× I_1⁻¹ [c_1]× − [c_2]× I_2⁻¹ [c_2]×``.

- Smooth (the default): ``J = j n`` with ``j = −(1 + e) u_n / (n·K n)``, so ``u_n' = −e u_n``;
  ``e = 1`` conserves energy. The tangential contact velocity changes too, as ``K n`` need not
  be parallel to ``n`` for aggregates.
- Rough (``e_t`` given): ``J = K⁻¹ Δu`` with ``Δu = −(1 + e) u_n n − (1 − e_t) u_t`` gives
  ``u_n' = −e u_n`` and ``u_t' = e_t u_t`` (pkdgrav's convention, Richardson 1994; ``e_t = −1``
  perfectly rough). With ``e = 1, e_t = −1`` the contact velocity is reversed and energy is
  conserved. For spheres ``n`` is an eigenvector of ``K`` and the law always dissipates; for
  aggregates ``K`` couples ``u_n`` and ``u_t``, and ``ΔE = ½ (u' − u)ᵀ K⁻¹ (u' + u)`` can be
  positive for ``e_t > −1``: the returned dissipation says so (it is then negative).

Then ``V_1 −= J/m_1``, ``V_2 += J/m_2``, ``L_1 −= c_1 × J``, ``L_2 += c_2 × J``, i.e.
``Δω_1 = −I_1⁻¹(c_1 × J)``, ``Δω_2 = I_2⁻¹(c_2 × J)``: momentum and total angular momentum are
conserved exactly.
"""
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from hsim.predict import contact_dt

from .rigid import _bad, _spin3, _world_inertia_in
from .rotation import free_rotate, izz, quat_to_matrix, rotate_inv3, rotational_energy

__all__ = ["Contact", "first_contact", "bounce", "contact_geometry", "first_contact_kernel",
           "advance_to_contact", "bounce_kernel", "bounce_in", "contact_velocity",
           "contact_velocity_in", "min_gap"]

FOUND, NONE, STALLED = 0, 1, 2
"""Status codes of :func:`first_contact_kernel`."""


@dataclass(frozen=True)
class Contact:
    """A predicted contact: after ``dt``, member ``member_a`` of the first body touches member
    ``member_b`` of the second (``gap`` ∈ [0, tol] there); ``iterations`` of the advancement."""
    dt: float
    member_a: int
    member_b: int
    gap: float
    iterations: int


@njit(cache=True, _nrt=False)
def _members_world(X, q, off, out, R):
    """World member centres ``X + R b_i`` into ``out`` and ``R(q)`` into ``R``."""
    quat_to_matrix(q, R)
    for i in range(off.shape[0]):
        for a in range(3):
            out[i, a] = X[a] + R[a, 0] * off[i, 0] + R[a, 1] * off[i, 1] + R[a, 2] * off[i, 2]


@njit(cache=True, _nrt=False)
def _accel_bound(q, L, I, dim):
    """``(ω_max, A)`` of the module docstring for one body (``ω̇ = 0`` in 2D, exact ``ω``)."""
    L2 = L[0] * L[0] + L[1] * L[1] + L[2] * L[2]
    if L2 == 0.0:
        return 0.0, 0.0
    if dim == 2:
        w = abs(L[2]) / izz(q, I) * (1.0 + 1e-12)
        return w, w * w
    w = math.sqrt(2.0 * rotational_energy(q, L, I) / I[0]) * (1.0 + 1e-12)
    return w, math.sqrt(L2) * w / I[0] + w * w


@njit(cache=True, _nrt=False, inline="always")
def _spin(q, L, I, R, out):
    """World spin ``ω = R I⁻¹ Rᵀ L`` into ``out`` with ``R = R(q)`` given (as
    :func:`.rigid.spin_of`, the same operations, without its scratch arrays)."""
    l0, l1, l2 = rotate_inv3(q, L[0], L[1], L[2])
    l0 /= I[0]
    l1 /= I[1]
    l2 /= I[2]
    for a in range(3):
        out[a] = R[a, 0] * l0 + R[a, 1] * l1 + R[a, 2] * l2


@njit(cache=True)
def min_gap(X1, q1, off1, rad1, X2, q2, off2, rad2):
    """``(g, i, j)``: the smallest ``|x_j − x_i| − r_i − r_j`` over member pairs and its pair."""
    R = np.empty((3, 3))
    x1 = np.empty((off1.shape[0], 3))
    x2 = np.empty((off2.shape[0], 3))
    _members_world(X1, q1, off1, x1, R)
    _members_world(X2, q2, off2, x2, R)
    best = np.inf
    bi = -1
    bj = -1
    for i in range(x1.shape[0]):
        for j in range(x2.shape[0]):
            d0 = x2[j, 0] - x1[i, 0]
            d1 = x2[j, 1] - x1[i, 1]
            d2 = x2[j, 2] - x1[i, 2]
            g = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - rad1[i] - rad2[j]
            if g < best:
                best = g
                bi = i
                bj = j
    return best, bi, bj


@njit(cache=True)
def first_contact_kernel(X1, V1, q1, L1, I1, off1, rad1, X2, V2, q2, L2, I2, off2, rad2,
                         t_max, tol, theta, dim, max_iter):
    """Earliest contact within ``t_max`` of two free bodies given at the same time.

    Returns ``(status, dt, i, j, iterations)`` with ``status`` ``FOUND`` (members ``i`` of body 1
    and ``j`` of body 2 touch after ``dt``), ``NONE`` (no contact before ``t_max``) or
    ``STALLED`` (``max_iter`` steps without deciding). The inputs are not modified.
    """
    n1 = off1.shape[0]
    n2 = off2.shape[0]
    return advance_to_contact(X1, V1, q1, L1, I1, off1, rad1, X2, V2, q2, L2, I2, off2, rad2,
                              t_max, tol, theta, dim, max_iter, np.empty((n1, 4)),
                              np.empty((n2, 4)), np.empty((7, 4)), np.empty((3, 3)))


@njit(cache=True, _nrt=False)
def advance_to_contact(X1, V1, q1, L1, I1, off1, rad1, X2, V2, q2, L2, I2, off2, rad2,
                       t_max, tol, theta, dim, max_iter, w1s, w2s, work, R):
    """:func:`first_contact_kernel` in caller-given scratch, allocating nothing: ``w1s``
    (``≥ n1`` rows × 4) and ``w2s`` (``≥ n2`` × 4) hold the members' world centres (columns
    0–2) and ``|b|`` (column 3); ``work`` (7 × 4) the advanced centres, orientations and
    spins and the relative velocity; ``R`` (3 × 3) a rotation matrix. The same operations as
    the allocating kernel had, so the same bits.
    """
    n1 = off1.shape[0]
    n2 = off2.shape[0]
    x1 = w1s[:n1, :3]
    x2 = w2s[:n2, :3]
    b1 = w1s[:n1, 3]
    b2 = w2s[:n2, 3]
    Xa = work[0]
    Xb = work[1]
    qa = work[2]
    qb = work[3]
    wa = work[4]
    wb = work[5]
    dv = work[6]
    reach = 0.0
    reach1 = 0.0
    for i in range(n1):
        b1[i] = math.sqrt(off1[i, 0] ** 2 + off1[i, 1] ** 2 + off1[i, 2] ** 2)
        reach1 = max(reach1, b1[i] + rad1[i])
    reach2 = 0.0
    for j in range(n2):
        b2[j] = math.sqrt(off2[j, 0] ** 2 + off2[j, 1] ** 2 + off2[j, 2] ** 2)
        reach2 = max(reach2, b2[j] + rad2[j])
    reach = reach1 + reach2
    for k in range(3):
        dv[k] = V2[k] - V1[k]
    vv = dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]
    w1, A1 = _accel_bound(q1, L1, I1, dim)
    w2, A2 = _accel_bound(q2, L2, I2, dim)
    if w1 == 0.0 and w2 == 0.0:  # straight lines: the exact formula per member pair
        _members_world(X1, q1, off1, x1, R)
        _members_world(X2, q2, off2, x2, R)
        best = np.inf
        bi = -1
        bj = -1
        for i in range(n1):
            for j in range(n2):
                r0 = x2[j, 0] - x1[i, 0]
                r1 = x2[j, 1] - x1[i, 1]
                r2 = x2[j, 2] - x1[i, 2]
                s = rad1[i] + rad2[j]
                t = contact_dt(r0 * r0 + r1 * r1 + r2 * r2, r0 * dv[0] + r1 * dv[1] + r2 * dv[2],
                               vv, s * s)
                if t < best:
                    best = t
                    bi = i
                    bj = j
        if best <= t_max:
            return FOUND, best, bi, bj, 1
        return NONE, np.inf, -1, -1, 1
    for k in range(4):
        qa[k] = q1[k]
        qb[k] = q2[k]
    for k in range(3):
        Xa[k] = X1[k]
        Xb[k] = X2[k]
    t = 0.0
    it = 0
    jumped = False
    while it < max_iter:
        it += 1
        # 1. bounding spheres on straight lines
        D0 = Xb[0] - Xa[0]
        D1 = Xb[1] - Xa[1]
        D2 = Xb[2] - Xa[2]
        DD = D0 * D0 + D1 * D1 + D2 * D2
        if DD > reach * reach:
            bdot = D0 * dv[0] + D1 * dv[1] + D2 * dv[2]
            tb = contact_dt(DD, bdot, vv, reach * reach)
            if tb == np.inf or t + tb > t_max:
                return NONE, np.inf, -1, -1, it
            if not jumped:
                jumped = True
                tau = tb
                t += tau
                for k in range(3):
                    Xa[k] += V1[k] * tau
                    Xb[k] += V2[k] * tau
                free_rotate(qa, L1, I1, tau, theta, dim)
                free_rotate(qb, L2, I2, tau, theta, dim)
                continue
        # 2. member pairs, second-order bound
        jumped = False
        _members_world(Xa, qa, off1, x1, R)
        _spin(qa, L1, I1, R, wa)
        _members_world(Xb, qb, off2, x2, R)
        _spin(qb, L2, I2, R, wb)
        tau = np.inf
        gbest = np.inf
        ci = -1
        cj = -1
        for i in range(n1):
            ra0 = x1[i, 0] - Xa[0]
            ra1 = x1[i, 1] - Xa[1]
            ra2 = x1[i, 2] - Xa[2]
            va0 = V1[0] + wa[1] * ra2 - wa[2] * ra1
            va1 = V1[1] + wa[2] * ra0 - wa[0] * ra2
            va2 = V1[2] + wa[0] * ra1 - wa[1] * ra0
            for j in range(n2):
                rb0 = x2[j, 0] - Xb[0]
                rb1 = x2[j, 1] - Xb[1]
                rb2 = x2[j, 2] - Xb[2]
                r0 = x2[j, 0] - x1[i, 0]
                r1 = x2[j, 1] - x1[i, 1]
                r2 = x2[j, 2] - x1[i, 2]
                d = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
                g = d - rad1[i] - rad2[j]
                u0 = V2[0] + wb[1] * rb2 - wb[2] * rb1 - va0
                u1 = V2[1] + wb[2] * rb0 - wb[0] * rb2 - va1
                u2 = V2[2] + wb[0] * rb1 - wb[1] * rb0 - va2
                gd = (r0 * u0 + r1 * u1 + r2 * u2) / d
                if g <= tol:
                    if gd < 0.0 and g < gbest:
                        gbest = g
                        ci = i
                        cj = j
                    g = max(g, 0.0)
                A = A1 * b1[i] + A2 * b2[j]
                if A > 0.0:
                    root = math.sqrt(gd * gd + 2.0 * A * g)
                    if gd >= 0.0:
                        tp = (gd + root) / A
                    else:
                        tp = 2.0 * g / (root - gd)
                elif gd < 0.0:
                    tp = g / -gd
                else:
                    tp = np.inf
                if tp < tau:
                    tau = tp
        if ci >= 0:
            return FOUND, t, ci, cj, it
        if tau == np.inf:
            # every pair recedes and moves on straight lines (A = 0: the spinning body's
            # members sit at its centre), so |r| is convex and keeps growing
            return NONE, np.inf, -1, -1, it
        if t + tau > t_max:
            return NONE, np.inf, -1, -1, it
        if tau == 0.0:  # touching exactly with zero normal speed: count as contact
            gmin = np.inf
            for i in range(n1):
                for j in range(n2):
                    r0 = x2[j, 0] - x1[i, 0]
                    r1 = x2[j, 1] - x1[i, 1]
                    r2 = x2[j, 2] - x1[i, 2]
                    g = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2) - rad1[i] - rad2[j]
                    if g < gmin:
                        gmin = g
                        ci = i
                        cj = j
            return FOUND, t, ci, cj, it
        t += tau
        for k in range(3):
            Xa[k] += V1[k] * tau
            Xb[k] += V2[k] * tau
        free_rotate(qa, L1, I1, tau, theta, dim)
        free_rotate(qb, L2, I2, tau, theta, dim)
    return STALLED, t, -1, -1, it


@njit(cache=True, _nrt=False)
def _cross(a, b, out):
    """``out = a × b`` (3-vectors)."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True, _nrt=False)
def _add_cross_term(K, c, Ji, C):
    """``K −= [c]× Ji [c]×`` (the rotational part of the collision matrix); ``C`` (3×3)
    scratch."""
    for a in range(3):
        for b in range(3):
            C[a, b] = 0.0
    C[0, 1] = -c[2]
    C[0, 2] = c[1]
    C[1, 0] = c[2]
    C[1, 2] = -c[0]
    C[2, 0] = -c[1]
    C[2, 1] = c[0]
    for a in range(3):
        for b in range(3):
            s = 0.0
            for k in range(3):
                for l in range(3):
                    s += C[a, k] * Ji[k, l] * C[l, b]
            K[a, b] -= s


@njit(cache=True, _nrt=False)
def _kinetic(m1, V1, L1, w1, m2, V2, L2, w2):
    s = 0.0
    for a in range(3):
        s += m1 * V1[a] * V1[a] + m2 * V2[a] * V2[a] + L1[a] * w1[a] + L2[a] * w2[a]
    return 0.5 * s


@njit(cache=True)
def contact_velocity(X1, V1, q1, L1, I1, X2, V2, q2, L2, I2, P, u):
    """Relative velocity ``u = (V_2 + ω_2 × c_2) − (V_1 + ω_1 × c_1)`` of the material points at
    ``P`` (``c_i = P − X_i``) into ``u`` (3); ``u·n < 0`` means approaching (e.g. for a rule
    that sticks below an impact speed and bounces above it)."""
    contact_velocity_in(X1, V1, q1, L1, I1, X2, V2, q2, L2, I2, P, u, np.empty((3, 3)))


@njit(cache=True, _nrt=False)
def contact_velocity_in(X1, V1, q1, L1, I1, X2, V2, q2, L2, I2, P, u, R):
    """:func:`contact_velocity` with ``R`` (3×3) as scratch, allocating nothing (the same
    operations)."""
    w0, w1, w2 = _spin3(q2, L2, I2, R)
    c0 = P[0] - X2[0]
    c1 = P[1] - X2[1]
    c2 = P[2] - X2[2]
    u[0] = V2[0] + (w1 * c2 - w2 * c1)
    u[1] = V2[1] + (w2 * c0 - w0 * c2)
    u[2] = V2[2] + (w0 * c1 - w1 * c0)
    w0, w1, w2 = _spin3(q1, L1, I1, R)
    c0 = P[0] - X1[0]
    c1 = P[1] - X1[1]
    c2 = P[2] - X1[2]
    u[0] -= V1[0] + (w1 * c2 - w2 * c1)
    u[1] -= V1[1] + (w2 * c0 - w0 * c2)
    u[2] -= V1[2] + (w0 * c1 - w1 * c0)


BOUNCE_WORK = 72
"""Length of the scratch of :func:`bounce_in` (nine 3-vectors, five 3×3 matrices)."""


@njit(cache=True)
def bounce_kernel(X1, V1, q1, L1, I1, m1, X2, V2, q2, L2, I2, m2, P, n, e, rough, e_t, dim):
    """Apply the impulse law of the module docstring (smooth, or ``rough`` with ``e_t``) in
    place to ``V1, L1, V2, L2``.

    Returns ``(dissipated kinetic energy, u_n before)``; nothing happens if ``u·n ≥ 0``.
    """
    return bounce_in(X1, V1, q1, L1, I1, m1, X2, V2, q2, L2, I2, m2, P, n, e, rough, e_t, dim,
                     np.empty(BOUNCE_WORK))


@njit(cache=True, _nrt=False)
def _spin_into(q, L, I, R, out):
    out[0], out[1], out[2] = _spin3(q, L, I, R)


@njit(cache=True, _nrt=False)
def bounce_in(X1, V1, q1, L1, I1, m1, X2, V2, q2, L2, I2, m2, P, n, e, rough, e_t, dim, work):
    """:func:`bounce_kernel` in caller-given scratch ``work`` (``≥`` :data:`BOUNCE_WORK`
    entries), allocating nothing: the same operations, so the same bits."""
    w1 = work[0:3]
    w2 = work[3:6]
    c1 = work[6:9]
    c2 = work[9:12]
    t1 = work[12:15]
    t2 = work[15:18]
    u = work[18:21]
    du = work[21:24]
    J = work[24:27]
    Ji = work[27:36].reshape((3, 3))
    K = work[36:45].reshape((3, 3))
    C = work[45:54].reshape((3, 3))
    cof = work[54:63].reshape((3, 3))
    R = work[63:72].reshape((3, 3))
    _spin_into(q1, L1, I1, R, w1)
    _spin_into(q2, L2, I2, R, w2)
    for a in range(3):
        c1[a] = P[a] - X1[a]
        c2[a] = P[a] - X2[a]
    contact_velocity_in(X1, V1, q1, L1, I1, X2, V2, q2, L2, I2, P, u, R)
    un = u[0] * n[0] + u[1] * n[1] + u[2] * n[2]
    if un >= 0.0:
        return 0.0, un
    for a in range(3):
        for b in range(3):
            K[a, b] = 0.0
    inv = 1.0 / m1 + 1.0 / m2
    for a in range(3):
        K[a, a] = inv
    _world_inertia_in(q1, I1, Ji, True, R)
    _add_cross_term(K, c1, Ji, C)
    _world_inertia_in(q2, I2, Ji, True, R)
    _add_cross_term(K, c2, Ji, C)
    for a in range(3):
        du[a] = -(1.0 + e) * un * n[a] - (1.0 - e_t) * (u[a] - un * n[a])
    for a in range(3):
        J[a] = 0.0
    if not rough:
        nKn = 0.0
        for a in range(3):
            for b in range(3):
                nKn += n[a] * K[a, b] * n[b]
        for a in range(3):
            J[a] = (-(1.0 + e) * un / nKn) * n[a]
    elif dim == 2:  # in-plane 2×2 system (K[2, :2] = 0 for a planar pair)
        det = K[0, 0] * K[1, 1] - K[0, 1] * K[1, 0]
        J[0] = (K[1, 1] * du[0] - K[0, 1] * du[1]) / det
        J[1] = (-K[1, 0] * du[0] + K[0, 0] * du[1]) / det
    else:  # Cramer's rule; K is symmetric positive definite
        for a in range(3):
            a1 = (a + 1) % 3
            a2 = (a + 2) % 3
            for b in range(3):
                b1 = (b + 1) % 3
                b2 = (b + 2) % 3
                cof[a, b] = K[a1, b1] * K[a2, b2] - K[a1, b2] * K[a2, b1]
        det = K[0, 0] * cof[0, 0] + K[0, 1] * cof[0, 1] + K[0, 2] * cof[0, 2]
        for a in range(3):
            J[a] = (cof[0, a] * du[0] + cof[1, a] * du[1] + cof[2, a] * du[2]) / det
    ke0 = _kinetic(m1, V1, L1, w1, m2, V2, L2, w2)
    _cross(c1, J, t1)
    _cross(c2, J, t2)
    for a in range(3):
        V1[a] -= J[a] / m1
        V2[a] += J[a] / m2
        L1[a] -= t1[a]
        L2[a] += t2[a]
    if dim == 2:
        L1[0] = 0.0
        L1[1] = 0.0
        L2[0] = 0.0
        L2[1] = 0.0
    _spin_into(q1, L1, I1, R, w1)
    _spin_into(q2, L2, I2, R, w2)
    return ke0 - _kinetic(m1, V1, L1, w1, m2, V2, L2, w2), un


def _tolerance(a, b, tol):
    return 1e-10 * float(min(a.radii.min(), b.radii.min())) if tol is None else float(tol)


def first_contact(a, b, t_max=math.inf, tol=None, max_iter=1_000_000):
    """The first contact of free bodies ``a`` and ``b`` (given at the same time) within
    ``t_max``, or ``None``.

    ``tol`` (default 1e-10 of the smallest member radius): a pair counts as touching when its
    gap is at most ``tol`` and closing. The bodies are not moved; advance both by
    ``contact.dt`` to reach the contact. Raises ``RuntimeError`` if the advancement stalls.
    """
    if a.dim != b.dim:
        raise _bad("b.dim", b.dim, f"the dimension of a ({a.dim})")
    t_max = float(t_max)
    if not t_max >= 0:
        raise _bad("t_max", t_max, "a time ≥ 0")
    tol = _tolerance(a, b, tol)
    if not (math.isfinite(tol) and tol >= 0):
        raise _bad("tol", tol, "a finite tolerance ≥ 0")
    status, dt, i, j, it = first_contact_kernel(
        a.position, a.velocity, a.quaternion, a.angular_momentum, a.inertia, a.offsets,
        a.radii, b.position, b.velocity, b.quaternion, b.angular_momentum, b.inertia, b.offsets,
        b.radii, t_max, tol, min(a.theta, b.theta), a.dim, int(max_iter))
    if status == STALLED:
        raise RuntimeError(f"first_contact: no decision after {it} steps at t = {dt}")
    if status == NONE:
        return None
    qa = a.quaternion.copy()
    qb = b.quaternion.copy()
    free_rotate(qa, a.angular_momentum, a.inertia, dt, a.theta, a.dim)
    free_rotate(qb, b.angular_momentum, b.inertia, dt, b.theta, b.dim)
    xa = a.position + a.velocity * dt + quat_rotate(qa, a.offsets[i])
    xb = b.position + b.velocity * dt + quat_rotate(qb, b.offsets[j])
    gap = float(np.linalg.norm(xb - xa)) - a.radii[i] - b.radii[j]
    return Contact(float(dt), int(i), int(j), gap, int(it))


def quat_rotate(q, v):
    """``R(q) v`` (NumPy)."""
    R = np.empty((3, 3))
    quat_to_matrix(q, R)
    return R @ v


def contact_geometry(a, b, contact):
    """``(P, n)`` for members ``contact.member_a`` of ``a`` and ``contact.member_b`` of ``b`` at
    the bodies' current state: ``n`` the unit vector between the centres, ``P`` the point on the
    centre line that divides it in the ratio of the radii (the touching point at contact)."""
    xa = a.position + quat_rotate(a.quaternion, a.offsets[contact.member_a])
    xb = b.position + quat_rotate(b.quaternion, b.offsets[contact.member_b])
    r = xb - xa
    d = np.linalg.norm(r)
    n = r / d
    ra = a.radii[contact.member_a]
    rb = b.radii[contact.member_b]
    P = xa + (ra / (ra + rb)) * r
    if a.dim == 2:
        n[2] = 0.0
        P[2] = 0.0
    return P, n


def bounce(a, b, contact, e, e_t=None):
    """Resolve a contact of ``a`` and ``b`` (already advanced to it) in place.

    ``e``: normal restitution in [0, 1]; ``e_t``: ``None`` (default) for smooth contact, or a
    tangential restitution in [−1, 1] for the rough law (module docstring). Returns
    ``(energy dissipated, u_n)``, where ``u_n < 0`` is the normal contact-point speed before;
    nothing happens if ``u_n ≥ 0``.
    """
    if not (0.0 <= e <= 1.0):
        raise _bad("e", e, "a number in [0, 1]")
    rough = e_t is not None
    if rough and not (-1.0 <= e_t <= 1.0):
        raise _bad("e_t", e_t, "a number in [-1, 1] (or None for smooth contact)")
    P, n = contact_geometry(a, b, contact)
    lost, un = bounce_kernel(a.position, a.velocity, a.quaternion, a.angular_momentum,
                             a.inertia, a.mass, b.position, b.velocity, b.quaternion,
                             b.angular_momentum, b.inertia, b.mass, P, n, float(e), rough,
                             float(e_t) if rough else 1.0, a.dim)
    return float(lost), float(un)
