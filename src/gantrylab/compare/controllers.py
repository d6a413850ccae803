"""Deprecated alias of :mod:`gantrylab.studies.compare.controllers`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.compare.controllers")

from gantrylab.studies.compare.controllers import *  # noqa: E402,F401,F403
