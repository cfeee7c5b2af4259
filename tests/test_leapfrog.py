"""Self-gravity between events: kick–drift–kick leapfrog with exact collisions (docs/theory.md §7)."""
import math
import subprocess
import sys

import numpy as np
import pytest

import hsim


def two_body(dt, until, x=(0.0, 1.0), v=(0.0, 1.0), radius=0.01, method="direct", e=1.0,
             log_capacity=0):
    """Two unit masses in 3D: ``x`` the initial separation along x, ``v`` the relative speed
    along y split equally (a circular orbit for G = 1, r = 1, v_rel = √2)."""
    sep = x[1] - x[0]
    half = 0.5 * v[1]
    scene = {
        "dimension": 3, "box": {"kind": "open"},
        "particles": {"position": [[-sep / 2, 0, 0], [sep / 2, 0, 0]],
                      "velocity": [[0, -half, 0], [0, half, 0]], "radius": radius, "mass": 1.0},
        "collisions": {"model": "elastic"} if e == 1 else {"model": "restitution", "e": e},
        "run": {"until": until},
        "gravity": {"G": 1.0, "method": method, "dt": dt}}
    return hsim.Simulation(scene, log_capacity=log_capacity)


def orbit_errors(steps, orbits=1, samples=8, v=0.8):
    """Relative energy errors of a two-body orbit (G = 1, unit masses, released at r = 1 with
    relative speed ``v``) at ``samples`` kick times per period, with ``steps`` kicks per period.

    ``v = 0.8``: specific energy −1.68, a = 0.595, eccentricity 0.68, pericentre 0.19,
    period ``2π√(a³/2)``; ``v = √2`` is circular.
    """
    a = 1.0 / (2.0 / 1.0 - v * v / 2.0)  # vis-viva with GM = 2
    period = 2 * math.pi * math.sqrt(a ** 3 / 2.0)
    sim = two_body(period / steps, orbits * period, v=(0.0, v))
    errs = []
    for k in range(1, orbits * samples + 1):
        sim.run(until=period * k / samples)
        errs.append(abs(sim.summary()["energy_error"]))
    s = sim.summary()
    assert s["collisions"] == 0 and s["momentum_drift"] < 1e-15
    return errs


def test_a_kepler_orbit_keeps_its_energy_to_second_order_in_the_step():
    """The leapfrog's energy error is O(dt²): 4× smaller per halved step (docs/theory.md §7)."""
    coarse, fine = max(orbit_errors(200)), max(orbit_errors(400))
    assert coarse < 0.05  # the peak, at pericentre (r = 0.19) with 200 kicks per orbit
    assert coarse / fine == pytest.approx(4.0, rel=0.1)
    # a circular orbit is far gentler: its error stays below 1e-6 at P/200
    assert max(orbit_errors(200, v=math.sqrt(2))) < 1e-6


def test_an_eccentric_orbit_has_no_secular_energy_drift():
    """Ten orbits: the error peaks at each pericentre passage but does not grow, and at every
    return to apocentre it falls back to almost nothing (measured: 2e-12 to 2e-10)."""
    errs = orbit_errors(200, orbits=10)
    assert max(errs[40:]) < 1.2 * max(errs[:40])
    assert max(errs[7::8]) < 1e-6 * max(errs)


def fall_time(d0, s, mass_total, G=1.0):
    """Radial free fall of two point masses from rest at separation ``d0`` to ``s``:
    ``t = √(d0³/(2GM)) [√(x(1 − x)) + arccos √x]`` with ``x = s/d0``."""
    x = s / d0
    return math.sqrt(d0 ** 3 / (2 * G * mass_total)) * (math.sqrt(x * (1 - x)) + math.acos(math.sqrt(x)))


def test_two_spheres_falling_from_rest_collide_at_the_analytic_time():
    exact = fall_time(4.0, 1.0, 2.0)
    errs = []
    for dt in (0.02, 0.01):
        sim = two_body(dt, 7.0, x=(0.0, 4.0), v=(0.0, 0.0), radius=0.5, log_capacity=10)
        sim.run(until=7.0)  # the fall takes 5.92
        t_first = sim.collision_log[0][2]
        errs.append(abs(t_first - exact))
        assert sim.summary()["max_overlap"] < 1e-12
    assert errs[0] < 2e-3
    assert errs[1] < errs[0] / 2.5  # second order in dt


def cloud(n, seed, method="direct", e=0.5, until=2.0, collapse=None, dt=0.01):
    """A cold uniform cloud of ``n`` spheres (filling factor 0.05) in an open box."""
    rng = np.random.default_rng(seed)
    radius = 0.05
    big = radius * (n / 0.05) ** (1 / 3)
    pts = []
    while len(pts) < n:  # rejection sampling without overlaps
        p = rng.uniform(-big, big, 3)
        if np.linalg.norm(p) < big and all(np.linalg.norm(p - q) > 2.05 * radius for q in pts):
            pts.append(p)
    scene = {
        "dimension": 3, "box": {"kind": "open"},
        "particles": {"position": np.array(pts).tolist(), "velocity": np.zeros((n, 3)).tolist(),
                      "radius": radius, "mass": 1.0 / n},
        "collisions": {"model": "restitution", "e": e}, "run": {"until": until},
        "gravity": {"G": 1.0, "method": method, "theta": 0.5, "dt": dt}}
    if collapse is not None:
        scene["collapse"] = collapse
    return hsim.Simulation(scene)


def test_momentum_is_conserved_to_round_off_with_direct_summation():
    sim = cloud(120, seed=1, method="direct", collapse={"action": "tc", "tc": 1e-3})
    sim.run(until=1.5)
    s = sim.summary()
    assert s["collisions"] > 50
    p = sim.diagnostics()["momentum"]
    scale = float(np.sum(sim.state["mass"] * np.linalg.norm(sim.state["velocity"], axis=1)))
    assert np.max(np.abs(p)) < 1e-13 * scale
    assert s["max_overlap"] < 1e-9


def test_the_tree_conserves_momentum_to_its_force_error():
    sim = cloud(300, seed=2, method="tree", collapse={"action": "tc", "tc": 1e-3})
    sim.run(until=0.5)
    p = sim.diagnostics()["momentum"]
    scale = float(np.sum(sim.state["mass"] * np.linalg.norm(sim.state["velocity"], axis=1)))
    assert np.max(np.abs(p)) < 1e-2 * scale  # θ = 0.5: force errors of ~1e-3 relative
    assert sim.summary()["max_overlap"] < 1e-9


def test_energy_bookkeeping_kinetic_potential_dissipated():
    """K + W + dissipated is conserved up to the leapfrog error, which falls with the step
    (measured at t = 1: 3.7e-3 at dt = 0.01, 7.0e-4 at dt = 0.005)."""
    errors = []
    for dt in (0.01, 0.005):
        sim = cloud(120, seed=3, method="direct", collapse={"action": "tc", "tc": 1e-3}, dt=dt)
        w0 = sim.diagnostics()["potential_energy"]
        assert sim.energy_initial == pytest.approx(w0, rel=1e-14)  # cold: all potential
        sim.run(until=1.0)
        d = sim.diagnostics()
        assert d["total_energy"] == pytest.approx(d["kinetic_energy"] + d["potential_energy"])
        assert d["energy_dissipated"] > 0.5 * abs(w0)  # the collapse dissipates much of W
        errors.append(abs(sim.summary()["energy_error"]))
    assert errors[0] < 1e-2 and errors[1] < errors[0] / 2


def test_a_resumed_gravity_run_is_bit_for_bit_the_uninterrupted_one(tmp_path):
    whole = cloud(60, seed=4, collapse={"action": "tc", "tc": 1e-3})
    whole.run(until=0.505)
    whole.run(until=1.0)
    first = cloud(60, seed=4, collapse={"action": "tc", "tc": 1e-3})
    first.run(until=0.505)  # mid-step: the step is open in the checkpoint
    first.save_checkpoint(tmp_path / "half.h5")
    rest = hsim.Simulation.from_checkpoint(tmp_path / "half.h5")
    rest.run(until=1.0)
    np.testing.assert_array_equal(rest.state["velocity"], whole.state["velocity"])
    np.testing.assert_array_equal(rest.state["position"], whole.state["position"])
    assert rest.summary()["collisions"] == whole.summary()["collisions"]


def test_a_settling_pile_comes_to_rest_without_overlaps():
    """100 spheres collapse and settle into a bound pile; TC handles the resting contacts.

    "Rest" is relative: every kick gives touching spheres an approach speed ~ a dt, which the
    collisions dissipate again, so K/|W| levels off near 1e-3 at dt = 0.01 (measured 1.6e-3).
    """
    sim = cloud(100, seed=5, method="direct", until=4.0, collapse={"action": "tc", "tc": 1e-3})
    ratios = []
    for t in (1.0, 2.0, 4.0):
        assert sim.run(until=t) == "completed"
        d = sim.diagnostics()
        ratios.append(d["kinetic_energy"] / abs(d["potential_energy"]))
        assert d["max_overlap"] < 1e-9
    assert ratios[-1] < 5e-3 and ratios[-1] < 0.5 * ratios[0]
    assert d["kinetic_energy"] + d["potential_energy"] < 0  # bound


def test_a_scene_without_gravity_never_imports_it():
    code = ("import sys, hsim; sim = hsim.Simulation({'dimension': 2, 'particles': "
            "{'position': [[0, 0], [3, 0]], 'velocity': [[1, 0], [-1, 0]]}, 'run': {'until': 5}});"
            "sim.run(until=5); assert sim.gravity is None;"
            "print('hsim.gravity' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("box, dim, key", [("periodic", 3, "gravity"), ("open", 1, "gravity")])
def test_gravity_where_it_cannot_run_is_refused(box, dim, key):
    scene = {"dimension": dim, "box": {"kind": box, **({"size": [10.0] * dim}
                                                       if box != "open" else {})},
             "particles": {"position": [[1.0] * dim], "velocity": [[0.0] * dim]},
             "run": {"until": 1.0}, "gravity": {"dt": 0.01}}
    with pytest.raises(hsim.SceneError, match=key):
        hsim.load_scene(scene)
