"""Merging spheres: what the driver does when the engine stops on a merging contact.

The ``merge`` collision model (:class:`hsim.scene.Merge`; pkdgrav's perfect merging, Richardson
et al. 2000, Icarus 143, 45) stops the event loop with status ``MERGED`` at a contact that merges
(:func:`hsim.resolvers.merges`). The driver synchronises everyone to that time, replaces the
group of spheres by one sphere (:func:`merge_group`), compacts the arrays
(:func:`compact`) and builds the engine afresh. All of it is O(N) numpy per merge.

For a group ``G`` of spheres (the pair, plus any sphere the merged one would overlap, repeated
until nothing overlaps, so that no pair ever overlaps):

- mass ``M = Σ m_k``, centre of mass ``X = Σ m_k x_k / M`` (minimum image in periodic boxes),
  velocity ``V = Σ m_k v_k / M``: linear momentum is conserved exactly;
- radius ``R = (Σ R_k^d)^(1/d)`` (volume kept, area in 2D, length in 1D);
- spin ``ω = L / (q M R²)`` with ``L = Σ [I_k ω_k + m_k (x_k − X) × (v_k − V)]``: the total angular
  momentum (orbital + spin) about any origin is conserved exactly (in 2D ``L`` and ``ω`` lie
  along z; in 1D they vanish);
- the kinetic energy lost, ``K_before − K_after`` (translational + rotational), is counted as
  dissipated. It can be negative: a grazing merger puts the pair's orbital angular momentum into
  the spin of a sphere smaller than the pair, ``L²/(2qMR²)``, which may exceed the relative
  kinetic energy (for equal spheres when the tangential speed exceeds about 0.8 of the impact
  speed). hsim keeps ``L`` exact and reports the energy honestly, as pkdgrav does; with
  gravity the pair potentials inside the group, which the merged point mass no longer carries,
  and the shift of the others' potential, are counted as ``energy_merged``
  (:func:`potential_change`), and with external fields so is the change of their ``Σ m Φ``
  when the members' mass moves to ``X`` (:func:`hsim.fields.potential_change`; both through
  :func:`hsim.outcome.potential_change`), so that ``K + W + dissipated + merged − field work``
  stays constant.

A pair that does not merge bounces with restitution ``e`` and must leave receding
(:func:`recede`): with ``e = 0`` the bounce leaves no normal speed at all, and round-off could
leave the pair approaching at contact, to touch again at the same instant for ever.
"""
from dataclasses import dataclass

import numpy as np
from numba import njit

from .predict import pair_time

EPS = np.finfo(np.float64).eps


@dataclass
class MergedBody:
    """One sphere replacing the spheres ``members`` (indices, ascending; it takes the first)."""

    members: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    radius: float
    mass: float
    spin: np.ndarray
    kinetic_lost: float


def _cross3(a, b, dim):
    """Row-wise ``a × b`` of ``(k, dim)`` arrays as ``(k, 3)`` (zero-padded to 3D)."""
    pa = np.zeros((len(a), 3))
    pb = np.zeros((len(b), 3))
    pa[:, :dim] = a
    pb[:, :dim] = b
    return np.cross(pa, pb)


def _separations(x, points, L, periodic):
    d = points - x
    if periodic:
        d -= L * np.rint(d / L)
    return d


def merged_body(members, pos, vel, rad, mass, spin, q, L, periodic):
    """The sphere that conserves the mass, momentum, volume and angular momentum of ``members``."""
    members = np.sort(np.asarray(members, dtype=np.int64))
    dim = pos.shape[1]
    m = mass[members]
    M = float(m.sum())
    rel = _separations(pos[members[0]], pos[members], L, periodic)
    centre_rel = (m[:, None] * rel).sum(axis=0) / M
    X = pos[members[0]] + centre_rel
    if periodic:
        X -= L * np.floor(X / L)
    V = (m[:, None] * vel[members]).sum(axis=0) / M
    R = float(np.sum(rad[members] ** dim) ** (1.0 / dim))
    inertia = q * m * rad[members] ** 2
    w = spin[members]
    L_total = (_cross3(rel - centre_rel, vel[members] - V, dim) * m[:, None]).sum(axis=0)
    L_total += (inertia[:, None] * w).sum(axis=0)
    I_new = q * M * R * R
    spin_new = L_total / I_new if dim > 1 else np.zeros(3)
    k_before = 0.5 * float(np.sum(m * np.sum(vel[members] ** 2, axis=1)))
    k_before += 0.5 * float(np.sum(inertia * np.sum(w ** 2, axis=1)))
    k_after = 0.5 * M * float(V @ V) + 0.5 * I_new * float(spin_new @ spin_new)
    return MergedBody(members, X, V, R, M, spin_new, k_before - k_after)


def merge_group(a, b, pos, vel, rad, mass, spin, q, L, periodic):
    """Merge ``a`` and ``b``, and then every sphere the merged one overlaps, until none does."""
    members = {int(a), int(b)}
    n = len(pos)
    while True:
        body = merged_body(sorted(members), pos, vel, rad, mass, spin, q, L, periodic)
        others = np.setdiff1d(np.arange(n), body.members, assume_unique=True)
        if others.size == 0:
            return body
        d = _separations(body.position, pos[others], L, periodic)
        reach = body.radius + rad[others]
        hit = others[np.sum(d * d, axis=1) < reach * reach]
        if hit.size == 0:
            return body
        members.update(int(k) for k in hit)


def potential_change(body, pos, mass, G):
    """``W_after − W_before`` of the point-mass sum ``W = −G Σ m_i m_j / r_ij`` for a merger.

    Only the terms with a member change: the pairs inside the group vanish and each other
    sphere ``l`` sees ``M`` at ``X`` instead of the members at their places. O(N).
    Self-gravity only: the fields' share is added by :func:`hsim.outcome.potential_change`.
    """
    members = body.members
    others = np.setdiff1d(np.arange(len(pos)), members, assume_unique=True)
    before = 0.0
    for k in members:
        if others.size:
            r = np.linalg.norm(pos[others] - pos[k], axis=1)
            before -= G * mass[k] * float(np.sum(mass[others] / r))
    for x, k in enumerate(members):
        for k2 in members[x + 1:]:
            before -= G * mass[k] * mass[k2] / float(np.linalg.norm(pos[k2] - pos[k]))
    after = 0.0
    if others.size:
        r = np.linalg.norm(pos[others] - body.position, axis=1)
        after = -G * body.mass * float(np.sum(mass[others] / r))
    return after - before


def compact(body, n):
    """Indices kept after the merger (all but the members after the first, in order)."""
    keep = np.ones(n, bool)
    keep[body.members[1:]] = False
    return np.flatnonzero(keep)


@njit(cache=True, _nrt=False)
def recede(i, j, n, pos, vel, tloc, rad, mass, L, dim, bc):
    """After the bounce of ``i`` and ``j`` at their common local time, along the unit normal
    ``n``: make sure the pair leaves receding. Returns the kinetic energy it lost (usually 0).

    In exact arithmetic a bounce with ``e ≥ 0`` leaves ``r·w = e |u_n| |r| ≥ 0`` and two
    spheres on straight lines then never touch again before one of them changes course. With
    ``e = 0`` (the ``merge`` model's default) ``r·w`` is pure round-off; when it comes out
    negative the predictor (:func:`hsim.predict.pair_time`) finds the pair in contact and
    approaching, and the next event is the same pair at the same time, whose bounce changes
    the velocities by less than their last bit: the run stalls. Here, while the predictor
    still finds a contact ahead, the pair gets a normal push apart ``δ`` (equal and opposite
    impulses ``μ δ``, so momentum is kept), starting at 4 ulp of the largest velocity
    component and doubling: the least separation the predictor resolves. The kinetic energy
    the push adds (of order ``μ δ²``) is returned as a (negative) loss, for the books.
    """
    if pair_time(i, j, pos, vel, tloc, rad, L, dim, bc) == np.inf:
        return 0.0
    scale = 0.0
    k0 = 0.0
    for k in range(dim):
        scale = max(scale, abs(vel[i, k]), abs(vel[j, k]))
        k0 += mass[i] * vel[i, k] * vel[i, k] + mass[j] * vel[j, k] * vel[j, k]
    du = max(4.0 * EPS * scale, 1e-300)
    m = mass[i] + mass[j]
    wi = mass[j] / m
    wj = mass[i] / m
    while pair_time(i, j, pos, vel, tloc, rad, L, dim, bc) < np.inf:
        for k in range(dim):
            vel[i, k] -= wi * du * n[k]
            vel[j, k] += wj * du * n[k]
        du *= 2.0
    k1 = 0.0
    for k in range(dim):
        k1 += mass[i] * vel[i, k] * vel[i, k] + mass[j] * vel[j, k] * vel[j, k]
    return 0.5 * (k0 - k1)
