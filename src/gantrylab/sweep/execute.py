"""Deprecated alias of :mod:`gantrylab.studies.sweep.execute`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.sweep.execute")

from gantrylab.studies.sweep.execute import *  # noqa: E402,F401,F403
from gantrylab.studies.sweep.execute import CONNECT_TIMEOUT_S, engine  # noqa: E402,F401
