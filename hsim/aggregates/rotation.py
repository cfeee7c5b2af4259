"""Quaternions, 3×3 symmetric eigenproblems and torque-free rigid rotation (compiled kernels).

Conventions used by every aggregate kernel:

- a unit quaternion ``q = (w, x, y, z)`` (Hamilton product) rotates the *body* frame into the
  *world* frame: ``x_world = R(q) b``;
- the body frame is the principal frame, with principal moments ``I = (I1, I2, I3)`` sorted
  ascending, so the body-frame inertia tensor is ``diag(I)``;
- the state of a free rotor is ``(q, L)`` with ``L`` the angular momentum about the centre of mass
  in the *world* frame. Torque-free, ``L`` is exactly constant, so it is stored and never
  integrated; the body-frame ``L_b = Rᵀ L`` and the spin ``ω = R I⁻¹ Rᵀ L`` follow from ``q``.

Free rotation (:func:`free_rotate`). The Hamiltonian ``H = Σ L_k²/(2 I_k)`` is split as in
Fassò (2003, "Comparison of splitting algorithms for the rigid body", J. Comput. Phys. 189, 527)
and Dullweber, Leimkuhler & McLachlan (1997, J. Chem. Phys. 107, 5840) into

    ``H = H_S + H_R``,  ``H_S = |L|²/(2 I_j) + (1/I_k − 1/I_j) L_k²/2``,
    ``H_R = (1/I_m − 1/I_j) L_m²/2``,

with ``(j, k, m)`` a permutation of the axes. ``H_S`` is a symmetric top and its flow is exact:
a rotation about the fixed world ``L`` by ``|L| h/I_j`` composed with a rotation about body axis
``k`` by ``(1/I_k − 1/I_j) L_k h``. ``H_R`` is a rotation about body axis ``m`` by
``(1/I_m − 1/I_j) L_m h``. Each sub-flow is an exact rotation, so ``|L_b| = |L|`` and the world
``L`` are preserved to round-off; the symmetric (Strang) step ``R(h/2) S(h) R(h/2)`` is composed
to order 8 with Kahan & Li's 15-stage scheme (:data:`STRANG_WEIGHTS`). The pair
``(j, m)`` is chosen to make the coefficient of ``H_R`` smallest, so a symmetric top
(``I_j = I_m``) has ``H_R ≡ 0`` and is solved exactly in one step of any length. Steps are
``h ≤ θ/ω_max`` with ``ω_max = sqrt(2E/I_1) ≥ |ω(t)|``; the error of ``E`` and of the trajectory
is measured in ``tests/test_aggregates.py`` and reported in the docstring of :data:`THETA_STEP`.
A step of length ``h`` turns about ``L`` by the same angles ``a w_i h`` in every step, and the
weights are a palindrome, so a call takes the 8 distinct half-angle sines once; a body turn
below ``2^-27`` (the ``H_R`` turns of a top whose equal moments differ by round-off, as a merged
dimer's do) uses ``(1, α/2)``, the correctly rounded values, without calling the library, and
a body turn that small leaves out its products with 1 (``1 − s²`` rounds to 1 for
``s² < 2^-54``), the same bits; a symmetric top (``c = 0``) skips the stage turns' sines.

In 2D (``dim == 2``) a body is planar, ``L = L_z ẑ`` and ``ẑ`` is a principal axis: the rotation
is the exact ``q ← (cos(φ/2), 0, 0, sin(φ/2)) ⊗ q`` with ``φ = L_z h/I_zz``.
"""
import math

import numpy as np
from numba import njit

THETA_STEP = 0.25
"""Largest rotation angle (rad) per composed order-8 step of :func:`free_rotate`.

At ``θ = 0.25`` the orientation error against a DOP853 reference after 20 rad is ~1e-14 for
random triaxial bodies (1e-13 at worst; ``θ = 0.4``: 5e-12; ``θ = 0.1``: the reference's own
5e-14). The energy and trajectory errors are measured in ``tests/test_aggregates.py``.
"""

# Kahan & Li (1997, Math. Comp. 66, 1089) "s15odr8": a symmetric composition of 15 Strang
# steps of order 8 (coefficients as in Hairer, Lubich & Wanner, Geometric Numerical
# Integration, 2nd ed., §V.3.2). Its error constant is far smaller than that of the recursive
# triple jump (Yoshida 1990): at equal cost the error is ~100 times smaller.
_KL8 = (0.74167036435061295345, -0.40910082580003159400, 0.19075471029623837995,
        -0.57386247111608226666, 0.29906418130365592384, 0.33462491824529818378,
        0.31529309239676659663, -0.79688793935291635402)
STRANG_WEIGHTS = np.array(_KL8[:-1] + _KL8[-1:] + _KL8[-2::-1])
"""Weights ``w_i`` (sum 1) of the 15 Strang stages ``R(w h/2) S(w h) R(w h/2)`` of one step."""


@njit(cache=True)
def qmul(a, b, out):
    """Hamilton product ``out = a ⊗ b`` (``out`` may not alias ``a`` or ``b``)."""
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]


@njit(cache=True)
def quat_to_matrix(q, R):
    """Rotation matrix ``R(q)`` of a unit quaternion (body → world), written into ``R`` (3×3)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True)
def matrix_to_quat(R, q):
    """Unit quaternion of a proper rotation matrix (Shepperd 1978: largest-pivot branch)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr >= R[0, 0] and tr >= R[1, 1] and tr >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + tr)
        q[0] = 0.25 * s
        q[1] = (R[2, 1] - R[1, 2]) / s
        q[2] = (R[0, 2] - R[2, 0]) / s
        q[3] = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q[0] = (R[2, 1] - R[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (R[0, 1] + R[1, 0]) / s
        q[3] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] >= R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q[0] = (R[0, 2] - R[2, 0]) / s
        q[1] = (R[0, 1] + R[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q[0] = (R[1, 0] - R[0, 1]) / s
        q[1] = (R[0, 2] + R[2, 0]) / s
        q[2] = (R[1, 2] + R[2, 1]) / s
        q[3] = 0.25 * s
    if q[0] < 0.0:
        for k in range(4):
            q[k] = -q[k]
    normalize(q)


@njit(cache=True)
def normalize(q):
    """``q ← q/|q|``."""
    s = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for k in range(4):
        q[k] *= s


@njit(cache=True, _nrt=False, inline="always")
def rotate_inv3(q, v0, v1, v2):
    """``R(q)ᵀ v`` (world → body) of the scalars ``v`` as three scalars (no array)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    # t = 2 (q_vec × v) with q conjugated: R^T v = v + w t' + q' × t', q' = −q_vec
    tx = 2.0 * (-y * v2 + z * v1)
    ty = 2.0 * (-z * v0 + x * v2)
    tz = 2.0 * (-x * v1 + y * v0)
    return (v0 + w * tx - y * tz + z * ty, v1 + w * ty - z * tx + x * tz,
            v2 + w * tz - x * ty + y * tx)


@njit(cache=True, _nrt=False)
def rotate_inv(q, v, out):
    """``out = R(q)ᵀ v`` (world → body)."""
    out[0], out[1], out[2] = rotate_inv3(q, v[0], v[1], v[2])


@njit(cache=True, _nrt=False, inline="always")
def izz(q, I):
    """World ``I_zz = Σ_k I_k R_zk²`` of a planar body (2D: ``ẑ`` is a principal axis)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    r0 = 2.0 * (x * z - w * y)
    r1 = 2.0 * (y * z + w * x)
    r2 = 1.0 - 2.0 * (x * x + y * y)
    return I[0] * r0 * r0 + I[1] * r1 * r1 + I[2] * r2 * r2


@njit(cache=True)
def sym_eigen3(A, evals, evecs):
    """Eigen-decomposition of a symmetric 3×3 ``A`` by cyclic Jacobi rotations (Golub & Van Loan
    §8.5): ``A = V diag(λ) Vᵀ`` with ``λ`` ascending and ``V`` a proper rotation (det +1), the
    columns of ``V`` being the eigenvectors. Converges to round-off; exact zeros off the
    diagonal are never rotated, so a planar body keeps ``ẑ`` as an exact principal axis.
    """
    _sym_eigen3_in(A.copy(), evals, evecs, np.empty((3, 3)))


@njit(cache=True, _nrt=False)
def _sym_eigen3_in(a, evals, evecs, V):
    """:func:`sym_eigen3` of ``a`` in place (``a`` is overwritten), ``V`` (3×3) scratch: the
    same operations, allocating nothing."""
    for r in range(3):
        for k in range(3):
            V[r, k] = 1.0 if r == k else 0.0
    for sweep in range(50):
        off = a[0, 1] * a[0, 1] + a[0, 2] * a[0, 2] + a[1, 2] * a[1, 2]
        scale = a[0, 0] * a[0, 0] + a[1, 1] * a[1, 1] + a[2, 2] * a[2, 2]
        if off <= 1e-36 * scale or off == 0.0:
            break
        for p in range(2):
            for r in range(p + 1, 3):
                apr = a[p, r]
                if apr == 0.0:
                    continue
                theta = (a[r, r] - a[p, p]) / (2.0 * apr)
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(3):  # A ← Jᵀ A J
                    akp = a[k, p]
                    akr = a[k, r]
                    a[k, p] = c * akp - s * akr
                    a[k, r] = s * akp + c * akr
                for k in range(3):
                    apk = a[p, k]
                    ark = a[r, k]
                    a[p, k] = c * apk - s * ark
                    a[r, k] = s * apk + c * ark
                a[p, r] = 0.0
                a[r, p] = 0.0
                for k in range(3):
                    vkp = V[k, p]
                    vkr = V[k, r]
                    V[k, p] = c * vkp - s * vkr
                    V[k, r] = s * vkp + c * vkr
    o0, o1, o2 = 0, 1, 2  # sort the three eigenvalues (a sorting network)
    if a[o1, o1] < a[o0, o0]:
        o0, o1 = o1, o0
    if a[o2, o2] < a[o1, o1]:
        o1, o2 = o2, o1
    if a[o1, o1] < a[o0, o0]:
        o0, o1 = o1, o0
    evals[0] = a[o0, o0]
    evals[1] = a[o1, o1]
    evals[2] = a[o2, o2]
    for k in range(3):
        evecs[k, 0] = V[k, o0]
        evecs[k, 1] = V[k, o1]
        evecs[k, 2] = V[k, o2]
    det = (evecs[0, 0] * (evecs[1, 1] * evecs[2, 2] - evecs[1, 2] * evecs[2, 1])
           - evecs[0, 1] * (evecs[1, 0] * evecs[2, 2] - evecs[1, 2] * evecs[2, 0])
           + evecs[0, 2] * (evecs[1, 0] * evecs[2, 1] - evecs[1, 1] * evecs[2, 0]))
    if det < 0.0:
        for k in range(3):
            evecs[k, 2] = -evecs[k, 2]


EQUAL_MOMENTS = 64 * 2.0 ** -52
"""Principal moments closer than this times the largest are one moment (:func:`equal_moments`)."""


@njit(cache=True, _nrt=False)
def equal_moments(I):
    """Make ascending principal moments ``I`` that differ by at most ``EQUAL_MOMENTS · I_3``
    equal (their mean), in place.

    Jacobi's eigenvalues carry an absolute error of a few ``ε ‖A‖`` (Golub & Van Loan §8.5), so
    a body with an axis of symmetry (a dimer of equal spheres, a straight chain) comes out with
    two moments a few ulp apart. The torque-free motion of such a body is a symmetric top's,
    which :func:`free_rotate` solves exactly in one step; left a few ulp apart, it takes the full
    composition at every ``θ/ω`` of rotation for a correction of the size of round-off.
    """
    tol = EQUAL_MOMENTS * I[2]
    if I[2] - I[0] <= tol:
        m = (I[0] + I[1] + I[2]) / 3.0
        I[0] = m
        I[1] = m
        I[2] = m
    elif I[1] - I[0] <= tol:
        m = 0.5 * (I[0] + I[1])
        I[0] = m
        I[1] = m
    elif I[2] - I[1] <= tol:
        m = 0.5 * (I[1] + I[2])
        I[1] = m
        I[2] = m


@njit(cache=True)
def principal_frame(A, dim, evals, evecs):
    """Principal moments and axes of a (world-frame) inertia tensor ``A``.

    3D: :func:`sym_eigen3`, moments ascending. 2D (planar body, ``A[0,2] = A[1,2] = 0``): the
    in-plane 2×2 block is diagonalised in closed form (``φ = ½ atan2(2A_xy, A_xx − A_yy)``) with
    its two moments ascending, and ``ẑ`` is kept exactly as body axis 3, so the orientation is an
    exact rotation about ``ẑ``. In 3D, moments the eigensolver cannot tell apart are made equal
    (:func:`equal_moments`).
    """
    principal_frame_in(A.copy(), dim, evals, evecs, np.empty((3, 3)))


@njit(cache=True, _nrt=False)
def principal_frame_in(A, dim, evals, evecs, V):
    """:func:`principal_frame` allocating nothing: ``A`` is overwritten (3D), ``V`` (3×3) is
    scratch. The same operations, so the same bits."""
    if dim == 3:
        _sym_eigen3_in(A, evals, evecs, V)
        equal_moments(evals)
        return
    _planar_frame(A, evals, evecs)


@njit(cache=True, _nrt=False, inline="always")
def _planar_frame(A, evals, evecs):
    """The 2D branch of :func:`principal_frame`."""
    phi = 0.5 * math.atan2(2.0 * A[0, 1], A[0, 0] - A[1, 1])
    c = math.cos(phi)
    s = math.sin(phi)
    lam1 = c * c * A[0, 0] + 2.0 * s * c * A[0, 1] + s * s * A[1, 1]
    lam2 = s * s * A[0, 0] - 2.0 * s * c * A[0, 1] + c * c * A[1, 1]
    if lam1 > lam2:  # rotate the frame by 90°: (c, s) → (−s, c)
        lam1, lam2 = lam2, lam1
        c, s = -s, c
    evals[0] = lam1
    evals[1] = lam2
    evals[2] = A[2, 2]
    for r in range(3):
        for k in range(3):
            evecs[r, k] = 0.0
    evecs[0, 0] = c
    evecs[1, 0] = s
    evecs[0, 1] = -s
    evecs[1, 1] = c
    evecs[2, 2] = 1.0


@njit(cache=True)
def split_axes(I):
    """The splitting ``(j, k, m)`` of :func:`free_rotate`: ``(j, m)`` the adjacent pair of sorted
    moments with the closest inverses, ``k`` the remaining axis."""
    if abs(1.0 / I[0] - 1.0 / I[1]) <= abs(1.0 / I[1] - 1.0 / I[2]):
        return 1, 2, 0
    return 1, 0, 2


@njit(cache=True, _nrt=False)
def rotational_energy(q, L, I):
    """``E = ½ Σ L_b,k²/I_k`` with ``L_b = R(q)ᵀ L``."""
    l0, l1, l2 = rotate_inv3(q, L[0], L[1], L[2])
    return 0.5 * (l0 * l0 / I[0] + l1 * l1 / I[1] + l2 * l2 / I[2])


@njit(cache=True, _nrt=False)
def spin_bound(q, L, I):
    """``ω_max = sqrt(2E/I_1)``, an upper bound of ``|ω(t)|`` along the whole free motion
    (``|ω|² = Σ L_k²/I_k² ≤ (1/I_1) Σ L_k²/I_k = 2E/I_1``), inflated by 1e-12 relative for
    round-off."""
    return math.sqrt(2.0 * rotational_energy(q, L, I) / I[0]) * (1.0 + 1e-12)


@njit(cache=True, _nrt=False, inline="always")
def _half_cs(angle):
    """``(cos(α/2), sin(α/2))``. Below ``|α/2| = 2^-27`` these are ``(1, α/2)`` exactly (the
    correctly rounded values, as libm returns them): a near-symmetric top's ``H_R`` turns are
    that small, and skip the calls."""
    h = 0.5 * angle
    if abs(h) < 7.450580596923828e-09:
        return 1.0, h
    return math.cos(h), math.sin(h)


@njit(cache=True, _nrt=False, inline="always")
def _body_turn(q0, q1, q2, q3, l0, l1, l2, axis, angle):
    """``q ← q ⊗ (cos(α/2), sin(α/2) e_axis)`` and ``L_b ← Rot(e_axis, −α) L_b`` (scalars).

    Below ``|α/2| = 2^-27`` (:func:`_half_cs`: ``c = 1``, ``s = α/2``) the products with ``c``
    and ``cos α = c² − s²`` are left out: ``s² < 2^-54`` makes ``1 − s²`` round to 1 and
    ``2 s c = 2 s`` exactly, so ``x c = x`` and ``x cos α = x`` bit for bit and the short form
    gives the same bits (the turns of a near-symmetric top's ``H_R``, and of its ``H_S`` body
    turn when ``L`` is nearly normal to the body axis, as a dimer's orbital ``L`` is)."""
    h = 0.5 * angle
    if abs(h) < 7.450580596923828e-09:
        s = h
        sa = 2.0 * s
        if axis == 0:
            return (q0 - q1 * s, q1 + q0 * s, q2 + q3 * s, q3 - q2 * s,
                    l0, l1 + sa * l2, -sa * l1 + l2)
        if axis == 1:
            return (q0 - q2 * s, q1 - q3 * s, q2 + q0 * s, q3 + q1 * s,
                    -sa * l2 + l0, l1, l2 + sa * l0)
        return (q0 - q3 * s, q1 + q2 * s, q2 - q1 * s, q3 + q0 * s,
                l0 + sa * l1, -sa * l0 + l1, l2)
    c = math.cos(h)
    s = math.sin(h)
    ca = c * c - s * s  # cos α
    sa = 2.0 * s * c  # sin α
    if axis == 0:
        return (q0 * c - q1 * s, q1 * c + q0 * s, q2 * c + q3 * s, q3 * c - q2 * s,
                l0, ca * l1 + sa * l2, -sa * l1 + ca * l2)
    if axis == 1:
        return (q0 * c - q2 * s, q1 * c - q3 * s, q2 * c + q0 * s, q3 * c + q1 * s,
                -sa * l2 + ca * l0, l1, ca * l2 + sa * l0)
    return (q0 * c - q3 * s, q1 * c + q2 * s, q2 * c - q1 * s, q3 * c + q0 * s,
            ca * l0 + sa * l1, -sa * l0 + ca * l1, l2)


@njit(cache=True)
def _world_turn(q0, q1, q2, q3, u0, u1, u2, angle):
    """``q ← (cos(β/2), sin(β/2) û) ⊗ q`` (rotation by ``β`` about the fixed world axis ``û``)."""
    c, s = _half_cs(angle)
    return _world_turn_cs(q0, q1, q2, q3, u0, u1, u2, c, s)


@njit(cache=True, _nrt=False, inline="always")
def _world_turn_cs(q0, q1, q2, q3, u0, u1, u2, c, s):
    """:func:`_world_turn` given ``(cos(β/2), sin(β/2))``."""
    a1 = s * u0
    a2 = s * u1
    a3 = s * u2
    return (c * q0 - a1 * q1 - a2 * q2 - a3 * q3,
            c * q1 + a1 * q0 + a2 * q3 - a3 * q2,
            c * q2 - a1 * q3 + a2 * q0 + a3 * q1,
            c * q3 + a1 * q2 - a2 * q1 + a3 * q0)


@njit(cache=True, _nrt=False, inline="always")
def _steps(q0, q1, q2, q3, l0, l1, l2, u0, u1, u2, a, b, c, h, nsteps, cs, k, m):
    """The ``nsteps`` steps of :func:`free_rotate` (3D) from ``q`` and ``L_b``, with the body
    axes ``k`` and ``m`` of the splitting and the stage turns about ``L`` ``cs``; returns ``q``."""
    nw = STRANG_WEIGHTS.shape[0]
    for step in range(nsteps):
        if c == 0.0:
            q0, q1, q2, q3 = _world_turn(q0, q1, q2, q3, u0, u1, u2, a * h)
            lk = l0 if k == 0 else (l1 if k == 1 else l2)
            q0, q1, q2, q3, l0, l1, l2 = _body_turn(q0, q1, q2, q3, l0, l1, l2, k, b * lk * h)
            continue
        pend = 0.5 * STRANG_WEIGHTS[0] * h  # pending H_R time, merged across stages
        for s in range(nw):
            w = STRANG_WEIGHTS[s] * h
            lm = l0 if m == 0 else (l1 if m == 1 else l2)
            q0, q1, q2, q3, l0, l1, l2 = _body_turn(q0, q1, q2, q3, l0, l1, l2, m, c * lm * pend)
            cw, sw = cs[s if s < 8 else nw - 1 - s]
            q0, q1, q2, q3 = _world_turn_cs(q0, q1, q2, q3, u0, u1, u2, cw, sw)
            lk = l0 if k == 0 else (l1 if k == 1 else l2)
            q0, q1, q2, q3, l0, l1, l2 = _body_turn(q0, q1, q2, q3, l0, l1, l2, k, b * lk * w)
            pend = 0.5 * w + (0.5 * STRANG_WEIGHTS[s + 1] * h if s + 1 < nw else 0.0)
        lm = l0 if m == 0 else (l1 if m == 1 else l2)
        q0, q1, q2, q3, l0, l1, l2 = _body_turn(q0, q1, q2, q3, l0, l1, l2, m, c * lm * pend)
    return q0, q1, q2, q3


@njit(cache=True, _nrt=False)
def free_rotate(q, L, I, dt, theta, dim):
    """Advance the orientation ``q`` (in place) of a torque-free body by ``dt`` (any sign).

    ``L``: world angular momentum about the centre of mass (constant); ``I``: principal moments,
    ascending; ``theta``: largest rotation angle per step (:data:`THETA_STEP`). See the module
    docstring for the scheme. Returns the number of steps taken. Allocates nothing.
    """
    L2 = L[0] * L[0] + L[1] * L[1] + L[2] * L[2]
    if L2 == 0.0 or dt == 0.0:
        return 0
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    if dim == 2:
        q0, q1, q2, q3 = _world_turn(q0, q1, q2, q3, 0.0, 0.0, 1.0, L[2] / izz(q, I) * dt)
        nsteps = 1
    else:
        Lmag = math.sqrt(L2)
        u0 = L[0] / Lmag
        u1 = L[1] / Lmag
        u2 = L[2] / Lmag
        j, k, m = split_axes(I)
        a = Lmag / I[j]
        b = 1.0 / I[k] - 1.0 / I[j]
        c = 1.0 / I[m] - 1.0 / I[j]
        l0, l1, l2 = rotate_inv3(q, L[0], L[1], L[2])
        if c == 0.0:
            nsteps = 1
        else:
            wmax = math.sqrt((l0 * l0 / I[0] + l1 * l1 / I[1] + l2 * l2 / I[2]) / I[0])
            nsteps = max(1, int(math.ceil(wmax * abs(dt) / theta)))
        h = dt / nsteps
        # the world turns of the stages, the same in every step; the weights are a palindrome
        # (a symmetric top, c = 0, takes one exact step without them)
        W = STRANG_WEIGHTS
        if c == 0.0:
            cs = ((1.0, 0.0), (1.0, 0.0), (1.0, 0.0), (1.0, 0.0), (1.0, 0.0), (1.0, 0.0),
                  (1.0, 0.0), (1.0, 0.0))
        else:
            cs = (_half_cs(a * (W[0] * h)), _half_cs(a * (W[1] * h)), _half_cs(a * (W[2] * h)),
                  _half_cs(a * (W[3] * h)), _half_cs(a * (W[4] * h)), _half_cs(a * (W[5] * h)),
                  _half_cs(a * (W[6] * h)), _half_cs(a * (W[7] * h)))
        # split_axes gives j = 1 and (k, m) = (0, 2) or (2, 0): one copy of the steps each,
        # with the axes constant
        if k == 0:
            q0, q1, q2, q3 = _steps(q0, q1, q2, q3, l0, l1, l2, u0, u1, u2, a, b, c, h, nsteps,
                                    cs, 0, 2)
        else:
            q0, q1, q2, q3 = _steps(q0, q1, q2, q3, l0, l1, l2, u0, u1, u2, a, b, c, h, nsteps,
                                    cs, 2, 0)
    nrm = 1.0 / math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    q[0] = q0 * nrm
    q[1] = q1 * nrm
    q[2] = q2 * nrm
    q[3] = q3 * nrm
    return nsteps
