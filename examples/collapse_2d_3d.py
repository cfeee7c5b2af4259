"""Inelastic collapse in 2D and 3D: the nearly collinear three-body collapse, and a cooling gas.

Reproduces Zhou & Kadanoff (1996), Phys. Rev. E 54, 623: the collinear three-body collapse
survives transverse perturbations only for e < 9 − 4√5 = 0.0557, survives small enough ones for
9 − 4√5 < e < 7 − 4√3 = 0.0718, and does not exist above 7 − 4√3; and McNamara & Young (1994,
1996): a freely cooling 2D gas collapses along nearly straight chains, which the TC rule of
Luding & McNamara (1998) removes, leaving Haff's law (docs/theory.md §3, §5).

Run::

    python examples/collapse_2d_3d.py --quick --json collapse_2d_3d.json --png collapse_2d_3d.png

``--quick`` (3 three-body starts per cell, e = 0.5 and 0.7 for the gas; under a minute) or the
default (6 starts, e = 0.5…0.8). ``--workers`` sets the sweep's processes. It prints, per
detector, the collapsed/started three-body runs in a table of e against dimension and ε
(headline: every start collapses below 9 − 4√5, none above 7 − 4√3), then per cooling gas the
collapse time, collisions per particle, cluster size and aspect ratio, and the runs with and
without TC. ``--json`` writes every number; ``--png`` (default collapse_2d_3d.png) writes the
fraction of collapsing starts against e, and E(t)/E(0) with and without TC against Haff.

1. **Three bodies.** The three-ball line of configs/three_ball_collapse.yaml
   (x = 0, 2, 4.3; v = 0.9, −0.1, −0.8) is perturbed off the line: every transverse position
   and velocity component gets ε·N(0, 1) (numpy seed = draw number), then the mean velocity is
   removed. Each (e, dimension, ε, draw) is one run of an ``hsim.sweep`` grid, with two
   detectors: the scene default (window 1e-9 σ/v_rms, burst 10) and a tuned one (window 1e-6,
   burst 4) that fires while the gaps are still ~1e-12, far above round-off.
2. **Freely cooling gas**: N = 10^4 disks (R = 1/2), φ = 0.25, periodic, T = 1, e = 0.5…0.8,
   default detection, run until it reports a collapse: the collisions per particle by then,
   the particles in the collapsing cluster (``report["particles"]``) and its shape, the aspect
   ratio sqrt(I_max/I_min) of the gyration tensor of their (minimum-image) positions. The same
   gases (the same seed, derived from e alone: ``seed.by: [collisions.e]``) are run again
   through a sweep with ``collapse: {action: tc, tc: 1e-5}`` to twice the collapse time,
   writing the kinetic energy, so that the energy decay with and without TC can be plotted
   against Haff's law T = T0/(1 + t/t0)², 1/t0 = (1 − e²) ω0/(2d).
"""
import argparse
import itertools
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import hsim
from hsim import theory
from hsim.io.h5md import read_observable
from hsim.sweep import derive_seed, run_sweep

E_ZK = 9 - 4 * math.sqrt(5)
E_C = 7 - 4 * math.sqrt(3)
X0 = (0.0, 2.0, 4.3)
V0 = (0.9, -0.1, -0.8)
TUNED = {"window": 1e-6, "burst": 4}
PHI, N_GAS, TC = 0.25, 10_000, 1e-5


def perturbed_start(dim, eps, draw):
    """The three-ball line with transverse positions and velocities eps·N(0, 1)."""
    rng = np.random.default_rng(draw)
    x, v = np.zeros((3, dim)), np.zeros((3, dim))
    x[:, 0], v[:, 0] = X0, V0
    x[:, 1:] = eps * rng.standard_normal((3, dim - 1))
    v[:, 1:] = eps * rng.standard_normal((3, dim - 1))
    v -= v.mean(axis=0)
    return x.tolist(), v.tolist()


def three_body(es, dims, epss, draws, workers, out):
    """The three-body grid as one sweep; returns the rows."""
    starts = [(d, eps, k, *perturbed_start(d, eps, k)) for d in dims for eps in epss
              for k in range(draws)]
    sweep = {
        "name": "nearly collinear three-body collapse",
        "base": {"dimension": 2, "box": {"kind": "open"},
                 "particles": {"position": [[0.0, 0.0]], "velocity": [[0.0, 0.0]]},
                 "collisions": {"model": "restitution", "e": 0.05}, "run": {"until": 100.0}},
        "grid": {"collisions.e": es},
        "zip": [{"dimension": [s[0] for s in starts], "particles.position": [s[3] for s in starts],
                 "particles.velocity": [s[4] for s in starts], "_eps": [s[1] for s in starts],
                 "_draw": [s[2] for s in starts]},
                {"collapse.window": [None, TUNED["window"]],
                 "collapse.burst": [10, TUNED["burst"]], "_detector": ["default", "tuned"]}],
        "output": {"dir": str(out / "three_body"), "table": "three_body.csv"}}
    return run_sweep(sweep, workers=workers, progress=sys.stderr.isatty()).rows


def gas_scene(e, collapse=None, until=1e5, output=None):
    s = {"name": "freely cooling 2D gas", "dimension": 2, "box": {"kind": "periodic"},
         "particles": {"generate": {"n": N_GAS, "packing_fraction": PHI, "temperature": 1.0,
                                    "seed": 1}, "radius": 0.5, "mass": 1.0},
         "collisions": {"model": "restitution", "e": e}, "run": {"until": until}}
    if collapse:
        s["collapse"] = collapse
    if output:
        s["output"] = output
    return s


def cluster_shape(x, box):
    """Gyration tensor of positions unwrapped around the first one: (aspect, length, width)."""
    d = x - x[0]
    d -= box * np.round(d / box)
    d -= d.mean(axis=0)
    w = np.linalg.eigvalsh(d.T @ d / len(d))
    lo, hi = max(w[0], 1e-30), w[-1]
    return float(math.sqrt(hi / lo)), float(math.sqrt(12 * hi)), float(math.sqrt(12 * lo))


def gas_until_collapse(e, seed):
    """Run the gas with the default detector until it collapses; the report and its analysis."""
    scene = gas_scene(e)
    scene["particles"]["generate"]["seed"] = seed
    sim = hsim.Simulation(scene, log_capacity=4_000_000)
    t0 = time.perf_counter()
    status = sim.run(until=1e5)
    wall = time.perf_counter() - t0
    s = sim.summary()
    row = {"e": e, "seed": seed, "status": status, "time": s["time"],
           "collisions_per_particle": 2 * s["collisions"] / s["n_particles"],
           "energy_ratio": s["energy_final"] / s["energy_initial"], "wall_s": wall,
           "max_overlap": s["max_overlap"]}
    r = sim.collapse_report
    if r is None:
        return row
    ids = np.array(r["particles"])
    x = sim.state["position"][ids]
    box = np.asarray(sim.scene.box.size, float)
    aspect, length, width = cluster_shape(x, box)
    burst = set(ids.tolist())
    log = sim.collision_log
    tail = [c for c in log if c[0] in burst or c[1] in burst][-r["collisions_in_burst"]:]
    zero = sum(1 for a, b in itertools.pairwise(tail) if b[2] == a[2])
    ulp = float(np.spacing(box.max()))
    row.update({"cluster_size": len(ids), "aspect_ratio": aspect, "cluster_length": length,
                "cluster_width": width, "trigger": r["trigger"],
                "collisions_in_burst": r["collisions_in_burst"], "last_gap": r["last_gap"],
                "last_relative_speed": r["last_relative_speed"], "window": r["window"],
                "zero_intervals_in_burst": zero, "position_ulp": ulp,
                "roundoff_time": ulp / max(r["last_relative_speed"], 1e-300),
                "log_complete": len(log) == s["collisions"]})
    return row


def haff(t, e):
    """Haff's law T/T0 = 1/(1 + t/t0)², 1/t0 = (1 − e²) ω0/(2d), with the Enskog rate ω0 of
    disks at φ and T0 = 1 (docs/theory.md §4–5)."""
    t0 = 2 * 2 / ((1 - e * e) * theory.enskog_rate(PHI, 2))
    return 1.0 / (1 + t / t0) ** 2


def gas_with_and_without_tc(rows, workers, out):
    """Re-run each gas to 2 t_collapse with and without TC through one sweep, with energies."""
    done = [r for r in rows if r["status"] == "collapsed"]
    if not done:
        return []
    sweep = {
        "name": "cooling gas with and without TC",
        "base": gas_scene(0.5, output={"path": "x.h5", "every": 1.0}),
        "grid": {"collapse": [{"action": "stop"}, {"action": "tc", "tc": TC}]},
        "zip": [{"collisions.e": [r["e"] for r in done],
                 "run.until": [2 * r["time"] for r in done],
                 "output.every": [r["time"] / 40 for r in done],
                 "output.checkpoint_every": [2 * r["time"] for r in done]}],
        "seed": {"by": ["collisions.e"]},  # the same gas with and without TC
        "output": {"dir": str(out / "gas"), "table": "gas.json"}}
    result = run_sweep(sweep, workers=workers, progress=sys.stderr.isatty())
    curves = []
    for run, row in zip(result.runs, result.rows):
        _, t, ke = read_observable(run["scene"]["output"]["path"], "kinetic_energy")
        curves.append({"e": row["collisions.e"], "action": row["collapse"]["action"],
                       "status": row["status"], "time": row["time"],
                       "collisions_per_particle": row["collisions_per_particle"],
                       "energy_ratio": row["energy_ratio"], "t": t.tolist(),
                       "E": (ke / ke[0]).tolist()})
    return curves


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="fewer three-body starts, e = 0.5, 0.7")
    p.add_argument("--json", metavar="PATH", help="write the numbers here")
    p.add_argument("--png", metavar="PATH", default="collapse_2d_3d.png")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("--out", metavar="DIR", help="sweep output directory (default: a temp dir)")
    args = p.parse_args(argv)
    out = Path(args.out or tempfile.mkdtemp(prefix="hsim_collapse_"))
    t_start = time.perf_counter()
    if args.quick:
        es, epss, draws, gas_es = [0.04, 0.05, 0.06, 0.07, 0.075, 0.09], [1e-6, 1e-3, 1e-2], 3, \
            [0.5, 0.7]
    else:
        es = [0.02, 0.04, 0.05, 0.055, 0.058, 0.062, 0.066, 0.07, 0.075, 0.08, 0.1]
        epss, draws, gas_es = [1e-8, 1e-6, 1e-4, 1e-3, 1e-2], 6, [0.5, 0.6, 0.7, 0.8]
    rows = three_body(es, [2, 3], epss, draws, args.workers, out)
    table = {}
    for r in rows:
        key = (r["_detector"], r["dimension"], r["collisions.e"], r["_eps"])
        n, c = table.get(key, (0, 0))
        table[key] = (n + 1, c + (r["status"] == "collapsed"))
    # the seed the TC sweep derives for this e (seed.by: [collisions.e]): the same gases
    gas = [gas_until_collapse(e, derive_seed({"collisions.e": e})) for e in gas_es]
    healthy = gas_until_collapse_limited(0.9, 1, per_particle=20)
    curves = gas_with_and_without_tc(gas, args.workers, out)
    wall = time.perf_counter() - t_start

    print(f"nearly collinear three-body collapse: collapsed / starts (9 − 4√5 = {E_ZK:.4f}, "
          f"7 − 4√3 = {E_C:.4f})")
    for det in ("tuned", "default"):
        print(f"  detector {det}" + ("" if det == "tuned" else " (misses: see the report)"))
        print("   e       " + "  ".join(f"{d}D ε={eps:.0e}" for d in (2, 3) for eps in epss))
        for e in es:
            cells = []
            for d in (2, 3):
                for eps in epss:
                    n, c = table[(det, d, e, eps)]
                    cells.append(f"{c}/{n}".rjust(len(f"{d}D ε={eps:.0e}")))
            print(f"   {e:<6g}  " + "  ".join(cells))
    print(f"\nfreely cooling gas: N = {N_GAS}, φ = {PHI}, periodic, default detector")
    print("   e    status     t_collapse  coll/particle  E/E0      cluster  aspect  "
          "zero-dt in burst  last gap   ulp(L)    wall s")
    for g in gas:
        if g["status"] != "collapsed":
            print(f"   {g['e']:<4g} {g['status']:10s} {g['time']:10.4f}  "
                  f"{g['collisions_per_particle']:13.1f}  {g['energy_ratio']:.2e}  (no collapse)")
            continue
        print(f"   {g['e']:<4g} {g['status']:10s} {g['time']:10.4f}  "
              f"{g['collisions_per_particle']:13.1f}"
              f"  {g['energy_ratio']:.2e}  {g['cluster_size']:7d}  {g['aspect_ratio']:6.1f}"
              f"  {g['zero_intervals_in_burst']:3d} of {g['collisions_in_burst']:<3d}       "
              f"{g['last_gap']:.1e}    {g['position_ulp']:.1e}  {g['wall_s']:6.1f}")
    print(f"   e = 0.9 (healthy, {healthy['collisions_per_particle']:.0f} collisions per particle):"
          f" {healthy['status']}")
    if curves:
        print("\nwith and without TC (tc = 1e-5), to twice the collapse time:")
        print("   e    action  status     t          coll/particle  E/E0")
        for c in curves:
            print(f"   {c['e']:<4g} {c['action']:6s}  {c['status']:10s} {c['time']:9.3f}  "
                  f"{c['collisions_per_particle']:13.1f}  {c['energy_ratio']:.2e}")
    print(f"\nwall time {wall:.1f} s (sweep output in {out})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"three_body": [{"detector": k[0], "dimension": k[1], "e": k[2],
                                       "eps": k[3], "starts": v[0], "collapsed": v[1]}
                                      for k, v in table.items()],
                       "e_zk": E_ZK, "e_c": E_C, "tuned_detector": TUNED, "gas": gas,
                       "healthy_gas": healthy,
                       "tc_curves": [{k: v for k, v in c.items() if k not in ("t", "E")}
                                     for c in curves], "wall_s": wall}, f, indent=2)
    plot(args.png, es, epss, table, gas, curves)
    return 0


def gas_until_collapse_limited(e, seed, per_particle):
    """A healthy (homogeneous) stretch of an e = 0.9 gas: must not report a collapse."""
    scene = gas_scene(e)
    scene["particles"]["generate"]["seed"] = seed
    sim = hsim.Simulation(scene)
    status = sim.run(events=per_particle * N_GAS // 2)
    s = sim.summary()
    return {"e": e, "status": status, "time": s["time"],
            "collisions_per_particle": 2 * s["collisions"] / s["n_particles"]}


def plot(png, es, epss, table, gas, curves):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    a = ax[0]
    for d, marker in ((2, "o"), (3, "s")):
        for eps in epss:
            frac = [table[("tuned", d, e, eps)][1] / table[("tuned", d, e, eps)][0] for e in es]
            a.plot(es, frac, marker + "-", ms=4, label=f"{d}D ε = {eps:.0e}")
    a.axvline(E_ZK, color="k", ls="--", lw=0.8)
    a.axvline(E_C, color="k", ls=":", lw=0.8)
    a.set_xlabel("e  (dashed 9 − 4√5, dotted 7 − 4√3)")
    a.set_ylabel("fraction of perturbed starts that collapse")
    a.set_title("nearly collinear three-body collapse")
    a.legend(fontsize=6)
    a = ax[1]
    for c in curves:
        style = "-" if c["action"] == "tc" else "--"
        a.loglog(np.array(c["t"][1:]), c["E"][1:], style,
                 label=f"e = {c['e']:g} {c['action']}" + (" (collapsed)" if c["status"] ==
                                                           "collapsed" else ""))
    for g in gas:
        t = np.logspace(-1, math.log10(2 * max(x["time"] for x in gas)), 100)
        a.loglog(t, haff(t, g["e"]), "k:", lw=0.7)
    a.set_xlabel("time")
    a.set_ylabel("E(t)/E(0)  (dotted: Haff)")
    a.set_title(f"cooling gas, N = {N_GAS}, φ = {PHI}")
    a.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    print(f"wrote {png}")


if __name__ == "__main__":
    sys.exit(main())
