"""GSD export: box conventions (centred, 2-D, 1-D as 2-D, open boxes) read back with gsd.hoomd."""
import sys

import numpy as np
import pytest

from hsim.io import H5MDWriter, export_gsd

N = 5


def positions(frame, d):
    return np.arange(N * d, dtype=np.float64).reshape(N, d) * 0.3 + 0.1 * frame


def velocities(frame, d):
    return np.cos(np.arange(N * d, dtype=np.float64).reshape(N, d) + frame)


def write_run(path, d, box_kind, box_size, frames=3):
    radius = np.linspace(0.05, 0.25, N)
    with H5MDWriter(path, scene_yaml="name: gsd\n", dimension=d, box_kind=box_kind,
                    box_size=box_size, mass=np.linspace(1, 3, N), radius=radius,
                    ids=np.arange(N), observables=[]) as out:
        for k in range(frames):
            out.write_frame(10 * k, 0.5 * k, positions(k, d), velocities(k, d), {})
    return radius


def read_back(path):
    hoomd = pytest.importorskip("gsd.hoomd")
    with hoomd.open(str(path), "r") as traj:
        return list(traj)


def test_2d_periodic_run_is_centred_in_a_2d_box(tmp_path):
    pytest.importorskip("gsd.hoomd")
    box = np.array([6.0, 4.0])
    radius = write_run(tmp_path / "run.h5", 2, "periodic", box)
    assert export_gsd(tmp_path / "run.h5", tmp_path / "run.gsd") == 3
    frames = read_back(tmp_path / "run.gsd")
    assert len(frames) == 3
    for k, frame in enumerate(frames):
        assert frame.configuration.step == 10 * k
        assert frame.configuration.dimensions == 2
        np.testing.assert_array_equal(frame.configuration.box, [6.0, 4.0, 0, 0, 0, 0])
        assert frame.particles.N == N
        np.testing.assert_allclose(frame.particles.diameter, 2 * radius, rtol=1e-7)
        np.testing.assert_allclose(frame.particles.mass, np.linspace(1, 3, N), rtol=1e-7)
        expected = positions(k, 2) - box / 2
        np.testing.assert_allclose(frame.particles.position[:, :2], expected, atol=1e-6)
        assert not frame.particles.position[:, 2].any()
        np.testing.assert_allclose(frame.particles.velocity[:, :2], velocities(k, 2), atol=1e-6)
        assert frame.particles.position.dtype == np.float32


def test_3d_open_run_gets_the_bounding_box_of_all_frames(tmp_path):
    pytest.importorskip("gsd.hoomd")
    radius = write_run(tmp_path / "open.h5", 3, "open", None)
    export_gsd(tmp_path / "open.h5", tmp_path / "open.gsd")
    frames = read_back(tmp_path / "open.gsd")
    all_x = np.stack([positions(k, 3) for k in range(3)])
    lo = (all_x - radius[None, :, None]).min(axis=(0, 1))
    hi = (all_x + radius[None, :, None]).max(axis=(0, 1))
    assert frames[0].configuration.dimensions == 3
    np.testing.assert_allclose(frames[0].configuration.box[:3], hi - lo, rtol=1e-6)
    np.testing.assert_allclose(frames[-1].particles.position, positions(2, 3) - (lo + hi) / 2,
                               atol=1e-6)
    # Every sphere of every frame lies inside the box centred on the origin.
    half = frames[0].configuration.box[:3] / 2
    for frame in frames:
        r = frame.particles.diameter[:, None] / 2
        assert np.all(frame.particles.position - r >= -half - 1e-6)
        assert np.all(frame.particles.position + r <= half + 1e-6)


def test_1d_run_is_a_2d_row_of_discs(tmp_path):
    pytest.importorskip("gsd.hoomd")
    radius = write_run(tmp_path / "line.h5", 1, "walls", np.array([8.0]))
    export_gsd(tmp_path / "line.h5", tmp_path / "line.gsd")
    frame = read_back(tmp_path / "line.gsd")[1]
    assert frame.configuration.dimensions == 2
    np.testing.assert_allclose(frame.configuration.box, [8.0, 2 * radius.max(), 0, 0, 0, 0],
                               rtol=1e-7)
    np.testing.assert_allclose(frame.particles.position[:, 0], positions(1, 1)[:, 0] - 4.0,
                               atol=1e-6)
    assert not frame.particles.position[:, 1:].any()


def test_missing_gsd_package_gives_an_install_hint(tmp_path, monkeypatch):
    write_run(tmp_path / "run.h5", 2, "periodic", np.array([6.0, 4.0]), frames=1)
    monkeypatch.setitem(sys.modules, "gsd", None)
    monkeypatch.setitem(sys.modules, "gsd.hoomd", None)
    with pytest.raises(ImportError, match=r"install hsim\[gsd\]"):
        export_gsd(tmp_path / "run.h5", tmp_path / "run.gsd")
    assert not (tmp_path / "run.gsd").exists()


def _simulate(tmp_path, scene, until):
    import hsim
    scene = dict(scene, run={"until": until},
                 output={"path": str(tmp_path / "run.h5"), "every": until / 4})
    sim = hsim.Simulation(scene)
    sim.attach_output()
    sim.run(until=until)
    sim.close()
    return sim


def test_merging_run_exports_the_spheres_present_without_nan(tmp_path):
    """Spheres merged away are left out of each frame (N falls), no position is NaN, and the
    spheres keep their ids as GSD body ids."""
    pytest.importorskip("gsd.hoomd")
    sim = _simulate(tmp_path, {
        "dimension": 2, "box": {"kind": "periodic"},
        "particles": {"generate": {"kind": "random_gas", "n": 120, "packing_fraction": 0.3,
                                   "temperature": 1.0, "seed": 2}, "radius": 0.5},
        "collisions": {"model": "merge", "merge": "always"}}, 2.0)
    export_gsd(tmp_path / "run.h5", tmp_path / "run.gsd")
    frames = read_back(tmp_path / "run.gsd")
    assert frames[0].particles.N == 120
    assert frames[-1].particles.N == sim.engine.system.n < 120
    for frame in frames:
        assert np.all(np.isfinite(frame.particles.position))
        assert len(frame.particles.body) == frame.particles.N
    np.testing.assert_array_equal(frames[-1].particles.body, sim.state["id"])


def test_aggregate_run_exports_its_body_ids(tmp_path):
    """Spheres stuck into one body share its id; monomers are HOOMD's -1."""
    pytest.importorskip("gsd.hoomd")
    sim = _simulate(tmp_path, {
        "dimension": 2, "box": {"kind": "periodic"},
        "particles": {"generate": {"kind": "random_gas", "n": 100, "packing_fraction": 0.2,
                                   "temperature": 1.0, "seed": 4}, "radius": 0.5},
        "collisions": {"model": "stick"}}, 3.0)
    export_gsd(tmp_path / "run.h5", tmp_path / "run.gsd")
    body = read_back(tmp_path / "run.gsd")[-1].particles.body
    owner = sim.state["body"]
    sizes = np.bincount(owner, minlength=len(owner))
    np.testing.assert_array_equal(body, np.where(sizes[owner] > 1, owner, -1))
    assert np.any(body >= 0) and np.any(body == -1)
