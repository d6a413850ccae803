"""gantrylab: dynamics and anti-sway control of gantry cranes.

The public API, re-exported explicitly.  Importing it does not import
matplotlib (figures live in :mod:`gantrylab.plotting`).

>>> from gantrylab import CraneParams, crane_model, simulate
>>> model = crane_model(CraneParams.preset("paper"), "free")
>>> res = simulate(model, (0.0, 10.0), model.state(x=0.0624))
"""

from gantrylab._version import __version__
from gantrylab.errors import ConfigFileError, GantrylabError, OptionError, ParameterError, SimulationError
from gantrylab.model import CONFIGS, CraneConfig, crane_coefficients, crane_system
from gantrylab.model.derivation import Derivation, derive
from gantrylab.model.energy import EnergySurface, initial_condition_on_level, level_x, potential_surface
from gantrylab.model.numeric import NumericModel, crane_model
from gantrylab.params import CraneParams, apply_overrides, load_params, preset
from gantrylab.sim import SimResult, simulate

__all__ = [
    "CraneParams",
    "preset",
    "load_params",
    "apply_overrides",
    "CraneConfig",
    "CONFIGS",
    "crane_system",
    "crane_coefficients",
    "NumericModel",
    "crane_model",
    "Derivation",
    "derive",
    "simulate",
    "SimResult",
    "EnergySurface",
    "potential_surface",
    "level_x",
    "initial_condition_on_level",
    "GantrylabError",
    "ParameterError",
    "ConfigFileError",
    "OptionError",
    "SimulationError",
    "__version__",
]
