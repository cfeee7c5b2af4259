"""The fixed scenes whose final states pin hsim's behaviour (``tests/test_regression.py``).

Each scene covers one corner of the physics (dimension, boundary, collision model, gravity,
collapse handling). :func:`fingerprint` reduces a finished run to a hash of its final state by
particle id and its event counts, so that a refactor that changes no physics changes no hash.
"""
import hashlib

import numpy as np


def _gas(dim, n, phi, box="periodic", seed=3, **extra):
    return {"dimension": dim, "box": {"kind": box, **extra.pop("box_extra", {})},
            "particles": {"generate": {"kind": "random_gas", "n": n, "packing_fraction": phi,
                                       "temperature": 1.0, "seed": seed},
                          "radius": 0.5, "mass": 1.0}, **extra}


def _cloud(n, phi, radius, mass, seed=1, **extra):
    return {"dimension": 3, "box": {"kind": "open"},
            "particles": {"generate": {"kind": "uniform_sphere", "n": n, "packing_fraction": phi,
                                       "temperature": 0.0, "seed": seed},
                          "radius": radius, "mass": mass}, **extra}


THREE_BALLS = {"dimension": 1, "box": {"kind": "open"},
               "particles": {"position": [[0.0], [2.0], [4.3]], "velocity": [[0.9], [-0.1], [-0.8]],
                             "radius": 0.5, "mass": 1.0}}

# name -> (scene mapping, run until)
SCENES = {
    "1d_open_restitution": (dict(THREE_BALLS, collisions={"model": "restitution", "e": 0.5}), 10.0),
    "1d_collapse_stop": (dict(THREE_BALLS, collisions={"model": "restitution", "e": 0.05}), 10.0),
    "1d_walls_elastic": (_gas(1, 40, 0.3, box="walls", collisions={"model": "elastic"}), 20.0),
    "2d_periodic_restitution": (_gas(2, 400, 0.2, collisions={"model": "restitution", "e": 0.9}),
                                5.0),
    "2d_periodic_restitution_reference": (
        _gas(2, 100, 0.2, engine="reference", collisions={"model": "restitution", "e": 0.9}), 3.0),
    "2d_walls_rough": (_gas(2, 200, 0.25, box="walls", box_extra={"e": 0.8},
                            collisions={"model": "rough", "e": 0.9, "beta": 0.5}), 4.0),
    "3d_periodic_elastic": (_gas(3, 500, 0.3, collisions={"model": "elastic"}), 3.0),
    "3d_periodic_elastic_sorted": (_gas(3, 6000, 0.4, collisions={"model": "elastic"}), 0.5),
    "3d_walls_restitution": (_gas(3, 300, 0.2, box="walls", box_extra={"e": 0.9},
                                  collisions={"model": "restitution", "e": 0.8}), 3.0),
    "3d_periodic_rough": (_gas(3, 300, 0.25, collisions={"model": "rough", "e": 0.8, "e_t": 0.2}),
                          3.0),
    "3d_periodic_tc": (_gas(3, 300, 0.3, collisions={"model": "restitution", "e": 0.3},
                            collapse={"action": "tc", "tc": 1e-3}), 3.0),
    "3d_merge_gravity_direct": (_cloud(300, 0.05, 0.03, 1 / 300, seed=2,
                                       collisions={"model": "merge", "e": 0.5},
                                       gravity={"G": 1.0, "method": "direct", "dt": 0.01}), 0.6),
    "2d_periodic_merge_always": (_gas(2, 200, 0.3, collisions={"model": "merge", "merge": "always"}),
                                 2.0),
    "3d_gravity_tree_tc": (_cloud(400, 0.05, 0.03, 1 / 400,
                                  collisions={"model": "restitution", "e": 0.5},
                                  collapse={"action": "tc", "tc": 1e-4},
                                  gravity={"G": 1.0, "method": "tree", "theta": 0.5, "dt": 0.01}),
                           0.8),
    "3d_periodic_stick": (_gas(3, 300, 0.004, collisions={"model": "stick"}), 20.0),
    "2d_periodic_aggregate_bounce": (_gas(2, 200, 0.1, collisions={"model": "aggregate_bounce",
                                                                   "e": 0.7, "e_t": 0.3}), 5.0),
    "3d_stick_gravity_direct": (_cloud(150, 0.05, 0.05, 1 / 150, seed=4,
                                       collisions={"model": "stick"},
                                       gravity={"G": 1.0, "method": "direct", "dt": 0.02}), 1.0),
}


def scene(name):
    """The scene mapping ``name`` of :data:`SCENES`, with its ``run`` section."""
    mapping, until = SCENES[name]
    return dict(mapping, run={"until": until})


def fingerprint(sim):
    """``{sha256, collisions, events}`` of a run now: the hash covers the positions and
    velocities of the particles left, in id order, bit for bit."""
    st = sim.state
    order = np.argsort(st["id"], kind="stable") if "id" in st else slice(None)
    h = hashlib.sha256()
    for key in ("position", "velocity"):
        h.update(np.ascontiguousarray(np.asarray(st[key], dtype=np.float64)[order]).tobytes())
    s = sim.summary()
    return {"sha256": h.hexdigest(), "collisions": int(s["collisions"]), "events": int(s["events"]),
            "status": s["status"]}


RESUMED = ("3d_periodic_rough", "3d_merge_gravity_direct", "3d_periodic_stick", "2d_walls_rough",
           "3d_gravity_tree_tc")  # scenes with a checkpoint file of format 1 in tests/data


def checkpoint_path(name):
    """The checkpoint of scene ``name`` at half its run, written by hsim 0.1.0."""
    return f"tests/data/checkpoint_v0_{name}.h5"


def record(path="tests/data/regression.json"):
    """Run every scene and write the fingerprints: ``final`` for one ``run(until)``, ``resumed``
    for the run resumed from its format-1 checkpoint at half time (:func:`checkpoint_path`, run
    from the repository root). Version 0.1.0, which wrote those files, synchronised every
    particle at a checkpoint, so the history they continue was that of ``run(until/2)`` then
    ``run(until)``; the rigid-body engine now ends a run without a sync, and its
    ``run(until/2); run(until)`` is the one ``run(until)``."""
    import json

    import hsim
    out = {"final": {}, "resumed": {}}
    for name in SCENES:
        sim = hsim.Simulation(scene(name))
        sim.run(until=SCENES[name][1])
        out["final"][name] = fingerprint(sim)
    for name in RESUMED:
        sim = hsim.Simulation.from_checkpoint(checkpoint_path(name))
        sim.run(until=SCENES[name][1])
        out["resumed"][name] = fingerprint(sim)
    with open(path, "w") as f:
        json.dump(out, f, indent=1, sort_keys=True)


if __name__ == "__main__":
    record()
