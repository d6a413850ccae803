"""One command of the CLI: its name, help, options and what it runs."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass

from gantrylab.app.result import JobResult

__all__ = ["Command"]


@dataclass(frozen=True)
class Command:
    """A ``gantrylab`` command.

    Attributes
    ----------
    name : str
        What the user types (``gantrylab NAME``).
    help : str
        One line for ``gantrylab --help``.
    add_arguments : callable
        ``add_arguments(parser)`` adds the command's options to its sub-parser.
    run : callable
        ``run(args) -> JobResult`` runs the command from the parsed options;
        a user mistake raises a :class:`~gantrylab.errors.GantrylabError`.
    interrupted : callable, optional
        ``interrupted(args) -> str``: the line printed when the user stops the
        command with Ctrl-C (exit code 130); without it, Ctrl-C propagates.
    """

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], JobResult]
    interrupted: Callable[[argparse.Namespace], str] | None = None
