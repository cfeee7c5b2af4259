"""One validation check and the recorder that prints and collects them.

A check is a row of ``validation.json``: ``{name, measured, expected, tolerance, passed,
wall_s, section, detail}``. Values that JSON cannot hold (numpy scalars, NaN, infinities) are
turned into plain numbers or strings.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass
class Check:
    """One validation check (a row of ``validation.json``)."""

    name: str
    measured: float | str | None
    expected: float | str | None
    tolerance: float | str | None
    passed: bool
    wall_s: float
    section: str = ""
    detail: dict = dataclasses.field(default_factory=dict)

    def row(self) -> dict:
        """The check as a JSON-ready mapping."""
        row = {"name": self.name, "measured": plain(self.measured),
               "expected": plain(self.expected), "tolerance": plain(self.tolerance),
               "passed": bool(self.passed), "wall_s": round(self.wall_s, 3),
               "section": self.section}
        if self.detail:
            row["detail"] = plain(self.detail)
        return row


def plain(x):
    """``x`` with numpy scalars made Python numbers and non-finite floats made strings."""
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return x


def fmt(x) -> str:
    """A value as the tables show it: five significant digits, or exponent notation."""
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if x == 0:
        return "0"
    if not math.isfinite(x):
        return str(x)
    if 1e-3 <= abs(x) < 1e5:
        return f"{x:.5g}"
    return f"{x:.3e}"


class Recorder:
    """Collects the checks of a run and prints each as it is made (unless ``quiet``)."""

    def __init__(self, quiet: bool = False):
        self.checks: list[Check] = []
        self.section = ""
        self.quiet = quiet
        self.wall_s = 0.0  # of the whole run, set by hsim.validation.run

    def _print(self, line):
        if not self.quiet:
            print(line, flush=True)

    def start(self, section: str):
        """Open a section: the checks added next belong to it."""
        self.section = section
        self._print(f"\n== {section}")
        self._print(f"{'check':<44} {'measured':>12} {'expected':>12} {'tolerance':>11}  "
                    f"{'':4} {'wall s':>7}")

    def add(self, name, measured, expected, tolerance, passed, wall_s, **detail) -> Check:
        """Record a check whose verdict the caller decided."""
        c = Check(name, measured, expected, tolerance, bool(passed), float(wall_s),
                  self.section, detail)
        self.checks.append(c)
        self._print(f"{name:<44} {fmt(measured):>12} {fmt(expected):>12} {fmt(tolerance):>11}  "
                    f"{'PASS' if passed else 'FAIL'} {wall_s:>7.1f}")
        return c

    def within(self, name, measured, expected, tolerance, wall_s, **detail) -> Check:
        """A check ``|measured − expected| ≤ tolerance``."""
        ok = measured is not None and bool(np.isfinite(measured)) \
            and abs(measured - expected) <= tolerance
        return self.add(name, measured, expected, tolerance, ok, wall_s, **detail)

    def below(self, name, measured, bound, wall_s, **detail) -> Check:
        """A check ``|measured| ≤ bound`` (expected 0)."""
        ok = bool(np.isfinite(measured)) and abs(measured) <= bound
        return self.add(name, measured, 0.0, bound, ok, wall_s, **detail)

    @property
    def failed(self) -> list[Check]:
        """The checks that failed so far."""
        return [c for c in self.checks if not c.passed]
