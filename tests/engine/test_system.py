"""The open box's bulk-flow skin (:func:`hsim.engine.system.bulk_skin_factor`): chosen only when
the particles move together, sized for about ten neighbours, and blind to the collisions."""
import numpy as np

import hsim
from hsim.engine.system import OPEN_SKIN, System, bulk_skin_factor


def _lattice(m, a):
    g = np.arange(m) * a
    return np.array(np.meshgrid(g, g, g, indexing="ij")).reshape(3, -1).T.copy()


def test_no_bulk_flow_keeps_the_open_skin():
    """A gas in random motion (speed over spread about 0.7) or at rest is no bulk flow."""
    rng = np.random.default_rng(1)
    x = _lattice(5, 3.0)
    rad = np.full(len(x), 0.5)
    assert bulk_skin_factor(x, rng.normal(size=x.shape), rad) == 0.0
    assert bulk_skin_factor(x, np.zeros_like(x), rad) == 0.0
    s = System.from_particles(3, "open", None, x, np.zeros_like(x), rad, np.ones(len(x)))
    assert np.allclose(s.skin, OPEN_SKIN * rad) and s.lead == 0.0


def test_bulk_flow_skin_reaches_the_tenth_neighbour():
    """On a cubic lattice of spacing a the tenth-nearest site is at a√2 (6 at a, 12 at a√2), so
    the shell 2R(1 + f) reaches it at f = a√2/(2R) − 1; a uniform drift of any direction and
    a small random spread make it a bulk flow."""
    rng = np.random.default_rng(2)
    a, r = 3.0, 0.5
    x = _lattice(6, a)
    v = np.array([30.0, -20.0, 5.0]) + 0.1 * rng.normal(size=x.shape)
    f = bulk_skin_factor(x, v, np.full(len(x), r))
    assert abs(f - (a * np.sqrt(2) / (2 * r) - 1)) < 1e-12
    s = System.from_particles(3, "open", None, x, v, np.full(len(x), r), np.ones(len(x)))
    assert np.allclose(s.skin, f * r) and s.lead > 0.0


def _flight_scene(boost):
    """64 spheres near the sites of a lattice of spacing 5 R, thermal speeds plus ``boost``."""
    rng = np.random.default_rng(3)
    x = _lattice(4, 2.5) + 0.2 * rng.random((64, 3))
    v = rng.normal(size=x.shape) + boost
    return {"dimension": 3, "box": {"kind": "open"},
            "particles": {"position": x.tolist(), "velocity": v.tolist(), "radius": 0.5,
                          "mass": 1.0},
            "run": {"until": 3.0}}


def _flight(boost):
    sim = hsim.Simulation(_flight_scene(boost))
    sim.run(until=3.0)
    return sim


def test_a_boosted_gas_collides_as_at_rest_with_fewer_refreshes():
    """Galilean invariance: the same gas in flight at 40 times its thermal speed has the same
    collisions (none missed, none overlapping) while its skin, sized for the flow, saves
    refreshes."""
    rest, moving = _flight(0.0), _flight(np.array([40.0, 0.0, 0.0]))
    assert moving.engine.system.bulk_skin > OPEN_SKIN and rest.engine.system.bulk_skin == 0.0
    a, b = rest.summary(), moving.summary()
    assert a["collisions"] == b["collisions"] > 0
    assert b["max_overlap"] == 0.0
    # at the open skin 40 times the flight would take about 40 times the refreshes
    assert b["refreshes"] < 10 * a["refreshes"]
    dv = np.asarray(moving.state["velocity"]) - [40.0, 0.0, 0.0]
    assert np.allclose(dv, rest.state["velocity"], rtol=0, atol=1e-9)


def test_a_resumed_flight_keeps_its_skin_and_its_bits(tmp_path):
    """The skin is chosen from the state at the start; a checkpoint keeps it, so the resumed run
    does not choose afresh from its own (different) state and ends in the uninterrupted run's
    bits."""
    from hsim.io import save_checkpoint
    boost = np.array([40.0, 0.0, 0.0])
    half = hsim.Simulation(_flight_scene(boost))
    half.run(until=1.5)
    whole = hsim.Simulation(_flight_scene(boost))
    whole.run(until=1.5)  # stopped where the other is checkpointed, as a run with output is
    whole.run(until=3.0)
    s = half.engine.system
    kept = s.bulk_skin
    assert bulk_skin_factor(s.positions_at(half.time - half.engine.loop.origin), s.vel,
                            s.rad) != kept
    save_checkpoint(tmp_path / "half.ckpt", half.checkpoint())
    resumed = hsim.Simulation.from_checkpoint(tmp_path / "half.ckpt")
    assert resumed.engine.system.bulk_skin == kept
    resumed.run(until=3.0)
    for key in ("position", "velocity"):
        np.testing.assert_array_equal(whole.state[key], resumed.state[key], err_msg=key)
