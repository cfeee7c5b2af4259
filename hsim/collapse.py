"""Inelastic collapse handling: the scene's ``collapse`` section turned into engine settings.

:class:`CollapseRule` holds the compile-time mode (:mod:`hsim.engine.collapse` bits), the
parameter vector the kernels read and the elastic parameters a TC collision uses, and turns the
loop's raw report into the dictionary users see (:meth:`CollapseRule.report`).

Why these criteria: in an inelastic collapse (McNamara & Young 1992; `docs/theory.md` §3) gaps,
relative speeds and the times between collisions of the particles involved shrink geometrically,
so a particle soon collides many times in a row within a vanishing window, or at approach
speeds below what double precision resolves against the particles' own speeds. ``burst`` such
collisions in a row are not physics any more but the onset of round-off: the run stops (or
raises) there with a report, instead of stalling or continuing from garbage.
"""
import numpy as np

from .engine import collapse as kernels
from .errors import SimulationError

WINDOW_FACTOR = 1e-9  # default window: this fraction of σ_min / v_rms of the initial state


class CollapseError(SimulationError):
    """A collapse was detected under ``collapse.action: error``; ``.report`` says where."""

    def __init__(self, report):
        self.report = report
        super().__init__(
            f"inelastic collapse at t = {report['time']:.17g}: particle {report['trigger']} "
            f"collided {report['consecutive']} times in a row within "
            f"{report['window']:.3g} (or below the speed floor); {len(report['particles'])} "
            f"particles, {report['collisions_in_burst']} collisions in the burst, last gap "
            f"{report['last_gap']:.3g}, last approach speed {report['last_relative_speed']:.3g}. "
            "Use collapse.action: tc (with tc or min_travel) to regularise it.")


class CollapseRule:
    """The engine-side form of a scene's ``collapse`` section for one system and resolver."""

    def __init__(self, cfg, system, resolver, min_speed=None):
        self.action = cfg.action
        mode = kernels.DETECT if cfg.detect else 0
        if cfg.tc is not None or cfg.min_travel is not None or min_speed is not None:
            mode |= kernels.TC
        self.mode = mode
        self.window = (float(cfg.window) if cfg.window is not None
                       else default_window(system.vel, system.rad))
        self.params = np.array([self.window, cfg.speed_floor, cfg.burst,
                                cfg.tc if cfg.tc is not None else 0.0,
                                cfg.min_travel if cfg.min_travel is not None else 0.0,
                                min_speed if min_speed is not None else 0.0, cfg.gap_floor])
        self.elastic_params = resolver.params
        if mode & kernels.TC:
            elastic = resolver.elastic_params()
            if elastic is None:
                raise ValueError(f"collapse.action: got 'tc'; expected a collisions model with a "
                                 f"restitution coefficient (the {resolver.name} model has none "
                                 "to make elastic)")
            self.elastic_params = np.ascontiguousarray(elastic, dtype=np.float64)
        self.raw = np.zeros(kernels.REPORT_SIZE)

    def report(self, system, origin):
        """The collapse report: time, particles involved, burst size, last gap and speed."""
        r = self.raw
        trigger = int(r[kernels.R_TRIGGER])
        t_burst = r[kernels.R_TBURST]
        involved = np.flatnonzero((system.cint[:, kernels.BURST] > 0)
                                  & (system.cstate[:, kernels.TLAST] >= t_burst))
        return {
            "time": float(origin + r[kernels.R_TIME]),
            "trigger": trigger, "partner": int(r[kernels.R_PARTNER]),
            "particles": involved.tolist(),
            "consecutive": int(r[kernels.R_BURST]),
            "collisions_in_burst": int(r[kernels.R_COLLISIONS]),
            "burst_began": float(origin + t_burst),
            "last_gap": float(r[kernels.R_GAP]),
            "last_relative_speed": float(r[kernels.R_SPEED]),
            "window": float(self.window),
        }


def default_window(velocity, radius):
    """``WINDOW_FACTOR · σ_min / v_rms`` of the particles with these velocities and radii: a
    tiny fraction of the time to cross a diameter."""
    velocity = np.asarray(velocity, dtype=np.float64)
    if len(velocity) == 0:
        return 0.0
    v2 = float(np.mean(np.sum(velocity ** 2, axis=1)))
    if v2 == 0.0:
        return 0.0
    return float(WINDOW_FACTOR * 2.0 * float(np.min(radius)) / np.sqrt(v2))
