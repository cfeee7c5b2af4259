"""The shear's work in an elastic, non-gravitating shearing sheet (Wisdom & Tremaine 1988):
the Jacobi energy changes only through the shear, at the viscous heating rate
``(3/2) Ω P_xy Lx Ly`` (``P_xy`` translational plus collisional), and the y momentum only by
the flux of the radial crossings."""
import numpy as np
import pytest

import hsim
from hsim.rings import diagnostics as rd

OMEGA, N = 1.0, 100


def elastic_sheet(seed, n=N, until=6.0):
    """Unit spheres at a filling factor 0.3 in a monolayer, starting at c = R Ω: elastic
    collisions heat them (c grows to ~15 R Ω within an orbit), so the shear's work dominates."""
    return {"name": "elastic_sheet", "dimension": 2,
            "box": {"kind": "shearing_sheet", "omega": OMEGA, "steps_per_orbit": 200,
                    "units": "r_omega"},
            "particles": {"radius": 1.0, "mass": 1.0,
                          "generate": {"n": n, "packing_fraction": 0.3, "temperature": 1.0,
                                       "seed": seed}},
            "collisions": {"model": "elastic"}, "run": {"until": until}}


def canonical_y_momentum(sim):
    """``Σ m (v_y + 2 Ω x)``, conserved by Hill's equations between radial crossings."""
    p, v = sim.synchronised(sim.time)
    return float(np.sum(sim.system.mass * (v[:, 1] + 2.0 * OMEGA * p[:, 0])))


def shear_moment(sim):
    """``G = Σ m (x u_y + Ω x²/4)`` and its scatter ``Σ (g_i − ḡ)²`` (``u_y = v_y + (3/2) Ω x``,
    the velocity with the shear flow removed): between crossings and collisions
    ``dG/dt = Σ m u_x u_y`` (Hill's equations give ``du_y/dt = −Ω u_x / 2``), so the stress
    integral and the Jacobi energy gained differ by ``(3/2) Ω ΔG``, a boundary term."""
    p, v = sim.synchronised(sim.time)
    x, m = p[:, 0], sim.system.mass
    g = m * (x * (v[:, 1] + 1.5 * OMEGA * x) + 0.25 * OMEGA * x * x)
    return float(np.sum(g)), float(np.sum((g - g.mean()) ** 2))


_RUNS = {}


def heated_run(seed):
    """A sheet run for about an orbit (``T = 6 / Ω``), its translational stress sampled every
    0.05 / Ω from ``t = 0`` (cached: the tests only read it)."""
    if seed in _RUNS:
        return _RUNS[seed]
    sim = hsim.Simulation(elastic_sheet(seed))
    Lx, Ly = sim.system.L[0], sim.system.L[1]
    e0, q0 = sim.diagnostics()["total_energy"], canonical_y_momentum(sim)
    g0 = shear_moment(sim)
    times, stress = [], []
    for k in range(0, 121):
        sim.run(until=0.05 * k)
        p, v = sim.synchronised(sim.time)
        times.append(sim.time)
        stress.append(rd.translational_stress(p, v, sim.system.mass, OMEGA, Lx, Ly))
    d = sim.diagnostics()
    _RUNS[seed] = dict(sim=sim, Lx=Lx, Ly=Ly, e0=e0, q0=q0, d=d, g0=g0, g1=shear_moment(sim),
                       trans=float(np.trapezoid(stress, times)), stress=stress)
    return _RUNS[seed]


@pytest.fixture(scope="module", params=[2, 3])
def heated(request):
    return heated_run(request.param)


def heating_budget(run, q=1.5, collisional=True):
    """``(ΔE_J, (q) Ω Lx Ly ∫P_xy dt, σ²)`` of one run: the energy gained, the heating law's
    prediction (``∫P^trans dt`` by the trapezoid rule over the samples, ``∫P^coll dt`` the
    engine's collisional flux over ``Lx Ly``), and the variance of the boundary term
    ``(3/2) Ω ΔG`` (:func:`shear_moment`) with the particles' ``g_i`` independent at both ends,
    ``σ² = (9/4) Ω² [Σ (g_i − ḡ)²|_0 + Σ (g_i − ḡ)²|_T]``."""
    d, A = run["d"], run["Lx"] * run["Ly"]
    gained = d["total_energy"] - run["e0"]
    p_coll = rd.collisional_stress(np.ones(1), [d["collisional_flux"]], 1.0, run["Lx"],
                                   run["Ly"]) if collisional else 0.0
    predicted = q * OMEGA * (run["trans"] + p_coll) * A
    return gained, predicted, 2.25 * OMEGA ** 2 * (run["g0"][1] + run["g1"][1])


ENSEMBLE = range(1, 9)


def ensemble_z(**law):
    """``Σ (ΔE_J − predicted) / √Σσ²`` over the runs of :data:`ENSEMBLE`, and ``√Σσ² / ΣΔE_J``."""
    budgets = [heating_budget(heated_run(s), **law) for s in ENSEMBLE]
    gained = sum(b[0] for b in budgets)
    se = np.sqrt(sum(b[2] for b in budgets))
    return sum(b[0] - b[1] for b in budgets) / se, se / gained


def test_the_jacobi_energy_grows_at_the_viscous_heating_rate():
    """``ΔE_J = (3/2) Ω Lx Ly ∫(P_xy^trans + P_xy^coll) dt − (3/2) Ω ΔG`` exactly (between
    the samples, to the Hill splitting's error), ``G = Σ m (x u_y + Ω x²/4)``: the law's error
    is the boundary term, whose standard error ``σ`` (:func:`heating_budget`) comes from the
    runs' own particles (per run ~9 % of the energy gained; over 16 seeds the misfit's scatter
    was 0.76 σ). Over the eight runs of :data:`ENSEMBLE` (``σ`` ≈ 3.5 %) the law agrees within
    3 σ, and the test has power: ``q = 1`` instead of 3/2 misses by ~9 σ, and the law without
    the collisional stress by ~14 σ; both must miss by more than 5 σ."""
    runs = [heated_run(s) for s in ENSEMBLE]
    for run in runs:
        assert run["d"]["energy_dissipated"] == 0.0
        assert run["d"]["collisional_flux"] > 0 and run["trans"] > 0  # both carry y momentum out
    gained = sum(run["d"]["total_energy"] - run["e0"] for run in runs)
    assert gained > 5 * sum(abs(run["e0"]) for run in runs)  # the shear's work dominates
    z, se = ensemble_z()
    assert abs(z) < 3.0
    assert se < 0.05
    assert ensemble_z(q=1.0)[0] > 5.0
    assert ensemble_z(collisional=False)[0] > 5.0


def test_the_shear_work_accounts_for_the_energy_gained(heated):
    """The engine's ``shear_work`` (crossings ``m w u_y`` and collisions across the radial
    edge) is the Jacobi energy gained, to the Hill splitting's error (0.5 % and 1.0 % here,
    200 kicks per orbit), and the summary's ``energy_error`` discounts it."""
    sim, d = heated["sim"], heated["d"]
    gained = d["total_energy"] - heated["e0"]
    assert d["shear_work"] == pytest.approx(gained, rel=0.02)
    s = sim.summary()
    assert s["shear_work"] == d["shear_work"]
    assert abs(s["energy_error"]) < 0.02 * gained / abs(heated["e0"])


def test_y_momentum_changes_only_by_the_shear_flux(heated):
    """``Σ m (v_y + 2Ω x)`` changes only at radial crossings, each by ``∓ m Ω Lx / 2`` (``v_y``
    by ``± (3/2) Ω Lx``, ``x`` by ``∓ Lx``): its change is a whole number of those."""
    q = canonical_y_momentum(heated["sim"]) - heated["q0"]
    k = q / (0.5 * OMEGA * heated["Lx"])
    assert abs(k - round(k)) < 1e-9


def test_both_engines_account_the_shear_work_alike():
    a = hsim.Simulation(elastic_sheet(4, n=50, until=2.0), engine="fast")
    b = hsim.Simulation(elastic_sheet(4, n=50, until=2.0), engine="reference")
    a.run(until=2.0)
    b.run(until=2.0)
    da, db = a.diagnostics(), b.diagnostics()
    assert da["collisions"] == db["collisions"] > 0
    assert da["shear_work"] == db["shear_work"] != 0.0
    assert da["collisional_flux"] == db["collisional_flux"]


def test_a_checkpoint_carries_the_shear_accumulators(tmp_path):
    scene = elastic_sheet(5, n=50, until=2.0)
    whole = hsim.Simulation(scene)
    whole.run(until=2.0)
    cut = hsim.Simulation(scene)
    cut.run(until=1.0)
    cut.save_checkpoint(tmp_path / "c.h5")
    resumed = hsim.Simulation.from_checkpoint(tmp_path / "c.h5")
    assert resumed.diagnostics()["shear_work"] == cut.diagnostics()["shear_work"] != 0.0
    resumed.run(until=2.0)
    assert resumed.diagnostics()["collisional_flux"] > 0
