"""Deprecated alias of :mod:`gantrylab.studies.stability`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.stability")

from gantrylab.model.linearize import linearize  # noqa: E402,F401
from gantrylab.studies.stability import *  # noqa: E402,F401,F403
from gantrylab.studies.stability import __all__ as _all  # noqa: E402

__all__ = ["linearize", *_all]
from gantrylab.model.linearize import STATE_NAMES  # noqa: E402,F401
