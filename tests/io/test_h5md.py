"""H5MD trajectories and checkpoints: layout, readers, crash safety, resume, bitwise round trips.

Run as a script (``python tests/test_h5md.py MODE PATH``) this file is the child process that the
kill tests SIGKILL: see ``_child`` at the bottom.
"""
import os
import random
import re
import shutil
import signal
import struct
import subprocess
import sys
import time
import warnings

import h5py
import numpy as np
import pytest

import hsim
from hsim.io import (H5MDWriter, describe, load_checkpoint, read_last_frame, read_observable,
                     read_trajectory, recover, save_checkpoint)
from hsim.io import checkpoint, h5md
from hsim.io.checkpoint import open_for_read, read_checkpoint

N, D = 7, 2
BOX = np.array([4.0, 3.0])
OBSERVABLES = {"kinetic_energy": (), "momentum": (D,)}
BIG_N = 100_000  # a checkpoint of some megabytes, so that a kill lands inside a save


# ---------------------------------------------------------------------------------------------
# Deterministic data, shared with the child process
# ---------------------------------------------------------------------------------------------

def frame_position(i, n=N, d=D):
    return np.arange(n * d, dtype=np.float64).reshape(n, d) * 0.1 + i * 1e-3


def frame_velocity(i, n=N, d=D):
    return np.sin(np.arange(n * d, dtype=np.float64).reshape(n, d) + i)


def frame_observables(i, d=D):
    return {"kinetic_energy": 0.25 * i, "momentum": np.arange(d, dtype=np.float64) - i}


def make_checkpoint(i, n=N, d=D):
    """Checkpoint number ``i``: awkward floats so that a lossy round trip shows."""
    rng = np.random.default_rng(i)
    position = rng.random((n, d)) * 3.0
    position[0, 0] = 5e-324  # subnormal
    velocity = rng.normal(size=(n, d))
    velocity[0, :2] = [-0.0, np.nextafter(1.0, 2.0)][:d]
    return {
        "time": 0.5 * i + 1 / 3,
        "step": i,
        "position": position,
        "velocity": velocity,
        "radius": np.full(n, 0.05) + rng.random(n) * 1e-3,
        "mass": 1.0 + rng.random(n),
        "scene_yaml": f"name: kill-test\nseed: {i // 4}\nnote: \"é, ü\"\n",
        "counters": {"events": 2**62 + i, "collisions": i},
        "accumulators": {"energy_dissipated": np.pi * i, "virial": -1e-300},
        "per_particle": {"collisions": rng.integers(0, 100, n), "spin": rng.normal(size=(n, 3))},
    }


def open_writer(path, *, dimension=D, box_kind="periodic", box_size=BOX, n=N,
                observables=OBSERVABLES, template=True, resume=False, radius=None):
    return H5MDWriter(
        path, scene_yaml="name: test-scene\nparticles: 7\n", dimension=dimension,
        box_kind=box_kind, box_size=box_size, mass=np.linspace(1, 2, n),
        radius=np.full(n, 0.05) if radius is None else radius, ids=np.arange(n) + 100,
        observables=observables, resume=resume,
        checkpoint_template=make_checkpoint(0, n, dimension) if template else None)


def write_frames(writer, frames, d=D):
    for i in frames:
        writer.write_frame(i, 0.5 * i, frame_position(i, d=d), frame_velocity(i, d=d),
                           frame_observables(i, d))


def assert_bitwise_equal(a, b):
    """Checkpoint dicts equal to the last bit, types and dtypes included."""
    assert a.keys() == b.keys()
    for key in a:
        x, y = a[key], b[key]
        if isinstance(x, dict):
            assert x.keys() == y.keys(), key
            for name in x:
                assert_value_bitwise(x[name], y[name], f"{key}/{name}")
        else:
            assert_value_bitwise(x, y, key)


def assert_value_bitwise(x, y, what):
    if isinstance(x, np.ndarray):
        assert isinstance(y, np.ndarray), what
        assert x.dtype == y.dtype and x.shape == y.shape, what
        assert x.tobytes() == y.tobytes(), what
    elif isinstance(x, float):
        assert isinstance(y, float) and struct.pack("<d", x) == struct.pack("<d", y), what
    else:
        assert type(x) is type(y) and x == y, what


def read_every_dataset(f):
    """Read each dataset of an open file in full (a corrupt chunk or index raises)."""
    names = []

    def read(name, obj):
        if isinstance(obj, h5py.Dataset):
            obj[()]
            names.append(name)

    f.visititems(read)
    return names


# ---------------------------------------------------------------------------------------------
# Layout
# ---------------------------------------------------------------------------------------------

def test_layout_of_a_2d_periodic_file(tmp_path):
    path = tmp_path / "run.h5"
    with open_writer(path, template=False) as out:
        write_frames(out, range(3))
    with h5py.File(path, "r") as f:
        assert list(f["h5md"].attrs["version"]) == [1, 1]
        assert f["h5md/author"].attrs["name"]
        assert f["h5md/creator"].attrs["name"] == "hsim"
        assert f["h5md/creator"].attrs["version"] == hsim.__version__
        traj = f["particles/trajectory"]
        assert traj["box"].attrs["dimension"] == 3
        assert [b.decode() for b in traj["box"].attrs["boundary"]] == ["periodic"] * 3
        np.testing.assert_array_equal(traj["box/edges/value"][()], [[4.0, 3.0, 1.0]] * 3)
        for element in ("position", "velocity"):
            value = traj[element]["value"]
            assert value.shape == (3, N, 3) and value.dtype == np.float64
            assert value.maxshape == (None, N, 3)
            assert not value[:, :, D:].any()  # padded with zeros
            assert traj[element]["step"].dtype == np.int64
            assert traj[element]["time"].dtype == np.float64
        np.testing.assert_array_equal(traj["position/value"][2, :, :D], frame_position(2))
        np.testing.assert_array_equal(traj["position/step"][()], [0, 1, 2])
        np.testing.assert_array_equal(traj["velocity/time"][()], [0.0, 0.5, 1.0])
        # One clock for every element, as hard links.
        assert traj["velocity/step"] == traj["position/step"]
        assert f["observables/momentum/time"] == traj["position/time"]
        np.testing.assert_array_equal(traj["mass"][()], np.linspace(1, 2, N))
        np.testing.assert_array_equal(traj["radius"][()], np.full(N, 0.05))
        np.testing.assert_array_equal(traj["id"][()], np.arange(N) + 100)
        assert f["observables/kinetic_energy/value"].shape == (3,)
        np.testing.assert_array_equal(f["observables/momentum/value"][1], [-1.0, 0.0])
        scene = f["parameters/scene"]
        assert scene.asstr()[()] == "name: test-scene\nparticles: 7\n"
        assert scene.attrs["dimension"] == D and scene.attrs["box_kind"] == "periodic"
        assert int(f["checkpoint/count"][0]) == 0


def test_layout_of_a_1d_open_file_uses_the_bounding_box_of_the_spheres(tmp_path):
    path = tmp_path / "open.h5"
    radius = np.linspace(0.1, 0.4, N)
    with open_writer(path, dimension=1, box_kind="open", box_size=None, template=False,
                     observables=["kinetic_energy"], radius=radius) as out:
        for i in range(2):
            out.write_frame(i, float(i), frame_position(i, d=1), frame_velocity(i, d=1),
                            {"kinetic_energy": 1.0})
    with h5py.File(path, "r") as f:
        traj = f["particles/trajectory"]
        assert [b.decode() for b in traj["box"].attrs["boundary"]] == ["none"] * 3
        x = frame_position(1, d=1)[:, 0]
        extent = (x + radius).max() - (x - radius).min()
        np.testing.assert_array_equal(traj["box/edges/value"][1], [extent, 1.0, 1.0])
        assert not traj["position/value"][:, :, 1:].any()
        assert f["parameters/scene"].attrs["box_kind"] == "open"
        assert f["parameters/scene"].attrs["box_size"].size == 0


def test_walls_are_not_periodic(tmp_path):
    path = tmp_path / "walls.h5"
    with open_writer(path, dimension=3, box_kind="walls", box_size=[1.0, 2.0, 3.0],
                     template=False, observables={}) as out:
        out.write_frame(0, 0.0, frame_position(0, d=3), frame_velocity(0, d=3), {})
    with h5py.File(path, "r") as f:
        box = f["particles/trajectory/box"]
        assert [b.decode() for b in box.attrs["boundary"]] == ["none"] * 3
        np.testing.assert_array_equal(box["edges/value"][0], [1.0, 2.0, 3.0])


def test_readers_remove_the_padding(tmp_path):
    path = tmp_path / "run.h5"
    with open_writer(path) as out:
        write_frames(out, range(4))
    traj = read_trajectory(path)
    assert traj["position"].shape == (4, N, D)
    np.testing.assert_array_equal(traj["position"][3], frame_position(3))
    np.testing.assert_array_equal(traj["velocity"][1], frame_velocity(1))
    np.testing.assert_array_equal(traj["time"], [0.0, 0.5, 1.0, 1.5])
    np.testing.assert_array_equal(traj["step"], [0, 1, 2, 3])
    last = read_last_frame(path)
    np.testing.assert_array_equal(last["position"], frame_position(3))
    np.testing.assert_array_equal(last["velocity"], frame_velocity(3))
    np.testing.assert_array_equal(last["mass"], np.linspace(1, 2, N))
    np.testing.assert_array_equal(last["radius"], np.full(N, 0.05))
    assert (last["time"], last["step"]) == (1.5, 3)
    step, t, value = read_observable(path, "momentum")
    np.testing.assert_array_equal(step, [0, 1, 2, 3])
    np.testing.assert_array_equal(value[2], frame_observables(2)["momentum"])
    with pytest.raises(KeyError, match="kinetic_energy"):
        read_observable(path, "pressure")


def test_bad_frames_are_rejected_before_anything_is_written(tmp_path):
    path = tmp_path / "run.h5"
    with open_writer(path) as out:
        write_frames(out, range(1))
        good = frame_observables(1)
        with pytest.raises(ValueError, match="position"):
            out.write_frame(1, 0.5, frame_position(1)[:, :1], frame_velocity(1), good)
        with pytest.raises(ValueError, match="observables"):
            out.write_frame(1, 0.5, frame_position(1), frame_velocity(1), {"momentum": [0, 0]})
        with pytest.raises(ValueError, match="momentum"):
            out.write_frame(1, 0.5, frame_position(1), frame_velocity(1),
                            {**good, "momentum": [1.0, 2.0, 3.0]})
        assert out.n_frames == 1
    with h5py.File(path, "r") as f:
        assert f["particles/trajectory/position/value"].shape[0] == 1
        assert f["observables/kinetic_energy/value"].shape[0] == 1


@pytest.mark.filterwarnings("ignore:there is no reference attributes")
def test_mdanalysis_reads_the_file(tmp_path):
    mda = pytest.importorskip("MDAnalysis")
    path = tmp_path / "run.h5"
    with open_writer(path) as out:
        write_frames(out, range(3))
    # MDAnalysis has no H5MD topology parser, and its minimal parser passes convert_units on to
    # H5MDReader.parse_n_atoms, which rejects it: the atom count must be given.
    u = mda.Universe(str(path), format="H5MD", topology_format="MINIMAL", n_atoms=N,
                     convert_units=False)
    assert u.atoms.n_atoms == N and len(u.trajectory) == 3
    u.trajectory[2]
    np.testing.assert_allclose(u.atoms.positions[:, :D], frame_position(2), rtol=1e-6)
    assert not u.atoms.positions[:, D:].any()
    np.testing.assert_allclose(u.dimensions, [4.0, 3.0, 1.0, 90, 90, 90])
    assert u.trajectory.ts.time == 1.0
    assert u.trajectory.ts.data["kinetic_energy"] == 0.5


# ---------------------------------------------------------------------------------------------
# Crash safety
# ---------------------------------------------------------------------------------------------

def _spawn(mode, path):
    return subprocess.Popen([sys.executable, __file__, mode, str(path)], stdout=subprocess.PIPE,
                            text=True, cwd=os.path.dirname(os.path.dirname(os.path.dirname(__file__))))


def _reported(lines, kind):
    """Indices the child reported as flushed, for ``kind`` "frame" or "checkpoint"."""
    return [int(line.split()[1]) for line in lines if line.startswith(kind + " ")]


def test_a_writer_killed_at_random_moments_leaves_every_flushed_frame(tmp_path):
    rng = random.Random(1234)
    for attempt in range(10):
        path = tmp_path / f"killed{attempt}.h5"
        child = _spawn("loop", path)
        assert child.stdout.readline() == "started\n"
        time.sleep(rng.uniform(0.0, 0.25))
        child.send_signal(signal.SIGKILL)
        lines = child.communicate()[0].splitlines()
        frames, checkpoints = _reported(lines, "frame"), _reported(lines, "checkpoint")
        if not path.exists():
            assert not frames  # killed while the file was being built: nothing to lose
            continue
        _check_killed_file(path, len(frames), checkpoints[-1] if checkpoints else None)


def _check_killed_file(path, flushed_frames, last_checkpoint):
    with open_for_read(path) as f:
        assert "particles/trajectory/position/value" in read_every_dataset(f)
    traj = read_trajectory(path)
    frames = len(traj["time"])
    assert flushed_frames <= frames <= flushed_frames + 1
    for i in range(frames):
        np.testing.assert_array_equal(traj["position"][i], frame_position(i))
        np.testing.assert_array_equal(traj["velocity"][i], frame_velocity(i))
    np.testing.assert_array_equal(traj["time"], 0.5 * np.arange(frames))
    assert len(read_observable(path, "momentum")[2]) == frames
    with open_for_read(path) as f:
        count = int(f["checkpoint/count"][0])
        for row in range(count):
            step = read_checkpoint(f["checkpoint"], row)["step"]
            assert_bitwise_equal(read_checkpoint(f["checkpoint"], row), make_checkpoint(step))
    if last_checkpoint is not None:
        assert load_checkpoint(path)["step"] >= last_checkpoint
    recover(path)
    with h5py.File(path, "r") as f:  # any HDF5 reader opens it now
        read_every_dataset(f)
    if count:
        _check_resume_after_kill(path, load_checkpoint(path)["step"])


def _check_resume_after_kill(path, checkpoint_step):
    with open_writer(path, resume=True) as out:
        assert out.n_frames == checkpoint_step + 1  # frame i has time 0.5 i <= checkpoint time
        write_frames(out, [checkpoint_step + 1])
    traj = read_trajectory(path)
    np.testing.assert_array_equal(traj["step"], np.arange(checkpoint_step + 2))


# Every on-disk HDF5 metadata entry starts with one of these signatures (the superblock with
# "\x89HDF"); raw data and extensible-array data-block pages (beyond 8,180 chunks) carry none.
METADATA_SIGNATURES = {b"\x89HDF", b"OHDR", b"OCHK", b"EAHD", b"EAIB", b"EASB", b"EADB", b"FAHD",
                       b"FADB", b"BTHD", b"BTIN", b"BTLF", b"FRHP", b"FHDB", b"FHIB", b"FSHD",
                       b"FSSE", b"GCOL", b"SMTB", b"SMLI", b"TREE", b"HEAP", b"SNOD"}
WRITE = re.compile(r'pwrite64\(\d+, "((?:\\x[0-9a-f]{2})*)"(?:\.\.\.)?, (\d+), (\d+)\) = (\d+)')


def _traced_writes(tmp_path, mode):
    """``(signature, size, offset)`` of every pwrite64 of a child run under strace."""
    if shutil.which("strace") is None or subprocess.run(
            ["strace", "-o", os.devnull, "true"], capture_output=True).returncode != 0:
        pytest.skip("needs strace, able to trace a child")
    log = tmp_path / "writes.txt"
    subprocess.run(["strace", "-f", "-xx", "-s", "4", "-e", "trace=pwrite64", "-o", str(log),
                    sys.executable, __file__, mode, str(tmp_path / "traced.h5")], check=True,
                   capture_output=True, timeout=600, cwd=os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
    writes = []
    for line in log.read_text().splitlines():
        m = WRITE.search(line)
        if m:
            size, offset, written = int(m[2]), int(m[3]), int(m[4])
            assert written == size, line
            writes.append((bytes.fromhex(m[1].replace("\\x", "")), size, offset))
    return writes


def test_no_metadata_write_of_a_writer_straddles_a_page(tmp_path):
    """A SIGKILL can stop a write between two 4 KiB pages, never within one: metadata entries
    confined to a page are all a kill cannot tear (HDF5's paged file-space strategy)."""
    writes = _traced_writes(tmp_path, "trace")
    metadata = [w for w in writes if w[0] in METADATA_SIGNATURES]
    headers = sum(w[0] == b"OHDR" for w in metadata)
    assert headers > 1000  # frames and checkpoints rewrite the datasets' object headers
    straddling = [w for w in metadata if w[2] // h5md.PAGE != (w[2] + w[1] - 1) // h5md.PAGE]
    assert not straddling, f"{len(straddling)} of {len(metadata)}, e.g. {straddling[:3]}"


def test_a_writer_warns_once_when_its_file_passes_the_kill_safe_size(tmp_path, monkeypatch):
    monkeypatch.setattr(h5md, "CHUNK_BYTES", 8)  # a frame per chunk in every dataset
    monkeypatch.setattr(h5md, "SAFE_CHUNKS", 3)
    with open_writer(tmp_path / "run.h5") as out:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            write_frames(out, range(3))
            for i in range(3):
                out.write_checkpoint(make_checkpoint(i))
        with pytest.warns(RuntimeWarning, match="frames now fill 4 chunks .* more than the 3"):
            write_frames(out, [3])
        with pytest.warns(RuntimeWarning, match="checkpoints now fill 4 chunks"):
            out.write_checkpoint(make_checkpoint(3))
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # once each
            write_frames(out, [4, 5])
            out.write_checkpoint(make_checkpoint(5))


def test_a_resume_killed_at_random_moments_leaves_a_consistent_file(tmp_path):
    path = tmp_path / "resumed.h5"
    with open_writer(path) as out:
        write_frames(out, range(3))
        out.write_checkpoint(make_checkpoint(2))
        write_frames(out, range(3, 60))  # the first resume drops these
    rng = random.Random(77)
    for attempt in range(8):
        child = _spawn("resume", path)
        assert child.stdout.readline() == "started\n"
        assert child.stdout.readline() == "truncating\n"
        time.sleep(rng.uniform(0.0, 0.006))  # the truncation takes a few milliseconds
        child.send_signal(signal.SIGKILL)
        child.communicate()
        traj = read_trajectory(path)
        frames = len(traj["time"])
        np.testing.assert_array_equal(traj["step"], np.arange(frames))
        for i in range(frames):
            np.testing.assert_array_equal(traj["position"][i], frame_position(i))
        step = load_checkpoint(path)["step"]
        assert_bitwise_equal(load_checkpoint(path), make_checkpoint(step))
        assert frames >= step + 1


def test_rows_that_an_interrupted_truncation_refilled_are_not_frames(tmp_path):
    path = tmp_path / "run.h5"
    with open_writer(path) as out:
        write_frames(out, range(5))
        out.write_checkpoint(make_checkpoint(4))
    with h5py.File(path, "r+") as f:  # extents cover two rows that hold only fill values
        traj = f["particles/trajectory"]
        for element in (traj["position"], traj["velocity"], traj["box/edges"],
                        *f["observables"].values()):
            element["value"].resize(7, axis=0)
        traj["position/step"].resize(7, axis=0)
        traj["position/time"].resize(7, axis=0)
    assert len(read_trajectory(path)["time"]) == 5
    assert read_last_frame(path)["step"] == 4
    with open_writer(path, resume=True) as out:
        assert out.n_frames == 5
        write_frames(out, [5])
    np.testing.assert_array_equal(read_trajectory(path)["step"], np.arange(6))


def test_recover_makes_a_killed_file_readable_by_any_hdf5_reader(tmp_path):
    path = tmp_path / "killed.h5"
    child = _spawn("selfkill", path)
    child.communicate()
    assert child.returncode == -signal.SIGKILL
    with pytest.raises(OSError):
        h5py.File(path, "r")
    assert len(read_trajectory(path)["time"]) == 3
    assert recover(path) is True
    with h5py.File(path, "r") as f:
        assert f["particles/trajectory/position/value"].shape[0] == 3
    assert recover(path) is False


def test_a_killed_file_with_a_corrupt_object_header_fails_fast(tmp_path):
    """A kill once left a dataset's object header with a bad checksum. An SWMR reader retries
    such metadata (a live writer may be rewriting it), by default up to an hour; hsim's gives up
    after ~1 s with HDF5's "incorrect metadata checksum" error."""
    path = tmp_path / "killed.h5"
    child = _spawn("selfkill", path)
    child.communicate()
    assert child.returncode == -signal.SIGKILL
    with open_for_read(path) as f:
        name = "observables/" + sorted(f["observables"])[0] + "/value"
        addr = h5py.h5o.get_info(f[name].id).addr
    with open(path, "r+b") as f:  # one byte inside the header's checksummed chunk
        f.seek(addr + 24)
        byte = f.read(1)
        f.seek(addr + 24)
        f.write(bytes([byte[0] ^ 0xFF]))
    probe = ("import sys; from hsim.io import read_trajectory\n"
             "try:\n    read_trajectory(sys.argv[1])\n"
             "except KeyError as e:\n    print(e)")
    out = subprocess.run([sys.executable, "-c", probe, str(path)], capture_output=True,
                         text=True, timeout=120, cwd=os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
    assert "incorrect metadata checksum" in out.stdout, out.stderr[-2000:]


def _set_stale_end_of_file_address(path):
    """Flag the file as open and halve its end-of-file address, as a superblock that a kill
    left behind the metadata flushed after it looks (8-byte addresses, no user block)."""
    with open(path, "r+b") as f:
        block = bytearray(f.read(44))
        block[11] = 0x05  # open for write, open for SWMR write
        block[28:36] = (os.path.getsize(path) // 2).to_bytes(8, "little")
        f.seek(0)
        f.write(bytes(block) + checkpoint._lookup3(bytes(block)).to_bytes(4, "little"))


def test_recover_raises_a_stale_end_of_file_address(tmp_path):
    path = tmp_path / "killed.h5"
    _spawn("selfkill", path).communicate()
    recover(path)
    _set_stale_end_of_file_address(path)
    assert len(read_trajectory(path)["time"]) == 3  # SWMR readers ignore the address
    assert recover(path) is True
    with h5py.File(path, "r") as f:
        read_every_dataset(f)
    _set_stale_end_of_file_address(path)
    with open_writer(path, resume=True) as out:  # new data must not land on the old
        write_frames(out, range(3, 40))
        out.write_checkpoint(make_checkpoint(39))
    traj = read_trajectory(path)
    for i in range(40):
        np.testing.assert_array_equal(traj["position"][i], frame_position(i))
    with h5py.File(path, "r") as f:
        read_every_dataset(f)
        assert_bitwise_equal(read_checkpoint(f["checkpoint"], 0), make_checkpoint(2))
        assert_bitwise_equal(read_checkpoint(f["checkpoint"], 1), make_checkpoint(39))


# ---------------------------------------------------------------------------------------------
# Resume
# ---------------------------------------------------------------------------------------------

def _append_unfinished_checkpoint_row(path, time_value):
    """What a writer killed between a checkpoint's data and its commit leaves behind."""
    with h5py.File(path, "r+") as f:
        group = f["checkpoint"]
        count = int(group["count"][0])
        for name in ("time", "step", "position"):
            group[name].resize(count + 1, axis=0)
        group["time"][count] = time_value


def test_resume_truncates_to_the_last_complete_checkpoint(tmp_path):
    path = tmp_path / "run.h5"
    ckpt = make_checkpoint(0)
    ckpt["time"] = 2.0  # frames 0..4 (time 0 .. 2) stay, frames 5..9 go
    with open_writer(path) as out:
        write_frames(out, range(5))
        out.write_checkpoint(ckpt)
        write_frames(out, range(5, 10))
    _append_unfinished_checkpoint_row(path, 4.0)
    assert load_checkpoint(path)["time"] == 2.0

    with open_writer(path, resume=True) as out:
        assert (out.n_frames, out.n_checkpoints) == (5, 1)
        with h5py.File(path, "r", swmr=True) as f:
            assert f["checkpoint/time"].shape == (1,)
            assert f["observables/momentum/value"].shape == (5, D)
        write_frames(out, range(5, 8))
        out.write_checkpoint(make_checkpoint(7))

    traj = read_trajectory(path)
    np.testing.assert_array_equal(traj["step"], np.arange(8))
    np.testing.assert_array_equal(traj["position"][7], frame_position(7))
    assert len(read_observable(path, "kinetic_energy")[2]) == 8
    with h5py.File(path, "r") as f:  # closed cleanly: no recover needed
        assert int(f["checkpoint/count"][0]) == 2
        assert_bitwise_equal(read_checkpoint(f["checkpoint"], 0), ckpt)
    assert_bitwise_equal(load_checkpoint(path), make_checkpoint(7))


def test_resume_refuses_a_file_it_cannot_continue(tmp_path):
    path = tmp_path / "run.h5"
    with open_writer(path) as out:
        write_frames(out, range(2))
    with pytest.raises(ValueError, match="no complete checkpoint"):
        open_writer(path, resume=True)
    with open_writer(path) as out:
        out.write_checkpoint(make_checkpoint(0))
    with pytest.raises(ValueError, match="box_kind"):
        open_writer(path, resume=True, box_kind="walls")
    with pytest.raises(ValueError, match="observables"):
        open_writer(path, resume=True, observables=["kinetic_energy"])
    with pytest.raises(FileNotFoundError):
        open_writer(tmp_path / "missing.h5", resume=True)


# ---------------------------------------------------------------------------------------------
# Checkpoints
# ---------------------------------------------------------------------------------------------

def test_standalone_checkpoint_round_trip_is_bitwise(tmp_path):
    ckpt = make_checkpoint(3)
    save_checkpoint(tmp_path / "state.h5", ckpt)
    assert_bitwise_equal(load_checkpoint(tmp_path / "state.h5"), ckpt)
    assert not (tmp_path / "state.h5.tmp").exists()


def test_checkpoints_in_a_trajectory_round_trip_bitwise(tmp_path):
    path = tmp_path / "run.h5"
    checkpoints = [make_checkpoint(i) for i in range(6)]  # scene text changes every 4
    with open_writer(path) as out:
        for ckpt in checkpoints:
            out.write_checkpoint(ckpt)
    with h5py.File(path, "r") as f:
        for row, ckpt in enumerate(checkpoints):
            assert_bitwise_equal(read_checkpoint(f["checkpoint"], row), ckpt)
        assert f["checkpoint/scene_yaml"].shape[0] == 2 * len(checkpoints[0]["scene_yaml"]
                                                            .encode())
    assert_bitwise_equal(load_checkpoint(path), checkpoints[-1])


def test_checkpoints_must_fit_the_schema_given_at_creation(tmp_path):
    with open_writer(tmp_path / "run.h5") as out:
        extra = make_checkpoint(1)
        extra["counters"]["new_counter"] = 1
        with pytest.raises(ValueError, match="counters"):
            out.write_checkpoint(extra)
        wrong = make_checkpoint(1)
        wrong["per_particle"]["spin"] = np.zeros((N, 2))
        with pytest.raises(ValueError, match="per_particle"):
            out.write_checkpoint(wrong)
        assert out.n_checkpoints == 0


def test_an_uncommitted_checkpoint_row_is_ignored(tmp_path):
    path = tmp_path / "run.h5"
    with open_writer(path) as out:
        out.write_checkpoint(make_checkpoint(1))
    _append_unfinished_checkpoint_row(path, 99.0)
    assert_bitwise_equal(load_checkpoint(path), make_checkpoint(1))


def test_a_killed_save_never_replaces_the_old_checkpoint(tmp_path):
    path = tmp_path / "state.h5"
    save_checkpoint(path, make_checkpoint(1))
    child = _spawn("killed-save", path)  # dies after writing state.h5.tmp, before the rename
    child.communicate()
    assert child.returncode == -signal.SIGKILL
    assert (tmp_path / "state.h5.tmp").exists()
    assert_bitwise_equal(load_checkpoint(path), make_checkpoint(1))
    assert_bitwise_equal(load_checkpoint(str(path) + ".tmp"), make_checkpoint(2))

    (tmp_path / "state.h5.tmp").write_bytes(b"half a checkpoint")  # a save killed mid-write
    assert_bitwise_equal(load_checkpoint(path), make_checkpoint(1))
    save_checkpoint(path, make_checkpoint(3))
    assert_bitwise_equal(load_checkpoint(path), make_checkpoint(3))
    assert not (tmp_path / "state.h5.tmp").exists()


def test_a_save_killed_at_random_moments_leaves_the_old_or_the_new_checkpoint(tmp_path):
    rng = random.Random(99)
    for attempt in range(4):
        # a file of its own: a child killed before its first save would otherwise leave the
        # last attempt's checkpoint, which its own reports cannot account for
        path = tmp_path / f"state{attempt}.h5"
        child = _spawn("saves", path)
        assert child.stdout.readline() == "started\n"
        time.sleep(rng.uniform(0.0, 0.3))
        child.send_signal(signal.SIGKILL)
        saved = _reported(child.communicate()[0].splitlines(), "saved")
        if not path.exists():
            assert not saved
            continue
        ckpt = load_checkpoint(path)
        assert ckpt["step"] in (saved[-1] if saved else 0, (saved[-1] if saved else 0) + 1)
        assert_bitwise_equal(ckpt, make_checkpoint(ckpt["step"], n=BIG_N))


# ---------------------------------------------------------------------------------------------
# hsim info
# ---------------------------------------------------------------------------------------------

def test_describe_a_trajectory_and_a_checkpoint(tmp_path):
    path = tmp_path / "run.h5"
    with open_writer(path) as out:
        write_frames(out, range(5))
        out.write_checkpoint(make_checkpoint(2))
    text = describe(path)
    assert "H5MD trajectory" in text
    assert "scene: test-scene" in text and "dimension: 2" in text and "periodic 4 x 3" in text
    assert "particles: 7" in text
    assert "frames: 5  time 0 .. 2" in text
    assert "kinetic_energy, momentum[2]" in text
    assert "checkpoints: 1  last at t = 1.33333" in text

    save_checkpoint(tmp_path / "state.h5", make_checkpoint(4))
    text = describe(tmp_path / "state.h5")
    assert "standalone checkpoint" in text and "scene: kill-test" in text
    assert "time: 2.33333  step: 4" in text and "collisions=4" in text


# ---------------------------------------------------------------------------------------------
# Child process for the kill tests
# ---------------------------------------------------------------------------------------------

def _say(*words):
    """One line to stdout in one write: with PYTHONUNBUFFERED set, ``print`` writes each word
    apart, and a kill between them left a line "frame " without its number."""
    os.write(1, (" ".join(map(str, words)) + "\n").encode())


def _child(mode, path):
    if mode == "killed-save":
        os.replace = lambda *args: os.kill(os.getpid(), signal.SIGKILL)
        save_checkpoint(path, make_checkpoint(2))
        return
    _say("started")
    if mode == "saves":
        for i in range(10**9):
            save_checkpoint(path, make_checkpoint(i, n=BIG_N))
            _say("saved", i)
    if mode == "trace":  # frames and checkpoints, a resume, more frames: then exit
        with open_writer(path) as out:
            for i in range(200):
                write_frames(out, [i])
                if i % 3 == 2:
                    out.write_checkpoint(make_checkpoint(i))
        with open_writer(path, resume=True) as out:
            write_frames(out, range(out.n_frames, 250))
        return
    checkpoint_every = 20 if mode == "resume" else 3  # resumed runs drop up to 19 frames
    if mode == "resume":
        truncate = h5md._truncate_frames

        def announced_truncate(*args):
            _say("truncating")
            truncate(*args)

        h5md._truncate_frames = announced_truncate
    with open_writer(path, resume=mode == "resume") as out:
        for i in range(out.n_frames, 10**9):
            if mode == "selfkill" and i == 3:
                os.kill(os.getpid(), signal.SIGKILL)
            write_frames(out, [i])
            _say("frame", i)
            if i % checkpoint_every == checkpoint_every - 1:
                out.write_checkpoint(make_checkpoint(i))
                _say("checkpoint", i)


if __name__ == "__main__":
    _child(sys.argv[1], sys.argv[2])


def test_per_frame_elements_round_trip_and_survive_a_resume(tmp_path):
    # a merging run: ids, masses and radii change per frame; absent rows hold id -1 and NaN
    path = str(tmp_path / "merge.h5")
    kw = dict(scene_yaml="name: merging\n", dimension=D, box_kind="open", box_size=None,
              mass=np.ones(N), radius=np.full(N, 0.5), ids=np.arange(N),
              observables=OBSERVABLES, checkpoint_template=make_checkpoint(0),
              per_frame={"id": (), "mass": (), "radius": (), "orientation": (4,)})

    def frame(i):
        ids = np.arange(N)
        ids[:i] = -1
        pos = frame_position(i)
        pos[:i] = np.nan
        return ids, pos, {"id": ids, "mass": np.where(ids >= 0, 1.0 + i, np.nan),
                          "radius": np.where(ids >= 0, 0.5, np.nan),
                          "orientation": np.tile([1.0, 0, 0, i], (N, 1))}

    with H5MDWriter(path, **kw) as w:
        for i in range(4):
            ids, pos, extra = frame(i)
            w.write_frame(i, 0.5 * i, pos, frame_velocity(i), frame_observables(i), extra)
            if i == 1:
                w.write_checkpoint(make_checkpoint(1))
        with pytest.raises(ValueError, match="per-frame elements"):
            w.write_frame(9, 9.0, frame_position(9), frame_velocity(9), frame_observables(9))
    traj = read_trajectory(path)
    assert traj["id"].dtype == np.int64 and traj["id"][3].tolist() == [-1] * 3 + [3, 4, 5, 6]
    np.testing.assert_array_equal(traj["orientation"][2, :, 3], 2.0)
    with open_for_read(path) as f:
        assert "mass" in f[h5md.TRAJ] and isinstance(f[h5md.TRAJ]["mass"], h5py.Group)
    header = h5md.read_header(path)
    assert header["per_frame"]["orientation"] == (4,) and header["id"].tolist() == list(range(N))
    last = read_last_frame(path)  # only the particles present in the last frame
    assert last["id"].tolist() == [3, 4, 5, 6] and last["mass"].tolist() == [4.0] * 4
    assert np.isfinite(last["position"]).all()
    # resume after the checkpoint of frame 1: frames 2, 3 are dropped, then rewritten
    with H5MDWriter(path, resume=True, **kw) as w:
        assert w.n_frames == 2
        for i in (2, 3):
            ids, pos, extra = frame(i)
            w.write_frame(i, 0.5 * i, pos, frame_velocity(i), frame_observables(i), extra)
    again = read_trajectory(path)
    for key in ("id", "mass", "position", "orientation"):
        np.testing.assert_array_equal(again[key], traj[key])


def test_info_on_a_file_that_is_not_hdf5_says_so(tmp_path):
    """``hsim info`` on a text file, an empty file or a missing one: a ValueError naming what
    the file is not (the command prints it as ``hsim: <message>``), no h5py traceback."""
    import pytest

    from hsim.io.info import describe
    text = tmp_path / "scene.yaml"
    text.write_text("dimension: 2\n")
    with pytest.raises(ValueError, match="not an HDF5 file.*text file"):
        describe(text)
    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match="not an HDF5 file.*empty"):
        describe(empty)
    with pytest.raises(ValueError, match="no such file"):
        describe(tmp_path / "missing.h5")
    import gsd.hoomd
    import numpy as np
    frame = gsd.hoomd.Frame()
    frame.particles.N = 1
    frame.particles.position = np.zeros((1, 3), np.float32)
    with gsd.hoomd.open(tmp_path / "run.gsd", "w") as f:
        f.append(frame)
    with pytest.raises(ValueError, match="not an HDF5 file.*GSD file"):
        describe(tmp_path / "run.gsd")
