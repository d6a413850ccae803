"""Exceptions raised at the edges of gantrylab.

Every error a user can cause by typing something (a parameter, a file, an
option) is a subclass of a built-in exception with a literal, one-line
message that names the field, the value and what is allowed.  The CLI turns
:class:`GantrylabError` subclasses into a single line on stderr and exit code 2.
"""

from __future__ import annotations

__all__ = [
    "GantrylabError",
    "ParameterError",
    "ConfigFileError",
    "OptionError",
    "SimulationError",
    "OutputError",
]


class GantrylabError(Exception):
    """Base class of every error gantrylab raises on purpose."""


class ParameterError(GantrylabError, ValueError):
    """A physical parameter is unknown, not a number, or out of its range."""


class ConfigFileError(GantrylabError, ValueError):
    """A parameter file is missing, unreadable or malformed."""


class OptionError(GantrylabError, ValueError):
    """A numerical or command option is invalid (names the option and its range)."""


class OutputError(GantrylabError, OSError):
    """An output file or folder cannot be written (names the path and the reason)."""


class SimulationError(GantrylabError, RuntimeError):
    """The integrator failed; no truncated result is returned."""
