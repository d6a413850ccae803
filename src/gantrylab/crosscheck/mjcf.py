"""Deprecated alias of :mod:`gantrylab.studies.crosscheck.mjcf`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.crosscheck.mjcf")

from gantrylab.studies.crosscheck.mjcf import *  # noqa: E402,F401,F403
