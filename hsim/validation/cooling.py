"""Homogeneous cooling of smooth inelastic spheres: Haff's law (docs/theory.md §5).

3D and 2D at the restitutions ``cfg["cool_e"]``, in boxes of a third of the clustering length
(:func:`hsim.theory.clustering_length`), the packing fraction following from N. T is sampled
every half collision per particle, over ``cool_replicas`` replicas (seeds), until it has fallen
to ``e⁻³`` of T0. The checks:

- the slope of ``ln T`` against τ (collisions per particle) for τ ≥ 5, against the Sonine
  corrected :func:`hsim.theory.cooling_slope` (van Noije & Ernst 1998);
- Haff's ``T(t) = T0/(1 + t/t0)²``: ``T^(−1/2)`` is linear in t with slope ``1/(t0 √T0)``;
  the fitted t0 against :func:`hsim.theory.haff_t0` with Enskog's rate at T0.

Tolerance: 1 % (the Sonine theory and Enskog at these low densities) plus 3 standard errors
of the replica mean (the replicas are independent).
"""
from __future__ import annotations

import math
import time

import numpy as np

import hsim
from .. import theory
from .scenes import box_side, gas_scene, phi_for_box

TITLE = "Homogeneous cooling: Haff's law (smooth spheres, L = L_c/3)"


def run(rec, cfg) -> dict:
    """Every (dimension, restitution) of the settings; the figure and the packing fractions."""
    rec.start(TITLE)
    curves = [case(rec, cfg, dim, e) for dim in cfg["cool_dims"] for e in cfg["cool_e"]]
    notes = ["Packing fractions (L = L_c/3): " + ", ".join(
        f"{c['dim']}D e={c['e']:g}: φ={c['phi']:.3g}" for c in curves), ""]
    return {"figure": plot(curves, cfg), "notes": notes}


def replica(n, phi, dim, e, seed, tau_end):
    """One cooling run sampled every half collision per particle: ``(t, τ, T/T0, status)``."""
    sim = hsim.Simulation(gas_scene(n, phi, dim, seed=seed,
                                    collisions={"model": "restitution", "e": e}))
    T0 = sim.diagnostics()["temperature"]
    ts, taus, temps = [0.0], [0.0], [T0]
    status = "max_events"
    while taus[-1] < tau_end and status == "max_events":
        status = sim.run(events=n // 4)
        d = sim.diagnostics()
        ts.append(d["time"])
        taus.append(2 * d["collisions"] / n)
        temps.append(d["temperature"])
    return np.array(ts), np.array(taus), np.array(temps) / T0, status


def case(rec, cfg, dim, e) -> dict:
    """The two checks at one restitution; returns the first replica's curve for the figure."""
    n = cfg["cool_n"]
    phi = phi_for_box(n, dim, e, 1 / 3)
    t_start = time.perf_counter()
    tau_end = 3 * dim / (1 - e ** 2)  # T falls to e^-3 of T0
    slopes, t0s, runs = [], [], []
    for rep in range(cfg["cool_replicas"]):
        ts, taus, temps, status = replica(n, phi, dim, e, 500 + rep, tau_end)
        use = taus >= 5.0
        slopes.append(np.polyfit(taus[use], np.log(temps[use]), 1)[0])
        t0s.append(1.0 / np.polyfit(ts[use], temps[use] ** -0.5, 1)[0])  # T0 = 1
        runs.append((ts, taus, temps, status))
    wall = time.perf_counter() - t_start
    label = f"{dim}D e={e:g}"
    expected = theory.cooling_slope(e, dim)
    se = float(np.std(slopes, ddof=1) / math.sqrt(len(slopes)))
    extra = {"phi": phi,
             "L_over_Lc": box_side(n, phi, dim) / theory.clustering_length(phi, dim, e),
             "replicas": len(slopes), "a2": theory.sonine_a2(e, dim),
             "statuses": sorted({r[3] for r in runs})}
    rec.within(f"{label} d lnT/dτ", float(np.mean(slopes)), expected,
               0.01 * abs(expected) + 3 * se, wall / 2, se=se,
               plain_theory=-(1 - e ** 2) / dim, **extra)
    t0_exp = theory.haff_t0(e, dim, phi)
    se0 = float(np.std(t0s, ddof=1) / math.sqrt(len(t0s)))
    rec.within(f"{label} Haff t0 (fit of T^-1/2 vs t)", float(np.mean(t0s)), t0_exp,
               0.01 * t0_exp + 3 * se0, wall / 2, se=se0)
    return {"dim": dim, "e": e, "phi": phi, "run": runs[0], "t0": t0_exp, "slope": expected}


def plot(curves, cfg):
    """ln T against τ with the Sonine slope, and T/T0 against t/t0 with Haff's law."""
    from .report import pyplot, save
    plt = pyplot(cfg)
    if plt is None or not curves:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for c in curves:
        ts, taus, temps, _ = c["run"]
        style = "-" if c["dim"] == 3 else "--"
        line, = axes[0].plot(taus, np.log(temps), style, lw=1,
                             label=f"{c['dim']}D e={c['e']:g}")
        axes[0].plot(taus, c["slope"] * taus, ":", color=line.get_color(), lw=1)
        axes[1].plot(ts / c["t0"], temps, style, color=line.get_color(), lw=1)
    x = np.linspace(0, max(float(c["run"][0][-1] / c["t0"]) for c in curves), 200)
    axes[1].plot(x, 1 / (1 + x) ** 2, "k:", lw=1.5, label="Haff 1/(1+t/t0)²")
    axes[0].set(xlabel="τ (collisions per particle)", ylabel="ln T/T0")
    axes[0].legend(fontsize=7, title="dotted: Sonine-corrected slope", title_fontsize=7)
    axes[1].set(xlabel="t/t0 (Enskog t0)", ylabel="T/T0", yscale="log")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    return save(fig, cfg, "cooling.png")
