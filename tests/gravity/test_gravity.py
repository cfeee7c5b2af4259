"""Gravity kernels: the Barnes–Hut tree against direct summation, and both against theory.

Force errors. The tree's errors on the four clouds of the ``cloud`` fixture (N = 3000, seed 7,
masses uniform in [0.5, 1.5]/N) are deterministic, so they are pinned to their measured values
(:data:`MEASURED`) within a factor :data:`PINNED`: loose enough for any reordering of the
floating-point sums (which moves them by ~1e-10 of themselves), tight enough that a weaker
opening criterion fails. The centre-of-mass offset δ in the opening radius ``s/θ + δ`` (Barnes
1994; Salmon & Warren 1994) is what such a test must see: without it the RMS errors rise by
5–50 % and the largest ones up to 2×. The error is a quadrupole truncation error, so it must
also fall by at least 2× per θ step (θ³ scaling would give 2.7–4.6×).
"""
import math

import numpy as np
import pytest

from hsim import gravity
from hsim.gravity import tree as tree_mod

N = 3000
THETAS = (0.3, 0.5, 0.7)
PINNED = 1.15  # measured/1.15 < error < 1.15 measured
MEASURED = {  # (dim, cloud): {θ: (RMS, max) of |a − a_direct|/|a_direct|}, measured
    (3, "uniform"): {0.3: (4.280e-5, 1.043e-3), 0.5: (3.757e-4, 1.337e-2),
                     0.7: (2.525e-3, 1.089e-1)},
    (3, "plummer"): {0.3: (2.240e-5, 1.468e-4), 0.5: (1.601e-4, 1.987e-3),
                     0.7: (8.504e-4, 1.428e-2)},
    (2, "uniform"): {0.3: (8.264e-5, 1.250e-3), 0.5: (7.081e-4, 2.323e-2),
                     0.7: (3.319e-3, 7.602e-2)},
    (2, "plummer"): {0.3: (4.850e-5, 1.004e-3), 0.5: (3.269e-4, 7.441e-3),
                     0.7: (2.153e-3, 4.861e-2)},
}
# (the largest errors are at the few particles where |a_direct| is smallest: near the centre)


def uniform(n, dim, rng):
    """Uniform in the unit ball (3D) or unit disk (2D)."""
    v = rng.normal(size=(n, dim))
    v /= np.linalg.norm(v, axis=1)[:, None]
    return v * rng.random(n)[:, None] ** (1.0 / dim)


def plummer(n, dim, rng):
    """A Plummer sphere (scale radius 1, 99.9 % of its mass); in 2D its projection on a plane."""
    r = 1.0 / np.sqrt((rng.random(n) * 0.999) ** (-2.0 / 3.0) - 1.0)
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    return (v * r[:, None])[:, :dim]


def relative_errors(a, ref):
    return np.linalg.norm(a - ref, axis=1) / np.linalg.norm(ref, axis=1)


@pytest.fixture(scope="module", params=[(3, "uniform"), (3, "plummer"), (2, "uniform"),
                                        (2, "plummer")], ids=lambda p: f"{p[0]}d-{p[1]}")
def cloud(request):
    """``(dim, pos, mass, a_direct)`` for N = 3000 with masses in [0.5, 1.5]/N."""
    dim, kind = request.param
    rng = np.random.default_rng(7)
    pos = (uniform if kind == "uniform" else plummer)(N, dim, rng)
    mass = rng.uniform(0.5, 1.5, N) / N
    return dim, pos, mass, gravity.accelerations(pos, mass, method="direct")


def test_tree_error_is_the_measured_one_and_falls_with_theta(cloud, request):
    dim, pos, mass, ref = cloud
    measured = MEASURED[request.node.callspec.params["cloud"]]
    rms = []
    for theta in THETAS:
        a = gravity.accelerations(pos, mass, method="tree", theta=theta)
        assert a.shape == (N, dim)
        e = relative_errors(a, ref)
        rms.append(math.sqrt(np.mean(e * e)))
        for got, pinned in zip((rms[-1], e.max()), measured[theta]):
            assert pinned / PINNED < got < pinned * PINNED, (theta, rms[-1], e.max())
    assert rms[0] * 2 < rms[1] and rms[1] * 2 < rms[2], rms


def test_quadrupole_moments_reduce_the_error(cloud):
    """The same tree with its quadrupoles zeroed (monopole only) is several times worse:
    measured 5.1–5.3× in 3D and 16–28× in 2D at θ = 0.5, so 3× is a floor with room."""
    dim, pos, mass, ref = cloud
    t = gravity.build_tree(pos, mass)
    with_q = gravity.accelerations(pos, mass, theta=0.5, tree=t)
    t.mom[:, 4:] = 0.0
    mono = gravity.accelerations(pos, mass, theta=0.5, tree=t)
    rms_q = math.sqrt(np.mean(relative_errors(with_q, ref) ** 2))
    rms_m = math.sqrt(np.mean(relative_errors(mono, ref) ** 2))
    assert rms_m > 3 * rms_q, (rms_m, rms_q)


def test_direct_conserves_momentum_to_round_off(cloud):
    """Pairwise forces cancel exactly but for round-off: measured 0.7–5e-16 of ``Σ m|a|``."""
    dim, pos, mass, ref = cloud
    total = np.abs((mass[:, None] * ref).sum(axis=0)).max()
    scale = (mass * np.linalg.norm(ref, axis=1)).sum()
    assert total < 1e-14 * scale


def test_tree_momentum_error_bounded_by_tree_error(cloud):
    """``Σ m a`` of the tree is ``Σ m δa``: below the mass-weighted force error, and < 1e-4.

    Measured at θ = 0.5, relative to ``Σ m|a|``: ``|Σ m a|`` 0.7–1.2e-5 in 3D and 7e-7 in 2D,
    the mass-weighted error ``Σ m|δa|`` 1.0–1.2e-4 in 3D and 1.3–2.8e-5 in 2D.
    """
    dim, pos, mass, ref = cloud
    a = gravity.accelerations(pos, mass, theta=0.5)
    scale = (mass * np.linalg.norm(ref, axis=1)).sum()
    total = np.linalg.norm((mass[:, None] * a).sum(axis=0))
    err = (mass * np.linalg.norm(a - ref, axis=1)).sum()
    assert total <= err + 1e-14 * scale
    assert total < 1e-4 * scale


def test_tree_potential_energy_close_to_direct(cloud):
    """Measured |W_tree/W_direct − 1|: at most 3.9e-6 at θ = 0.3 and 1.1e-4 at θ = 0.7 (both
    on the 2D uniform disk; 3D: 0.5–0.9e-6 and 1.8–4.8e-6); the bounds are ~5× those."""
    dim, pos, mass, ref = cloud
    w_direct = gravity.potential_energy(pos, mass, method="direct")
    for theta, tol in ((0.3, 2e-5), (0.7, 5e-4)):
        a, w = gravity.accelerations_and_potential_energy(pos, mass, theta=theta)
        assert abs(w / w_direct - 1) < tol, (theta, w, w_direct)
        # the fused walk's forces are the force-only walk's, to round-off
        np.testing.assert_allclose(a, gravity.accelerations(pos, mass, theta=theta),
                                   rtol=1e-11, atol=1e-13 * np.abs(ref).max())


@pytest.mark.parametrize("dim, coefficient", [(3, 3 / 5), (2, 8 / (3 * math.pi))])
@pytest.mark.parametrize("method", ["direct", "tree"])
def test_potential_energy_of_uniform_sphere_and_disk(dim, coefficient, method):
    """``W = −c G M²/R``: c = 3/5 (ball), 8/(3π) (disk, 1/r law in the plane).

    ``N`` equal points sampled uniformly have ``E[W] = −c G M² (1 − 1/N)/R``; the sampling scatter
    of ``W/E[W]`` is 0.51 % (ball, analytic ``√(Var(r²)/N)/1.2``) and 0.45 % (disk, 40 seeds) at
    N = 2000, so 2 % is 4σ.
    """
    n, G, M, R = 2000, 2.0, 3.0, 1.5
    pos = R * uniform(n, dim, np.random.default_rng(11))
    w = gravity.potential_energy(pos, M / n, G=G, method=method, theta=0.5)
    expected = -coefficient * G * M * M * (1 - 1 / n) / R
    assert abs(w / expected - 1) < 0.02, (w, expected)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("method", ["direct", "tree"])
def test_two_bodies_exact(dim, method):
    x = np.zeros((2, dim))
    x[1] = [3.0, 4.0, 12.0][:dim]
    r = np.linalg.norm(x[1])
    m = np.array([2.0, 5.0])
    G = 0.7
    a = gravity.accelerations(x, m, G=G, method=method, theta=1.0)
    u = x[1] / r
    np.testing.assert_allclose(a[0], G * m[1] / r ** 2 * u, rtol=1e-14)
    np.testing.assert_allclose(a[1], -G * m[0] / r ** 2 * u, rtol=1e-14)
    w = gravity.potential_energy(x, m, G=G, method=method, theta=1.0)
    assert w == pytest.approx(-G * m[0] * m[1] / r, rel=1e-14)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("method", ["direct", "tree"])
@pytest.mark.parametrize("n", [0, 1])
def test_no_partner_no_force(dim, method, n):
    pos = np.full((n, dim), 0.25)
    a, w = gravity.accelerations_and_potential_energy(pos, np.ones(n), method=method)
    assert a.shape == (n, dim) and not a.any() and w == 0.0
    assert gravity.dynamical_time(pos, np.ones(n)) == math.inf


def test_no_self_interaction_in_a_single_leaf():
    """Several particles in one leaf and one group: forces are exact, nothing is infinite."""
    rng = np.random.default_rng(3)
    pos = rng.random((tree_mod.LEAF_SIZE, 3))
    m = rng.random(tree_mod.LEAF_SIZE) + 0.5
    a = gravity.accelerations(pos, m, method="tree", theta=0.5)
    ref = gravity.accelerations(pos, m, method="direct")
    np.testing.assert_allclose(a, ref, rtol=1e-12, atol=0)


def test_tree_structure_covers_every_particle_once():
    rng = np.random.default_rng(5)
    pos = plummer(5000, 3, rng)
    t = gravity.build_tree(pos, 1.0)
    assert sorted(t.order) == list(range(5000))
    np.testing.assert_array_equal(t.pos, pos[t.order])
    leaves = np.flatnonzero(t.skip == np.arange(len(t.skip)) + 1)
    counts = np.zeros(5000, int)
    for i in leaves:
        counts[t.start[i]:t.end[i]] += 1
    assert (counts == 1).all() and (t.end[leaves] - t.start[leaves] <= tree_mod.LEAF_SIZE).all()
    covered = np.zeros(5000, int)
    for g in t.groups:
        covered[t.start[g]:t.end[g]] += 1
    assert (covered == 1).all()
    # every particle of a cell lies inside its grid cell: |x − c| ≤ δ + (√3/2) s
    for i in range(len(t.skip)):
        d = np.linalg.norm(t.pos[t.start[i]:t.end[i]] - t.mom[i, :3], axis=1)
        assert d.max() <= t.delta[i] + 0.5 * math.sqrt(3) * t.size[i] * (1 + 1e-12)
    assert t.mom[0, 3] == pytest.approx(5000.0)


def test_reused_tree_and_repeated_calls_give_the_same_bits():
    rng = np.random.default_rng(9)
    pos = uniform(4000, 3, rng)
    m = rng.random(4000) + 0.1
    a1 = gravity.accelerations(pos, m)
    a2 = gravity.accelerations(pos, m, tree=gravity.build_tree(pos, m))
    np.testing.assert_array_equal(a1, a2)
    with pytest.raises(ValueError, match="tree"):
        gravity.accelerations(pos[:10], m[:10], tree=gravity.build_tree(pos, m))


@pytest.mark.slow
def test_parallel_variant_gives_the_same_bits():
    """``parallel=True`` (compiled separately, not cached: ~20 s) changes no bit."""
    rng = np.random.default_rng(4)
    pos = plummer(20000, 3, rng)
    m = rng.random(20000) + 0.5
    serial = gravity.accelerations_and_potential_energy(pos, m, theta=0.6)
    parallel = gravity.accelerations_and_potential_energy(pos, m, theta=0.6, parallel=True)
    np.testing.assert_array_equal(serial[0], parallel[0])
    assert serial[1] == parallel[1]


def test_dynamical_time_from_a_robust_peak_density():
    """A uniform ball: the largest cell density of a sample lies above the mean density by its
    sampling scatter, measured 1.12× here (1.3–1.6× over N = 10³–10⁵, documented by
    :func:`hsim.gravity.max_density`); the bounds 1 and 2.5 bracket that."""
    n, M, R, G = 4000, 2.0, 1.0, 3.0
    pos = R * uniform(n, 3, np.random.default_rng(2))
    rho_true = 3 * M / (4 * math.pi * R ** 3)
    rho = gravity.max_density(pos, M / n)
    assert 1.0 < rho / rho_true < 2.5
    # one extra particle almost on top of another barely moves it (a pair is not a cell of 32)
    pos2 = np.vstack([pos, pos[:1] + 1e-9])
    rho2 = gravity.max_density(pos2, np.full(n + 1, M / n))
    assert rho2 == pytest.approx(rho, rel=0.05)
    assert gravity.dynamical_time(pos, M / n, G=G) == pytest.approx(1 / math.sqrt(G * rho))


@pytest.mark.parametrize("kwargs, field", [
    ({"theta": 1.5}, "theta"), ({"theta": 0.0}, "theta"), ({"theta": float("nan")}, "theta"),
    ({"method": "fmm"}, "method"), ({"G": -1.0}, "G"), ({"G": True}, "G"),
    ({"pos": np.zeros((4, 1))}, "pos"), ({"pos": [[0, 0, 0], [1, np.inf, 0], [0, 1, 0],
                                                   [1, 1, 1]]}, r"pos\[1\]"),
    ({"mass": [1.0, 1.0, -2.0, 1.0]}, r"mass\[2\]"), ({"mass": np.ones(3)}, "mass"),
    ({"mass": 0.0}, "mass"),
])
def test_bad_input_names_the_field(kwargs, field):
    args = {"pos": np.eye(4, 3), "mass": np.ones(4)}
    args.update(kwargs)
    with pytest.raises(ValueError, match=rf"^{field}: got .*; expected "):
        gravity.accelerations(**args)
