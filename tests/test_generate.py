"""The random_gas generator (hsim.generate)."""
import math

import numpy as np
import pytest

from hsim.errors import SceneError
from hsim.generate import (SPHERE_VOLUME, cubic_box, morton_order, packing_fraction, random_gas,
                           uniform_sphere)
from hsim.overlap import first_overlap

R, M = 0.5, 1.0


def min_gap_brute_force(position, radius, box=None):
    """Smallest centre distance minus 2R over all pairs (minimum image if box is given)."""
    dx = position[:, None, :] - position[None, :, :]
    if box is not None:
        dx -= box * np.rint(dx / box)
    r = np.sqrt((dx * dx).sum(axis=-1))
    np.fill_diagonal(r, np.inf)
    return r.min() - 2 * radius


def total_momentum(velocity, mass=M):
    return np.array([math.fsum(mass * column) for column in velocity.T])


def temperature(velocity, mass=M):
    return mass * math.fsum((velocity * velocity).ravel()) / velocity.size


def check_gas(position, velocity, box, n, phi, t, kind, dimension):
    """Every physical property random_gas promises."""
    assert position.shape == velocity.shape == (n, dimension)
    assert position.dtype == velocity.dtype == np.float64
    assert position.flags.c_contiguous and velocity.flags.c_contiguous
    assert packing_fraction(n, R, dimension, box) == pytest.approx(phi, rel=1e-12)
    assert np.max(np.abs(total_momentum(velocity))) < 1e-12
    assert temperature(velocity) == pytest.approx(t, rel=1e-12, abs=1e-15)
    if kind == "periodic":
        assert np.all((position >= 0.0) & (position < box))
    else:
        assert np.all((position - R >= 0.0) & (position + R <= box))
    periodic_box = box if kind == "periodic" else None
    assert first_overlap(position, np.full(n, R), periodic_box, tolerance=0.0) is None


@pytest.mark.parametrize("kind", ["periodic", "walls"])
@pytest.mark.parametrize("dimension, phi", [(1, 0.5), (1, 0.95), (2, 0.3), (2, 0.6),
                                            (3, 0.2), (3, 0.5)])
@pytest.mark.parametrize("n", [2, 37, 400])
def test_small_gases_have_no_overlaps_by_brute_force(kind, dimension, phi, n):
    try:
        position, velocity, box = random_gas(n, phi, 1.3, R, M, dimension, kind, seed=n)
    except SceneError as error:
        # Only a few spheres may be too many for a small box (2 disks at φ = 0.6 cannot fit
        # in a walled square at all); larger gases must always fit.
        assert n < 100 and dimension > 1 and "at most about" in error.expected
        return
    periodic_box = box if kind == "periodic" else None
    assert min_gap_brute_force(position, R, periodic_box) >= 0.0
    check_gas(position, velocity, box, n, phi, 1.3, kind, dimension)


@pytest.mark.parametrize("kind", ["periodic", "walls"])
@pytest.mark.parametrize("dimension, phi", [(2, 0.6), (3, 0.5)])
def test_large_dense_gases(kind, dimension, phi):
    n = 10**5
    position, velocity, box = random_gas(n, phi, 2.0, R, M, dimension, kind, seed=7)
    check_gas(position, velocity, box, n, phi, 2.0, kind, dimension)


def test_velocities_are_maxwellian():
    _, velocity, _ = random_gas(10**5, 0.3, 1.0, R, M, 3, "periodic", seed=3)
    v = velocity.ravel()
    assert np.mean(v**4) / np.mean(v**2) ** 2 == pytest.approx(3.0, abs=0.05)  # Gaussian
    assert np.mean(velocity[:, 0] ** 2) == pytest.approx(1.0, abs=0.02)  # equipartition


def test_positions_are_jiggled_off_the_lattice():
    position, _, box = random_gas(400, 0.3, 1.0, R, M, 2, "periodic", seed=1)
    dx = position[:, None, :] - position[None, :, :]
    dx -= box * np.rint(dx / box)
    r = np.sqrt((dx * dx).sum(axis=-1))
    np.fill_diagonal(r, np.inf)
    nearest = r.min(axis=1)
    assert nearest.std() > 0.01 * nearest.mean()  # a perfect lattice would give std = 0


def test_the_box_follows_from_phi_and_a_given_box_must_agree():
    n, phi = 500, 0.25
    _, _, box = random_gas(n, phi, 1.0, R, M, 3, "periodic", seed=0)
    assert box == pytest.approx(cubic_box(n, R, 3, phi))
    assert n * SPHERE_VOLUME[3] * R**3 / np.prod(box) == pytest.approx(phi, rel=1e-14)
    given = np.array([30.0, 15.0])
    phi_given = n * math.pi * R**2 / 450.0
    position, _, box = random_gas(n, phi_given, 1.0, R, M, 2, "walls", given, seed=0)
    assert box.tolist() == [30.0, 15.0]
    assert np.all(position + R <= given)
    with pytest.raises(SceneError) as info:
        random_gas(n, phi_given * (1 + 1e-6), 1.0, R, M, 2, "walls", given)
    assert info.value.path == "particles.generate.packing_fraction"
    random_gas(n, phi_given * (1 + 1e-11), 1.0, R, M, 2, "walls", given)  # within 1e-9


@pytest.mark.parametrize("dimension, phi", [(1, 0.999), (2, 0.91), (3, 0.75)])
def test_impossible_packing_fractions_are_refused(dimension, phi):
    if dimension == 1:
        random_gas(1000, phi, 1.0, R, M, 1, "periodic")  # any φ < 1 fits a 1D lattice
        phi = 1.0
    with pytest.raises(SceneError) as info:
        random_gas(1000, phi, 1.0, R, M, dimension, "periodic")
    assert info.value.path == "particles.generate.packing_fraction"
    assert info.value.value == phi


def test_refusal_reports_the_highest_packing_fraction_that_fits():
    with pytest.raises(SceneError) as info:
        random_gas(1000, 0.7, 1.0, R, M, 3, "periodic")
    limit = float(info.value.expected.split("at most about ")[1].split()[0])
    assert 0.5 < limit < 0.7
    random_gas(1000, 0.99 * limit, 1.0, R, M, 3, "periodic")
    with pytest.raises(SceneError):
        random_gas(1000, 1.01 * limit, 1.0, R, M, 3, "periodic")


def test_seed_makes_gases_reproducible():
    one = random_gas(300, 0.4, 1.0, R, M, 2, "walls", seed=5)
    two = random_gas(300, 0.4, 1.0, R, M, 2, "walls", seed=5)
    other = random_gas(300, 0.4, 1.0, R, M, 2, "walls", seed=6)
    assert all(np.array_equal(a, b) for a, b in zip(one, two, strict=True))
    assert not np.array_equal(one[0], other[0]) and not np.array_equal(one[1], other[1])


def test_zero_temperature_and_single_particles():
    _, velocity, _ = random_gas(50, 0.3, 0.0, R, M, 2, "periodic")
    assert np.all(velocity == 0.0)
    position, velocity, _ = random_gas(1, 0.1, 0.0, R, M, 3, "walls")
    assert position.shape == (1, 3) and np.all(velocity == 0.0)
    with pytest.raises(SceneError) as info:
        random_gas(1, 0.1, 1.0, R, M, 3, "walls")
    assert info.value.path == "particles.generate.n"


def test_mass_enters_the_temperature():
    _, velocity, _ = random_gas(1000, 0.3, 1.5, R, 4.0, 2, "periodic")
    assert temperature(velocity, mass=4.0) == pytest.approx(1.5, rel=1e-12)


def test_melt_hook_runs_before_the_final_rescale():
    calls = []

    def melt(position, velocity, radius, mass, box_size):
        calls.append((position.shape, radius.shape, mass.shape, box_size.shape))
        return position, 3.0 * velocity + 0.25  # heats the gas and gives it momentum

    position, velocity, box = random_gas(200, 0.3, 1.0, R, M, 2, "periodic", seed=1, melt=melt)
    assert calls == [((200, 2), (200,), (200,), (2,))]
    assert np.max(np.abs(total_momentum(velocity))) < 1e-12
    assert temperature(velocity) == pytest.approx(1.0, rel=1e-12)


def test_morton_order_follows_the_z_curve():
    # the four quadrants of a square in Z order: (lo, lo), (hi, lo), (lo, hi), (hi, hi)
    p = np.array([[0.1, 0.1], [0.9, 0.9], [0.1, 0.9], [0.9, 0.1]])
    assert morton_order(p, np.ones(2)).tolist() == [0, 3, 2, 1]
    # in 3D the x bit is the lowest of each triple: octant (x, y, z) has key x + 2y + 4z
    corners = np.array([[x, y, z] for z in (0.2, 0.7) for y in (0.2, 0.7) for x in (0.2, 0.7)])
    rng = np.random.default_rng(3)
    shuffled = rng.permutation(8)
    assert morton_order(corners[shuffled], np.ones(3)).tolist() == np.argsort(shuffled).tolist()


def neighbour_index_gaps(position, box, reach):
    """|i − j| over all pairs closer than ``reach`` (minimum image)."""
    dx = position[:, None, :] - position[None, :, :]
    dx -= box * np.rint(dx / box)
    i, j = np.nonzero(np.triu((dx * dx).sum(axis=-1) < reach * reach, 1))
    return np.abs(i - j)


@pytest.mark.parametrize("dimension", [2, 3])
def test_generated_gases_number_neighbours_close_together(dimension):
    """Morton numbering: spatial neighbours sit near each other in memory (a cache matter)."""
    # N = 2000: lattice (row-major) numbering gives median gaps of 25 (2D) and 120 (3D), the
    # onion order of a cloud 66 and 200, a random one ~600; Morton gives 2.5 and 14
    n, limit = 2000, {2: 8, 3: 40}[dimension]
    position, _, box = random_gas(n, 0.3, 1.0, R, M, dimension, "periodic", seed=2)
    assert np.median(neighbour_index_gaps(position, box, 3 * R)) < limit
    cloud, _ = uniform_sphere(n, 0.1, 1.0, R, M, dimension, seed=2)
    far = np.full(dimension, 1e9)  # an open cloud: no images
    assert np.median(neighbour_index_gaps(cloud, far, 5 * R)) < limit


@pytest.mark.parametrize("argument, value, path", [
    ("box_kind", "open", "box.kind"),
    ("n", 0, "particles.generate.n"),
    ("radius", -1.0, "particles.radius"),
    ("packing_fraction", 1.2, "particles.generate.packing_fraction"),
    ("temperature", -1.0, "particles.generate.temperature"),
])
def test_bad_arguments_are_scene_errors(argument, value, path):
    arguments = dict(n=10, packing_fraction=0.1, temperature=1.0, radius=R, mass=M,
                     dimension=2, box_kind="periodic", box_size=None)
    arguments[argument] = value
    with pytest.raises(SceneError) as info:
        random_gas(**arguments)
    assert info.value.path == path


def test_walls_box_too_small_for_one_sphere():
    box = [0.9, 5.0]
    with pytest.raises(SceneError) as info:
        random_gas(1, packing_fraction(1, R, 2, box), 0.0, R, M, 2, "walls", box_size=box)
    assert info.value.path == "box.size"


def test_the_melt_holds_no_second_copy_of_the_gas():
    """``random_gas`` hands its arrays over to ``engine_melt``, which frees them once its system
    has copied them: the melt's peak (numpy allocations, traced) is its own system and engine
    plus the radius and mass arrays, not another 2d doubles per sphere on top (measured at
    N = 2·10^4, η = 0.5: 5 bytes per sphere above the engine's footprint; 53 before)."""
    import tracemalloc
    from hsim.engine.fast import FastEngine
    from hsim.engine.system import System
    from hsim.generate import engine_melt
    from hsim.resolvers import Elastic
    n = 20_000
    from hsim.engine.order import system_order
    # compile first: the melt's kernels, and the fast engine's sort (from SORT_MIN spheres on)
    random_gas(500, 0.5, 1.0, 0.5, 1.0, 3, "periodic", seed=1, melt=engine_melt(3, "periodic", 2))
    system_order(System.from_particles(3, "periodic", [4.0] * 3, np.ones((2, 3)), np.ones((2, 3)),
                                       np.full(2, 0.5), np.ones(2)))
    tracemalloc.start()
    try:
        x, v, box = random_gas(n, 0.5, 1.0, 0.5, 1.0, 3, "periodic", seed=1,
                               melt=engine_melt(3, "periodic", 2))
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        system = System.from_particles(3, "periodic", box, x, v, np.full(n, 0.5), np.ones(n))
        engine = FastEngine(system, Elastic())
        footprint = tracemalloc.get_traced_memory()[0] - base  # the engine's and its system's
    finally:
        tracemalloc.stop()
    assert engine.s is system
    extra = (peak - footprint) / n
    assert extra < 30.0, f"{extra:.1f} bytes per sphere above the engine's own footprint"
