"""Deprecated alias of :mod:`gantrylab.studies.crosscheck.runs`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.crosscheck.runs")

from gantrylab.studies.crosscheck.runs import *  # noqa: E402,F401,F403
from gantrylab.studies.crosscheck.runs import __all__  # noqa: E402,F401
