"""Round-off against run time: the energy error and the momentum drift of elastic runs.

Periodic, N = 1000, 3D η = 0.3 and 2D φ = 0.4 with σ = 1, and 3D with σ = 1.1 as a control:
the relative energy error and the momentum drift (``summary()``) at logarithmically spaced
collision counts, against collisions and wall time (figure and table). With σ = 1 every
contact distance lies on a power of two, where rounding is one-sided, so the energy error
grows linearly (a bias of about 1.5 ulp of a particle's energy per collision) instead of as
a random walk. The bounds: energy, a worst case of 10 ulp of the two colliding particles'
energy per collision, all of one sign, ``|ΔE/E| ≤ 20 ε C/N``; momentum, a random walk of
10 ulp per collision, ``drift ≤ 10 ε √(2C)/N`` (``ε = 2.2e-16``, C collisions).
"""
from __future__ import annotations

import math
import time

import numpy as np

import hsim
from .scenes import EPS, gas_scene

TITLE = "Error against run time (elastic, periodic, N = 1000)"
SERIES = ((3, 0.3, 0.5), (2, 0.4, 0.5), (3, 0.3, 0.55))  # dimension, φ, radius
N = 1000


def energy_bound(collisions, n) -> float:
    """``20 ε C/N``: 10 ulp of two particles' energy per collision, all of one sign."""
    return 20 * EPS * collisions / n


def momentum_bound(collisions, n) -> float:
    """``10 ε √(2C)/N``: a random walk of 10 ulp per collision."""
    return 10 * EPS * math.sqrt(2 * collisions) / n


def run(rec, cfg) -> dict:
    """The three series; the figure and the table."""
    rec.start(TITLE)
    series = [one_series(rec, cfg, dim, phi, radius) for dim, phi, radius in SERIES]
    return {"figure": plot(series, cfg), "notes": table(series)}


def one_series(rec, cfg, dim, phi, radius) -> dict:
    """One elastic run sampled at log-spaced collision counts and its two checks."""
    scene = gas_scene(N, phi, dim, seed=7)
    scene["particles"]["radius"] = radius
    sim = hsim.Simulation(scene)
    sim.run(events=1)  # compile and warm up outside the clock
    rows = []
    marks = np.unique(np.logspace(3, math.log10(cfg["err_collisions"]),
                                  cfg["err_points"]).astype(int))
    t0 = time.perf_counter()
    wall_run = sim.wall_s
    for mark in marks:
        sim.run(events=int(mark - sim.summary()["collisions"]))
        s = sim.summary()
        rows.append({"collisions": s["collisions"], "wall_s": s["wall_s"] - wall_run,
                     "energy_error": abs(s["relative_energy_change"]),
                     "momentum_drift": s["momentum_drift"], "max_overlap": s["max_overlap"]})
    wall = time.perf_counter() - t0
    last = rows[-1]
    c = last["collisions"]
    label = f"{dim}D φ={phi:g} σ={2 * radius:g}"
    rec.below(f"{label} |ΔE/E| after {c:.0e} collisions", last["energy_error"],
              energy_bound(c, N), wall / 2,
              ulp_per_collision=last["energy_error"] * N / (2 * EPS * c))
    rec.below(f"{label} momentum drift after {c:.0e}", last["momentum_drift"],
              momentum_bound(c, N), wall / 2,
              ulp_random_walk=last["momentum_drift"] * N / (EPS * math.sqrt(2 * c)))
    x = np.log([r["collisions"] for r in rows[2:]])
    y = np.log([max(r["energy_error"], 1e-300) for r in rows[2:]])
    exponent = float(np.polyfit(x, y, 1)[0]) if len(x) > 2 else float("nan")
    return {"rows": rows, "exponent": exponent, "rate": c / max(last["wall_s"], 1e-9),
            "label": f"{dim}D σ={2 * radius:g}"}


def ulp_per_collision(row) -> float:
    """The energy error per collision in ulp of a particle's energy, ``|ΔE/E|·N/(εC)``."""
    return row["energy_error"] * N / (EPS * row["collisions"])


def table(series) -> list[str]:
    """Markdown rows of each series at four collision counts, and the growth exponents."""
    lines = ["| run | collisions | wall s | \\|ΔE/E\\| | momentum drift | max overlap |",
             "|---|---|---|---|---|---|"]
    for s in series:
        rows = s["rows"]
        for i in sorted({0, len(rows) // 3, 2 * len(rows) // 3, len(rows) - 1}):
            r = rows[i]
            lines.append(f"| {s['label']} | {r['collisions']:.3g} | {r['wall_s']:.2f} | "
                         f"{r['energy_error']:.2e} | {r['momentum_drift']:.2e} | "
                         f"{r['max_overlap']:.1e} |")
    ulp = ", ".join(f"{s['label']} {ulp_per_collision(s['rows'][-1]):.2f}" for s in series)
    lines += ["", "Growth of |ΔE/E| with C (log-log slope): "
              + ", ".join(f"{s['label']} {s['exponent']:.2f}" for s in series)
              + " (0.5 = random walk, 1 = systematic). Energy error per collision in ulp of a "
              "particle's energy, |ΔE/E|·N/(εC): " + ulp + ". Speed "
              + ", ".join(f"{s['label']} {s['rate']:.3g} coll/s" for s in series) + ".", ""]
    return lines


def plot(series, cfg):
    """The errors against collisions and against wall time, with the bounds."""
    from .report import pyplot, save
    plt = pyplot(cfg)
    if plt is None or not series:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for s in series:
        c = np.array([r["collisions"] for r in s["rows"]], float)
        w = np.array([r["wall_s"] for r in s["rows"]])
        e = np.array([r["energy_error"] for r in s["rows"]])
        p = np.array([r["momentum_drift"] for r in s["rows"]])
        for ax, x in ((axes[0], c), (axes[1], w)):
            line, = ax.loglog(x, np.maximum(e, 1e-18), "o-", ms=3,
                              label=f"|ΔE/E| {s['label']}")
            ax.loglog(x, np.maximum(p, 1e-18), "s--", ms=3, color=line.get_color(),
                      label=f"momentum drift {s['label']}")
    c = np.logspace(3, math.log10(cfg["err_collisions"]), 50)
    axes[0].loglog(c, energy_bound(c, N), "k:", lw=1, label="20εC/N (energy bound)")
    axes[0].loglog(c, 10 * EPS * np.sqrt(2 * c) / N, "k-.", lw=1,
                   label="10ε√(2C)/N (momentum bound)")
    axes[0].loglog(c, EPS * c / N, color="0.6", lw=1, label="εC/N")
    axes[0].set(xlabel="collisions C", ylabel="relative error")
    axes[1].set(xlabel="wall time of the run (s)", ylabel="relative error")
    axes[0].legend(fontsize=7)
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    return save(fig, cfg, "error_vs_runtime.png")
