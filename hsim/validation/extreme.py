"""Stiff and extreme scenes (``--extreme``): the engine stays sound where it is hardest.

Mass ratios 1e±6, a radius ratio of 100 (and what it costs), dense crystals and near-jammed
fcc against Speedy's crystal equation of state (:func:`hsim.theory.speedy_z`), lattices at
contact, a grazing contact, speeds over 12 decades, a cluster at 1e6 σ from the origin, a long
run of ``long`` collisions at N = 1000 (the time origin re-based every 10^6), e = 0, and
N = 0, 1, 2. Runs that may stall are run in chunks against a wall-clock limit and reported as
FAIL ("stalled") instead of hanging. "Sound" means conservation within the bounds, no overlap,
a finite state and no stall.
"""
from __future__ import annotations

import math
import time

import numpy as np

import hsim
from .. import theory
from ..generate import random_gas
from .error_growth import energy_bound, momentum_bound
from .scenes import explicit, explicit_scene, fcc, gas_scene, run_limited, thermal
from .stats import bragg_peak

TITLE = "Extreme and stiff cases"


def run(rec, cfg) -> dict:
    """Every extreme case, in order."""
    rec.start(TITLE)
    for case in (mass_ratios, radius_ratio, crystals, lattices_at_contact, grazing,
                 speed_decades, far_from_origin, long_run, zero_restitution, tiny_systems):
        case(rec, cfg)
    return {"figure": None, "notes": []}


def soundness(sim, dissipative=False):
    """(energy error or bookkeeping error, momentum drift, max overlap, finite)."""
    s = sim.summary()
    if dissipative:
        energy = abs(s["energy_final"] + s["energy_dissipated"] - s["energy_initial"]) \
            / s["energy_initial"]
    else:
        energy = abs(s["relative_energy_change"])
    finite = bool(np.all(np.isfinite(sim.state["position"]))
                  and np.all(np.isfinite(sim.state["velocity"])) and math.isfinite(sim.time))
    drift = s["momentum_drift"] if sim.scene.box.kind != "walls" else 0.0
    return energy, drift, s["max_overlap"], finite


def sound_check(rec, name, sim, wall, energy=1e-11, momentum=1e-13, overlap=1e-10,
                dissipative=False, status=None, **detail):
    """Conservation within the bounds, no overlap, a finite state and no stall; the measured
    value is the worst of (energy error, momentum drift, overlap) over its bound."""
    e, p, o, finite = soundness(sim, dissipative)
    worst = max(e / energy, p / momentum, o / overlap)
    ok = finite and worst <= 1 and status != "stalled"
    detail.setdefault("collisions", sim.summary()["collisions"])
    detail.setdefault("time", sim.time)
    rec.add(name, "stalled" if status == "stalled" else worst, "≤ 1 of bounds",
            f"E {energy:.1g} P {momentum:.1g} ov {overlap:.1g}", ok, wall, status=status,
            energy_error=e, momentum_drift=p, max_overlap=o, finite=finite, **detail)


def same_log(dim, box, x, v, events=2000, **kw) -> bool:
    """Whether the fast and the reference engine log the same first ``events`` collisions."""
    logs = []
    for engine in ("fast", "reference"):
        sim = explicit(dim, box, x, v, engine=engine, log_capacity=events, **kw)
        sim.run(events=events)
        logs.append(sim.collision_log)
    return logs[0] == logs[1]


def mass_ratios(rec, cfg):
    """One particle 1e6 times heavier (lighter) than the others: sound, and fast = reference."""
    for ratio in (1e6, 1e-6):
        t0 = time.perf_counter()
        x, _, box = random_gas(300, 0.3, 1.0, 0.5, 1.0, 3, "periodic", seed=2)
        mass = np.ones(300)
        mass[0] = ratio
        v = thermal(300, 3, 5, mass)
        periodic = {"kind": "periodic", "size": box.tolist()}
        same = same_log(3, periodic, x, v, mass=mass.tolist())
        sim = explicit(3, periodic, x, v, mass=mass.tolist())
        status = run_limited(sim, cfg["stall_limit"], events=cfg["x_events"])
        sound_check(rec, f"mass ratio {ratio:g}: conservation", sim, time.perf_counter() - t0,
                    status=status, reference_agrees=same, hits=int(sim.state["collisions"][0]))
        rec.add(f"mass ratio {ratio:g}: fast = reference (2000 coll.)", same, True, "bitwise",
                same, 0.0)


def bath(box, spacing=1.6, big=50.0):
    """A disk of radius ``big`` in a square lattice bath of R = 0.5 disks, 2D walls."""
    grid = np.arange(0.6, box - 0.6, spacing)
    pts = np.stack(np.meshgrid(grid, grid, indexing="ij"), -1).reshape(-1, 2)
    keep = np.linalg.norm(pts - box / 2, axis=1) > big + 0.6
    x = np.vstack([[box / 2, box / 2], pts[keep]])
    r = np.full(len(x), 0.5)
    r[0] = big
    mass = (r / 0.5) ** 2
    return x, thermal(len(x), 2, 7, mass), r, mass


def radius_ratio(rec, cfg):
    """A big disk (R = 50) among R = 0.5 disks: sound, and the slowdown it costs."""
    for box in (110.0, 220.0):
        t0 = time.perf_counter()
        x, v, r, mass = bath(box)
        rates, big_sim = {}, None
        for with_big in (True, False):
            sl = slice(None) if with_big else slice(1, None)
            sim = explicit(2, {"kind": "walls", "size": [box, box]}, x[sl], v[sl],
                           radius=r[sl].tolist(), mass=mass[sl].tolist())
            sim.run(events=1)
            w0 = sim.wall_s
            sim.run(events=cfg["x_ratio_events"])
            rates[with_big] = sim.summary()["collisions"] / (sim.wall_s - w0)
            big_sim = sim if with_big else big_sim
        slowdown = rates[False] / rates[True]
        sound_check(rec, f"radius ratio 100, N={len(x)}: conservation", big_sim,
                    time.perf_counter() - t0, coll_per_s_with_big=rates[True],
                    coll_per_s_without=rates[False], slowdown=slowdown)
        rec.add(f"radius ratio 100, N={len(x)}: slowdown", slowdown, "(report)", "-", True, 0.0,
                coll_per_s_with_big=rates[True], coll_per_s_without=rates[False])


def crystals(rec, cfg):
    """Generated dense crystals and near-jammed fcc lattices: Z against Speedy's equation."""
    for eta in (0.55, 0.58, 0.6):
        t0 = time.perf_counter()
        sim = hsim.Simulation(gas_scene(500, eta, 3, seed=3))
        status = run_limited(sim, cfg["stall_limit"], events=cfg["x_events"])
        z, zs = sim.summary()["compressibility"], theory.speedy_z(eta)
        rec.within(f"3D η={eta:g} crystal Z vs Speedy", z, zs, 0.01 * zs,
                   time.perf_counter() - t0, status=status,
                   bragg=bragg_peak(sim.state["position"], sim.scene.box.size))
    for eta in (0.70, 0.73, 0.74):
        t0 = time.perf_counter()
        x, side = fcc(5, eta)
        sim = explicit(3, {"kind": "periodic", "size": [side] * 3}, x, thermal(len(x), 3, 1))
        status = run_limited(sim, cfg["stall_limit"], until=0.5)
        z, zs = sim.summary()["compressibility"], theory.speedy_z(eta)
        gap = (math.pi / (3 * math.sqrt(2)) / eta) ** (1 / 3) - 1
        rec.within(f"fcc η={eta:g} (gap {gap:.2%}) Z vs Speedy", z, zs, 0.01 * zs,
                   time.perf_counter() - t0, status=status,
                   collisions=sim.summary()["collisions"])


def lattices_at_contact(rec, cfg):
    """Simple cubic and fcc lattices with every neighbour touching: run, or a clear error."""
    m = 6
    grid = np.stack(np.meshgrid(*[np.arange(m)] * 3, indexing="ij"), -1).reshape(-1, 3) + 0.5
    t0 = time.perf_counter()
    sim = explicit(3, {"kind": "open"}, grid, thermal(len(grid), 3, 2))
    status = run_limited(sim, cfg["stall_limit"], events=10 ** 7)
    sound_check(rec, "sc cluster at contact (open): runs", sim, time.perf_counter() - t0,
                status=status)
    for name, (x, side) in (("sc", (grid, float(m))),
                            ("fcc", fcc(4, math.pi / (3 * math.sqrt(2))))):
        t0 = time.perf_counter()
        sim = explicit(3, {"kind": "periodic", "size": [side] * 3}, x, thermal(len(x), 3, 2))
        message = ""
        try:
            status = run_limited(sim, cfg["stall_limit"], until=1.0)
        except hsim.SimulationError as err:
            status, message = "SimulationError", str(err)
        rec.add(f"{name} lattice at contact (periodic, elastic)", status,
                "completed or an error", f"{cfg['stall_limit']:g} s", status != "stalled",
                time.perf_counter() - t0, time=sim.time, message=message,
                collisions=sim.summary()["collisions"])


def grazing(rec, cfg):
    """Impact parameter σ(1 − 1e-12): the deflection of the target against the exact one."""
    t0 = time.perf_counter()
    b = 1 - 1e-12
    sim = explicit(3, {"kind": "open"}, [[0, 0, 0], [-10, b, 0]], [[0, 0, 0], [1, 0, 0]])
    sim.run(events=10)
    cos = math.sqrt((1 - b) * (1 + b))
    target = sim.state["velocity"][0]
    err = float(np.linalg.norm(target - cos * np.array([cos, -b, 0])) / cos)
    rec.below("grazing b=σ(1−1e-12): deflection error", err, 1e-6, time.perf_counter() - t0,
              collisions=sim.summary()["collisions"])


def speed_decades(rec, cfg):
    """Speeds from 1e-6 to 1e6 in one gas: sound, and fast = reference."""
    t0 = time.perf_counter()
    x, _, box = random_gas(300, 0.1, 1.0, 0.5, 1.0, 3, "periodic", seed=4)
    rng = np.random.default_rng(3)
    direction = rng.normal(size=(300, 3))
    v = rng.permutation(10.0 ** np.linspace(-6, 6, 300))[:, None] * direction \
        / np.linalg.norm(direction, axis=1)[:, None]
    periodic = {"kind": "periodic", "size": box.tolist()}
    same = same_log(3, periodic, x, v)
    sim = explicit(3, periodic, x, v)
    status = run_limited(sim, cfg["stall_limit"], events=cfg["x_events"])
    sound_check(rec, "speeds over 12 decades", sim, time.perf_counter() - t0, status=status,
                reference_agrees=same)


def far_from_origin(rec, cfg):
    """An expanding cluster at the origin and at 1e6 σ: the same collisions, conserved."""
    t0 = time.perf_counter()
    x, v, size = random_gas(125, 0.3, 1.0, 0.5, 1.0, 3, "periodic", seed=5)
    v = v - 0.5 * (x - size / 2)
    res = {}
    for off in (0.0, 1e6):
        sim = explicit(3, {"kind": "open"}, x + off, v, log_capacity=10 ** 5)
        sim.run(events=10 ** 7)
        res[off] = sim
    near, far = res[0.0].collision_log, res[1e6].collision_log
    same = [c[:2] for c in near] == [c[:2] for c in far]
    dt = max((abs(a[2] - b[2]) for a, b in zip(near, far)), default=0.0)
    sound_check(rec, "cluster at 1e6 σ: conservation", res[1e6], time.perf_counter() - t0,
                overlap=1e-9, same_pairs=same, max_time_difference=dt)
    rec.add("cluster at 1e6 σ: same collision pairs", same, True, "exact", same, 0.0,
            max_time_difference=dt)


def long_run(rec, cfg):
    """``cfg["long"]`` collisions at N = 1000, η = 0.3, in runs of 10^6 (a re-base each)."""
    n, eta = 1000, 0.3
    total = cfg["long"]
    t0 = time.perf_counter()
    sim = hsim.Simulation(gas_scene(n, eta, 3, seed=6))
    while sim.summary()["collisions"] < total:
        sim.run(events=min(10 ** 6, total - sim.summary()["collisions"]))
    c = sim.summary()["collisions"]
    sound_check(rec, f"long run {c:.0e} coll. N=1000, re-based /1e6", sim,
                time.perf_counter() - t0, energy=energy_bound(c, n),
                momentum=momentum_bound(c, n), overlap=1e-10, time=sim.time)
    s = sim.summary()
    rec.within("long run: rate/Enskog-CS", s["collision_rate"] / theory.enskog_rate(eta, 3),
               1.0, 0.01, 0.0)


def zero_restitution(rec, cfg):
    """e = 0: three balls in 1D collapse; a 2D gas stays sound until it stops or collapses."""
    t0 = time.perf_counter()
    scene = explicit_scene(1, {"kind": "open"}, [[0.0], [2.0], [4.3]], [[0.9], [-0.1], [-0.8]],
                           collisions={"model": "restitution", "e": 0.0})
    sim = hsim.Simulation(scene)
    status = sim.run(until=10.0)
    rec.add("e=0 three balls (1D)", status, "collapsed", "-", status == "collapsed",
            time.perf_counter() - t0, collapse=sim.summary().get("collapse"))
    t0 = time.perf_counter()
    sim = hsim.Simulation(gas_scene(500, 0.2, 2, seed=9,
                                    collisions={"model": "restitution", "e": 0.0}))
    status = run_limited(sim, cfg["stall_limit"], until=50.0)
    sound_check(rec, f"e=0 gas 2D ({status})", sim, time.perf_counter() - t0, dissipative=True,
                status=status)


def tiny_systems(rec, cfg):
    """N = 0 is refused; N = 1 and N = 2 move exactly."""
    t0 = time.perf_counter()
    try:
        hsim.Simulation({"dimension": 3, "particles": {"position": [], "velocity": []},
                         "run": {"until": 1.0}})
        outcome = "accepted"
    except hsim.SceneError as err:
        outcome = err.path
    rec.add("N=0: SceneError", outcome, "particles.position", "-",
            outcome == "particles.position", time.perf_counter() - t0)
    t0 = time.perf_counter()
    sim = explicit(2, {"kind": "walls", "size": [4.0, 3.0]}, [[1, 1]], [[1.0, 0.5]])
    sim.run(until=10.0)
    err = float(np.max(np.abs(sim.state["position"] - [[2.0, 2.0]])))
    rec.below("N=1 walls: position error (exact 2, 2)", err, 1e-12, time.perf_counter() - t0)
    t0 = time.perf_counter()
    limit = min(cfg["stall_limit"], 10)
    sim = explicit(3, {"kind": "periodic", "size": [5.0] * 3}, [[1, 1, 1]], [[0.3, 0.2, 0.1]])
    status = run_limited(sim, limit, events=10)
    rec.add("N=1 periodic, run(events=10)", status, "returns", f"{limit:g} s",
            status != "stalled", time.perf_counter() - t0)
    t0 = time.perf_counter()
    sim = explicit(2, {"kind": "periodic", "size": [10.0, 10.0]}, [[1, 5], [3, 5]],
                   [[1, 0], [-1, 0]], log_capacity=100)
    sim.run(until=20.0)
    times = [t for _, _, t in sim.collision_log]
    err = float(np.max(np.abs(np.array(times) - [0.5, 4.5, 8.5, 12.5, 16.5]))) \
        if len(times) == 5 else float("inf")
    rec.below("N=2 periodic ring: collision time error", err, 1e-12, time.perf_counter() - t0)
