"""The commands of ``gantrylab``: a table, one entry per command.

Each :class:`Command` adds its options to a sub-parser and runs from the
parsed options, returning a :class:`~gantrylab.app.result.JobResult`; the
CLI (:mod:`gantrylab.app.cli`) only parses, dispatches and prints.
:data:`CRANES` says which cranes each command works on; its ``--help`` says so.
"""

from __future__ import annotations

import argparse
import dataclasses
import textwrap

from gantrylab.app.commands import animate, app, compare, crosscheck, fit, fmu, paper, presets, reproduce, sweep
from gantrylab.app.commands.base import Command

__all__ = ["Command", "COMMANDS", "CRANES"]

_PAPER_ONLY = (
    "the paper's crane only (--preset paper or light, its parameter file, or a description of type "
    "'paper'); a member of the family is refused"
)
_EVERY = "the paper's crane and every member of the crane family (every --preset, every description)"

#: Which cranes each command works on, as its ``--help`` says.
CRANES: dict[str, str] = {
    "derive": _EVERY,
    "energy": "the paper's crane, and a member of the family with two coordinates (x, theta: a single "
    "pendulum on one travel axis, e.g. --preset ip02-pendulum); other members are refused",
    "simulate": "free and open-loop: " + _EVERY + "; closed-loop: the paper's crane only",
    "stability": "the paper's crane (its closed loop) and every member of the family (its open loop at "
    "the hanging rest)",
    "tune": _PAPER_ONLY,
    "modes": _EVERY,
    "audit": _PAPER_ONLY,
    "crosscheck": "the paper's crane (free, open-loop, closed-loop) and every member of the family (one run "
    "with sway and inputs on every axis, 'all' or 'open-loop')",
    "reproduce": "the paper's crane; given a member of the family (--preset NAME, a description), the paper's "
    "report at the paper's parameters with a section for the member",
    "compare": _PAPER_ONLY + "; with --draws also ip02-pendulum and inteco-3dcrane, as their paper-equivalent cranes",
    "sweep": _PAPER_ONLY,
    "animate": "runs of the paper's crane and of every member of the family (the crane is the run's own, "
    "from its sidecar)",
    "fmu": "the paper's crane (configurations forced, full, free) and every member of the family",
    "fit": _EVERY,
    "presets": "lists every preset: the paper's crane and the members of the family",
    "app": "the paper's crane (presets paper, light, industrial: its two-PID closed loop, free response and "
    "modes; the comparison's controllers on the paper and light cranes) and every member of the family (its "
    "LQR on a move, page Family)",
}


def _with_cranes(cmd: Command) -> Command:
    """``cmd`` whose ``--help`` begins with its one-line help and the cranes it works on."""
    note = CRANES[cmd.name]

    def add_arguments(p: argparse.ArgumentParser) -> None:
        cmd.add_arguments(p)
        text = f"{cmd.help[0].upper()}{cmd.help[1:]}. Cranes: {note}."
        p.description = "\n".join(textwrap.wrap(text, 79, break_on_hyphens=False))

    return dataclasses.replace(cmd, add_arguments=add_arguments)


#: Every command, in the order ``gantrylab --help`` lists them.
COMMANDS: tuple[Command, ...] = tuple(
    _with_cranes(c)
    for c in (
        *paper.COMMANDS,
        crosscheck.COMMAND,
        reproduce.COMMAND,
        compare.COMMAND,
        sweep.COMMAND,
        fit.COMMAND,
        animate.COMMAND,
        fmu.COMMAND,
        presets.COMMAND,
        app.COMMAND,
    )
)
