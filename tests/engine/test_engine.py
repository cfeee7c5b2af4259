"""The fast engine under round-off stress, against exact answers and the reference engine."""
import numpy as np
import pytest

from hsim.engine.events import COLLISIONS, INVALID
from hsim.engine.fast import FastEngine
from hsim.engine.reference import ReferenceEngine
from hsim.engine.system import System
from hsim.resolvers import Elastic, Restitution
from hsim.diagnostics import kinetic_energy, momentum


def gas(n, dim, phi, seed=1):
    from hsim.generate import random_gas
    x, v, box = random_gas(n, phi, 1.0, 0.5, 1.0, dim, "periodic", seed=seed)
    return System.from_particles(dim, "periodic", box, x, v, np.full(n, 0.5), np.ones(n))


def run_collisions(engine, count):
    s = engine.s
    while s.counters[COLLISIONS] < count:
        status = engine.run(np.inf, 10 * s.n)
        assert status != INVALID


def test_million_collisions_conserve_energy_and_momentum():
    s = gas(1000, 3, 0.3)
    e0, p_scale = kinetic_energy(s), np.sum(np.linalg.norm(s.vel, axis=1))
    p0 = momentum(s)
    eng = FastEngine(s, Elastic())
    run_collisions(eng, 1_000_000)
    assert abs(kinetic_energy(s) / e0 - 1) < 1e-11
    assert np.max(np.abs(momentum(s) - p0)) / p_scale < 1e-13
    t = float(s.tloc.max())
    assert eng.max_overlap(s.positions_at(t)) < 1e-12


def test_dense_1d_line_and_touching_start():
    # 400 rods on a ring, every gap exactly zero at the start: all touching, half approaching.
    n = 400
    rng = np.random.default_rng(3)
    x = np.arange(n) * 1.0 + 0.5
    s = System.from_particles(1, "periodic", [float(n)], x[:, None], rng.normal(size=(n, 1)),
                              np.full(n, 0.5), np.ones(n))
    e0 = kinetic_energy(s)
    eng = FastEngine(s, Elastic())
    run_collisions(eng, 200_000)
    assert abs(kinetic_energy(s) / e0 - 1) < 1e-12
    assert eng.max_overlap(s.positions_at(float(s.tloc.max()))) < 1e-12


def test_touching_lattice_3d_runs_without_overlap():
    m = 6  # simple cubic lattice at contact: spacing = diameter = 1
    g = np.stack(np.meshgrid(*[np.arange(m)] * 3, indexing="ij"), -1).reshape(-1, 3) + 0.5
    n = len(g)
    rng = np.random.default_rng(5)
    s = System.from_particles(3, "periodic", [float(m)] * 3, g, rng.normal(size=(n, 3)),
                              np.full(n, 0.5), np.ones(n))
    eng = FastEngine(s, Restitution(0.9))
    run_collisions(eng, 50_000)
    assert eng.max_overlap(s.positions_at(float(s.tloc.max()))) < 1e-12
    assert np.all(np.isfinite(s.vel))


@pytest.mark.parametrize("offset", [1 - 1e-12, 1 - 1e-9, 1 + 1e-12])
def test_grazing_incidence(offset):
    # Sphere 1 comes in along x at impact parameter `offset` (in units of σ = 1).
    x = np.array([[0.0, 0.0, 0.0], [-10.0, offset, 0.0]])
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    s = System.from_particles(3, "open", None, x, v, np.full(2, 0.5), np.ones(2))
    eng = FastEngine(s, Elastic(), log_capacity=4)
    assert eng.run(30.0, 100) != INVALID
    if offset >= 1:
        assert s.counters[COLLISIONS] == 0
        return
    assert s.counters[COLLISIONS] == 1
    (i, j, t), = eng.log
    expected = 10.0 - np.sqrt(1.0 - offset ** 2)
    assert t == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert np.sum(s.vel, axis=0) == pytest.approx([1.0, 0.0, 0.0], abs=1e-15)
    assert kinetic_energy(s) == pytest.approx(0.5, rel=1e-15)


def lattice_gas(spacing, seed):
    """512 unit spheres on a simple cubic lattice of the given spacing in a periodic cube,
    Maxwellian velocities."""
    rng = np.random.default_rng(seed)
    x = (np.stack(np.meshgrid(*[np.arange(8)] * 3, indexing="ij"), -1).reshape(-1, 3) + 0.5)
    x *= spacing
    return System.from_particles(3, "periodic", [8 * spacing] * 3, x, rng.normal(size=x.shape),
                                 np.full(len(x), 0.5), np.ones(len(x)))


def test_neighbour_lists_grown_in_place_keep_every_row():
    s = lattice_gas(1.2, seed=5)
    eng = FastEngine(s, Elastic())
    rows = [eng.nl[i, :eng.nn[i]].copy() for i in range(s.n)]
    old = eng.cap
    assert sum(len(r) for r in rows) > 0
    for _ in range(2):
        eng._grow()
    assert eng.nl.shape == (s.n, eng.cap) and eng.cap > old
    for i, row in enumerate(rows):
        assert np.array_equal(eng.nl[i, :eng.nn[i]], row), i


def test_big_sphere_grows_neighbour_lists_and_matches_reference():
    # One R = 4 disk among R = 0.5 disks: its neighbour list outgrows the initial capacity.
    rng = np.random.default_rng(2)
    L = 30.0
    g = np.stack(np.meshgrid(np.arange(20), np.arange(20), indexing="ij"), -1).reshape(-1, 2)
    x = (g + 0.5) * (L / 20)
    keep = np.linalg.norm(x - L / 2, axis=1) > 5.0
    x = np.vstack([[L / 2, L / 2], x[keep]])
    n = len(x)
    rad = np.full(n, 0.5)
    rad[0] = 4.0
    v = rng.normal(size=(n, 2))
    mass = rad ** 2
    a = System.from_particles(2, "periodic", [L, L], x, v, rad, mass)
    b = System.from_particles(2, "periodic", [L, L], x, v, rad, mass)
    fast = FastEngine(a, Elastic(), log_capacity=3000)
    ref = ReferenceEngine(b, Elastic(), log_capacity=3000)
    fast.run(20.0, 10 ** 7)
    ref.run(20.0, 10 ** 7)
    assert fast.cap > 16
    assert len(fast.log) > 500
    assert fast.log == ref.log
    assert np.array_equal(a.vel, b.vel)


def test_a_run_pops_exactly_its_budget_across_list_growth():
    # Lists cut to their longest row: the first refresh that lengthens one returns GROW, and
    # the engine grows them and goes on. The events popped still add up to the budget.
    from hsim.engine.events import EVENTS, REFRESHES, STALE
    s = lattice_gas(1.3, seed=8)
    eng = FastEngine(s, Elastic())
    m = int(eng.nn.max())
    flat = np.zeros(s.n * m, np.int32)  # owns its data, as _grow's resize needs
    flat[:] = eng.nl[:, :m].ravel()
    eng._nl_flat, eng.nl, eng.cap = flat, flat.reshape(s.n, m), m
    eng.scratch = np.zeros(m + 1, np.int32)
    popped = lambda: int(s.counters[EVENTS] + s.counters[REFRESHES] + s.counters[STALE])
    before = popped()
    eng.run(np.inf, 20 * s.n)
    assert eng.cap > m  # it grew
    assert popped() - before == 20 * s.n
