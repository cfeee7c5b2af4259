"""Shared scene builders for the physics tests (fixtures only; nothing here runs a simulation)."""
from pathlib import Path

import pytest

from hsim.generate import random_gas

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def collisions(model, e=0.8):
    """The ``collisions`` section: ``"elastic"`` or ``"restitution"`` (with ``e``)."""
    return {"model": "elastic"} if model == "elastic" else {"model": "restitution", "e": e}


def gas_scene(dim, box, model="elastic", n=40, seed=1, phi=0.3, e=0.8, **sections):
    """A generated gas (periodic or walls), or for ``box="open"`` a converging open cluster.

    The open cluster starts on the jiggled lattice of a periodic gas with its thermal velocities
    plus an inward flow ``−0.5 (x − centre)``, so that it collides for a while, then flies apart.
    """
    if box == "open":
        x, v, size = random_gas(n, phi, 1.0, 0.5, 1.0, dim, "periodic", seed=seed)
        v = v - 0.5 * (x - size / 2)
        particles = {"position": x.tolist(), "velocity": v.tolist(), "radius": 0.5, "mass": 1.0}
    else:
        particles = {"generate": {"n": n, "packing_fraction": phi, "temperature": 1.0,
                                  "seed": seed}, "radius": 0.5, "mass": 1.0}
    scene = {"dimension": dim, "box": {"kind": box}, "particles": particles,
             "collisions": collisions(model, e), "run": {"until": 1000.0}}
    scene.update(sections)
    return scene


@pytest.fixture
def make_gas():
    """``make_gas(dim, box, model="elastic", n=40, seed=1, ...)``: see :func:`gas_scene`."""
    return gas_scene


@pytest.fixture(scope="session")
def configs():
    """The repository's ``configs/`` directory."""
    return CONFIGS

