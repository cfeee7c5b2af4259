"""Outcomes in external fields book the fields' potential: a merger moves its members' mass to
their centre of mass, a fragmenting impact places pieces around it and sends debris away, and
the change of ``Σ m Φ`` goes to ``energy_merged`` with self-gravity's (``hsim.outcome.
potential_change``), so the energy books do not jump at an outcome."""
import math

import numpy as np
import pytest

import hsim
from hsim import outcome as outcomes
from hsim.engine.protocol import HOLD

GM = 4 * math.pi ** 2  # AU³/yr²: one solar mass


def swarm(collisions, gravity=True, e_rms=0.004):
    """60 planetesimals of 1e-7 solar masses at 1 AU about the Sun, radii enlarged 40 times."""
    sc = {"dimension": 3,
          "particles": {"generate": {"kind": "planetesimal_disk", "n": 60, "a_min": 0.99,
                                     "a_max": 1.01, "total_mass": 6e-6, "bulk_density": 3e6,
                                     "e_rms": e_rms, "radius_factor": 40, "seed": 2}},
          "fields": [{"kind": "central_mass", "GM": GM}],
          "collisions": collisions, "run": {"until": 3.0}}
    if gravity:
        sc["gravity"] = {"G": GM, "method": "direct", "dt": 0.005}
    return sc


def books(engine, t):
    """``(K + W + dissipated + merged − field work, Σ m Φ of the fields)`` at ``t``, with the
    velocities as the outcome reads them: inside a kick step, the kicked ones synchronised by
    the fields' share ``a_f(x) (t − t₀ − h/2)`` (without self-gravity these are the
    diagnostics' own; self-gravity's share the outcome leaves out), so that only the booking
    can make the books jump at an outcome."""
    s, kick = engine.system, engine.kick
    pos = engine.synchronised(t)[0]
    vel = np.array(s.vel)
    if kick.open:
        for f in kick.fields:
            vel += f.accelerations(pos, s.mass, t) * (0.5 * kick.step - (kick.next_kick - t))
    d = engine.diagnostics(t=t)
    q = engine.resolver.inertia_factor
    e = (0.5 * float(np.sum(s.mass * np.sum(vel ** 2, axis=1)))
         + 0.5 * float(np.sum(q * s.mass * s.rad ** 2 * np.sum(s.spin ** 2, axis=1)))
         + kick.potential_energy(pos, s.mass, t)
         + d["energy_dissipated"] + d["energy_merged"] - d.get("field_work", 0.0))
    return e, sum(f.potential(pos, s.mass, t) for f in kick.fields)


def jumps(sc, monkeypatch):
    """The run's summary, and per outcome the jump of the books and the change of the fields'
    ``Σ m Φ`` (over all rows, before and after)."""
    rows = []
    apply = outcomes.apply

    def recording(engine, outcome):
        engine.sync(outcome.time, HOLD)
        e0, f0 = books(engine, outcome.time)
        apply(engine, outcome)
        e1, f1 = books(engine, outcome.time)
        rows.append((e1 - e0, f1 - f0))

    monkeypatch.setattr(outcomes, "apply", recording)
    sim = hsim.Simulation(sc)
    sim.run(until=sc["run"]["until"])
    return sim, sim.summary(), np.array(rows)


SCENES = {
    # five mergers in the first orbits: the fields' term is second order in the members'
    # separation (the centre of mass is kept), ~6e-8 of |E|
    "merge": (swarm({"model": "merge"}), 3),
    # a hotter swarm: a super-catastrophic impact whose debris leaves the central potential
    "leinhardt_stewart": (swarm({"model": "outcome", "law": "leinhardt_stewart",
                                 "min_fragment_mass": 1e-8}, e_rms=0.03), 1),
    # no self-gravity, the central field only: every contact fragments, with debris
    "threshold": (swarm({"model": "outcome", "law": "threshold", "q_bounce": 0.0,
                         "q_crater": 1e-12, "q_fragment": 2e-12, "min_fragment_mass": 1e-8,
                         "ejection_speed": 0.05}, gravity=False), 3),
}


@pytest.mark.parametrize("name", list(SCENES))
def test_the_books_do_not_jump_at_an_outcome_in_a_central_field(name, monkeypatch):
    """Across each outcome the books change by round-off (measured ≤ 1.5e-15 |E₀| in all; the
    code that booked self-gravity alone jumped by the fields' change, from 6e-8 |E₀| summed over
    the mergers to 0.2 |E₀| for the threshold law's debris), while that change is at least 1e5
    times the tolerance."""
    sc, least = SCENES[name]
    sim, summary, rows = jumps(sc, monkeypatch)
    e0 = abs(summary["energy_initial"])
    assert len(rows) >= least
    assert np.sum(np.abs(rows[:, 1])) >= 1e-8 * e0
    assert np.sum(np.abs(rows[:, 0])) <= 1e-13 * e0


def test_a_fragmenting_swarm_keeps_the_energy_error_of_a_bouncing_one(monkeypatch):
    """Without self-gravity the books are the diagnostics' own: the fragmenting swarm ends with
    the energy error of the same swarm whose contacts all bounce (the integrator's; measured
    -1.6e-9 against -6.3e-8), where booking self-gravity alone left 0.2 (the debris' potential)
    and reading the kicked velocities unsynchronised 3.6e-6 (the debris' kinetic energy)."""
    sc, _ = SCENES["threshold"]
    bounce = swarm(dict(sc["collisions"], q_crater=1e9, q_fragment=2e9), gravity=False)
    _, s_bounce, rows_bounce = jumps(bounce, monkeypatch)
    sim, s_frag, rows = jumps(sc, monkeypatch)
    assert len(rows_bounce) >= 3 and len(rows) >= 3 and s_frag["debris_mass"] > 0
    assert s_bounce["outcomes"] == s_bounce["bounces"]
    assert abs(s_frag["energy_error"]) <= 2 * abs(s_bounce["energy_error"])


def tidal_cloud(collisions):
    """200 spheres of a hot cloud near the origin of the frame falling with it about a point
    mass on a circular path (the tidal field, time dependent: its work is booked as
    ``field_work``)."""
    return {"dimension": 3, "box": {"kind": "open"},
            "particles": {"generate": {"kind": "uniform_sphere", "n": 200,
                                       "packing_fraction": 0.05, "temperature": 1.0,
                                       "seed": 1}, "radius": 0.05, "mass": 1.0},
            "fields": [{"kind": "point_mass", "GM": 1e4,
                        "path": {"kind": "circular", "radius": 10.0}}],
            "collisions": collisions, "run": {"until": 0.3}}


def test_mergers_in_a_tidal_field_keep_the_field_work_and_the_energy_error(monkeypatch):
    """A merger inside a kick step keeps the work of the field so far (it is taken at the rows
    then, and the merger takes no time): the books do not jump (measured 1.3e-14 |E₀| summed
    over 71 mergers; 7.8e-5 when the work followed the new rows, 5e-3 booking no field at all),
    and the run ends with the energy error of the same cloud bouncing elastically (measured
    -2.6e-4 against -8.0e-4: the integrator's)."""
    _, s_merge, rows = jumps(tidal_cloud({"model": "merge", "merge": "always"}), monkeypatch)
    _, s_elastic, _ = jumps(tidal_cloud({"model": "elastic"}), monkeypatch)
    e0 = abs(s_merge["energy_initial"])
    assert len(rows) >= 50 and s_merge["field_work"] != 0.0
    assert np.sum(np.abs(rows[:, 1])) >= 1e-3 * e0
    assert np.sum(np.abs(rows[:, 0])) <= 1e-12 * e0
    assert abs(s_merge["energy_error"]) <= 2 * abs(s_elastic["energy_error"])
