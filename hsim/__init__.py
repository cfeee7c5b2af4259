"""hsim: event-driven hard-sphere collision simulator.

Start with :class:`hsim.Simulation` and the scene schema in :mod:`hsim.scene`.

Importing hsim changes nothing else in the process: thread counts and the allocator are the
user's (the ``hsim`` command and the benchmarks fix glibc's mmap threshold themselves, see
:mod:`hsim._malloc`), and numba's cache directory changes for hsim's own kernels only
(:mod:`hsim._jitcache`).
"""
__version__ = "0.1.0"

from ._jitcache import configure_cache as _configure_cache  # noqa: E402

_configure_cache()

from .collapse import CollapseError  # noqa: E402
from .simulation import Simulation, SimulationError  # noqa: E402
from .scene import Scene, load_scene  # noqa: E402
from .errors import SceneError  # noqa: E402


__all__ = ["CollapseError", "Simulation", "SimulationError", "Scene", "SceneError", "load_scene", "__version__"]
