"""hsim.theory against literature values and against its own identities (docs/theory.md §3–5)."""
import math

import numpy as np
import pytest

from hsim import theory


# --- §4 equilibrium -----------------------------------------------------------------------------

def test_carnahan_starling_values():
    # Carnahan & Starling (1969), J. Chem. Phys. 51, 635: Z = (1 + η + η² − η³)/(1 − η)³;
    # at η = 0.3: 1.363/0.343 = 3.97376, and g(σ) = 0.85/0.343 = 2.47813
    assert theory.compressibility(0.3, 3) == pytest.approx(3.973761, abs=1e-6)
    assert theory.contact_value(0.3, 3) == pytest.approx(2.478134, abs=1e-6)
    # η = 0.45, next to freezing: Kolafa, Labík & Malijevský (2004) put CS within 0.2 % of the
    # simulations there; CS itself gives 9.38467
    assert theory.compressibility(0.45, 3) == pytest.approx(9.384673, abs=1e-6)


def test_henderson_values():
    # Henderson (1975), Mol. Phys. 30, 971: Z = (1 + φ²/8)/(1 − φ)², at φ = 0.5: 1.03125/0.25
    assert theory.compressibility(0.5, 2) == pytest.approx(4.125, rel=1e-15)
    assert theory.contact_value(0.5, 2) == pytest.approx((1 - 7 / 32) / 0.25, rel=1e-15)
    assert theory.contact_value(0.0, 2) == theory.contact_value(0.0, 3) == 1.0


@pytest.mark.parametrize("dim, b2, b3", [
    (3, 4.0, 10.0),  # B2, B3 of hard spheres (in η): exact; CS reproduces both
    (2, 2.0, 3.1280),  # B2 exact, B3 = 3.12802 of hard disks (Tonks; Kratky 1977): Henderson 3.125
])
def test_low_density_virial_coefficients(dim, b2, b3):
    phi = 1e-4
    z = theory.compressibility(phi, dim)
    assert (z - 1) / phi == pytest.approx(b2, rel=1e-3)
    assert (z - 1 - b2 * phi) / phi ** 2 == pytest.approx(b3, rel=2e-3)


@pytest.mark.parametrize("dim", [2, 3])
def test_the_virial_theorem_ties_z_to_the_contact_value(dim):
    """``Z = 1 + 2^(d−1) φ g(σ)``: the equation of state and the contact value are one theory."""
    for phi in (0.05, 0.3, 0.45):
        assert theory.compressibility(phi, dim) == pytest.approx(
            1 + 2 ** (dim - 1) * phi * theory.contact_value(phi, dim), rel=1e-14)


@pytest.mark.parametrize("dim", [2, 3])
def test_the_identity_is_one_for_the_enskog_rate_and_its_equation_of_state(dim):
    for phi in (0.1, 0.4):
        for T, m, sigma in ((1.0, 1.0, 1.0), (2.5, 0.3, 1.7)):
            n = theory.number_density(phi, dim, sigma)
            # the virial Z − 1 = 2^(d−1) φ g is (2π/3) n σ³ g in 3D, (π/2) n σ² g in 2D
            b = 2 * math.pi / 3 * sigma ** 3 if dim == 3 else math.pi / 2 * sigma ** 2
            z = 1 + b * n * theory.contact_value(phi, dim)
            rate = theory.enskog_rate(phi, dim, T, m, sigma)
            assert theory.identity_ratio(z, rate, dim, T, m, sigma) == pytest.approx(1.0, rel=1e-14)


def test_enskog_rate_is_boltzmanns_at_low_density():
    # Chapman & Cowling: ω = n π σ² √2 v̄ in 3D and n 2σ √2 v̄ (π/4)... with mean speed v̄
    # = √(8T/πm) (3D), √(πT/2m) (2D); the relative mean speed is √2 v̄
    phi, T, m, sigma = 1e-9, 2.0, 3.0, 0.8
    n3, n2 = theory.number_density(phi, 3, sigma), theory.number_density(phi, 2, sigma)
    boltzmann_3d = n3 * math.pi * sigma ** 2 * math.sqrt(2) * math.sqrt(8 * T / (math.pi * m))
    boltzmann_2d = n2 * 2 * sigma * math.sqrt(2) * math.sqrt(math.pi * T / (2 * m))
    assert theory.enskog_rate(phi, 3, T, m, sigma) == pytest.approx(boltzmann_3d, rel=1e-8)
    assert theory.enskog_rate(phi, 2, T, m, sigma) == pytest.approx(boltzmann_2d, rel=1e-8)


def test_number_density_from_the_packing_fraction():
    assert theory.number_density(math.pi / 6, 3) == pytest.approx(1.0, rel=1e-15)
    assert theory.number_density(math.pi / 4, 2) == pytest.approx(1.0, rel=1e-15)
    assert theory.number_density(math.pi / 6, 3, sigma=2.0) == pytest.approx(1 / 8, rel=1e-15)


@pytest.mark.parametrize("dim", [2, 3])
def test_the_mean_free_path_is_one_over_the_collision_cross_section_density(dim):
    """``λ = 1/(√2 π n σ² g)`` (3D) and ``1/(2√2 n σ g)`` (2D)."""
    for sigma in (1.0, 1.4):
        for phi in (0.01, 0.2, 0.45):
            n, g = theory.number_density(phi, dim, sigma), theory.contact_value(phi, dim)
            expected = 1 / (math.sqrt(2) * math.pi * n * sigma ** 2 * g) if dim == 3 \
                else 1 / (2 * math.sqrt(2) * n * sigma * g)
            assert theory.mean_free_path(phi, dim, sigma) == pytest.approx(expected, rel=1e-13)


@pytest.mark.parametrize("dim", [2, 3])
def test_the_microcanonical_identity(dim):
    """Exact Γ-function value against its 1/N expansion and the canonical limit."""
    for n in (1000, 10 ** 5):
        assert theory.microcanonical_identity(n, dim) == pytest.approx(
            1 + (0.5 - 1 / (4 * dim)) / n, abs=1 / n ** 2)
    # the series branch joins the lgamma one (f/2 = 50 at n = 51 in 2D)
    assert theory.microcanonical_identity(51, 2) == pytest.approx(
        math.sqrt(51) * math.exp(math.lgamma(50.5) - math.lgamma(51.0)), rel=1e-11)
    assert theory.microcanonical_identity(1000, 2) == pytest.approx(1.000375, abs=1e-6)
    assert theory.microcanonical_identity(10 ** 7, dim) == pytest.approx(1.0, abs=1e-7)


def test_the_microcanonical_identity_against_sampled_velocities():
    """Velocities uniform on the energy shell at zero momentum: the flux-weighted normal
    relative speed of random pairs, over ``√(πT)`` with ``T = Σv²/(Nd)``."""
    rng = np.random.default_rng(1)
    n, dim, draws = 12, 2, 400_000
    v = rng.normal(size=(draws, n, dim))
    v -= v.mean(axis=1, keepdims=True)
    v /= np.sqrt((v ** 2).sum(axis=(1, 2), keepdims=True) / (n * dim))  # T = 1 exactly
    w = v[:, 0, 0] - v[:, 1, 0]  # the normal relative velocity of one pair along x
    w = w[w > 0]
    assert np.mean(w ** 2) / np.mean(w) / math.sqrt(math.pi) == pytest.approx(
        theory.microcanonical_identity(n, dim), abs=2e-3)
    assert theory.microcanonical_identity(n, dim) - 1 > 0.01  # ... a visible effect at N = 12


# --- §5 homogeneous cooling ---------------------------------------------------------------------

@pytest.mark.parametrize("dim", [2, 3])
def test_sonine_a2_limits(dim):
    # van Noije & Ernst (1998), Granular Matter 1, 57: a2 vanishes for elastic spheres and at
    # e = 1/√2, is negative between, and a2(e = 0) = 16/(9 + 24d)
    assert theory.sonine_a2(1.0, dim) == 0.0
    assert theory.sonine_a2(1 / math.sqrt(2), dim) == pytest.approx(0.0, abs=1e-15)
    assert theory.sonine_a2(0.9, dim) < 0
    assert theory.sonine_a2(0.0, dim) == pytest.approx(16 / (9 + 24 * dim), rel=1e-15)
    # quasi-elastic: a2 ≈ −16(1 − e)/(32(d − 1)) = −(1 − e)/(2(d − 1))
    assert theory.sonine_a2(1 - 1e-6, dim) == pytest.approx(-1e-6 / (2 * (dim - 1)), rel=1e-4)


def test_sonine_a2_values():
    # van Noije & Ernst (1998) Eq. (27) at e = 0.9, 3D: 16·0.1·(−0.62)/68.13
    assert theory.sonine_a2(0.9, 3) == pytest.approx(-0.014560, abs=1e-6)


@pytest.mark.parametrize("dim", [2, 3])
def test_cooling_slope_and_haff_agree(dim):
    """``d ln T/dt = −2/t0`` at T0 is the slope per collision times the Sonine-corrected
    collision frequency ``ω_E (1 − a2/16)``; without a2 the slope is ``−(1 − e²)/d``."""
    for e, phi in ((0.9, 0.01), (0.5, 0.2)):
        a2 = theory.sonine_a2(e, dim)
        rate = theory.enskog_rate(phi, dim) * (1 - a2 / 16)
        assert theory.cooling_slope(e, dim) * rate == pytest.approx(
            -2 / theory.haff_t0(e, dim, phi), rel=1e-14)
    assert theory.cooling_slope(1 / math.sqrt(2), dim) == pytest.approx(-0.5 / dim, rel=1e-14)


def test_haff_temperature():
    t0 = theory.haff_t0(0.8, 3, 0.1)
    assert theory.haff_temperature(0.0, 0.8, 3, 0.1) == 1.0
    assert theory.haff_temperature(t0, 0.8, 3, 0.1) == pytest.approx(0.25, rel=1e-15)
    t = np.array([0.0, t0, 3 * t0])
    assert np.allclose(theory.haff_temperature(t, 0.8, 3, 0.1, T0=2.0),
                       2.0 / (1 + t / theory.haff_t0(0.8, 3, 0.1, T0=2.0)) ** 2)
    # t0 ∝ 1/√T0 (the collision rate ∝ √T)
    assert theory.haff_t0(0.8, 3, 0.1, T0=4.0) == pytest.approx(t0 / 2, rel=1e-14)


def test_clustering_length():
    # docs/theory.md §5: L_c = 10.8 ℓ/√(1 − e²) (3D), 10.0 ℓ/√(1 − e²) (2D)
    e = 0.8  # √(1 − e²) = 0.6
    assert theory.clustering_length(0.1, 3, e) == pytest.approx(
        18.0 * theory.mean_free_path(0.1, 3), rel=1e-14)
    assert theory.clustering_length(0.1, 2, e, sigma=2.0) == pytest.approx(
        10.0 / 0.6 * theory.mean_free_path(0.1, 2, 2.0), rel=1e-14)


def test_huthmann_zippelius_ratio():
    # Huthmann & Zippelius (1997), Phys. Rev. E 56, R6275, solid spheres q = 2/5: e = β = 1 is
    # equipartition, R = 1; the values below follow from their A, B, C
    assert theory.rough_ratio(1.0, 1.0) == pytest.approx(1.0, rel=1e-14)
    assert theory.rough_ratio(1.0, 1.0, q=0.5, dim=2) == pytest.approx(1.0, rel=1e-14)
    assert theory.rough_ratio(0.9, 0.5) == pytest.approx(0.8671, abs=1e-4)
    # more inelastic normal collisions cool the translation faster: R rises as e falls
    assert theory.rough_ratio(0.7, 0.5) > theory.rough_ratio(0.9, 0.5)


# --- beyond the fluid: the crystal --------------------------------------------------------------

def test_speedy_crystal_equation_of_state():
    eta_cp = math.pi / (3 * math.sqrt(2))
    # the solid at coexistence, η = 0.5450 and p σ³/kT = 11.5712 (Noya, Vega & de Miguel 2008,
    # J. Chem. Phys. 128, 154507): Z = p/(n kT) = 11.117; Speedy's (1998) fit starts there
    assert theory.speedy_z(0.545) == pytest.approx(11.5712 * math.pi / 6 / 0.545, rel=0.015)
    # near close packing the free-volume law Z → 3/(1 − η/η_cp) (Salsburg & Wood 1962), Speedy's
    # correction term staying finite: a(1 − b)/(1 − c) = 0.4345
    for gap in (1e-3, 1e-5):
        eta = eta_cp * (1 - gap)
        assert theory.speedy_z(eta) == pytest.approx(3 / gap - 0.4345, abs=1e-3)


# --- §3 inelastic collapse ----------------------------------------------------------------------

def test_three_ball_collapse_threshold():
    # McNamara & Young (1992); Constantin, Grossman & Mungan (1995): e_c = 7 − 4√3
    assert theory.collapse_threshold() == pytest.approx(0.0717967697, abs=1e-10)
    lp, lm = theory.cycle_eigenvalues(theory.collapse_threshold())
    assert abs(lp - lm) < 1e-6  # the eigenvalues meet at e_c


def test_cycle_eigenvalues():
    # docs/theory.md §3: at e = 0.05, λ+ = 0.16 and λ− = 1/64; λ+ λ− = e², λ+ + λ− = trace
    lp, lm = theory.cycle_eigenvalues(0.05)
    assert lp == pytest.approx(0.16, rel=1e-12)
    assert lm == pytest.approx(1 / 64, rel=1e-12)
    for e in (0.01, 0.05, 0.07):
        lp, lm = theory.cycle_eigenvalues(e)
        assert isinstance(lp, float) and lp >= lm
        assert lp * lm == pytest.approx(e * e, rel=1e-12)
        assert lp + lm == pytest.approx((1 - 6 * e + e * e) / 4, rel=1e-12)
    lp, lm = theory.cycle_eigenvalues(0.5)  # above e_c: complex, of modulus e
    assert isinstance(lp, complex) and abs(lp) == pytest.approx(0.5, rel=1e-12)
    # the matrix itself: (12) then (23) on (w1, w2) = (v1 − v2, v2 − v3), h = (1 + e)/2
    e = 0.05
    h = (1 + e) / 2
    m12 = np.array([[-e, 0.0], [h, 1.0]])
    m23 = np.array([[1.0, h], [0.0, -e]])
    eig = np.sort(np.linalg.eigvals(m23 @ m12).real)
    assert eig == pytest.approx(sorted(theory.cycle_eigenvalues(e)), rel=1e-12)


def test_dimension_is_checked():
    with pytest.raises(ValueError, match="dim"):
        theory.contact_value(0.3, 1)
