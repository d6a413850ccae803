"""Deprecated alias of :mod:`gantrylab.studies.audit`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.audit")

from gantrylab.studies.audit import *  # noqa: E402,F401,F403
from gantrylab.studies.audit import __all__  # noqa: E402,F401
