"""Deprecated alias of :mod:`gantrylab.studies.compare.designs`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.compare.designs")

from gantrylab.studies.compare.designs import *  # noqa: E402,F401,F403
