"""Deprecated alias of :mod:`gantrylab.model.paper`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.model.paper")

from gantrylab.model.paper import *  # noqa: E402,F401,F403
from gantrylab.model.paper import __all__  # noqa: E402,F401
from gantrylab.model.paper import GAINS, energies, printed  # noqa: E402,F401
