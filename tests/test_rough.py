"""Rough spinning spheres and velocity-dependent restitution through the scene, both engines,
the diagnostics and a homogeneous cooling gas (docs/theory.md §2 and §5).

The kernels' single-contact physics is in ``test_resolvers.py``. Here: the ``collisions``
section (conventions, defaults, errors naming the key), spin arrays only for rough models,
fast and reference engines identical bit for bit, momentum and orbital + spin angular momentum
conserved by a whole run, energy bookkeeping with the rotational energy, checkpoints carrying
spins, and the cooling gas reaching the Huthmann–Zippelius ratio ``T_rot/T_tr``.

Every fast-engine run here uses one compiled loop (3D, periodic, rough, no collapse
detection); 2D fast runs are marked slow.
"""
import numpy as np
import pytest

import hsim
from hsim import theory
from hsim.diagnostics import (angular_momentum, moments_of_inertia, rotational_energy, snapshot,
                              spin_angular_momentum, total_energy)
from hsim.engine.events import COLLISIONS
from hsim.engine.system import System
from hsim.errors import SceneError
from hsim.resolvers import Rough, VelocityRestitution
from hsim.scene import active_components, load_scene

NO_DETECT = {"detect": False}  # one fast loop variant for every 3D run of this file


def rough_scene(dim, collisions, n=60, phi=0.3, seed=1, engine="fast", box="periodic"):
    """A generated gas (lattice start, no melt run) with the given ``collisions`` section."""
    return {"dimension": dim, "engine": engine, "box": {"kind": box},
            "particles": {"generate": {"n": n, "packing_fraction": phi, "temperature": 1.0,
                                       "seed": seed, "melt": 0}},
            "collisions": collisions, "run": {"until": 1e9}, "collapse": NO_DETECT}


def base_scene(dim=3, **sections):
    scene = {"dimension": dim, "particles": {"position": [[0.0] * dim, [2.0] + [0.0] * (dim - 1)],
                                             "velocity": [[1.0] + [0.0] * (dim - 1),
                                                          [0.0] * dim]},
             "run": {"until": 1.0}}
    scene.update(sections)
    return scene


# --- the collisions section ------------------------------------------------------------------

@pytest.mark.parametrize("collisions, beta, mu", [
    ({"model": "rough", "e": 0.9, "e_t": -0.5}, 0.5, np.inf),           # pkdgrav
    ({"model": "rough", "e": 0.9, "beta": 0.5}, 0.5, np.inf),           # Walton
    ({"model": "rough", "e": 0.9, "mu": 0.25, "beta0": 0.4}, 0.4, 0.25),  # Coulomb-limited
])
def test_rough_conventions_load_into_one_walton_resolver(collisions, beta, mu):
    sim = hsim.Simulation(base_scene(collisions=collisions), engine="reference")
    r = sim.resolver
    assert isinstance(r, Rough) and r.beta == beta and r.friction == mu
    assert r.params[1] == 0.9 and r.inertia_factor == 0.4
    assert sim.system.spin.shape == (2, 3) and not sim.system.spin.any()


def test_inertia_factor_defaults_to_solid_spheres_in_3d_and_disks_in_2d():
    for dim, q in ((3, 0.4), (2, 0.5)):
        scene = load_scene(base_scene(dim, collisions={"model": "rough", "e": 1.0, "beta": 1.0}))
        assert scene.collisions.inertia_factor == q
        assert scene.to_dict()["collisions"]["inertia_factor"] == q
        assert load_scene(scene.to_dict()) == scene
    scene = load_scene(base_scene(2, collisions={"model": "rough", "e": 1.0, "beta": 1.0,
                                                 "inertia_factor": 0.25}))
    assert scene.collisions.inertia_factor == 0.25
    assert "I = 0.25 m R²" in active_components(scene)["spin"]


def test_smooth_models_have_no_spin_arrays():
    for collisions in ({"model": "elastic"}, {"model": "restitution", "e": 0.5},
                       {"model": "restitution", "e": {"law": "power", "v_c": 0.1}}):
        sim = hsim.Simulation(base_scene(collisions=collisions), engine="reference")
        assert sim.system.spin.shape == (0, 3)
        assert active_components(sim.scene)["spin"].startswith("off")
        d = sim.diagnostics()
        assert d["rotational_energy"] == 0.0 and d["total_energy"] == d["kinetic_energy"]


def test_restitution_laws_load_for_every_model():
    power = {"law": "power", "v_c": 0.0077, "exponent": -0.234}
    scene = load_scene(base_scene(collisions={"model": "restitution", "e": power}))
    assert scene.collisions.e.v_c == 0.0077
    sim = hsim.Simulation(scene, engine="reference")
    assert isinstance(sim.resolver, VelocityRestitution)
    assert sim.resolver.params.tolist() == [1.0, 0.0077, -0.234]
    visco = load_scene(base_scene(collisions={"model": "rough", "e": {"law": "viscoelastic",
                                                                      "v_star": 2.0},
                                              "beta": 0.3}))
    assert hsim.Simulation(visco, engine="reference").resolver.params.tolist()[:3] == [2.0, 2.0,
                                                                                      0.0]
    default_exponent = load_scene(base_scene(collisions={"model": "rough", "beta": 0.3,
                                                         "e": {"law": "power", "v_c": 1.0}}))
    assert default_exponent.collisions.e.exponent == -0.234
    assert "power(v_c=1" in active_components(default_exponent)["collisions"]
    from hsim.scene import PowerLaw  # a scene section works as the resolver's law, too
    assert Rough(PowerLaw(v_c=0.3), beta=0.5).params[:3].tolist() == [1.0, 0.3, -0.234]
    over = load_scene(base_scene(), ["collisions={model: rough, e: 0.8, e_t: 0.1}",
                                     "collisions.e_t=-0.2"])
    assert over.collisions.e_t == -0.2


@pytest.mark.parametrize("collisions, path, words", [
    ({"model": "rough", "e": 0.9}, "collisions.beta", "exactly one of beta"),
    ({"model": "rough", "e": 0.9, "beta": 0.5, "e_t": -0.5}, "collisions.e_t", "no e_t beside"),
    ({"model": "rough", "e": 0.9, "mu": 0.25}, "collisions.beta0", "beside mu"),
    ({"model": "rough", "e": 0.9, "beta0": 0.4}, "collisions.mu", "beside beta0"),
    ({"model": "rough", "e": 0.9, "beta": 0.4, "mu": 0.1, "beta0": 0.4}, "collisions.beta",
     "no beta beside mu"),
    ({"model": "rough", "beta": 0.5}, "collisions.e", "a number in [0, 1], or a law"),
    ({"model": "rough", "e": 1.5, "beta": 0.5}, "collisions.e", "a number in [0, 1]"),
    ({"model": "rough", "e": 0.9, "beta": -1.5}, "collisions.beta", "[-1, 1]"),
    ({"model": "rough", "e": 0.9, "e_t": "rough"}, "collisions.e_t", "[-1, 1]"),
    ({"model": "rough", "e": 0.9, "mu": -1, "beta0": 0.4}, "collisions.mu", ">= 0"),
    ({"model": "rough", "e": 0.9, "beta": 0.5, "inertia_factor": 1.5},
     "collisions.inertia_factor", "(0, 1]"),
    ({"model": "rough", "e": 0.9, "beta": 0.5, "friction": 1}, "collisions.friction",
     "no such key"),
    ({"model": "restitution", "e": {"law": "power"}}, "collisions.e.v_c", "positive speed"),
    ({"model": "restitution", "e": {"law": "power", "v_c": 0}}, "collisions.e.v_c", "positive"),
    ({"model": "restitution", "e": {"law": "power", "v_c": 1, "exponent": 0.2}},
     "collisions.e.exponent", "negative"),
    ({"model": "restitution", "e": {"law": "cubic"}}, "collisions.e.law",
     "power, viscoelastic"),
    ({"model": "restitution", "e": {"v_c": 1.0}}, "collisions.e.law", "power, viscoelastic"),
    ({"model": "restitution", "e": {"law": "viscoelastic"}}, "collisions.e.v_star", "speed"),
    ({"model": "restitution", "e": {"law": "viscoelastic", "v_star": 1, "v_c": 1}},
     "collisions.e.v_c", "no such key"),
    ({"model": "restitution", "e": "0.5"}, "collisions.e", "a number in [0, 1], or a law"),
    ({"model": "bouncy"}, "collisions.model", "rough"),
])
def test_bad_collisions_sections_name_the_key(collisions, path, words):
    with pytest.raises(SceneError) as err:
        load_scene(base_scene(collisions=collisions))
    assert err.value.path == path
    assert words in err.value.expected


def test_no_rough_model_in_1d():
    with pytest.raises(SceneError) as err:
        load_scene(base_scene(1, collisions={"model": "rough", "e": 0.9, "beta": 0.5}))
    assert err.value.path == "collisions.model" and err.value.value == "rough"
    assert "dimension 2 or 3" in err.value.expected


def test_walls_stay_smooth_and_a_restitution_law_needs_box_e():
    walls = {"kind": "walls", "size": [6.0, 6.0, 6.0]}
    scene = load_scene(base_scene(box=walls, particles={"position": [[1, 1, 1]],
                                                        "velocity": [[1, 0, 0]]},
                                  collisions={"model": "rough", "e": 0.7, "beta": 0.5}))
    assert scene.box.e == 0.7  # the collisions' constant e, applied as smooth restitution
    law = {"model": "rough", "e": {"law": "power", "v_c": 0.1}, "beta": 0.5}
    with pytest.raises(SceneError) as err:
        load_scene(base_scene(box=walls, particles={"position": [[1, 1, 1]],
                                                    "velocity": [[1, 0, 0]]}, collisions=law))
    assert err.value.path == "box.e" and "velocity-dependent" in err.value.expected
    scene = load_scene(base_scene(box=dict(walls, e=0.9), collisions=law,
                                  particles={"position": [[1, 1, 1]], "velocity": [[1, 0, 0]]}))
    sim = hsim.Simulation(scene, engine="reference")
    sim.system.spin[0] = [0.0, 3.0, -2.0]
    sim.run(until=5.0)  # bounces off walls at e = 0.9; the spin is left alone
    assert sim.diagnostics()["wall_events"] > 0
    np.testing.assert_array_equal(sim.system.spin[0], [0.0, 3.0, -2.0])


# --- both engines, conservation --------------------------------------------------------------

def run_engines(scene, events):
    out = {}
    for engine in ("fast", "reference"):
        sim = hsim.Simulation(scene, engine=engine, log_capacity=events)
        assert sim.run(events=events) == "max_events"
        out[engine] = sim
    return out["fast"], out["reference"]


def assert_identical(fast, ref):
    assert fast.collision_log == ref.collision_log
    for key in ("position", "velocity"):
        np.testing.assert_array_equal(fast.state[key], ref.state[key])
    np.testing.assert_array_equal(fast.system.spin, ref.system.spin)
    df, dr = fast.diagnostics(), ref.diagnostics()
    for key in ("energy_dissipated", "rotational_energy", "kinetic_energy", "collisions"):
        assert df[key] == dr[key], key


@pytest.mark.parametrize("collisions", [
    {"model": "rough", "e": 0.8, "beta": 0.4},
    {"model": "rough", "e": {"law": "power", "v_c": 0.5, "exponent": -0.234}, "mu": 0.2,
     "beta0": 0.7, "inertia_factor": 0.3},
])
def test_fast_and_reference_engines_agree_bit_for_bit_3d(collisions):
    """3D periodic gas, 2000 collisions (about 67 per particle): same collisions, same bits,
    and energy closes: translational + rotational + dissipated = initial."""
    fast, ref = run_engines(rough_scene(3, collisions, n=60, seed=3), 2000)
    assert_identical(fast, ref)
    d = fast.diagnostics()
    assert d["rotational_energy"] > 0.05 * d["kinetic_energy"] > 0.0
    assert d["total_energy"] + d["energy_dissipated"] == pytest.approx(fast.energy_initial,
                                                                     rel=1e-12)
    s = fast.summary()
    assert s["energy_final"] == d["kinetic_energy"] + d["rotational_energy"]
    assert s["relative_energy_change"] == pytest.approx(
        -s["energy_dissipated"] / s["energy_initial"], rel=1e-10)


@pytest.mark.slow
def test_fast_and_reference_engines_agree_bit_for_bit_2d():
    for collisions in ({"model": "rough", "e": 0.8, "beta": 0.4},
                       {"model": "rough", "e": {"law": "viscoelastic", "v_star": 20.0},
                        "mu": 0.3, "beta0": 1.0},
                       {"model": "restitution", "e": {"law": "power", "v_c": 0.5}}):
        fast, ref = run_engines(rough_scene(2, collisions, n=50, seed=4), 2000)
        assert_identical(fast, ref)


def momentum_scale(sim):
    return float(np.sum(sim.system.mass * np.linalg.norm(sim.system.vel, axis=1)))


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("collisions", [
    {"model": "rough", "e": 0.6, "beta": 0.8},
    {"model": "rough", "e": {"law": "viscoelastic", "v_star": 5.0}, "mu": 0.3, "beta0": 1.0},
    {"model": "restitution", "e": {"law": "power", "v_c": 0.2}},
], ids=["walton", "coulomb-viscoelastic", "smooth-power"])
def test_open_cluster_conserves_momentum_and_orbital_plus_spin_angular_momentum(make_gas, dim,
                                                                                collisions):
    """A converging open cluster (reference engine, far from the origin of coordinates):
    Σ m v and Σ m x × v + Σ I ω are conserved to 1e-13 of their scales, while the orbital part
    alone changes by O(1) of the spin part."""
    scene = make_gas(dim, "open", n=50, seed=7)
    scene.update(engine="reference", collisions=collisions)
    sim = hsim.Simulation(scene)
    d0 = sim.diagnostics()
    p_scale = momentum_scale(sim)
    assert sim.run(until=15.0) == "completed"
    d = sim.diagnostics()
    assert d["collisions"] > 50
    assert np.max(np.abs(d["momentum"] - d0["momentum"])) / p_scale < 1e-13
    x = sim.state["position"]
    l_scale = max(np.abs(x).max(), 10.0) * p_scale
    dl = np.max(np.abs(np.asarray(d["angular_momentum"]) - np.asarray(d0["angular_momentum"])))
    assert dl / l_scale < 1e-13
    assert d["total_energy"] + d["energy_dissipated"] == pytest.approx(sim.energy_initial,
                                                                     rel=1e-12)
    if sim.system.spin.shape[0]:
        inertia = moments_of_inertia(sim.system, sim.resolver)
        l_spin = np.asarray(spin_angular_momentum(sim.system, inertia))
        orbital = np.asarray(angular_momentum(sim.system, x))
        d_orbital = np.max(np.abs(orbital - np.asarray(d0["angular_momentum"])))
        assert d_orbital > 0.5 * np.max(np.abs(l_spin)) > 0.0


def test_checkpoint_carries_spins_and_resumes_bit_for_bit(tmp_path):
    scene = rough_scene(2, {"model": "rough", "e": 0.85, "mu": 0.4, "beta0": 0.9}, n=40,
                        seed=5, engine="reference")
    whole = hsim.Simulation(scene)  # the same stops (each one syncs), never saved
    whole.run(events=300)
    whole.run(events=300)
    first = hsim.Simulation(scene)
    first.run(events=300)
    first.save_checkpoint(tmp_path / "rough.ckpt")
    first.run(events=300)
    resumed = hsim.Simulation.from_checkpoint(tmp_path / "rough.ckpt")
    assert resumed.system.spin.any()
    resumed.run(events=300)
    for sim in (first, resumed):
        np.testing.assert_array_equal(sim.system.spin, whole.system.spin)
        np.testing.assert_array_equal(sim.state["velocity"], whole.state["velocity"])
        np.testing.assert_array_equal(sim.state["position"], whole.state["position"])
        assert sim.summary()["energy_final"] == whole.summary()["energy_final"]
        assert sim.energy_initial == whole.energy_initial


# --- diagnostics -----------------------------------------------------------------------------

class _Engine:
    """The two things :func:`snapshot` asks of an engine."""

    def __init__(self, resolver):
        self.resolver = resolver

    @staticmethod
    def max_overlap(p):
        return 0.0


@pytest.mark.parametrize("dim", [2, 3])
def test_diagnostics_add_rotational_energy_and_spin_angular_momentum(dim):
    rng = np.random.default_rng(dim)
    n = 5
    x, v = rng.normal(size=(n, dim)) * 10, rng.normal(size=(n, dim))
    mass, rad = rng.uniform(0.5, 2, n), rng.uniform(0.2, 1, n)
    spin = rng.normal(size=(n, 3))
    if dim == 2:
        spin[:, :2] = 0.0
    s = System.from_particles(dim, "open", None, x, v, rad, mass, spin=spin)
    resolver = Rough(0.9, beta=0.5, inertia_factor=0.3)
    d = snapshot(s, _Engine(resolver), 0.0)
    inertia = 0.3 * mass * rad ** 2
    e_rot = 0.5 * np.sum(inertia * np.sum(spin ** 2, axis=1))
    e_tr = 0.5 * np.sum(mass * np.sum(v ** 2, axis=1))
    assert d["kinetic_energy"] == pytest.approx(e_tr, rel=1e-15)
    assert d["rotational_energy"] == pytest.approx(e_rot, rel=1e-15)
    assert d["total_energy"] == pytest.approx(e_tr + e_rot, rel=1e-15)
    assert total_energy(s, resolver) == pytest.approx(e_tr + e_rot, rel=1e-15)
    assert rotational_energy(s, None) == 0.0
    x3, v3 = np.pad(x, ((0, 0), (0, 3 - dim))), np.pad(v, ((0, 0), (0, 3 - dim)))
    expected = np.sum(mass[:, None] * np.cross(x3, v3), axis=0) + np.sum(inertia[:, None] * spin,
                                                                          axis=0)
    np.testing.assert_allclose(d["angular_momentum"], expected if dim == 3 else expected[2],
                               rtol=1e-13)
    smooth = System.from_particles(dim, "open", None, x, v, rad, mass)
    d_smooth = snapshot(smooth, _Engine(resolver), 0.0)  # no spin rows: nothing added
    assert d_smooth["rotational_energy"] == 0.0
    np.testing.assert_allclose(d_smooth["angular_momentum"],
                               expected - np.sum(inertia[:, None] * spin, axis=0)
                               if dim == 3 else expected[2] - np.sum(inertia * spin[:, 2]),
                               rtol=1e-12)


# --- perfectly rough elastic gas: energy conserved, equipartition ------------------------------

def temperatures(sim):
    """``(T_tr, T_rot)`` per degree of freedom: ``Σ m v²/(d N)`` and ``Σ I ω²/(d_rot N)``, with
    ``d_rot = 3`` in 3D and ``1`` (ω_z) in 2D."""
    s = sim.system
    inertia = moments_of_inertia(s, sim.resolver)
    d_rot = 3 if s.dim == 3 else 1
    t_tr = float(np.sum(s.mass[:, None] * s.vel ** 2)) / (s.dim * s.n)
    t_rot = float(np.sum(inertia[:, None] * s.spin ** 2)) / (d_rot * s.n)
    return t_tr, t_rot


def ratio_history(sim, tau_end):
    """``(τ, T_rot/T_tr)`` every quarter collision per particle up to ``τ = 2 C/N ≥ tau_end``."""
    n = sim.system.n
    taus, ratios = [], []
    while not taus or taus[-1] < tau_end:
        assert sim.run(events=max(1, n // 4)) == "max_events"
        t_tr, t_rot = temperatures(sim)
        taus.append(2.0 * sim.system.counters[COLLISIONS] / n)
        ratios.append(t_rot / t_tr)
    return np.array(taus), np.array(ratios)


def test_perfectly_rough_elastic_gas_conserves_energy_and_reaches_equipartition():
    """e = 1, β = 1 conserves energy (translational + rotational) to round-off over 30
    collisions per particle, and the spins, starting at rest, take up T_rot = T_tr."""
    sim = hsim.Simulation(rough_scene(3, {"model": "rough", "e": 1.0, "beta": 1.0}, n=2000,
                                      phi=0.02, seed=2))
    taus, ratios = ratio_history(sim, 40.0)
    s = sim.summary()
    assert s["energy_dissipated"] == 0.0
    assert abs(s["relative_energy_change"]) < 1e-12
    assert ratios[0] < 0.3  # it started far from equipartition ...
    ratio = ratios[taus >= 10.0].mean()
    assert ratio == pytest.approx(1.0, rel=0.03)  # ... and reached it


# --- homogeneous cooling of rough spheres (docs/theory.md §5) ----------------------------------

def test_huthmann_zippelius_ratio_limits():
    assert theory.rough_ratio(1.0, 1.0) == pytest.approx(1.0, rel=1e-14)  # equipartition
    assert theory.rough_ratio(1.0, 1.0, q=0.5, dim=2) == pytest.approx(1.0, rel=1e-14)
    assert theory.rough_ratio(0.9, 0.5) == pytest.approx(0.8671, abs=1e-4)
    # the 2D balance is the 3D one with (d − 1, d_rot) = (1, 1) instead of (2, 3): check it by
    # integrating the two rate equations numerically from T_rot = 0
    for e, beta in ((0.9, 0.5), (0.7, 0.9)):
        q, d = 0.5, 2
        eta = q * (1 + beta) / (2 * (1 + q))
        r = 0.0  # T_rot/T_tr, with T_tr renormalised to 1 after every step
        for _ in range(20_000):
            de_tr = -(1 - e * e) - 2 * (d - 1) * (eta * (1 - eta) - eta ** 2 / q * r)
            de_rot = 2 * (d - 1) * (eta ** 2 / q - eta / q * (1 - eta / q) * r)
            r = (r + 1e-2 * de_rot / 1) / (1.0 + 1e-2 * de_tr / d)
        assert r == pytest.approx(theory.rough_ratio(e, beta, q=0.5, dim=2), rel=1e-6)


def cooling_ratio(dim, e, beta, n, phi, seed, tau_skip=20.0, tau_end=45.0):
    """Mean ``T_rot/T_tr`` of a freely cooling rough gas over ``τ ∈ [tau_skip, tau_end]``
    collisions per particle, spins starting at rest (the ratio relaxes in ≈ 3 collisions per
    particle at β = 0.5, so 20 leave < 0.5 % of the start).

    The box is kept well below the clustering length ``L_c ≈ 10.8 ℓ/√(1 − e_eff²)``, with
    ``1 − e_eff² ≈ 0.46`` for e = 0.9, β = 0.5: in 3D ``n = 4000, φ = 0.02`` gives
    ``L/ℓ ≈ 8`` against ``L_c/ℓ ≈ 16``.
    """
    sim = hsim.Simulation(rough_scene(dim, {"model": "rough", "e": e, "beta": beta}, n=n,
                                      phi=phi, seed=seed))
    taus, ratios = ratio_history(sim, tau_end)
    assert ratios[0] < 0.3 * ratios[-1]  # it starts far from the ratio and has to get there
    return ratios[taus >= tau_skip].mean()


def mean_cooling_ratio(dim, e, beta, seeds):
    """:func:`cooling_ratio` averaged over independent gases (seeds ``1 … seeds``): 3D gases of
    N = 4000 at φ = 0.02, 2D ones of N = 1000 at φ = 0.01 (L/ℓ ≈ 10 against L_c/ℓ ≈ 15).

    One gas scatters about the theory by 0.7–0.95 % in 3D and 1.5–2 % in 2D (16 seeds each), and
    the theory runs high at β = 0.5 (16-seed means 0.983–0.990 of it in 3D, 0.978–0.982 in 2D),
    so each test averages enough gases to put its mean ≥ 4 standard errors inside its bound.
    """
    n, phi = (4000, 0.02) if dim == 3 else (1000, 0.01)
    return np.mean([cooling_ratio(dim, e, beta, n=n, phi=phi, seed=seed)
                    for seed in range(1, seeds + 1)])


def test_homogeneous_cooling_reaches_the_huthmann_zippelius_ratio_3d():
    """docs/theory.md §5: within 3 % for β ≥ 0.5 (16 seeds: 0.9833 of the theory, s.d. 0.95 %)."""
    ratio = mean_cooling_ratio(3, 0.9, 0.5, seeds=10)
    assert ratio == pytest.approx(theory.rough_ratio(0.9, 0.5), rel=0.03)


@pytest.mark.slow
@pytest.mark.parametrize("e, beta, seeds", [(0.9, 1.0, 2), (0.7, 0.8, 2), (1.0, 0.5, 4),
                                            (0.8, 0.6, 4)])
def test_homogeneous_cooling_ratio_3d_more_cases(e, beta, seeds):
    """16 seeds, measured/theory (s.d. of one gas): 1.0003 (0.74 %), 0.9949 (0.69 %),
    0.9896 (0.75 %), 0.9886 (0.90 %)."""
    ratio = mean_cooling_ratio(3, e, beta, seeds)
    assert ratio == pytest.approx(theory.rough_ratio(e, beta), rel=0.03)


@pytest.mark.slow
@pytest.mark.parametrize("e, beta, seeds, rel", [(0.9, 0.5, 12, 0.05), (0.9, 1.0, 16, 0.03),
                                                 (1.0, 0.5, 12, 0.05)])
def test_homogeneous_cooling_ratio_2d(e, beta, seeds, rel):
    """Disks (q = 1/2). 16 seeds, measured/theory (s.d. of one gas): 0.9782 (1.7 %),
    1.0078 (1.5 %), 0.9816 (2.0 %).

    At β = 0.5 the approximation itself is off by more than 3 % in 2D: 0.9720 of it with
    N = 4000 at φ = 0.0025 (the same L/ℓ; 12 seeds, s.e. 0.23 %), where 3D gases stay within
    1.7 %; that test failed one realisation in six. It is held to 5 %, a few per cent as
    docs/theory.md §5 says, which still fails for a moment of inertia q = 0.4 (−8 %) or
    e = 0.85 (+11 %); e = 1, β = 1 gives equipartition, 0.998 ± 0.007 over 8 gases.
    """
    ratio = mean_cooling_ratio(2, e, beta, seeds)
    assert ratio == pytest.approx(theory.rough_ratio(e, beta, q=0.5, dim=2), rel=rel)
