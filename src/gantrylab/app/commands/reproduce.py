"""``gantrylab reproduce``: the whole paper as one report."""

from __future__ import annotations

import argparse
from pathlib import Path

from gantrylab.app.commands.base import Command
from gantrylab.app.options import add_common, crane_params
from gantrylab.app.result import JobResult

__all__ = ["COMMAND"]


def _options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument(
        "--workers", type=int, default=2, choices=(1, 2, 3, 4), help="processes for the independent stages (default 2)"
    )
    add_common(p, "out/report")


def _run(args) -> JobResult:
    from gantrylab.app.report.pipeline import run_reproduce

    return run_reproduce(crane_params(args), Path(args.out), quiet=args.quiet or args.json, workers=args.workers)


def _interrupted(args) -> str:
    return f"gantrylab reproduce: interrupted; nothing was replaced, {args.out!r} is as it was"


COMMAND = Command(
    "reproduce",
    "the whole paper: every stage, report.html + report.md, summary.json",
    _options,
    _run,
    interrupted=_interrupted,
)
