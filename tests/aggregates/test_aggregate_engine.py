"""The body-level event engine of sticking and bouncing rigid aggregates (hsim.aggregates.engine,
hsim.aggregates.bodies, driven by hsim.Simulation; docs/theory.md §6).

Physics checked: the analytic outcome of a two-monomer stick (centre-of-mass velocity, spin,
inertia, orientation afterwards), conservation of mass, momentum and total (orbital + spin)
angular momentum over gas runs with sticking and with bouncing, energy conservation of e = 1
bounces, no interpenetration of different bodies at any frame, cluster growth, periodic images.
Checkpoints: a run resumed from a checkpoint file or an H5MD trajectory (resume=True) ends bit for
bit as the uninterrupted one. Gravity: momentum and angular momentum of sticking
clouds to 1e-13, the analytic force and torque of a point mass on a dumbbell, the O(dt²) energy
error of an orbit, clouds that stick without overlaps.
"""
import dataclasses
import itertools
import math

import numpy as np
import pytest

from hsim import Simulation
from hsim.aggregates.bodies import QUEUE_ARRAYS, BodyArrays, BodyEngine
from hsim.engine import calendar
from hsim.io.info import aggregate_info
from hsim.scene import load_scene
from hsim.errors import SceneError, SimulationError

TOL = 1e-13


def _pair(b, m2=2.0, model=None):
    """Monomer 0 (mass 1) at the origin moving +x, monomer 1 (mass m2) at (3, b) moving −x."""
    return Simulation(dict(
        dimension=3, box={"kind": "open"},
        particles={"position": [[0, 0, 0], [3, b, 0]], "velocity": [[1, 0, 0], [-1, 0, 0]],
                   "radius": 0.5, "mass": [1.0, m2]},
        collisions=model or {"model": "stick"}, run={"until": 5.0}))


def _lattice_gas(dim, n, phi, seed):
    """``n`` spheres of radius 0.5 at packing fraction ``phi`` on a jittered simple-cubic
    (square) lattice of a periodic box, with unit-temperature Gaussian velocities of zero total
    momentum (built here, so these tests do not compile the sphere engine's melt)."""
    rng = np.random.default_rng(seed)
    vol = n * (math.pi * 0.25 if dim == 2 else math.pi / 6.0) / phi
    side = vol ** (1.0 / dim)
    k = math.ceil(n ** (1.0 / dim))
    a = side / k
    cells = np.stack(np.meshgrid(*[np.arange(k)] * dim, indexing="ij"), -1).reshape(-1, dim)
    cells = cells[rng.permutation(len(cells))[:n]]
    pos = (cells + 0.5) * a + rng.uniform(-1, 1, (n, dim)) * 0.5 * (a - 1.0) * 0.9
    vel = rng.normal(0.0, 1.0, (n, dim))
    vel -= vel.mean(axis=0)
    return pos % side, vel, side


def _gas(dim, n, phi, collisions, seed=3):
    pos, vel, side = _lattice_gas(dim, n, phi, seed)
    return Simulation(dict(
        dimension=dim, box={"kind": "periodic", "size": [side] * dim},
        particles={"position": pos.tolist(), "velocity": vel.tolist(), "radius": 0.5},
        collisions=collisions, run={"until": 100.0}), observe_every=10.0)


def _check_invariants(sim, e_tol=TOL):
    d = sim.diagnostics()
    assert d["momentum_drift"] < TOL, d["momentum_drift"]
    assert d["angular_momentum_error"] < TOL, d["angular_momentum_error"]
    assert abs(d["energy_error"]) < e_tol, d["energy_error"]
    assert d["max_overlap"] < 1e-9, d["max_overlap"]
    b = sim.bodies
    assert b["n_members"].sum() == sim.n  # every sphere in exactly one body
    assert math.isclose(b["mass"].sum(), sim.sphere_mass.sum(), rel_tol=1e-15)
    counts = np.bincount(sim.state["body"], minlength=sim.n)
    assert np.array_equal(counts[b["id"]], b["n_members"])
    return d


@pytest.mark.parametrize("b", [0.0, 0.5])
def test_two_monomers_stick_analytic(b):
    sim = _pair(b)
    assert sim.run(until=5.0) == "completed"
    (m1, m2, r, s, kappa) = (1.0, 2.0, 0.5, 1.0, 0.4)
    M, mu = m1 + m2, m1 * m2 / (m1 + m2)
    body = sim.bodies
    assert sim.n_bodies == 1 and body["n_members"][0] == 2
    np.testing.assert_allclose(body["velocity"][0], [(m1 - m2) / M, 0, 0], atol=1e-15)
    # contact when the centres are s apart: x-gap sqrt(s² − b²), closing at 2
    tc = (3.0 - math.sqrt(s * s - b * b)) / 2.0
    Lz = mu * b * 2.0  # μ (r2 − r1) × (v2 − v1), z-component
    Izz = mu * s * s + kappa * M * r * r
    np.testing.assert_allclose(body["angular_momentum"][0], [0, 0, Lz], atol=1e-15)
    np.testing.assert_allclose(body["spin"][0], [0, 0, Lz / Izz], atol=1e-14)
    assert math.isclose(body["inertia"][0].max(), Izz, rel_tol=1e-14)
    # the dimer axis turned by ω (t − t_c) about z from its direction at contact
    x = sim.state["position"]
    phi = Lz / Izz * (5.0 - tc)
    axis0 = np.array([math.sqrt(s * s - b * b), b, 0.0])
    axis = np.array([axis0[0] * math.cos(phi) - axis0[1] * math.sin(phi),
                     axis0[0] * math.sin(phi) + axis0[1] * math.cos(phi), 0.0])
    np.testing.assert_allclose(x[1] - x[0], axis, atol=1e-13)
    com0 = np.array([m2 * 3.0, m2 * b, 0.0]) / M
    np.testing.assert_allclose(body["position"][0], com0 + 5.0 * body["velocity"][0], atol=1e-14)
    # energy: translational + spin after, the rest dissipated
    ke1 = 0.5 * M * ((m1 - m2) / M) ** 2 + 0.5 * Lz * Lz / Izz
    d = sim.diagnostics()
    assert math.isclose(d["kinetic_energy"], ke1, rel_tol=1e-14)
    assert math.isclose(d["energy_dissipated"], 0.5 * (m1 + m2) - ke1, rel_tol=1e-14)


def test_stick_below_bounces_fast_contacts():
    # approach speed 2 at the contact point: sticks below 3, bounces (e = 1) below 1.5
    slow = _pair(0.0, model={"model": "stick", "stick_below": 3.0, "e": 1.0})
    slow.run(until=5.0)
    fast = _pair(0.0, model={"model": "stick", "stick_below": 1.5, "e": 1.0})
    fast.run(until=5.0)
    assert slow.n_bodies == 1 and slow.summary()["merges"] == 1
    assert fast.n_bodies == 2 and fast.summary()["bounces"] == 1
    v = fast.bodies["velocity"][:, 0]  # elastic head-on: m1 = 1, m2 = 2, v = ±1
    np.testing.assert_allclose(v, [-5.0 / 3.0, 1.0 / 3.0], atol=1e-15)


@pytest.mark.parametrize("dim,phi", [(3, 0.004), (2, 0.02)])
def test_gas_sticking_conserves_and_grows(dim, phi):
    sim = _gas(dim, 500, phi, {"model": "stick"})
    n_bodies = [sim.n_bodies]
    for k in range(1, 9):
        assert sim.run(until=10.0 * k) == "completed"
        _check_invariants(sim)
        n_bodies.append(sim.n_bodies)
    assert all(b <= a for a, b in itertools.pairwise(n_bodies))
    assert n_bodies[-1] < 0.5 * n_bodies[0]
    s = sim.summary()
    assert s["merges"] == 500 - s["n_bodies"] and s["bounces"] == 0
    assert s["largest_cluster"] >= 10
    dist = sim.cluster_size_distribution()
    assert [h["n_bodies"] for h in dist] == n_bodies
    assert sum(size * k for size, k in dist[-1]["sizes"].items()) == 500
    # the spinning aggregates exercised the conservative advancement and the rotor
    assert s["angular_momentum_error"] < TOL and sim.diagnostics()["rotational_energy"] > 0


def test_mixed_stick_and_bounce_then_elastic_aggregates():
    sim = _gas(3, 400, 0.004, {"model": "stick", "stick_below": 1.0, "e": 0.5}, seed=2)
    sim.run(until=50.0)
    s = sim.summary()
    assert s["merges"] > 50 and s["bounces"] > 50
    _check_invariants(sim)
    # now every contact bounces elastically: E is conserved (round-off and the rotor's error)
    sim.set_collisions({"model": "aggregate_bounce", "e": 1.0})
    d0 = sim.diagnostics()
    nb = sim.n_bodies
    for k in range(1, 6):
        sim.run(until=50.0 + 10.0 * k)
        d = _check_invariants(sim)
        assert abs(d["kinetic_energy"] - d0["kinetic_energy"]) < 1e-12 * d0["kinetic_energy"]
        assert d["energy_dissipated"] == d0["energy_dissipated"]
    assert sim.n_bodies == nb and d["bounces"] - d0["bounces"] > 100


def test_open_cloud_conserves_plain_angular_momentum():
    """An open box has no images: the plain Σ (X × mV + L) is conserved with no bookkeeping."""
    rng = np.random.default_rng(5)
    g = np.arange(6) * 2.5
    pos = np.array([[x, y, z] for x in g for y in g for z in g], float) - g.mean()
    pos += rng.uniform(-0.4, 0.4, pos.shape)
    vel = -0.15 * pos + rng.normal(0, 0.5, pos.shape) + [0.3, 0, 0]
    sim = Simulation(dict(
        dimension=3, box={"kind": "open"}, particles={"position": pos.tolist(),
                                                      "velocity": vel.tolist(), "radius": 0.5},
        collisions={"model": "stick", "stick_below": 1.5, "e": 0.8}, run={"until": 40.0}))
    L0 = np.cross(pos, vel).sum(axis=0)
    for k in range(1, 5):
        sim.run(until=10.0 * k)
        _check_invariants(sim)
    b = sim.bodies
    L = (np.cross(b["position"], b["mass"][:, None] * b["velocity"]).sum(axis=0)
         + b["angular_momentum"].sum(axis=0))
    scale = np.sum(np.linalg.norm(np.cross(pos, vel), axis=1))
    assert np.abs(L - L0).max() < TOL * scale
    assert np.all(sim.engine.a.lcorr == 0.0)
    s = sim.summary()
    assert s["merges"] > 20 and s["bounces"] > 20


def test_periodic_image_contact_matches_unwrapped():
    """A spinning dimer meeting a monomer across the periodic boundary behaves as in the box
    shifted so that nothing crosses it (same contact time, same merged body)."""
    out = []
    for shift in (0.0, 9.0):
        pos = np.array([[1.0, 5.0, 5.0], [1.9, 5.7, 5.0], [17.0, 5.6, 5.3],
                        [10.0, 10.0, 10.0]])
        pos[:, 0] = (pos[:, 0] + shift) % 20.0
        vel = [[0.3, 0, 0], [-0.3, 0.1, 0], [0.6, 0, 0], [0, 0, 0]]
        sim = Simulation(dict(
            dimension=3, box={"kind": "periodic", "size": [20.0, 20.0, 20.0]},
            particles={"position": pos.tolist(), "velocity": vel, "radius": 0.5},
            collisions={"model": "stick"}, run={"until": 20.0}))
        sim.run(until=20.0)
        b = sim.bodies
        k = int(np.argmax(b["n_members"]))
        assert b["n_members"][k] == 3
        out.append((b["position"][k], b["velocity"][k], b["angular_momentum"][k],
                    sim.state["position"]))
        _check_invariants(sim)
    (x0, v0, l0, p0), (x1, v1, l1, p1) = out
    np.testing.assert_allclose((x1 - x0 + 10.0) % 20.0 - 10.0, [9.0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(v1, v0, atol=1e-14)
    np.testing.assert_allclose(l1, l0, atol=1e-13)
    np.testing.assert_allclose((p1 - p0 + 10.0) % 20.0 - 10.0, np.tile([9.0, 0, 0], (4, 1)),
                               atol=1e-12)


def test_aggregate_too_big_for_the_box_stops_clearly():
    sim = _gas(3, 500, 0.03, {"model": "stick"})
    with pytest.raises(SimulationError, match="too big for the periodic box"):
        sim.run(until=200.0)
    assert sim.status == "too_big"
    _check_invariants(sim)


def _rods_and_monomer(second_rod):
    """A resting rod of 9 touching spheres along x (bounding radius 4.5) in a periodic box of
    side 20, a monomer flying at its end, and optionally a second resting rod of 10 spheres
    (bounding radius 5), 10 off the first's axis in y and in z, out of the monomer's path."""
    groups = [{"position": [[1.0 + k, 5.0, 5.0] for k in range(9)],
               "velocity": [[0.0, 0.0, 0.0]] * 9, "radius": 0.5, "body": 1},
              {"position": [[15.0, 5.0, 5.0]], "velocity": [[-1.0, 0.0, 0.0]], "radius": 0.5}]
    if second_rod:
        groups.append({"position": [[1.0 + k, 15.0, 15.0] for k in range(10)],
                       "velocity": [[0.0, 0.0, 0.0]] * 10, "radius": 0.5, "body": 2})
    return Simulation({"dimension": 3, "box": {"kind": "periodic", "size": [20.0] * 3},
                       "particles": groups, "collisions": {"model": "stick"},
                       "run": {"until": 10.0}})


def test_an_aggregate_may_pass_a_quarter_of_the_box_while_pairs_fit():
    # the monomer sticks to the rod's end at t = 15 - 9 - 1: a rod of 10, bounding radius 5 about
    # its new centre, more than (20 - 1)/4; every pair it can meet still has
    # 2 (5 + 0.5) + 1 <= 20, so the minimum images stay unambiguous and the run goes on
    sim = _rods_and_monomer(second_rod=False)
    sim.run(until=10.0)
    a = sim.engine.a
    live = a.alive != 0
    assert sim.engine.n_bodies == 1 and a.cnt[live].max() == 10
    rho = float(a.rho[live].max())
    assert math.isclose(rho, 5.0, rel_tol=1e-12) and 4.0 * rho + sim.engine.margin > 20.0
    _check_invariants(sim)


def test_a_merge_that_breaks_minimum_images_with_another_body_stops():
    # with a second rod (bounding radius 5) the same merge needs 2 (5 + 5) + 1 = 21 > 20
    sim = _rods_and_monomer(second_rod=True)
    with pytest.raises(SimulationError, match=r"largest other, 5\) \+ 1 = 21"):
        sim.run(until=10.0)
    assert sim.status == "too_big" and math.isclose(sim.time, 5.0, rel_tol=1e-12)
    assert sim.engine.n_bodies == 3  # nothing was applied
    _check_invariants(sim)


def test_bad_scenes_name_the_field():
    base = dict(dimension=3, box={"kind": "open"},
                particles={"position": [[0, 0, 0], [3, 0, 0]], "velocity": [[1, 0, 0], [0, 0, 0]]},
                run={"until": 1.0})
    with pytest.raises(SceneError, match=r"collisions\.e: got nothing"):
        Simulation(dict(base, collisions={"model": "stick", "stick_below": 0.5}))
    with pytest.raises(SceneError, match=r"collisions\.e: got 0\.3"):
        Simulation(dict(base, collisions={"model": "stick", "e": 0.3}))
    with pytest.raises(SceneError, match=r"collisions\.e: got 1\.5"):
        Simulation(dict(base, collisions={"model": "aggregate_bounce", "e": 1.5}))
    with pytest.raises(SceneError, match=r"box\.kind: got 'walls'"):
        Simulation(dict(base, box={"kind": "walls", "size": [10, 10, 10]},
                                 collisions={"model": "stick"}))
    with pytest.raises(SceneError, match=r"dimension: got 1"):
        Simulation(dict(base, dimension=1, collisions={"model": "stick"},
                        particles={"position": [[0], [3]], "velocity": [[1], [0]]}))
    with pytest.raises(SceneError, match=r"collisions\.model: got 'elastic'"):
        BodyEngine.check(load_scene(dict(base, collisions={"model": "elastic"})))
    assert Simulation(dict(base, collisions={"model": "elastic"})).engine_name == "fast"


def test_output_frames_and_info(tmp_path):
    path = tmp_path / "agg.h5"
    pos, vel, side = _lattice_gas(3, 300, 0.004, 4)
    sim = Simulation(dict(
        dimension=3, box={"kind": "periodic", "size": [side] * 3},
        particles={"position": pos.tolist(), "velocity": vel.tolist(), "radius": 0.5},
        collisions={"model": "stick"}, run={"until": 40.0},
        output={"path": str(path), "every": 10.0}))
    sim.attach_output()
    sim.run(until=40.0)
    sim.close()
    info = aggregate_info(path)
    dist = sim.cluster_size_distribution()
    assert info["frames"] == 5
    assert info["n_bodies"] == [h["n_bodies"] for h in dist]
    assert info["largest_cluster"] == [h["largest"] for h in dist]
    assert info["cluster_sizes"] == dist[-1]["sizes"]
    import h5py
    with h5py.File(path, "r") as f:
        traj = f["particles/trajectory"]
        q = traj["orientation/value"][-1]
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
        body = traj["body/value"][-1]
        np.testing.assert_array_equal(body, sim.state["body"])
        np.testing.assert_allclose(traj["position/value"][-1], sim.state["position"])


# -- checkpoints and resume ------------------------------------------------------------------

def _assert_same_state(a, b):
    """Bit-for-bit equality of two aggregate runs: spheres, bodies and every engine array."""
    sa, sb = a.state, b.state
    for k in ("position", "velocity", "body"):
        assert np.array_equal(sa[k], sb[k]), k
    ba, bb = a.bodies, b.bodies
    for k in ("id", "position", "quaternion", "angular_momentum", "spin", "inertia"):
        assert np.array_equal(ba[k], bb[k]), k
    # the calendar's layout is not state (a restore files the events afresh): only what it pops
    for f in dataclasses.fields(BodyArrays):
        if f.name not in ("cand_j", "cand_tb", "cand_d", "report") + QUEUE_ARRAYS:  # scratch
            assert np.array_equal(getattr(a.engine.a, f.name), getattr(b.engine.a, f.name)), f.name
    qa, qb = a.engine.a.queue_args(), b.engine.a.queue_args()
    ia = calendar.top(a.engine.a.ev_t, *qa)
    assert ia == calendar.top(b.engine.a.ev_t, *qb) and qa[1][0] == qb[1][0]
    assert a.time == b.time and a.frame == b.frame


def _cloud(n, seed, spin=0.1, sigma=0.05, dim=3, dt=0.02, radius=6.0, **extra):
    """``n`` monomers (radius 0.5, mass 1) scattered in a ball (disk) of ``radius`` with
    velocities ``sigma`` (random) + rigid rotation ``spin`` about z; self-gravity, sticking."""
    rng = np.random.default_rng(seed)
    pos = []
    while len(pos) < n:
        p = rng.uniform(-radius, radius, dim)
        if np.linalg.norm(p) < radius and all(np.linalg.norm(p - q) > 1.2 for q in pos):
            pos.append(p)
    pos = np.array(pos)
    vel = sigma * rng.normal(size=pos.shape)
    vel[:, 0] -= spin * pos[:, 1]
    vel[:, 1] += spin * pos[:, 0]
    return Simulation(dict(
        dimension=dim, box={"kind": "open"},
        particles={"position": pos.tolist(), "velocity": vel.tolist(), "radius": 0.5},
        collisions={"model": "stick"}, gravity={"G": 1.0, "method": "direct", "dt": dt},
        run={"until": 6.0}, **extra))


def test_checkpoint_resume_is_bit_for_bit(tmp_path):
    """A periodic sticking gas saved at t = 30 and resumed reaches t = 60 in exactly the state
    of the uninterrupted run (the pending predictions travel in the file; the calendar queue
    filed afresh from them pops them in the same order)."""
    whole = _gas(3, 300, 0.004, {"model": "stick"})
    whole.run(until=60.0)
    part = _gas(3, 300, 0.004, {"model": "stick"})
    part.run(until=30.0)
    path = tmp_path / "agg.ckpt"
    part.save_checkpoint(path)
    resumed = Simulation.from_checkpoint(path)
    assert resumed.time == 30.0 and resumed.n_bodies == part.n_bodies
    assert resumed.diagnostics()["merges"] == part.diagnostics()["merges"] > 0
    assert resumed.run(until=60.0) == "completed"
    assert whole.summary()["merges"] > part.summary()["merges"]  # it went on merging
    _assert_same_state(whole, resumed)
    for k in ("energy_error", "momentum_drift", "angular_momentum_error", "energy_dissipated"):
        assert whole.diagnostics()[k] == resumed.diagnostics()[k], k


def test_checkpoint_of_another_run_is_refused(tmp_path):
    sim = _pair(0.5)
    ck = sim.checkpoint()
    del ck["per_particle"]["agg_X"]
    from hsim.io.checkpoint import save_checkpoint
    save_checkpoint(tmp_path / "x.ckpt", ck)
    with pytest.raises(ValueError, match="not written by an aggregate run"):
        Simulation.from_checkpoint(tmp_path / "x.ckpt")


def _h5_datasets(path):
    import h5py
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset) and not name.startswith(("h5md", "checkpoint/acc")):
                out[name] = obj[()]
        f.visititems(visit)
        for name, ds in f["checkpoint/accumulators"].items():
            if name not in ("wall_s", "cpu_s", "compile_s", "run_compile_s"):  # timings
                out["checkpoint/accumulators/" + name] = ds[()]
    return out


@pytest.mark.parametrize("kind", ["periodic_gas", "gravity_mid_step", "gravity_on_kicks"])
def test_h5md_resume_rewrites_identical_frames(tmp_path, monkeypatch, kind):
    """A run killed after its checkpoint at t = 20 (frames to 25 written) and resumed from the
    file with ``attach_output(resume=True)`` leaves the file of the uninterrupted run: every
    frame, observable and checkpoint row bit for bit (the dropped frame 25 written again).
    With gravity the checkpoints fall inside a kick step (dt = 0.03: velocities half-kicked,
    the step open) or on kicks (dt = 0.025)."""
    def make(path):  # the path goes into the scene text: the same relative one for both
        monkeypatch.chdir(path.parent)
        out = {"path": path.name, "every": 5.0 if kind == "periodic_gas" else 0.5,
               "checkpoint_every": 10.0 if kind == "periodic_gas" else 1.0}
        if kind == "periodic_gas":
            pos, vel, side = _lattice_gas(3, 200, 0.004, 7)
            return Simulation({
                "dimension": 3, "box": {"kind": "periodic", "size": [side] * 3},
                "particles": {"position": pos.tolist(), "velocity": vel.tolist(),
                              "radius": 0.5},
                "collisions": {"model": "stick"}, "run": {"until": 40.0}, "output": out})
        return _cloud(30, 4, dt=0.03 if kind == "gravity_mid_step" else 0.025, output=out)
    t_kill, t_end = (27.0, 40.0) if kind == "periodic_gas" else (2.7, 4.0)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a, b = tmp_path / "a" / "run.h5", tmp_path / "b" / "run.h5"
    whole = make(a)
    whole.attach_output()
    whole.run(until=t_end)
    whole.close()
    part = make(b)
    part.attach_output()
    part._write_end = lambda: None  # killed: the end of its run is never written
    part.run(until=t_kill)
    part.close()
    resumed = Simulation.from_checkpoint(b)
    assert resumed.time == pytest.approx({"periodic_gas": 20.0, "gravity_mid_step": 2.01,
                                          "gravity_on_kicks": 2.0}[kind], abs=1e-12)
    if kind != "periodic_gas":
        assert not resumed.gravity.open  # written between the closing and opening half-kicks
    resumed.attach_output(b, resume=True)
    resumed.run(until=t_end)
    resumed.close()
    _assert_same_state(whole, resumed)
    assert whole.summary()["merges"] > 10
    da, db = _h5_datasets(a), _h5_datasets(b)
    assert da.keys() == db.keys()
    for k in da:
        nan = np.asarray(da[k]).dtype.kind == "f"
        assert np.array_equal(da[k], db[k], equal_nan=nan), k
    # the grid's 9 frames, and the frame each checkpoint off the grid writes with it (1.02, 2.01)
    assert len(da["particles/trajectory/position/value"]) == 9 + 2 * (kind == "gravity_mid_step")


def test_simulation_from_checkpoint_chooses_the_body_engine(tmp_path):
    import hsim
    sim = _gas(3, 100, 0.004, {"model": "stick"})
    sim.run(until=10.0)
    sim.save_checkpoint(tmp_path / "g.ckpt")
    again = hsim.Simulation.from_checkpoint(tmp_path / "g.ckpt")
    assert isinstance(again.engine, BodyEngine)
    _assert_same_state(sim, again)


# -- gravity ---------------------------------------------------------------------------------

@pytest.mark.parametrize("dim,spin,sigma", [(3, 0.0, 0.0), (3, 0.1, 0.05), (2, 0.1, 0.05)])
def test_gravity_cloud_sticks_and_conserves(dim, spin, sigma):
    """A cloud of monomers collapses under self-gravity (direct summation) and sticks:
    momentum and total angular momentum stay to 1e-13 (pair forces are equal and opposite,
    central, and summed per body into a force and a torque); different bodies never overlap;
    the energy error stays small (kick–drift–kick, O(dt²) but O(dt) per merge inside a step,
    see the module docstring of hsim.aggregates.bodies)."""
    n = 40 if dim == 3 else 30
    sim = _cloud(n, 1, spin=spin, sigma=sigma, dim=dim, radius=6.0 if dim == 3 else 5.0)
    nb = [sim.n_bodies]

    def invariants():  # P, L = Σ X × MV + L_b and their scales Σ M|V|, Σ |X × MV| + |L_b|
        b = sim.bodies
        mv = b["mass"][:, None] * b["velocity"]
        orb = np.cross(b["position"], mv)
        return (mv.sum(axis=0), orb.sum(axis=0) + b["angular_momentum"].sum(axis=0),
                np.linalg.norm(mv, axis=1).sum(),
                (np.linalg.norm(orb, axis=1) + np.linalg.norm(b["angular_momentum"], axis=1)).sum())
    P0, L0, p_scale, l_scale = invariants()
    for k in range(1, 9):
        sim.run(until=0.5 * k)
        d = sim.diagnostics()
        assert d["max_overlap"] < 1e-9, d["max_overlap"]
        assert abs(d["energy_error"]) < 2e-2, d["energy_error"]
        P, L, ps, ls = invariants()
        p_scale, l_scale = max(p_scale, ps), max(l_scale, ls)  # a cold cloud starts at rest
        assert np.abs(P - P0).max() < TOL * p_scale and np.abs(L - L0).max() < TOL * l_scale
        nb.append(sim.n_bodies)
    assert all(b <= a for a, b in itertools.pairwise(nb))
    assert nb[-1] <= n // 4, nb
    b = sim.bodies
    assert b["n_members"].max() >= n // 2 and math.isclose(b["mass"].sum(), n, rel_tol=1e-15)
    if spin:  # the plain Σ X × MV + L of the bodies (open box: no image bookkeeping)
        assert np.abs(b["angular_momentum"]).max() > 0.1
    d = sim.diagnostics()
    assert d["gravity_kicks"] == 200 and d["internal_potential_energy"] < 0
    # W + W_int is the potential of all member pairs, whatever the grouping
    from hsim import gravity
    w = gravity.potential_energy(sim.state["position"], sim.sphere_mass, method="direct")
    assert math.isclose(d["potential_energy"] + d["internal_potential_energy"], w,
                        rel_tol=1e-12)


def _dimer_and_mass(dim=3):
    """Spheres 0 and 1 (mass 1) stick off-centre at t ≈ 0.1 into a spinning dimer near
    (6, 0, 0); sphere 2 (mass 10) is the partner near the origin. No gravity yet."""
    pos = [[6.0, -0.5, 0.0], [6.0, 0.502, 0.3], [0.0, 0.0, 0.0]]
    vel = [[0.2, 1.2, 0.0], [-0.2, 0.8, 0.0], [0.0, -0.2, 0.0]]
    if dim == 2:
        pos, vel = [p[:2] for p in pos], [v[:2] for v in vel]
    sim = Simulation({
        "dimension": dim, "box": {"kind": "open"},
        "particles": {"position": pos, "velocity": vel, "radius": 0.5,
                      "mass": [1.0, 1.0, 10.0]},
        "collisions": {"model": "stick"}, "run": {"until": 20.0}})
    sim.run(until=0.3)
    assert sim.n_bodies == 2
    return sim


def test_gravity_torque_on_a_dumbbell_at_the_first_kick():
    """The first half-kick gives the dumbbell ΔV = F/M h/2 and ΔL = τ h/2 with the analytic
    force and torque of the point mass on its two spheres (their mutual pull adds nothing),
    and gives the point mass −F h/2 / m."""
    sim = _dimer_and_mass()
    h = 0.05
    sim.set_gravity({"G": 1.0, "method": "direct", "dt": h})
    x = sim.state["position"]
    b0 = sim.bodies
    sim.run(until=0.3 + 0.4 * h)  # mid-step: only the opening half-kick has acted
    b1 = sim.bodies
    X = b0["position"][0]
    F = np.zeros(3)
    tau = np.zeros(3)
    for k in (0, 1):
        r = x[2] - x[k]
        f = 1.0 * 10.0 * r / np.linalg.norm(r) ** 3
        F += f
        tau += np.cross(x[k] - X, f)
    assert np.linalg.norm(tau) > 1e-3 * np.linalg.norm(F)  # tidal: small, far above round-off
    np.testing.assert_allclose(b1["angular_momentum"][0] - b0["angular_momentum"][0],
                               tau * h / 2, rtol=1e-11, atol=1e-15)
    np.testing.assert_allclose(b1["velocity"][0] - b0["velocity"][0], F / 2.0 * h / 2,
                               rtol=1e-11, atol=1e-15)
    np.testing.assert_allclose(b1["velocity"][1] - b0["velocity"][1], -F / 10.0 * h / 2,
                               rtol=1e-11, atol=1e-15)
    np.testing.assert_array_equal(b1["angular_momentum"][1], 0.0)  # a monomer's centre


@pytest.mark.parametrize("dim", [3, 2])
def test_gravity_orbit_energy_error_is_second_order(dim):
    """A spinning dimer on an eccentric bound orbit (separation 3–6) about a monomer, with no
    contact: the largest energy error over 16 time units (sampled at kicks) falls 4-fold when
    dt halves, and the tidal torque exchanges spin and orbital angular momentum while the
    total stays to 1e-13."""
    errs = []
    for h in (0.04, 0.02):
        sim = _dimer_and_mass(dim)
        L0 = sim.bodies["angular_momentum"][0].copy()
        sim.set_gravity({"G": 1.0, "method": "direct", "dt": h})
        worst = 0.0
        for k in range(1, 401):
            sim.run(until=0.3 + 0.04 * k)
            d = sim.diagnostics()
            worst = max(worst, abs(d["energy_error"]))
        assert sim.n_bodies == 2 and d["merges"] == 1
        assert d["angular_momentum_error"] < TOL and d["momentum_drift"] < TOL
        assert np.linalg.norm(sim.bodies["angular_momentum"][0] - L0) > 1e-3
        errs.append(worst)
    assert 1e-6 < errs[1] < 1e-4, errs
    assert 3.8 < errs[0] / errs[1] < 4.2, errs


def test_set_gravity_refusals():
    sim = _gas(3, 50, 0.004, {"model": "stick"})
    with pytest.raises(SceneError, match="gravity"):
        sim.set_gravity({"G": 1.0, "dt": 0.1})  # periodic box
    sim = _pair(0.5)
    sim.set_gravity({"G": 1.0, "method": "direct", "dt": 0.1})
    with pytest.raises(ValueError, match="has gravity already"):
        sim.set_gravity({"G": 1.0, "method": "direct", "dt": 0.1})


def test_a_run_by_event_count_ends_though_no_event_is_left():
    """Two rods that stick into one body leave no event ever after: ``run(events=1)`` ends at
    that contact (the spent budget comes before the empty queue), as it does for spheres."""
    groups = [{"position": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
               "velocity": [[0.0, 0.0, 0.0]] * 3, "radius": 0.5, "body": 0},
              {"position": [[2.3, 1.9, 0.2], [3.3, 1.9, 0.2]],
               "velocity": [[-0.05, -0.2, 0.01]] * 2, "radius": 0.5, "body": 1}]
    sim = Simulation({"dimension": 3, "particles": groups, "collisions": {"model": "stick"},
                      "run": {"until": 20.0}})
    sim.run(events=1)
    assert sim.engine.n_bodies == 1 and 0.0 < sim.time < 20.0
    assert sim.summary()["collisions"] == 1
