"""The genealogy of outcome runs (hsim.genealogy): families keep their initial particles' mass,
momentum and angular momentum (with their debris), tracing works from the library, the file and
``hsim info``, and a resumed run continues the same log bit for bit."""
import numpy as np
import pytest

import hsim
from hsim import laws
from hsim.cli import main
from hsim.genealogy import Genealogy, family, trace
from hsim.io import read_genealogy, save_checkpoint
from written_runs import checkpoints, whole_and_resumed, written


def cloud(law="threshold", until=10.0):
    """27 spheres on a jittered lattice falling together: collisions in the first few times."""
    rng = np.random.default_rng(1)
    g = (np.indices((3, 3, 3)).reshape(3, -1).T - 1.0) * 3.0
    pos = g + rng.uniform(-0.3, 0.3, g.shape)
    vel = -0.25 * pos + rng.normal(size=g.shape) * 0.3
    sc = {"dimension": 3, "box": {"kind": "open"},
          "particles": {"position": pos.tolist(), "velocity": vel.tolist(), "radius": 0.5,
                        "mass": 1.0},
          "run": {"until": until}}
    if law == "threshold":  # a bounce band of 1e-7: every contact of this run changes bodies
        sc["collisions"] = {"model": "outcome", "law": "threshold", "q_bounce": 0.05,
                            "q_crater": 0.0500001, "q_fragment": 0.5,
                            "min_fragment_mass": 0.02, "ejection_speed": 0.2}
    elif law == "bounce":  # a wide bounce band: bounces, mergers, craters; with gravity, so
        sc["gravity"] = {"G": 1.0, "dt": 0.01}  # that a checkpoint sits on a kick (below)
        sc["collisions"] = {"model": "outcome", "law": "threshold", "q_bounce": 0.01,
                            "q_crater": 0.1, "q_fragment": 0.5, "e": 0.5,
                            "min_fragment_mass": 0.02, "ejection_speed": 0.2}
    else:
        sc["gravity"] = {"G": 1.0, "dt": 0.01}
        sc["collisions"] = {"model": "outcome", "law": "leinhardt_stewart",
                            "min_fragment_mass": 0.02, "rho1": 0.6}
    return sc


def l_of(mass, pos, vel, rad, spin, q=0.4):
    return (mass[:, None] * np.cross(pos, vel)).sum(axis=0) + (
        (q * mass * rad ** 2)[:, None] * spin).sum(axis=0)


def test_every_family_keeps_the_mass_momentum_and_angular_momentum_of_its_particles():
    sim = hsim.Simulation(cloud())
    x0, v0 = np.array(sim.state["position"]), np.array(sim.state["velocity"])
    sim.run(until=10.0)
    g = sim.genealogy
    assert g.n_events >= 10 and g.bounces == 0
    regimes = set(g.table()["regime"].astype(int))
    assert {laws.CRATER, laws.MERGE} <= regimes
    st = sim.state
    row = {int(i): k for k, i in enumerate(st["id"])}
    done = set()
    for body in st["id"]:
        ids, events = family(g, int(body))
        if tuple(ids) in done:
            continue
        done.add(tuple(ids))
        orig = [i for i in ids if g.born[i] == -1]
        assert set(trace(g, int(body))) <= set(orig)
        now = [row[i] for i in ids if g.ended[i] == -1 and g.born[i] != -2]
        ev = g.events[events]
        m = float(np.sum(st["mass"][now])) + float(np.sum(ev[:, 4]))
        p = (st["mass"][now, None] * st["velocity"][now]).sum(axis=0) + ev[:, 5:8].sum(axis=0)
        L = l_of(st["mass"][now], st["position"][now], st["velocity"][now], st["radius"][now],
                 st["spin"][now]) + ev[:, 8:11].sum(axis=0)
        m0 = float(np.sum(g.birth_mass[orig]))
        p0 = (g.birth_mass[orig, None] * v0[orig]).sum(axis=0)
        L0 = (g.birth_mass[orig, None] * np.cross(x0[orig], v0[orig])).sum(axis=0)
        assert m == pytest.approx(m0, rel=1e-14)
        np.testing.assert_allclose(p, p0, rtol=0, atol=1e-13 * max(len(orig), 1))
        np.testing.assert_allclose(L, L0, rtol=0, atol=1e-12 * max(len(orig), 1))
    assert sum(len(k) for k in done) >= 27


def test_trace_follows_every_event_back_to_the_initial_particles():
    sim = hsim.Simulation(cloud())
    sim.run(until=10.0)
    g = sim.genealogy
    for i in range(g.n_original):
        assert trace(g, i) == [i]
    for k in range(g.n_events):
        parents = g.parents(k)
        for child in g.children(k):
            expected = sorted({i for p in parents for i in trace(g, int(p))})
            assert trace(g, int(child)) == expected
    with pytest.raises(ValueError):
        trace(g, g.next_id)


def same_run(a, b):
    ga, gb = a.genealogy, b.genealogy
    for name, x in ga.checkpoint_arrays().items():
        np.testing.assert_array_equal(x, gb.checkpoint_arrays()[name], err_msg=name)
    for name, x in ga.checkpoint_log().items():
        np.testing.assert_array_equal(x, gb.checkpoint_log()[name], err_msg=name)
    assert ga.checkpoint_counters() == gb.checkpoint_counters()
    np.testing.assert_array_equal(a.engine.debris, b.engine.debris)
    for key in ("position", "velocity", "mass", "radius", "spin", "id"):
        np.testing.assert_array_equal(a.state[key], b.state[key], err_msg=key)


def test_a_resumed_run_continues_the_genealogy_bit_for_bit(tmp_path):
    sc = cloud(until=8.0)  # events from t = 1.4 to 3.6
    sc["output"] = {"every": 0.5, "checkpoint_every": 1.0}
    whole, part, resumed = whole_and_resumed(sc, 2.0, 8.0, tmp_path)
    assert whole.genealogy.n_events > part.genealogy.n_events > 0
    same_run(whole, resumed)
    n = whole.genealogy.n_events
    np.testing.assert_array_equal(read_genealogy(tmp_path / "part.h5").events[:n],
                                  whole.genealogy.events[:n])


def test_a_swarm_with_gravity_restarted_from_a_checkpoint_ends_as_the_whole_run(tmp_path):
    """With gravity a checkpoint sits on a kick, which the run takes anyway: a run restarted
    from one of the trajectory's checkpoints ends in the bits of the run that wrote it."""
    sc = cloud("leinhardt_stewart", until=3.0)
    sc["output"] = {"every": 0.5, "checkpoint_every": 1.0}
    whole = written(sc, 3.0, tmp_path / "whole.h5")
    rows = checkpoints(tmp_path / "whole.h5")
    ckpt = min(rows, key=lambda c: abs(c["time"] - 2.0))  # events from t = 1.1 to 2.2
    save_checkpoint(tmp_path / "t2.ckpt", ckpt)
    resumed = hsim.Simulation.from_checkpoint(tmp_path / "t2.ckpt")
    assert 0 < resumed.genealogy.n_events < whole.genealogy.n_events
    resumed.run(until=3.0)
    same_run(whole, resumed)


def test_hsim_info_traces_a_body(tmp_path, capsys):
    sc = cloud(until=10.0)
    sc["output"] = {"every": 1.0}
    sim = written(sc, 10.0, tmp_path / "run.h5")
    g = read_genealogy(tmp_path / "run.h5")
    body = int(np.flatnonzero((g.ended == -1) & (g.born >= 0))[0])
    assert main(["info", str(tmp_path / "run.h5"), "--genealogy", str(body)]) == 0
    out = capsys.readouterr().out
    origin = trace(g, body)
    assert f"made of {len(origin)} initial particles" in out
    for i in origin:
        assert f"particle {i}:" in out
    assert main(["info", str(tmp_path / "run.h5")]) == 0
    assert (f"particles: 27 initial, {sim.system.n} at the last frame; {g.n_events} outcomes"
            in capsys.readouterr().out)


def test_fast_and_reference_engines_make_the_same_genealogy():
    runs = []
    for engine in ("fast", "reference"):
        sc = cloud(until=5.0)
        sc["engine"] = engine
        sim = hsim.Simulation(sc)
        sim.run(until=5.0)
        runs.append(sim)
    assert runs[0].genealogy.n_events > 10
    same_run(*runs)


@pytest.mark.parametrize("dim", [2, 3])
def test_a_periodic_outcome_gas_never_overlaps_and_keeps_mass_and_momentum(dim):
    sc = {"dimension": dim, "box": {"kind": "periodic"},
          "particles": {"generate": {"n": 40, "packing_fraction": 0.1, "temperature": 1.0,
                                     "seed": 3}, "radius": 0.5, "mass": 1.0},
          "collisions": {"model": "outcome", "law": "threshold", "q_bounce": 0.05,
                         "q_crater": 0.2, "q_fragment": 0.5, "min_fragment_mass": 0.05,
                         "ejection_speed": 0.3},
          "run": {"until": 2.0}}
    sim = hsim.Simulation(sc)
    m0, p0 = float(np.sum(sim.state["mass"])), sim.diagnostics()["momentum"]
    for t in (0.5, 1.0, 2.0):
        sim.run(until=t)
        assert sim.summary()["max_overlap"] == 0.0
    s, d = sim.summary(), sim.diagnostics()
    assert s["outcomes"] >= 5 and s["outcomes"] + s["bounces"] >= 10
    assert float(np.sum(sim.state["mass"])) + d["debris_mass"] == pytest.approx(m0, rel=1e-14)
    np.testing.assert_allclose(d["momentum"] + d["debris_momentum"], p0, atol=1e-13)
    assert abs(s["energy_error"]) < 1e-13 and s["momentum_drift"] < 1e-14


def test_bounces_are_events_that_keep_their_bodies(tmp_path, capsys):
    sc = cloud("bounce", until=12.0)  # 5 bounces by t = 12
    sc["output"] = {"path": str(tmp_path / "run.h5"), "every": 1.0, "checkpoint_every": 1.0}
    sim = hsim.Simulation(sc)
    sim.attach_output()
    sim.run(until=12.0)
    sim.close()
    g, t = sim.genealogy, sim.genealogy.table()
    kept = [k for k in range(g.n_events) if int(t["regime"][k]) == laws.BOUNCE]
    assert len(kept) >= 3 and g.bounces == len(kept)
    assert {laws.MERGE, laws.BOUNCE} <= set(t["regime"].astype(int))
    for k in kept:  # the bodies survive: they are the event's parents and its children
        assert t["parents"][k] == t["children"][k] and len(t["parents"][k]) == 2
        assert t["speed"][k] > 0 and t["debris_mass"][k] == 0.0
        assert all(g.born[i] < k for i in t["parents"][k])  # made before it
    s = sim.summary()
    assert s["outcomes"] == g.n_events and s["bounces"] == len(kept)
    # the file carries them (its last checkpoint), and hsim info lists a body's bounces
    f = read_genealogy(tmp_path / "run.h5")
    for name, x in g.checkpoint_log().items():
        np.testing.assert_array_equal(f.checkpoint_log()[name], x, err_msg=name)
    body = t["parents"][kept[-1]][0]
    assert main(["info", str(tmp_path / "run.h5"), "--genealogy", str(body)]) == 0
    out = capsys.readouterr().out
    pair = t["parents"][kept[-1]]
    assert f"event {kept[-1]}: " in out and f"bounce  v = " in out and f"{pair} -> {pair}" in out
    # a run resumed from a checkpoint logs the same bounces, bit for bit
    rows = checkpoints(tmp_path / "run.h5")
    ckpt = next(c for c in rows if 0 < Genealogy.from_checkpoint(c).bounces < g.bounces)
    save_checkpoint(tmp_path / "mid.ckpt", ckpt)
    resumed = hsim.Simulation.from_checkpoint(tmp_path / "mid.ckpt")
    resumed.run(until=12.0)
    same_run(sim, resumed)


def test_the_event_log_grows_past_the_id_capacity(tmp_path):
    """Bounces make no new ids: a gas that only bounces logs every one of them, however many
    more than ``collisions.max_particles`` (default 4 N = 108 here), and the file and a run
    resumed from a mid-run checkpoint carry them all, bit for bit."""
    sc = cloud("bounce", until=6.0)  # 174 bounces by t = 6 (e = 0.9, gravity: the cloud packs)
    sc["collisions"].update(q_bounce=1e-9, q_crater=1e6, q_fragment=2e6, e=0.9)
    sc["output"] = {"path": str(tmp_path / "run.h5"), "every": 1.0, "checkpoint_every": 1.0}
    sim = hsim.Simulation(sc)
    sim.attach_output()
    sim.run(until=6.0)
    sim.close()
    g = sim.genealogy
    assert sim.summary()["status"] == "completed"
    assert g.bounces == g.n_events > 4 * 27 == g.capacity and g.next_id == 27
    assert set(g.table()["regime"].astype(int)) == {laws.BOUNCE}
    f = read_genealogy(tmp_path / "run.h5")
    assert f.n_events == g.n_events
    for name, x in g.checkpoint_log().items():
        np.testing.assert_array_equal(f.checkpoint_log()[name], x, err_msg=name)
    rows = checkpoints(tmp_path / "run.h5")
    mid = [c for c in rows if 0 < c["counters"]["genealogy_events"] < g.n_events]
    assert any(c["counters"]["genealogy_events"] > g.capacity for c in mid)
    for c in mid:  # each row holds the prefix of the log it was written with
        n = c["counters"]["genealogy_events"]
        np.testing.assert_array_equal(c["log"]["genealogy_events"], g.events[:n])
    save_checkpoint(tmp_path / "mid.ckpt", mid[-1])
    resumed = hsim.Simulation.from_checkpoint(tmp_path / "mid.ckpt")
    resumed.run(until=6.0)
    same_run(sim, resumed)


@pytest.mark.parametrize("model", ["bounce", "merge"])
def test_without_gravity_a_run_resumed_from_its_file_writes_frames_and_ends_in_its_bits(
        tmp_path, model):
    """Without gravity the only syncs are the frames, checkpoints and stops: a run resumed from
    a mid-run checkpoint of the file ends in the bits of the run that wrote it when it writes
    the same frames (they sync, and a sync rounds every position), and so does a run resumed
    from a stop against the same run continued from that stop."""
    sc = cloud("bounce", until=8.0)
    del sc["gravity"]
    if model == "merge":
        sc["collisions"] = {"model": "merge", "merge": "always"}
    sc["output"] = {"path": str(tmp_path / "whole.h5"), "every": 0.5, "checkpoint_every": 1.0}
    whole = written(sc, 8.0, tmp_path / "whole.h5")
    rows = checkpoints(tmp_path / "whole.h5")
    ckpt = min(rows, key=lambda c: abs(c["time"] - 2.0))  # events from t = 1.4 to 4.6
    resumed = hsim.Simulation(sc, _checkpoint=ckpt)
    resumed.attach_output(tmp_path / "resumed.h5")
    resumed.run(until=8.0)
    resumed.close()
    stopped = hsim.Simulation({**sc, "output": None})
    stopped.run(until=2.3)
    restarted = hsim.Simulation(sc, _checkpoint=stopped.checkpoint())
    stopped.run(until=8.0)
    restarted.run(until=8.0)
    if model == "merge":
        assert 0 < ckpt["counters"]["merges"] < whole.summary()["merges"]
        for a, b in ((whole, resumed), (stopped, restarted)):
            for key in ("position", "velocity", "mass", "radius", "id"):
                np.testing.assert_array_equal(a.state[key], b.state[key], err_msg=key)
    else:
        assert 0 < ckpt["counters"]["genealogy_events"] < whole.genealogy.n_events
        assert whole.genealogy.bounces > 0
        same_run(whole, resumed)
        same_run(stopped, restarted)


def test_an_older_checkpoint_with_the_events_among_the_per_particle_arrays_loads():
    """Checkpoints written before the log grew kept the events as ``capacity`` per-particle
    rows, the first ``n_events`` used: they load as the same log."""
    sim = hsim.Simulation(cloud(until=3.0))
    sim.run(until=3.0)
    ckpt = sim.checkpoint()
    g = sim.genealogy
    old = {**ckpt, "per_particle": dict(ckpt["per_particle"])}
    log = old.pop("log")
    for name, x in log.items():  # padded to the id capacity as they were
        pad = np.full((g.capacity - len(x), *x.shape[1:]), np.nan if x.dtype.kind == "f" else -1,
                      dtype=x.dtype)
        old["per_particle"][name] = np.concatenate([x, pad])
    back = Genealogy.from_checkpoint(old)
    assert back.n_events == g.n_events > 0
    for name, x in g.checkpoint_log().items():
        np.testing.assert_array_equal(back.checkpoint_log()[name], x, err_msg=name)
    a, b = hsim.Simulation(cloud(until=8.0), _checkpoint=ckpt), \
        hsim.Simulation(cloud(until=8.0), _checkpoint=old)
    a.run(until=8.0)
    b.run(until=8.0)
    same_run(a, b)


def test_a_body_run_does_not_switch_to_outcomes_mid_run():
    """An outcome scene with a rigid body runs on the body engine (tests/aggregates/
    test_outcome_bodies.py); a body run of another model cannot switch to outcomes (its
    genealogy would have no start), refused naming the key."""
    from hsim.errors import SceneError
    outcome = {"model": "outcome", "law": "threshold", "q_bounce": 0.01, "q_crater": 0.1,
               "q_fragment": 1.0, "min_fragment_mass": 0.01, "ejection_speed": 0.1}
    pair = {"position": [[0, 0, 0], [1, 0, 0]], "velocity": [[0, 0, 0]] * 2, "radius": 0.5,
            "mass": 1.0, "body": 0}
    lone = {"position": [[4, 0, 0]], "velocity": [[-1, 0, 0]], "radius": 0.5, "mass": 1.0}
    sc = {"dimension": 3, "particles": [pair, lone], "collisions": outcome,
          "run": {"until": 1.0}}
    assert type(hsim.Simulation(sc).engine).__name__ == "BodyEngine"
    for groups in ([pair, lone], [dict(pair, body=None), lone]):
        sc["particles"] = groups
        sc["collisions"] = {"model": "stick"}
        sim = hsim.Simulation(sc)
        with pytest.raises(SceneError) as err:
            sim.engine.set_collisions(outcome)
        assert err.value.path == "collisions.model"
