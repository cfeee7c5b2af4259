"""Cluster growth in a sticking gas: ballistic cluster–cluster aggregation in the event engine.

Reproduces the growth of rigid aggregates in a gas of sticking monomers
(configs/aggregation_gas.yaml: 4000 monomers, φ = 0.004, periodic, ``collisions: stick``;
rigid bodies as in Richardson 1995, docs/theory.md §6): the cluster-size distribution over
time and the late-time growth exponent z of the mean size, S ∝ t^z. No theory line is drawn:
the Smoluchowski constant kernel does not apply (the ballistic kernel ``K ∝ (R_i + R_j)² v_rel``
grows with size) and the gas cools as every stick dissipates, so the measured exponent is
reported as is.

Run::

    python examples/aggregation_gas.py --quick --json agg.json --png aggregation_gas.png
    python examples/aggregation_gas.py --seeds 4 --json agg.json     # an ensemble of seeds

``--quick`` is one run of the config (under a minute); the default averages ``--seeds`` runs.
It prints, at 30 times, the number of bodies, the mean size ``S = N/N_bodies``, the
weight-average size ``Σ s²/Σ s`` and the largest cluster; the size distribution in bins of
powers of two at six times; the growth exponent (headline: ``z = 1.41`` with ``--quick``,
least squares of ``ln S`` on ``ln t`` over ``t ≥ t_end/4``); and the worst conservation errors
(momentum, angular momentum, energy, overlap). ``--json`` writes every number; ``--png``
(default aggregation_gas.png) writes S and S_w against t with the fitted power law, and the
size distribution at the end.
"""
import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

import hsim

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "aggregation_gas.yaml"
N_SAMPLES = 30


def run_one(config, seed, until):
    """One run; returns its cluster-size history and conservation figures."""
    over = [f"particles.generate.seed={seed}"]
    if until is not None:
        over.append(f"run.until={until}")
    scene = hsim.load_scene(config, over)
    t_end = scene.run.until
    sim = hsim.Simulation(scene, observe_every=t_end / N_SAMPLES)
    t0 = time.perf_counter()
    sim.run(until=t_end)
    wall = time.perf_counter() - t0
    s = sim.summary()
    return {"seed": seed, "history": sim.cluster_size_distribution(), "wall_s": wall,
            "n_monomers": s["n_particles"], "box": list(scene.box.size),
            "conservation": {k: s[k] for k in ("momentum_drift", "angular_momentum_error",
                                               "energy_error", "max_overlap")},
            "merges": s["merges"], "energy_dissipated": s["energy_dissipated"],
            "energy_initial": s["energy_initial"], "status": s["status"]}


def fit_exponent(t, S, t_end):
    """``z`` of ``S ∝ t^z`` by least squares of ``ln S`` on ``ln t`` for ``t ≥ t_end/4``."""
    t = np.asarray(t)
    S = np.asarray(S)
    sel = (t >= 0.25 * t_end) & (t > 0)
    z, _ = np.polyfit(np.log(t[sel]), np.log(S[sel]), 1)
    return float(z), [float(t[sel].min()), float(t[sel].max())]


def log_bins(sizes):
    """Counts of clusters in size bins [1], [2,3], [4,7], [8,15], ... (powers of two)."""
    out = {}
    for s, k in sizes.items():
        b = 2 ** int(math.floor(math.log2(s)))
        key = f"{b}-{2 * b - 1}" if b > 1 else "1"
        out[key] = out.get(key, 0) + k
    return dict(sorted(out.items(), key=lambda kv: int(kv[0].split("-")[0])))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="one run of the config (seconds)")
    ap.add_argument("--seeds", type=int, default=4, help="ensemble size without --quick")
    ap.add_argument("--config", default=str(CONFIG))
    ap.add_argument("--until", type=float, default=None, help="override run.until")
    ap.add_argument("--json", default=None, help="write the results here")
    ap.add_argument("--png", default="aggregation_gas.png", help="the figure ('' for none)")
    args = ap.parse_args(argv)
    base = hsim.load_scene(args.config).particles.generate.seed
    seeds = [base] if args.quick else [base + k for k in range(args.seeds)]
    runs = [run_one(args.config, s, args.until) for s in seeds]
    times = [h["time"] for h in runs[0]["history"]]
    nb = np.array([[h["n_bodies"] for h in r["history"]] for r in runs], float)
    mean = np.array([[h["mean_size"] for h in r["history"]] for r in runs])
    wmean = np.array([[h["weighted_mean_size"] for h in r["history"]] for r in runs])
    largest = np.array([[h["largest"] for h in r["history"]] for r in runs], float)
    t_end = times[-1]
    z, span = fit_exponent(times, mean.mean(axis=0), t_end)
    zw, _ = fit_exponent(times, wmean.mean(axis=0), t_end)
    n = runs[0]["n_monomers"]
    print(f"# aggregation gas: {n} monomers, box {runs[0]['box'][0]:.4g}^{len(runs[0]['box'])}, "
          f"{len(runs)} run(s), wall {sum(r['wall_s'] for r in runs):.1f} s")
    print(f"{'t':>8} {'n_bodies':>9} {'mean S':>8} {'S_w':>8} {'largest':>8}")
    for k, t in enumerate(times):
        print(f"{t:8.2f} {nb[:, k].mean():9.1f} {mean[:, k].mean():8.3f} "
              f"{wmean[:, k].mean():8.3f} {largest[:, k].mean():8.1f}")
    print("# cluster-size distribution (counts in size bins, first run):")
    for k in np.unique(np.linspace(0, len(times) - 1, 6).round().astype(int)):
        h = runs[0]["history"][k]
        print(f"  t = {h['time']:7.2f}: {log_bins(h['sizes'])}")
    print(f"# growth exponent S ~ t^z over t in [{span[0]:.4g}, {span[1]:.4g}]: z = {z:.3f} "
          f"(number mean), {zw:.3f} (weight mean)")
    worst = {k: max(abs(r["conservation"][k]) for r in runs) for k in runs[0]["conservation"]}
    print("# worst conservation over the runs: " + ", ".join(f"{k} {v:.2e}"
                                                          for k, v in worst.items()))
    if args.json:
        out = {"config": str(args.config), "n_monomers": n, "seeds": seeds,
               "times": times, "n_bodies": nb.mean(axis=0).tolist(),
               "mean_size": mean.mean(axis=0).tolist(),
               "weighted_mean_size": wmean.mean(axis=0).tolist(),
               "largest": largest.mean(axis=0).tolist(),
               "growth_exponent": z, "growth_exponent_weighted": zw, "fit_range": span,
               "distributions": [{"seed": r["seed"],
                                  "history": [{"time": h["time"],
                                               "sizes": {str(s): c for s, c in h["sizes"].items()}}
                                              for h in r["history"]]} for r in runs],
               "conservation": worst, "wall_s": [r["wall_s"] for r in runs]}
        Path(args.json).write_text(json.dumps(out, indent=1))
        print(f"# wrote {args.json}")
    if args.png:
        plot(args.png, times, mean.mean(axis=0), wmean.mean(axis=0), z, span,
             runs[0]["history"][-1]["sizes"])


def plot(png, times, mean, wmean, z, span, sizes):
    """S and S_w against t (log-log) with the fitted power law; the final size distribution."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = np.asarray(times)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    a = ax[0]
    a.loglog(t[1:], mean[1:], "o", ms=4, label="mean size S = N/N_bodies")
    a.loglog(t[1:], wmean[1:], "s", ms=4, label="weight-mean size Σs²/Σs")
    sel = (t >= span[0]) & (t <= span[1])
    a.loglog(t[sel], mean[sel][-1] * (t[sel] / t[sel][-1]) ** z, "k-", lw=1,
             label=f"fit S ∝ t^{z:.2f}")
    a.set_xlabel("t")
    a.set_ylabel("cluster size (monomers)")
    a.set_title("cluster growth")
    a.legend(fontsize=8)
    a = ax[1]
    s = np.array(sorted(sizes))
    a.loglog(s, [sizes[k] for k in s], "o", ms=4)
    a.set_xlabel("cluster size s")
    a.set_ylabel("number of clusters")
    a.set_title(f"size distribution at t = {t[-1]:g}")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    print(f"# wrote {png}")


if __name__ == "__main__":
    main()
