"""The ``sweep`` command: its options and the job behind them (no logic beyond calling the API).

``gantrylab sweep CONFIG.toml`` (once registered in :mod:`gantrylab.app.cli`) and
``python -m gantrylab.sweep CONFIG.toml`` share :func:`add_arguments` and
:func:`run_command`.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Sequence

from gantrylab.errors import GantrylabError

__all__ = ["add_arguments", "run_command", "main"]


def _workers(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer >= 1") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer >= 1")
    return v


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the sweep's arguments to a (sub)parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The parser of the ``sweep`` command.
    """
    parser.add_argument("config", metavar="CONFIG.toml",
                        help="sweep file: base crane, gains, path, [vary] distributions and grids (see "
                             "examples/sweep_example.toml)")
    parser.add_argument("--out", metavar="DIR", default="out/sweep",
                        help="sweep folder: chunks/*.parquet, manifest.json, summary, figures (default out/sweep); "
                             "must be new or empty unless --resume")
    parser.add_argument("--scheduler", metavar="ADDRESS|local|sync", default=None,
                        help="local: a new Dask LocalCluster (default); sync: in this process, no Dask; or the "
                             "address of a running Dask scheduler, e.g. tcp://host:8786")
    parser.add_argument("--workers", type=_workers, default=None, metavar="N",
                        help="worker processes of the local cluster (default: one per core), or kernel threads "
                             "with --scheduler sync (default 1)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the sweep in --out: keep its finished chunks, compute the missing ones")
    parser.add_argument("--no-figures", action="store_true", help="skip the histogram and scatter figures")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def run_command(args: argparse.Namespace) -> tuple[dict, str]:
    """Run the sweep the parsed arguments describe.

    Parameters
    ----------
    args : argparse.Namespace
        From a parser set up by :func:`add_arguments`.

    Returns
    -------
    (dict, str)
        The JSON-ready summary (with ``out``, ``files``, chunk counts, timing)
        and the text for the terminal.

    Raises
    ------
    GantrylabError
        On any user mistake (one line; the CLI exits 2).
    """
    from gantrylab.app.jobs.sweep import run_sweep

    res = run_sweep(args.config, args.out, scheduler=args.scheduler, workers=args.workers, resume=args.resume,
                    progress=not (args.quiet or args.json), figures=not args.no_figures)
    summary = {**res.summary,
               "out": str(res.out), "spec_hash": res.spec.spec_hash,
               "chunks": {"total": res.chunks_total, "computed": res.chunks_computed, "reused": res.chunks_reused},
               "runs_computed": res.runs_computed, "runs_per_s": res.runs_per_s,
               "compute_time_s": res.compute_time_s, "wall_time_s": res.wall_time_s,
               "scheduler": res.scheduler, "notes": res.notes, "files": [str(f) for f in res.files]}
    return summary, res.text()


class _Parser(argparse.ArgumentParser):
    """Argument errors as one line and exit code 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m gantrylab.sweep``: run, print, return the exit code (2 on a user mistake)."""
    parser = _Parser(prog="python -m gantrylab.sweep",
                     description="Monte-Carlo and grid sweeps of the crane's closed loop, in chunks through Dask, "
                                 "with Parquet results and --resume.")
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        summary, text = run_command(args)
    except GantrylabError as exc:
        print(f"gantrylab sweep: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"gantrylab sweep: interrupted; the finished chunks are kept in {args.out!r}: continue with --resume",
              file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(summary, indent=2, allow_nan=False))
    else:
        print(text)
    return 0
