"""Deprecated alias of :mod:`gantrylab.studies.compare.scenarios`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.compare.scenarios")

from gantrylab.studies.compare.scenarios import *  # noqa: E402,F401,F403
