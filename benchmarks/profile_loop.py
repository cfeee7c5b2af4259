"""Where the compiled event loop spends its time: a sampling profile of the sphere engine.

An engine-internal developer's tool: it reads the engine's counters and neighbour lists, so it
runs only against a matching hsim.

Elastic hard spheres in a periodic cube (``common.gas``, as in ``bench_edmd.py``), sampled by
``perf record -e cpu-clock`` while the loop runs. numba's compiled code has no symbols that perf
can read, so this script compiles hsim's kernels afresh, into a temporary cache directory (numba
keeps the object code only of what it compiled in this process), finds each compiled function's
address and extent from its object code's symbol table, and attributes every sampled instruction
address to a function. It prints each function's share of the samples, and ``--annotate DIR``
writes each sampled function's disassembly with its samples per instruction. (numba's debug line
tables, ``NUMBA_DEBUGINFO=1``, would name source lines, but they change what LLVM inlines and
misplace much of the inlined code, so the shares here are of the code that runs.)

Needs Linux ``perf`` (sampling one's own process: ``kernel.perf_event_paranoid`` ≤ 2), ``nm``
and ``objdump``. Shares are fractions of one run's samples, so they hold on a loaded machine
where absolute times do not.

    python benchmarks/profile_loop.py --n 10000 --eta 0.5
"""
import argparse
import bisect
import collections
import gc
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def compiled_functions(workdir):
    """``(start, end, name, object file, load base)`` of every function numba compiled here."""
    from numba.core.registry import CPUDispatcher

    spans = []
    dispatchers = [o for o in gc.get_objects() if isinstance(o, CPUDispatcher)]
    for k, d in enumerate(dispatchers):
        for m, cres in enumerate(d.overloads.values()):
            lib = cres.library
            try:
                obj = lib._get_compiled_object()  # only for libraries compiled in this process
                addr = lib.get_pointer_to_function(cres.fndesc.llvm_func_name)
            except Exception:
                continue
            path = os.path.join(workdir, f"f{k}_{m}.o")
            with open(path, "wb") as f:
                f.write(obj)
            syms = text_symbols(path)
            entry = syms.get(cres.fndesc.llvm_func_name)
            if entry is None or not addr:
                continue
            base = addr - entry[0]
            name = f"{d.py_func.__module__}.{d.py_func.__qualname__}"
            for sym, (off, size) in syms.items():
                if not size:
                    continue
                label = name
                if sym.startswith(("_ZN7cpython", "cfunc.")):
                    label += " (Python wrapper)"
                elif sym != cres.fndesc.llvm_func_name:
                    label += f" [{sym[:48]}]"
                spans.append((base + off, base + off + size, label, path, base))
    spans.sort()
    return spans


def text_symbols(path):
    """``{symbol: (offset, size)}`` of the functions in an object file (``nm -S``)."""
    out = subprocess.run(["nm", "-S", "--defined-only", path], capture_output=True, text=True,
                         check=True).stdout
    syms = {}
    for line in out.splitlines():
        p = line.split()
        if len(p) == 4 and p[2] in "tT":
            syms[p[3]] = (int(p[0], 16), int(p[1], 16))
    return syms


def sampled_addresses(data):
    """Instruction addresses of the samples in a ``perf record`` file."""
    out = subprocess.run(["perf", "script", "-F", "ip", "-i", data], capture_output=True,
                         text=True, check=True).stdout
    return [int(s, 16) for s in out.split()]


def attribute(ips, spans):
    """Samples per function name, and per (object file, load base, name) instruction address."""
    starts = [s[0] for s in spans]
    per_fn = collections.Counter()
    per_ip = collections.defaultdict(collections.Counter)
    for ip in ips:
        k = bisect.bisect_right(starts, ip) - 1
        if k >= 0 and ip < spans[k][1]:
            _, _, name, path, base = spans[k]
            per_fn[name] += 1
            per_ip[(path, base, name.split(" ")[0])][ip - base] += 1
        else:
            per_fn["(not compiled here: Python, NumPy, the kernel)"] += 1
    return per_fn, per_ip


def disassembly(path):
    """``objdump -d`` of an object file as ``(offset, text)`` rows (offset None: a label)."""
    out = subprocess.run(["objdump", "-d", "--no-show-raw-insn", "-M", "intel", path],
                         capture_output=True, text=True, check=True).stdout
    rows = []
    for line in out.splitlines():
        m = re.match(r"\s+([0-9a-f]+):\s+(.*)", line)
        if m:
            rows.append((int(m.group(1), 16), m.group(2)))
        elif line.endswith(">:"):
            rows.append((None, line))
    return rows


def annotate(per_ip, outdir):
    """Write each sampled object's disassembly with its samples per instruction."""
    os.makedirs(outdir, exist_ok=True)
    for (path, _, name), counts in per_ip.items():
        dest = os.path.join(outdir, re.sub(r"[^\w.]+", "_", name) + ".txt")
        with open(dest, "w") as f:
            for off, text in disassembly(path):
                f.write(text + "\n" if off is None else f"{counts.get(off, 0):7d} {off:8x}  {text}\n")
        print(f"  annotated: {dest}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=float, default=1e4, help="particles (default 1e4)")
    ap.add_argument("--eta", type=float, default=0.5, help="packing fraction (default 0.5)")
    ap.add_argument("--per-particle", type=float, default=200,
                    help="collisions per particle sampled (default 200)")
    ap.add_argument("--frequency", type=int, default=4000, help="samples per second")
    ap.add_argument("--annotate", metavar="DIR", help="write annotated disassembly here")
    a = ap.parse_args()
    for tool in ("perf", "nm", "objdump"):
        if shutil.which(tool) is None:
            sys.exit(f"profile_loop: `{tool}` not found; this script needs perf, nm and objdump")
    work = tempfile.mkdtemp(prefix="hsim-profile-")
    # before numba is imported: an empty cache makes numba compile, and so keep, the object code
    os.environ["NUMBA_CACHE_DIR"] = os.path.join(work, "numba")
    try:
        profile(a, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def profile(a, work):
    import numba

    import hsim
    from common import gas  # this script's directory is first on sys.path
    from hsim.engine.events import COLLISIONS, REFRESHES, STALE

    n = int(a.n)
    print("compiling hsim afresh (its kernels' object code is needed) ...", flush=True)
    sim = hsim.Simulation(gas(n, a.eta))
    sim.run(events=2 * n)  # burn-in of 2N collisions, as in bench_edmd
    spans = compiled_functions(work)
    if not spans:
        sys.exit("profile_loop: found no compiled object code to map (this numba, "
                 f"{numba.__version__}, may keep it elsewhere than 0.68 does)")
    s = sim.system
    data = os.path.join(work, "perf.data")
    perf = subprocess.Popen(["perf", "record", "-q", "-e", "cpu-clock", "-F", str(a.frequency),
                             "-o", data, "-p", str(os.getpid())],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    time.sleep(1.0)  # perf attaches
    if perf.poll() is not None:
        sys.exit("profile_loop: perf record failed: " + perf.stderr.read().decode().strip())
    c0, r0, st0 = (int(s.counters[k]) for k in (COLLISIONS, REFRESHES, STALE))
    cpu = time.process_time()
    sim.run(events=int(a.per_particle * n / 2))
    cpu = time.process_time() - cpu
    perf.send_signal(signal.SIGINT)
    perf.wait()
    coll = int(s.counters[COLLISIONS]) - c0
    ips = sampled_addresses(data)
    per_fn, per_ip = attribute(ips, spans)
    total = max(len(ips), 1)
    nn = float(sim.engine.nn.mean())
    print(f"N = {n}, η = {a.eta}: {coll} collisions, {coll / cpu:.3g} per CPU-second under perf; "
          f"per collision {(int(s.counters[REFRESHES]) - r0) / coll:.2f} refreshes, "
          f"{(int(s.counters[STALE]) - st0) / coll:.2f} stale events; {nn:.1f} neighbours")
    print(f"{len(ips)} samples (cpu-clock, {a.frequency} Hz); share per compiled function:")
    for name, c in per_fn.most_common():
        if c / total >= 0.001:
            print(f"  {100 * c / total:5.1f} %  {name}")
    if a.annotate:
        annotate(per_ip, a.annotate)


if __name__ == "__main__":
    main()
