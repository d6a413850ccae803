"""Deprecated alias of :mod:`gantrylab.app.commands.compare`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.app.commands.compare")

from gantrylab.app.commands.compare import *  # noqa: E402,F401,F403
