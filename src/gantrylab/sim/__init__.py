"""Simulation: :func:`simulate` and its :class:`SimResult`."""

from .result import SimResult
from .simulate import METHODS, simulate

__all__ = ["simulate", "SimResult", "METHODS"]
