"""Where numba keeps hsim's compiled kernels, keyed by a hash of hsim's own source.

numba invalidates a cached function only when its own file changes, not when a kernel it
inlines from another module does. Keying the cache directory on every source file of the
package means an edited kernel can never run stale machine code.
"""
import hashlib
import os
from pathlib import Path


def source_hash():
    """SHA-1 over the path and bytes of every ``.py`` file in the package."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha1()
    for f in sorted(root.rglob("*.py")):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def configure_cache():
    """Point numba's cache at ``$NUMBA_CACHE_DIR/hsim-<hash>`` (default ``~/.cache``)."""
    import numba

    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "hsim", "numba")
    numba.config.CACHE_DIR = os.path.join(base, f"hsim-{source_hash()}")
