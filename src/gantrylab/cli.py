"""Deprecated alias of :mod:`gantrylab.app.cli`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.app.cli")

from gantrylab.app.cli import build_parser, entry_point, main  # noqa: E402,F401

__all__ = ["main", "build_parser", "entry_point"]
