"""The skin rule of the sphere engine: the density-set skin against a fixed one, dilute to dense.

An engine-internal micro-benchmark: it replaces ``hsim.engine.system.choose_skin`` and reads
the engine's counters and neighbour lists, so it runs only against a matching hsim.

``choose_skin`` sets the refresh distance ``f·R`` from the packing fraction,
``f = (10/φ)^{1/d}/2 − 1`` (at least 0.5), so that a particle lists about ten neighbours. The
fixed rule it is compared with takes ``f = 0.8`` below φ = 0.3 and 0.5 above, whatever the
density. For each point (elastic, periodic, N = 10^4, ``common.gas``, burn-in of 2N
collisions, then 10 collisions per particle timed) both rules run in this process one after
the other, so that their ratio comes from one moment of the machine's load. It prints, per
rule, ``f``, the collisions per CPU-second, the refreshes per collision and the mean number of
listed neighbours, and the ratio of the rates.

    python benchmarks/bench_skin.py
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before NumPy: idle BLAS threads bill CPU

import time  # noqa: E402

import common  # noqa: E402

POINTS = [(2, 0.01), (2, 0.05), (2, 0.2), (2, 0.45), (2, 0.7),
          (3, 0.02), (3, 0.05), (3, 0.1), (3, 0.2), (3, 0.3)]


def fixed_rule(rad, L, bc):
    """The fixed rule: 0.8 radii below φ = 0.3, 0.5 above (and the same small-box cap)."""
    import numpy as np
    from hsim.engine import system
    f = 0.8 if system.packing_fraction(rad, L) < 0.3 else 0.5
    rmax = float(np.max(rad))
    f = min(f, 0.9 * (min(L) / 2 - 2 * rmax) / (4 * rmax))
    return f * np.asarray(rad, float)


def rate(dim, phi, n=10_000, per_particle=10):
    """``(collisions per CPU-second, refreshes per collision, mean list length, f)``."""
    import hsim
    from hsim.engine.events import COLLISIONS, REFRESHES
    sim = hsim.Simulation(common.gas(n, phi, dim))
    s = sim.system
    sim.run(events=2 * n)
    c0, r0 = int(s.counters[COLLISIONS]), int(s.counters[REFRESHES])
    cpu = time.process_time()
    sim.run(events=per_particle * n // 2)
    cpu = time.process_time() - cpu
    coll = int(s.counters[COLLISIONS]) - c0
    return (coll / cpu, (int(s.counters[REFRESHES]) - r0) / coll, float(sim.engine.nn.mean()),
            float(s.skin[0] / s.rad[0]))


def main():
    from hsim.engine import system
    rule = system.choose_skin
    print(f"{'d':>2} {'phi':>5} | {'f':>5} {'coll/cpu-s':>10} {'refr/coll':>9} {'nn':>5} | "
          f"{'f':>5} {'coll/cpu-s':>10} {'refr/coll':>9} {'nn':>5} | {'ratio':>5}")
    print(f"{'':8} | {'fixed 0.8/0.5':^33} | {'(10/phi)^(1/d)/2 - 1':^33} |")
    for dim, phi in POINTS:
        system.choose_skin = fixed_rule
        old = rate(dim, phi)
        system.choose_skin = rule
        new = rate(dim, phi)
        cols = " | ".join(f"{f:5.2f} {r:10.3g} {q:9.2f} {m:5.1f}" for r, q, m, f in (old, new))
        print(f"{dim:>2} {phi:5.2f} | {cols} | {new[0] / old[0]:5.2f}", flush=True)


if __name__ == "__main__":
    main()
