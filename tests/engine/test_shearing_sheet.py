"""The shearing sheet (box kind shearing_sheet): shear-periodic images in both engines, exact
contacts across the radial boundary, the fast engine against the reference event by event, and
the scene's refusals (docs/theory.md, shear-periodic images)."""
import math

import numpy as np
import pytest

from hsim import Simulation
from hsim.errors import SceneError

OMEGA = 1.0
ORBIT = 2 * math.pi / OMEGA


def sheet(particles, size=(10.0, 10.0), engine="fast", dim=2, z=None, e=None, **box):
    box = {"kind": "shearing_sheet", "omega": OMEGA, "size": list(size), **box}
    if z is not None:
        box["z"] = z
    collisions = {"model": "elastic"} if e is None else {"model": "restitution", "e": e}
    return {"dimension": dim, "engine": engine, "box": box, "particles": particles,
            "collisions": collisions, "run": {"until": 1.0}}


def circular(x, y, dim=2):
    """Particles on circular orbits: ``v = (0, −(3/2) Ω x)``."""
    pos = np.zeros((len(x), dim))
    pos[:, 0], pos[:, 1] = x, y
    vel = np.zeros((len(x), dim))
    vel[:, 1] = -1.5 * OMEGA * np.asarray(x)
    return pos, vel


def lattice_gas(n, size, dim, seed, dispersion=0.3, zs=(0.0,)):
    """``n`` spheres of radius 0.5 on a jittered lattice of the patch (layers at ``zs`` in 3D)
    with Gaussian peculiar velocities on top of the shear flow."""
    rng = np.random.default_rng(seed)
    per_layer = math.ceil(n / len(zs))
    side = math.ceil(math.sqrt(per_layer))
    gx, gy = size[0] / side, size[1] / side
    pos = []
    for z in zs:
        for a in range(side):
            for b in range(side):
                p = [-0.5 * size[0] + (a + 0.5) * gx, -0.5 * size[1] + (b + 0.5) * gy]
                if dim > 2:
                    p.append(z)
                pos.append(p)
    pos = np.array(pos[:n])
    pos[:, :2] += rng.uniform(-0.5, 0.5, (n, 2)) * (np.array([gx, gy]) - 1.0) * 0.9
    vel = rng.normal(0.0, dispersion, (n, dim))
    vel[:, 1] += -1.5 * OMEGA * pos[:, 0]
    return pos, vel


def explicit(pos, vel, radius=0.5):
    return {"position": pos.tolist(), "velocity": vel.tolist(), "radius": radius}


def sheet_overlap(pos, rad, size, t):
    """Largest ``1 − r/(R_i + R_j)`` over all pairs and every image (independent of the
    engines): the image of ``j`` at ``x_j + k Lx`` is at ``y_j − k S(t)``, ``S = (3/2) Ω Lx t``."""
    lx, ly = size
    shift = 1.5 * OMEGA * lx * t
    worst = 0.0
    s = rad[:, None] + rad[None, :]
    for kx in (-1, 0, 1):
        d = pos[None, :, :] - pos[:, None, :]
        d[..., 0] += kx * lx
        d[..., 1] += -kx * shift
        d[..., 1] -= ly * np.round(d[..., 1] / ly)  # the nearest of j's azimuthal images
        ratio = 1.0 - np.sqrt(np.sum(d * d, axis=-1)) / s
        np.fill_diagonal(ratio, -np.inf)
        worst = max(worst, float(ratio.max()))
    return worst


@pytest.mark.parametrize("engine", ["fast", "reference"])
def test_a_circular_orbit_keeps_its_radial_position(engine):
    """Circular orbits are fixed points of the Hill kick: over three orbits, crossing the
    azimuthal boundary many times, every x is unchanged to the last bit and v with it."""
    x = np.array([-4.9, -2.0, 0.0, 1.5, 3.95])  # 1.15 apart across the radial edge
    pos, vel = circular(x, np.array([-4.0, 2.0, -1.0, 3.0, 0.0]))
    sim = Simulation(sheet(explicit(pos, vel), engine=engine))
    sim.run(until=3 * ORBIT)
    p, v = sim.engine.synchronised()
    assert np.array_equal(p[:, 0], x)
    assert np.array_equal(v, vel)
    assert sim.engine.counts()["collisions"] == 0


@pytest.mark.parametrize("engine", ["fast", "reference"])
def test_circular_orbits_meet_across_the_shear_boundary_at_the_analytic_time(engine):
    """A near the outer edge and B near the inner one: B's outer image, at ``x_B + Lx``, moves
    ``(3/2) Ω Δx`` slower in y than A (Δx their radial distance across the edge), so they touch
    when ``dy = √(σ² − Δx²)``: ``t = (dy₀ − √(σ² − Δx²)) / ((3/2) Ω Δx)``."""
    lx = 10.0
    xa, xb = 0.5 * lx - 0.25, -0.5 * lx + 0.35
    ya, yb = -2.0, 1.0
    pos, vel = circular(np.array([xa, xb]), np.array([ya, yb]))
    sim = Simulation(sheet(explicit(pos, vel), engine=engine), log_capacity=4)
    sim.run(until=ORBIT)
    dx = xb + lx - xa
    expected = ((yb - ya) - math.sqrt(1.0 - dx * dx)) / (1.5 * OMEGA * dx)
    (i, j, t), *_ = sim.engine.collision_log
    assert (i, j) == (0, 1)
    assert t == pytest.approx(expected, rel=1e-13)


def run_logged(scene, until):
    sim = Simulation(scene, log_capacity=10 ** 6)
    sim.run(until=until)
    return sim


@pytest.mark.parametrize("dim,z", [(2, None), (3, "open"), (3, [12.0])])
def test_the_fast_engine_follows_the_reference_event_by_event(dim, z):
    """Inelastic spheres in a sheet (2D; 3D with z open and periodic): the same collisions,
    at the same times to the bit, and the same final state, over half an orbit."""
    size = (12.0, 12.0)
    zs = (0.0,) if dim == 2 else (-0.6, 0.6)
    pos, vel = lattice_gas(70, size, dim, seed=5, zs=zs)
    runs = {eng: run_logged(sheet(explicit(pos, vel), size=size, engine=eng, dim=dim, z=z,
                                  e=0.6), 0.5 * ORBIT)
            for eng in ("reference", "fast")}
    ref, fast = runs["reference"].engine, runs["fast"].engine
    assert len(ref.collision_log) > 100
    assert fast.collision_log == ref.collision_log
    assert np.array_equal(fast.state["position"], ref.state["position"])
    assert np.array_equal(fast.state["velocity"], ref.state["velocity"])
    assert fast.counts() == ref.counts()


def test_a_dense_inelastic_sheet_never_overlaps():
    """500 spheres at φ = 0.4 with Bridges et al.'s restitution, one orbit: at every tenth of
    it no pair (over every image) overlaps beyond round-off."""
    n, phi = 500, 0.4
    scene = {"dimension": 2, "engine": "fast",
             "box": {"kind": "shearing_sheet", "omega": OMEGA},
             "particles": {"generate": {"n": n, "packing_fraction": phi, "temperature": 0.05,
                                        "seed": 2}, "radius": 0.5},
             "collisions": {"model": "restitution",
                            "e": {"law": "power", "v_c": 0.05, "exponent": -0.234}},
             "run": {"until": 1.0}}
    sim = Simulation(scene)
    size = sim.scene.box.size
    rad = sim.engine.state["radius"]
    for k in range(1, 11):
        t = 0.1 * k * ORBIT
        sim.run(until=t)
        pos, _ = sim.engine.synchronised()
        assert sheet_overlap(pos, rad, size, t) < 1e-12
        assert sim.engine.diagnostics()["max_overlap"] < 1e-12
    assert sim.engine.counts()["collisions"] > 10 * n


@pytest.mark.parametrize("change,key", [
    ({"omega": 0.0}, "box.omega"),
    ({"omega": -1.0}, "box.omega"),
    ({"omega": None}, "box.omega"),
    ({"size": [4.0, 10.0]}, "box.size"),
    ({"size": [10.0, 10.0, 10.0]}, "box.size"),
    ({"z": [1.0]}, "box.z"),
])
def test_bad_boxes_are_refused_by_key(change, key):
    pos, vel = circular(np.array([0.0]), np.array([0.0]))
    scene = sheet(explicit(pos, vel))
    scene["box"].update(change)
    if change.get("omega", 1) is None:
        del scene["box"]["omega"]
    if "z" in change:
        scene["dimension"] = 2
    with pytest.raises(SceneError) as err:
        Simulation(scene)
    assert str(err.value).startswith(key)


def test_a_particle_outside_the_radial_range_is_refused():
    """x ∈ [−Lx/2, Lx/2): the edge +Lx/2 itself is outside."""
    for x in (5.0, -5.5, 7.0):
        pos, vel = circular(np.array([0.0, x]), np.array([0.0, 3.0]))
        with pytest.raises(SceneError, match="particles.position"):
            Simulation(sheet(explicit(pos, vel)))


def test_gravity_in_a_sheet_needs_its_ghosts():
    pos, vel = circular(np.array([0.0]), np.array([0.0]))
    scene = sheet(explicit(pos, vel))
    scene["gravity"] = {"dt": 0.01}
    with pytest.raises(SceneError, match="gravity.ghosts"):
        Simulation(scene)
    scene["gravity"]["ghosts"] = 0
    with pytest.raises(SceneError, match="gravity.ghosts"):
        Simulation(scene)
    scene["gravity"]["ghosts"] = 2
    Simulation(scene)


def test_sheet_keys_belong_to_the_sheet():
    scene = {"dimension": 2, "box": {"kind": "periodic", "size": [10.0, 10.0], "omega": 1.0},
             "particles": {"position": [[1.0, 1.0]], "velocity": [[0.0, 0.0]]},
             "run": {"until": 1.0}}
    with pytest.raises(SceneError, match="box.omega"):
        Simulation(scene)


def test_a_run_resumed_from_its_checkpoint_goes_on_bit_for_bit():
    """A checkpoint carries the anchors, their deadlines and the kick clock: the run resumed
    from it ends in the state of the run that went on from the same stop."""
    size = (12.0, 12.0)
    pos, vel = lattice_gas(60, size, 2, seed=9)
    first = Simulation(sheet(explicit(pos, vel), size=size, e=0.7))
    first.run(until=0.305 * ORBIT)
    ckpt = first.checkpoint()
    assert "slide" in ckpt["per_particle"]
    resumed = Simulation(first.scene, _checkpoint=ckpt)
    first.run(until=0.6 * ORBIT)
    resumed.run(until=0.6 * ORBIT)
    assert resumed.engine.counts() == first.engine.counts()
    assert resumed.engine.counts()["collisions"] > 100
    for key in ("position", "velocity"):
        assert np.array_equal(resumed.engine.state[key], first.engine.state[key])


def test_with_gravity_runs_ending_on_kicks_follow_the_reference_and_never_overlap():
    """A self-gravitating 3D sheet (z open) run in pieces that end on kick times, where the fast
    engine rebuilds its cells and lists: cells crowded past a row's first block must still list
    every neighbour. The same collisions as the reference engine, to the bit, and after every
    piece no pair (over every image) overlaps beyond round-off."""
    size = (14.0, 14.0)
    pos, vel = lattice_gas(200, size, 3, seed=3, zs=(-0.6, 0.6))
    dt = ORBIT / 50
    sims = {}
    for eng in ("reference", "fast"):
        scene = sheet(explicit(pos, vel), size=size, engine=eng, dim=3, z="open", e=0.5)
        scene["gravity"] = {"G": 1.0, "method": "direct", "dt": dt, "ghosts": 1}
        sims[eng] = Simulation(scene, log_capacity=10 ** 6)
    rad = sims["fast"].engine.state["radius"]
    for k in range(1, 41):
        for sim in sims.values():
            sim.run(until=k * dt)
        pos_k, _ = sims["fast"].engine.synchronised()
        assert sheet_overlap(pos_k, rad, size, k * dt) < 1e-12
        assert sims["fast"].engine.diagnostics()["max_overlap"] < 1e-12
    ref, fast = sims["reference"].engine, sims["fast"].engine
    assert len(ref.collision_log) > 1000
    assert fast.collision_log == ref.collision_log
    assert np.array_equal(fast.state["position"], ref.state["position"])


@pytest.mark.parametrize("G,stop", [(None, 0.3308), (0.05, 0.3232)])
def test_a_sheet_checkpointed_between_kicks_resumes_bit_for_bit(tmp_path, G, stop):
    """A sheet without and with self-gravity, stopped between two Hill kicks at a moment when a
    particle that crossed the radial boundary still has its anchor in the image it left (the
    anchor is checked against its image under the shift at the checkpoint's time): resumed
    from the checkpoint in memory and from its file, half an orbit on, it ends in the state of
    the run that went on from the same stop, to the bit (positions, velocities, every
    particle's collision count, the shear's work and the collisional flux)."""
    size = (12.0, 12.0)
    pos, vel = lattice_gas(60, size, 2, seed=9)
    scene = sheet(explicit(pos, vel), size=size, e=0.7)
    if G is not None:
        scene["gravity"] = {"G": G, "method": "direct", "dt": ORBIT / 50, "ghosts": 1}
    t_stop, t_end = stop * ORBIT, (stop + 0.5) * ORBIT
    whole = Simulation(scene)
    whole.run(until=t_stop)
    s, kick = whole.system, whole.engine.kick
    assert kick.open and 0.0 < kick.next_kick - t_stop < kick.step  # between kicks
    assert np.any(np.abs(s.anchor[:, 0] - s.pos[:, 0]) > 0.5 * size[0])  # an anchor across
    ckpt = whole.checkpoint()
    whole.save_checkpoint(tmp_path / "stop.h5")
    resumed = [Simulation(whole.scene, _checkpoint=ckpt),
               Simulation.from_checkpoint(tmp_path / "stop.h5")]
    whole.run(until=t_end)
    d = whole.diagnostics()
    assert whole.engine.counts()["collisions"] > 200
    for sim in resumed:
        sim.run(until=t_end)
        assert sim.engine.counts() == whole.engine.counts()
        for key in ("position", "velocity", "collisions"):
            assert np.array_equal(sim.state[key], whole.state[key]), key
        r = sim.diagnostics()
        for key in ("shear_work", "collisional_flux", "energy_dissipated"):
            assert r[key] == d[key], key


def test_a_pair_the_list_test_leaves_out_cannot_touch_from_its_stray_ellipsoids():
    """The sheet's list test (:func:`hsim.engine.cells._sheet_test`) keeps every pair whose
    particles, each anywhere in its stray ellipsoid ``d_x² + (d_y/q)² + d_z² ≤ s²`` about its
    anchor, could touch: for anchor separations it rejects, no pair of points of the two
    ellipsoids (sampled on their surfaces, facing each other) comes within ``R_i + R_j``; and
    it is not loose (a separation just past the contact reach in y is still listed)."""
    from hsim.boundary import SH_ASPECT, SH_YREACH, sheet_array
    from hsim.engine.cells import _sheet_test
    from hsim.engine.system import sheet_aspect

    rng = np.random.default_rng(11)
    u = rng.normal(size=(4000, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    rejected = 0
    for _ in range(300):
        rad = rng.uniform(0.5, 2.0, 2)
        skin = rng.uniform(0.3, 1.5) * rad
        L = sheet_array(400.0, 400.0, 0.0, 1.0, 0.0)
        L[SH_ASPECT], L[SH_YREACH] = sheet_aspect(rad, skin, L)
        assert L[SH_ASPECT] == 8.0
        q, S, Rs = L[SH_ASPECT], skin.sum(), rad.sum()
        reach = rad + skin
        sep = rng.uniform(-1, 1, 3) * np.array([1.0, q, 1.0]) * (Rs + S) * 1.3
        anchor = np.array([[0.0, 0.0, 0.0], sep])
        out = np.zeros(4, np.int64)
        listed = _sheet_test(0, 0, anchor[0], 0.0, reach[0], anchor, reach, L, 3,
                             np.array([1]), np.array([[1]]), out, 0)
        e = u * S * np.array([1.0, q, 1.0])  # the surface of E(s_i) ⊕ E(s_j) = E(s_i + s_j)
        if not listed:
            rejected += 1
            assert sep[0] ** 2 + (sep[1] / q) ** 2 + sep[2] ** 2 > S * S  # outside E(s_i + s_j)
            assert np.min(np.linalg.norm(sep - e, axis=1)) >= Rs
    assert 50 < rejected < 280
    # along y the listed reach is at most g (reach_i + reach_j) with g ≈ (R + q s)/(R + s)
    rad, skin = np.ones(2), np.full(2, 0.6)
    L = sheet_array(400.0, 400.0, 0.0, 1.0, 0.0)
    L[SH_ASPECT], L[SH_YREACH] = sheet_aspect(rad, skin, L)
    reach = rad + skin
    y = 2.0 + 8.0 * 1.2  # R_i + R_j + q (s_i + s_j): the farthest contact in y
    for dy, want in ((0.999 * y, 1), (1.001 * y, 0)):
        anchor = np.array([[0.0, 0.0, 0.0], [0.0, dy, 0.0]])
        got = _sheet_test(0, 0, anchor[0], 0.0, reach[0], anchor, reach, L, 3, np.array([1]),
                          np.array([[1]]), np.zeros(4, np.int64), 0)
        assert got == want
