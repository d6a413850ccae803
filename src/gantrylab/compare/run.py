"""Deprecated alias of :mod:`gantrylab.studies.compare.run`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.compare.run")

from gantrylab.studies.compare.run import *  # noqa: E402,F401,F403
from gantrylab.app.jobs.compare import run_compare  # noqa: E402,F401
from gantrylab.studies.compare.run import MAX_EVALUATIONS, ROW_METRICS  # noqa: E402,F401
