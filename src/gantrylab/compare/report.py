"""Deprecated alias of :mod:`gantrylab.app.jobs.compare`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.app.jobs.compare")

from gantrylab.app.jobs.compare import *  # noqa: E402,F401,F403
