"""Where the compiled kernel spends its time: a sampling profile of the JIT code, instruction by instruction.

numba's machine code has no symbols that ``perf`` can see, so this script maps the samples itself:

1. A child process compiles the kernels into a fresh, temporary cache (so that numba still holds
   their object code), writes each compiled function's object file and load address, then runs
   the workload for a while under ``perf record -e cpu-clock`` (a software clock: it needs no
   hardware counters, which this kind of virtual machine often lacks).
2. The parent maps every sample's address into those objects and prints the share of each
   function and of the hottest windows of instructions; ``--annotate FILE`` writes the
   disassembly of the hottest function (``objdump -d``) with a sample count per instruction.

A sample lands on the instruction after the one that stalls (skid), so a long-latency operation
(a division, a load) shows as a hot instruction just after it.  Samples outside every dumped
object (numba's runtime: reference counting, allocation) are counted as ``outside``.

Usage: ``python benchmarks/profile_kernel.py [--lanes 1|16] [--seconds S] [--annotate FILE] [--function NAME]``.
Needs ``perf`` and ``objdump`` (Debian: linux-perf, binutils).  Not part of ``make bench``.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time


def child(out_json: str, lanes: int, seconds: float) -> None:
    import numpy as np

    from gantrylab import CraneParams
    from gantrylab.control.law import gains_preset
    from gantrylab.control.path import TanhPath
    from gantrylab.fast import simulate_batch
    from gantrylab.fast.cache import load_kernels

    p, g, path = CraneParams.preset("paper"), gains_preset("paper"), TanhPath()
    if lanes == 1:

        def work():
            simulate_batch(p, g, path, (0.0, 10.0), n=1, rtol=3e-7, atol=3e-11, trajectories=True)
    else:
        rng = np.random.default_rng(0)
        vary = {k: p.as_dict()[k] * rng.uniform(0.8, 1.25, 2000) for k in ("M", "m1", "l", "b1", "b2")}

        def work():
            simulate_batch(p, g, path, (0.0, 10.0), vary=vary, rtol=5e-6, atol=2e-10, threads=1)

    work()  # compiles into the fresh cache: the object code stays in memory
    kern = load_kernels("forced")
    info = {}
    folder = os.path.dirname(out_json)
    for name in dir(kern):
        disp = getattr(kern, name)
        for ov in getattr(disp, "overloads", {}).values():
            try:
                obj = ov.library._get_compiled_object()
            except Exception:  # loaded from a cache: no object code to map
                continue
            fn = os.path.join(folder, f"{name}.o")
            with open(fn, "wb") as fh:
                fh.write(obj)
            sym = ov.fndesc.llvm_func_name
            info[name] = (fn, sym, ov.library.get_pointer_to_function(sym))
    with open(out_json, "w") as fh:
        json.dump(info, fh)
    t0 = time.time()
    while time.time() - t0 < seconds:
        work()


def text_symbols(fn: str) -> dict[str, tuple[int, int]]:
    out = subprocess.run(["nm", "-S", fn], capture_output=True, text=True, check=True).stdout
    syms = {}
    for ln in out.splitlines():
        parts = ln.split()
        if len(parts) == 4 and parts[2] in "tT":
            syms[parts[3]] = (int(parts[0], 16), int(parts[1], 16))
    return syms


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lanes", type=int, choices=(1, 16), default=1, help="1: one run; 16: a batch on one thread")
    ap.add_argument("--seconds", type=float, default=10.0, help="how long the workload runs under perf")
    ap.add_argument("--annotate", help="write the hottest function's disassembly with samples to this file")
    ap.add_argument("--function", help="the function whose windows are listed and annotated (default: the hottest)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        child(a.child, a.lanes, a.seconds)
        return 0
    for tool in ("perf", "objdump", "nm"):
        if shutil.which(tool) is None:
            print(f"profile_kernel: {tool} not found (Debian: linux-perf, binutils)", file=sys.stderr)
            return 2
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, GANTRYLAB_CACHE_DIR=os.path.join(tmp, "cache"))
        info_json, data = os.path.join(tmp, "objects.json"), os.path.join(tmp, "perf.data")
        cmd = [
            "perf",
            "record",
            "-q",
            "-e",
            "cpu-clock",
            "-F",
            "10000",
            "-o",
            data,
            sys.executable,
            __file__,
            "--child",
            info_json,
            "--lanes",
            str(a.lanes),
            "--seconds",
            str(a.seconds),
        ]
        r = subprocess.run(cmd, env=env)
        if r.returncode != 0:
            print(
                f"profile_kernel: perf record failed (exit {r.returncode}); is perf_event_paranoid <= 2?",
                file=sys.stderr,
            )
            return 2
        with open(info_json) as fh:
            info = json.load(fh)
        ranges = []  # (start, end, function, base)
        for name, (fn, sym, addr) in info.items():
            syms = text_symbols(fn)
            if sym not in syms:
                continue
            base = addr - syms[sym][0]
            ranges += [(base + o, base + o + n, name, base) for o, n in syms.values()]
        script = subprocess.run(["perf", "script", "-i", data, "-F", "ip,dso"], capture_output=True, text=True).stdout
        ips = collections.Counter(
            int(p[0], 16) for p in (ln.split() for ln in script.splitlines()) if len(p) == 2 and "perf-" in p[1]
        )
        per_fun, per_off = collections.Counter(), collections.Counter()
        for ip, c in ips.items():
            for lo, hi, name, base in ranges:
                if lo <= ip < hi:
                    per_fun[name] += c
                    per_off[(name, ip - base)] += c
                    break
            else:
                per_fun["outside (numba runtime)"] += c
        total = sum(ips.values())
        if not total:
            print("profile_kernel: no samples in JIT code", file=sys.stderr)
            return 1
        print(f"{total} samples in JIT code ({a.lanes} lane(s), {a.seconds:g} s)")
        for name, c in per_fun.most_common(8):
            print(f"  {100 * c / total:5.1f} %  {name}")
        top = a.function or per_fun.most_common(1)[0][0]
        if top not in info:
            if a.function:
                print(f"profile_kernel: no function {top!r}; functions: {', '.join(sorted(info))}", file=sys.stderr)
                return 2
            return 0
        dis = subprocess.run(
            ["objdump", "-d", "--no-show-raw-insn", info[top][0]], capture_output=True, text=True
        ).stdout
        rows = [
            (int(m.group(1), 16), m.group(2))
            for m in (re.match(r"\s*([0-9a-f]+):\s+(.*)", ln) for ln in dis.splitlines())
            if m
        ]
        counts = [per_off.get((top, off), 0) for off, _ in rows]
        win = 40
        spots = sorted(
            (
                (sum(counts[s : s + win]), rows[s][0], rows[min(s + win, len(rows)) - 1][0])
                for s in range(0, len(rows), win)
            ),
            reverse=True,
        )
        ftot = sum(counts)
        print(f"hottest windows of {win} instructions in {top} (offsets into its object file):")
        for c, lo, hi in spots[:10]:
            print(f"  {100 * c / ftot:5.1f} %  {lo:6x}-{hi:6x}")
        if a.annotate:
            with open(a.annotate, "w") as fh:
                fh.write("\n".join(f"{off:6x} {c:6d}  {ins}" for (off, ins), c in zip(rows, counts)) + "\n")
            print(f"annotated disassembly: {a.annotate}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
