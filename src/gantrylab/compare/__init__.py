"""Deprecated alias of :mod:`gantrylab.studies.compare`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.compare")

from gantrylab.app.jobs.compare import run_compare  # noqa: E402,F401
from gantrylab.sim.metrics import arrival_time, move_metrics  # noqa: E402,F401
from gantrylab.studies.compare import *  # noqa: E402,F401,F403
from gantrylab.studies.compare import __all__ as _all  # noqa: E402

__all__ = [*_all, "run_compare", "arrival_time", "move_metrics"]
