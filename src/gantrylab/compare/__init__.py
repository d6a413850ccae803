"""Beyond the paper: anti-sway controllers compared on standard moves, against the time-optimal limit (issue 8).

- :mod:`.scenarios`: the standard scenario set (0.2, 0.5, 1.0 m; nominal, rope ±20 %,
  sphere mass ±50 %; the paper's crane and a lightly damped variant).
- :mod:`.controllers`: the registry of controllers, each designed on the nominal crane.
- :mod:`.metrics`: move time, residual sway, peak force, control energy.
- :mod:`.run`: :func:`compare` (computation) and :func:`run_compare` (the job: tables and figures).
- :mod:`.cli`: the options of ``gantrylab compare``.

Importing this package does not import matplotlib.
"""

from .controllers import DEFAULT_CONTROLLERS, REGISTRY, resolve_controllers
from .metrics import arrival_time, move_metrics
from .run import Comparison, Run, compare, run_compare
from .scenarios import PERTURBATIONS, Scenario, standard_scenarios

__all__ = ["compare", "run_compare", "Comparison", "Run", "standard_scenarios", "Scenario", "PERTURBATIONS",
           "REGISTRY", "DEFAULT_CONTROLLERS", "resolve_controllers", "arrival_time", "move_metrics"]
