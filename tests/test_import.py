"""``import hsim`` leaves the process as it was: environment, numba's settings, other caches."""
import os
import subprocess
import sys

PROBE = """
import os, numba
before = (dict(os.environ), numba.config.CACHE_DIR)
import hsim
from numba.core.caching import CacheImpl
after = (dict(os.environ), numba.config.CACHE_DIR)
print(before == after, os.environ.get("OPENBLAS_NUM_THREADS"))
def other(x):
    return x
locators = [cls.from_function(other, __file__) for cls in CacheImpl._locator_classes[:1]]
print(locators == [None])
"""


def test_import_changes_no_environment_and_no_numba_setting(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS",
                                                            "NUMBA_CACHE_DIR")}
    probe = tmp_path / "probe.py"
    probe.write_text(PROBE)
    out = subprocess.run([sys.executable, str(probe)], capture_output=True, text=True, env=env,
                         check=True).stdout.split()
    assert out == ["True", "None", "True"]


COMPILE = """
import numpy as np
from numba import njit
from hsim.engine.collapse import rebase
rebase(np.zeros((2, 4)), 1.0)
@njit(cache=True)
def other(x):
    return x + 1
other(1)
"""


def test_only_hsim_kernels_go_to_the_directory_keyed_on_its_source(tmp_path):
    """hsim's kernels are cached under ``$NUMBA_CACHE_DIR/hsim-<hash>``; a user's cached function
    is left to numba's own choice (here, beside its file)."""
    from hsim._jitcache import source_hash
    user = tmp_path / "user"
    user.mkdir()
    (user / "compile.py").write_text(COMPILE)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("NUMBA_CACHE_DIR")
    env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    subprocess.run([sys.executable, str(user / "compile.py")], env=env, capture_output=True,
                   text=True, check=True)
    ours = list((tmp_path / "xdg" / "hsim" / "numba" / f"hsim-{source_hash()}").rglob("*.nbi"))
    assert [f.name.split(".")[0] for f in ours] == ["collapse"]
    assert [f.name.split(".")[0] for f in (user / "__pycache__").glob("*.nbi")] == ["compile"]
