"""Deprecated alias of :mod:`gantrylab.app.report.stages`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.app.report.stages")

from gantrylab.app.report.stages import *  # noqa: E402,F401,F403
from gantrylab.app.report.stages import (
    COMPARE_SUBSET,
    animation_closed_loop,
    animation_free,
    audit,
    beyond_the_paper,
    closed_loop_paper,
    closed_loop_tuned,
    crosscheck_closed_loop,
    crosscheck_free,
    crosscheck_open_loop,
    derivation,
    derivation_forced,
    energy,
    equations,
    figures,
    finite,
    free_response,
    modes,
    open_loop,
    stability_paper,
    stability_tuned,
)  # noqa: E402,F401
