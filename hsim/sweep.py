"""Parameter sweeps: a grid of scene overrides run as independent simulations (``hsim sweep``).

A sweep file names a base scene and the overrides that vary; every combination is one run::

    base: configs/three_ball_collapse.yaml   # a scene file (relative to the working directory)
                                             # or an inline scene mapping
    set:                                     # overrides for every run (optional)
      run.until: 100.0
      collapse: {burst: 500, window: 0.0, speed_floor: 0.0}
    grid:                                    # the Cartesian product of these lists
      collisions.e: [0.05, 0.07, 0.075]
      particles.generate.n: [1000, 4000]
    zip:                                     # optional groups whose lists vary together
      - particles.position: [[[0.0], [2.0], [4.3]], [[0.0], [2.0], [4.5]]]
        particles.velocity: [[[0.9], [-0.1], [-0.8]], [[0.9], [-0.1], [-0.8]]]
        _start: [config, wider]              # a key starting with "_" is a label: table only
    seed: {salt: 0, by: [particles.generate.n], keys: [particles.generate.seed]}   # optional
    output: {dir: sweep, table: sweep.csv}   # runs/<id>.json per run, and the table (.csv/.json)

Each key is a ``key.path`` of the scene and each value is applied exactly as ``hsim run --set
key.path=value`` applies it (:func:`hsim.scene.apply_overrides`; the value is written as JSON,
which is YAML). The grid varies its last key fastest, then the ``zip`` groups are crossed with it
in the order written; runs are numbered ``0000, 0001, ...`` in that order.

**Seeds.** A run's seed is a pure function of its parameters, so a rerun, on any executor and in
any order, repeats every run bit for bit::

    seed = int.from_bytes(sha256(canonical).digest()[:8], "big") >> 1      # 0 <= seed < 2**63
    canonical = json.dumps({"salt": salt, "params": {key: value for key in by}},
                           sort_keys=True, separators=(",", ":"))

``by`` chooses which parameters the seed depends on. By default it is every varying key
(labels included) except the numerical settings of :data:`NUMERICAL` (the kick step, the
opening angle, the gravity method, the engine, the collapse tolerances, the end of the run and
the output): a convergence study in ``gravity.dt`` or ``gravity.theta`` starts every point from
the same initial state, while a grid over ``collisions.e`` or ``particles.generate.n`` draws an
independent state per value. ``by: []`` holds the initial state fixed across every point;
``by: [collisions.e]`` gives the same initial gas at every value of the other keys (e.g. the
same gas with and without the TC model). The seed is written into ``seed.keys`` (default
``run.seed``, plus ``particles.generate.seed`` when the scene generates its particles), except
into a key the sweep sets itself. ``salt`` draws another, equally reproducible, ensemble.

**Execution.** Runs go to a ``concurrent.futures`` process pool by default (``workers``,
default the number of CPUs; the first run of each kind of scene runs in the calling process
first, so that a cold numba cache is filled once, not by every worker), to a Dask cluster (``scheduler`` address, or ``dask_local`` workers
of a ``LocalCluster``; needs the ``sweep`` extra: ``pip install 'hsim[sweep]'``), or run in
this process (``executor="serial"``). Workers receive the fully merged scene as data, so they
need no shared file system; the client writes ``<dir>/runs/<id>.json`` for each run as it
finishes (``{"id", "params", "seed", "overrides", "summary", "error"}``) and the table at the end.
A scene with an ``output`` section gets a trajectory per run, ``<dir>/runs/<id>.h5``. A run that
fails (e.g. overlapping generated particles) is recorded with status ``error`` and its message;
the others go on.

Every run is validated before any of them starts: a bad sweep file or a grid value the scene
rejects raises :class:`SweepError` naming the sweep key, e.g. ``grid.collisions.e[1]: got 1.5;
expected a number in [0, 1] (collisions.e of run 0001)``.
"""
from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import Field, field_validator, model_validator

from .errors import SceneError, short_repr
from .scene import _KEY_PATH, _Section, apply_overrides, load_scene, read_yaml_mapping

__all__ = ["Sweep", "SweepError", "SweepResult", "derive_seed", "expand", "format_table",
           "load_sweep", "run_sweep"]

EXECUTORS = ("process", "dask", "serial")
NUMERICAL = ("engine", "gravity.dt", "gravity.theta", "gravity.method", "collapse", "run.until",
             "run.max_events", "output")
"""Key paths (and their sub-keys) that set how a run is computed, not what is simulated: by
default they do not enter the seed, so that varying them keeps the initial state."""
TABLE_COLUMNS = ("status", "time", "events", "collisions", "collisions_per_particle",
                 "energy_ratio", "energy_error", "collapse_time", "collapse_particles", "collapse_burst",
                 "wall_s")
"""Summary columns of the table after the id, the parameters and the seed (see :func:`row_of`)."""


class SweepError(SceneError):
    """A sweep file (or one of its runs' scenes) is invalid; ``path`` is the sweep key."""


def _check_key(key: str) -> str:
    if not (isinstance(key, str) and _KEY_PATH.match(key.lstrip("_"))):
        raise SceneError(str(key), key, "a key path such as collisions.e (letters, digits, _ "
                                        "and dots; a leading _ marks a label)")
    return key


class SeedRule(_Section):
    """Where a run's derived seed goes and what it depends on (see the module docstring)."""

    salt: int = Field(0, ge=0, description="a whole number >= 0")
    by: list[str] | None = Field(None, description="a list of the sweep's varying keys")
    keys: list[str] | None = Field(None, description="a list of scene key paths such as "
                                                     "particles.generate.seed")

    @field_validator("keys")
    @classmethod
    def _keys_are_paths(cls, keys):
        for i, key in enumerate(keys):
            if not (isinstance(key, str) and _KEY_PATH.match(key)):
                raise SceneError(f"[{i}]", key, "a scene key path such as run.seed")
        return keys


class SweepOutput(_Section):
    """Where the per-run summaries and the table go."""

    dir: str = Field("sweep", min_length=1, description="a directory path")
    table: str = Field("sweep.csv", pattern=r"(?i)\.(csv|json)$",
                       description="a file name ending in .csv or .json")


class Sweep(_Section):
    """A sweep file (the YAML in the module docstring, key for key)."""

    name: str | None = Field(None, description="a text label")
    base: str | dict[str, Any] = Field(description="a scene file path or an inline scene mapping")
    set: dict[str, Any] = Field(default_factory=dict,
                                description="a mapping of key.path: value applied to every run")
    grid: dict[str, list[Any]] = Field(default_factory=dict,
                                       description="a mapping of key.path: [values, ...]")
    zip: list[dict[str, list[Any]]] = Field(
        default_factory=list, description="a list of mappings of key.path: [values, ...] whose "
                                          "lists have one length")
    seed: SeedRule = Field(default_factory=SeedRule,
                           description="a mapping such as {salt: 0, by: [collisions.e]}")
    output: SweepOutput = Field(default_factory=SweepOutput,
                                description="a mapping such as {dir: sweep, table: sweep.csv}")
    workers: int | None = Field(None, ge=1, description="a whole number of worker processes >= 1")

    @field_validator("set")
    @classmethod
    def _set_keys(cls, values):
        for key in values:
            if key.startswith("_"):
                raise SceneError(key, values[key], "a scene key path (labels belong in grid or zip)")
            _check_key(key)
        return values

    @field_validator("grid")
    @classmethod
    def _grid_lists(cls, values):
        for key, items in values.items():
            _check_key(key)
            if not items:
                raise SceneError(key, items, "a non-empty list of values")
        return values

    @field_validator("zip")
    @classmethod
    def _zip_groups(cls, groups):
        for g, group in enumerate(groups):
            if not group:
                raise SceneError(f"[{g}]", group, "a mapping of key.path: [values, ...]")
            lengths = {key: len(items) for key, items in group.items()}
            for key in group:
                _check_key(key)
                if not group[key]:
                    raise SceneError(f"[{g}].{key}", group[key], "a non-empty list of values")
            first = next(iter(group))
            for key, n in lengths.items():
                if n != lengths[first]:
                    raise SceneError(f"[{g}].{key}", group[key],
                                     f"a list of {lengths[first]} values, as long as {first} "
                                     "(zip varies its keys together)")
        return groups

    @model_validator(mode="after")
    def _each_key_once(self) -> Sweep:
        seen = {key: "set" for key in self.set}
        for key in self.grid:
            if key in seen:
                raise SceneError(f"grid.{key}", self.grid[key], f"a key not also in {seen[key]}")
            seen[key] = "grid"
        for g, group in enumerate(self.zip):
            for key in group:
                if key in seen:
                    raise SceneError(f"zip[{g}].{key}", group[key],
                                     f"a key not also in {seen[key]}")
                seen[key] = f"zip[{g}]"
        for i, key in enumerate(self.seed.by or []):
            if key not in seen or seen[key] == "set":
                raise SceneError(f"seed.by[{i}]", key, "one of the varying keys: "
                                 + (", ".join(k for k, where in seen.items() if where != "set")
                                    or "(none)"))
        return self

    def varying(self) -> list[str]:
        """The grid's keys, then each zip group's, in the order written."""
        return list(self.grid) + [key for group in self.zip for key in group]


def load_sweep(source: str | Path | Mapping[str, Any]) -> Sweep:
    """Read and validate a sweep (a YAML path or a mapping); raises :class:`SweepError`."""
    if isinstance(source, Mapping):
        data = source
    else:
        data = read_yaml_mapping(source, "sweep", "a mapping with base and grid", SweepError)
    try:
        return Sweep.model_validate(data)
    except SceneError as err:
        raise SweepError(err.path, err.value, err.expected) from None


def derive_seed(params: Mapping[str, Any], salt: int = 0) -> int:
    """The seed of a run with these parameters (formula in the module docstring)."""
    canonical = json.dumps({"salt": salt, "params": dict(params)}, sort_keys=True,
                           separators=(",", ":"))
    return int.from_bytes(hashlib.sha256(canonical.encode()).digest()[:8], "big") >> 1


def is_numerical(key: str) -> bool:
    """Whether ``key`` is (under) one of the numerical settings of :data:`NUMERICAL`."""
    return any(key == k or key.startswith(k + ".") for k in NUMERICAL)


def _override(key: str, value: Any) -> str:
    """``key=value`` in the form :func:`hsim.scene.apply_overrides` parses (JSON is YAML)."""
    return f"{key}={json.dumps(value, allow_nan=False)}"


def _base_mapping(sweep: Sweep) -> dict[str, Any]:
    if isinstance(sweep.base, dict):
        return sweep.base
    return dict(read_yaml_mapping(sweep.base, "base", "a mapping of scene sections",
                                  SweepError))


def expand(sweep: Sweep) -> list[dict[str, Any]]:
    """Every run of the sweep, validated: ``{id, params, seed, overrides, scene}`` each.

    ``scene`` is the merged raw scene mapping a worker runs; ``params`` the varying keys'
    values (labels included); ``overrides`` the ``key=value`` strings applied to the base.
    Raises :class:`SweepError` naming the sweep key whose value the scene rejects.
    """
    base = _base_mapping(sweep)
    where = {key: f"set.{key}" for key in sweep.set}
    axes = [[((key, value, f"grid.{key}[{i}]"),) for i, value in enumerate(values)]
            for key, values in sweep.grid.items()]
    for g, group in enumerate(sweep.zip):
        n = len(next(iter(group.values())))
        axes.append([tuple((key, values[i], f"zip[{g}].{key}[{i}]")
                           for key, values in group.items()) for i in range(n)])
    runs = []
    for index, combo in enumerate(itertools.product(*axes)):
        run_id = f"{index:04d}"
        entries = [entry for part in combo for entry in part]
        params = {key: value for key, value, _ in entries}
        origin = dict(where)
        origin.update({key: path for key, _, path in entries})
        by = sweep.seed.by if sweep.seed.by is not None else [
            key for key in params if not is_numerical(key)]
        seed = derive_seed({key: params[key] for key in by}, sweep.seed.salt)
        overrides = [_override(k, v) for k, v in sweep.set.items()]
        overrides += [_override(k, v) for k, v in params.items() if not k.startswith("_")]
        merged = _merged(base, overrides, origin, run_id)
        for key in _seed_keys(sweep, merged):
            if key not in origin:
                overrides.append(_override(key, seed))
        merged = _merged(base, overrides, origin, run_id)
        if isinstance(merged.get("output"), Mapping):  # one trajectory per run
            out = str(Path(sweep.output.dir) / "runs" / f"{run_id}.h5")
            overrides.append(_override("output.path", out))
            merged = _merged(base, overrides, origin, run_id)
        runs.append({"id": run_id, "params": params, "seed": seed, "overrides": overrides,
                     "scene": merged})
    return runs


def _seed_keys(sweep: Sweep, merged: Mapping[str, Any]) -> list[str]:
    if sweep.seed.keys is not None:
        return sweep.seed.keys
    keys = ["run.seed"]
    particles = merged.get("particles")
    if isinstance(particles, Mapping) and isinstance(particles.get("generate"), Mapping):
        keys.append("particles.generate.seed")
    return keys


def _merged(base, overrides, origin, run_id):
    """The base with the overrides, checked against the scene schema (errors name the sweep key)."""
    try:
        merged = apply_overrides(base, overrides)
        load_scene(merged)
    except SceneError as err:
        key = next((k for k in sorted(origin, key=len, reverse=True)
                    if err.path == k or err.path.startswith((k + ".", k + "["))), None)
        if key is None:
            raise SweepError("base", err.path, f"a valid scene for run {run_id}: {err}") from None
        raise SweepError(origin[key], err.value,
                         f"{err.expected} ({err.path} of run {run_id})") from None
    return merged


# --- running -----------------------------------------------------------------------------


def run_task(task: Mapping[str, Any]) -> dict[str, Any]:
    """Run one expanded run in this process; returns ``{id, summary, error}``.

    The run goes to ``run.until`` and/or ``run.max_events``, as ``hsim run`` does. Top-level,
    so that process pools and Dask can ship it.
    """
    from .simulation import Simulation

    try:
        sim = Simulation(task["scene"])
        run = sim.scene.run
        if sim.scene.output is not None:
            Path(sim.scene.output.path).parent.mkdir(parents=True, exist_ok=True)
            sim.attach_output()
        try:
            sim.run(until=run.until, events=run.max_events)
        finally:
            sim.close()
        return {"id": task["id"], "summary": _plain(sim.summary()), "error": None}
    except Exception as err:  # noqa: BLE001 - recorded in the table; the other runs go on
        return {"id": task["id"], "summary": None, "error": f"{type(err).__name__}: {err}"}


def _plain(value):
    """Summaries as JSON data (numpy arrays and scalars to lists and numbers)."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


class SweepResult:
    """The finished sweep: ``rows`` (one dict per run, in run order), ``runs`` (the expanded
    runs with their ``summary`` and ``error``) and the ``table`` path."""

    def __init__(self, sweep, runs, table):
        self.sweep = sweep
        self.runs = runs
        self.table = table
        self.rows = [row_of(sweep, run) for run in runs]

    @property
    def failed(self):
        """The runs that raised (their ``error`` says why)."""
        return [run for run in self.runs if run["error"] is not None]


def row_of(sweep: Sweep, run: Mapping[str, Any]) -> dict[str, Any]:
    """One table row: id, parameters, seed, then :data:`TABLE_COLUMNS` from the summary.

    ``collisions_per_particle`` is ``2 C / N``; ``energy_ratio`` is ``E_final / E_initial``
    (empty with gravity, where the total energy has no fixed sign and the ratio means nothing);
    ``energy_error`` is the summary's relative energy error (dissipation accounted for);
    ``collapse_*`` are the collapse report's time, number of particles involved and
    ``collisions_in_burst`` (empty without a collapse).
    """
    row = {"id": run["id"], **run["params"], "seed": run["seed"]}
    s = run.get("summary")
    if s is None:
        row.update({c: None for c in TABLE_COLUMNS})
        row["status"] = "error"
        row["error"] = run.get("error")
        return row
    c = s.get("collapse") or {}
    n = s["n_particles"]
    row.update({
        "status": s["status"], "time": s["time"], "events": s["events"],
        "collisions": s["collisions"],
        "collisions_per_particle": 2.0 * s["collisions"] / n if n else 0.0,
        "energy_ratio": (s["energy_final"] / s["energy_initial"]
                         if s["energy_initial"] and s.get("potential_energy") is None else None),
        "energy_error": s.get("energy_error"),
        "collapse_time": c.get("time"),
        "collapse_particles": len(c["particles"]) if c else None,
        "collapse_burst": c.get("collisions_in_burst"),
        "wall_s": s["wall_s"],
    })
    row["error"] = None
    return row


def run_sweep(sweep: Sweep | str | Path | Mapping[str, Any], *, executor: str | None = None,
              workers: int | None = None, scheduler: str | None = None,
              dask_local: int | None = None, out_dir: str | Path | None = None,
              progress: bool = True) -> SweepResult:
    """Run every combination of a sweep; write each run's JSON and the table.

    Args:
        sweep: a :class:`Sweep`, a sweep YAML path or a mapping.
        executor: ``"process"`` (default), ``"dask"`` (implied by ``scheduler`` or
            ``dask_local``) or ``"serial"`` (this process, in order).
        workers: process-pool size (default ``sweep.workers``, else the number of CPUs).
        scheduler: address of a running Dask scheduler, e.g. ``"tcp://10.0.0.5:8786"``.
        dask_local: start a Dask ``LocalCluster`` of this many single-threaded workers.
        out_dir: overrides ``output.dir``.
        progress: show a tqdm bar of finished runs on stderr.

    Example:
        >>> result = run_sweep({"base": "configs/three_ball_collapse.yaml",
        ...                     "grid": {"collisions.e": [0.05, 0.5]}}, executor="serial",
        ...                    out_dir="/tmp/sweep", progress=False)  # doctest: +SKIP
        >>> [row["status"] for row in result.rows]  # doctest: +SKIP
        ['collapsed', 'completed']
    """
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    if out_dir is not None:
        sweep = sweep.model_copy(update={"output": sweep.output.model_copy(
            update={"dir": str(out_dir)})})
    if scheduler is not None and dask_local is not None:
        raise ValueError("sweep: give --scheduler ADDRESS or --dask-local N, not both")
    if executor is None:
        executor = "dask" if (scheduler is not None or dask_local is not None) else "process"
    if executor not in EXECUTORS:
        raise ValueError(f"sweep executor: got {executor!r}; expected one of "
                         f"{', '.join(EXECUTORS)}")
    if dask_local is not None and dask_local < 1:
        raise ValueError(f"sweep --dask-local: got {dask_local}; expected a whole number >= 1")
    runs = expand(sweep)
    out = Path(sweep.output.dir)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    by_id = {run["id"]: run for run in runs}
    bar = _bar(len(runs), progress)

    def finished(result):
        run = by_id[result["id"]]
        run["summary"], run["error"] = result["summary"], result["error"]
        record = {k: run[k] for k in ("id", "params", "seed", "overrides", "summary", "error")}
        (out / "runs" / f"{run['id']}.json").write_text(json.dumps(record, indent=2))
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"{run['id']}: {_status(run)}", refresh=False)

    tasks = [{"id": run["id"], "scene": run["scene"]} for run in runs]
    try:
        if executor == "serial":
            for task in tasks:
                finished(run_task(task))
        elif executor == "process":
            _run_processes(tasks, workers or sweep.workers or os.cpu_count() or 1, finished)
        else:
            _run_dask(tasks, scheduler, dask_local, finished)
    finally:
        if bar is not None:
            bar.close()
    table = out / sweep.output.table
    result = SweepResult(sweep, runs, table)
    write_table(result.rows, table)
    return result


def _status(run):
    if run["error"] is not None:
        return "error"
    return run["summary"]["status"]


def _bar(total, progress):
    if not progress:
        return None
    from tqdm import tqdm
    return tqdm(total=total, unit="run", desc="sweep", dynamic_ncols=True, file=sys.stderr)


def _kind(scene):
    """What decides which compiled loop a scene needs (dimension, box, model, collapse)."""
    box = scene.get("box") if isinstance(scene.get("box"), Mapping) else {}
    coll = scene.get("collisions") if isinstance(scene.get("collisions"), Mapping) else {}
    collapse = scene.get("collapse") if isinstance(scene.get("collapse"), Mapping) else {}
    return json.dumps([scene.get("dimension"), box.get("kind"), coll.get("model"),
                       coll.get("e") == 1, sorted(k for k, v in collapse.items()
                                                  if k in ("tc", "min_travel", "detect")
                                                  and v is not None)], default=str)


def _run_processes(tasks, workers, finished):
    """A ``ProcessPoolExecutor`` of fresh (spawned) interpreters; results as they come.

    The first run of each kind of scene goes first, in this process: on a cold numba cache it
    compiles the loop once and writes it to the on-disk cache, which every worker then loads,
    instead of each worker compiling the same loop at the same time.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    first = {}
    for task in tasks:
        first.setdefault(_kind(task["scene"]), task)
    for task in first.values():
        finished(run_task(task))
    warm = {id(task) for task in first.values()}
    tasks = [task for task in tasks if id(task) not in warm]
    if not tasks:
        return
    workers = max(1, min(workers, len(tasks)))
    context = multiprocessing.get_context("spawn")  # no inherited threads or locks
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = [pool.submit(run_task, task) for task in tasks]
        for future in as_completed(futures):
            finished(future.result())


def _run_dask(tasks, scheduler, dask_local, finished):
    """Submit every run to a Dask cluster (an address, or a LocalCluster started here)."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ValueError("sweep on Dask needs dask.distributed: pip install 'hsim[sweep]'") \
            from None
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=dask_local or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, dashboard_address=None)
    try:
        with Client(cluster if cluster is not None else scheduler) as client:
            futures = [client.submit(run_task, task, key=f"hsim-run-{task['id']}", pure=False)
                       for task in tasks]
            for future in as_completed(futures):
                finished(future.result())
    finally:
        if cluster is not None:
            cluster.close()


# --- the table ---------------------------------------------------------------------------


def write_table(rows: list[dict[str, Any]], path: str | Path) -> None:
    """The table as CSV (list and mapping values as JSON text) or JSON, by the file's suffix."""
    path = Path(path)
    if path.suffix.lower() == ".json":
        path.write_text(json.dumps(rows, indent=2))
        return
    columns = list(dict.fromkeys(key for row in rows for key in row))
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: json.dumps(v) if isinstance(v, (list, dict)) else
                             ("" if v is None else v) for k, v in row.items()})


def format_table(rows: list[dict[str, Any]], columns: list[str] | None = None) -> str:
    """A fixed-width text table of the rows (long values shortened)."""
    if not rows:
        return "(no runs)"
    if columns is None:
        columns = [c for c in dict.fromkeys(k for row in rows for k in row)
                   if c not in ("seed", "error") and any(row.get(c) is not None for row in rows)]
        if any(row.get("error") for row in rows):
            columns.append("error")
    cells = [[_cell(row.get(c)) for c in columns] for row in rows]
    widths = [max(len(c), *(len(r[k]) for r in cells)) for k, c in enumerate(columns)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(columns, widths))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(r, widths)) for r in cells]
    return "\n".join(lines)


def _cell(value):
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else str(value)
    if isinstance(value, (list, dict)):
        return short_repr(value)[:24]
    return str(value)[:60]
