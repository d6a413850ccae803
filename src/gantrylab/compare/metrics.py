"""Deprecated alias of :mod:`gantrylab.sim.metrics`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.sim.metrics")

from gantrylab.sim.metrics import *  # noqa: E402,F401,F403
from gantrylab.sim.metrics import __all__  # noqa: E402,F401
