"""Scenes made of parts: ``particles`` as a list of groups (hsim.scene).

Each group is explicit, generated or read from a file, with its own radius, mass, ``offset``,
``bulk_velocity``, ``spin`` and ``body``; the groups are concatenated in order and checked
together (overlaps across groups, walls, periodic wrapping).
"""
import copy
import hashlib
import sys
import types

import numpy as np
import pytest
import yaml

from hsim.errors import SceneError
from hsim.scene import active_components, build_particles, load_scene
from hsim.scene import __doc__ as SCENE_DOC

ONE_3D = {"position": [[0.0, 0.0, 0.0]], "velocity": [[0.0, 0.0, 0.0]], "radius": 1.0}
PAIR_2D = {"position": [[0.0, 0.0], [3.0, 0.0]], "velocity": [[1.0, 0.0], [0.0, 1.0]]}


def scene(groups, dimension=2, collisions=None, **sections):
    data = {"dimension": dimension, "particles": groups, "run": {"until": 1.0}, **sections}
    if collisions is not None:
        data["collisions"] = collisions
    return data


def built(data, overrides=()):
    return build_particles(load_scene(data, overrides))


def rejection(data, overrides=()) -> SceneError:
    with pytest.raises(SceneError) as info:
        built(data, overrides)
    err = info.value
    assert str(err).startswith(f"{err.path}: got ") and str(err).endswith(
        f"; expected {err.expected}")
    return err


ROUGH = {"model": "rough", "e": 0.9, "beta": 0.5}
STICK = {"model": "stick"}


# --- concatenation, offsets, bulk velocities ----------------------------------------------


def test_groups_are_concatenated_in_order_with_their_own_radius_and_mass():
    data = built(scene([
        {"position": [[0.0, 0.0], [2.0, 0.0]], "velocity": [[1.0, 0.0], [0.0, 0.0]],
         "radius": [0.5, 0.6], "mass": 2.0},
        {"position": [[10.0, 0.0]], "velocity": [[-1.0, 0.5]], "radius": 1.0},
    ]))
    assert data.n == 3
    assert data.position.tolist() == [[0.0, 0.0], [2.0, 0.0], [10.0, 0.0]]
    assert data.velocity.tolist() == [[1.0, 0.0], [0.0, 0.0], [-1.0, 0.5]]
    assert data.radius.tolist() == [0.5, 0.6, 1.0]
    assert data.mass.tolist() == [2.0, 2.0, 1.0]  # the second group takes the default mass
    assert data.position.flags.c_contiguous and data.velocity.flags.c_contiguous
    assert data.spin is None and data.body is None


def test_offset_and_bulk_velocity_move_only_their_group():
    data = built(scene([PAIR_2D, dict(PAIR_2D, offset=[0.0, 5.0], bulk_velocity=[-2.0, 0.5])]))
    assert data.position[2:].tolist() == [[0.0, 5.0], [3.0, 5.0]]
    assert data.velocity[2:].tolist() == [[-1.0, 0.5], [-2.0, 1.5]]
    assert data.position[:2].tolist() == PAIR_2D["position"]


def test_a_generated_cloud_with_an_impactor_beside_it():
    """The documented example (module docstring): a cold cloud plus one incoming body."""
    cloud = {"generate": {"kind": "uniform_sphere", "n": 500, "packing_fraction": 0.4,
                          "temperature": 0.0}}
    impactor = dict(ONE_3D, offset=[20.0, 0.0, 0.0], bulk_velocity=[-1.0, 0.0, 0.0],
                    spin=[0.0, 0.0, 0.5], body=1)
    data = built(scene([cloud, impactor], 3, STICK))
    alone = built(scene(cloud, 3))
    np.testing.assert_array_equal(data.position[:500], alone.position)
    np.testing.assert_array_equal(data.velocity[:500], alone.velocity)
    assert data.position[500].tolist() == [20.0, 0.0, 0.0]
    assert data.velocity[500].tolist() == [-1.0, 0.0, 0.0]  # a lone sphere's x - x_cm is 0
    assert data.body[500] == 1 and len(set(data.body.tolist())) == 501
    assert "particles:\n      - generate:" in SCENE_DOC  # the docstring shows this scene


def test_a_group_from_a_file_takes_offset_bulk_velocity_and_spins(monkeypatch):
    frame = {"position": np.array([[1.0, 1.0], [3.0, 1.0]]), "velocity": np.zeros((2, 2)),
             "radius": np.array([0.5, 0.7]), "mass": np.array([1.0, 2.0])}
    fake = types.ModuleType("hsim.io.h5md")
    fake.read_last_frame = lambda path: frame
    monkeypatch.setitem(sys.modules, "hsim.io.h5md", fake)
    data = built(scene([PAIR_2D, {"from": "old.h5", "offset": [0.0, 10.0],
                                  "bulk_velocity": [0.0, -1.0], "spin": [1.0, 2.0]}],
                       collisions=ROUGH))
    assert data.position[2:].tolist() == [[1.0, 11.0], [3.0, 11.0]]
    assert data.velocity[2:].tolist() == [[0.0, -1.0], [0.0, -1.0]]
    assert data.radius.tolist() == [0.5, 0.5, 0.5, 0.7]
    assert data.spin[:, 2].tolist() == [0.0, 0.0, 1.0, 2.0]
    err = rejection(scene([PAIR_2D, {"from": "old.h5", "spin": [1.0, 2.0, 3.0]}],
                          collisions=ROUGH))
    assert err.path == "particles[1].spin" and "2 of them, got 3" in err.expected


def test_periodic_groups_are_wrapped_and_walls_hold_every_group():
    box = {"kind": "periodic", "size": [10.0, 10.0]}
    data = built(scene([PAIR_2D, dict(PAIR_2D, offset=[-2.0, 5.0])], box=box))
    assert data.position[2:].tolist() == [[8.0, 5.0], [1.0, 5.0]]
    walls = {"kind": "walls", "size": [10.0, 10.0]}
    err = rejection(scene([dict(PAIR_2D, offset=[1.0, 1.0]), dict(PAIR_2D, offset=[7.0, 5.0])],
                          box=walls))
    assert err.path == "particles[1].position[1]" and err.value == [10.0, 5.0]
    assert "inside the walls" in err.expected


# --- the single group is what it always was -------------------------------------------------

# Digests (sha256 of position, velocity, radius and mass bytes, first 16 hex digits) of
# build_particles for these scenes, computed with the single-mapping schema before groups
# existed; the generators must keep reproducing them bit for bit.
GENERATED = {
    "gas2d_periodic": ({"dimension": 2, "box": {"kind": "periodic"},
                        "particles": {"generate": {"n": 300, "packing_fraction": 0.3,
                                                   "temperature": 1.0, "seed": 3}},
                        "run": {"until": 1.0}}, "b6cbc00bc7894c37"),
    "gas3d_walls": ({"dimension": 3, "box": {"kind": "walls"},
                     "particles": {"generate": {"n": 200, "packing_fraction": 0.2,
                                                "temperature": 2.0, "seed": 1, "melt": 2},
                                   "radius": 0.5, "mass": 2.0},
                     "collisions": {"model": "restitution", "e": 0.9}, "run": {"until": 1.0}},
                    "055a1b50490129c1"),
    "cloud3d": ({"dimension": 3,
                 "particles": {"generate": {"kind": "uniform_sphere", "n": 400,
                                            "packing_fraction": 0.4, "temperature": 0.0,
                                            "seed": 5}},
                 "gravity": {"dt": 0.01}, "run": {"until": 1.0}}, "babac31ea38e41ab"),
}


def digest(data):
    h = hashlib.sha256()
    for array in (data.position, data.velocity, data.radius, data.mass):
        h.update(np.ascontiguousarray(array).tobytes())
    return h.hexdigest()[:16]


@pytest.mark.parametrize("name", sorted(GENERATED))
def test_a_single_group_is_bit_for_bit_todays_state_as_a_mapping_or_a_list_of_one(name):
    data, expected = GENERATED[name]
    single = built(data)
    assert digest(single) == expected
    assert single.spin is None and single.body is None
    listed = built(dict(data, particles=[data["particles"]]))
    assert digest(listed) == expected and listed.spin is None and listed.body is None
    np.testing.assert_array_equal(listed.box_size, single.box_size)


def test_a_list_round_trips_and_a_mapping_stays_a_mapping():
    two = load_scene(scene([PAIR_2D, dict(PAIR_2D, offset=[0.0, 5.0])]))
    assert isinstance(two.to_dict()["particles"], list)
    assert load_scene(two.to_dict()) == two
    assert load_scene(yaml.safe_load(two.to_yaml())) == two
    one = load_scene(scene(PAIR_2D))
    assert isinstance(one.to_dict()["particles"], dict) and len(one.groups) == 1
    assert one.group_key(0) == "particles" and two.group_key(1) == "particles[1]"


# --- spins ----------------------------------------------------------------------------------


def test_one_spin_for_a_3d_group_and_one_per_particle():
    three = {"position": [[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]], "velocity": [[0.0] * 3] * 2}
    data = built(scene([dict(three, spin=[0.0, 0.0, 2.0]),
                        dict(three, offset=[0.0, 5.0, 0.0], spin=[[1.0, 2.0, 3.0], [4, 5, 6]]),
                        dict(three, offset=[0.0, 10.0, 0.0])], 3, ROUGH))
    assert data.spin.shape == (6, 3) and data.spin.dtype == np.float64
    assert data.spin.tolist() == [[0, 0, 2], [0, 0, 2], [1, 2, 3], [4, 5, 6], [0, 0, 0], [0, 0, 0]]
    assert data.velocity.tolist() == [[0.0] * 3] * 6  # spheres without a body only spin


def test_a_2d_spin_is_a_number_about_z_or_one_per_particle():
    data = built(scene([dict(PAIR_2D, spin=1.5), dict(PAIR_2D, offset=[0, 5], spin=[2, -3])],
                       collisions=ROUGH))
    assert data.spin.tolist() == [[0, 0, 1.5], [0, 0, 1.5], [0, 0, 2], [0, 0, -3]]
    single = built(scene(dict(PAIR_2D, spin=0.25), collisions=ROUGH))
    assert single.spin[:, 2].tolist() == [0.25, 0.25] and not single.spin[:, :2].any()


@pytest.mark.parametrize("collisions", [
    ROUGH, {"model": "merge", "merge": "always"}, STICK, {"model": "aggregate_bounce", "e": 0.5},
    {"model": "user", "kernel": "tests.user_kernels:counting_restitution"}])
def test_spins_are_accepted_by_the_models_that_use_them(collisions):
    data = built(scene(dict(PAIR_2D, spin=1.0), collisions=collisions))
    assert data.spin[:, 2].tolist() == [1.0, 1.0]


@pytest.mark.parametrize("collisions", [None, {"model": "elastic"},
                                        {"model": "restitution", "e": 0.5}])
def test_spins_are_refused_where_they_would_be_ignored(collisions):
    err = rejection(scene([PAIR_2D, dict(PAIR_2D, offset=[0, 5], spin=1.0)],
                          collisions=collisions))
    assert err.path == "particles[1].spin" and err.value == 1.0
    model = (collisions or {"model": "elastic"})["model"]
    assert f"no spin for collisions.model {model}" in err.expected
    assert "rough, merge, stick, aggregate_bounce or user" in err.expected


# --- bodies ---------------------------------------------------------------------------------


def test_body_ids_and_fresh_ids_for_particles_without_one():
    data = built(scene([PAIR_2D, dict(PAIR_2D, offset=[0, 5], body=7),
                        dict(PAIR_2D, offset=[0, 10], body=2)], collisions=STICK))
    assert data.body.dtype == np.int64
    assert data.body.tolist() == [8, 9, 7, 7, 2, 2]  # fresh ids above every given id
    assert built(scene([PAIR_2D, dict(PAIR_2D, offset=[0, 5])], collisions=STICK)).body is None


def test_members_of_one_body_may_overlap_but_other_spheres_may_not():
    dumbbell = {"position": [[0.0, 0.0], [0.8, 0.0]], "velocity": [[0.0, 0.0]] * 2}
    data = built(scene([dict(dumbbell, body=0), dict(dumbbell, offset=[5.0, 0.0], body=1)],
                       collisions=STICK))
    assert data.body.tolist() == [0, 0, 1, 1]
    err = rejection(scene([dict(dumbbell, body=0), dict(dumbbell, offset=[1.5, 0.0], body=1)],
                          collisions=STICK))
    assert err.path == "particles[1].position[0]" and "particles[0] particle 1" in err.expected
    err = rejection(scene(dumbbell, collisions=STICK))  # no body: an ordinary overlap
    assert err.path == "particles.position[0]" and "overlaps sphere 1" in err.expected


@pytest.mark.parametrize("dimension", [2, 3])
def test_a_spinning_body_turns_rigidly_about_its_centre_of_mass(dimension):
    """Members get v + ω × (x − x_cm) and spin ω, so the body's momentum is M v and its
    angular momentum Σ m r × v + Σ q m R² ω is I ω (docs/theory.md §6)."""
    rng = np.random.default_rng(4)
    position = (np.arange(5)[:, None] * np.eye(dimension)[0] * 1.1 + rng.uniform(
        -0.04, 0.04, (5, dimension))).tolist()
    mass = [1.0, 2.0, 1.5, 3.0, 0.5]
    omega = [0.3, -0.2, 1.25] if dimension == 3 else 1.25
    bulk = [0.5, -1.0, 0.25][:dimension]
    group = {"position": position, "velocity": [[0.0] * dimension] * 5, "mass": mass,
             "radius": 0.5, "bulk_velocity": bulk, "spin": omega, "body": 3}
    data = built(scene(group, dimension, STICK))
    m = np.array(mass)
    x = np.zeros((5, 3))
    v = np.zeros((5, 3))
    x[:, :dimension], v[:, :dimension] = data.position, data.velocity
    r = x - (m[:, None] * x).sum(axis=0) / m.sum()
    w = np.array(omega if dimension == 3 else [0.0, 0.0, omega])
    np.testing.assert_allclose((m[:, None] * v).sum(axis=0)[:dimension] / m.sum(), bulk,
                               atol=1e-14)
    q = 0.4 if dimension == 3 else 0.5
    inertia = sum(mi * (ri @ ri * np.eye(3) - np.outer(ri, ri)) for mi, ri in zip(m, r)) \
        + q * m.sum() * 0.25 * np.eye(3)
    angular = (m[:, None] * np.cross(r, v)).sum(axis=0) + q * 0.25 * (m[:, None] * data.spin).sum(0)
    if dimension == 2:
        np.testing.assert_allclose(angular[2], inertia[2, 2] * w[2], rtol=1e-13)
    else:
        np.testing.assert_allclose(angular, inertia @ w, rtol=1e-13, atol=1e-13)
    assert np.all(data.spin == w)


# --- errors for every new key ---------------------------------------------------------------

TWO = [PAIR_2D, dict(PAIR_2D, offset=[0.0, 5.0])]


def second(**changes):
    groups = copy.deepcopy(TWO)
    groups[1].update(changes)
    return groups


# (id, groups, dimension, collisions, path, value, words of the expectation)
BAD_GROUPS = [
    ("offset of the wrong length", second(offset=[1.0]), 2, None, "particles[1].offset", [1.0],
     "a list of 2 numbers (dimension: 2)"),
    ("offset not a list", second(offset="up"), 2, None, "particles[1].offset", "up",
     "added to every position of the group"),
    ("offset item not a number", second(offset=[1.0, "x"]), 2, None, "particles[1].offset[1]",
     "x", "a number"),
    ("offset NaN", second(offset=[float("nan"), 0.0]), 2, None, "particles[1].offset[0]", "nan",
     "finite"),
    ("bulk velocity of the wrong length", second(bulk_velocity=[1.0, 2.0, 3.0]), 2, None,
     "particles[1].bulk_velocity", [1.0, 2.0, 3.0], "a list of 2 numbers (dimension: 2)"),
    ("bulk velocity not a list", second(bulk_velocity=1.0), 2, None,
     "particles[1].bulk_velocity", 1.0, "added to every velocity of the group"),
    ("bulk velocity too fast", second(bulk_velocity=[1e200, 0.0]), 2, None,
     "particles[1].velocity[0]", [1e200, 0.0], "components of magnitude at most 1e+150"),
    ("offset too far", second(offset=[1e14, 0.0]), 2, None, "particles[1].position[0]",
     [1e14, 0.0], "coordinates within 1e+12 diameters"),
    ("spin in 1D", [{"position": [[0.0]], "velocity": [[0.0]], "spin": 1.0}], 1, None,
     "particles[0].spin", 1.0, "no spin in 1D"),
    ("a 3D spin as a number", [dict(ONE_3D, spin=1.0)], 3, ROUGH, "particles[0].spin", 1.0,
     "a 3-vector [wx, wy, wz] in 3D"),
    ("a 3D spin of 2 numbers", [dict(ONE_3D, spin=[1.0, 2.0])], 3, ROUGH, "particles[0].spin",
     [1.0, 2.0], "a 3-vector [wx, wy, wz] in 3D (got 2 numbers)"),
    ("a 3D per-particle spin row of 2", [dict(ONE_3D, spin=[[1.0, 2.0]])], 3, ROUGH,
     "particles[0].spin[0]", [1.0, 2.0], "a 3-vector [wx, wy, wz] per particle in 3D"),
    ("too few 3D spins", [dict(ONE_3D, spin=[[1.0, 2.0, 3.0], [0.0, 0.0, 1.0]])], 3, ROUGH,
     "particles[0].spin", [[1.0, 2.0, 3.0], [0.0, 0.0, 1.0]],
     "one 3-vector for the group, or one per particle (1 of them, got 2)"),
    ("a 2D spin as rows", second(spin=[[0.0, 0.0, 1.0]]), 2, ROUGH, "particles[1].spin[0]",
     [0.0, 0.0, 1.0], "a number in 2D: the spin about z"),
    ("a 2D spin list of the wrong length", second(spin=[0.0, 0.0, 1.0]), 2, ROUGH,
     "particles[1].spin", [0.0, 0.0, 1.0], "one number (the spin about z) for the group, or one "
                                           "per particle (2 of them, got 3)"),
    ("spin not a number", second(spin="fast"), 2, ROUGH, "particles[1].spin", "fast",
     "a finite angular velocity for the group or a list of one per particle"),
    ("spin NaN", second(spin=float("nan")), 2, ROUGH, "particles[1].spin", "nan", "finite"),
    ("spin for smooth spheres", second(spin=1.0), 2, {"model": "restitution", "e": 0.5},
     "particles[1].spin", 1.0, "no spin for collisions.model restitution"),
    ("per-particle 2D spins in a body", second(spin=[1.0, 2.0], body=1), 2, STICK,
     "particles[1].spin", [1.0, 2.0], "one angular velocity for the group beside body (a rigid "
                                      "body turns as one: a number)"),
    ("per-particle 3D spins in a body", [dict(ONE_3D, spin=[[1.0, 2.0, 3.0]], body=1)], 3,
     STICK, "particles[0].spin", [[1.0, 2.0, 3.0]], "beside body (a rigid body turns as one: "
                                                    "a 3-vector)"),
    ("negative body", second(body=-1), 2, STICK, "particles[1].body", -1,
     "a whole number >= 0"),
    ("body not a whole number", second(body=1.5), 2, STICK, "particles[1].body", 1.5,
     "a whole number >= 0: the id of the rigid body"),
    ("body a string", second(body="rock"), 2, STICK, "particles[1].body", "rock",
     "a whole number >= 0"),
    ("body for a sphere model", second(body=1), 2, ROUGH, "particles[1].body", 1,
     "no body for collisions.model rough: rigid bodies go with stick, aggregate_bounce or outcome"),
    ("two groups with one body id", [dict(PAIR_2D, body=4), dict(second()[1], body=4)], 2,
     STICK, "particles[1].body", 4, "a body id no other group has (particles[0] has 4)"),
    ("no groups", [], 2, None, "particles", [], "a list of at least one group"),
    ("a group that is not a mapping", [PAIR_2D, 3], 2, None, "particles[1]", 3, "a mapping"),
    ("an unknown key in a group", second(colour="red"), 2, None, "particles[1].colour", "red",
     "no such key (allowed: position, velocity, radius, mass, generate, from, offset, "
     "bulk_velocity, spin, body)"),
    ("a group without a source", [PAIR_2D, {"radius": 1.0}], 2, None, "particles[1].position",
     "nothing", "a particle source"),
    ("a random gas beside another group",
     [{"generate": {"n": 20, "packing_fraction": 0.1, "temperature": 1.0}}, PAIR_2D], 2, None,
     "particles[0].generate.kind", "random_gas", "random_gas as the only group"),
    ("a generated n too large in a group", [
        PAIR_2D, {"generate": {"kind": "uniform_sphere", "n": 2 ** 40, "packing_fraction": 0.1,
                               "temperature": 0.0}}], 2, None, "particles[1].generate.n",
     2 ** 40, "at most"),
    ("a generated cloud too dense in a group", [
        PAIR_2D, {"generate": {"kind": "uniform_sphere", "n": 20, "packing_fraction": 0.9,
                               "temperature": 0.0}, "offset": [40.0, 0.0]}], 2, None,
     "particles[1].generate.packing_fraction", 0.9, "for a uniform_sphere"),
]


@pytest.mark.parametrize("groups, dimension, collisions, path, value, expected",
                         [case[1:] for case in BAD_GROUPS], ids=[case[0] for case in BAD_GROUPS])
def test_every_new_key_names_itself_its_value_and_what_it_accepts(groups, dimension, collisions,
                                                                 path, value, expected):
    err = rejection(scene(groups, dimension, collisions))
    assert err.path == path, err
    assert f"got {value!r}" in str(err) or (value == "nan" and "got nan" in str(err)) \
        or value == "nothing" and "got nothing" in str(err), err
    assert expected in err.expected, err


def test_box_rules_name_the_group():
    cloud = {"generate": {"kind": "uniform_sphere", "n": 20, "packing_fraction": 0.1,
                          "temperature": 0.0}}
    err = rejection(scene([PAIR_2D, cloud], box={"kind": "periodic", "size": [20.0, 20.0]}))
    assert (err.path, err.value) == ("box.kind", "periodic")
    assert err.expected == "open (particles[1].generate.kind uniform_sphere is an open cloud)"
    err = rejection(scene([{"generate": {"n": 20, "packing_fraction": 0.1, "temperature": 1.0}}]))
    assert (err.path, err.value) == ("box.kind", "open")
    assert "particles[0].generate needs a bounded box" in err.expected
    err = rejection(scene([PAIR_2D, dict(PAIR_2D, offset=[0, 5])], box={"kind": "walls"}))
    assert err.path == "box.size" and "required for a walls box" in err.expected
    # a random gas as the only group (a list of one) sets the box as a mapping does
    gas = {"generate": {"n": 20, "packing_fraction": 0.1, "temperature": 1.0}}
    listed = load_scene(scene([gas], box={"kind": "periodic"}))
    assert listed.box.size == load_scene(scene(gas, box={"kind": "periodic"})).box.size
    err = rejection(scene([dict(PAIR_2D, radius=[0.5, 3.0])],
                          box={"kind": "walls", "size": [5.0, 5.0]}))
    assert err.path == "box.size" and "2·radius = 6" in err.expected


def test_an_overlap_across_groups_names_both_groups_and_particles():
    lattice = {"position": [[float(i), 0.0] for i in range(0, 40, 2)],
               "velocity": [[0.0, 0.0]] * 20}
    intruder = {"position": [[0.0, 0.0]] * 3 + [[34.5, 0.5]], "velocity": [[0.0, 0.0]] * 4,
                "offset": [0.0, 0.0]}
    intruder["position"][:3] = [[0.0, 5.0], [2.0, 5.0], [4.0, 5.0]]
    err = rejection(scene([lattice, intruder]))
    assert err.path == "particles[1].position[3]" and err.value == [34.5, 0.5]
    contact = 1.0 - float(np.hypot(0.5, 0.5))
    assert str(err) == (
        "particles[1].position[3]: got [34.5, 0.5]; expected no overlapping spheres, but it "
        f"overlaps particles[0] particle 17 at [34.0, 0.0] by {contact:.6g} (contact distance 1)")


# --- hsim check ----------------------------------------------------------------------------


def test_check_describes_groups_spins_and_bodies():
    cloud = {"generate": {"kind": "uniform_sphere", "n": 30, "packing_fraction": 0.3,
                          "temperature": 0.0}}
    parts = active_components(load_scene(scene([cloud, dict(ONE_3D, offset=[20.0, 0, 0],
                                                            bulk_velocity=[-1.0, 0, 0],
                                                            spin=[0, 0, 0.5], body=1)], 3,
                                               STICK)))
    assert parts["particles"] == (
        "2 groups: [0] uniform_sphere n=30 packing_fraction=0.3 temperature=0 seed=0; "
        "[1] 1 explicit, offset [20, 0, 0], bulk velocity [-1, 0, 0], spin [0, 0, 0.5], body 1")
    assert "1 initial body from particles.body" in parts["spin"]
    assert "initial spins from particles.spin" in parts["spin"]
    rough = active_components(load_scene(scene(dict(PAIR_2D, spin=[1.0, 2.0]),
                                               collisions=ROUGH)))
    assert rough["particles"] == "2 explicit, spin per particle"
    assert rough["spin"].endswith("initial spins from particles.spin)")
    plain = active_components(load_scene(scene(PAIR_2D)))
    assert plain["particles"] == "2 explicit" and plain["spin"] == "off (no spin arrays)"


def test_short_yaml_shortens_the_lists_of_every_group():
    from hsim.scene import short_yaml
    many = {"position": [[float(i), 0.0, 0.0] for i in range(0, 60, 2)],
            "velocity": [[0.0, 0.0, 0.0]] * 30, "spin": [[0.0, 0.0, 1.0]] * 30}
    text = short_yaml(load_scene(scene([dict(ONE_3D, offset=[0.0, 9.0, 0.0],
                                             spin=[0.0, 0.0, 2.0]), many], 3, ROUGH)))
    data = yaml.safe_load(text)
    assert data["particles"][1]["position"] == "<30 rows>"
    assert data["particles"][1]["spin"] == "<30 rows>"
    assert data["particles"][0]["spin"] == [0.0, 0.0, 2.0]  # one angular velocity stays
    single = yaml.safe_load(short_yaml(load_scene(scene(PAIR_2D))))
    assert single["particles"]["velocity"] == "<2 rows>"
