"""Deprecated alias of :mod:`gantrylab.studies.crosscheck.parts`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.crosscheck.parts")

from gantrylab.studies.crosscheck.parts import *  # noqa: E402,F401,F403
