"""Where numba keeps hsim's compiled kernels, keyed by a hash of hsim's own source.

numba invalidates a cached function only when its own file changes, not when a kernel it
inlines from another module does. Keying the cache directory on every source file of the
package means an edited kernel can never run stale machine code.

The directory is chosen by a cache locator that claims hsim's own files only, so importing hsim
leaves ``numba.config.CACHE_DIR`` and the caching of every other package as they were.
"""
import hashlib
import os
from pathlib import Path

from numba.core.caching import CacheImpl, UserProvidedCacheLocator

ROOT = Path(__file__).resolve().parent


def source_hash():
    """SHA-1 over the path and bytes of every ``.py`` file in the package."""
    h = hashlib.sha1()
    for f in sorted(ROOT.rglob("*.py")):
        h.update(str(f.relative_to(ROOT)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def cache_dir():
    """``$NUMBA_CACHE_DIR/hsim-<hash>`` (default ``$XDG_CACHE_HOME/hsim/numba`` or ``~/.cache``)."""
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "hsim", "numba")
    return os.path.join(base, f"hsim-{source_hash()}")


class HsimCacheLocator(UserProvidedCacheLocator):
    """numba's locator for a user-provided directory, for the functions of hsim's files only."""

    directory = None  # set by configure_cache

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        self._cache_path = os.path.join(self.directory, self.get_suitable_cache_subpath(py_file))

    @classmethod
    def from_function(cls, py_func, py_file):
        if cls.directory is None or not Path(py_file).resolve().is_relative_to(ROOT):
            return None
        return super(UserProvidedCacheLocator, cls).from_function(py_func, py_file)


def configure_cache():
    """Put hsim's kernels in :func:`cache_dir`: the locator goes first in numba's list."""
    HsimCacheLocator.directory = cache_dir()
    if HsimCacheLocator not in CacheImpl._locator_classes:
        CacheImpl._locator_classes.insert(0, HsimCacheLocator)
