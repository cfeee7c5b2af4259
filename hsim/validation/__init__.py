"""Physics validation of hsim: known results reproduced, round-off measured, extreme cases tried.

``hsim validate`` (or :func:`run`) runs the sections and prints every check, its ``measured``,
``expected`` and ``tolerance`` values, PASS or FAIL and its wall time; ``--json`` writes them
as ``{"checks": [{name, measured, expected, tolerance, passed, wall_s, section, detail}]}``,
``--report`` a markdown report with figures. The theory is :mod:`hsim.theory`
(docs/theory.md §3–5); units σ = m = T0 = 1. One module per section:

- :mod:`~hsim.validation.equilibrium`: elastic hard spheres and disks against Enskog,
  Carnahan–Starling and Henderson, the pressure–collision-rate identity and Maxwell;
- :mod:`~hsim.validation.cooling`: homogeneous cooling against Haff's law with the Sonine
  correction;
- :mod:`~hsim.validation.error_growth`: the energy error and momentum drift against run time;
- :mod:`~hsim.validation.extreme` (``--extreme``): stiff and extreme scenes.

:mod:`~hsim.validation.report` writes the outputs, :mod:`~hsim.validation.stats` holds the
statistics (blocked standard errors, the Kolmogorov–Smirnov test, Bragg peaks).
"""
from .suite import DEFAULT_SECTIONS, SECTIONS, SETTINGS, run

__all__ = ["DEFAULT_SECTIONS", "SECTIONS", "SETTINGS", "run"]
