"""Runaway growth of planetesimals at 1 AU, in hsim and in REBOUND.

Reproduces, scaled down, the runaway growth of Kokubo & Ida (1996, Icarus 123, 180): a swarm of
equal planetesimals on near-circular orbits about the Sun (``generate: {kind:
planetesimal_disk}``, Rayleigh eccentricities and inclinations with ``i_rms = e_rms/2``, radii
enlarged by ``f`` to shorten the growth time by about ``f²``) grows by pairwise accretion; with
strong gravitational focusing (escape speed far above the random speed) the largest body grows
faster than the rest, so ``m_max/⟨m⟩`` rises with time and the cumulative mass distribution
``N(>m)`` develops a tail of large bodies. Units: AU, years, solar masses (``GM_sun = 4π²``).

hsim runs the swarm twice, with merging below the mutual escape speed (``collisions: {model:
merge}``, pkdgrav's criterion; faster pairs bounce with the default ``e = 0``) and with the
Leinhardt & Stewart (2012) outcomes (``{model: outcome, law: leinhardt_stewart}``), both with
direct self-gravity and the Sun as a ``central_mass`` field; collisions are found exactly
between kicks. Side by side, the same initial state in REBOUND (``pip install rebound``; the
Sun a particle, leapfrog at hsim's kick step, direct gravity, collisions searched at every step
by ``direct``, resolved by ``merge``, which merges every contact, as hsim's ``merge: always``,
run ``always``): a collision is found only if the spheres overlap at the end of a step. For
each run: the wall time, the collisions found (every contact: mergers, bounces and outcomes),
the pairs overlapping at the end and the largest mass at equal times.

The runaway diagnostics: ``m_max/⟨m⟩`` at each sample time (runaway growth: it rises; orderly
growth: it stays near 1 or falls) and the slope ``α`` of the cumulative distribution's tail,
``N(>m) ∝ m^−α`` fitted over the bodies of at least ``TAIL_MIN`` initial masses (Kokubo & Ida
1996: ``dn/dm ∝ m^−2.5`` in the runaway tail, ``α ≈ 1.5``; ``None`` while fewer than
``TAIL_BODIES`` bodies have grown that far).

Run::

    python examples/runaway_growth.py --quick --json runaway.json     # N = 300, f = 20: seconds, once compiled
    python examples/runaway_growth.py --json runaway.json             # N = 1000, f = 10, 20 orbits

Measured on a shared two-core machine (20 orbits, N = 1000, f = 10; wall time, one run): hsim
0.80 s per orbit with ``merge`` and direct gravity and 1.20 s with ``leinhardt_stewart``,
REBOUND 1.35 s per orbit at the kick step and 1.51 s at a quarter of it
(``--rebound-substeps 4``). (The swarm moves in a bulk flow: each planetesimal at the
orbital speed, slowly against its neighbours, so hsim sizes its neighbour skins for about ten
neighbours, :func:`hsim.engine.system.bulk_skin_factor`: with a skin of half a radius the
refreshes alone would take 83 s per orbit.) At ``f = 10`` an impact at the escape speed crosses more
than a diameter in one kick step, so REBOUND, which finds a collision only if the spheres
overlap at the end of a step, misses most of them: 165 mergers at the kick step, 483 at a
quarter of it, while hsim found 723 contacts (mergers, and bounces above the escape speed).
With merge, hsim and REBOUND at the finer step agree on the growth: ``m_max`` from 5 to 23
initial masses, ``m_max/⟨m⟩`` from 4.2 to 12.8 (11.9), tail slope ``α`` from 3.6 to 1.6
(1.6); hsim ``always`` (REBOUND's rule) merged 464 times (REBOUND at the finer step 483),
``m_max`` 27 initial masses, ``α`` 1.5. The Leinhardt–Stewart run: 219 mergers, 93 partial accretions, 162 hit-and-runs, 2.5 initial masses
of debris, ``m_max`` from 4 to 22 initial masses, ``m_max/⟨m⟩`` from 3.5 to 14.9, ``α`` from
3.3 to 1.9. At ``f = 20`` (``--quick``: hsim 0.19 s per orbit with ``merge``, REBOUND 0.10)
REBOUND's step resolves the contacts and the counts agree (185 and hsim ``always``'s 195).

(REBOUND rows need ``rebound`` importable by the same Python; without it they are skipped.)
``--json`` writes ``times``, ``m_max_over_mean`` and ``tail_slope`` (per run), the rows
``{code, wall_s, collisions, overlaps, m_max}``, the final masses and the parameters;
``--codes`` runs a subset (``merge``, ``always``, ``outcome``, ``rebound``) and ``--n``,
``--f`` and ``--orbits`` override the swarm; the figure (``--png``, default
``runaway_growth.png``) shows ``m_max/⟨m⟩`` against time and the final ``N(>m)``.
"""
import argparse
import json
import math
import time

import numpy as np

import hsim
from hsim import laws
from hsim.scene.build import build_particles
from hsim.scene.load import load_scene

GM_SUN = 4.0 * math.pi ** 2  # AU³/yr²
BULK_DENSITY = 3.0e6  # solar masses per AU³: about 1.8 g/cm³
RHO1 = 1.684e6  # LS2012's ρ1 = 1 g/cm³ in M_sun/AU³ (1.989e33 g / (1.496e13 cm)³ = 5.94e-7 g/cm³)

QUICK = dict(n=300, a_min=0.99, a_max=1.01, m=1e-7, e_rms=0.002, f=20.0, orbits=10, samples=10)
FULL = dict(n=1000, a_min=0.98, a_max=1.02, m=3e-8, e_rms=0.002, f=10.0, orbits=20, samples=20)


TAIL_MIN = 2.0  # the tail: bodies of at least this many initial masses ...
TAIL_BODIES = 5  # ... and at least this many of them for a slope


def scene(p, model, seed=1):
    """The swarm's scene for ``model`` ``merge`` (below the escape speed), ``always`` (every
    contact) or ``outcome`` (Leinhardt–Stewart)."""
    collisions = ({"model": "merge"} if model == "merge" else
                  {"model": "merge", "merge": "always"} if model == "always" else
                  {"model": "outcome", "law": "leinhardt_stewart",
                   "min_fragment_mass": p["m"] / 10, "rho1": RHO1})
    return {"dimension": 3,
            "particles": {"generate": {"kind": "planetesimal_disk", "n": p["n"],
                                       "a_min": p["a_min"], "a_max": p["a_max"],
                                       "total_mass": p["n"] * p["m"],
                                       "bulk_density": BULK_DENSITY, "e_rms": p["e_rms"],
                                       "radius_factor": p["f"], "seed": seed}},
            "fields": [{"kind": "central_mass", "GM": GM_SUN}],
            "gravity": {"G": GM_SUN, "method": "direct", "dt": kick_step()},
            "collisions": collisions,
            "run": {"until": float(p["orbits"])}}


def kick_step():
    """The kick step: the central field's rule ``0.02 √(a³/GM)`` at 1 AU, about P/314."""
    return 0.02 / math.sqrt(GM_SUN)


def overlaps(pos, rad):
    """Pairs closer than the sum of their radii."""
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    np.fill_diagonal(d, np.inf)
    return int(np.sum(d < rad[:, None] + rad[None]) // 2)


def tail_slope(m, m0):
    """``α`` of ``N(>m) ∝ m^−α`` (least squares in log–log) over the bodies of at least
    ``TAIL_MIN m0``, or None with fewer than ``TAIL_BODIES`` of them or one mass alone."""
    m = np.sort(np.asarray(m))[::-1]
    big = m[m >= TAIL_MIN * m0 * (1 - 1e-9)]
    if len(big) < TAIL_BODIES or big[0] == big[-1]:
        return None
    n_above = np.arange(1, len(big) + 1)
    return float(-np.polyfit(np.log(big), np.log(n_above), 1)[0])


def run_hsim(p, model, times):
    """The swarm in hsim: ``m_max/⟨m⟩``, ``m_max`` and the tail slope at ``times``, wall time,
    collisions."""
    sim = hsim.Simulation(scene(p, model))
    sim.compile()
    ratio, m_max, slope, wall = [], [], [], 0.0
    for t in times:
        w0 = time.perf_counter()
        sim.run(until=t)
        wall += time.perf_counter() - w0
        m = np.asarray(sim.state["mass"])
        ratio.append(float(m.max() / m.mean()))
        m_max.append(float(m.max()))
        slope.append(tail_slope(m, p["m"]))
        print(f"  hsim {model} t = {t:g}: wall {wall:.1f} s, N {len(m)}, m_max/<m> "
              f"{ratio[-1]:.2f}", flush=True)
    s = sim.summary()
    # every contact found: bounces and mergers (merge), or every outcome (outcome)
    found = s["outcomes"] if model == "outcome" else s["collisions"] + s["merges"]
    st = sim.state
    row = {"code": f"hsim {model}", "wall_s": wall, "collisions": int(found),
           "overlaps": overlaps(np.asarray(st["position"]), np.asarray(st["radius"])),
           "m_max": m_max[-1], "n_end": len(st["mass"]),
           "debris_mass": float(s.get("debris_mass", 0.0)),
           "radius_factor": s.get("radius_factor")}
    if model == "outcome":  # how often each regime came up
        regimes = sim.genealogy.table()["regime"].astype(int)
        row["regimes"] = {laws.REGIMES[k]: int(np.sum(regimes == k)) for k in set(regimes)}
    return row, ratio, m_max, slope, np.sort(np.asarray(st["mass"]))


def run_rebound(p, times, substeps=1):
    """The same initial state in REBOUND: the Sun as particle 0, leapfrog at hsim's kick step
    (divided by ``substeps``), direct gravity, ``collision = "direct"``,
    ``collision_resolve = "merge"``."""
    import rebound
    init = build_particles(load_scene(scene(p, "merge")))
    sim = rebound.Simulation()
    sim.G = GM_SUN
    sim.integrator = "leapfrog"
    sim.gravity = "basic"
    sim.collision = "direct"
    sim.collision_resolve = "merge"
    sim.dt = kick_step() / substeps
    sim.add(m=1.0, r=0.005)
    for x, v, m, r in zip(init.position, init.velocity, init.mass, init.radius):
        sim.add(m=float(m), r=float(r), x=float(x[0]), y=float(x[1]), z=float(x[2]),
                vx=float(v[0]), vy=float(v[1]), vz=float(v[2]))
    sim.move_to_com()
    ratio, m_max, slope, wall = [], [], [], 0.0
    for t in times:
        w0 = time.perf_counter()
        sim.integrate(t, exact_finish_time=0)
        wall += time.perf_counter() - w0
        m = np.array([q.m for q in sim.particles[1:]])
        ratio.append(float(m.max() / m.mean()))
        m_max.append(float(m.max()))
        slope.append(tail_slope(m, p["m"]))
    pos = np.array([[q.x - sim.particles[0].x, q.y - sim.particles[0].y,
                     q.z - sim.particles[0].z] for q in sim.particles[1:]])
    rad = np.array([q.r for q in sim.particles[1:]])
    name = "rebound merge" + (f" dt/{substeps}" if substeps > 1 else "")
    row = {"code": name, "wall_s": wall, "collisions": int(p["n"] - (sim.N - 1)),
           "overlaps": overlaps(pos, rad), "m_max": m_max[-1], "n_end": sim.N - 1}
    return row, ratio, m_max, slope, np.sort(m)


def plot(path, times, curves, final):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for name, ratio in curves.items():
        ax1.plot(times, ratio, marker="o", label=name)
    ax1.set_xlabel("t (yr = orbits at 1 AU)")
    ax1.set_ylabel("m_max / <m>")
    ax1.legend()
    for name, m in final.items():
        ax2.step(m[::-1], np.arange(1, len(m) + 1), where="post", label=name)
    ax2.set_xscale("log")
    ax2.set_yscale("log")
    ax2.set_xlabel("m (M_sun)")
    ax2.set_ylabel("N(>m)")
    ax2.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def report(row, ratio):
    print(f"{row['code']:>14}: wall {row['wall_s']:.1f} s, {row['collisions']} collisions, "
          f"{row['overlaps']} overlaps, m_max/<m> {ratio[-1]:.2f}, N {row['n_end']}", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 300, f = 20, 10 orbits")
    ap.add_argument("--json", help="write every number measured to this path")
    ap.add_argument("--png", default="runaway_growth.png", help="the figure")
    ap.add_argument("--orbits", type=float, help="override the number of orbits")
    ap.add_argument("--n", type=int, help="override the number of planetesimals")
    ap.add_argument("--f", type=float, help="override the radius factor")
    ap.add_argument("--rebound-substeps", type=int, default=1,
                    help="REBOUND's step: hsim's kick step divided by this")
    ap.add_argument("--codes", default="merge,outcome,rebound",
                    help="which runs: merge, always, outcome, rebound (comma-separated)")
    args = ap.parse_args(argv)
    p = dict(QUICK if args.quick else FULL)
    for key in ("orbits", "n", "f"):
        if getattr(args, key):
            p[key] = getattr(args, key)
    times = [p["orbits"] * (k + 1) / p["samples"] for k in range(p["samples"])]
    rows, curves, final, m_max, slopes = [], {}, {}, {}, {}
    for code in args.codes.split(","):
        if code == "rebound":
            try:
                row, ratio, mm, sl, m = run_rebound(p, times, args.rebound_substeps)
            except ImportError:
                print("rebound not importable: no REBOUND row")
                continue
        else:
            row, ratio, mm, sl, m = run_hsim(p, code, times)
        rows.append(row)
        name = row["code"]
        curves[name], final[name], m_max[name], slopes[name] = ratio, m, mm, sl
        report(row, ratio)
    orbits = p["orbits"]
    for r in rows:
        r["wall_s_per_orbit"] = r["wall_s"] / orbits
    print("t      " + "  ".join(f"{name:>14}" for name in curves))
    for k, t in enumerate(times):
        print(f"{t:6.2f} " + "  ".join(f"{curves[name][k]:14.2f}" for name in curves))
    print("tail slope alpha of N(>m) at the end: " + ", ".join(
        f"{name} {'-' if sl[-1] is None else f'{sl[-1]:.2f}'}" for name, sl in slopes.items()))
    plot(args.png, times, curves, final)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"times": times, "m_max_over_mean": curves, "m_max": m_max,
                       "tail_slope": slopes, "rows": rows, "params": p,
                       "kick_step": kick_step(),
                       "final_masses": {k: v.tolist() for k, v in final.items()}}, f, indent=1)


if __name__ == "__main__":
    main()
