"""What both engines share: the time origin and the sync at system events."""
from .events import sync_all


class Engine:
    """Base of the fast and reference engines: ``run``, ``rebuild`` and ``max_overlap`` differ.

    ``origin`` is the absolute time that the system's local times are measured from.
    """

    origin = 0.0

    def sync(self, t_abs):
        """Advance everyone to absolute time ``t_abs``, make it the time origin, predict afresh."""
        s = self.s
        sync_all(t_abs - self.origin, s.pos, s.vel, s.tloc, s.anchor, s.L, s.dim, s.bc)
        self.origin = t_abs
        self.rebuild()
