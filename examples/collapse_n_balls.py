"""N balls in 1D: the critical restitution of inelastic collapse rises with N (docs/theory.md §3).

Reproduces McNamara & Young (1992), Phys. Fluids A 4, 496: the critical restitution e_c(N)
below which N balls collapse rises with N; the symmetric four-ball line and its mirror image,
two balls on a wall, have e_c = 3 − 2√2 = 0.171573 exactly; for e → 1 the number of balls
needed grows like −ln(1 − e)/(1 − e) (their estimate ln(4/(1 − e))/(1 − e) gives 88 at
e = 0.95). The three-ball line (N = 3) checks against 7 − 4√3.

Run::

    python examples/collapse_n_balls.py --quick --json n_balls.json --png n_balls.png

``--quick`` (a scan step of 0.05 and 12 bisection steps; seconds) or the default (step
0.02, 20 steps). It prints a table of e_c for N = 1…12 in three starts (line, wall, elastic
wall), the errors of the three-ball and four-ball values against 7 − 4√3 and 3 − 2√2 (headline:
two balls on a wall at e_c = 0.171576 with ``--quick``, 3e-6 above 3 − 2√2), whether e_c rises
with N, and the ratio N_c/[−ln(1 − e_c)/(1 − e_c)]. ``--json`` writes every number; ``--png``
(default collapse_n_balls.png) writes e_c against N and N_c against the large-N scale.

Equal balls, R = 1/2, m = 1, on an open line or against a wall. Two starts:

- **line** ("the free line converging on a middle ball"): ball m = N // 2 at rest at x = 0;
  the m balls to its left at x = −3j (j = 1…m) move right at speed N − 1 − m, the N − 1 − m
  balls to its right at x = 3.3j move left at speed m. The speeds are integers, so the total
  momentum is exactly 0 and a collapse of the whole line shrinks the velocities themselves (in
  full relative precision), not their differences from a moving centre of mass. N = 3 is the
  three-ball problem (x = −3, 0, 3.3; v = 1, 0, −1).
- **wall** ("N balls driven into a wall"): ball j at x = 1.5 + 3j (j = 0…N−1), all at v = −1,
  towards a wall at x = 0 (``box: walls``; the far wall at 10^7 is never reached). With the
  wall's restitution equal to the balls' (``box.e = e``, the default) this is exactly the
  mirror-symmetric 2N-ball line: the two middle balls of the mirror pair collide like a ball on
  a wall. ``wall e_w=1`` is the same start with an elastic wall, which mirrors to a 2N-ball line
  whose middle pair collides elastically (a different, less dissipative problem).

A run is a collapse when the detector fires (``window: 0, speed_floor: 0, gap_floor: 0,
burst: 1000``: 1000 collisions of one ball in a row at exactly zero interval), or when the run
ends with two balls (or a ball and the wall) in contact and not separating: the speeds
underflowed to zero, or the velocity differences went below the round-off of the velocities (a
stalled clump). Otherwise the balls separate after finitely many collisions. For each N a scan
in e finds the last collapsing value (and checks that collapse holds at every e below it), then
bisection refines it.
"""
import argparse
import itertools
import json
import math
import sys
import time

import numpy as np

import hsim

DETECT = {"burst": 1000, "window": 0.0, "speed_floor": 0.0, "gap_floor": 0.0}
STAGES = (10.0, 1e2, 1e3, 1e4, 1e5, 1e6)
WALL_BOX = 1e7
E_SYM4 = 3 - 2 * math.sqrt(2)
E_C3 = 7 - 4 * math.sqrt(3)


def line_start(n):
    """The free line converging on its middle ball (module docstring)."""
    m = n // 2
    x, v = np.zeros(n), np.zeros(n)
    for j in range(1, m + 1):
        x[m - j], v[m - j] = -3.0 * j, float(n - 1 - m)
    for j in range(1, n - m):
        x[m + j], v[m + j] = 3.3 * j, -float(m)
    assert v.sum() == 0.0
    return x, v


def wall_start(n):
    """N balls at x = 1.5 + 3j moving at −1 towards the wall at 0."""
    return 1.5 + 3.0 * np.arange(n), -np.ones(n)


def symmetric_four():
    """The mirror-symmetric four-ball line."""
    return np.array([-4.5, -1.5, 1.5, 4.5]), np.array([1.0, 1.0, -1.0, -1.0])


def scene(kind, n, e):
    if kind == "line":
        x, v = line_start(n)
    elif kind == "four":
        x, v = symmetric_four()
    else:
        x, v = wall_start(n)
    box = {"kind": "open"}
    if kind.startswith("wall"):
        box = {"kind": "walls", "size": [WALL_BOX]}
        if kind == "wall_elastic":
            box["e"] = 1.0
    return {"dimension": 1, "box": box,
            "particles": {"position": [[a] for a in x], "velocity": [[a] for a in v],
                          "radius": 0.5, "mass": 1.0},
            "collisions": {"model": "restitution", "e": e}, "run": {"until": STAGES[-1]},
            "collapse": DETECT}


def outcome(kind, n, e):
    """(collapsed?, collisions, how): run in stages until the balls separate or stall."""
    sim = hsim.Simulation(scene(kind, n, e))
    for until in STAGES:
        status = sim.run(until=until)
        if status == "collapsed":
            return True, sim.summary()["collisions"], "detector"
        stuck = _stuck(kind, sim.state["position"].ravel(), sim.state["velocity"].ravel())
        if stuck is None:
            return False, sim.summary()["collisions"], "separated"
        if stuck == "underflow":
            return True, sim.summary()["collisions"], "underflow"
    return True, sim.summary()["collisions"], "stalled"


def _stuck(kind, x, v):
    """None if no contact is closing or at rest (the balls separate for ever), else why not."""
    touching = np.diff(x) - 1.0 <= 1e-9
    dv = np.diff(v)
    wall = kind.startswith("wall") and x[0] - 0.5 <= 1e-9 and v[0] <= 0.0
    if not (np.any(touching & (dv <= 0.0)) or wall):
        if kind.startswith("wall") and v[0] < 0.0:
            return "moving"  # still heading for the wall: not finished
        if np.any(dv < 0.0):
            return "moving"  # a pair still closing in
        return None
    if np.all(np.abs(v) < 1e-300):
        return "underflow"
    return "contact"


def critical(kind, n, step, bisect_steps):
    """Scan e in ``step``s for the last collapse, check none missing below, then bisect."""
    grid = np.round(np.arange(step, 1.0, step), 10)
    flags = [outcome(kind, n, float(e))[0] for e in grid]
    if not any(flags):
        return {"N": n, "kind": kind, "e_c": None, "monotonic": True, "scan_step": step}
    last = max(k for k, f in enumerate(flags) if f)
    monotonic = all(flags[: last + 1])
    lo = float(grid[last])
    hi = float(grid[last + 1]) if last + 1 < len(grid) else 1.0
    for _ in range(bisect_steps):
        mid = 0.5 * (lo + hi)
        if outcome(kind, n, mid)[0]:
            lo = mid
        else:
            hi = mid
    below = outcome(kind, n, lo)
    above = outcome(kind, n, hi)
    e_c = 0.5 * (lo + hi)
    # a fine scan of ±2e-3 around e_c: collapse windows above it, or gaps below it, make the
    # threshold fuzzy; the band is [first e without collapse, last e with collapse]
    fine = [e_c + d for d in np.linspace(-2e-3, 2e-3, 41 if step < 0.05 else 21)]
    flags = [outcome(kind, n, e)[0] for e in fine]
    yes = [e for e, f in zip(fine, flags) if f]
    no = [e for e, f in zip(fine, flags) if not f]
    band = [float(min(no)) if no else None, float(max(yes)) if yes else None]
    return {"N": n, "kind": kind, "e_c": e_c, "bracket": [lo, hi],
            "monotonic": bool(monotonic and (not no or not yes or max(yes) < min(no))),
            "band": band, "scan_step": step,
            "collisions_below": below[1], "how_below": below[2], "collisions_above": above[1]}


def my_law(e):
    """McNamara & Young's large-N scale −ln(1 − e)/(1 − e)."""
    return -math.log(1 - e) / (1 - e)


def my_estimate(e):
    """Their estimate ln(4/(1 − e))/(1 − e) (88 at e = 0.95)."""
    return math.log(4 / (1 - e)) / (1 - e)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="coarser scan, fewer bisection steps")
    p.add_argument("--json", metavar="PATH", help="write the numbers here")
    p.add_argument("--png", metavar="PATH", default="collapse_n_balls.png")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    step, steps = (0.05, 12) if args.quick else (0.02, 20)
    ns = range(3, 13)
    results = {"line": [critical("line", n, step, steps) for n in ns],
               "wall": [critical("wall", n, step, steps) for n in range(1, 13)],
               "wall_elastic": [critical("wall_elastic", n, step, steps) for n in range(2, 13)]}
    four = critical("four", 4, step, steps)
    two_wall = next(r for r in results["wall"] if r["N"] == 2)
    three = next(r for r in results["line"] if r["N"] == 3)
    wall_s = time.perf_counter() - t0

    def fmt(r):
        if r is None or r["e_c"] is None:
            return "      -          ".ljust(17)
        lo, hi = r["band"]
        fuzz = "" if r["monotonic"] else f"±{(hi - lo) / 2:.0e}"
        return f"{r['e_c']:.6f}{fuzz}".ljust(17)

    by = {k: {r["N"]: r for r in v} for k, v in results.items()}
    print("critical restitution e_c (collapse below, finitely many collisions above); "
          f"resolution ±{step / 2 ** (steps + 1):.1e}")
    print("(±: half-width of the band of e, within ±2e-3 of the bisected value, where collapsing"
          " and non-collapsing runs interleave)")
    print("  N   line (N balls)    wall (= 2N line)  wall e_w=1        2N  −ln(1−e)/(1−e) at "
          "wall e_c")
    for n in range(1, 13):
        w = by["wall"].get(n)
        law = my_law(w["e_c"]) if w and w["e_c"] else float("nan")
        print(f" {n:2d}   {fmt(by['line'].get(n))} {fmt(w)} "
              f"{fmt(by['wall_elastic'].get(n))} {2 * n:3d}  {law:8.2f}")
    print(f"\nthree balls (line N = 3): e_c = {three['e_c']:.6f}, exact 7 − 4√3 = {E_C3:.6f} "
          f"(error {three['e_c'] - E_C3:+.1e})")
    print(f"symmetric four balls: e_c = {four['e_c']:.6f}; two balls on a wall: "
          f"{two_wall['e_c']:.6f}; exact 3 − 2√2 = {E_SYM4:.6f} "
          f"(errors {four['e_c'] - E_SYM4:+.1e}, {two_wall['e_c'] - E_SYM4:+.1e})")
    rising = {k: all(b["e_c"] > a["e_c"] for a, b in itertools.pairwise(v)
                     if a["e_c"] and b["e_c"])
              for k, v in results.items()}
    print(f"e_c rises with N: {rising}")
    fit = [(2 * r["N"], r["e_c"]) for r in results["wall"] if r["e_c"] and r["N"] >= 4]
    fit += [(r["N"], r["e_c"]) for r in results["line"] if r["e_c"] and r["N"] >= 8]
    ratio = [n / my_law(e) for n, e in fit]
    print("N_c / [−ln(1 − e_c)/(1 − e_c)] for N >= 8: "
          + ", ".join(f"{n}:{q:.2f}" for (n, _), q in zip(fit, ratio))
          + f"  (McNamara–Young's ln(4/(1 − e))/(1 − e) at the 24-ball e_c: "
            f"{my_estimate(by['wall'][12]['e_c']):.1f})")
    print(f"wall time {wall_s:.1f} s")
    out = {"results": results, "symmetric_four": four, "e_sym4_exact": E_SYM4,
           "e_c3_exact": E_C3, "rising": rising, "detector": DETECT, "scan_step": step,
           "bisection_steps": steps, "my_ratio": [{"N": n, "e_c": e, "ratio": q}
                                                  for (n, e), q in zip(fit, ratio)],
           "wall_s": wall_s}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
    plot(args.png, results, four)
    return 0


def plot(png, results, four):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    a = ax[0]
    for kind, label, mult in (("line", "free line, N balls", 1), ("wall", "N on a wall (2N line)", 2),
                              ("wall_elastic", "N on an elastic wall", 1)):
        pts = [(r["N"] * mult, r["e_c"]) for r in results[kind] if r["e_c"]]
        a.plot(*zip(*pts), "o-", ms=4, label=label + (" (x = 2N)" if mult == 2 else ""))
    a.axhline(E_C3, color="k", ls=":", lw=0.8)
    a.axhline(E_SYM4, color="k", ls="--", lw=0.8)
    a.plot([4], [four["e_c"]], "k*", ms=10, label="symmetric four (3 − 2√2 dashed)")
    a.set_xlabel("number of balls")
    a.set_ylabel("critical e_c")
    a.legend(fontsize=7)
    a.set_title("collapse needs more balls as e grows")
    a = ax[1]
    for kind, mult in (("line", 1), ("wall", 2)):
        pts = [(my_law(r["e_c"]), r["N"] * mult) for r in results[kind] if r["e_c"]]
        a.plot(*zip(*pts), "o", label=kind)
    e = np.linspace(0.05, 0.9, 100)
    a.plot([my_law(x) for x in e], [my_estimate(x) for x in e], "k-", lw=0.8,
           label="ln(4/(1−e))/(1−e) (McNamara & Young)")
    a.set_xlabel("−ln(1 − e_c)/(1 − e_c)")
    a.set_ylabel("balls needed N_c")
    a.legend(fontsize=7)
    a.set_title("large-N trend")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    print(f"wrote {png}")


if __name__ == "__main__":
    sys.exit(main())
