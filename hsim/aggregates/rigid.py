"""Rigid aggregates of member spheres: state, free motion, and sticking (merging).

A :class:`RigidBody` is what two spheres (or aggregates) become when they stick (Richardson 1995,
Icarus 115, 320; docs/theory.md §6): a centre of mass ``X`` moving with ``V``, an orientation
quaternion ``q`` (body → world, body frame = principal frame, :mod:`.rotation`), the angular
momentum ``L`` about ``X`` in the world frame, the principal moments ``I1 ≤ I2 ≤ I3`` and the
member spheres' body-frame offsets ``b_i``, radii and masses. A member is at ``X + R(q) b_i`` and
moves with ``V + ω × R(q) b_i``, ``ω = R I⁻¹ Rᵀ L``.

The inertia tensor about ``X`` is that of solid member spheres, ``I_i = κ m_i r_i²`` with
``κ = inertia_factor`` (2/5 by default; 1/2, the disk, in 2D), plus the parallel-axis terms:

    ``I = Σ_i [κ m_i r_i² 𝟙 + m_i (|d_i|² 𝟙 − d_i d_iᵀ)]``,  ``d_i = x_i − X``.

Between events a body moves torque-free: ``X += V t`` and ``q`` by Euler's equations
(:func:`.rotation.free_rotate`). Sticking (:func:`merge`) conserves mass, linear momentum and
total angular momentum exactly:

    ``M = m_A + m_B``,  ``X = (m_A X_A + m_B X_B)/M``,  ``V = (m_A V_A + m_B V_B)/M``,
    ``L = L_A + L_B + m_A (X_A − X) × (V_A − V) + m_B (X_B − X) × (V_B − V)``,
    ``I = R_A I_A R_Aᵀ + R_B I_B R_Bᵀ + Σ_{A,B} m (|d|² 𝟙 − d dᵀ)``,  ``ω = I⁻¹ L``;

the kinetic energy lost is returned. In 2D a body is planar: coordinates are stored with
``z = 0``, ``L = L_z ẑ`` and ``ẑ`` is the third principal axis.

Kernel protocol (for an event engine): a body is the plain arrays ``X (3), V (3), q (4), L (3),
I (3), m`` and its members ``offsets (n, 3), radii (n)``; :func:`merge_kernel` works on those
alone, so a compiled loop can merge without Python; :func:`merge_in` is the same merge in a
block of scratch the caller gives (:data:`MERGE_WORK` entries), allocating nothing, with the
same operations and so the same bits.
"""
import math

import numpy as np
from numba import njit

from hsim.errors import short_repr

from . import rotation
from .rotation import (THETA_STEP, free_rotate, matrix_to_quat, principal_frame,
                       principal_frame_in, quat_to_matrix)

__all__ = ["RigidBody", "merge", "inertia_tensor", "merge_kernel", "merge_in"]


def _bad(field, value, expected):
    return ValueError(f"{field}: got {short_repr(value)}; expected {expected}")


def _vector(field, value, dim, shape=None):
    a = np.asarray(value, dtype=np.float64)
    want = (dim,) if shape is None else shape
    if a.shape != want:
        raise _bad(field, value, f"an array of shape {want}")
    if not np.all(np.isfinite(a)):
        raise _bad(field, value, "finite numbers")
    return a


def _pad3(a):
    """``(..., d)`` → ``(..., 3)`` with zeros."""
    a = np.asarray(a, dtype=np.float64)
    out = np.zeros(a.shape[:-1] + (3,))
    out[..., :a.shape[-1]] = a
    return out


@njit(cache=True)
def inertia_tensor(pos, radii, masses, kappa, com, out):
    """``out = Σ_i [κ m_i r_i² 𝟙 + m_i (|d_i|² 𝟙 − d_i d_iᵀ)]``, ``d_i = x_i − com``."""
    for a in range(3):
        for b in range(3):
            out[a, b] = 0.0
    for i in range(pos.shape[0]):
        d0 = pos[i, 0] - com[0]
        d1 = pos[i, 1] - com[1]
        d2 = pos[i, 2] - com[2]
        m = masses[i]
        self_ = kappa * m * radii[i] * radii[i]
        dd = d0 * d0 + d1 * d1 + d2 * d2
        out[0, 0] += self_ + m * (dd - d0 * d0)
        out[1, 1] += self_ + m * (dd - d1 * d1)
        out[2, 2] += self_ + m * (dd - d2 * d2)
        out[0, 1] -= m * d0 * d1
        out[0, 2] -= m * d0 * d2
        out[1, 2] -= m * d1 * d2
    out[1, 0] = out[0, 1]
    out[2, 0] = out[0, 2]
    out[2, 1] = out[1, 2]


@njit(cache=True)
def world_inertia(q, I, out, inverse):
    """``R diag(I) Rᵀ`` (or ``R diag(1/I) Rᵀ`` if ``inverse``) into ``out`` (3×3)."""
    _world_inertia_in(q, I, out, inverse, np.empty((3, 3)))


@njit(cache=True, _nrt=False)
def _world_inertia_in(q, I, out, inverse, R):
    """:func:`world_inertia` with ``R`` (3×3) as scratch."""
    quat_to_matrix(q, R)
    for a in range(3):
        for b in range(3):
            s = 0.0
            for k in range(3):
                s += R[a, k] * R[b, k] * (1.0 / I[k] if inverse else I[k])
            out[a, b] = s


@njit(cache=True)
def spin_of(q, L, I, out):
    """World spin ``ω = R I⁻¹ Rᵀ L`` into ``out`` (3)."""
    out[0], out[1], out[2] = _spin3(q, L, I, np.empty((3, 3)))


@njit(cache=True, _nrt=False)
def _spin3(q, L, I, R):
    """:func:`spin_of` as three scalars, ``R`` (3×3) scratch: the same operations."""
    l0, l1, l2 = rotation.rotate_inv3(q, L[0], L[1], L[2])
    l0 /= I[0]
    l1 /= I[1]
    l2 /= I[2]
    quat_to_matrix(q, R)
    return (R[0, 0] * l0 + R[0, 1] * l1 + R[0, 2] * l2,
            R[1, 0] * l0 + R[1, 1] * l1 + R[1, 2] * l2,
            R[2, 0] * l0 + R[2, 1] * l1 + R[2, 2] * l2)


@njit(cache=True, _nrt=False)
def _parallel_axis(Iw, d0, d1, d2, m):
    """``Iw += m (|d|² 𝟙 − d dᵀ)``."""
    dd = d0 * d0 + d1 * d1 + d2 * d2
    for a in range(3):
        da = d0 if a == 0 else (d1 if a == 1 else d2)
        for b in range(3):
            db = d0 if b == 0 else (d1 if b == 1 else d2)
            Iw[a, b] += m * ((dd if a == b else 0.0) - da * db)


@njit(cache=True, _nrt=False)
def _to_new_frame(src, R, D0, D1, D2, P, dim, off, base):
    """``off[base + i] = Pᵀ (D + R src_i)``: old body-frame offsets into the new body frame."""
    for i in range(src.shape[0]):
        s0 = src[i, 0]
        s1 = src[i, 1]
        s2 = src[i, 2]
        w0 = D0 + R[0, 0] * s0 + R[0, 1] * s1 + R[0, 2] * s2
        w1 = D1 + R[1, 0] * s0 + R[1, 1] * s1 + R[1, 2] * s2
        w2 = D2 + R[2, 0] * s0 + R[2, 1] * s1 + R[2, 2] * s2
        if dim == 2:
            w2 = 0.0
        for a in range(3):
            off[base + i, a] = P[0, a] * w0 + P[1, a] * w1 + P[2, a] * w2


MERGE_WORK = 54
"""Length of the scratch of :func:`merge_in` (six 3×3 matrices)."""


@njit(cache=True)
def merge_kernel(XA, VA, qA, LA, IA, mA, offA, XB, VB, qB, LB, IB, mB, offB, dim,
                 X, V, q, L, I, off):
    """Stick bodies A and B into one (module docstring): writes ``X, V, q, L, I`` and the new
    body-frame offsets ``off`` (rows of A, then of B). Returns the kinetic energy lost."""
    return merge_in(XA, VA, qA, LA, IA, mA, offA, XB, VB, qB, LB, IB, mB, offB, dim,
                    X, V, q, L, I, off, np.empty((6, 3, 3)))


@njit(cache=True, _nrt=False)
def merge_in(XA, VA, qA, LA, IA, mA, offA, XB, VB, qB, LB, IB, mB, offB, dim,
             X, V, q, L, I, off, work):
    """:func:`merge_kernel` in caller-given scratch ``work`` (6 × 3 × 3, or any array with six
    3×3 leading blocks), allocating nothing (an event loop merges without the allocator): the
    same operations, so the same bits."""
    M = mA + mB
    wA = mA / M
    wB = mB / M
    for k in range(3):
        X[k] = wA * XA[k] + wB * XB[k]
        V[k] = wA * VA[k] + wB * VB[k]
    dA0 = XA[0] - X[0]
    dA1 = XA[1] - X[1]
    dA2 = XA[2] - X[2]
    dB0 = XB[0] - X[0]
    dB1 = XB[1] - X[1]
    dB2 = XB[2] - X[2]
    uA0 = VA[0] - V[0]
    uA1 = VA[1] - V[1]
    uA2 = VA[2] - V[2]
    uB0 = VB[0] - V[0]
    uB1 = VB[1] - V[1]
    uB2 = VB[2] - V[2]
    L[0] = LA[0] + LB[0] + mA * (dA1 * uA2 - dA2 * uA1) + mB * (dB1 * uB2 - dB2 * uB1)
    L[1] = LA[1] + LB[1] + mA * (dA2 * uA0 - dA0 * uA2) + mB * (dB2 * uB0 - dB0 * uB2)
    L[2] = LA[2] + LB[2] + mA * (dA0 * uA1 - dA1 * uA0) + mB * (dB0 * uB1 - dB1 * uB0)
    Iw = work[0]
    T = work[1]
    P = work[2]
    RA = work[3]
    RB = work[4]
    S = work[5]
    _world_inertia_in(qA, IA, Iw, False, S)
    _world_inertia_in(qB, IB, T, False, S)
    for a in range(3):
        for b in range(3):
            Iw[a, b] += T[a, b]
    _parallel_axis(Iw, dA0, dA1, dA2, mA)
    _parallel_axis(Iw, dB0, dB1, dB2, mB)
    for a in range(3):  # exact symmetry
        for b in range(a + 1, 3):
            s = 0.5 * (Iw[a, b] + Iw[b, a])
            Iw[a, b] = s
            Iw[b, a] = s
    principal_frame_in(Iw, dim, I, P, S)
    matrix_to_quat(P, q)
    quat_to_matrix(q, P)  # use the rotation q actually represents
    quat_to_matrix(qA, RA)
    quat_to_matrix(qB, RB)
    _to_new_frame(offA, RA, dA0, dA1, dA2, P, dim, off, 0)
    _to_new_frame(offB, RB, dB0, dB1, dB2, P, dim, off, offA.shape[0])
    a0, a1, a2 = _spin3(qA, LA, IA, S)
    b0, b1, b2 = _spin3(qB, LB, IB, S)
    n0, n1, n2 = _spin3(q, L, I, S)
    ke0 = 0.0
    ke1 = 0.0
    for k in range(3):
        wa = a0 if k == 0 else (a1 if k == 1 else a2)
        wb = b0 if k == 0 else (b1 if k == 1 else b2)
        wn = n0 if k == 0 else (n1 if k == 1 else n2)
        ke0 += 0.5 * (mA * VA[k] * VA[k] + mB * VB[k] * VB[k] + LA[k] * wa + LB[k] * wb)
        ke1 += 0.5 * (M * V[k] * V[k] + L[k] * wn)
    return ke0 - ke1


class RigidBody:
    """A rigid aggregate of member spheres (module docstring for the physics).

    Attributes (3-vectors even in 2D, where ``z = 0``; use the ``*_d`` accessors for length
    ``dim``): ``position`` (centre of mass), ``velocity``, ``quaternion`` (body → world),
    ``angular_momentum`` (world, about the centre of mass), ``inertia`` (principal moments,
    ascending; in 2D ``inertia[2] = I_zz``), ``mass``, ``offsets`` (``(n, 3)`` body-frame member
    centres), ``radii``, ``masses``, ``inertia_factor``, ``dim``, ``theta`` (rotation step,
    :data:`.rotation.THETA_STEP`).

    Example::

        b = RigidBody.from_spheres([[0, 0, 0], [2, 0, 0], [2, 2, 0]], radii=1.0,
                                   velocity=[1, 0, 0], spin=[0, 0.3, 1.0])
        b.advance(10.0)          # torque-free: Euler's equations
        x = b.member_positions()
    """

    def __init__(self, position, velocity, quaternion, angular_momentum, inertia, offsets,
                 radii, masses, inertia_factor, dim=3, theta=THETA_STEP):
        self.dim = dim
        self.position = np.array(position, dtype=np.float64)
        self.velocity = np.array(velocity, dtype=np.float64)
        self.quaternion = np.array(quaternion, dtype=np.float64)
        self.angular_momentum = np.array(angular_momentum, dtype=np.float64)
        self.inertia = np.array(inertia, dtype=np.float64)
        self.offsets = np.ascontiguousarray(offsets, dtype=np.float64)
        self.radii = np.ascontiguousarray(radii, dtype=np.float64)
        self.masses = np.ascontiguousarray(masses, dtype=np.float64)
        self.mass = float(self.masses.sum())
        self.inertia_factor = float(inertia_factor)
        self.theta = float(theta)

    # --- construction -----------------------------------------------------------------------
    @classmethod
    def from_spheres(cls, positions, radii=1.0, masses=None, velocity=None, spin=None,
                     angular_momentum=None, inertia_factor=None, theta=THETA_STEP):
        """A rigid body made of spheres at ``positions`` (``(n, d)``, ``d`` = 2 or 3).

        ``radii``, ``masses``: one number or one per sphere (masses default to ``r³``, i.e. equal
        density); ``velocity``: centre-of-mass velocity (length ``d``, default 0); give either
        ``spin`` (world ``ω``: a 3-vector in 3D, ``ω_z`` in 2D) or ``angular_momentum`` (same
        shapes; ``L = I ω``). ``inertia_factor`` ``κ`` defaults to 2/5 in 3D and 1/2 in 2D.
        The spheres need not touch: any rigid arrangement is accepted.
        """
        pos = np.asarray(positions, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] not in (2, 3) or pos.shape[0] < 1:
            raise _bad("positions", positions, "an array of shape (n, 2) or (n, 3) with n ≥ 1")
        if not np.all(np.isfinite(pos)):
            raise _bad("positions", positions, "finite numbers")
        n, dim = pos.shape
        rad = np.broadcast_to(np.asarray(radii, dtype=np.float64), (n,)).copy()
        for i, r in enumerate(rad):
            if not (np.isfinite(r) and r > 0):
                raise _bad(f"radii[{i}]", float(r), "a positive finite number")
        ms = rad ** 3 if masses is None else np.broadcast_to(
            np.asarray(masses, dtype=np.float64), (n,)).copy()
        for i, m in enumerate(ms):
            if not (np.isfinite(m) and m > 0):
                raise _bad(f"masses[{i}]", float(m), "a positive finite number")
        kappa = (0.4 if dim == 3 else 0.5) if inertia_factor is None else float(inertia_factor)
        if not (np.isfinite(kappa) and kappa > 0):
            raise _bad("inertia_factor", inertia_factor, "a positive finite number")
        if not (np.isfinite(theta) and 0 < theta <= 1.0):
            raise _bad("theta", theta, "a rotation step in (0, 1] rad")
        p3 = _pad3(pos)
        M = ms.sum()
        com = (ms[:, None] * p3).sum(axis=0) / M
        Iw = np.empty((3, 3))
        inertia_tensor(p3, rad, ms, kappa, com, Iw)
        I = np.empty(3)
        P = np.empty((3, 3))
        principal_frame(Iw, dim, I, P)
        q = np.empty(4)
        matrix_to_quat(P, q)
        quat_to_matrix(q, P)
        off = (p3 - com) @ P
        if dim == 2:
            off[:, 2] = 0.0
        vel = np.zeros(3)
        if velocity is not None:
            vel[:dim] = _vector("velocity", velocity, dim)
        L = np.zeros(3)
        if spin is not None and angular_momentum is not None:
            raise _bad("spin", spin, "spin or angular_momentum, not both")
        for name, val in (("spin", spin), ("angular_momentum", angular_momentum)):
            if val is None:
                continue
            if dim == 3:
                w = _vector(name, val, 3)
            else:
                w = np.array([0.0, 0.0, float(_vector(name, np.reshape(val, -1), 1)[0])])
            L = Iw @ w if name == "spin" else w
            if dim == 2:
                L[:2] = 0.0
        return cls(com, vel, q, L, I, off, rad, ms, kappa, dim, theta)

    def copy(self):
        """An independent copy."""
        return RigidBody(self.position, self.velocity, self.quaternion, self.angular_momentum,
                         self.inertia, self.offsets, self.radii, self.masses,
                         self.inertia_factor, self.dim, self.theta)

    # --- derived quantities -----------------------------------------------------------------
    @property
    def n_members(self):
        """Number of member spheres."""
        return self.offsets.shape[0]

    def rotation_matrix(self):
        """``R(q)``, body → world."""
        R = np.empty((3, 3))
        quat_to_matrix(self.quaternion, R)
        return R

    def spin(self):
        """World angular velocity ``ω = R I⁻¹ Rᵀ L`` (3-vector)."""
        w = np.empty(3)
        spin_of(self.quaternion, self.angular_momentum, self.inertia, w)
        return w

    def inertia_world(self):
        """World-frame inertia tensor ``R diag(I) Rᵀ`` about the centre of mass."""
        out = np.empty((3, 3))
        world_inertia(self.quaternion, self.inertia, out, False)
        return out

    def member_positions(self):
        """World member centres ``X + R b_i`` (``(n, dim)``)."""
        x = self.position + self.offsets @ self.rotation_matrix().T
        return x[:, :self.dim].copy()

    def member_velocities(self):
        """World member centre velocities ``V + ω × R b_i`` (``(n, dim)``)."""
        r = self.offsets @ self.rotation_matrix().T
        v = self.velocity + np.cross(self.spin(), r)
        return v[:, :self.dim].copy()

    def momentum(self):
        """``M V`` (length ``dim``)."""
        return self.mass * self.velocity[:self.dim]

    def total_angular_momentum(self, origin=None):
        """Orbital plus spin angular momentum about ``origin`` (3-vector; default the origin)."""
        o = np.zeros(3) if origin is None else _pad3(np.asarray(origin, dtype=np.float64))
        return np.cross(self.position - o, self.mass * self.velocity) + self.angular_momentum

    def rotational_energy(self):
        """``½ L·ω`` = ``½ Σ L_b,k²/I_k``."""
        return float(rotation.rotational_energy(self.quaternion, self.angular_momentum,
                                                self.inertia))

    def kinetic_energy(self):
        """Translational plus rotational kinetic energy."""
        return 0.5 * self.mass * float(self.velocity @ self.velocity) + self.rotational_energy()

    def bounding_radius(self):
        """``max_i (|b_i| + r_i)``: every member lies inside this sphere about ``X``."""
        return float(np.max(np.linalg.norm(self.offsets, axis=1) + self.radii))

    # --- motion -----------------------------------------------------------------------------
    def advance(self, dt):
        """Free flight for ``dt`` (any sign): ``X += V dt``, ``q`` by Euler's equations.

        Returns the number of rotation steps taken (0 if the body does not spin).
        """
        dt = float(dt)
        if not math.isfinite(dt):
            raise _bad("dt", dt, "a finite time")
        self.position = self.position + self.velocity * dt
        return int(free_rotate(self.quaternion, self.angular_momentum, self.inertia, dt,
                               self.theta, self.dim))


def merge(a, b, contact=None):
    """Stick ``a`` and ``b`` (at the same time, touching) into one new :class:`RigidBody`.

    Conserves mass, linear momentum and total angular momentum (module docstring) and returns
    ``(body, energy_lost)``. Members keep their order: those of ``a``, then those of ``b``.
    ``contact`` (a :class:`~hsim.aggregates.contact.Contact`, optional) is checked: its members
    must touch to within ``1e-6`` of their radii, so that a merge is never applied to bodies that
    are apart.
    """
    if a.dim != b.dim:
        raise _bad("b.dim", b.dim, f"the dimension of a ({a.dim})")
    if a.inertia_factor != b.inertia_factor:
        raise _bad("b.inertia_factor", b.inertia_factor,
                   f"the inertia factor of a ({a.inertia_factor})")
    if contact is not None:
        xa = a.member_positions()[contact.member_a]
        xb = b.member_positions()[contact.member_b]
        s = a.radii[contact.member_a] + b.radii[contact.member_b]
        gap = float(np.linalg.norm(xb - xa)) - s
        if abs(gap) > 1e-6 * s:
            raise _bad("contact", contact, f"touching members (their gap is {gap:.3g})")
    n = a.n_members + b.n_members
    X, V, q, L, I = (np.empty(3), np.empty(3), np.empty(4), np.empty(3), np.empty(3))
    off = np.empty((n, 3))
    lost = merge_kernel(a.position, a.velocity, a.quaternion, a.angular_momentum, a.inertia,
                        a.mass, a.offsets, b.position, b.velocity, b.quaternion,
                        b.angular_momentum, b.inertia, b.mass, b.offsets, a.dim,
                        X, V, q, L, I, off)
    body = RigidBody(X, V, q, L, I, off, np.concatenate([a.radii, b.radii]),
                     np.concatenate([a.masses, b.masses]), a.inertia_factor, a.dim,
                     min(a.theta, b.theta))
    return body, float(lost)
