"""Deprecated alias of :mod:`gantrylab.app.report.maths`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.app.report.maths")

from gantrylab.app.report.maths import *  # noqa: E402,F401,F403
