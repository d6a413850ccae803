"""Deprecated alias of :mod:`gantrylab.studies.sweep`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.sweep")

from gantrylab.studies.sweep import *  # noqa: E402,F401,F403
from gantrylab.app.jobs.sweep import run_sweep  # noqa: E402,F401
from gantrylab.studies.sweep import __all__  # noqa: E402,F401
