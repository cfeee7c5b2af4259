"""The anchor lead of the sphere engine: refreshes and speed with and without it, dilute to dense.

An engine-internal micro-benchmark: it reads and sets the engine's internals
(``Simulation.system.lead`` and ``.counters``), so it runs only against a matching hsim.

A refresh anchors a particle ``a·skin`` ahead of itself along its velocity
(``hsim.engine.events.anchor_point``), with ``a`` from ``hsim.engine.system.choose_lead``; with
``a = 0`` the anchor is the particle's position. For each point (elastic, periodic, N = 10^4,
``common.gas``, burn-in of 2N collisions) two gases, one with each anchor, run in this process
in alternating windows of 2 collisions per particle, the order swapped every window, so that
the machine's drift in load falls on both alike. It prints the refreshes per collision of each
(exact counts), their rates, the ratio of the total CPU times and the median ratio of the
paired windows.

    python benchmarks/bench_lead.py
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before NumPy: idle BLAS threads bill CPU

import statistics  # noqa: E402
import time  # noqa: E402

import common  # noqa: E402

POINTS = [(2, 0.05), (2, 0.2), (2, 0.4), (2, 0.55), (2, 0.7),
          (3, 0.05), (3, 0.1), (3, 0.2), (3, 0.3), (3, 0.4), (3, 0.5)]
WINDOWS = 10


def gas(dim, phi, n, lead):
    """The burnt-in gas, with the lead (``lead``) or with anchors at the positions."""
    import hsim
    sim = hsim.Simulation(common.gas(n, phi, dim))
    if not lead:
        sim.system.lead = 0.0  # before the first refresh: every anchor so far is a position
    sim.run(events=2 * n)
    return sim


def point(dim, phi, n=10_000):
    """``(a, [refreshes per collision], [coll/CPU-s], total ratio, median window ratio)``,
    lists as (without, with)."""
    from hsim.engine.events import COLLISIONS, REFRESHES
    sims = [gas(dim, phi, n, lead) for lead in (False, True)]
    start = [s.system.counters.copy() for s in sims]
    cpu = [0.0, 0.0]
    ratios = []
    for w in range(WINDOWS):
        dt = [0.0, 0.0]
        for k in ((0, 1) if w % 2 == 0 else (1, 0)):
            t = time.process_time()
            sims[k].run(events=n)
            dt[k] = time.process_time() - t
            cpu[k] += dt[k]
        ratios.append(dt[0] / dt[1])
    d = [s.system.counters - c for s, c in zip(sims, start)]
    refresh = [x[REFRESHES] / x[COLLISIONS] for x in d]
    rate = [x[COLLISIONS] / c for x, c in zip(d, cpu)]
    return sims[1].system.lead, refresh, rate, cpu[0] / cpu[1], statistics.median(ratios)


def main():
    print(f"{'d':>2} {'phi':>5} {'a':>5} | {'refresh/coll':^13} | {'coll/cpu-s':^19} | "
          f"{'speed-up':^13}")
    print(f"{'':14} | {'a = 0':>6} {'a':>6} | {'a = 0':>9} {'a':>9} | {'total':>6} {'median':>6}")
    for dim, phi in POINTS:
        a, refresh, rate, total, median = point(dim, phi)
        print(f"{dim:>2} {phi:5.2f} {a:5.2f} | {refresh[0]:6.3f} {refresh[1]:6.3f} | "
              f"{rate[0]:9.3g} {rate[1]:9.3g} | {total:6.3f} {median:6.3f}", flush=True)


if __name__ == "__main__":
    main()
