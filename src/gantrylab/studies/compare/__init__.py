"""Anti-sway controllers compared on standard moves, against the time-optimal limit.

- :mod:`.scenarios`: the standard scenario set (0.2, 0.5, 1.0 m; nominal, rope ±20 %,
  sphere mass ±50 %; the paper's crane and the lightly damped ``light`` crane).
- :mod:`.controllers`: the registry of controllers, each designed on the nominal crane.
- :mod:`.designs`: the designs the registry builds on (rigid-body moves, shaped forces, LQR tracking).
- :mod:`.engine`: the designs' closed loops on the compiled engine (:func:`gantrylab.fast.loops.design_loop`).
- :mod:`~gantrylab.studies.compare.store`: the expensive designs (time-optimal moves, ...) kept on disk
  between runs, verified on load.
- :mod:`~gantrylab.studies.compare.workers`: forked worker processes for the time-optimal moves and the
  figures.
- :mod:`.run`: :func:`compare`, the computation, and its conclusions.
- :mod:`.scaled_run`: the same scenarios on any crane, the designs scaled to it
  (:func:`~gantrylab.studies.compare.scaled_run.compare_cranes`), the realistic loop on or off.

The move metrics are :func:`gantrylab.sim.metrics.move_metrics`; the job that
writes the tables and figures is :func:`gantrylab.app.jobs.compare.run_compare`.
Importing this package does not import matplotlib.
"""

from gantrylab.studies.compare.controllers import DEFAULT_CONTROLLERS, REGISTRY, resolve_controllers
from gantrylab.studies.compare.run import Comparison, Run, compare
from gantrylab.studies.compare.scaled_run import compare_cranes
from gantrylab.studies.compare.scenarios import PERTURBATIONS, Scenario, standard_scenarios

__all__ = [
    "compare",
    "compare_cranes",
    "Comparison",
    "Run",
    "standard_scenarios",
    "Scenario",
    "PERTURBATIONS",
    "REGISTRY",
    "DEFAULT_CONTROLLERS",
    "resolve_controllers",
]
