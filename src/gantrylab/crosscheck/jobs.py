"""Deprecated alias of :mod:`gantrylab.app.jobs.crosscheck`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.app.jobs.crosscheck")

from gantrylab.app.jobs.crosscheck import *  # noqa: E402,F401,F403
