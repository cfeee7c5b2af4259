"""Start-up of ``hsim``: seconds from ``import hsim`` to the first event, warm and cold numba cache.

Each measurement is a fresh process running ``hsim.Simulation.from_yaml(scene).run(events=1)``
(public API) with ``OPENBLAS_NUM_THREADS=1``; "cold" points numba at an empty cache directory,
so it includes compiling every kernel the scene needs, and "warm" is the best of three runs on
the cache the cold run filled.

    python benchmarks/bench_startup.py [configs/hard_sphere_gas_3d.yaml]
"""
import os
import subprocess
import sys
import tempfile
from pathlib import Path

PROBE = """
import sys, time
t0 = time.perf_counter()
import hsim
sim = hsim.Simulation.from_yaml(sys.argv[1])
sim.run(events=1)
print(time.perf_counter() - t0)
"""


def first_event_s(scene, cache_dir=None):
    """Seconds to the first event in a new process (``cache_dir``: numba cache to use)."""
    env = dict(os.environ)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    if cache_dir:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", PROBE, scene], env=env, check=True,
                         capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def main():
    default = Path(__file__).resolve().parents[1] / "configs" / "hard_sphere_gas_3d.yaml"
    scene = sys.argv[1] if len(sys.argv) > 1 else str(default)
    with tempfile.TemporaryDirectory() as cold:
        cold_s = first_event_s(scene, cold)
        warm_s = min(first_event_s(scene, cold) for _ in range(3))
    print(f"{scene}: first event after {warm_s:.2f} s with a warm cache, "
          f"{cold_s:.1f} s cold (compiling)")


if __name__ == "__main__":
    main()
