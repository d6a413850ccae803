"""Analysis of the crane: energy surfaces and level sets (more to come)."""

from .energy import (PAPER_LEVELS, EnergySurface, initial_condition_on_level, level_x,
                     level_x_expression, potential_surface)

__all__ = ["EnergySurface", "potential_surface", "level_x", "level_x_expression",
           "initial_condition_on_level", "PAPER_LEVELS"]
