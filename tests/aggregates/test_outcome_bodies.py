"""Collision outcomes on rigid bodies (hsim.aggregates.outcomes through hsim.outcome): every
impact of two aggregates keeps mass, momentum and total angular momentum, places its pieces
clear of every member sphere, merges as ``stick`` does, and a run keeps its genealogy and
resumes bit for bit. Under self-gravity and a central field, the kicks pass the free rows by
and a fragmenting impact books its jump of potential energy, so that the energy error is the
integrator's (that of the same impact under ``stick``)."""
import numpy as np
import pytest

import hsim
from hsim import laws
from hsim.errors import SceneError
from hsim.genealogy import family
from hsim.outcome import (Fragmentation, OutcomeRule, ParticleView, Products, RigidContact,
                          apply, fragment)
from hsim.scene import load_scene
from written_runs import checkpoints, whole_and_resumed, written

KAPPA = 0.4


# -- synthetic pairs: the outcome step called directly -------------------------------------
def _aggregate(rng, k, r):
    """Offsets of ``k`` spheres of radius ``r`` in a random touching chain, centred."""
    off = [np.zeros(3)]
    while len(off) < k:
        u = rng.normal(size=3)
        c = off[int(rng.integers(len(off)))] + 2.0 * r * u / np.linalg.norm(u)
        if all(np.linalg.norm(c - o) >= 2.0 * r * (1 - 1e-12) for o in off):
            off.append(c)
    off = np.array(off)
    return off - off.mean(axis=0)


def _inertia_tensor(off, m, r):
    J = np.zeros((3, 3))
    for x in off:
        J += m * (np.dot(x, x) * np.eye(3) - np.outer(x, x)) + KAPPA * m * r * r * np.eye(3)
    return J


def _pair_view(rng, G=1.0, speed_range=(0.3, 40.0)):
    """Two aggregates A (row 0) and B (row 1) touching at a member pair, approaching, with
    random spins, and a third aggregate (row 2) near the impact; the rigid-body view of them
    and the contact normal."""
    r = 0.5
    m = 1.0
    bodies = []
    while True:
        offA = _aggregate(rng, int(rng.integers(1, 6)), r)
        offB = _aggregate(rng, int(rng.integers(1, 6)), r)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        ia = int(np.argmax(offA @ n))
        ib = int(np.argmin(offB @ n))
        XA = np.zeros(3)
        XB = offA[ia] + 2.0 * r * n - offB[ib]
        xa, xb = XA + offA, XB + offB
        gaps = np.linalg.norm(xa[:, None] - xb[None], axis=2)
        gaps[ia, ib] = np.inf
        if gaps.min() < 2.0 * r:
            continue
        offC = _aggregate(rng, 3, r)
        XC = (XA + XB) / 2 + rng.normal(size=3) * 2.0 + 6.0 * np.cross(n, rng.normal(size=3))
        xc = XC + offC
        allx = np.vstack([xa, xb])
        if np.linalg.norm(xc[:, None] - allx[None], axis=2).min() < 2.0 * r:
            continue
        break
    for X, off in ((XA, offA), (XB, offB), (XC, offC)):
        bodies.append((X, off))
    M = np.array([m * len(off) for _, off in bodies])
    vesc = np.sqrt(2 * G * (M[0] + M[1]) / (2.0 * r * (len(offA) + len(offB)) ** (1 / 3)))
    speed = vesc * np.exp(rng.uniform(*np.log(speed_range)))
    w = -n + rng.uniform(-1, 1) * np.cross(n, rng.normal(size=3))  # approaching
    w *= speed / np.linalg.norm(w)
    V = np.array([rng.normal(size=3) * 0.1, rng.normal(size=3) * 0.1, rng.normal(size=3) * 0.1])
    V[1] = V[0] + w
    L = rng.normal(size=(3, 3)) * 0.3
    pos = np.array([b[0] for b in bodies])
    rad = np.array([r * len(off) ** (1 / 3) for _, off in bodies])
    spin = np.zeros((3, 3))
    rot = np.zeros(3)
    for k, (_, off) in enumerate(bodies):
        J = _inertia_tensor(off, m, r)
        spin[k] = np.linalg.solve(J, L[k])
        rot[k] = 0.5 * L[k] @ spin[k]
    members = np.vstack([X + off for X, off in bodies])
    owner = np.concatenate([[k] * len(off) for k, (_, off) in enumerate(bodies)])
    view = ParticleView(pos, V, rad, M, spin, np.ones(3), False, KAPPA, G, rigid=True,
                        spin_momentum=L, rotational_energy=rot,
                        obstacles=(members, np.full(len(members), r), owner))
    return view, n


def _rule(law):
    from hsim.scene.collisions import Outcome
    if law == "threshold":
        c = Outcome(law="threshold", q_bounce=0.5, q_crater=2.0, q_fragment=8.0, e=0.6, e_t=0.8,
                    min_fragment_mass=0.05, ejection_speed=0.5)
    else:
        c = Outcome(law="leinhardt_stewart", min_fragment_mass=0.05, rho1=1.9)
    return OutcomeRule.from_scene(c)


def _check_products(p, r):
    rows = [0, 1]
    M0 = p.mass[rows].sum()
    P0 = (p.mass[rows, None] * p.vel[rows]).sum(axis=0)
    L0 = (p.mass[rows, None] * np.cross(p.pos[rows], p.vel[rows])).sum(axis=0)
    L0 = L0 + p.spin_momentum[rows].sum(axis=0)
    M1 = r.mass.sum() + r.debris_mass
    P1 = (r.mass[:, None] * r.velocity).sum(axis=0) + r.debris_momentum
    L1 = ((r.mass[:, None] * np.cross(r.position, r.velocity)).sum(axis=0)
          + ((KAPPA * r.mass * r.radius ** 2)[:, None] * r.spin).sum(axis=0)
          + r.debris_angular_momentum)
    assert abs(M1 - M0) <= 1e-14 * M0
    scale_p = np.sum(p.mass[rows] * np.linalg.norm(p.vel[rows], axis=1))
    np.testing.assert_allclose(P1, P0, rtol=0, atol=1e-13 * scale_p)
    scale_l = (np.sum(p.mass[rows] * np.linalg.norm(np.cross(p.pos[rows], p.vel[rows]), axis=1))
               + np.sum(np.linalg.norm(p.spin_momentum[rows], axis=1)) + scale_p)
    np.testing.assert_allclose(L1, L0, rtol=0, atol=1e-13 * scale_l)
    pos, rad, owner = p.obstacles
    others = ~np.isin(owner, rows)
    d = np.linalg.norm(r.position[:, None] - pos[others][None], axis=2)
    assert np.all(d >= r.radius[:, None] + rad[others][None])  # no piece overlaps another body
    dd = np.linalg.norm(r.position[:, None] - r.position[None], axis=2)
    np.fill_diagonal(dd, np.inf)
    assert np.all(dd >= r.radius[:, None] + r.radius[None])  # nor another piece


@pytest.mark.parametrize("law", ["leinhardt_stewart", "threshold"])
def test_thousands_of_impacts_of_aggregates_conserve_and_place_pieces_clear(law):
    rng = np.random.default_rng(7 if law == "threshold" else 8)
    rule = _rule(law)
    seen = set()
    for _ in range(1500):
        p, n = _pair_view(rng)
        r = fragment(0, 1, p, rule, n)
        seen.add(int(r.regime))
        if isinstance(r, Products):
            assert not r.keeps_ids and len(r.mass) >= 1
            _check_products(p, r)
        else:
            assert isinstance(r, RigidContact) and (r.a, r.b) == (0, 1)
            assert r.stick == (r.regime == laws.MERGE)
    want = ({laws.MERGE, laws.BOUNCE, laws.CRATER, laws.FRAGMENT} if law == "threshold" else
            {laws.MERGE, laws.PARTIAL_ACCRETION, laws.HIT_AND_RUN, laws.EROSION,
             laws.SUPERCATASTROPHIC})
    assert want <= seen, seen


def test_the_impact_angle_of_bodies_is_that_of_the_contact_normal():
    """Head-on along the members' normal is 0°, whatever the line of the centres of mass."""
    rng = np.random.default_rng(3)
    p, n = _pair_view(rng)
    vel = p.vel.copy()
    vel[1] = vel[0] - 2.0 * n
    q = ParticleView(p.pos, vel, p.rad, p.mass, p.spin, p.L, False, KAPPA, 1.0, rigid=True,
                     spin_momentum=p.spin_momentum, rotational_energy=p.rotational_energy,
                     obstacles=p.obstacles)
    r = fragment(0, 1, q, _rule("threshold"), n)
    assert r.angle_deg == pytest.approx(0.0, abs=1e-6)


# -- runs on the body engine ---------------------------------------------------------------
def swarm(seed=1, nb=14, until=20.0, dim=3, rods=True, **extra):
    """``nb`` small aggregates (1–3 touching spheres; monomers with ``rods=False``) falling
    together in an open box."""
    rng = np.random.default_rng(seed)
    side = 12.0 if dim == 3 else 16.0
    centres = []
    while len(centres) < nb:
        c = rng.uniform(1.5, side - 1.5, dim)
        if all(np.linalg.norm(c - o) > 2.6 for o in centres):
            centres.append(c)
    groups = []
    step = np.zeros(dim)
    step[0] = 0.5
    for k, c in enumerate(centres):
        n = int(rng.integers(1, 4)) if rods else 1
        vel = -0.25 * (c - side / 2) + rng.normal(0, 0.2, dim)
        groups.append({"position": [list(c + i * step) for i in range(n)],
                       "velocity": [list(vel)] * n, "radius": 0.25})
        if rods:
            groups[-1]["body"] = k
    coll = {"model": "outcome", "law": "threshold", "q_bounce": 0.005, "q_crater": 0.03,
            "q_fragment": 0.3, "min_fragment_mass": 0.05, "ejection_speed": 0.3, "e": 0.5,
            "e_t": 1.0, **extra}
    if not rods:
        coll["rigid"] = True
    return {"dimension": dim, "particles": groups, "collisions": coll, "run": {"until": until}}


def _invariants(sim):
    d = sim.diagnostics()
    return d, d["momentum"], d["angular_momentum"]


@pytest.mark.parametrize("kind", ["rods", "monomers", "2d"])
def test_a_swarm_of_bodies_runs_on_the_body_engine_and_conserves(kind):
    # monomers: slow enough that they merge and bounce (the thresholds 0.2, 0.4, 2 give
    # 8 mergers and 4 bounces in this swarm)
    # rods: thresholds 0.02, 0.1, 0.6 give 2 mergers, 2 bounces and 7 craters
    slow = {"monomers": dict(nb=18, q_bounce=0.2, q_crater=0.4, q_fragment=2.0),
            "rods": dict(nb=14, q_bounce=0.02, q_crater=0.1, q_fragment=0.6),
            "2d": dict(nb=16)}[kind]
    sim = hsim.Simulation(swarm(dim=2 if kind == "2d" else 3, rods=kind != "monomers", **slow))
    assert type(sim.engine).__name__ == "BodyEngine"
    d0, p0, l0 = _invariants(sim)
    e0 = d0["total_energy"]
    assert sim.run(until=20.0) == "completed"
    d, p1, l1 = _invariants(sim)
    g = sim.engine.genealogy
    regimes = set(g.table()["regime"][:g.n_events].astype(int))
    if kind == "rods":
        assert {laws.MERGE, laws.BOUNCE} <= regimes and regimes & {laws.CRATER, laws.FRAGMENT}
    elif kind == "2d":
        assert laws.MERGE in regimes and regimes & {laws.CRATER, laws.FRAGMENT}
    else:
        assert {laws.MERGE, laws.BOUNCE} <= regimes
    assert d["max_overlap"] == 0.0
    scale = sim.engine.momentum_scale
    np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-13 * scale)
    assert d["angular_momentum_error"] < 1e-13
    assert abs(d["total_energy"] + d["energy_dissipated"] - e0) < 1e-12 * e0
    if kind == "monomers":  # merged monomers are rigid aggregates now
        assert sim.engine.bodies["n_members"].max() > 1


def test_genealogy_of_a_body_run_gives_each_family_its_initial_mass_and_momentum():
    sc = swarm()
    sim = hsim.Simulation(sc)
    groups = load_scene(sc).groups
    m0 = np.array([0.0] * len(groups))
    p0 = np.zeros((len(groups), 3))
    l0 = np.zeros((len(groups), 3))
    st = sim.state
    b0 = sim.engine.bodies
    for k, slot in enumerate(b0["id"]):  # initial ids 0.. are the bodies in slot order
        rows = st["body"] == slot
        m0[k] = st["mass"][rows].sum()
        p0[k] = (st["mass"][rows, None] * st["velocity"][rows]).sum(axis=0)
        l0[k] = (st["mass"][rows, None] * np.cross(st["position"][rows],
                                                    st["velocity"][rows])).sum(axis=0)
    sim.run(until=20.0)
    g = sim.engine.genealogy
    assert g.n_events > 5
    b = sim.engine.bodies
    gid = sim.engine.genealogy_ids()[b["id"]]
    for ids, events in _components(g):
        orig = [i for i in ids if g.born[i] == -1]
        here = np.isin(gid, ids)
        ev = g.events[events]
        mass = b["mass"][here].sum() + ev[:, 4].sum()
        mom = (b["mass"][here, None] * b["velocity"][here]).sum(axis=0) + ev[:, 5:8].sum(0)
        ang = ((b["mass"][here, None] * np.cross(b["position"][here], b["velocity"][here]))
               .sum(axis=0) + b["angular_momentum"][here].sum(axis=0) + ev[:, 8:11].sum(0))
        assert mass == pytest.approx(m0[orig].sum(), rel=1e-13)
        assert np.allclose(g.birth_mass[orig], m0[orig], rtol=1e-15)
        np.testing.assert_allclose(mom, p0[orig].sum(axis=0), rtol=0, atol=1e-12)
        np.testing.assert_allclose(ang, l0[orig].sum(axis=0), rtol=0, atol=1e-11)


def _components(g):
    """The ids linked by events (a bounce links its two bodies too: they trade momentum),
    with their events: ``[(ids, events)]``."""
    root = list(range(g.next_id))

    def find(i):
        while root[i] != i:
            root[i] = root[root[i]]
            i = root[i]
        return i

    for k in range(g.n_events):
        ids = np.concatenate([g.parents(k), g.children(k)])
        for i in ids[1:]:
            root[find(int(i))] = find(int(ids[0]))
    groups = {}
    for i in range(g.next_id):
        groups.setdefault(find(i), []).append(i)
    out = []
    for ids in groups.values():
        events = sorted({int(k) for k in range(g.n_events)
                         if np.isin(np.concatenate([g.parents(k), g.children(k)]), ids).any()})
        out.append((ids, events))
    return out


def _same(a, b):
    for k in ("position", "velocity", "body", "mass", "radius"):
        np.testing.assert_array_equal(a.state[k], b.state[k])
    ea, eb = a.engine, b.engine
    np.testing.assert_array_equal(ea.genealogy.events[:ea.genealogy.n_events],
                                  eb.genealogy.events[:eb.genealogy.n_events])
    np.testing.assert_array_equal(ea.genealogy_ids(), eb.genealogy_ids())
    np.testing.assert_array_equal(ea.debris, eb.debris)
    for k in ("energy_dissipated", "contacts", "merges", "bounces"):
        assert ea.diagnostics()[k] == eb.diagnostics()[k], k


def test_a_body_run_resumed_from_a_checkpoint_ends_in_the_bits_of_the_whole_run(tmp_path):
    whole = hsim.Simulation(swarm())
    whole.run(until=20.0)
    part = hsim.Simulation(swarm())
    part.run(until=4.0)
    assert 0 < part.engine.genealogy.n_events < whole.engine.genealogy.n_events
    path = tmp_path / "part.ckpt"
    part.save_checkpoint(path)
    resumed = hsim.Simulation.from_checkpoint(path)
    part.run(until=20.0)  # the run continued from the same stop, for the same syncs
    resumed.run(until=20.0)
    _same(part, resumed)


def test_a_body_run_with_a_trajectory_resumes_bit_for_bit(tmp_path):
    sc = swarm(until=12.0)
    sc["output"] = {"every": 1.0, "checkpoint_every": 2.0}
    whole, _, resumed = whole_and_resumed(sc, 4.0, 12.0, tmp_path)
    assert whole.engine.genealogy.n_events > 3
    _same(whole, resumed)


def _two_rods(model):
    """A rod of three spheres hit end-on, slowly, by a rod of two."""
    groups = [{"position": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
               "velocity": [[0.0, 0.0, 0.0]] * 3, "radius": 0.5, "body": 0},
              {"position": [[2.3, 1.9, 0.2], [3.3, 1.9, 0.2]],
               "velocity": [[-0.05, -0.2, 0.01]] * 2, "radius": 0.5, "body": 1}]
    coll = ({"model": "stick"} if model == "stick" else
            {"model": "outcome", "law": "threshold", "q_bounce": 1.0, "q_crater": 2.0,
             "q_fragment": 3.0, "min_fragment_mass": 0.1, "ejection_speed": 0.3})
    return hsim.Simulation({"dimension": 3, "particles": groups, "collisions": coll,
                            "run": {"until": 20.0}})


def test_the_merge_regime_on_bodies_gives_the_aggregate_stick_gives():
    stick, outc = _two_rods("stick"), _two_rods("outcome")
    stick.run(until=8.0)  # they touch once, near t = 4.6
    outc.run(until=8.0)
    assert stick.engine.n_bodies == 1 == outc.engine.n_bodies
    assert stick.engine.counts() == outc.engine.counts() == {"events": 1, "collisions": 1}
    bs, bo = stick.engine.bodies, outc.engine.bodies
    for k in ("position", "velocity", "quaternion", "angular_momentum", "inertia", "mass",
              "bounding_radius"):
        np.testing.assert_array_equal(bs[k], bo[k], err_msg=k)
    n = stick.engine.n
    np.testing.assert_array_equal(stick.state["position"], outc.state["position"][:n])
    assert (stick.diagnostics()["energy_dissipated"]
            == outc.diagnostics()["energy_dissipated"] > 0)
    g = outc.engine.genealogy
    assert g.n_events == 1 and int(g.events[0, 1]) == laws.MERGE
    assert sorted(g.parents(0).tolist()) == [0, 1] and g.children(0).tolist() == [2]


def test_the_outcome_step_on_the_body_engine_is_the_one_apply():
    """``hsim.outcome.apply`` drives the body engine as it drives spheres."""
    sim = _two_rods("outcome")
    eng = sim.engine
    status = eng.advance(np.inf, 10)
    assert status == "outcome"
    o = eng.outcome()
    assert isinstance(o, Fragmentation) and o.normal is not None
    apply(eng, o)
    assert eng.n_bodies == 1 and eng.outcome() is None


@pytest.mark.parametrize("change, key", [
    ({"box": {"kind": "periodic", "size": [20.0, 20.0, 20.0]}}, "box.kind"),
])
def test_scenes_the_body_engine_cannot_run_with_outcomes_are_refused(change, key):
    sc = swarm(nb=3)
    sc.update(change)
    with pytest.raises(SceneError) as err:
        hsim.Simulation(sc)
    assert err.value.path == key


def test_a_body_in_a_scene_of_another_model_is_refused():
    sc = swarm(nb=2)
    sc["collisions"] = {"model": "restitution", "e": 0.5}
    with pytest.raises(SceneError) as err:
        hsim.Simulation(sc)
    assert err.value.path.endswith(".body")


def test_the_cell_grid_finds_the_outcomes_all_pairs_find():
    """The grid is laid out afresh after every outcome: the same impacts, in the same order."""
    runs = []
    for bp in ("all_pairs", "cells"):
        sim = hsim.Simulation(swarm(), broad_phase=bp)
        sim.run(until=20.0)
        assert sim.engine.cells == (bp == "cells") and sim.diagnostics()["max_overlap"] == 0.0
        g = sim.engine.genealogy
        runs.append(g.events[:g.n_events, :2])
    assert len(runs[0]) > 5
    np.testing.assert_allclose(runs[1], runs[0], rtol=1e-9)  # times (round-off) and regimes


def test_hsim_info_traces_a_body_to_the_initial_bodies_and_counts_only_held_rows(tmp_path):
    """``hsim info --genealogy`` gives an initial body's centre of mass and its velocity (its
    genealogy id is a body, not a sphere row), and the aggregate summary counts only the rows
    a body holds (spare rows have body −1)."""
    from hsim.io.info import aggregate_info, genealogy_text
    sc = swarm(until=12.0)
    sc["output"] = {"every": 1.0}
    sim = written(sc, 12.0, tmp_path / "run.h5")
    g = sim.engine.genealogy
    text = genealogy_text(tmp_path / "run.h5", g.next_id - 1)
    shown = 0
    for line in text.splitlines():
        if line.strip().startswith("particle "):
            k = int(line.split()[1].rstrip(":"))
            x0 = np.mean(np.array(sc["particles"][k]["position"]), axis=0)  # equal masses
            v0 = np.array(sc["particles"][k]["velocity"][0])
            got = line.split("x0 = (")[1].split(")")[0]
            np.testing.assert_allclose([float(c) for c in got.split(",")], x0, rtol=1e-3)
            got = line.split("v0 = (")[1].split(")")[0]
            np.testing.assert_allclose([float(c) for c in got.split(",")], v0, rtol=1e-3,
                                       atol=1e-4)
            shown += 1
    assert shown >= 2
    info = aggregate_info(tmp_path / "run.h5")
    held = int(np.sum(sim.engine.a.owner >= 0))
    assert info["n_spheres"] == held < len(sim.engine.a.owner)
    assert info["n_bodies"][-1] == sim.engine.n_bodies
    assert info["mean_cluster_size"][-1] == pytest.approx(held / sim.engine.n_bodies)


# -- gravitating rubble piles ----------------------------------------------------------------
def _pile(centre, velocity, body, r=0.5):
    """Seven touching spheres of radius ``r`` and unit mass: one at ``centre``, six along the
    axes around it."""
    off = [np.zeros(3)] + [sign * 2.0 * r * e for e in np.eye(3) for sign in (1.0, -1.0)]
    return {"position": [list(np.asarray(centre) + o) for o in off],
            "velocity": [list(velocity)] * 7, "radius": r, "mass": 1.0, "body": body}


def piles(speed, model="outcome", dt=0.005, GM=None, method="direct", until=1.0,
          bystander=False):
    """Two piles 6 apart closing at ``speed`` under their self-gravity (``G = 1``; their
    mutual escape speed at contact of the equivalent spheres is 3.8), with
    ``law: leinhardt_stewart`` or ``stick``; with ``GM`` both also circle a central mass
    ``GM`` at radius 20; ``bystander``: a third pile at rest 6 off the line of impact."""
    centre, orbit = np.zeros(3), np.zeros(3)
    if GM:
        centre[0] = 20.0
        orbit[1] = np.sqrt(GM / 20.0)
    groups = [_pile(centre + [-3.0, 0.0, 0.0], orbit + [speed / 2, 0.0, 0.0], 0),
              _pile(centre + [3.0, 0.0, 0.1], orbit - [speed / 2, 0.0, 0.0], 1)]
    if bystander:
        groups.append(_pile(centre + [0.0, 6.0, 0.0], orbit, 2))
    coll = ({"model": "stick"} if model == "stick" else
            {"model": "outcome", "law": "leinhardt_stewart", "min_fragment_mass": 0.05})
    sc = {"dimension": 3, "particles": groups, "collisions": coll,
          "gravity": {"G": 1.0, "method": method, "theta": 0.5, "dt": dt},
          "run": {"until": until}}
    if GM:
        sc["fields"] = [{"kind": "central_mass", "GM": GM}]
    return sc


def _run(sc):
    sim = hsim.Simulation(sc)
    d0 = sim.diagnostics()
    assert sim.run(until=sc["run"]["until"]) == "completed"
    return sim, d0, sim.diagnostics()


def _regimes(sim):
    g = sim.engine.genealogy
    return g.table()["regime"][:g.n_events].astype(int).tolist()


def _held_mass(sim):
    e = sim.engine
    return float(np.sum(e.sphere_mass)) + float(e.debris[0])


# speed, regime, bodies after, time: slow piles fall together and merge (below the escape
# speed); at 5 the Leinhardt & Stewart law gives partial accretion (remnant + debris), at 12
# erosion (remnant, second remnant and fragments)
REGIMES = [(1.0, laws.MERGE, 1, 2.5), (5.0, laws.PARTIAL_ACCRETION, 2, 1.0),
           (12.0, laws.EROSION, 6, 1.0)]


@pytest.mark.parametrize("speed, regime, n_bodies, until", REGIMES)
def test_gravitating_piles_keep_mass_momenta_and_book_the_potential_of_their_pieces(
        speed, regime, n_bodies, until):
    """Direct-sum gravity is a sum of pairwise central forces, and every outcome keeps mass,
    momentum and angular momentum (debris included): those stay to round-off. The energy
    ``K + W + E_dissipated + E_merged`` is not exact under kick–drift–kick: it changes by the
    integrator's error, which the impact of the same piles under ``stick`` shows at the same
    step (the impact is resolved with the velocities of the open step, O(h)). A fragmenting
    impact replaces two aggregates by single spheres at new places, so W jumps (their inner
    pairs are gone, the debris leaves): booked as ``energy_merged``, the error stays that of
    the stick run, while the jump itself is a hundred times larger."""
    _, _, ds = _run(piles(speed, "stick", until=until))
    sim, d0, d = _run(piles(speed, until=until))
    assert _regimes(sim) == [regime] and d["n_bodies"] == n_bodies
    assert ds["n_bodies"] == 1 and d["max_overlap"] == 0.0
    assert _held_mass(sim) == pytest.approx(14.0, rel=1e-14)
    np.testing.assert_allclose(d["momentum"], d0["momentum"], rtol=0,
                               atol=1e-12 * sim.engine.momentum_scale)
    assert d["angular_momentum_error"] < 1e-12
    # measured (dt = 0.005): stick 6.5e-4, 1.7e-2, -4.7e-4; outcome 1.0, 1.06, 1.05 times it
    assert abs(ds["energy_error"]) < 3e-2
    assert abs(d["energy_error"]) <= 1.5 * abs(ds["energy_error"])
    if regime != laws.MERGE:
        assert abs(d["energy_merged"]) > 100 * abs(d["energy_error"] * d0["total_energy"])
    else:
        assert d["energy_merged"] == 0.0


def test_what_the_booking_leaves_of_the_energy_error_is_the_stick_runs_at_every_step():
    """The error left after booking ``ΔW`` is the integrator's: at every step it is the stick
    run's to within a few per cent (the impact resolved with the velocities of the open step
    costs both alike; the error is O(h) with a coefficient that depends on where in its step
    the impact falls), and it falls with the step. Measured, erosion at speed 12: stick
    −1.32e-3, −3.29e-5, 7.63e-5 at dt = 0.01, 0.0025, 0.000625; outcome 1.05 times each."""
    errors = []
    for dt in (0.01, 0.0025, 0.000625):
        stick = _run(piles(12.0, "stick", dt=dt))[2]["energy_error"]
        errors.append(_run(piles(12.0, dt=dt))[2]["energy_error"])
        assert 0.9 < errors[-1] / stick < 1.2
    assert abs(errors[-1]) < abs(errors[0]) / 10


@pytest.mark.parametrize("speed, regime", [(5.0, laws.PARTIAL_ACCRETION), (12.0, laws.EROSION)])
def test_piles_in_a_central_field_book_the_fields_potential_of_the_pieces(speed, regime):
    """Two piles on a circular orbit about a central mass (GM = 200 at radius 20) collide.
    The field takes momentum (not conserved), but its force is central about the origin, so
    the angular momentum about it is kept to round-off, and the debris leaving the field's
    well (a mass share of ``Φ = −10`` each) is booked with the rest of ``ΔW``: the energy
    error stays that of the stick run (measured at dt = 0.005: stick 5.9e-4, 9.6e-4;
    outcome 1.06 times it)."""
    _, _, ds = _run(piles(speed, "stick", GM=200.0))
    sim, d0, d = _run(piles(speed, GM=200.0))
    assert _regimes(sim) == [regime] and d["n_bodies"] > 1
    assert not sim.summary()["momentum_conserved"]
    assert _held_mass(sim) == pytest.approx(14.0, rel=1e-14)
    assert d["angular_momentum_error"] < 1e-12
    assert abs(ds["energy_error"]) < 2e-3
    assert abs(d["energy_error"]) <= 1.5 * abs(ds["energy_error"])
    assert abs(d["energy_merged"]) > 100 * abs(d["energy_error"] * d0["total_energy"])


def test_a_gravitating_body_run_with_fragments_resumes_bit_for_bit(tmp_path):
    """Resumed after the impact, from the checkpoint at the end of a run that stopped on a
    kick (a step of 2⁻⁷ puts the kicks on the checkpoint times exactly)."""
    sc = piles(12.0, GM=200.0, dt=2.0 ** -7, until=0.75)
    sc["output"] = {"every": 0.125, "checkpoint_every": 0.25}
    whole, part, resumed = whole_and_resumed(sc, 0.5, 0.75, tmp_path)
    assert _regimes(part) == [laws.EROSION]  # the checkpoint resumed has the pieces
    rows = checkpoints(tmp_path / "part.h5")
    assert rows[-1]["accumulators"]["energy_merged"] == part.engine.energy_merged != 0.0
    assert rows[0]["accumulators"]["energy_merged"] == 0.0
    _same(whole, resumed)
    dw, dr = whole.diagnostics(), resumed.diagnostics()
    for k in ("energy_merged", "energy_error", "potential_energy", "kinetic_energy"):
        assert dw[k] == dr[k], k


def test_tree_gravity_runs_over_the_padded_rows():
    """Spare rows (mass 0, radius 0, all at the origin) are left out of the tree (its masses
    must be positive, and points at one place have no cells to split them into): the run
    ends with its pieces, its energy booked as with direct summation (θ = 0.5 on 21 spheres,
    more than a leaf holds; measured: −4.59e-4 by both methods)."""
    tree = hsim.Simulation(piles(12.0, method="tree", bystander=True))
    assert np.sum(tree.engine.a.owner < 0) > 0
    assert tree.run(until=1.0) == "completed"
    _, _, direct = _run(piles(12.0, bystander=True))
    d = tree.diagnostics()
    assert _regimes(tree) == [laws.EROSION] and _held_mass(tree) == pytest.approx(21.0, rel=1e-14)
    assert abs(d["energy_error"]) < 2 * abs(direct["energy_error"])


def test_a_free_row_gets_no_acceleration_and_pulls_nothing():
    """Free rows sit at the origin, where the central mass is: the kick terms only ever see
    held rows, and a body's force is the sum over its members of the direct-sum and field
    accelerations of the held spheres alone."""
    from hsim import gravity
    sim = hsim.Simulation(piles(12.0, GM=200.0, until=0.6))
    eng = sim.engine
    seen = []
    terms = eng.kick.terms
    for term in terms:
        for name in ("accelerations", "potential", "max_step"):
            fn = getattr(term, name)

            def spy(pos, mass, t=None, fn=fn):
                seen.append(np.asarray(mass).copy())
                return fn(pos, mass, t)
            setattr(term, name, spy)
    sim.run(until=0.6)
    assert _regimes(sim) == [laws.EROSION]
    assert seen and all(m.min() > 0 for m in seen)
    a = eng.a
    held = a.owner >= 0
    pos, _ = eng._members()
    F, T = eng._body_forces(pos, eng.time)
    x, m = pos[held], eng.sphere_mass[held]
    acc = gravity.accelerations(x, m, G=1.0, method="direct")
    acc -= 200.0 * x / np.linalg.norm(x, axis=1)[:, None] ** 3
    for b in np.flatnonzero(a.alive):
        rows = a.owner[held] == b
        np.testing.assert_allclose(F[b], (m[rows, None] * acc[rows]).sum(axis=0),
                                   rtol=1e-12, atol=1e-12 * np.abs(F).max())
    dead = a.alive == 0
    assert np.all(F[dead] == 0.0) and np.all(T[dead] == 0.0)
