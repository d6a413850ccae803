"""Deprecated alias of :mod:`gantrylab.studies.crosscheck`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.crosscheck")

from gantrylab.app.jobs.crosscheck import (
    CONVERGENCE_BAND,
    DEFAULT_TOLERANCE,
    run_crosscheck,  # noqa: E402,F401
    write_crosscheck_csv,
)
from gantrylab.studies.crosscheck import *  # noqa: E402,F401,F403
from gantrylab.studies.crosscheck import __all__ as _all  # noqa: E402

__all__ = [*_all, "run_crosscheck", "write_crosscheck_csv", "DEFAULT_TOLERANCE", "CONVERGENCE_BAND"]
