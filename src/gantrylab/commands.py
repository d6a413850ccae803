"""Deprecated alias of :mod:`gantrylab.app.jobs.paper`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.app.jobs.paper")

from gantrylab.app.jobs.paper import *  # noqa: E402,F401,F403
from gantrylab.app.jobs.paper import PAPER_X0  # noqa: E402,F401
from gantrylab.app.jobs.paper import __all__  # noqa: E402,F401
from gantrylab.app.jobs.paper import (  # noqa: E402,F401
    CLOSED_LOOP_COLUMNS,
    ENGINES,
    closed_loop_run,
    measured_slowest_rate,
    run_closed_loop,
    run_open_loop,
    run_stability,
    run_tune,
    write_closed_loop_csv,
)
