"""Deprecated alias of :mod:`gantrylab.app.report.pipeline`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.app.report.pipeline")

from gantrylab.app.report.pipeline import *  # noqa: E402,F401,F403
from gantrylab.app.report.pipeline import __all__  # noqa: E402,F401
from gantrylab.app.report.stages import STAGES, Stage, StageContext  # noqa: E402,F401
