"""The validation run: the settings of the quick and the full run, and the driver that runs the
sections, writes the JSON and the report, and says whether every check passed."""
from __future__ import annotations

import time

from . import cooling, equilibrium, error_growth, extreme
from .checks import Recorder
from .report import write_json, write_report

SECTIONS = {"equilibrium": equilibrium, "cooling": cooling, "error": error_growth,
            "extreme": extreme}
DEFAULT_SECTIONS = ("equilibrium", "cooling", "error")

# Quick: a few minutes on two busy cores, the gate that CI runs. Full: the report's numbers.
SETTINGS = {
    "quick": {
        "eq_n": 1000, "eq_points": {3: (0.1, 0.2, 0.3, 0.4, 0.45),
                                    2: (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)},
        "eq_melt": 20, "eq_min": 100, "eq_melt_max_stages": 15,
        "eq_sample": 1.0, "eq_samples": 2000, "eq_snapshots": 20,
        "cool_n": 1000, "cool_dims": (3, 2), "cool_e": (0.9, 0.7, 0.5), "cool_replicas": 12,
        "err_collisions": 3 * 10 ** 6, "err_points": 12,
        "x_events": 300_000, "x_ratio_events": 20_000, "long": 10 ** 7, "stall_limit": 30.0,
    },
    "full": {
        "eq_n": 2000, "eq_points": {3: (0.1, 0.2, 0.3, 0.4, 0.45),
                                    2: (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)},
        "eq_melt": 20, "eq_min": 200, "eq_melt_max_stages": 30,
        "eq_sample": 2.0, "eq_samples": 5000, "eq_snapshots": 40,
        "cool_n": 2000, "cool_dims": (3, 2), "cool_e": (0.9, 0.7, 0.5), "cool_replicas": 24,
        "err_collisions": 3 * 10 ** 7, "err_points": 16,
        "x_events": 2 * 10 ** 6, "x_ratio_events": 50_000, "long": 10 ** 8, "stall_limit": 60.0,
    },
}


def run(sections=DEFAULT_SECTIONS, quick=False, json_path=None, report_path=None,
        settings=None, command="hsim validate", quiet=False) -> Recorder:
    """Run the ``sections`` (names of :data:`SECTIONS`) with the quick or full settings
    (``settings`` overrides some of them), print each check as it is made, and write
    ``json_path`` and ``report_path`` (with its figures beside it) if given.

    Returns the :class:`~hsim.validation.checks.Recorder`; its ``failed`` lists the failed
    checks.
    """
    unknown = sorted(set(sections) - set(SECTIONS))
    if unknown:
        raise ValueError(f"unknown validation sections {unknown}; expected some of "
                         f"{sorted(SECTIONS)}")
    cfg = dict(SETTINGS["quick" if quick else "full"], **(settings or {}))
    cfg["figures"] = None if report_path is None else str(_parent(report_path))
    rec = Recorder(quiet=quiet)
    outputs = {}
    t0 = time.perf_counter()
    for name in sections:
        module = SECTIONS[name]
        outputs[module.TITLE] = module.run(rec, cfg)
    wall = time.perf_counter() - t0
    if json_path is not None:
        write_json(json_path, rec.checks, command, wall)
    if report_path is not None:
        write_report(report_path, rec.checks, outputs, command, quick, wall)
    rec.wall_s = wall
    return rec


def _parent(path):
    from pathlib import Path
    return Path(path).parent
