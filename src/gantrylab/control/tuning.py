"""Deprecated alias of :mod:`gantrylab.studies.tuning`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.tuning")

from gantrylab.studies.tuning import *  # noqa: E402,F401,F403
from gantrylab.studies.tuning import __all__  # noqa: E402,F401
