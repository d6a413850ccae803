"""gantrylab: dynamics and anti-sway control of gantry cranes.

The public API, re-exported explicitly.  Importing the package itself is light:
the names below are loaded on first use (the model and the simulator with
them, never matplotlib: figures live in :mod:`gantrylab.plotting`), so that a
command line stopped while it starts can still say so in one line.

>>> from gantrylab import CraneParams, crane_model, simulate
>>> model = crane_model(CraneParams.preset("paper"), "free")
>>> res = simulate(model, (0.0, 10.0), model.state(x=0.0624))
"""

from typing import TYPE_CHECKING

from gantrylab._version import __version__
from gantrylab.errors import ConfigFileError, GantrylabError, OptionError, ParameterError, SimulationError

if TYPE_CHECKING:  # what __getattr__ loads
    from gantrylab.model import CONFIGS, CraneConfig, crane_coefficients, crane_system
    from gantrylab.model.derivation import Derivation, derive
    from gantrylab.model.energy import EnergySurface, initial_condition_on_level, level_x, potential_surface
    from gantrylab.model.numeric import NumericModel, crane_model
    from gantrylab.params import CraneParams, apply_overrides, load_params, preset
    from gantrylab.sim import SimResult, simulate


def _load() -> None:
    """Import the re-exported names (once); they become attributes of the package."""
    from gantrylab.model import CONFIGS, CraneConfig, crane_coefficients, crane_system  # noqa: F401
    from gantrylab.model.derivation import Derivation, derive  # noqa: F401
    from gantrylab.model.energy import (  # noqa: F401
        EnergySurface,
        initial_condition_on_level,
        level_x,
        potential_surface,
    )
    from gantrylab.model.numeric import NumericModel, crane_model  # noqa: F401
    from gantrylab.params import CraneParams, apply_overrides, load_params, preset  # noqa: F401
    from gantrylab.sim import SimResult, simulate  # noqa: F401

    globals().update({k: v for k, v in locals().items() if k in __all__})


def __getattr__(name: str):
    """A re-exported name of :data:`__all__`, loaded on first use."""
    if name in __all__:
        _load()
        return globals()[name]
    raise AttributeError(f"module 'gantrylab' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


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
