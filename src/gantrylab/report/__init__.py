"""Deprecated alias of :mod:`gantrylab.app.report`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.app.report")

from gantrylab.app.report import animate_csv, run_reproduce  # noqa: E402,F401

__all__ = ["run_reproduce", "animate_csv"]
