"""Deprecated alias of :mod:`gantrylab.studies.sweep.spec`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.sweep.spec")

from gantrylab.studies.sweep.spec import *  # noqa: E402,F401,F403
from gantrylab.studies.sweep.spec import Distribution, field_stream, uniforms  # noqa: E402,F401
