"""Self-gravity between events: kick–drift–kick leapfrog (pkdgrav; Richardson et al. 2000).

A step of length ``h`` is: half-kick ``v += a(x) h/2``, drift for ``h`` with the event engine
(every collision exact along straight lines), half-kick ``v += a(x') h/2``. The driver
(:class:`hsim.Simulation`) schedules a *kick* system event (:class:`hsim.schedule.Kick`) at the
end of each step; there the closing half-kick is applied first, frames and checkpoints are written from the
synchronised (closed) velocities, and then the next step is opened. A run that ends on a kick
stays closed, and the next ``run`` opens the step again from the same positions, so an
interrupted and resumed run is bit for bit the uninterrupted one.

The energy error of the scheme is ``O(h²)`` (`docs/theory.md` §7). With ``dt: {eta: η}`` the step
is ``η / √(G ρ_max)``, chosen afresh at every kick.
"""


class KickClock:
    """Gravity settings and the leapfrog's step state (the current step, whether it is open,
    the next kick, the closed steps), shared by sphere runs (:class:`Leapfrog`) and aggregate
    runs (:mod:`hsim.aggregates.bodies`, whose kicks act on bodies)."""

    def __init__(self, cfg):
        from . import gravity  # only scenes with gravity import (and compile) the tree
        self._kernels = gravity
        self.G = float(cfg.G)
        self.method = cfg.method
        self.theta = float(cfg.theta)
        self.fixed_dt = float(cfg.dt) if isinstance(cfg.dt, float) else None
        self.eta = None if self.fixed_dt is not None else float(cfg.dt.eta)
        self.step = 0.0
        self.next_kick = 0.0  # absolute time of the next kick (the end of the open step)
        self.open = False
        self.kicks = 0

    # -- forces ----------------------------------------------------------------------------
    def accelerations(self, pos, mass):
        """Gravitational accelerations at positions ``pos`` (tree or direct summation)."""
        return self._kernels.accelerations(pos, mass, G=self.G, method=self.method,
                                           theta=self.theta)

    def potential_energy(self, pos, mass):
        """``W = −G Σ_{i<j} m_i m_j / r_ij`` at positions ``pos`` (same method as the kicks)."""
        return float(self._kernels.potential_energy(pos, mass, G=self.G, method=self.method,
                                                    theta=self.theta))

    def choose_step(self, pos, mass):
        """The next step: the fixed ``dt``, or ``η / √(G ρ_max)``."""
        if self.fixed_dt is not None:
            return self.fixed_dt
        return self.eta * float(self._kernels.dynamical_time(pos, mass, G=self.G))

    # -- checkpoints -----------------------------------------------------------------------
    def state(self):
        """What a checkpoint needs to continue the leapfrog exactly."""
        return {"gravity_step": float(self.step), "gravity_next_kick": float(self.next_kick),
                "gravity_open": float(self.open), "gravity_kicks": float(self.kicks)}

    def restore(self, acc):
        """Continue from a checkpoint's accumulators."""
        self.step = acc["gravity_step"]
        self.next_kick = acc["gravity_next_kick"]
        self.open = bool(acc["gravity_open"])
        self.kicks = int(acc["gravity_kicks"])


class Leapfrog(KickClock):
    """The leapfrog of a sphere run: kicks act on ``system.vel`` with ``system.mass``."""

    def __init__(self, cfg, system):
        super().__init__(cfg)
        self.system = system
        self._acc = None  # accelerations at the last kick's positions, reused by the opening

    def accelerations(self, pos, mass=None):
        return super().accelerations(pos, self.system.mass if mass is None else mass)

    def potential_energy(self, pos, mass=None):
        return super().potential_energy(pos, self.system.mass if mass is None else mass)

    def choose_step(self, pos, mass=None):
        return super().choose_step(pos, self.system.mass if mass is None else mass)

    # -- kicks (the system must be synchronised at time t) ---------------------------------
    def open_step(self, t, pos):
        """Half-kick with ``a(x)`` and schedule the step's closing kick."""
        acc = self._acc if self._acc is not None else self.accelerations(pos)
        self._acc = None
        self.step = self.choose_step(pos)
        self.system.vel += acc * (0.5 * self.step)
        self.next_kick = t + self.step
        self.open = True

    def close_step(self, pos):
        """Half-kick with ``a(x)`` at the end of the open step (kept for the next opening)."""
        self._acc = self.accelerations(pos)
        self.system.vel += self._acc * (0.5 * self.step)
        self.open = False
        self.kicks += 1
