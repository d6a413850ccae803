"""``gantrylab animate``: animate a run a command wrote."""

from __future__ import annotations

import argparse

from gantrylab.app.commands.base import Command
from gantrylab.app.options import add_common, crane_params, positive
from gantrylab.app.result import JobResult

__all__ = ["COMMAND"]


def _options(p: argparse.ArgumentParser) -> None:
    p.add_argument("csv", help="a run a command wrote, e.g. out/free/free.csv")
    p.add_argument("--fps", type=positive, default=10.0, help="frames per second (default 10)")
    p.add_argument("--speed", type=positive, default=1.0, help="simulated seconds per second (default 1)")
    p.add_argument("--t-max", type=positive, default=None, help="animate only up to this time [s]")
    add_common(p, "")


def _run(args) -> JobResult:
    from gantrylab.plotting.animation import animate_csv

    files = animate_csv(
        args.csv, crane_params(args), out=args.out or None, fps=args.fps, speed=args.speed, t_max=args.t_max
    )
    summary = {"files": [str(f) for f in files]}
    return JobResult(summary, "Wrote: " + ", ".join(summary["files"]))


COMMAND = Command(
    "animate",
    "animate a run CSV (t [s], theta [rad], x [m], optional x_ref [m]): GIF, and MP4 where ffmpeg exists",
    _options,
    _run,
)
