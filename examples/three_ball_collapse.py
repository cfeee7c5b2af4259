"""Three balls in 1D: the critical restitution 7 − 4√3 of inelastic collapse (docs/theory.md §3).

Reproduces McNamara & Young (1992), Phys. Fluids A 4, 496 (also Constantin, Grossman & Mungan
1995): three equal balls, the outer two converging on the middle one, collide infinitely often
in finite time if and only if e < e_c = 7 − 4√3 = 0.0717967697…; just above e_c the number of
collisions is finite but diverges like (e − e_c)^(−1/2).

Run::

    python examples/three_ball_collapse.py --quick --json three_ball.json --png three_ball.png

``--quick`` (seconds): 5 counts, 24 bisection steps, 3 collapse times; without it 12
counts, 30 steps, 8 collapse times. It prints the collision counts against the exact ones, the
bisected e_c and its error (headline: e_c = 0.0717997 with ``--quick``, 3.0e-6 above 7 − 4√3;
target |error| < 1e-4), the collapse times against the exact geometric sum, and where the run
enters the regime of zero intervals; it exits non-zero if the target is missed. ``--json``
writes every number; ``--png`` (default three_ball_collapse.png) writes a four-panel figure: the
count against e − e_c with 2π/θ, the bisection, the intervals per collision, and the collapse
time's relative error.

The scene is configs/three_ball_collapse.yaml (x = 0, 2, 4.3; v = 0.9, −0.1, −0.8; R = 1/2,
m = 1; total momentum 0): the outer balls converge on the middle one and the collisions
alternate (01)(12)(01)... One (01)+(12) cycle maps the closing speeds w = (v0 − v1, v1 − v2) to
M w, tr M = (1 − 6e + e²)/4, det M = e².

- **Counts.** For e > e_c the eigenvalues are e·exp(±iθ), cos θ = tr M/(2e), and w turns by θ
  per cycle until a closing speed changes sign: about 2π/θ collisions, diverging like
  (e − e_c)^(−1/2). hsim's counts are compared with 2π/θ and with the exact count, the same
  alternating velocity iteration done in rationals (for three balls the next collision is
  always the other pair, so whether it happens depends on the velocities alone).
- **Bisection.** A run is a collapse when hsim's detector fires, tuned here to 500 consecutive
  collisions of one ball at exactly zero interval
  (``window: 0, speed_floor: 0, gap_floor: 0, burst: 500``), or when the speeds underflow
  (|v| < 1e-300) before the balls separate.
- **Collapse time.** The default detector's reported time against the exact t_c: the rational
  event-driven history to K collisions plus its geometric tail Δ_K ρ/(1 − ρ), ρ = λ−/λ+ the
  per-cycle ratio of the intervals.
- **Precision.** Gaps shrink by λ− and speeds by λ+ per cycle, so after ~13 cycles the gaps are
  below the positions' round-off and every later collision comes at dt = 0 exactly: from then
  on the run is the pure velocity iteration w → M w, exact to round-off *relative to the speeds*
  because the centre of mass is at rest (the speeds are small numbers, not small differences of
  large ones). What ends it is the exponent range: the speeds shrink by |λ| ≈ e per cycle and
  reach 1e-308 after ~270 cycles (~540 collisions), so finite counts up to ~526 (burst 500 plus
  ~26 collisions before dt = 0) are resolved and the bisection lands where 2π/θ ≈ 526, i.e.
  e − e_c ≈ 3e-6 above the exact value. Fitting N⁻² (∝ θ² ∝ e − e_c) against e removes that bias.
"""
import argparse
import itertools
import json
import math
import sys
import time
from fractions import Fraction

import numpy as np

import hsim

E_C = 7 - 4 * math.sqrt(3)
X0 = (0.0, 2.0, 4.3)
V0 = (0.9, -0.1, -0.8)
TUNED = {"burst": 500, "window": 0.0, "speed_floor": 0.0, "gap_floor": 0.0}
UNDERFLOW = 1e-300


def scene(e, collapse=None, until=1e3):
    """The three-ball scene (configs/three_ball_collapse.yaml) at restitution ``e``."""
    s = {"name": "three-ball collapse", "dimension": 1, "box": {"kind": "open"},
         "particles": {"position": [[x] for x in X0], "velocity": [[v] for v in V0],
                       "radius": 0.5, "mass": 1.0},
         "collisions": {"model": "restitution", "e": e}, "run": {"until": until}}
    if collapse is not None:
        s["collapse"] = collapse
    return s


def run(e, collapse=TUNED, log=0):
    """Run to t = 1000; returns (collapsed?, collisions, simulation)."""
    sim = hsim.Simulation(scene(e, collapse), log_capacity=log)
    status = sim.run(until=1e3)
    v = sim.state["velocity"].ravel()
    collapsed = status == "collapsed" or float(np.abs(v).max()) < UNDERFLOW
    if not collapsed:  # a finite history ends with the balls separating
        assert np.all(np.diff(v) > 0), (e, v)
    return collapsed, int(sim.summary()["collisions"]), sim


def theta(e):
    """Rotation per cycle above e_c: cos θ = (1 − 6e + e²)/(8e); nan at or below e_c."""
    c = (1 - 6 * e + e * e) / (8 * e)
    return math.acos(c) if c < 1 else math.nan


def eigenvalues(e):
    """λ± of the cycle matrix (real below e_c)."""
    tr = (1 - 6 * e + e * e) / 4
    disc = tr * tr / 4 - e * e
    return tr / 2 + math.sqrt(disc), tr / 2 - math.sqrt(disc)


def exact_count(e, limit=4000):
    """Collisions of the alternating velocity iteration in rationals (None past ``limit``)."""
    e = Fraction(e)
    v = [Fraction(a) for a in V0]
    w1, w2 = v[0] - v[1], v[1] - v[2]
    h = (1 + e) / 2
    for n in range(limit):
        if n % 2 == 0:
            if w1 <= 0:
                return n
            w2 += h * w1
            w1 = -e * w1
        else:
            if w2 <= 0:
                return n
            w1 += h * w2
            w2 = -e * w2
    return None


def exact_history(e, collisions):
    """Exact event-driven history in rationals: the collision times, and after each collision
    the gap of the pair that collides next."""
    x = [Fraction(a) for a in X0]
    v = [Fraction(a) for a in V0]
    e = Fraction(e)
    t, times, gaps = Fraction(0), [], []
    for _ in range(collisions):
        best = None
        for k in range(2):
            closing = v[k] - v[k + 1]
            if closing > 0:
                dt = (x[k + 1] - x[k] - 1) / closing
                if best is None or dt < best[0]:
                    best = (dt, k)
        if best is None:
            break
        dt, k = best
        x = [a + b * dt for a, b in zip(x, v)]
        t += dt
        impulse = (1 + e) * (v[k + 1] - v[k]) / 2
        v[k] += impulse
        v[k + 1] -= impulse
        times.append(t)
        gaps.append(x[2 - k] - x[1 - k] - 1)
    return times, gaps


def exact_collapse_time(e, collisions):
    """t_c = t_K + Δ_K ρ/(1 − ρ), Δ_K = t_K − t_{K−2}, ρ = λ−/λ+ (geometric tail per cycle).

    Also returns the exact time still to go when the next gap first falls below the positions'
    round-off (2^-52 max|x|): past that collision the engine can only collide at dt = 0, so
    that remainder is the error expected of a collapse time measured in double precision.
    """
    times, gaps = exact_history(e, collisions)
    lp, lm = eigenvalues(e)
    rho = lm / lp
    delta = times[-1] - times[-3]
    tail = float(delta) * rho / (1 - rho)
    measured = float((times[-1] - times[-3]) / (times[-3] - times[-5]))
    t_c = float(times[-1]) + tail
    ulp = Fraction(2) ** -52 * Fraction(max(abs(a) for a in X0))
    k = next(i for i, g in enumerate(gaps) if g < ulp)
    return t_c, tail, rho, measured, k + 1, t_c - float(times[k])


def bisect(lo, hi, steps):
    """Bisection of the collapse threshold; ``lo`` collapses, ``hi`` does not."""
    assert run(lo)[0] and not run(hi)[0]
    history = []
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        collapsed, count, _ = run(mid)
        history.append((mid, collapsed, count))
        if collapsed:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi), hi - lo, history


def precision_profile(e):
    """Where the run enters the dt = 0 regime, and the speeds when the detector fires."""
    collapsed, count, sim = run(e, log=2000)
    times = [c[2] for c in sim.collision_log]
    zero = next((k for k in range(1, len(times)) if times[k] == times[k - 1]), None)
    v = np.abs(sim.state["velocity"].ravel()).max()
    return {"e": e, "collapsed": collapsed, "collisions": count,
            "first_zero_interval_collision": zero, "max_speed_at_end": float(v),
            "cycle_speed_factor": float(v) ** (2 / count) if v > 0 else 0.0,
            "intervals": [b - a for a, b in itertools.pairwise(times)]}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="fewer points (seconds)")
    p.add_argument("--json", metavar="PATH", help="write the numbers here")
    p.add_argument("--png", metavar="PATH", default="three_ball_collapse.png")
    args = p.parse_args(argv)
    t_start = time.perf_counter()

    # 1. the count diverges as e -> e_c+
    deltas = ([1e-2, 1e-3, 1e-4, 1e-5, 3e-6] if args.quick else
              [3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 5e-6, 3e-6, 2e-6, 1e-6])
    counts = []
    for d in deltas:
        e = E_C + d
        collapsed, n, _ = run(e)
        exact = exact_count(e) if d >= 3e-6 else None
        counts.append({"e": e, "e_minus_e_c": d, "collisions": n, "collapsed": collapsed,
                       "exact": exact, "two_pi_over_theta": 2 * math.pi / theta(e)})
    # 2. bisection
    e_c, width, history = bisect(0.05, 0.1, 24 if args.quick else 30)
    # where 2π/θ equals the longest resolved finite count: the expected landing point
    n_max = max(c["collisions"] for c in counts if not c["collapsed"])
    lo, hi = E_C + 1e-9, E_C + 1e-2
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if 2 * math.pi / theta(mid) > n_max else (lo, mid)
    e_expected = 0.5 * (lo + hi)
    # model-free extrapolation: N^-2 is linear in e - e_c (θ² ≈ 48.2 (e − e_c))
    fit = [c for c in counts if not c["collapsed"] and c["e_minus_e_c"] <= 1e-3]
    slope, intercept = np.polyfit([c["e"] for c in fit], [c["collisions"] ** -2.0 for c in fit], 1)
    e_c_extrapolated = -intercept / slope
    # 3. collapse time (default detection) against the exact geometric sum
    es = [0.02, 0.05, 0.07] if args.quick else [0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.065, 0.07]
    times = []
    for e in es:
        sim = hsim.Simulation(scene(e))
        status = sim.run(until=1e3)
        report = sim.collapse_report
        k = 120 if e <= 0.06 else 160
        t_c, tail, rho, measured, k_ulp, rest = exact_collapse_time(e, k)
        times.append({"e": e, "status": status, "collisions": sim.summary()["collisions"],
                      "t_hsim": report["time"], "t_exact": t_c, "tail_after_K": tail, "K": k,
                      "rho": rho, "rho_measured": measured,
                      "relative_error": abs(report["time"] - t_c) / t_c,
                      "gap_below_roundoff_after": k_ulp,
                      "expected_relative_error": rest / t_c})
    # 4. precision: dt = 0 from which collision, speed factor per cycle
    profiles = [precision_profile(e) for e in (0.05, E_C - 1e-4, E_C + 1e-4)]

    wall = time.perf_counter() - t_start
    print(f"three balls in 1D (x = {X0}, v = {V0}); exact e_c = 7 - 4√3 = {E_C:.10f}\n")
    print(" e - e_c     hsim count  exact count  2π/θ      status")
    for c in counts:
        ex = "-" if c["exact"] is None else str(c["exact"])
        print(f" {c['e_minus_e_c']:8.1e}   {c['collisions']:10d}  {ex:>11}  {c['two_pi_over_theta']:8.1f}"
              f"  {'collapse (limit)' if c['collapsed'] else 'finite'}")
    print(f"\nbisection ({len(history)} steps, tuned detector): e_c = {e_c:.9f} ± {width / 2:.1e}; "
          f"error {e_c - E_C:+.2e} (target |error| < 1e-4: "
          f"{'met' if abs(e_c - E_C) < 1e-4 else 'MISSED'})")
    print(f"  expected landing point where 2π/θ = {n_max} (longest resolved finite count): "
          f"e_c {e_expected - E_C:+.2e}")
    print(f"  N^-2 linear fit over {len(fit)} counts: e_c = {e_c_extrapolated:.9f} "
          f"(error {e_c_extrapolated - E_C:+.1e})")
    print("\n e      collisions  t_c hsim (default)  t_c exact (K + tail)  rel. error  "
          "gap < ulp after  t_c − t there")
    for r in times:
        print(f" {r['e']:<6g} {r['collisions']:10d}  {r['t_hsim']:.15f}   {r['t_exact']:.15f}"
              f"   {r['relative_error']:.1e}  {r['gap_below_roundoff_after']:15d}  "
              f"{r['expected_relative_error']:.1e}")
    print("\n e               collisions  dt = 0 from collision  speed factor/cycle  max|v| at end")
    for pr in profiles:
        print(f" {pr['e']:.10f}  {pr['collisions']:10d}  {pr['first_zero_interval_collision']!s:>21}"
              f"  {pr['cycle_speed_factor']:18.4f}  {pr['max_speed_at_end']:.2e}")
    print(f"\nwall time {wall:.1f} s")

    out = {"e_c": e_c, "e_c_exact": E_C, "e_c_error": e_c - E_C, "bisection_width": width,
           "bisection": history, "e_c_expected_landing": e_expected, "longest_finite_count": n_max,
           "e_c_extrapolated": float(e_c_extrapolated), "counts": counts,
           "collapse_times": times,
           "precision": [{k: v for k, v in pr.items() if k != "intervals"} for pr in profiles],
           "detector": TUNED, "wall_s": wall}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
    plot(args.png, counts, history, profiles, times)
    return 0 if abs(e_c - E_C) < 1e-4 else 1


def plot(png, counts, history, profiles, times):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 2, figsize=(10, 7.5))
    a = ax[0, 0]
    fin = [c for c in counts if not c["collapsed"]]
    d = np.logspace(-6.2, -1.3, 100)
    a.loglog(d, [2 * math.pi / theta(E_C + x) for x in d], "k-", lw=0.8, label="2π/θ")
    a.loglog([c["e_minus_e_c"] for c in fin], [c["collisions"] for c in fin], "o", label="hsim")
    ex = [c for c in counts if c["exact"] is not None]
    a.loglog([c["e_minus_e_c"] for c in ex], [c["exact"] for c in ex], "x", ms=9,
             label="exact (rationals)")
    lim = [c for c in counts if c["collapsed"]]
    if lim:
        a.loglog([c["e_minus_e_c"] for c in lim], [c["collisions"] for c in lim], "v",
                 label="detector/underflow limit")
    a.set_xlabel("e − e_c")
    a.set_ylabel("collisions")
    a.set_title("count diverges as e → e_c⁺")
    a.legend(fontsize=8)
    a = ax[0, 1]
    a.semilogy(range(1, len(history) + 1), [abs(h[0] - E_C) for h in history], ".-")
    a.axhline(1e-4, color="r", lw=0.8, ls="--", label="target 1e-4")
    a.set_xlabel("bisection step")
    a.set_ylabel("|e − (7 − 4√3)|")
    a.set_title("bisection of e_c")
    a.legend(fontsize=8)
    a = ax[1, 0]
    for pr in profiles:
        iv = np.array(pr["intervals"][:80])
        k = np.arange(1, len(iv) + 1)
        a.semilogy(k[iv > 0], iv[iv > 0], ".", ms=3, label=f"e = {pr['e']:.5f}")
    a.set_xlabel("collision k")
    a.set_ylabel("t_k − t_(k−1) (zeros not shown)")
    a.set_title("intervals: exactly 0 after the gaps reach round-off")
    a.legend(fontsize=8)
    a = ax[1, 1]
    a.semilogy([r["e"] for r in times], [max(r["relative_error"], 1e-17) for r in times], "o-")
    a.axvline(E_C, color="k", lw=0.8, ls=":")
    a.set_xlabel("e")
    a.set_ylabel("|t_c(hsim) − t_c| / t_c")
    a.set_title("collapse time vs exact geometric sum")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    print(f"wrote {png}")


if __name__ == "__main__":
    sys.exit(main())
