"""Spatial order of the fast engine's rows (hsim.engine.order): the Morton keys, permuting a
system, and that sorting (at the start and again at syncs) changes no event, no output and no
resumed history: everything that leaves the engine is by particle id."""
import numpy as np
import pytest

import hsim
from hsim.engine import order
from hsim.engine.events import COUNTER_NAMES
from hsim.engine.order import morton_order, system_order
from hsim.engine.system import System


@pytest.fixture
def sort_always(monkeypatch):
    """Sort every system, and again at every sync after ``RESORT`` collisions per particle."""
    def set_(resort=2.0):
        monkeypatch.setattr(order, "SORT_MIN", 0)
        monkeypatch.setattr(order, "RESORT", resort)
    return set_


def never_sort(monkeypatch):
    monkeypatch.setattr(order, "SORT_MIN", 10 ** 12)


def shuffled(make_gas, dim, box, model, n, seed=4, **kw):
    """A generated gas (already in Morton order) given as explicit arrays in random order."""
    base = hsim.Simulation(make_gas(dim, box, model, n=n, seed=seed))
    st = base.state
    p = np.random.default_rng(seed).permutation(n)
    scene = make_gas(dim, box, model, n=n, seed=seed, **kw)
    scene["box"] = {"kind": box, "size": base.system.L.tolist()}
    if box == "walls":
        scene["box"]["e"] = 1.0
    scene["particles"] = {"position": st["position"][p].tolist(),
                          "velocity": st["velocity"][p].tolist(), "radius": 0.5, "mass": 1.0}
    return scene


def test_morton_order_wraps_periodic_positions_and_follows_the_z_curve():
    rng = np.random.default_rng(1)
    for d in (1, 2, 3):
        box = np.full(d, 7.5)
        p = rng.random((500, d)) * box
        shifted = p + box * rng.integers(-2, 3, size=p.shape)
        assert np.array_equal(morton_order(shifted, box, periodic=True), morton_order(p, box))
    corners = np.array([[0.1, 0.1], [0.9, 0.9], [0.1, 0.9], [0.9, 0.1]])
    assert morton_order(corners, np.ones(2)).tolist() == [0, 3, 2, 1]  # x is the lowest bit


def test_permute_moves_every_row_of_the_system_together():
    rng = np.random.default_rng(2)
    n = 50
    s = System.from_particles(3, "periodic", [20.0] * 3, rng.random((n, 3)) * 20,
                              rng.normal(size=(n, 3)), rng.uniform(0.2, 0.5, n),
                              rng.uniform(1, 2, n), spin=rng.normal(size=(n, 3)))
    s.enable_collapse(1)
    s.tloc[:] = rng.random(n)
    s.ncoll[:] = rng.integers(0, 100, n)
    s.cstate[:] = rng.random(s.cstate.shape)
    s.cint[:] = rng.integers(0, 9, s.cint.shape)
    before = {name: getattr(s, name).copy() for name in (
        "pos", "vel", "tloc", "rad", "mass", "anchor", "reach", "skin", "ncoll", "ids", "spin",
        "cstate", "cint")}
    views = (s.pos, s.vel, s.tloc, s.rad, s.anchor, s.reach)
    rows = rng.permutation(n)
    s.permute(rows)
    for name, a in before.items():
        assert np.array_equal(getattr(s, name), a[rows]), name
    assert all(v is w for v, w in zip(views, (s.pos, s.vel, s.tloc, s.rad, s.anchor, s.reach)))
    assert not s.identity_order
    s.permute(np.argsort(s.ids))
    assert s.identity_order and np.array_equal(s.pos, before["pos"])


CASES = [(3, "periodic", "restitution"), (2, "walls", "elastic"), (3, "walls", "restitution"),
         (2, "periodic", "elastic")]


@pytest.mark.parametrize("dim, box, model", CASES, ids=["-".join(map(str, c)) for c in CASES])
def test_sorted_rows_take_the_same_events_bit_for_bit(make_gas, monkeypatch, sort_always, dim,
                                                      box, model):
    """A gas given in random order, run as given and with its rows sorted at the start and at
    every run end (light syncs, every 2 collisions per particle): the same collision log, state,
    counters and accumulators, bit for bit."""
    scene = shuffled(make_gas, dim, box, model, n=300, e=0.9)
    runs = {}
    for name in ("as given", "sorted"):
        if name == "sorted":
            sort_always(2.0)
        else:
            never_sort(monkeypatch)
        sim = hsim.Simulation(scene, log_capacity=6000)
        for _ in range(12):
            assert sim.run(events=500) == "max_events"
        runs[name] = sim
    a, b = runs["as given"], runs["sorted"]
    assert a.system.identity_order and not b.system.identity_order
    assert b.engine.sorted_at >= 0.75 * b.diagnostics()["collisions"]  # sorted late in the run
    assert a.collision_log == b.collision_log
    assert len(a.collision_log) == a.diagnostics()["collisions"] > 4000
    for key in ("position", "velocity", "radius", "collisions", "id"):
        assert np.array_equal(a.state[key], b.state[key]), key
    # all but the stale pops: when a partner's re-prediction finds the same pair at the same
    # time, the pair has two entries of one time, one of them stale, and the lower row pops first
    keep = [k for k, name in enumerate(COUNTER_NAMES) if name != "stale_events"]
    assert np.array_equal(a.system.counters[keep], b.system.counters[keep])
    assert np.array_equal(a.system.accum, b.system.accum)


def test_rough_spheres_with_spin_take_the_same_events_sorted(monkeypatch, sort_always):
    from test_rough import rough_scene
    scene = rough_scene(3, {"model": "rough", "e": 0.9, "e_t": 0.5}, n=300)
    runs = []
    for sort in (False, True):
        sort_always(2.0) if sort else never_sort(monkeypatch)
        sim = hsim.Simulation(scene, log_capacity=4000)
        for _ in range(8):
            sim.run(events=500)
        runs.append(sim)
    a, b = runs
    assert not b.system.identity_order  # sorted again after the particles moved
    assert a.collision_log == b.collision_log
    assert np.array_equal(a.system.spin[np.argsort(a.ids)], b.system.spin[np.argsort(b.ids)])
    assert np.array_equal(a.state["velocity"], b.state["velocity"])
    assert a.summary()["energy_dissipated"] == b.summary()["energy_dissipated"]


def test_a_collapse_report_names_particles_by_id(monkeypatch, sort_always):
    """A collapsing gas sorted or not: the same report (trigger, partner, particles by id)."""
    scene = {"dimension": 2, "box": {"kind": "periodic"},
             "particles": {"generate": {"n": 200, "packing_fraction": 0.4, "temperature": 1.0,
                                        "seed": 7}, "radius": 0.5, "mass": 1.0},
             "collisions": {"model": "restitution", "e": 0.3}, "run": {"until": 1e9}}
    reports = []
    for sort in (False, True):
        sort_always(2.0) if sort else never_sort(monkeypatch)
        sim = hsim.Simulation(scene)
        rows = np.random.default_rng(0).permutation(sim.system.n)
        if sort:  # the generated gas is in Morton order already: shuffle its rows first
            sim.system.permute(rows)
            sim.engine.rebuild()
        status = None
        for _ in range(200):
            status = sim.run(events=2000)
            if status == "collapsed":
                break
        assert status == "collapsed"
        reports.append(sim.collapse_report)
    assert reports[0] == reports[1]
    assert len(reports[0]["particles"]) >= 2


def test_a_resumed_run_keeps_the_engine_order(make_gas, sort_always, tmp_path):
    """Frames and checkpoints while rows are sorted again and again: cut at t = 2 and resumed
    from the checkpoint, the run ends in the bits of the uninterrupted one, in the same order."""
    sort_always(1.0)
    scene = shuffled(make_gas, 2, "periodic", "restitution", n=200, e=0.9)
    scene["run"] = {"until": 4.0}
    scene["output"] = {"path": str(tmp_path / "whole.h5"), "every": 0.5, "checkpoint_every": 1.0}
    whole = hsim.Simulation(scene)
    whole.attach_output()
    assert whole.run(until=4.0) == "completed"
    whole.close()
    first = hsim.Simulation(scene)
    first.attach_output(tmp_path / "first.h5")
    first.run(until=2.0)
    first.close()
    ckpt_rows = first.checkpoint()["per_particle"]["engine_row"]
    assert np.array_equal(first.ids[ckpt_rows], np.arange(first.system.n))
    resumed = hsim.Simulation.from_checkpoint(tmp_path / "first.h5")
    assert np.array_equal(resumed.ids, first.ids) and not resumed.system.identity_order
    resumed.attach_output(tmp_path / "first.h5", resume=True)
    assert resumed.run(until=4.0) == "completed"
    resumed.close()
    assert np.array_equal(resumed.ids, whole.ids)
    for key in ("position", "velocity", "collisions"):
        assert np.array_equal(resumed.state[key], whole.state[key]), key
    assert np.array_equal(resumed.system.accum, whole.system.accum)
    assert np.array_equal(resumed.system.counters, whole.system.counters)  # stale pops too
    from hsim.io import read_trajectory
    a, b = read_trajectory(tmp_path / "whole.h5"), read_trajectory(tmp_path / "first.h5")
    for key in ("time", "position", "velocity"):
        assert np.array_equal(a[key], b[key]), key
    # frames are by id: the last one is the final state
    assert np.array_equal(a["position"][-1], whole.state["position"])
    assert np.array_equal(a["velocity"][-1], whole.state["velocity"])
    from hsim.io import read_header
    assert np.array_equal(read_header(tmp_path / "whole.h5")["id"], np.arange(200))


def test_checkpoints_without_an_engine_order_load_by_id_and_bad_ones_are_refused(
        make_gas, sort_always, tmp_path):
    from hsim.io.checkpoint import save_checkpoint
    sort_always(1.0)
    sim = hsim.Simulation(shuffled(make_gas, 3, "periodic", "elastic", n=100))
    sim.run(events=300)
    ckpt = sim.checkpoint()
    old = {**ckpt, "per_particle": dict(ckpt["per_particle"])}
    del old["per_particle"]["engine_row"]  # as checkpoints written before rows were sorted
    save_checkpoint(tmp_path / "old.ckpt", old)
    loaded = hsim.Simulation.from_checkpoint(tmp_path / "old.ckpt")
    assert loaded.system.identity_order
    assert np.array_equal(loaded.state["position"], sim.state["position"])
    bad = {**ckpt, "per_particle": dict(ckpt["per_particle"])}
    bad["per_particle"]["engine_row"] = np.zeros(100, np.int64)
    save_checkpoint(tmp_path / "bad.ckpt", bad)
    with pytest.raises(ValueError, match=r"per_particle/engine_row: .* a permutation of 0\.\.99"):
        hsim.Simulation.from_checkpoint(tmp_path / "bad.ckpt")


def test_the_fast_engine_sorts_large_systems_by_default(make_gas):
    """From SORT_MIN particles on, rows start in Morton order; a generated gas already is."""
    n = order.SORT_MIN + 500
    sim = hsim.Simulation(shuffled(make_gas, 3, "periodic", "elastic", n=n, seed=2))
    assert not sim.system.identity_order
    assert np.array_equal(system_order(sim.system), np.arange(n))
    assert np.array_equal(sim.state["id"], np.arange(n))
    generated = hsim.Simulation(make_gas(3, "periodic", n=n, seed=2))
    assert generated.system.identity_order
    small = hsim.Simulation(shuffled(make_gas, 3, "periodic", "elastic", n=200, seed=2))
    assert small.system.identity_order


def test_a_self_gravitating_cloud_takes_the_same_steps_sorted(configs, monkeypatch,
                                                             sort_always):
    """Kicks act on rows: a cold collapse given in random order, sorted (and sorted again) or
    not, ends in the same positions and velocities, collisions and energy error."""
    scene = hsim.Simulation.from_yaml(configs / "cold_collapse.yaml").scene.model_dump()
    base = hsim.Simulation(scene)
    st = base.state
    p = np.random.default_rng(1).permutation(base.system.n)
    scene["particles"] = {"position": st["position"][p].tolist(),
                          "velocity": st["velocity"][p].tolist(), "radius": 0.03,
                          "mass": 0.0005}
    scene["output"] = None
    runs = []
    for sort in (False, True):
        sort_always(2.0) if sort else never_sort(monkeypatch)
        sim = hsim.Simulation(scene)
        for k in range(6):
            sim.run(until=0.1 * (k + 1))
        runs.append(sim)
    a, b = runs
    assert a.system.identity_order and not b.system.identity_order
    assert a.summary()["collisions"] == b.summary()["collisions"] > 100
    for key in ("position", "velocity"):
        assert np.array_equal(a.state[key], b.state[key]), key
    assert a.summary()["energy_error"] == b.summary()["energy_error"]
