"""Deprecated alias of :mod:`gantrylab.app.commands.sweep`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.app.commands.sweep")

from gantrylab.app.commands.sweep import *  # noqa: E402,F401,F403
