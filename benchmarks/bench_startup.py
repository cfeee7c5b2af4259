"""Start-up of ``hsim``: seconds from ``import hsim`` to the first event, warm and cold numba cache.

Each measurement is a fresh process; "cold" points numba at an empty cache directory, so it
includes compiling every kernel the scene needs.

    python scripts/bench_startup.py [configs/hard_sphere_gas_3d.yaml]
"""
import os
import subprocess
import sys
import tempfile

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
    if cache_dir:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", PROBE, scene], env=env, check=True,
                         capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def main():
    scene = sys.argv[1] if len(sys.argv) > 1 else "configs/hard_sphere_gas_3d.yaml"
    with tempfile.TemporaryDirectory() as cold:
        cold_s = first_event_s(scene, cold)
        warm_s = min(first_event_s(scene, cold) for _ in range(3))
    print(f"{scene}: first event after {warm_s:.2f} s with a warm cache, "
          f"{cold_s:.1f} s cold (compiling)")


if __name__ == "__main__":
    main()
