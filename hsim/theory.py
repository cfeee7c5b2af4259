"""The kinetic theory hsim is checked against, in one place.

Every function states its formula and its source; the sections are those of ``docs/theory.md``
(§3 inelastic collapse, §4 equilibrium hard spheres, §5 homogeneous cooling). Units: ``sigma``
is the diameter, ``m`` the mass, ``T`` the temperature per translational degree of freedom
(``k_B = 1``); the packing fraction is ``η = π n σ³/6`` (3D) or ``φ = π n σ²/4`` (2D), written
``phi`` in both. The validation (:mod:`hsim.validation`), the benchmarks and the tests import
these functions instead of writing them again.
"""
import math

__all__ = [
    "contact_value", "number_density", "enskog_rate", "compressibility", "identity_ratio",
    "microcanonical_identity", "mean_free_path", "clustering_length", "sonine_a2",
    "cooling_slope", "haff_t0", "haff_temperature", "rough_ratio", "speedy_z",
    "collapse_threshold", "cycle_eigenvalues",
]


def _check_dim(dim):
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim!r}")


# --- §4 equilibrium elastic hard spheres -----------------------------------------------------

def contact_value(phi: float, dim: int) -> float:
    """Pair correlation at contact ``g(σ)`` at packing fraction ``phi`` (docs/theory.md §4).

    3D, Carnahan & Starling (1969, J. Chem. Phys. 51, 635): ``g = (1 − η/2)/(1 − η)³``.
    2D, Henderson (1975, Mol. Phys. 30, 971): ``g = (1 − 7φ/16)/(1 − φ)²``.
    """
    _check_dim(dim)
    if dim == 3:
        return (1.0 - phi / 2.0) / (1.0 - phi) ** 3
    return (1.0 - 7.0 * phi / 16.0) / (1.0 - phi) ** 2


def number_density(phi: float, dim: int, sigma: float = 1.0) -> float:
    """Number density ``n`` of spheres (disks) of diameter ``sigma`` at packing fraction ``phi``:
    ``n = 6η/(πσ³)`` in 3D, ``n = 4φ/(πσ²)`` in 2D (docs/theory.md §4)."""
    _check_dim(dim)
    if dim == 3:
        return 6.0 * phi / (math.pi * sigma ** 3)
    return 4.0 * phi / (math.pi * sigma ** 2)


def enskog_rate(phi: float, dim: int, T: float = 1.0, m: float = 1.0,
                sigma: float = 1.0) -> float:
    """Enskog's collision frequency per particle (docs/theory.md §4; Chapman & Cowling 1970):
    ``ω = 4√π n σ² g(σ) √(T/m)`` in 3D and ``ω = 2√π n σ g(σ) √(T/m)`` in 2D, with
    ``g`` = :func:`contact_value` and ``n`` = :func:`number_density`. Each collision counts
    for both partners, so a run of ``C`` collisions of ``N`` particles over ``t`` has
    ``ω = 2C/(N t)``."""
    n, g = number_density(phi, dim, sigma), contact_value(phi, dim)
    pre = 4.0 * sigma ** 2 if dim == 3 else 2.0 * sigma
    return pre * math.sqrt(math.pi) * n * g * math.sqrt(T / m)


def compressibility(phi: float, dim: int) -> float:
    """Compressibility factor ``Z = PV/(N T)`` of the hard-sphere (disk) fluid (docs/theory.md §4).

    3D, Carnahan & Starling (1969): ``Z = (1 + η + η² − η³)/(1 − η)³``.
    2D, Henderson (1975): ``Z = (1 + φ²/8)/(1 − φ)²``.
    Both are ``1 + 2^(d−1) φ g(σ)`` with their own contact value (the virial theorem).
    """
    _check_dim(dim)
    if dim == 3:
        return (1.0 + phi + phi ** 2 - phi ** 3) / (1.0 - phi) ** 3
    return (1.0 + phi ** 2 / 8.0) / (1.0 - phi) ** 2


def identity_ratio(z: float, rate: float, dim: int, T: float = 1.0, m: float = 1.0,
                   sigma: float = 1.0) -> float:
    """The pressure–collision-rate identity, as a ratio that is 1 in equilibrium
    (docs/theory.md §4): ``(Z − 1)/[(ωσ/2d)√(πm/T)]``.

    Both the collision virial and the collision rate are fixed by the contact value, so
    ``Z − 1 = (ωσ/6)√(πm/T)`` (3D) and ``(ωσ/4)√(πm/T)`` (2D) whatever ``g(σ)`` is: the ratio
    is the mean momentum transfer per collision over its Maxwell value ``σ√(πmT)``. It tests
    the dynamics without any equation of state. For a finite periodic gas see
    :func:`microcanonical_identity`.
    """
    return (z - 1.0) / (rate * sigma / (2.0 * dim) * math.sqrt(math.pi * m / T))


def microcanonical_identity(n: int, dim: int) -> float:
    """The :func:`identity_ratio` of ``n`` equal elastic spheres at fixed energy and zero
    momentum (a periodic box), with ``T = Σ m v²/(n d)`` as hsim measures it.

    Velocities are uniform on the energy shell of ``f = d(n − 1)`` degrees of freedom, so the
    flux-weighted normal relative speed has the mean ``√(πT)·c`` with
    ``c = √(n d/2) Γ((f + 1)/2)/Γ(f/2 + 1) = 1 + (1/2 − 1/(4d))/n + O(1/n²)``
    (1.000375 for 1000 disks, 1.000417 for 1000 spheres): the canonical identity of
    :func:`identity_ratio` is its ``n → ∞`` limit.
    """
    _check_dim(dim)
    return math.sqrt(n * dim / 2.0) * _half_gamma_ratio(dim * (n - 1) / 2.0)


def _half_gamma_ratio(y: float) -> float:
    """``Γ(y + 1/2)/Γ(y + 1)``; for large ``y`` by its asymptotic series (relative error below
    5e-12 from y = 50), where the difference of two ``lgamma`` would lose digits."""
    if y < 50.0:
        return math.exp(math.lgamma(y + 0.5) - math.lgamma(y + 1.0))
    u = 1.0 / y
    return math.sqrt(u) * (1.0 - u / 8.0 + u * u / 128.0 + 5.0 * u ** 3 / 1024.0
                           - 21.0 * u ** 4 / 32768.0)


def mean_free_path(phi: float, dim: int, sigma: float = 1.0) -> float:
    """Enskog's mean free path of equal spheres (disks) (docs/theory.md §4, §5):
    ``ℓ = 1/(√2 π n σ² g)`` in 3D and ``ℓ = 1/(2√2 n σ g)`` in 2D, that is
    ``σ/(6√2 η g)`` and ``πσ/(8√2 φ g)``, with ``g`` = :func:`contact_value`."""
    g = contact_value(phi, dim)
    # written in radii (σ/2) so that λ/R is the same float whichever diameter is passed
    if dim == 3:
        return sigma / 2.0 * (1.0 / (3.0 * math.sqrt(2.0) * phi * g))
    return sigma / 2.0 * (math.pi / (4.0 * math.sqrt(2.0) * phi * g))


# --- §5 homogeneous cooling -------------------------------------------------------------------

def clustering_length(phi: float, dim: int, e: float, sigma: float = 1.0) -> float:
    """Box size beyond which a freely cooling gas of restitution ``e`` clusters
    (docs/theory.md §5; McNamara & Young 1996, Luding et al. 1998):
    ``L_c = 10.8 ℓ/√(1 − e²)`` in 3D and ``10.0 ℓ/√(1 − e²)`` in 2D, ``ℓ`` =
    :func:`mean_free_path`."""
    factor = 10.8 if dim == 3 else 10.0
    return factor * mean_free_path(phi, dim, sigma) / math.sqrt(1.0 - e ** 2)


def sonine_a2(e: float, dim: int) -> float:
    """Second Sonine coefficient (the non-Gaussian kurtosis) of the homogeneous cooling state of
    smooth spheres, van Noije & Ernst (1998, Granular Matter 1, 57) (docs/theory.md §5):
    ``a2 = 16(1 − e)(1 − 2e²)/[9 + 24d − e(41 − 8d) + 30e²(1 − e)]``; 0 at ``e = 1`` and at
    ``e = 1/√2``."""
    return (16.0 * (1.0 - e) * (1.0 - 2.0 * e ** 2)
            / (9.0 + 24.0 * dim - e * (41.0 - 8.0 * dim) + 30.0 * e ** 2 * (1.0 - e)))


def cooling_slope(e: float, dim: int) -> float:
    """``d ln T/dτ`` of the homogeneous cooling state, ``τ`` the collisions per particle
    (docs/theory.md §5; van Noije & Ernst 1998):
    ``−(1 − e²)/d · (1 + 3a2/16)/(1 − a2/16)``, the Sonine-corrected cooling rate over the
    Sonine-corrected collision frequency, ``a2`` = :func:`sonine_a2`. Without the correction it
    is ``−(1 − e²)/d``, independent of the density."""
    a2 = sonine_a2(e, dim)
    return -(1.0 - e ** 2) / dim * (1.0 + 3.0 * a2 / 16.0) / (1.0 - a2 / 16.0)


def haff_t0(e: float, dim: int, phi: float, T0: float = 1.0) -> float:
    """Haff's (1983, J. Fluid Mech. 134, 401) time scale ``t0`` of smooth spheres of unit
    diameter and mass (docs/theory.md §5): ``1/t0 = (1 − e²) ω_E(T0)(1 + 3a2/16)/(2d)``, with
    Enskog's :func:`enskog_rate` at ``T0`` and the Sonine correction of the cooling rate
    (van Noije & Ernst 1998, ``a2`` = :func:`sonine_a2`)."""
    correction = 1.0 + 3.0 * sonine_a2(e, dim) / 16.0
    return 2.0 * dim / ((1.0 - e ** 2) * enskog_rate(phi, dim, T0) * correction)


def haff_temperature(t: float, e: float, dim: int, phi: float, T0: float = 1.0) -> float:
    """Haff's law ``T(t) = T0/(1 + t/t0)²`` (docs/theory.md §5), ``t0`` = :func:`haff_t0`.
    ``t`` may be a numpy array."""
    return T0 / (1.0 + t / haff_t0(e, dim, phi, T0)) ** 2


def rough_ratio(e: float, beta: float, q: float = 0.4, dim: int = 3) -> float:
    """Steady ratio ``R = T_rot/T_tr`` of freely cooling rough spheres of constant tangential
    restitution ``beta`` and moment of inertia ``I = q m (σ/2)²`` (``q = 2/5`` for a solid
    sphere), Huthmann & Zippelius (1997, Phys. Rev. E 56, R6275); Luding et al. (1998)
    (docs/theory.md §5).

    With ``η_t = q(1 + β)/(2(1 + q))``, ``A = (1 − e²)/4 + η_t(1 − η_t)``, ``B = η_t²/q`` and
    ``C = (η_t/q)(1 − η_t/q)``: ``R = [A − C + √((A − C)² + 4B²)]/(2B)`` in 3D; ``e = β = 1``
    gives equipartition, ``R = 1``. For disks (``dim=2``, one rotational degree of freedom; a
    uniform disk has ``q = 1/2``) the same balance of the two energy rates, with
    ``A' = (1 − e²)/2 + η_t(1 − η_t)``, is ``B R² + (2C − A')R − 2B = 0``.
    """
    eta = q * (1.0 + beta) / (2.0 * (1.0 + q))
    b = eta * eta / q
    c = eta / q * (1.0 - eta / q)
    if dim == 3:
        a = (1.0 - e * e) / 4.0 + eta * (1.0 - eta)
        return (a - c + math.sqrt((a - c) ** 2 + 4.0 * b * b)) / (2.0 * b)
    if dim == 2:
        a = (1.0 - e * e) / 2.0 + eta * (1.0 - eta)
        return (a - 2.0 * c + math.sqrt((a - 2.0 * c) ** 2 + 8.0 * b * b)) / (2.0 * b)
    raise ValueError(f"dim must be 2 or 3, got {dim!r}")


# --- beyond the fluid: the hard-sphere crystal -------------------------------------------------

def speedy_z(eta: float) -> float:
    """Compressibility factor of the hard-sphere fcc crystal, Speedy (1998, J. Phys.: Condens.
    Matter 10, 4387): ``Z = 3/(1 − z) − a(z − b)/(z − c)``, ``z = η/η_cp``,
    ``η_cp = π/(3√2)``, ``a = 0.5921``, ``b = 0.7072``, ``c = 0.601``; fitted for
    ``0.545 ≤ η < η_cp``, the fluid range of docs/theory.md §4 being ``η ≤ 0.45``."""
    z = eta / (math.pi / (3.0 * math.sqrt(2.0)))
    return 3.0 / (1.0 - z) - 0.5921 * (z - 0.7072) / (z - 0.601)


# --- §3 inelastic collapse ---------------------------------------------------------------------

def collapse_threshold() -> float:
    """Restitution below which three equal balls in 1D collapse (infinitely many collisions in
    a finite time): ``e_c = 7 − 4√3 = 0.0717967697…`` (McNamara & Young 1992; Constantin,
    Grossman & Mungan 1995) (docs/theory.md §3). It is where the eigenvalues of
    :func:`cycle_eigenvalues` meet: ``((1 − 6e + e²)/4)² = 4e²``."""
    return 7.0 - 4.0 * math.sqrt(3.0)


def cycle_eigenvalues(e: float) -> tuple[complex, complex] | tuple[float, float]:
    """Eigenvalues ``(λ+, λ−)`` of one (12)(23) collision cycle of three equal balls in 1D
    (docs/theory.md §3): the cycle maps the relative velocities ``(v1 − v2, v2 − v3)`` by a
    2×2 matrix of trace ``(1 − 6e + e²)/4`` and determinant ``e²``, so
    ``λ± = tr/2 ± √(tr²/4 − e²)``. They are real (collapse possible) for ``e ≤``
    :func:`collapse_threshold` and complex, of modulus ``e``, above it; per cycle the gaps
    shrink by ``λ−``, the relative speeds by ``λ+`` (``e = 0.05``: ``λ+ = 0.16``,
    ``λ− = 1/64``)."""
    tr = (1.0 - 6.0 * e + e * e) / 4.0
    disc = tr * tr / 4.0 - e * e
    if disc >= 0.0:
        root = math.sqrt(disc)
        return tr / 2.0 + root, tr / 2.0 - root
    root = 1j * math.sqrt(-disc)
    return tr / 2.0 + root, tr / 2.0 - root
