"""Deprecated alias of :mod:`gantrylab.model.energy`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.model.energy (the package's names; each submodule names its own new home)")

from gantrylab.model.energy import *  # noqa: E402,F401,F403
from gantrylab.model.energy import __all__  # noqa: E402,F401
