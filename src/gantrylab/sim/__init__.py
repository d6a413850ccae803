"""Simulation: :func:`simulate` and its :class:`SimResult`."""

from gantrylab.sim.result import SimResult
from gantrylab.sim.simulate import METHODS, simulate

__all__ = ["simulate", "SimResult", "METHODS"]
