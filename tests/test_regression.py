"""Behaviour pinned bit for bit: the final states of a fixed set of scenes.

``tests/data/regression.json`` was recorded by ``python tests/regression_scenes.py`` with
hsim 0.1.0. The scenes span 1D/2D/3D (one above the size from which the fast engine sorts its rows), open/periodic/walls, elastic, restitution, rough, merge,
stick, aggregate_bounce, gravity (tree and direct), the TC rule and a detected collapse. A change
of layout or driver changes none of these hashes; a change of physics or round-off does, and then
the file is recorded again and the reason given in CHANGELOG.md.

The checkpoints ``tests/data/checkpoint_v0_*.h5`` were written by the same version at half of each
run; resuming from them must continue the history of the run that stopped there.
"""
import json
from pathlib import Path

import pytest

import hsim
from regression_scenes import RESUMED, SCENES, checkpoint_path, fingerprint, scene

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = json.loads((ROOT / "tests/data/regression.json").read_text())


@pytest.mark.parametrize("name", sorted(SCENES))
def test_final_state_is_unchanged(name):
    sim = hsim.Simulation(scene(name))
    sim.run(until=SCENES[name][1])
    assert fingerprint(sim) == GOLDEN["final"][name]


@pytest.mark.parametrize("name", RESUMED)
def test_checkpoint_of_format_1_resumes_the_same_history(name):
    sim = hsim.Simulation.from_checkpoint(ROOT / checkpoint_path(name))
    sim.run(until=SCENES[name][1])
    assert fingerprint(sim) == GOLDEN["resumed"][name]
