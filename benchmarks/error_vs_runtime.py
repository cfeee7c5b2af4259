"""Error against run time for self-gravity: a work–precision diagram of hsim and REBOUND.

Scenes (all 3D, open boundaries, G = 1, total mass 1):

- ``cloud2k``, ``cloud10k``: the cold uniform cloud of ``configs/cold_collapse.yaml`` with
  N = 2000 and 10^4 spheres. The cloud radius (1.026) and total mass are kept, so the sphere
  radius is ``R = 0.03 (2000/N)^{1/3}`` at filling factor 0.05; e = 0.5 with the config's TC
  rule (tc = 1e-4); run for one free-fall time ``t_ff = √(3π/(32 G ρ)) = 1.153``.
- ``pile``: an elastic gravitating rubble pile in equilibrium. ``configs/rubble_pile.yaml``
  (1000 spheres, e = 0.5, TC rule, θ = 0.5, dt = 0.005) is first settled for ``SETTLE_TIME`` =
  10 (about 5 free-fall times of the initial ball); the settled state is cached (``--cache``,
  default ``~/.cache/hsim/error_vs_runtime_pile.npz``; delete it after changing the engine).
  Its centre-of-mass position and velocity are removed, and it is then run with e = 1
  (``collisions: elastic``, no collapse rule) for ``PILE_SPAN`` = 2 dynamical times
  ``t_dyn = 1/√(G ρ_max)`` (:func:`hsim.gravity.dynamical_time`, the time ``dt: {eta}`` uses).

Settings swept:

- hsim: opening angle θ and kick step ``dt = t_ff/k`` (pile: ``t_dyn/k``), plus direct
  summation at N = 2000 (what the tree's force error costs). Every run ends on a kick
  (``t_end = k dt``), where the velocities are synchronised.
- REBOUND (optional, benchmark only: ``pip install rebound``; cloud scenes): leapfrog (DKD),
  ``gravity = "tree"`` at θ = 0.5 (``opening_angle2 = θ²``), ``collision = "tree"`` (overlap
  search after each step) or ``"linetree"`` (swept along the step), ``collision_resolve =
  "hardsphere"`` with a constant e = 0.5 given as a compiled restitution callback (REBOUND has
  no constant-e setting; a numba ``cfunc``, so the callback costs no Python), a root box of
  ``BOX_FACTOR`` cloud radii and ``boundary = "open"``, ``dt = t_ff/k``. The same initial
  positions as hsim's. One run at θ = 0.2 shows what a smaller force error buys it.

Measured per run, by the same code for both programs:

- ``energy_error`` = (K + W + E_diss − E0)/|E0|, signed, with W by direct summation
  (``hsim.gravity``, ``method="direct"``) for both codes. E_diss is hsim's exact accumulated
  loss; for REBOUND the restitution callback adds ``(μ/2)(1 − e²) v_n²`` per collision to
  ``sim.energy_offset`` (REBOUND 5.2's hardsphere resolver does not update ``energy_offset``
  itself, even with ``track_energy_offset = 1``; equal masses, so μ = m/2).
  ``energy_error`` is the value at the end; ``energy_error_max`` the largest |value| at
  ``CHECKPOINTS`` = 5 equally spaced times (each on a kick), which the figure and the
  equal-error comparison use, so that a sign change of the error near the end cannot pass for
  accuracy. ``energy_error_self`` is hsim's own ``summary()["energy_error"]`` (tree W at θ).
- ``momentum_error``: ``max_k |P_k − P_k(0)| / Σ m_i |v_i|`` at the end (hsim's
  ``momentum_drift``).
- ``collisions``: hsim's counter; REBOUND's ``collisions_log_n`` (one per resolved collision).
- ``overlaps``: pairs closer than ``(1 − 1e-9)(R_i + R_j)`` at the end (cell grid, O(N));
  ``max_depth``: the largest ``1 − r/(R_i + R_j)``. ``lost``: particles REBOUND removed at its
  open box boundary (none expected).
- ``wall_s``, ``cpu_s``: the run alone (hsim ``sim.run``, REBOUND ``sim.integrate``), after a
  warm-up run of each hsim scene kind, so compilation is excluded. On a shared machine wall
  time carries the load; CPU time is the steadier measure, and both are in the rows.

It also prints the RMS tree force error of both codes at t = 0 (so the opening angles can be
compared), a table, and, per cloud, hsim's cheapest run at or below each REBOUND run's energy
error. The figure has one row per scene: max |energy error| and momentum error against wall
time (``--clock cpu``: CPU time).

    python benchmarks/error_vs_runtime.py --quick --json evr_quick.json \
        --png docs/figures/error_vs_runtime.png

``--quick``: N = 2000 only, a coarse grid (a few minutes with a warm numba cache and the pile
cached, twice that with neither). The full run adds N = 10^4 and the whole θ × dt grid (about
ten times as long).
"""
import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from types import SimpleNamespace

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numba  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

import common  # noqa: E402
import hsim  # noqa: E402
from hsim import gravity  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CLOUD_CONFIG = ROOT / "configs" / "cold_collapse.yaml"
PILE_CONFIG = ROOT / "configs" / "rubble_pile.yaml"
OVERLAP_TOL = 1e-9
SETTLE_TIME = 10.0
PILE_SPAN = 2.0  # dynamical times
BOX_FACTOR = 20.0  # REBOUND root box side, in cloud radii
DEFAULT_CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hsim" \
    / "error_vs_runtime_pile.npz"
CHECKPOINTS = 5  # energy error measured at 5 equally spaced times (each on a kick)

FULL = {
    "cloud_n": (2000, 10_000),
    "hsim": {"theta": (0.3, 0.5, 0.7, 1.0), "k": (25, 50, 100, 200, 400)},
    "hsim_2k": [("direct", 100), ("direct", 400)],  # the tree's share of the error (N = 2000)
    "pile": {"theta": (0.3, 0.5, 0.7, 1.0), "k": (25, 50, 100, 200, 400)},
    # (collision module, theta, k); θ = 0.2 shows what a 20x smaller force error buys REBOUND
    "rebound": [("tree", 0.5, k) for k in (50, 100, 200, 400, 800)]
    + [("linetree", 0.5, k) for k in (100, 400)] + [("tree", 0.2, 400)],
}
QUICK = {
    "cloud_n": (2000,),
    # (theta, k): the dt sweep at θ = 0.5 and 1.0, the θ sweep at k = 100
    "hsim": [(0.5, k) for k in (25, 50, 100, 200, 400)] + [(1.0, k) for k in (25, 100, 400)]
    + [(0.3, 100), (0.7, 100)],
    "hsim_2k": [("direct", 200)],
    "pile": [(0.5, k) for k in (25, 50, 100, 200)] + [(1.0, 100)],
    "rebound": [("tree", 0.5, k) for k in (50, 100, 200, 400)] + [("linetree", 0.5, 200),
                                                                  ("tree", 0.2, 200)],
}


# --- measurements shared by both codes ---------------------------------------------------

def overlaps(pos, rad):
    """Overlapping pairs and the deepest overlap (fraction of the contact distance)."""
    return common.count_overlaps(pos, rad, tol=OVERLAP_TOL)


def initial_state(scene):
    """The initial positions, velocities, masses and radii of ``scene``, by particle id."""
    st = hsim.Simulation(scene).state
    return SimpleNamespace(**{k: np.array(st[k]) for k in ("position", "velocity", "mass",
                                                           "radius")})


def energy(pos, vel, mass, G):
    """``K + W``, with W by direct summation (the same for both codes)."""
    k = 0.5 * float(np.sum(mass * np.sum(vel * vel, axis=1)))
    return k + float(gravity.potential_energy(pos, mass, G=G, method="direct"))


def momentum_error(vel, mass, p0):
    """``max_k |P_k − P_k(0)| / Σ m_i |v_i|`` (hsim's ``momentum_drift``)."""
    p = np.sum(mass[:, None] * vel, axis=0)
    scale = float(np.sum(mass * np.linalg.norm(vel, axis=1))) or 1.0
    return float(np.max(np.abs(p - p0))) / scale


def energy_error(pos, vel, mass, G, diss, e0):
    """``(K + W + E_diss − E0)/|E0|``."""
    return (energy(pos, vel, mass, G) + diss - e0) / abs(e0)


def measured(code, scene, setting, wall, cpu, pos, vel, mass, rad, errors, p0, coll, **extra):
    """One row: the final state's errors, overlaps and the timing.

    ``errors``: the energy errors at the ``CHECKPOINTS`` (the last one is the end).
    """
    n_ovl, depth = overlaps(pos, rad)
    row = {"code": code, "scene": scene, "setting": setting, "wall_s": wall, "cpu_s": cpu,
           "energy_error": errors[-1], "energy_error_max": float(np.max(np.abs(errors))),
           "momentum_error": momentum_error(vel, mass, p0), "collisions": int(coll),
           "overlaps": n_ovl, "max_depth": depth, "n": int(len(pos))}
    row.update(extra)
    return row


# --- scenes ------------------------------------------------------------------------------

def cloud_scene(n):
    """The cold cloud of ``configs/cold_collapse.yaml`` with ``n`` spheres (same radius, mass).

    Returns ``(scene dict without gravity.theta/dt, t_ff, cloud radius)``.
    """
    sc = yaml.safe_load(CLOUD_CONFIG.read_text())
    sc.pop("output", None)
    p = sc["particles"]
    n0, phi = p["generate"]["n"], p["generate"]["packing_fraction"]
    p["generate"]["n"] = n
    p["radius"] = p["radius"] * (n0 / n) ** (1 / 3)
    p["mass"] = p["mass"] * n0 / n
    rc = p["radius"] * (n / phi) ** (1 / 3)
    rho = n * p["mass"] / (4 / 3 * math.pi * rc ** 3)
    t_ff = math.sqrt(3 * math.pi / (32 * sc["gravity"]["G"] * rho))
    sc["run"] = {"until": t_ff}
    return sc, t_ff, rc


def settled_pile(cache):
    """The settled rubble pile of ``configs/rubble_pile.yaml`` at ``SETTLE_TIME`` (cached)."""
    cache = Path(cache)
    if cache.exists():
        d = np.load(cache)
        if float(d["time"]) == SETTLE_TIME:
            print(f"pile: settled state from {cache}")
            return {k: d[k] for k in d.files}
    print(f"pile: settling {PILE_CONFIG.name} to t = {SETTLE_TIME} (e = 0.5, TC rule) ...",
          flush=True)
    sim = hsim.Simulation.from_yaml(PILE_CONFIG, overrides=["output=null"])
    sim.run(until=SETTLE_TIME)
    s, st = sim.summary(), sim.state
    out = {"position": np.array(st["position"]), "velocity": np.array(st["velocity"]),
           "radius": np.array(st["radius"]), "mass": np.array(st["mass"]),
           "time": np.float64(sim.time), "collisions": np.int64(s["collisions"]),
           "wall_s": np.float64(s["wall_s"]), "cpu_s": np.float64(s["cpu_s"]),
           "energy_error": np.float64(s["energy_error"]),
           "max_overlap": np.float64(s["max_overlap"])}
    print(f"pile: settled: {s['collisions']} collisions in {s['wall_s']:.0f} s wall "
          f"({s['cpu_s']:.0f} s CPU), energy error {s['energy_error']:.2e}, "
          f"max overlap {s['max_overlap']:.1e}, status {s['status']}")
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.savez(cache, **out)
    return out


def pile_scene(pile):
    """The settled pile at rest (centre of mass removed), elastic; ``(scene, t_dyn)``."""
    m = pile["mass"]
    pos = pile["position"] - np.sum(m[:, None] * pile["position"], axis=0) / m.sum()
    vel = pile["velocity"] - np.sum(m[:, None] * pile["velocity"], axis=0) / m.sum()
    t_dyn = gravity.dynamical_time(pos, m, G=1.0)
    sc = {"name": "elastic rubble pile", "dimension": 3, "box": {"kind": "open"},
          "particles": {"position": pos.tolist(), "velocity": vel.tolist(),
                        "radius": pile["radius"].tolist(), "mass": m.tolist()},
          "collisions": {"model": "elastic"}, "run": {"until": PILE_SPAN * t_dyn}}
    return sc, t_dyn


# --- runners -----------------------------------------------------------------------------

def run_hsim(scene_name, base, unit, unit_name, theta, k, warm=False):
    """One hsim run of ``base`` with θ (``"direct"``: direct summation) and dt = unit/k to
    ``base.run.until``; its row."""
    sc = json.loads(json.dumps(base))
    t_end = sc["run"]["until"]
    G = sc.get("gravity", {}).get("G", 1.0)
    method = "direct" if theta == "direct" else "tree"
    sc["gravity"] = {"G": G, "method": method, "theta": 0.5 if method == "direct" else theta,
                     "dt": unit / k}
    if warm:  # compile / load every kernel this scene kind uses; not measured
        sc["run"]["until"] = 2 * unit / k
    sim = hsim.Simulation(sc)
    st = sim.state
    e0 = energy(st["position"], st["velocity"], st["mass"], G)
    p0 = np.sum(st["mass"][:, None] * st["velocity"], axis=0)
    if warm:
        sim.run(until=sc["run"]["until"])
        return None
    errors = []
    for j in range(1, CHECKPOINTS + 1):  # each checkpoint falls on a kick (k is a multiple)
        sim.run(until=t_end * j / CHECKPOINTS)
        if sim.gravity.open:
            raise RuntimeError(f"{scene_name}: stopped mid-step at t = {sim.time} (dt = "
                               f"{unit / k}); the velocities would not be synchronised")
        st = sim.state
        errors.append(energy_error(st["position"], st["velocity"], st["mass"], G,
                                   sim.diagnostics()["energy_dissipated"], e0))
    s = sim.summary()
    setting = "direct" if method == "direct" else f"theta={theta}"
    return measured("hsim", scene_name, f"{setting} dt={unit_name}/{k}", s["wall_s"],
                    s["cpu_s"], st["position"], st["velocity"], st["mass"], st["radius"], errors,
                    p0, s["collisions"],
                    energy_error_self=s["energy_error"], max_overlap_self=s["max_overlap"],
                    status=s["status"], kicks=sim.gravity.kicks, theta=theta, k=k)


def _restitution_callback(rebound, e, mu):
    """A compiled ``double cor(reb_simulation*, double v)``: returns e, logs the energy lost.

    It adds ``(μ/2)(1 − e²) v²`` (v: normal approach speed) to ``sim.energy_offset``, which
    ``sim.energy()`` includes and the hardsphere resolver leaves alone.
    """
    from numba import types
    slot = rebound.Simulation.energy_offset.offset
    assert slot % 8 == 0
    slot //= 8
    loss = 0.5 * mu * (1.0 - e * e)

    @numba.cfunc(types.float64(types.CPointer(types.float64), types.float64))
    def cor(sim, v):
        sim[slot] += loss * v * v
        return e

    return cor


def run_rebound(scene_name, n, t_ff, rc, collision, k, theta=0.5):
    """REBOUND on the same cloud: tree gravity, hardsphere collisions, leapfrog dt = t_ff/k."""
    import rebound
    sc, _, _ = cloud_scene(n)
    p = initial_state(sc)
    G = sc["gravity"]["G"]
    e = sc["collisions"]["e"]
    if not np.all(p.mass == p.mass[0]):
        raise ValueError("the REBOUND restitution callback assumes equal masses")
    sim = rebound.Simulation()
    sim.rand_seed = 1  # REBOUND seeds from the clock otherwise; fixed, runs repeat
    sim.G = G
    sim.integrator = "leapfrog"
    sim.gravity = "tree"
    sim.opening_angle2 = theta ** 2
    sim.collision = collision
    sim.collision_resolve = "hardsphere"
    sim.track_energy_offset = 1
    cor = _restitution_callback(rebound, e, 0.5 * p.mass[0])
    sim._corfp = rebound.simulation.CORFF(cor.address)  # the compiled callback, no Python
    sim._coefficient_of_restitution = sim._corfp
    sim.root_size = BOX_FACTOR * rc
    sim.boundary = "open"
    for x, v, m, r in zip(p.position, p.velocity, p.mass, p.radius):
        sim.add(m=float(m), r=float(r), x=float(x[0]), y=float(x[1]), z=float(x[2]),
                vx=float(v[0]), vy=float(v[1]), vz=float(v[2]))
    sim.dt = t_ff / k
    e0 = energy(p.position, p.velocity, p.mass, G)
    p0 = np.sum(p.mass[:, None] * p.velocity, axis=0)
    wall = cpu = 0.0
    errors = []
    for j in range(1, CHECKPOINTS + 1):
        w0, c0 = time.perf_counter(), time.process_time()
        sim.integrate(t_ff * j / CHECKPOINTS)
        wall, cpu = wall + time.perf_counter() - w0, cpu + time.process_time() - c0
        pos, vel, mass, rad = _rebound_arrays(sim)
        errors.append(energy_error(pos, vel, mass, G, float(sim.energy_offset), e0))
    return measured("rebound", scene_name, f"{collision} theta={theta} dt=t_ff/{k}", wall, cpu,
                    pos, vel, mass, rad, errors, p0, sim.collisions_log_n, lost=n - sim.N,
                    theta=theta, k=k, t_end=sim.t)


def _rebound_arrays(sim):
    """Positions, velocities, masses and radii of a REBOUND simulation as arrays."""
    n = sim.N
    pos, vel = np.zeros((n, 3)), np.zeros((n, 3))
    mass, rad = np.zeros(n), np.zeros(n)
    sim.serialize_particle_data(xyz=pos, vxvyvz=vel, m=mass, r=rad)
    return pos, vel, mass, rad


def force_errors(n, theta, with_rebound=True):
    """RMS relative tree force error at t = 0 of hsim and (if wanted and present) REBOUND."""
    sc, t_ff, rc = cloud_scene(n)
    p = initial_state(sc)
    exact = gravity.accelerations(p.position, p.mass, method="direct")
    norm = np.linalg.norm(exact, axis=1)

    def rms(a):
        return float(np.sqrt(np.mean((np.linalg.norm(a - exact, axis=1) / norm) ** 2)))

    out = {"hsim": rms(gravity.accelerations(p.position, p.mass, method="tree", theta=theta))}
    if not with_rebound:
        return out
    try:
        import rebound
    except ImportError:
        return out
    sim = rebound.Simulation()
    sim.integrator, sim.gravity, sim.opening_angle2 = "leapfrog", "tree", theta ** 2
    sim.root_size = BOX_FACTOR * rc
    sim.boundary = "open"
    for x, m in zip(p.position, p.mass):
        sim.add(m=float(m), x=float(x[0]), y=float(x[1]), z=float(x[2]))
    sim.dt = 1e-9 * t_ff  # a cold cloud does not move in the first half drift (DKD)
    sim.steps(1)
    acc = np.array([[q.ax, q.ay, q.az] for q in sim.particles])
    out["rebound"] = rms(acc)
    return out


# --- reporting ---------------------------------------------------------------------------

PLOT_FLOOR = {"energy_error_max": 1e-8, "momentum_error": 1e-7}
COLUMNS = ("code", "scene", "setting", "wall_s", "cpu_s", "energy_error", "energy_error_max",
           "momentum_error", "collisions", "overlaps", "max_depth")


def table(rows):
    """A markdown table of the rows."""
    head = "| " + " | ".join(COLUMNS) + " |"
    lines = [head, "|" + "---|" * len(COLUMNS)]
    for r in rows:
        cells = []
        for c in COLUMNS:
            v = r[c]
            if c in ("wall_s", "cpu_s"):
                cells.append(f"{v:.2f}")
            elif c in ("energy_error", "energy_error_max", "momentum_error"):
                cells.append(f"{v:.2e}")
            elif c == "max_depth":
                cells.append(f"{v:.2f}" if v else "0")
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def equal_error(rows, scene, clock="wall_s"):
    """Per REBOUND run: hsim's cheapest run whose max |energy error| is at most REBOUND's."""
    key = "energy_error_max"
    h = [r for r in rows if r["code"] == "hsim" and r["scene"] == scene]
    lines = []
    for r in (r for r in rows if r["code"] == "rebound" and r["scene"] == scene):
        ok = [x for x in h if x[key] <= r[key]]
        if not ok:
            lines.append(f"- REBOUND {r['setting']}: |dE| = {r[key]:.1e} in "
                         f"{r[clock]:.1f} s; no hsim run reached it")
            continue
        best = min(ok, key=lambda x: x[clock])
        lines.append(
            f"- REBOUND {r['setting']}: |dE| = {r[key]:.1e}, {r[clock]:.1f} s "
            f"({r['overlaps']} overlaps, {r['collisions']} collisions) | hsim {best['setting']}: "
            f"|dE| = {best[key]:.1e}, {best[clock]:.2f} s ({best['overlaps']} "
            f"overlaps, {best['collisions']} collisions) | REBOUND/hsim = "
            f"{r[clock] / best[clock]:.1f}x")
    return lines


def plot(rows, path, clock="wall_s"):
    """Work–precision diagram: per scene, |energy error| and momentum error vs ``clock``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    fig, axes = plt.subplots(len(scenes), 2, figsize=(11, 3.6 * len(scenes)), squeeze=False)
    colors = {0.3: "tab:blue", 0.5: "tab:green", 0.7: "tab:orange", 1.0: "tab:red",
              "direct": "tab:gray"}
    for row_axes, scene in zip(axes, scenes):
        rs = [r for r in rows if r["scene"] == scene]
        for ax, key, label in zip(row_axes, ("energy_error_max", "momentum_error"),
                                  ("max |relative energy error|", "momentum error")):
            floor = PLOT_FLOOR[key]  # round-off values (direct summation) sit on the floor
            for theta in sorted({r["theta"] for r in rs if r["code"] == "hsim"}, key=str):
                pts = sorted((r["k"], r[clock], max(abs(r[key]), floor)) for r in rs
                             if r["code"] == "hsim" and r["theta"] == theta)
                ax.plot([p[1] for p in pts], [p[2] for p in pts],
                        "D:" if theta == "direct" else "o-", ms=4, color=colors.get(theta, "k"),
                        label="hsim direct" if theta == "direct" else f"hsim θ={theta}")
                if theta in (0.5, "direct"):
                    for kk, x, y in pts:
                        ax.annotate(f"/{kk}", (x, y), fontsize=6, xytext=(3, -8),
                                    textcoords="offset points", color=colors[theta])
            groups = sorted({(r["setting"].split()[0], r["theta"]) for r in rs
                             if r["code"] == "rebound"}, key=lambda g: (g[0], -g[1]))
            for coll, theta in groups:
                pts = sorted((r["k"], r[clock], max(abs(r[key]), floor)) for r in rs
                             if r["code"] == "rebound" and r["theta"] == theta
                             and r["setting"].split()[0] == coll)
                if pts:
                    ax.plot([p[1] for p in pts], [p[2] for p in pts],
                            ("s" if coll == "tree" else "^") + "--", ms=5,
                            color="k" if theta == 0.5 else "tab:purple",
                            mfc="none" if coll == "linetree" else None,
                            label=f"REBOUND {coll} θ={theta}")
                    for kk, x, y in pts:
                        ax.annotate(f"/{kk}", (x, y), fontsize=7, xytext=(3, 3),
                                    textcoords="offset points")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(f"{'wall' if clock == 'wall_s' else 'CPU'} time of the run [s]")
            ax.set_ylabel(label)
            if any(abs(r[key]) < floor for r in rs):
                ax.axhline(floor, color="0.6", lw=0.8)
                ax.annotate(f"below {floor:g} (round-off)", (0.01, floor), fontsize=6,
                            xycoords=("axes fraction", "data"), xytext=(0, 3),
                            textcoords="offset points", color="0.4")
            ax.set_title(f"{scene}: {label}", fontsize=10)
            ax.grid(True, which="both", alpha=0.3)
        row_axes[0].legend(fontsize=7)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --- main --------------------------------------------------------------------------------

def grid(spec):
    """``(theta, k)`` pairs from a list of them or a ``{theta, k}`` product."""
    if isinstance(spec, dict):
        return [(t, k) for t in spec["theta"] for k in spec["k"]]
    return list(spec)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 2000 and a coarse grid")
    ap.add_argument("--json", help="write the rows here (rewritten after every run)")
    ap.add_argument("--png", default="error_vs_runtime.png", help="the figure")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="time axis of the figure (default wall)")
    ap.add_argument("--cache", default=str(DEFAULT_CACHE),
                    help=f"settled rubble pile, made if missing (default {DEFAULT_CACHE})")
    ap.add_argument("--no-rebound", action="store_true", help="hsim only")
    ap.add_argument("--scenes", default="cloud,pile", help="cloud, pile or both")
    args = ap.parse_args(argv)
    spec = QUICK if args.quick else FULL
    scenes = set(args.scenes.split(","))
    have_rebound = False
    if not args.no_rebound:
        try:
            import rebound
            have_rebound = True
            print(f"REBOUND {rebound.__version__}")
        except ImportError:
            print("REBOUND not installed: hsim only (pip install rebound)")
    t_start = time.perf_counter()
    rows = []

    def add(row):
        rows.append(row)
        print(f"  {row['code']:8s} {row['scene']:9s} {row['setting']:32s} wall {row['wall_s']:7.2f}"
              f" cpu {row['cpu_s']:7.2f}  dE {row['energy_error']:+.2e} "
              f"(max {row['energy_error_max']:.1e})  dP "
              f"{row['momentum_error']:.1e}  coll {row['collisions']:8d}  ovl {row['overlaps']}"
              f" ({row['max_depth']:.2f})  [{time.perf_counter() - t_start:.0f} s]", flush=True)
        if args.json:
            Path(args.json).write_text(json.dumps(rows, indent=1))

    if "cloud" in scenes:
        for n in spec["cloud_n"]:
            name = f"cloud{n // 1000}k"
            base, t_ff, rc = cloud_scene(n)
            fe = force_errors(n, 0.5, have_rebound)
            print(f"{name}: N = {n}, R = {base['particles']['radius']:.5f}, t_ff = {t_ff:.4f}; "
                  "RMS tree force error at t = 0, θ = 0.5: "
                  + ", ".join(f"{c} {v:.1e}" for c, v in fe.items()), flush=True)
            run_hsim(name, base, t_ff, "t_ff", 0.5, 25, warm=True)
            extra = spec["hsim_2k"] if n == 2000 else []
            for theta, k in grid(spec["hsim"]) + extra:
                add(run_hsim(name, base, t_ff, "t_ff", theta, k))
            if have_rebound:
                for coll, theta, k in spec["rebound"]:
                    add(run_rebound(name, n, t_ff, rc, coll, k, theta))
    if "pile" in scenes:
        pile = settled_pile(args.cache)
        base, t_dyn = pile_scene(pile)
        print(f"pile: N = {len(pile['mass'])}, settled to t = {float(pile['time'])}, "
              f"t_dyn = {t_dyn:.3f}, measured over {PILE_SPAN} t_dyn", flush=True)
        run_hsim("pile", base, t_dyn, "t_dyn", 0.5, 25, warm=True)
        for theta, k in grid(spec["pile"]):
            add(run_hsim("pile", base, t_dyn, "t_dyn", theta, k))

    print()
    print(table(rows))
    for scene in dict.fromkeys(r["scene"] for r in rows):
        lines = equal_error(rows, scene)
        if lines:
            print(f"\n{scene}: hsim at equal (or lower) energy error, wall time:")
            print("\n".join(lines))
            print(f"{scene}: the same in CPU time:")
            print("\n".join(equal_error(rows, scene, "cpu_s")))
    if rows:
        plot(rows, args.png, "wall_s" if args.clock == "wall" else "cpu_s")
        print(f"\nfigure: {args.png}; total {time.perf_counter() - t_start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
