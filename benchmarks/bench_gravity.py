"""hsim's Barnes–Hut gravity against pytreegrav: time and force error of one evaluation.

For N ∈ {10^4, 10^5, 10^6} (``--quick`` skips 10^6), two clouds (a uniform ball and a Plummer
sphere, both of unit mass) and θ ∈ {0.3, 0.5, 0.7, 1.0}, it reports per code:

- the time of one full force evaluation (tree build + every acceleration, returned in the
  caller's order), best of ``--repeats`` after a warm-up call, both codes in this process and
  single-threaded (pytreegrav ``parallel=False``, ``NUMBA_NUM_THREADS=1``): wall time and the
  process's CPU time. The comparison uses CPU time, which other jobs on a shared machine
  inflate far less than wall time (the load average is recorded in the JSON);
- the RMS and 99th-percentile relative force error ``|a − a_exact|/|a_exact|`` against direct
  summation: over all particles for N ≤ 10^4, else over ``--targets`` random particles, each
  against the exact sum over all N sources (:func:`hsim.gravity.direct.accelerations_at`).

pytreegrav runs at its defaults (monopole, ``group_size=8``) and with ``quadrupole=True``. The
summary compares the codes at equal RMS error: at each hsim point, pytreegrav's time is
interpolated in log(time)–log(error) along each of its two curves (extrapolated, marked ``~``,
beyond its measured range) and the faster of the two is taken. pytreegrav is a benchmark-only
dependency (``pip install pytreegrav``); without it only hsim's own figures are printed.

    python benchmarks/bench_gravity.py --quick --json bench_gravity.json
"""
import argparse
import json
import math
import os
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from hsim import gravity  # noqa: E402
from hsim.gravity import direct  # noqa: E402

THETAS = (0.3, 0.5, 0.7, 1.0)


def uniform_ball(n, rng):
    """``n`` points uniform in the unit ball."""
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    return v * rng.random(n)[:, None] ** (1 / 3)


def plummer(n, rng, mass_fraction=0.999):
    """``n`` points of a Plummer sphere (scale radius 1), truncated at 99.9 % of its mass.

    Inverse of ``M(<r)/M = r³/(1 + r²)^{3/2}``: ``r = (u^{−2/3} − 1)^{−1/2}``.
    """
    u = rng.random(n) * mass_fraction
    r = 1.0 / np.sqrt(u ** (-2.0 / 3.0) - 1.0)
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    return v * r[:, None]


CLOUDS = {"uniform": uniform_ball, "plummer": plummer}


def errors(acc, ref):
    """RMS and 99th percentile of ``|acc − ref|/|ref|`` (row-wise)."""
    e = np.linalg.norm(acc - ref, axis=1) / np.linalg.norm(ref, axis=1)
    return float(np.sqrt(np.mean(e * e))), float(np.percentile(e, 99))


def best_time(fn, repeats):
    """Smallest wall and CPU times of ``repeats`` calls, and the last result."""
    wall = cpu = math.inf
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        c0 = time.process_time()
        out = fn()
        cpu = min(cpu, time.process_time() - c0)
        wall = min(wall, time.perf_counter() - t0)
    return wall, cpu, out


def codes(ptg):
    """``(code, variant, fn(pos, mass, theta))`` for every code and variant measured."""
    out = [("hsim", "tree", lambda p, m, th: gravity.accelerations(p, m, theta=th))]
    if ptg is not None:
        for quad in (False, True):
            out.append(("pytreegrav", "quadrupole" if quad else "monopole",
                        lambda p, m, th, q=quad: ptg.Accel(p, m, theta=th, method="tree",
                                                           parallel=False, quadrupole=q)))
    return out


def interp_time(curve, rms):
    """Time on a code's log(time)–log(rms) polyline at ``rms``; ``(t, extrapolated)``."""
    pts = sorted((math.log(e), math.log(t)) for e, t in curve)
    x = math.log(rms)
    if len(pts) < 2:
        return math.nan, True
    ext = x < pts[0][0] or x > pts[-1][0]
    k = 0
    while k < len(pts) - 2 and x > pts[k + 1][0]:
        k += 1
    (x0, y0), (x1, y1) = pts[k], pts[k + 1]
    y = y0 + (y1 - y0) * (x - x0) / (x1 - x0) if x1 != x0 else min(y0, y1)
    return math.exp(y), ext


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip N = 10^6")
    ap.add_argument("--json", metavar="PATH", help="write the rows as JSON")
    ap.add_argument("--repeats", type=int, default=3, help="timed calls per point (best kept)")
    ap.add_argument("--repeats-large", type=int, default=1,
                    help="timed calls per point at N = 10^6 (no extra warm-up call there)")
    ap.add_argument("--targets", type=int, default=1000,
                    help="particles whose error is measured for N > 10^4")
    ap.add_argument("--clouds", default="uniform,plummer")
    ap.add_argument("--sizes", default=None, help="comma-separated N (overrides --quick)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)

    try:
        import pytreegrav as ptg
    except ImportError:
        ptg = None
        print("pytreegrav is NOT installed: only hsim's own figures follow. It is a benchmark-only"
              " dependency: .venv/bin/python -m pip install pytreegrav", file=sys.stderr)
    sizes = ([int(float(s)) for s in args.sizes.split(",")] if args.sizes else
             [10 ** 4, 10 ** 5] + ([] if args.quick else [10 ** 6]))
    runs = codes(ptg)
    rng = np.random.default_rng(args.seed)
    warm = uniform_ball(2000, rng)
    for _, _, fn in runs:  # compile (or load) every kernel before timing anything
        fn(warm, np.full(2000, 1 / 2000), 0.5)
    direct.accelerations_at(np.arange(2), warm, np.ones(2000), 1.0)
    direct.accelerations(warm[:10], np.ones(10), 1.0)

    rows = []
    print(f"{'cloud':8} {'N':>8} {'code':10} {'variant':10} {'theta':>5} {'wall_s':>9} "
          f"{'cpu_s':>9} {'rms':>9} {'p99':>9}", flush=True)
    for cloud in args.clouds.split(","):
        for n in sizes:
            pos = CLOUDS[cloud](n, np.random.default_rng([args.seed, n]))
            mass = np.full(n, 1.0 / n)
            if n <= 10 ** 4:
                idx = np.arange(n)
                ref = direct.accelerations(pos, mass, 1.0)
            else:
                idx = np.random.default_rng([args.seed, n, 1]).choice(n, args.targets,
                                                                       replace=False)
                ref = direct.accelerations_at(idx, pos, mass, 1.0)
            reps = args.repeats if n < 10 ** 6 else args.repeats_large
            for code, variant, fn in runs:
                for th in THETAS:
                    if reps > 1:
                        fn(pos, mass, th)  # warm caches and allocator at this size
                    wall, cpu, acc = best_time(lambda: fn(pos, mass, th), reps)
                    rms, p99 = errors(acc[idx], ref)
                    row = {"code": code, "variant": variant, "cloud": cloud, "n": n,
                           "theta": th, "wall_s": wall, "cpu_s": cpu, "rms": rms, "p99": p99,
                           "load": os.getloadavg()[0]}
                    rows.append(row)
                    print(f"{cloud:8} {n:8d} {code:10} {variant:10} {th:5.2f} {wall:9.4f} "
                          f"{cpu:9.4f} {rms:9.2e} {p99:9.2e}", flush=True)
    summary = compare(rows) if ptg is not None else []
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "equal_error": summary,
                       "load_average": os.getloadavg()}, f, indent=1)


def compare(rows):
    """At each hsim point: pytreegrav's best CPU time at the same RMS error, and the speed-up."""
    print("\nAt equal RMS error, CPU seconds (pytreegrav: faster of monopole/quadrupole, "
          "log-log interpolated; ~ = extrapolated)")
    print(f"{'cloud':8} {'N':>8} {'theta':>5} {'rms':>9} {'hsim_s':>9} {'ptg_s':>9} "
          f"{'ptg_variant':11} {'speedup':>8}")
    out = []
    keys = sorted({(r["cloud"], r["n"]) for r in rows}, key=lambda k: (k[0], k[1]))
    for cloud, n in keys:
        sel = [r for r in rows if r["cloud"] == cloud and r["n"] == n]
        curves = {}
        for r in sel:
            if r["code"] == "pytreegrav":
                curves.setdefault(r["variant"], []).append((r["rms"], r["cpu_s"]))
        for r in sel:
            if r["code"] != "hsim":
                continue
            best = (math.inf, True, None)
            for variant, curve in curves.items():
                t, ext = interp_time(curve, r["rms"])
                if t < best[0]:
                    best = (t, ext, variant)
            t, ext, variant = best
            speed = t / r["cpu_s"]
            out.append({"cloud": cloud, "n": n, "theta": r["theta"], "rms": r["rms"],
                        "hsim_cpu_s": r["cpu_s"], "pytreegrav_cpu_s": t,
                        "pytreegrav_variant": variant, "extrapolated": ext, "speedup": speed})
            mark = "~" if ext else " "
            print(f"{cloud:8} {n:8d} {r['theta']:5.2f} {r['rms']:9.2e} {r['cpu_s']:9.4f} "
                  f"{mark}{t:8.4f} {variant:11} {mark}{speed:7.2f}x", flush=True)
    return out


if __name__ == "__main__":
    main()
