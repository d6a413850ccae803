"""Deprecated alias of :mod:`gantrylab.app.report.document`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.app.report.document")

from gantrylab.app.report.document import *  # noqa: E402,F401,F403
