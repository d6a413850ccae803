"""The commands of ``gantrylab``: a table, one entry per command.

Each :class:`Command` adds its options to a sub-parser and runs from the
parsed options, returning a :class:`~gantrylab.app.result.JobResult`; the
CLI (:mod:`gantrylab.app.cli`) only parses, dispatches and prints.
"""

from __future__ import annotations

from gantrylab.app.commands import animate, compare, crosscheck, paper, reproduce, sweep
from gantrylab.app.commands.base import Command

__all__ = ["Command", "COMMANDS"]

#: Every command, in the order ``gantrylab --help`` lists them.
COMMANDS: tuple[Command, ...] = (
    *paper.COMMANDS,
    crosscheck.COMMAND,
    reproduce.COMMAND,
    compare.COMMAND,
    sweep.COMMAND,
    animate.COMMAND,
)
