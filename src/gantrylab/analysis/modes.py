"""Deprecated alias of :mod:`gantrylab.model.modes`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.model.modes")

from gantrylab.model.modes import *  # noqa: E402,F401,F403
from gantrylab.model.modes import __all__  # noqa: E402,F401
from gantrylab.model.modes import LAM, closed_form_omega  # noqa: E402,F401
