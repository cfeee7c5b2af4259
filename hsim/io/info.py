"""A short human-readable summary of an hsim file, behind ``hsim info FILE.h5``, and the
fragments of each of its frames (``hsim info FILE.h5 --clumps``, :func:`clump_info`)."""
from __future__ import annotations

import os

import h5py
import numpy as np
import yaml

from .checkpoint import GROUP, checkpoint_count, open_for_read, read_checkpoint
from .h5md import TRAJ, _complete_frames, _particle_field, read_header


def describe(path: str | os.PathLike) -> str:
    """Summarise an H5MD trajectory or a standalone checkpoint file as a few lines of text.

    Example::

        >>> print(describe("run.h5"))          # doctest: +SKIP
        run.h5: H5MD trajectory
          scene: granular_cooling_2d  dimension: 2  box: periodic 10 x 10
          particles: 400
          frames: 101  time 0 .. 10
          observables: kinetic_energy, momentum
          checkpoints: 3  last at t = 10
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file")
    with open(path, "rb") as raw:
        signature = raw.read(8)
    if signature != HDF5_SIGNATURE:  # HDF5 files start with it (a user block aside: not ours)
        raise ValueError(f"{path}: not an HDF5 file, so neither an H5MD trajectory nor an hsim "
                         f"checkpoint ({_what(signature)})")
    with open_for_read(path) as f:
        is_trajectory = "h5md" in f
        has_checkpoints = GROUP in f
    if is_trajectory:
        return _describe_trajectory(path)
    if has_checkpoints:
        return _describe_checkpoint(path)
    raise ValueError(f"{path}: neither an H5MD trajectory nor an hsim checkpoint")


HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


GSD_MAGIC = (0x65DF65DF65DF65DF).to_bytes(8, "little")  # the first bytes of every GSD file


def _what(signature: bytes) -> str:
    """A guess at what a file starting with ``signature`` is, for the message."""
    if not signature:
        return "it is empty"
    if signature.startswith(GSD_MAGIC):
        return "it looks like a GSD file: open it with gsd or OVITO"
    try:
        signature.decode("utf-8")
    except UnicodeDecodeError:
        return "its first bytes are not HDF5's"
    return "it looks like a text file"


def _describe_trajectory(path: str) -> str:
    header = read_header(path)
    lines = [
        f"{path}: H5MD trajectory",
        f"  scene: {_scene_name(header['scene_yaml'])}  dimension: {header['dimension']}  "
        f"box: {_box_text(header['box_kind'], header['box_size'])}",
        f"  particles: {header['n']}",
        _frames_text(header),
        "  observables: " + (", ".join(_observable_text(k, v)
                                       for k, v in header["observables"].items()) or "none"),
        _checkpoints_text(path),
    ]
    if "id" in header["per_frame"] and header["n_frames"]:
        lines[2] = _outcome_text(path) or _merged_text(path, header)
    f = _radius_factor(header["scene_yaml"])
    if f is not None:
        lines[2] += f"  (radii enlarged f={f:g}: particles.generate.radius_factor)"
    if "body" in header["per_frame"]:
        lines.append(_aggregates_text(path))
    return "\n".join(lines)


def _merged_text(path: str, header: dict) -> str:
    """``particles: 2000 at the start, 1480 at the last frame (520 merged away)``."""
    from .h5md import read_last_frame
    left = len(read_last_frame(path)["id"])
    return (f"  particles: {header['n']} at the start, {left} at the last frame "
            f"({header['n'] - left} merged away)")


def _aggregates_text(path: str) -> str:
    """Bodies, the largest and the mean cluster at the first and the last frame."""
    a = aggregate_info(path)
    if not a["frames"]:
        return "  aggregates: no frames"
    sizes = ", ".join(f"{k}:{v}" for k, v in sorted(a["cluster_sizes"].items())[:12])
    return (f"  aggregates: {a['n_bodies'][0]} -> {a['n_bodies'][-1]} bodies of "
            f"{a['n_spheres']} spheres; largest {a['largest_cluster'][-1]}, mean "
            f"{a['mean_cluster_size'][-1]:.3g} at t = {a['time'][1]:.6g}\n"
            f"  cluster sizes (size:count) at the last frame: {sizes}"
            + (" ..." if len(a["cluster_sizes"]) > 12 else ""))


def aggregate_info(path: str | os.PathLike) -> dict:
    """Aggregate statistics of an H5MD trajectory of a run of rigid aggregates
    (:mod:`hsim.aggregates.bodies`): ``frames``, ``n_spheres``, ``time`` (first, last),
    ``n_bodies`` per frame, ``largest_cluster`` and ``mean_cluster_size`` (N/n_bodies) per
    frame, and ``cluster_sizes`` ({size: count}) of the last frame, over the rows a body holds
    (``n_spheres`` of them at the last frame). Raises ``ValueError`` if
    the file has no per-frame ``body`` element."""
    with open_for_read(path) as f:
        traj = f["particles/trajectory"]
        if "body" not in traj:
            raise ValueError(f"{path}: no particles/trajectory/body (not an aggregate run)")
        nf = min(len(traj["position/time"]), len(traj["body/value"]))
        times = traj["position/time"][:nf]
        body = traj["body/value"][:nf]
    n_bodies, largest, mean = [], [], []
    for row in body:
        held = row[row >= 0]  # rows no body holds (−1: outcome runs keep spare rows) are none
        _, counts = np.unique(held, return_counts=True)
        n_bodies.append(len(counts))
        largest.append(int(counts.max()) if len(counts) else 0)
        mean.append(float(len(held) / len(counts)) if len(counts) else 0.0)
    last = {}
    if nf:
        _, counts = np.unique(body[-1][body[-1] >= 0], return_counts=True)
        sizes, k = np.unique(counts, return_counts=True)
        last = {int(s): int(c) for s, c in zip(sizes, k)}
    return {"frames": int(nf), "n_spheres": int(np.sum(body[-1] >= 0)) if nf else 0,
            "time": [float(times[0]), float(times[-1])] if nf else [],
            "n_bodies": n_bodies, "largest_cluster": largest, "mean_cluster_size": mean,
            "cluster_sizes": last}


def _describe_checkpoint(path: str) -> str:
    with open_for_read(path) as f:
        ckpt = read_checkpoint(f[GROUP])
    n, d = ckpt["position"].shape
    extras = ", ".join(sorted(ckpt["per_particle"])) or "none"
    return "\n".join([
        f"{path}: standalone checkpoint",
        f"  scene: {_scene_name(ckpt['scene_yaml'])}  dimension: {d}",
        f"  particles: {n}" + ("" if (f := _radius_factor(ckpt["scene_yaml"])) is None else
                               f"  (radii enlarged f={f:g}: particles.generate.radius_factor)"),
        f"  time: {ckpt['time']:.6g}  step: {ckpt['step']}",
        "  counters: " + (", ".join(f"{k}={v}" for k, v in sorted(ckpt["counters"].items()))
                           or "none"),
        f"  per-particle: {extras}",
    ])


def _frames_text(header: dict) -> str:
    if header["time_range"] is None:
        return "  frames: 0"
    first, last = header["time_range"]
    return f"  frames: {header['n_frames']}  time {first:.6g} .. {last:.6g}"


def _checkpoints_text(path: str) -> str:
    with open_for_read(path) as f:
        count = checkpoint_count(f[GROUP])
        if count == 0:
            return "  checkpoints: 0"
        return f"  checkpoints: {count}  last at t = {read_checkpoint(f[GROUP])['time']:.6g}"


def _radius_factor(text: str) -> float | None:
    """The swarm's radius enlargement ``f`` of a scene text (:func:`hsim.disk.radius_factor`)."""
    from ..disk import radius_factor
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        return None
    particles = data.get("particles") if isinstance(data, dict) else None
    return radius_factor(particles.get("generate") if isinstance(particles, dict) else None)


def _scene_name(text: str) -> str:
    """The scene's ``name`` (top level or under ``scene:``), or a placeholder."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        return "(unparsable scene)"
    if isinstance(data, dict):
        for holder in (data, data.get("scene")):
            if isinstance(holder, dict) and holder.get("name"):
                return str(holder["name"])
    return "(unnamed)"


def _box_text(kind: str, size: np.ndarray | None) -> str:
    if size is None:
        return kind
    return f"{kind} " + " x ".join(f"{x:.6g}" for x in size)


def _observable_text(name: str, shape: tuple[int, ...]) -> str:
    return name if shape == () else f"{name}{list(shape)}"


def clump_info(path: str | os.PathLike, min_particles: int = 1, link: float | None = None
               ) -> dict:
    """The fragments of every frame of an H5MD trajectory (:func:`hsim.clumps.find_clumps`).

    The binding check uses the scene's ``gravity.G`` (none without gravity: contact groups
    only), a periodic box its minimum image, spheres' own spins the per-frame ``spin`` element
    if the run wrote one (with the scene's ``collisions.inertia_factor``, else 2/5 in 3D and
    1/2 in 2D), and merged-away rows (id < 0) are left out.

    Returns:
        ``dict(path, G, min_particles, link, frames)``, ``frames`` a list of one
        ``dict(time, step, particles, clumps, fragments, largest_fraction, shed_fraction,
        class, largest_count, largest_axes, largest_spin_period)`` per frame.
    """
    from hsim.clumps import DEFAULT_LINK, find_clumps

    link = DEFAULT_LINK if link is None else float(link)
    with open_for_read(path) as f:
        if "h5md" not in f:
            raise ValueError(f"{os.fspath(path)}: not an H5MD trajectory (clumps are found in "
                             "its frames)")
    header = read_header(path)
    G, q = _clump_parameters(header["scene_yaml"], header["dimension"])
    box = header["box_size"] if header["box_kind"] == "periodic" else None
    d = header["dimension"]
    frames = []
    with open_for_read(path) as f:
        traj = f[TRAJ]
        for row in range(_complete_frames(f)):
            x = traj["position/value"][row, :, :d]
            v = traj["velocity/value"][row, :, :d]
            rad = _particle_field(traj, "radius", row)
            mass = _particle_field(traj, "mass", row)
            spin = traj["spin/value"][row] if "spin" in traj else None
            present = _particle_field(traj, "id", row) >= 0
            if not np.all(present):
                x, v, rad, mass = x[present], v[present], rad[present], mass[present]
                spin = None if spin is None else spin[present]
            c = find_clumps(x, v, rad, mass, spin=spin, G=G, box=box, link=link,
                            min_particles=min_particles, inertia_factor=q)
            frames.append({"time": float(traj["position/time"][row]),
                           "step": int(traj["position/step"][row]),
                           "particles": int(len(x)), **c.summary()})
    return {"path": os.fspath(path), "G": G, "min_particles": int(min_particles),
            "link": link, "frames": frames}


def clump_text(info: dict) -> str:
    """:func:`clump_info` as a table, one line per frame."""
    lines = [f"{info['path']}: fragments of at least {info['min_particles']} particles "
             f"(contact link (1 + {info['link']:g})(R_i + R_j), "
             + (f"bound with G = {info['G']:g})" if info["G"] is not None else "no gravity)"),
             f"  {'time':>12} {'clumps':>7} {'fragments':>9} {'largest':>8} class"]
    for fr in info["frames"]:
        lines.append(f"  {fr['time']:12.6g} {fr['clumps']:7d} {fr['fragments']:9d} "
                     f"{fr['largest_fraction']:8.4f} {fr['class']}")
    if not info["frames"]:
        lines.append("  no frames")
    return "\n".join(lines)


def _clump_parameters(scene_yaml: str, dimension: int) -> tuple[float | None, float]:
    """``G`` of the scene's gravity (None without) and the spheres' inertia factor q."""
    try:
        data = yaml.safe_load(scene_yaml)
    except yaml.YAMLError:
        data = None
    data = data if isinstance(data, dict) else {}
    gravity = data.get("gravity")
    G = float(gravity.get("G", 1.0)) if isinstance(gravity, dict) else None
    collisions = data.get("collisions")
    q = collisions.get("inertia_factor") if isinstance(collisions, dict) else None
    return G, float(q) if q is not None else (0.4 if dimension == 3 else 0.5)


def _outcome_text(path: str) -> str | None:
    """``particles: 60 initial, 26 at the last frame; 42 outcomes (3 kept both bodies: ...),
    ids 0..101 of 240`` for a run with a genealogy (``collisions.model: outcome``), else None."""
    from .h5md import read_genealogy, read_last_frame
    try:
        g = read_genealogy(path)
    except ValueError:
        return None
    left = len(read_last_frame(path)["id"])
    return (f"  particles: {g.n_original} initial, {left} at the last frame; {g.n_events} "
            f"outcomes ({g.bounces} kept both bodies: bounces, whole hit-and-runs), ids "
            f"0..{g.next_id - 1} of {g.capacity}")


def genealogy_text(path: str | os.PathLike, body_id: int) -> str:
    """``hsim info FILE --genealogy ID``: the initial particles body ``body_id`` was made of,
    with their initial positions and velocities (from the first frame, or the first
    checkpoint), and the events of its line (:func:`hsim.genealogy.trace`)."""
    from ..genealogy import trace
    from ..laws import REGIMES
    from .h5md import read_genealogy
    path = os.fspath(path)
    g = read_genealogy(path)
    if not 0 <= body_id < g.next_id:
        raise ValueError(f"{path}: no body {body_id} (ids 0..{g.next_id - 1})")
    origin = trace(g, body_id)
    x0, v0 = _initial_states(path)
    alive = "present" if g.ended[body_id] == -1 else f"ended in event {int(g.ended[body_id])}"
    lines = [f"{path}: body {body_id} ({alive}), made of {len(origin)} initial particles",
             f"  mass at birth {g.birth_mass[body_id]:.6g}; initial particles' mass "
             f"{float(np.sum(g.birth_mass[origin])):.6g}"]
    for i in origin:
        lines.append(f"  particle {i}: m = {g.birth_mass[i]:.6g}  x0 = {_vec(x0[i])}  "
                     f"v0 = {_vec(v0[i])}")
    events, line, stack = set(), set(), [body_id]  # the body, its ancestors and their events
    while stack:
        i = stack.pop()
        if i in line:
            continue
        line.add(i)
        events.update(int(k) for k in g.events_of(i) if k != g.ended[i] or i == body_id)
        k = int(g.born[i])
        if k >= 0:
            stack.extend(int(p) for p in g.parents(k))
    table = g.table()
    for k in sorted(events):
        lines.append(f"  event {k}: t = {table['time'][k]:.6g}  "
                     f"{REGIMES[int(table['regime'][k])]}  v = {table['speed'][k]:.4g}  "
                     f"angle {table['angle_deg'][k]:.3g} deg  {table['parents'][k]} -> "
                     f"{table['children'][k]}  debris {table['debris_mass'][k]:.4g}")
    return "\n".join(lines)


def _initial_states(path: str) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities of the initial particles, by genealogy id: the rows of the
    first frame (or of the first checkpoint). Where the first frame gives several rows one id
    (rigid bodies, whose ids are bodies), the id's centre of mass and its velocity."""
    with open_for_read(path) as f:
        if "h5md" not in f:
            ckpt = read_checkpoint(f[GROUP], 0)
            return ckpt["position"], ckpt["velocity"]
        traj = f["particles/trajectory"]
        d = int(f["parameters/scene"].attrs["dimension"])
        x, v = traj["position/value"][0, :, :d], traj["velocity/value"][0, :, :d]
        if not isinstance(traj["id"], h5py.Group):
            return x, v
        ids = traj["id/value"][0]
        m = _particle_field(traj, "mass", 0)
    held = ids >= 0
    if len(np.unique(ids[held])) == int(np.sum(held)):  # one row per id: the rows themselves
        x0, v0 = np.full((ids.max() + 1, d), np.nan), np.full((ids.max() + 1, d), np.nan)
        x0[ids[held]], v0[ids[held]] = x[held], v[held]
        return x0, v0
    n = int(ids.max()) + 1
    w = np.bincount(ids[held], weights=m[held], minlength=n)
    x0 = np.stack([np.bincount(ids[held], weights=m[held] * x[held, k], minlength=n)
                   for k in range(d)], axis=1) / w[:, None]
    v0 = np.stack([np.bincount(ids[held], weights=m[held] * v[held, k], minlength=n)
                   for k in range(d)], axis=1) / w[:, None]
    return x0, v0


def _vec(v) -> str:
    return "(" + ", ".join(f"{float(x):.4g}" for x in v) + ")"
