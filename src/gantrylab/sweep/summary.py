"""Deprecated alias of :mod:`gantrylab.studies.sweep.summary`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.sweep.summary")

from gantrylab.studies.sweep.summary import *  # noqa: E402,F401,F403
from gantrylab.studies.sweep.summary import DEFINITIONS, metric_stats  # noqa: E402,F401
