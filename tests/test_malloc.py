"""glibc's mmap threshold: the hsim command fixes it, so freed large arrays go back to the
system; importing hsim leaves it alone."""
import os
import subprocess
import sys

import pytest

PROBE = """
import sys
import numpy as np
import hsim
if sys.argv[1] == "fixed":
    from hsim._malloc import fix_mmap_threshold
    fix_mmap_threshold()
def rss():
    return int(open('/proc/self/statm').read().split()[1]) * 4096 / 2**20
a = np.ones(2 ** 21); del a  # 16 MiB, a mapping of its own; freeing it raised the threshold
r0 = rss()
b = np.ones(2 ** 19); del b  # 4 MiB twice: carved from the heap above a raised threshold
c = np.ones(2 ** 19)
d = np.ones(2 ** 19); del c, d
print(rss() - r0)
"""


ENV = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}


def retained(mode):
    out = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True,
                         check=True, env=ENV)
    return float(out.stdout.split()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_freed_large_arrays_return_to_the_system_once_the_threshold_is_fixed():
    from hsim._malloc import fix_mmap_threshold
    if not fix_mmap_threshold():
        pytest.skip("not glibc")
    assert retained("imported") > 6.0  # glibc's own rule keeps the 8 MiB: import changed nothing
    assert retained("fixed") < 1.0
