"""A heliocentric planetesimal swarm (generate kind planetesimal_disk about a central mass, direct
self-gravity, Leinhardt–Stewart outcomes): restarted from a checkpoint it ends in the bits of the
uninterrupted run, genealogy included, and its bodies keep the mass of the particles they were
made of while the whole keeps its angular momentum about the star."""
import math

import numpy as np
import pytest

import hsim
from hsim.genealogy import family, trace
from hsim.io import save_checkpoint
from written_runs import checkpoints, written

GM = 4 * math.pi ** 2  # AU³/yr²: one solar mass


def swarm(until, model="outcome"):
    """60 planetesimals of 1e-7 solar masses at 1 AU, radii enlarged 40 times: a few mergers in
    the first orbit."""
    sc = {"dimension": 3,
          "particles": {"generate": {"kind": "planetesimal_disk", "n": 60, "a_min": 0.99,
                                     "a_max": 1.01, "total_mass": 6e-6, "bulk_density": 3e6,
                                     "e_rms": 0.004, "radius_factor": 40, "seed": 2}},
          "fields": [{"kind": "central_mass", "GM": GM}],
          "gravity": {"G": GM, "method": "direct", "dt": 0.005},
          "run": {"until": until}}
    sc["collisions"] = ({"model": "outcome", "law": "leinhardt_stewart",
                         "min_fragment_mass": 1e-8} if model == "outcome" else {"model": "merge"})
    return sc


def same_end(a, b, genealogy=True):
    for key in ("position", "velocity", "mass", "radius", "spin", "id"):
        if key in a.state:
            np.testing.assert_array_equal(a.state[key], b.state[key], err_msg=key)
    if genealogy:
        ga, gb = a.genealogy, b.genealogy
        for name, x in ga.checkpoint_arrays().items():
            np.testing.assert_array_equal(x, gb.checkpoint_arrays()[name], err_msg=name)
        for name, x in ga.checkpoint_log().items():
            np.testing.assert_array_equal(x, gb.checkpoint_log()[name], err_msg=name)
        assert ga.checkpoint_counters() == gb.checkpoint_counters()


@pytest.mark.parametrize("model", ["outcome", "merge"])
def test_a_restarted_swarm_ends_in_the_bits_of_the_whole_run(tmp_path, model):
    sc = swarm(2.0, model)
    sc["output"] = {"every": 0.25, "checkpoint_every": 0.5}
    whole = written(sc, 2.0, tmp_path / "whole.h5")
    ckpt = min(checkpoints(tmp_path / "whole.h5"), key=lambda c: abs(c["time"] - 0.5))
    save_checkpoint(tmp_path / "half.ckpt", ckpt)
    resumed = hsim.Simulation.from_checkpoint(tmp_path / "half.ckpt")
    n_at_restart = len(resumed.state["mass"])
    resumed.run(until=2.0)
    assert len(whole.state["mass"]) < n_at_restart < 60  # mergers before and after the restart
    if model == "outcome":
        assert 0 < ckpt["counters"]["genealogy_events"] < whole.genealogy.n_events
    same_end(whole, resumed, genealogy=model == "outcome")


def test_bodies_keep_the_mass_of_their_particles_and_the_swarm_its_angular_momentum():
    """Mass: each body plus the debris of its events is the birth mass of its initial particles
    (exactly). Angular momentum about the star: the central force, the pairwise mutual forces
    and every outcome conserve the total (orbits, spins and debris) to round-off."""
    sim = hsim.Simulation(swarm(3.0))
    L0 = np.asarray(sim.diagnostics()["angular_momentum"])
    sim.run(until=3.0)
    g, st = sim.genealogy, sim.state
    assert g.n_events >= 4
    row = {int(i): k for k, i in enumerate(st["id"])}
    merged = 0
    for body in st["id"]:
        ids, events = family(g, int(body))
        orig = [i for i in ids if g.born[i] == -1]
        assert set(trace(g, int(body))) <= set(orig)
        now = [row[i] for i in ids if g.ended[i] == -1 and g.born[i] != -2]
        m = float(np.sum(st["mass"][now])) + float(np.sum(g.events[events, 4]))
        assert m == pytest.approx(float(np.sum(g.birth_mass[orig])), rel=1e-14)
        merged += len(orig) > 1
    assert merged >= 1
    L = np.asarray(sim.diagnostics()["angular_momentum"]) + g.events[:g.n_events, 8:11].sum(0)
    np.testing.assert_allclose(L, L0, rtol=0, atol=1e-12 * np.linalg.norm(L0))


def test_a_swarm_reports_its_radius_factor(tmp_path, capsys):
    """The radii are enlarged f = 40 times (collision rates ~f² the physical ones): the
    summary, its printed line and ``hsim info`` say so; a scene without the generator does not."""
    from hsim.cli import format_summary, main
    sc = swarm(0.05, "merge")
    sc["output"] = {"path": str(tmp_path / "run.h5"), "every": 0.05}
    sim = hsim.Simulation(sc)
    sim.attach_output()
    sim.run(until=0.05)
    sim.close()
    s = sim.summary()
    assert s["radius_factor"] == 40.0
    assert "radii enlarged f=40" in format_summary(s)
    assert main(["info", str(tmp_path / "run.h5")]) == 0
    assert "radii enlarged f=40" in capsys.readouterr().out
    save_checkpoint(tmp_path / "end.ckpt", sim.checkpoint())
    assert main(["info", str(tmp_path / "end.ckpt")]) == 0
    assert "radii enlarged f=40" in capsys.readouterr().out
    assert hsim.Simulation.from_checkpoint(tmp_path / "end.ckpt").summary()["radius_factor"] == 40
    plain = {"dimension": 3, "run": {"until": 1.0},
             "particles": {"position": [[0, 0, 0], [3, 0, 0]], "velocity": [[0, 0, 0]] * 2,
                           "radius": 0.5, "mass": 1.0},
             "collisions": {"model": "merge", "merge": "always"}}
    assert "radius_factor" not in hsim.Simulation(plain).summary()
