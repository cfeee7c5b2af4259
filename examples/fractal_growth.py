"""Fractal dimension of ballistic aggregates: BPCA and BCCA in 3D and 2D (docs/theory.md §6).

Reproduces the mass–radius relation ``N = k0 (R_g/a)^D`` of ballistic aggregates:
cluster–cluster aggregation (BCCA) gives ``D ≈ 1.9`` in 3D (Meakin 1984; Arakawa et al. 2019),
particle–cluster aggregation (BPCA) ``D = 2`` in 2D and a D rising toward 3 in 3D as N grows.

Run::

    python examples/fractal_growth.py --quick --json fractal.json --png fractal_growth.png

``--quick``: ``N ≤ 2^12`` with 16 aggregates per case (so 16 at the largest size and, for BCCA,
``16 · 2^12/N`` at smaller sizes; under a minute); the default: ``N ≤ 2^15`` with 32 aggregates
per case. It prints, per case, D and k0 with bootstrap errors and whether the target holds
(headline: BCCA 3D ``D = 1.909 ± 0.015`` with ``--quick``; targets BCCA 3D ``1.9 ± 0.1``, BPCA
2D ``2.0 ± 0.1``), then the local slopes over windows of three sizes, so that the approach of
BPCA 3D to ``D = 3`` is visible. ``--json`` writes every number; ``--png`` (default
fractal_growth.png) writes N against R_g/a with the fits in 3D and in 2D, and the local slopes.

For each of BCCA/BPCA × 3D/2D it grows an ensemble of aggregates of ``N = 2^k`` monomers of
radius ``a = 1`` through the public API (:func:`hsim.aggregates.growth_ensemble`), fits
``ln N`` against ``ln R_g`` over ``N ≥ --fit-min`` (default 32, the same for every case, fixed
before looking at the data). ``R_g`` is that of the monomer centres.
"""
import argparse
import json
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

CASES = (("bcca", 3), ("bcca", 2), ("bpca", 3), ("bpca", 2))
TARGETS = {"bcca_3d": (1.9, 0.1), "bpca_2d": (2.0, 0.1)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="N ≤ 2^12, 16 per case (under a minute)")
    ap.add_argument("--n-max", type=int, help="largest N (a power of two ≥ 64)")
    ap.add_argument("--ensemble", type=int, help="aggregates per case (≥ 16)")
    ap.add_argument("--fit-min", type=int, default=32, help="smallest N in the fit (default 32)")
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--json", metavar="PATH", help="write the results as JSON")
    ap.add_argument("--png", "--plot", dest="plot", metavar="PATH",
                    default="fractal_growth.png",
                    help="PNG of the fits (default fractal_growth.png; '' for none)")
    args = ap.parse_args(argv)
    n_max = args.n_max or (1 << 12 if args.quick else 1 << 15)
    ensemble = args.ensemble or (16 if args.quick else 32)
    if n_max < 64 or n_max & (n_max - 1):
        ap.error(f"--n-max: got {n_max}; expected a power of two ≥ 64")
    if ensemble < 1:
        ap.error(f"--ensemble: got {ensemble}; expected an integer ≥ 1")

    from hsim.aggregates import fit_fractal, growth_ensemble

    results = {"mode": "quick" if args.quick else "full", "n_max": n_max, "ensemble": ensemble,
               "fit_min": args.fit_min, "seed": args.seed, "a": 1.0,
               "radius_of_gyration": "monomer centres, R_g^2 = (1/N) sum |x_i - x_c|^2"}
    data = {}
    t_all = time.perf_counter()
    for kind, dim in CASES:
        key = f"{kind}_{dim}d"
        t0 = time.perf_counter()
        sizes, rg = growth_ensemble(kind, dim, n_max, ensemble, a=1.0, seed=[args.seed, dim,
                                                                            len(kind)])
        elapsed = time.perf_counter() - t0
        fit = fit_fractal(sizes, rg, n_min=args.fit_min)
        local = []
        for i in range(len(sizes) - 2):
            f = fit_fractal(sizes, rg, n_min=sizes[i], n_max=sizes[i + 2], bootstrap=100)
            local.append({"n_lo": int(sizes[i]), "n_mid": int(sizes[i + 1]),
                          "n_hi": int(sizes[i + 2]), "D": f.D, "D_err": f.D_err})
        results[f"{key}_D"] = fit.D
        results[f"{key}_k0"] = fit.k0
        results[f"{key}_D_err"] = fit.D_err
        results[f"{key}_k0_err"] = fit.k0_err
        results[f"{key}_fit_range"] = [fit.n_lo, fit.n_hi]
        results[f"{key}_local_D"] = local
        results[f"{key}_samples_per_size"] = {int(N): int(len(rg[N])) for N in sizes}
        results[f"{key}_seconds"] = elapsed
        data[key] = (sizes, rg, fit)
        print(f"{key}: {ensemble} aggregates of up to {n_max} grown in {elapsed:.1f} s",
              flush=True)
    results["seconds"] = time.perf_counter() - t_all

    print(f"\nN = k0 (R_g/a)^D, fitted over {args.fit_min} ≤ N ≤ {n_max}; {ensemble} aggregates "
          f"per case ({results['mode']} mode); errors: bootstrap over the ensemble\n")
    print(f"{'case':<9} {'D':>13} {'k0':>13}  target")
    for kind, dim in CASES:
        key = f"{kind}_{dim}d"
        tgt = TARGETS.get(key)
        note = ""
        if tgt:
            ok = abs(results[f"{key}_D"] - tgt[0]) <= tgt[1]
            note = f"D = {tgt[0]} ± {tgt[1]}: {'met' if ok else 'MISSED'}"
        elif key == "bpca_3d":
            note = "D → 3 with N (local slopes below)"
        print(f"{key:<9} {results[key + '_D']:7.3f} ± {results[key + '_D_err']:.3f} "
              f"{results[key + '_k0']:7.3f} ± {results[key + '_k0_err']:.3f}  {note}")
    print("\nlocal D over (N/2, N, 2N):")
    mids = [w["n_mid"] for w in results["bcca_3d_local_D"]]
    print(f"{'N':>6} " + " ".join(f"{k + '_' + str(d) + 'd':>13}" for k, d in CASES))
    for i, N in enumerate(mids):
        row = [results[f"{k}_{d}d_local_D"][i] for k, d in CASES]
        print(f"{N:>6} " + " ".join(f"{w['D']:7.3f}±{w['D_err']:.3f}" for w in row))
    print(f"\ntotal {results['seconds']:.1f} s")

    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)
    if args.plot:
        plot(data, args.plot, args.fit_min, results)
    return results


def plot(data, path, fit_min, results):
    """Three panels: ``N`` against the (geometric) mean ``R_g/a`` with the 16–84 % ensemble
    spread and the fitted lines, in 3D and in 2D; and the local slopes ``D(N)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    for ax, dim in zip(axes[:2], (3, 2)):
        for kind, colour in (("bcca", "C0"), ("bpca", "C3")):
            sizes, rg, fit = data[f"{kind}_{dim}d"]
            m = np.array([np.exp(np.mean(np.log(rg[N]))) for N in sizes])
            lo = np.array([np.percentile(rg[N], 16) for N in sizes])
            hi = np.array([np.percentile(rg[N], 84) for N in sizes])
            ax.errorbar(m, sizes, xerr=[m - lo, hi - m], fmt="o", ms=4, color=colour,
                        label=f"{kind.upper()}: D = {fit.D:.2f} ± {fit.D_err:.2f}, "
                              f"k0 = {fit.k0:.2f}")
            r = np.geomspace((fit.n_lo / fit.k0) ** (1 / fit.D), (fit.n_hi / fit.k0) ** (1 / fit.D))
            ax.plot(r, fit.k0 * r ** fit.D, "-", color=colour, lw=1)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("R_g / a")
        ax.set_ylabel("N")
        ax.set_title(f"{dim}D ballistic aggregation (fit N ≥ {fit_min})")
        ax.legend(loc="upper left", fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    ax = axes[2]
    for (kind, dim), colour in zip(CASES, ("C0", "C9", "C3", "C1")):
        local = results[f"{kind}_{dim}d_local_D"]
        ax.errorbar([w["n_mid"] for w in local], [w["D"] for w in local],
                    yerr=[w["D_err"] for w in local], fmt="o-", ms=3, color=colour,
                    label=f"{kind.upper()} {dim}D")
    ax.axhspan(1.8, 2.0, color="C0", alpha=0.12, label="BCCA 3D target 1.9 ± 0.1")
    ax.axhline(3.0, color="C3", ls=":", lw=1)
    ax.axhline(2.0, color="C1", ls=":", lw=1)
    ax.set_xscale("log", base=2)
    ax.set_xlabel("N (middle of the window N/2 … 2N)")
    ax.set_ylabel("local D")
    ax.set_title("local fractal dimension")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(True, alpha=0.3)
    fig.suptitle(f"N = k0 (R_g/a)^D, {results['ensemble']} aggregates per case, "
                 f"N ≤ {results['n_max']}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"plot: {path}")


if __name__ == "__main__":
    main()
