"""Benchmark of ``gantrylab reproduce``: the parallel run against the sequential one, in one process.

Run from the repository root (warm environment: run it once before timing, so
that the generated-code cache exists)::

    MPLBACKEND=Agg python benchmarks/bench_reproduce.py            # parallel (2) vs sequential (1)
    MPLBACKEND=Agg python benchmarks/bench_reproduce.py --quick    # parallel only, against the 60 s budget

It prints the wall time of each run, the per-stage times, and the ratio
parallel / sequential (the baseline, measured in the same process); it exits 1
if the parallel run exceeds the budget (60 s by default).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from gantrylab.app.report.pipeline import run_reproduce
from gantrylab.params import preset


def _run(workers: int, root: Path) -> tuple[float, dict]:
    t0 = time.perf_counter()
    summary, _ = run_reproduce(preset("paper"), root / f"out-{workers}", quiet=True, workers=workers)
    return time.perf_counter() - t0, summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2, help="processes of the timed run (default 2)")
    ap.add_argument("--quick", action="store_true", help="skip the sequential baseline")
    ap.add_argument("--budget", type=float, default=60.0, help="budget [s] (default 60)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        wall, summary = _run(args.workers, root)
        print(f"reproduce, {args.workers} process(es): {wall:.1f} s (exit code {summary['exit_code']})")
        for name, s in summary["stages"].items():
            print(f"  {name:<28} {s['seconds']:6.2f} s")
        print(f"  {'report (HTML + Markdown)':<28} {summary['report_seconds']:6.2f} s")
        if not args.quick:
            base, _ = _run(1, root)
            print(f"baseline, sequential (1 process): {base:.1f} s")
            print(f"ratio parallel / sequential: {wall / base:.2f}  (speed-up {base / wall:.2f}x)")
        print(f"budget {args.budget:g} s: {'met' if wall < args.budget else 'EXCEEDED'}")
    return 0 if (wall < args.budget and summary["exit_code"] == 0) else 1


if __name__ == "__main__":
    sys.exit(main())
