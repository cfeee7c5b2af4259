"""Export an H5MD trajectory to GSD, HOOMD-blue's format, which OVITO reads natively.

Conventions of the exported file:

- HOOMD boxes are centred on the origin while hsim's periodic and walled boxes span ``[0, L)``,
  so positions are shifted by ``-L/2``. An open box becomes the bounding box of the spheres over
  all frames, centred on the origin.
- 2-D runs have ``configuration.dimensions = 2``, ``Lz = 0`` (HOOMD's 2-D box, which gsd also
  infers from ``Lz = 0``) and ``z = 0``.
- 1-D runs are written as 2-D runs along x with ``y = 0`` and ``Ly`` = the largest diameter
  (1.0 if every radius is 0), so a viewer shows them as a row of discs.
- Positions, velocities, ``diameter = 2 radius`` and mass are float32; every particle has type
  ``"A"``; ``configuration.step`` is the H5MD step.
- Merging runs (per-frame ``id``, −1 for a sphere merged away): each frame holds only the
  spheres present, with their per-frame mass and radius, so ``N`` falls from frame to frame;
  the GSD ``particles.body`` of a sphere is then its id, so the spheres can be followed.
- Aggregate runs (per-frame ``body``): ``particles.body`` is each sphere's body id (the lowest
  sphere index in its body; a monomer is ``-1``, HOOMD's "no body").
"""
from __future__ import annotations

import os
from typing import Any

import numpy as np

from .h5md import read_header, read_trajectory


def export_gsd(h5_path: str | os.PathLike, gsd_path: str | os.PathLike) -> int:
    """Write every complete frame of an H5MD trajectory to a GSD file; return the frame count."""
    hoomd = _gsd_hoomd()
    header = read_header(h5_path)
    traj = read_trajectory(h5_path)
    if len(traj["time"]) == 0:
        raise ValueError(f"{os.fspath(h5_path)}: no frames to export")
    present = (traj["id"] >= 0 if "id" in traj
               else np.ones(traj["position"].shape[:2], dtype=bool))
    box, centre = _box(header, traj["position"], present, traj.get("radius"))
    with hoomd.open(os.fspath(gsd_path), "w") as out:
        for k in range(len(traj["time"])):
            rows = present[k]
            out.append(_frame(hoomd, header, box, int(traj["step"][k]),
                              traj["position"][k][rows] - centre, traj["velocity"][k][rows],
                              _per_frame(header, traj, k, rows)))
    return len(traj["time"])


def _per_frame(header: dict[str, Any], traj: dict[str, np.ndarray], k: int,
               rows: np.ndarray) -> dict[str, np.ndarray]:
    """Mass, radius and body ids of the rows of frame ``k`` that are exported."""
    mass = traj["mass"][k] if "mass" in traj else header["mass"]
    radius = traj["radius"][k] if "radius" in traj else header["radius"]
    out = {"mass": np.asarray(mass)[rows], "radius": np.asarray(radius)[rows]}
    if "id" in traj:
        out["body"] = traj["id"][k][rows]
    elif "body" in traj:
        body = np.asarray(traj["body"][k], dtype=np.int64)
        sizes = np.bincount(body, minlength=len(body))
        out["body"] = np.where(sizes[body] > 1, body, -1)[rows]
    return out


def _gsd_hoomd():
    try:
        import gsd.hoomd
    except ImportError as error:
        raise ImportError("export_gsd needs the optional gsd package: install hsim[gsd] "
                          "(pip install 'hsim[gsd]')") from error
    return gsd.hoomd


def _box(header: dict[str, Any], positions: np.ndarray, present: np.ndarray,
         radii: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """HOOMD box ``[Lx, Ly, Lz, 0, 0, 0]`` and the centre ``(d,)`` to subtract from positions
    (of the spheres ``present`` in each frame; ``radii`` per frame when they change)."""
    d, radius = header["dimension"], header["radius"]
    if header["box_size"] is not None:
        lengths = header["box_size"]
        centre = lengths / 2
    else:
        r = (radius[None, :] if radii is None else radii)[:, :, None]
        mask = present[:, :, None]
        lo = np.where(mask, positions - r, np.inf).min(axis=(0, 1))
        hi = np.where(mask, positions + r, -np.inf).max(axis=(0, 1))
        lengths = np.where(hi > lo, hi - lo, 1.0)
        centre = (lo + hi) / 2
    box = np.zeros(6)
    box[:d] = lengths
    if d == 1:
        widest = 2 * radius.max() if radius.size else 0.0
        box[1] = widest if widest > 0 else 1.0
    return box, centre


def _padded(array: np.ndarray) -> np.ndarray:
    out = np.zeros((array.shape[0], 3), dtype=np.float32)
    out[:, :array.shape[1]] = array
    return out


def _frame(hoomd, header: dict[str, Any], box: np.ndarray, step: int,
           position: np.ndarray, velocity: np.ndarray, per: dict[str, np.ndarray]):
    frame = hoomd.Frame()
    frame.configuration.step = step
    frame.configuration.dimensions = 3 if header["dimension"] == 3 else 2
    frame.configuration.box = box.astype(np.float32)
    particles = frame.particles
    n = len(position)
    particles.N = n
    particles.types = ["A"]
    particles.typeid = np.zeros(n, dtype=np.uint32)
    particles.position = _padded(position)
    particles.velocity = _padded(velocity)
    particles.diameter = (2 * per["radius"]).astype(np.float32)
    particles.mass = per["mass"].astype(np.float32)
    if "body" in per:
        particles.body = per["body"].astype(np.int32)
    return frame
