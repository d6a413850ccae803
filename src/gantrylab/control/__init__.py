"""Control: reference paths (controllers come with the control issue)."""

from gantrylab.control.path import PATH_DEFAULTS, TanhPath

__all__ = ["TanhPath", "PATH_DEFAULTS"]
