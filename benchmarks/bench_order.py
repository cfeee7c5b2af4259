"""What the sphere engine's spatial order of rows buys (hsim.engine.order), in one process.

An engine-internal micro-benchmark: it switches sorting off through the module constants
``hsim.engine.order.SORT_MIN`` and ``RESORT`` and reads the engine's counters, so it runs only
against a matching hsim.

Two comparisons of elastic hard spheres in a periodic cube, each pair of simulations run in
alternating windows so that the machine's drift falls on both alike:

- ``given``: one gas given in random order, once sorted at the start (the default) and once
  left as given;
- ``long``: one generated gas (numbered along a Morton curve) run for ``--long`` collisions per
  particle in runs of 5, once sorted again every ``RESORT`` collisions per particle at a run's
  end (the default) and once never; the rates of the last third are compared, where the
  unsorted order has decayed most.

It prints the collisions per CPU-second of each and their ratio.

    python benchmarks/bench_order.py --n 100000 --eta 0.4
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before NumPy: idle BLAS threads bill CPU

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def scene(n, eta, state=None, L=None):
    if state is None:
        particles = {"generate": {"n": n, "packing_fraction": eta, "temperature": 1.0,
                                  "seed": 1}, "radius": 0.5, "mass": 1.0}
        box = {"kind": "periodic"}
    else:
        particles = {"position": state[0].tolist(), "velocity": state[1].tolist(),
                     "radius": 0.5, "mass": 1.0}
        box = {"kind": "periodic", "size": [L] * 3}
    return {"dimension": 3, "box": box, "particles": particles,
            "collisions": {"model": "elastic"}, "run": {"until": 1e9}}


def alternate(sims, settings, windows, per_window):
    """Run each simulation for ``per_window`` collisions per particle at a time, ``windows``
    times, in turn; ``settings[name]()`` sets the module constants it runs with. Returns the
    collisions per CPU-second of each over the last third of the windows."""
    from hsim.engine.events import COLLISIONS
    rate = {k: [] for k in sims}
    for w in range(windows):
        for name, sim in sims.items():
            settings[name]()
            s = sim.system
            c0, t0 = int(s.counters[COLLISIONS]), time.process_time()
            sim.run(events=int(per_window * s.n / 2))
            rate[name].append((int(s.counters[COLLISIONS]) - c0, time.process_time() - t0))
    tail = max(1, windows // 3)
    return {k: sum(c for c, _ in v[-tail:]) / sum(t for _, t in v[-tail:]) for k, v in rate.items()}


def main():
    import hsim
    from hsim.engine import order
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--eta", type=float, default=0.4)
    ap.add_argument("--long", type=float, default=200.0,
                    help="collisions per particle of the long comparison (0: skip it)")
    ap.add_argument("--resort", type=float, default=order.RESORT,
                    help="collisions per particle between sorts (default: hsim's RESORT)")
    a = ap.parse_args()
    n, eta = a.n, a.eta
    sort_min, resort = order.SORT_MIN, a.resort

    def default():
        order.SORT_MIN, order.RESORT = sort_min, resort

    def never():
        order.SORT_MIN, order.RESORT = 10 ** 12, math.inf

    base = hsim.Simulation(scene(n, eta))
    st, L = base.state, float(base.system.L[0])
    p = np.random.default_rng(0).permutation(n)
    given = (st["position"][p], st["velocity"][p])
    del base, st
    sims = {}
    for name, setting in (("sorted", default), ("as given", never)):
        setting()
        sims[name] = hsim.Simulation(scene(n, eta, given, L))
        sims[name].run(events=n)  # burn-in: 2 collisions per particle
    r = alternate(sims, {"sorted": default, "as given": never}, 6, 2.0)
    print(f"N = {n}, eta = {eta}: gas given in random order")
    print(f"  sorted at the start {r['sorted']:.3g}, as given {r['as given']:.3g} coll/CPU-s: "
          f"{r['sorted'] / r['as given']:.3f}x", flush=True)
    del sims
    if a.long > 0:
        sims = {}
        for name, setting in (("resorted", default), ("never", never)):
            setting()
            sims[name] = hsim.Simulation(scene(n, eta))
        windows = max(3, int(round(a.long / 5)))
        r = alternate(sims, {"resorted": default, "never": never}, windows, 5.0)
        print(f"  generated gas, {5 * windows} collisions per particle in runs of 5, rate over "
              f"the last third: sorted again every {resort:g} {r['resorted']:.3g}, never "
              f"{r['never']:.3g} coll/CPU-s: {r['resorted'] / r['never']:.3f}x", flush=True)
    default()


if __name__ == "__main__":
    main()
