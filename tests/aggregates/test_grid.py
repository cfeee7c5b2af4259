"""The cell grid of bodies (hsim/aggregates/grid.py) against the all-pairs search.

Both broad phases must resolve the same contacts, between the same bodies, in the same order and
at the same times; they differ only in the round-off of the free flights (the grid re-predicts a
body when it leaves its skin and advances bodies only where the narrow phase or a contact needs
them, the all-pairs search re-predicts at periodic-image refreshes and advances the body at
every re-prediction), so times and states agree to round-off amplified by the
collisions in between, not bit for bit.
"""
import dataclasses
import math

import numpy as np
import pytest

from hsim import Simulation
from hsim.aggregates import grid
from hsim.aggregates.bodies import CELLS_FROM, QUEUE_ARRAYS

from hsim.aggregates.bodies import BodyArrays

from test_aggregate_engine import _cloud, _lattice_gas

STICK = {"model": "stick"}
BOUNCE = {"model": "aggregate_bounce", "e": 0.7, "e_t": 0.3}


# what may differ between a run and its resumption: scratch, the order of the cells' lists (a
# restored grid files its bodies in index order) and the log (it starts with the run)
UNORDERED = ("cand_j", "cand_tb", "cand_d", "report", "chead", "cnext", "cprev", "crow",
             "elog", "elog_n") + QUEUE_ARRAYS  # the queue is filed afresh from ev_t


def _gas(dim, n, phi, collisions, broad_phase, seed=3, log=100_000, **options):
    pos, vel, side = _lattice_gas(dim, n, phi, seed)
    return Simulation(dict(
        dimension=dim, box={"kind": "periodic", "size": [side] * dim},
        particles={"position": pos.tolist(), "velocity": vel.tolist(), "radius": 0.5},
        collisions=collisions, run={"until": 100.0}), observe_every=10.0,
        broad_phase=broad_phase, contact_log=log, **options)


def _history(sim):
    t, i, j = sim.engine.contact_log()
    return t, np.minimum(i, j), np.maximum(i, j)


def _assert_same_history(a, b, t_tol, x_tol):
    ta, ia, ja = _history(a)
    tb, ib, jb = _history(b)
    assert len(ta) == len(tb) > 0
    assert np.array_equal(ia, ib) and np.array_equal(ja, jb)  # the same pairs, in order
    assert np.max(np.abs(ta - tb)) < t_tol, np.max(np.abs(ta - tb))
    da, db = a.diagnostics(), b.diagnostics()
    for k in ("contacts", "merges", "bounces", "n_bodies", "largest_cluster"):
        assert da[k] == db[k], k
    assert np.array_equal(a.state["body"], b.state["body"])
    assert np.abs(a.state["position"] - b.state["position"]).max() < x_tol
    assert np.abs(a.state["velocity"] - b.state["velocity"]).max() < x_tol
    assert math.isclose(da["energy_dissipated"], db["energy_dissipated"], rel_tol=1e-9,
                        abs_tol=1e-12)


# tolerances: the largest differences seen on these scenes were 2e-11 (times) and 3e-10
# (positions and velocities, the 300-monomer stick gas at t = 20); the bounds leave 50x room
SCENES = {
    "3d_stick_dilute": (3, 300, 0.004, STICK, 20.0),
    "3d_stick_grows": (3, 600, 0.01, STICK, 30.0),
    "2d_stick": (2, 400, 0.05, STICK, 15.0),
    "2d_bounce_rough": (2, 200, 0.1, BOUNCE, 5.0),
    "3d_bounce": (3, 300, 0.05, {"model": "aggregate_bounce", "e": 0.9}, 5.0),
}


@pytest.mark.parametrize("name", sorted(SCENES))
def test_cells_give_the_all_pairs_history(name):
    dim, n, phi, coll, until = SCENES[name]
    ref = _gas(dim, n, phi, coll, "all_pairs")
    sim = _gas(dim, n, phi, coll, "cells")
    assert ref.engine.a.gi[grid.G_ON] == 0 and sim.engine.a.gi[grid.G_ON] == 1
    assert ref.run(until=until) == sim.run(until=until) == "completed"
    _assert_same_history(ref, sim, t_tol=1e-9, x_tol=2e-8)
    d = sim.diagnostics()
    assert d["max_overlap"] < 1e-9 and abs(d["energy_error"]) < 1e-12


def test_grown_aggregates_move_up_the_levels():
    """A body sits at the lowest level whose cells are at least ``2 (ρ + s)`` wide: after
    growth the aggregates fill levels above the monomers'."""
    dim, n, phi, coll, until = SCENES["3d_stick_grows"]
    sim = _gas(dim, n, phi, coll, "cells")
    sim.run(until=until)
    a = sim.engine.a
    live = np.flatnonzero(a.alive)
    s = a.gf[grid.G_SKIN]
    assert a.rho[live].max() > 2.0 and len(set(a.clev[live].tolist())) >= 2
    for i in live:
        lev = a.clev[i]
        need = 2.0 * (a.rho[i] + s)
        assert lev == a.gi[grid.G_LEVELS] - 1 or grid.min_edge(lev, dim, a.gf) >= need
        assert lev == 0 or grid.min_edge(lev - 1, dim, a.gf) < need
    counts = [a.gi[4 + 5 * lev + 4] for lev in range(a.gi[grid.G_LEVELS])]
    assert sum(counts) == len(live)


def test_cells_with_gravity_give_the_all_pairs_history():
    """An open cloud collapsing under self-gravity: every kick re-predicts through a grid
    laid over the bodies afresh."""
    sims = [_cloud(40, 1, spin=0.1, sigma=0.05) for _ in range(2)]
    ref, sim = (Simulation(s.engine.scene, broad_phase=bp, contact_log=10_000)
                for s, bp in zip(sims, ("all_pairs", "cells")))
    assert ref.run(until=2.0) == sim.run(until=2.0) == "completed"
    assert sim.diagnostics()["gravity_kicks"] == 100
    _assert_same_history(ref, sim, t_tol=1e-9, x_tol=1e-8)


def test_cells_in_an_open_box_give_the_all_pairs_history():
    """An open box without gravity: the grid lies over the start and the bodies that fly out
    of it are clamped into its edge cells."""
    pos, vel, side = _lattice_gas(3, 400, 0.02, 5)
    scene = dict(dimension=3, box={"kind": "open"},
                 particles={"position": pos.tolist(), "velocity": vel.tolist(), "radius": 0.5},
                 collisions={"model": "stick", "stick_below": 1.5, "e": 0.8},
                 run={"until": 40.0})
    ref, sim = (Simulation(scene, broad_phase=bp, contact_log=10_000)
                for bp in ("all_pairs", "cells"))
    assert ref.run(until=40.0) == sim.run(until=40.0) == "completed"
    assert sim.diagnostics()["bounces"] > 0 and sim.diagnostics()["merges"] > 0
    x = sim.state["position"]
    assert np.any(x < 0.0) and np.any(x > side)  # bodies left the grid's region
    _assert_same_history(ref, sim, t_tol=1e-9, x_tol=2e-8)


def test_broad_phase_by_size_and_by_checkpoint(tmp_path):
    """``broad_phase=None`` predicts over all pairs below CELLS_FROM spheres (the regression
    scenes), through cells from it; a checkpoint resumes with the grid it was written with,
    bit for bit."""
    assert _gas(3, 300, 0.004, STICK, None).engine.a.gi[grid.G_ON] == 0
    assert _gas(3, CELLS_FROM, 0.004, STICK, None).engine.a.gi[grid.G_ON] == 1
    whole = _gas(3, 300, 0.004, STICK, "cells", log=0)
    whole.run(until=40.0)
    part = _gas(3, 300, 0.004, STICK, "cells", log=0)
    part.run(until=20.0)
    path = tmp_path / "grid.ckpt"
    part.save_checkpoint(path)
    resumed = Simulation.from_checkpoint(path)
    assert resumed.engine.a.gi[grid.G_ON] == 1
    assert resumed.run(until=40.0) == "completed"
    assert whole.diagnostics()["merges"] > part.diagnostics()["merges"] > 0
    assert whole.time == resumed.time
    for f in dataclasses.fields(BodyArrays):
        if f.name not in UNORDERED:
            assert np.array_equal(getattr(whole.engine.a, f.name),
                                  getattr(resumed.engine.a, f.name)), f.name


def test_bad_grid_options_name_the_option():
    with pytest.raises(ValueError, match=r"broad_phase: got 'tree'"):
        _gas(3, 20, 0.004, STICK, "tree")
    with pytest.raises(ValueError, match=r"cell_skin: got -1"):
        _gas(3, 20, 0.004, STICK, "cells", cell_skin=-1.0)


def test_radius_of_gyration_of_the_bodies():
    """``bodies['radius_of_gyration']`` is that of the member centres about the centre of mass
    (equal masses: ``R_g² = Σ |x_k − X|²/N``), 0 for monomers."""
    sim = _gas(3, 600, 0.01, STICK, "cells")
    sim.run(until=20.0)
    b = sim.bodies
    pos, owner = sim.state["position"], sim.state["body"]
    big = np.flatnonzero(b["n_members"] > 1)
    assert len(big) > 10
    for r in big:
        x = pos[owner == b["id"][r]]
        d = x - b["position"][r]
        side = sim.engine.a.box
        d -= side * np.round(d / side)  # the members' minimum images about the centre
        assert math.isclose(b["radius_of_gyration"][r], math.sqrt((d * d).sum(axis=1).mean()),
                            rel_tol=1e-9)
    assert np.all(b["radius_of_gyration"][b["n_members"] == 1] == 0.0)


def test_a_pair_opening_after_the_partners_next_event_is_left_to_the_partner():
    """The grid's broad phase (module docstring of hsim/aggregates/engine.py) hands a pair of
    bounding spheres to the narrow phase only if it opens before ``tj``, the time by which the
    partner is re-predicted anyway: a monomer at rest and a dimer (``ρ = 1``) 10 away coming at
    unit speed open their window at ``10 − 1.5 = 8.5``."""
    from hsim.aggregates import engine as E
    from hsim.boundary import OPEN
    X = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    V = np.array([[0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    rho = np.array([0.5, 1.0])
    tloc = np.zeros(2)
    cnt = np.array([1, 2])
    box = np.ones(3)
    found = []
    for tj in (8.4, 8.6, np.inf):
        cand_j = np.full(2, -1)
        cand_tb = np.zeros(2)
        cand_d = np.zeros((2, 3))
        best, code, _, _, nc = E._pair(0, 1, 0.0, 0.0, 0.0, 0.0, X, V, rho, tloc, cnt, box, 3,
                                       OPEN, np.inf, E.NO_EVENT, -1, -1, 0, cand_j, cand_tb,
                                       cand_d, tj)
        assert best == np.inf and code == E.NO_EVENT  # a dimer: nothing decided here
        found.append((nc, cand_j[0], cand_tb[0]))
    assert found[0][0] == 0
    for nc, j, tb in found[1:]:
        assert nc == 1 and j == 1 and math.isclose(tb, 8.5, rel_tol=1e-15)


def _polydisperse(kind, seed=7):
    """1000 spheres, every one a body of its own, placed at random without overlap in a box of
    side 120 at unit temperature: 900 of radii in [0.3, 2] at the grid's level 0 (cells 12
    wide: 1000 bodies get 10 per axis), 70 of radii in [5.5, 9] at level 1 and 30 in
    [11, 14] at level 2 (the periodic box needs sides above 8 times the largest radius)."""
    rng = np.random.default_rng(seed)
    side = 120.0
    rad = np.concatenate([rng.uniform(0.3, 2.0, 900), rng.uniform(5.5, 9.0, 70),
                          rng.uniform(11.0, 14.0, 30)])[::-1]
    n = len(rad)
    pos = np.zeros((n, 3))
    for k in range(n):
        while True:
            x = rng.uniform(rad[k], side - rad[k], 3)
            d = pos[:k] - x
            if kind == "periodic":
                d -= side * np.round(d / side)
            if k == 0 or np.all(np.sum(d * d, axis=1) > (rad[:k] + rad[k]) ** 2):
                pos[k] = x
                break
    vel = rng.normal(0.0, 1.0, (n, 3))
    box = {"kind": "periodic", "size": [side] * 3} if kind == "periodic" else {"kind": "open"}
    return Simulation(dict(
        dimension=3, box=box, collisions=STICK, run={"until": 1.0},
        particles={"position": pos.tolist(), "velocity": vel.tolist(), "radius": rad.tolist()}),
        broad_phase="cells", cell_skin=1.5)


@pytest.mark.parametrize("kind", ["periodic", "open"])
def test_the_grids_query_finds_every_contact_before_a_refresh(kind):
    """The grid's broad phase looks at level ``ℓ`` only within ``ρ_i + s + M_ℓ + s`` of the
    anchor (``M_ℓ`` the level's bound of the radii) and skips cells whose box lies farther
    (hsim/aggregates/grid.py): with every body anchored a skin ahead, each body's first contact
    over all pairs that comes before either body leaves its skin (``2s/|V|``) must be the
    grid's event too, the same pair at the same time, over radii spread across the levels."""
    from hsim.aggregates import engine as E
    sim = _polydisperse(kind)
    a = sim.engine.a
    assert {int(v) for v in a.clev[a.alive != 0]} == {0, 1, 2}
    for i in np.flatnonzero(a.alive):  # the sweep anchored some partners at their centres
        assert a.gf[grid.G_RHO + a.clev[i]] >= a.rho[i]
    args = a.predict_args()
    nq = len(a.queue_args())
    pred = list(args[:27]) + list(args[27 + nq:])  # no queue arrays
    live = np.flatnonzero(a.alive)
    for i in live:
        E.predict_cells(i, 0.0, *pred)
    t_grid, c_grid = a.ev_t.copy(), a.ev_code.copy()
    s = a.gf[grid.G_SKIN]
    leave = 2.0 * E.SKIN_USE * s / np.linalg.norm(a.V, axis=1)
    checked = 0
    for i in live:
        E.predict(i, 0.0, *pred[:27])
        j = a.ev_code[i]
        if j >= 0 and a.ev_t[i] < min(leave[i], leave[j]):
            assert c_grid[i] == j and t_grid[i] == a.ev_t[i], (i, j)
            checked += 1
        assert t_grid[i] >= a.ev_t[i] or c_grid[i] < 0  # never a contact all pairs has not
    assert checked >= 10


def test_a_cells_gap_bounds_the_distance_to_what_it_holds():
    """``cell_gap`` (hsim/aggregates/grid.py) is at most the distance from ``x`` to every point
    filed in the cell: to the point's image in that (unwrapped) cell for a periodic level, to
    the point itself in an open level, whose edge cells hold the points clamped into them."""
    from hsim.aggregates.engine import G_SKIN
    from hsim.boundary import OPEN, PERIODIC
    rng = np.random.default_rng(11)
    for bc in (PERIODIC, OPEN):
        box = np.array([30.0, 30.0, 30.0])
        X = rng.uniform(0.0, 30.0, (400, 3))
        gi = np.zeros(grid.NGI, dtype=np.int64)
        gf = np.zeros(grid.NGF)
        gf[G_SKIN] = 0.7
        grid.layout(X, np.ones(400, dtype=np.int64), 0.5, 3, bc, box, gi, gf, 10_000)
        pts = X if bc == PERIODIC else rng.uniform(-10.0, 40.0, (400, 3))  # some outside
        for lev in range(gi[grid.G_LEVELS]):
            for k in range(3):
                n = gi[4 + 5 * lev + k]
                for y in pts[:100, k]:
                    c = grid.cell_coord(y, k, lev, gi, gf, bc)
                    for x in rng.uniform(-5.0, 35.0, 20):
                        images = (c - n, c, c + n) if bc == PERIODIC else (c,)
                        for cu in images:
                            yi = y + (cu - c) // n * box[k] if bc == PERIODIC else y
                            g = grid.cell_gap(x, cu, k, lev, False, gi, gf, bc)
                            assert g <= abs(x - yi), (bc, lev, k, x, y, cu)
                            assert grid.cell_gap(x, cu, k, lev, True, gi, gf, bc) == 0.0


def _assert_rows_are_the_lists(a):
    """Every cell's row in ``crow`` (hsim/aggregates/grid.py) holds its count and, while that
    fits the row, the cell's list in its order; returns the fullest cell's count."""
    most = 0
    for c in range(len(a.chead)):
        members = []
        j = a.chead[c]
        while j >= 0:
            members.append(int(j))
            j = a.cnext[j]
        r = grid.ROW * c
        assert a.crow[r] == len(members), c
        if len(members) < grid.ROW:
            assert a.crow[r + 1:r + 1 + len(members)].tolist() == members, c
        most = max(most, len(members))
    return most


def test_cells_fuller_than_their_rows_give_the_all_pairs_history():
    """A skin wide enough that cells hold more bodies than their rows: those cells are walked
    through their lists, and the contacts are all pairs' still; every row matches its list."""
    dim, n, phi, coll, until = SCENES["3d_stick_grows"]
    ref = _gas(dim, n, phi, coll, "all_pairs")
    sim = _gas(dim, n, phi, coll, "cells", cell_skin=5.0)
    assert _assert_rows_are_the_lists(sim.engine.a) >= grid.ROW  # some rows overflow
    assert ref.run(until=until) == sim.run(until=until) == "completed"
    _assert_same_history(ref, sim, t_tol=1e-9, x_tol=2e-8)
    assert _assert_rows_are_the_lists(sim.engine.a) >= grid.ROW


def test_rows_follow_the_lists_through_a_run():
    """Filing and unfiling keep each row equal to its cell's list (the order the query visits
    the bodies in), at the default skin."""
    dim, n, phi, coll, until = SCENES["3d_stick_grows"]
    sim = _gas(dim, n, phi, coll, "cells")
    for t in (10.0, 20.0, until):
        sim.run(until=t)
        _assert_rows_are_the_lists(sim.engine.a)
    assert sim.diagnostics()["merges"] > 0
