"""The rigid-body engine at scale: contacts per CPU-second, cell grid against all pairs.

The scene is ``configs/aggregation_gas.yaml`` scaled: ``n`` monomers of radius 1/2 at packing
fraction 0.004 and temperature 1 in a periodic box, sticking at first contact. For each ``n``
(10^3, 10^4, 10^5; ``--quick``: 10^3 and 10^4) and each broad phase (``cells``, and
``all_pairs`` up to ``--all-pairs-max`` monomers) it reports

- ``start_s``: CPU time of the first prediction of every body (what a gravity kick costs too,
  as every body is re-predicted there);
- ``events_per_cpu_s``: *contacts* (the events a user sees: every resolved contact, here a
  merge) per CPU-second over the first ``n/4`` merges after a warm-up of ``n/100`` (the mean
  cluster size goes from 1.01 to 1.35 in the timed part);
- ``refreshes_per_event``: re-predictions per contact (bodies leaving their skin or meeting a
  periodic image; events of the queue that change nothing), and ``queue_events_per_cpu_s``,
  contacts, refreshes and stale events together per CPU-second;
- ``us_per_event`` (per contact) and, for the grid, its growth from the smallest ``n`` (the
  target is < 2x from 10^3 to 10^5 monomers);
- the two broad phases' histories compared: every contact of the warm-up and the timed part
  must be between the same pair of bodies in both, in the same order (``same_history``;
  all-pairs points only);
- beside them, the same monomers as an elastic gas on the sphere engine (``spheres``: no
  rotation, no narrow phase, no merges), collisions per CPU-second over ``n/4`` collisions
  after ``n/100``, and its neighbour-list refreshes per collision: what one event costs when a
  contact is a sphere pair's and nothing else, at the same density.

The timed parts are short (a few ms at 10^3 monomers), so each grid and sphere point runs
``--repeat`` times (gases of seeds 1, 2, ...): the rate and the cost per contact are the median
over the runs, with their range (``*_runs``: every run's); the growth is the ratio of the
medians. The all-pairs search runs the first seed only.

``--scaled CONFIG`` instead runs that scene (``configs/aggregation_gas_1e5.yaml``: 10^5
monomers) until the mean cluster size passes ``--mean-size`` (100) or a merge no longer fits the
periodic box, and prints at every ``--every`` of model time the mean size, the largest
aggregate, the two largest bounding radii, the contacts and refreshes so far and the CPU time.
``--set key=value`` overrides a scene key (``hsim run --set`` syntax).

    python benchmarks/bench_aggregates.py --quick --json bench_aggregates.json
    python benchmarks/bench_aggregates.py --scaled configs/aggregation_gas_1e5.yaml
"""
import argparse
import json
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import hsim  # noqa: E402
from hsim.aggregates import engine as E  # noqa: E402


def scene(n, seed=1):
    """The aggregation gas of ``n`` monomers (``configs/aggregation_gas.yaml`` at its density)."""
    return {
        "name": f"aggregation gas {n}", "dimension": 3, "box": {"kind": "periodic"},
        "particles": {"generate": {"kind": "random_gas", "n": int(n), "packing_fraction": 0.004,
                                   "temperature": 1.0, "seed": seed},
                      "radius": 0.5, "mass": 1.0},
        "collisions": {"model": "stick"}, "run": {"until": 1e9, "seed": seed}}


def point(n, broad_phase, log, seed=1):
    """One measurement (module docstring) as a dict."""
    t0 = time.process_time()
    sim = hsim.Simulation(scene(n, seed), broad_phase=broad_phase, contact_log=log)
    start_s = time.process_time() - t0  # generating the gas too; the prediction below alone
    eng = sim.engine
    t0 = time.process_time()
    eng._predict_all(eng.time)
    start_s = time.process_time() - t0
    warm = max(n // 100, 10)
    sim.run(events=warm)
    c0 = eng.a.counters.copy()
    timed = n // 4
    t0 = time.process_time()
    sim.run(events=timed)  # run(events=k) counts from the call
    cpu = time.process_time() - t0
    dc = eng.a.counters - c0
    contacts = int(dc[E.C_CONTACTS])
    queue = contacts + int(dc[E.C_REFRESHES]) + int(dc[E.C_STALE])
    return {"n": n, "broad_phase": broad_phase, "start_s": start_s, "contacts": contacts,
            "cpu_s": cpu, "events_per_cpu_s": contacts / cpu, "us_per_event": 1e6 * cpu / contacts,
            "refreshes": int(dc[E.C_REFRESHES]), "stale": int(dc[E.C_STALE]),
            "queue_events_per_cpu_s": queue / cpu,
            "refreshes_per_event": int(dc[E.C_REFRESHES]) / contacts,
            "mean_size": n / eng.n_bodies, "log": eng.contact_log()}


def spheres_point(n, seed=1):
    """The gas of :func:`scene` as elastic spheres on the sphere engine (module docstring)."""
    sc = scene(n, seed)
    sc["collisions"] = {"model": "elastic"}
    sim = hsim.Simulation(sc)
    sim.run(events=max(n // 100, 10))
    c0 = sim.diagnostics()
    timed = n // 4
    t0 = time.process_time()
    sim.run(events=timed)
    cpu = time.process_time() - t0
    d = sim.diagnostics()
    coll = d["collisions"] - c0["collisions"]
    return {"n": n, "collisions": coll, "cpu_s": cpu, "collisions_per_cpu_s": coll / cpu,
            "us_per_collision": 1e6 * cpu / coll,
            "refreshes_per_collision": (d["refreshes"] - c0["refreshes"]) / coll}


def scaled(config, overrides, mean_size, every, json_path):
    """Run ``config`` until the mean cluster size passes ``mean_size`` (module docstring)."""
    from hsim.errors import SimulationError
    sim = hsim.Simulation(hsim.load_scene(config, overrides))
    eng = sim.engine
    a = eng.a
    box = [float(x) for x in a.box[:eng.dim]]
    print(f"{config}: {eng.n} monomers, box {box[0]:.5g}; until mean size {mean_size}")
    print(f"{'t':>8} {'<s>':>7} {'largest':>7} {'rho_1':>6} {'rho_2':>6} {'contacts':>9} "
          f"{'refreshes':>10} {'CPU s':>8}")
    rows, status, t = [], "reached", 0.0
    cpu0 = time.process_time()
    while True:
        t += every
        try:
            sim.run(until=t)
        except SimulationError as err:
            status = f"{err.status}: {err}"
            t = eng.time
        live = a.alive != 0
        rho = np.sort(a.rho[live])[::-1]
        row = {"t": t, "mean_size": eng.n / int(live.sum()), "largest": int(a.cnt[live].max()),
               "rho_1": float(rho[0]), "rho_2": float(rho[1]) if len(rho) > 1 else 0.0,
               "contacts": int(a.counters[E.C_CONTACTS]),
               "refreshes": int(a.counters[E.C_REFRESHES]), "cpu_s": time.process_time() - cpu0}
        rows.append(row)
        print(f"{t:>8.1f} {row['mean_size']:>7.2f} {row['largest']:>7} {row['rho_1']:>6.1f} "
              f"{row['rho_2']:>6.1f} {row['contacts']:>9} {row['refreshes']:>10} "
              f"{row['cpu_s']:>8.1f}", flush=True)
        if status != "reached" or row["mean_size"] >= mean_size:
            break
    print(status)
    if json_path:
        with open(json_path, "w") as f:
            json.dump({"config": config, "overrides": overrides, "box": box, "status": status,
                       "load_average": os.getloadavg(), "rows": rows}, f, indent=1)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="10^3 and 10^4 monomers only")
    ap.add_argument("--all-pairs-max", type=int, default=10_000,
                    help="largest n also run over all pairs (default 10^4)")
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--repeat", type=int, default=5,
                    help="runs of each grid and sphere point, seeds 1, 2, ... (default 5)")
    ap.add_argument("--scaled", metavar="CONFIG", help="run CONFIG to --mean-size instead")
    ap.add_argument("--mean-size", type=float, default=100.0)
    ap.add_argument("--every", type=float, default=50.0, help="model time between rows")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a scene key of --scaled's config")
    args = ap.parse_args(argv)
    if args.scaled:
        return scaled(args.scaled, args.set, args.mean_size, args.every, args.json)
    sizes = (1000, 10_000) if args.quick else (1000, 10_000, 100_000)
    hsim.Simulation(scene(200), broad_phase="cells").run(events=50)  # compile or load kernels
    hsim.Simulation(scene(200), broad_phase="all_pairs").run(events=50)
    seeds = range(1, args.repeat + 1)
    rows = []
    print(f"{'n':>7} {'broad phase':>11} {'start s':>8} {'contacts':>8} {'contacts/CPU-s':>14} "
          f"{'range':>15} {'us/contact':>10} {'growth':>7} {'refresh/contact':>15} "
          f"{'queue ev/CPU-s':>14} {'<s>':>5} {'same':>5}")
    base = None
    for n in sizes:
        log = n
        grid = _median([point(n, "cells", log, seed) for seed in seeds],
                       ("events_per_cpu_s", "us_per_event", "queue_events_per_cpu_s",
                        "start_s"))
        pair = point(n, "all_pairs", log) if n <= args.all_pairs_max else None
        if base is None:
            base = grid["us_per_event"]
        grid["growth"] = grid["us_per_event"] / base
        if pair is not None:
            a, b = grid["log"], pair["log"]
            same = (np.array_equal(np.minimum(a[1], a[2]), np.minimum(b[1], b[2]))
                    and np.array_equal(np.maximum(a[1], a[2]), np.maximum(b[1], b[2])))
            grid["same_history"] = pair["same_history"] = bool(same)
        for r in (grid, pair):
            if r is None:
                continue
            r.pop("log")
            rows.append(r)
            runs = r.get("events_per_cpu_s_runs")
            spread = f"{min(runs):.3g}-{max(runs):.3g}" if runs else "-"
            print(f"{r['n']:>7} {r['broad_phase']:>11} {r['start_s']:>8.3f} {r['contacts']:>8} "
                  f"{r['events_per_cpu_s']:>14.4g} {spread:>15} "
                  f"{r['us_per_event']:>10.2f} {r.get('growth', float('nan')):>7.2f} "
                  f"{r['refreshes_per_event']:>15.2f} {r['queue_events_per_cpu_s']:>14.4g} "
                  f"{r['mean_size']:>5.2f} {str(r.get('same_history', '-')):>5}", flush=True)
    print(f"\nthe same monomers as an elastic gas on the sphere engine\n"
          f"{'n':>7} {'collisions/CPU-s':>16} {'range':>15} {'us/collision':>12} "
          f"{'refresh/collision':>17}")
    spheres = []
    for n in sizes:
        r = _median([spheres_point(n, seed) for seed in seeds],
                    ("collisions_per_cpu_s", "us_per_collision"))
        spheres.append(r)
        lo, hi = min(r["collisions_per_cpu_s_runs"]), max(r["collisions_per_cpu_s_runs"])
        print(f"{r['n']:>7} {r['collisions_per_cpu_s']:>16.4g} {f'{lo:.3g}-{hi:.3g}':>15} "
              f"{r['us_per_collision']:>12.2f} {r['refreshes_per_collision']:>17.2f}",
              flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"load_average": os.getloadavg(), "repeat": args.repeat, "rows": rows,
                       "spheres": spheres}, f, indent=1)


def _median(runs, keys):
    """The first run's row with each of ``keys`` the median over ``runs`` and every run's
    value under ``<key>_runs`` (module docstring)."""
    row = dict(runs[0])
    for k in keys:
        vals = [r[k] for r in runs]
        row[k] = float(np.median(vals))
        row[f"{k}_runs"] = vals
    return row


if __name__ == "__main__":
    main()
