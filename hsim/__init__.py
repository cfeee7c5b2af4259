"""hsim: event-driven hard-sphere collision simulator.

Start with :class:`hsim.Simulation` and the scene schema in :mod:`hsim.scene`.
"""
import os as _os

__version__ = "0.1.0"

_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # idle BLAS threads spin and bill CPU time

from ._jitcache import configure_cache as _configure_cache  # noqa: E402

_configure_cache()

from ._malloc import fix_mmap_threshold as _fix_mmap_threshold  # noqa: E402

_fix_mmap_threshold()  # large arrays freed go back to the system (peak RSS = memory in use)

from .collapse import CollapseError  # noqa: E402
from .simulation import Simulation, SimulationError  # noqa: E402
from .scene import Scene, load_scene  # noqa: E402
from .errors import SceneError  # noqa: E402


__all__ = ["CollapseError", "Simulation", "SimulationError", "Scene", "SceneError", "load_scene", "__version__"]
