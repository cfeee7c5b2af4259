"""Benchmark the fast engine: elastic hard spheres in a periodic cube (issue: compiled engine).

For N ∈ {10^3, 10^4, 10^5, 10^6} and η ∈ {0.2, 0.4, 0.5} (``--quick`` skips 10^6) each point runs
in its own process, so that its peak RSS is its own. Per point it reports collisions per
CPU-second after a burn-in of 2 collisions per particle, peak RSS, the measured collision rate
over the Enskog–Carnahan–Starling value (REFERENCE.md §4), the identity
``Z − 1 = (ωσ/6)√(πm/T)`` between virial pressure and collision rate, and the number of
overlapping pairs (gap below −1e-9 σ) at the end. The timed run ends in a sync (as every
``Simulation.run`` does), which is timed once more on its own: ``sync ms``, and ``loop only``,
the rate without it. The memory per particle is the difference of
the median peak RSS of three runs each at N = 10^5 and 10^4 (η = 0.5).

    python scripts/bench_edmd.py --quick --json bench.json
"""
import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def enskog_rate(eta, T=1.0, m=1.0, sigma=1.0):
    """ω = 4√π n σ² g(σ) √(T/m) with the Carnahan–Starling contact value."""
    from hsim.enskog import contact_value
    n = 6 * eta / (math.pi * sigma ** 3)
    g = contact_value(eta, 3)
    return 4 * math.sqrt(math.pi) * n * sigma ** 2 * g * math.sqrt(T / m)


def gas(n, eta):
    """The benchmark's scene: ``n`` elastic unit spheres at packing fraction ``eta`` and
    temperature 1 in a periodic cube (also what ``profile_loop.py`` samples)."""
    return {
        "dimension": 3, "box": {"kind": "periodic"},
        "particles": {"generate": {"n": n, "packing_fraction": eta, "temperature": 1.0,
                                   "seed": 1}, "radius": 0.5, "mass": 1.0},
        "collisions": {"model": "elastic"}, "run": {"until": 1e9}}


def point(n, eta, per_particle):
    """Run one benchmark point in this process; returns its row."""
    import numpy as np
    import hsim
    from hsim.engine.events import COLLISIONS

    t0 = time.perf_counter()
    sim = hsim.Simulation(gas(n, eta))
    setup_s = time.perf_counter() - t0
    sim.run(events=2 * n // 2 * 2)  # burn-in: 2 collisions per particle (each counts twice)
    s = sim.system
    c0, v0, t_start = int(s.counters[COLLISIONS]), float(s.accum[1]), sim.time
    cpu0 = time.process_time()
    sim.run(events=int(per_particle * n / 2))
    cpu = time.process_time() - cpu0
    coll = int(s.counters[COLLISIONS]) - c0
    # the run ends in a sync (advance, predict afresh, refile the queue), timed again here on
    # its own: a long run pays it only at frames and checkpoints
    cpu1 = time.process_time()
    sim.engine.sync_light(sim.time)
    sync_s = time.process_time() - cpu1
    t_obs = sim.time - t_start
    T = float(np.mean(s.mass[:, None] * s.vel ** 2))
    omega = 2 * coll / (n * t_obs)
    z = 1 + (float(s.accum[1]) - v0) / (3 * t_obs) / (n * T)
    identity = (omega / 6) * math.sqrt(math.pi / T)
    d = sim.diagnostics()
    return {
        "n": n, "packing_fraction": eta, "collisions": coll,
        "collisions_per_cpu_s": coll / cpu,
        "sync_ms": 1e3 * sync_s, "loop_collisions_per_cpu_s": coll / max(cpu - sync_s, 1e-9),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "rate_over_enskog": omega / enskog_rate(eta, T),
        "z": z, "z_minus_1_over_identity": (z - 1) / identity,
        "overlaps": count_overlaps(sim), "max_overlap": d["max_overlap"],
        "setup_s": setup_s, "refresh_per_collision": d["refreshes"] / max(d["collisions"], 1),
    }


def count_overlaps(sim, tol=1e-9):
    """Pairs closer than (1 − tol)(R_i + R_j), from the neighbour lists (no other pair is close)."""
    import numpy as np
    s, e = sim.system, sim.engine
    p = s.positions_at(sim.time - e.origin)
    count = 0
    for i in range(s.n):
        js = e.nl[i, :e.nn[i]]
        js = js[js > i]
        d = p[js] - p[i]
        d -= s.L * np.rint(d / s.L)
        r = np.sqrt((d ** 2).sum(axis=1))
        count += int(np.sum(r < (1 - tol) * (s.rad[i] + s.rad[js])))
    return count


def run_point(n, eta, per_particle):
    """One benchmark point in a fresh process (so that its peak RSS is its own)."""
    out = subprocess.run([sys.executable, __file__, "--point", str(n), str(eta),
                          str(per_particle)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip N = 10^6")
    ap.add_argument("--json", help="write the rows here")
    ap.add_argument("--point", nargs=3, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.point:
        print(json.dumps(point(int(a.point[0]), float(a.point[1]), float(a.point[2]))))
        return
    sizes = [10 ** 3, 10 ** 4, 10 ** 5] + ([] if a.quick else [10 ** 6])
    per = {10 ** 3: 200, 10 ** 4: 40, 10 ** 5: 10, 10 ** 6: 4}
    rows = []
    print(f"{'N':>8} {'eta':>5} {'coll/cpu-s':>11} {'RSS MB':>7} {'rate/Enskog':>11} "
          f"{'(Z-1)/ident':>11} {'overlaps':>8} {'refresh/coll':>12} {'sync ms':>8} "
          f"{'loop only':>10}")
    for n in sizes:
        for eta in (0.2, 0.4, 0.5):
            r = run_point(n, eta, per[n])
            rows.append(r)
            print(f"{n:>8} {eta:>5} {r['collisions_per_cpu_s']:>11.3g} {r['peak_rss_mb']:>7.0f} "
                  f"{r['rate_over_enskog']:>11.4f} {r['z_minus_1_over_identity']:>11.4f} "
                  f"{r['overlaps']:>8} {r['refresh_per_collision']:>12.2f} {r['sync_ms']:>8.1f} "
                  f"{r['loop_collisions_per_cpu_s']:>10.3g}", flush=True)
    by = {(r["n"], r["packing_fraction"]): r for r in rows}
    if (10 ** 4, 0.5) in by and (10 ** 5, 0.5) in by:
        # peak RSS moves by a few MB from process to process: the median of three runs each
        rss = {n: sorted([by[(n, 0.5)]["peak_rss_mb"]]
                         + [run_point(n, 0.5, per[n])["peak_rss_mb"] for _ in range(2)])
               for n in (10 ** 4, 10 ** 5)}
        per_particle = [(b - a) * 2 ** 20 / 9e4 for a, b in zip(rss[10 ** 4], rss[10 ** 5])]
        mem = (rss[10 ** 5][1] - rss[10 ** 4][1]) * 2 ** 20 / 9e4
        print(f"memory: {mem:.0f} bytes per particle (median peak RSS of 3 runs, N=1e5 minus "
              f"N=1e4, η=0.5; sorted pairs give {min(per_particle):.0f}-{max(per_particle):.0f})")
    big = max(n for n in sizes)
    if (10 ** 3, 0.4) in by and (big, 0.4) in by:
        ratio = by[(10 ** 3, 0.4)]["collisions_per_cpu_s"] / by[(big, 0.4)]["collisions_per_cpu_s"]
        print(f"cost per collision, N={big} over N=1000 at η=0.4: {ratio:.2f}x")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
