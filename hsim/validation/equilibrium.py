"""Equilibrium elastic hard spheres in a periodic box (docs/theory.md §4).

3D at η = 0.1…0.45 and 2D at φ = 0.1…0.6. The gas is generated on a lattice and melted in
stages of ``eq_melt`` collisions per particle, at least ``eq_min`` and until the largest Bragg
peak ``S(k)/N`` over the box's reciprocal lattice (5 ≤ kσ ≤ 9) is below 0.1 (an fcc crystal
at η = 0.55 has 0.8, a fluid of N = 1000 about 0.03), which is a check of its own. The
production run is sampled every ``eq_sample`` collisions per particle, and each standard error
is that of the correlated series of samples by Flyvbjerg–Petersen blocking
(:func:`hsim.validation.stats.blocked_standard_error`). The checks:

- the collision rate ``ω = 2C/(N t)`` against Enskog's (:func:`hsim.theory.enskog_rate`, with
  the Carnahan–Starling contact value in 3D and Henderson's in 2D);
- ``Z = 1 + Σ σ|Δp|/(d t N T)`` (the collision virial) against Carnahan–Starling or Henderson
  (:func:`hsim.theory.compressibility`);
- the identity ``(Z − 1)/[(ωσ/2d)√(πm/T)]``, the mean ``|Δp|`` per collision over
  ``σ√(πmT)``, which holds whatever the equation of state: against its value at fixed energy
  and momentum, ``1 + (1/2 − 1/(4d))/N`` (:func:`hsim.theory.microcanonical_identity`), within
  3 standard errors and nothing else;
- the Maxwell distribution: the Kolmogorov–Smirnov distance of all velocity components at
  ``eq_snapshots`` instants from the normal law ``N(0, T/m)``, within the 0.1 % critical value.

The theory tolerances are the accuracy of the equations of state plus 3 standard errors:
Carnahan–Starling is within 0.2 % of the best simulation data (Kolafa et al. 2004) for
η ≤ 0.45 and the finite-size effects at N = 1000 are a few 0.1 %, so 1 %; Henderson is within
about 0.5 % for φ ≤ 0.5, so 1 %, but overestimates Z by 1–2 % at φ = 0.6 (Liu 2020 and the
Santos–López de Haro–Yuste equation give 6.42–6.45 against Henderson's 6.53), so 2.5 % there.
"""
from __future__ import annotations

import math
import time

import numpy as np

import hsim
from .. import theory
from .scenes import SIGMA, gas_scene
from .stats import bragg_peak, ks_critical, ks_normal, ratio_standard_error

TITLE = "Equilibrium: elastic hard spheres (Enskog, CS/Henderson, identity, Maxwell)"


def theory_tolerance(phi, dim) -> float:
    """Relative accuracy of the equation of state at ``phi`` (module docstring)."""
    if dim == 2 and phi > 0.55:
        return 0.025
    return 0.01


def run(rec, cfg) -> dict:
    """Every point of ``cfg["eq_points"]`` (``{dim: packing fractions}``); the figure."""
    rec.start(TITLE)
    rows = [point(rec, cfg, dim, phi) for dim, phis in cfg["eq_points"].items() for phi in phis]
    return {"figure": plot(rows, cfg), "notes": []}


def melt(sim, cfg) -> tuple[float, int]:
    """Run ``sim`` in stages until it has no Bragg peak left (and at least ``eq_min`` collisions
    per particle); returns the last peak and the collisions per particle run."""
    n = sim.summary()["n_particles"]
    box = np.asarray(sim.scene.box.size)
    stages = 0
    while stages * cfg["eq_melt"] < cfg["eq_min"]:
        sim.run(events=cfg["eq_melt"] * n // 2)
        stages += 1
    peak = bragg_peak(sim.state["position"], box)  # the costly part: only once it may pass
    while peak >= 0.1 and stages < cfg["eq_melt_max_stages"]:
        sim.run(events=cfg["eq_melt"] * n // 2)
        stages += 1
        peak = bragg_peak(sim.state["position"], box)
    return peak, stages * cfg["eq_melt"]


def produce(sim, cfg) -> dict:
    """The production run: per sample the collisions, time and virial, and velocity snapshots."""
    n = sim.summary()["n_particles"]
    per_sample = max(1, int(cfg["eq_sample"] * n / 2))
    every = max(1, cfg["eq_samples"] // cfg["eq_snapshots"])
    prev = sim.diagnostics()
    temperature = prev["temperature"]
    dc, dt, dv, snapshots = [], [], [], []
    for i in range(cfg["eq_samples"]):
        sim.run(events=per_sample)
        d = sim.diagnostics()
        dc.append(d["collisions"] - prev["collisions"])
        dt.append(d["time"] - prev["time"])
        dv.append(d["virial"] - prev["virial"])
        if (i + 1) % every == 0:
            snapshots.append(np.asarray(sim.state["velocity"]) / math.sqrt(temperature))
        prev = d
    return {"dc": np.array(dc, float), "dt": np.array(dt), "dv": np.array(dv),
            "T": temperature, "n": n, "velocities": np.concatenate([s.ravel() for s in snapshots])}


def point(rec, cfg, dim, phi) -> dict:
    """The checks at one packing fraction; returns the measured values for the figure."""
    n = cfg["eq_n"]
    label = f"{dim}D {'η' if dim == 3 else 'φ'}={phi:g}"
    t_start = time.perf_counter()
    sim = hsim.Simulation(gas_scene(n, phi, dim, seed=100 + int(1000 * phi) + dim))
    peak, melted = melt(sim, cfg)
    rec.add(f"{label} melted: Bragg S(k)/N", peak, "< 0.1", 0.1, peak < 0.1,
            time.perf_counter() - t_start, collisions_per_particle=melted + 5)
    t_prod = time.perf_counter()
    p = produce(sim, cfg)
    wall_each = (time.perf_counter() - t_prod) / 4
    T = p["T"]
    # ω = 2C/(N t); Z − 1 = Σσ|Δp|/(d t N T); identity = Σσ|Δp|/(C σ√(πT)): ratios of sums
    rate = ratio_standard_error(2 * p["dc"] / n, p["dt"])
    virial = ratio_standard_error(p["dv"] / (dim * n * T), p["dt"])
    ident = ratio_standard_error(p["dv"] / (SIGMA * math.sqrt(math.pi * T)), p["dc"])
    omega, z, ratio = rate["value"], 1 + virial["value"], ident["value"]
    w, zt = theory.enskog_rate(phi, dim, T), theory.compressibility(phi, dim)
    expected = theory.microcanonical_identity(n, dim)
    tol = theory_tolerance(phi, dim)
    eos = "CS" if dim == 3 else "Henderson"
    collisions = int(p["dc"].sum())
    rec.within(f"{label} rate/Enskog-{eos}", omega / w, 1.0, tol + 3 * rate["se"] / w,
               wall_each, omega=omega, enskog=w, collisions=collisions, **_errors(rate))
    rec.within(f"{label} Z vs {eos}", z, zt, tol * zt + 3 * virial["se"], wall_each,
               theory_tolerance=tol, **_errors(virial))
    rec.within(f"{label} identity (Z-1)/[(ωσ/2d)√(πm/T)]", ratio, expected, 3 * ident["se"],
               wall_each, infinite_n=1.0, samples=len(p["dc"]), **_errors(ident))
    v = p["velocities"]
    dks, pval = ks_normal(v)
    kurt = float(np.mean(v ** 4) / np.mean(v ** 2) ** 2 - 3)
    rec.below(f"{label} Maxwell KS distance", dks, ks_critical(len(v)), wall_each,
              p_value=pval, excess_kurtosis=kurt, kurtosis_se=math.sqrt(24 / len(v)),
              samples=len(v))
    return {"dim": dim, "phi": phi, "omega": omega, "omega_se": rate["se"], "enskog": w,
            "z": z, "z_se": virial["se"], "z_theory": zt, "ratio": ratio,
            "ratio_se": ident["se"], "ratio_expected": expected,
            "velocities": v if phi == 0.3 else None}


def _errors(est) -> dict:
    """The standard errors of a :func:`ratio_standard_error` for a check's detail."""
    return {"se": est["se"], "naive_se": est["naive_se"], "block_samples": est["block"],
            "blocks": est["blocks"], "se_converged": est["converged"]}


def plot(rows, cfg):
    """Z, ω/ω_E and the identity against the packing fraction; velocity histograms."""
    from .report import pyplot, save
    plt = pyplot(cfg)
    if plt is None or not rows:
        return None
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for dim, marker in ((3, "o"), (2, "s")):
        r = [x for x in rows if x["dim"] == dim]
        if not r:
            continue
        phi = np.array([x["phi"] for x in r])
        fine = np.linspace(0.02, max(phi) + 0.02, 100)
        axes[0].errorbar(phi, [x["z"] for x in r], yerr=[3 * x["z_se"] for x in r],
                         fmt=marker, label=f"{dim}D measured")
        axes[0].plot(fine, [theory.compressibility(f, dim) for f in fine], "-",
                     label="Carnahan–Starling" if dim == 3 else "Henderson")
        axes[1].errorbar(phi, [x["omega"] / x["enskog"] for x in r],
                         yerr=[3 * x["omega_se"] / x["enskog"] for x in r], fmt=marker,
                         label=f"{dim}D")
        axes[1].errorbar(phi, [x["ratio"] for x in r], yerr=[3 * x["ratio_se"] for x in r],
                         fmt=marker, mfc="none", label=f"{dim}D identity")
    axes[0].set(xlabel="packing fraction", ylabel="Z = PV/NT", yscale="log")
    axes[0].legend(fontsize=7)
    axes[1].axhline(1, color="k", lw=0.8)
    axes[1].set(xlabel="packing fraction", ylabel="ω/ω_Enskog (filled), identity (open)")
    axes[1].legend(fontsize=7)
    for x in rows:
        if x["velocities"] is not None:
            v = x["velocities"]
            axes[2].hist(v, bins=120, density=True, histtype="step",
                         label=f"{x['dim']}D φ={x['phi']:g}, {len(v)} components")
    grid = np.linspace(-4.5, 4.5, 200)
    axes[2].plot(grid, np.exp(-grid ** 2 / 2) / math.sqrt(2 * math.pi), "k--", lw=0.8,
                 label="Maxwell")
    axes[2].set(xlabel="v/√(T/m)", ylabel="density", yscale="log", ylim=(1e-5, 1))
    axes[2].legend(fontsize=7)
    fig.tight_layout()
    return save(fig, cfg, "equilibrium.png")
