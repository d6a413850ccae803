"""Symbolic derivation (sympy) and the numeric code generated from it."""

from gantrylab.model.crane import CONFIGS, CraneConfig, crane_coefficients, crane_system
from gantrylab.model.lagrange import Body, LagrangianSystem

__all__ = ["Body", "LagrangianSystem", "CraneConfig", "CONFIGS", "crane_system", "crane_coefficients"]
