"""The options an environment is made with, checked in one place for the single and the vectorised one."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from gantrylab import _checks
from gantrylab.errors import OptionError
from gantrylab.gym.cranes import resolve_crane
from gantrylab.gym.plant import Plant, plant_for
from gantrylab.gym.runs import default_substeps
from gantrylab.gym.task import MoveTask
from gantrylab.sim.drives import IdealDrive
from gantrylab.sim.sensors import Sensors

__all__ = ["EnvConfig", "make_config", "checked_render_mode"]


@dataclass(frozen=True)
class EnvConfig:
    """An environment's crane, task and options (see :func:`make_config`)."""

    plant: Plant
    task: MoveTask
    period: float
    substeps: int
    max_steps: int
    action_scale: np.ndarray
    sensors: Sensors | None
    reward: object
    terminate_on_arrival: bool

    def spaces(self) -> tuple[spaces.Box, spaces.Box]:
        """One crane's observation space (the observed states, unbounded) and action space ([-1, 1] per input)."""
        ns, m = len(self.plant.observed), len(self.plant.inputs)
        return spaces.Box(-np.inf, np.inf, (ns,), dtype=np.float64), spaces.Box(-1.0, 1.0, (m,), dtype=np.float32)


def checked_render_mode(mode: str | None) -> str | None:
    """``mode`` if an environment renders in it (None or ``"rgb_array"``), else an OptionError."""
    if mode not in (None, "rgb_array"):
        raise OptionError(f"render_mode = {mode!r} is unknown; allowed: None, 'rgb_array'")
    return mode


def _scale(plant: Plant, action_scale) -> np.ndarray:
    ideal = [isinstance(d, IdealDrive) for d in plant.drives]
    out = np.where(ideal, plant.force_scale, np.nan)
    if action_scale is None:
        given = {}
    elif isinstance(action_scale, Mapping):
        given = dict(action_scale)
    else:
        vals = np.atleast_1d(np.asarray(action_scale, dtype=float))
        if vals.shape != (len(plant.inputs),):
            raise OptionError(f"action_scale has {vals.size} values; allowed: one per input "
                              f"({', '.join(plant.inputs)}) or a mapping by input")  # fmt: skip
        given = dict(zip(plant.inputs, vals))
    for name, v in given.items():
        if name not in plant.inputs:
            raise OptionError(f"action_scale: {name!r} is not an input; allowed: {', '.join(plant.inputs)}")
        k = plant.inputs.index(name)
        unit = plant.units[name] if ideal[k] else "m/s"
        out[k] = _checks.positive(f"action_scale[{name!r}]", v, unit=unit)
    missing = [n for n, v in zip(plant.inputs, out) if not np.isfinite(v)]
    if missing:
        raise OptionError(
            f"action_scale of {', '.join(missing)} is missing; allowed: the speed command of a full action "
            "(> 0, m/s) for each input with a speed drive"
        )
    return out


def make_config(
    crane,
    *,
    distance,
    rope=None,
    period: float = 0.02,
    substeps: int | None = None,
    time_limit: float = 10.0,
    drives=None,
    action_scale=None,
    sensors: Sensors | None = None,
    reward=None,
    sway_weight: float = 1.0,
    effort_weight: float = 0.01,
    failure_penalty: float | None = None,
    terminate_on_arrival: bool = True,
) -> EnvConfig:
    """The checked options of an environment (the environments' parameters, documented there).

    Raises
    ------
    OptionError
        On a bad option (named, with its allowed range).
    """
    period = _checks.positive("period", period, unit="s")
    time_limit = _checks.positive("time_limit", time_limit, unit="s")
    max_steps = max(1, int(math.floor(time_limit / period + 1e-9)))
    plant = plant_for(resolve_crane(crane), drives)
    penalty = max_steps * period if failure_penalty is None else failure_penalty
    task = MoveTask(plant, distance, rope, sway_weight, effort_weight, penalty)
    nsub = default_substeps(task, period) if substeps is None else _checks.integer("substeps", substeps, 1, 100_000)
    if sensors is not None:
        if not isinstance(sensors, Sensors):
            raise OptionError(f"sensors is a {type(sensors).__name__}; allowed: gantrylab.sim.sensors.Sensors")
        for name, s in sensors.channels.items():
            if name not in plant.observed:
                raise OptionError(f"sensors: {name!r} is not a state; allowed: {', '.join(plant.observed)}")
            p = getattr(s, "period", None)
            if p is not None and abs(p / period - round(p / period)) > 1e-9 * (p / period):
                raise OptionError(
                    f"sensors: the period of {name!r}, {p:g} s, is invalid; allowed: None or a whole multiple "
                    f"of the environment's period {period:g} s"
                )
    if reward is not None and not callable(reward):
        raise OptionError(f"reward is a {type(reward).__name__}; allowed: None (the default) or a callable")
    return EnvConfig(
        plant=plant,
        task=task,
        period=period,
        substeps=nsub,
        max_steps=max_steps,
        action_scale=_scale(plant, action_scale),
        sensors=sensors,
        reward=reward,
        terminate_on_arrival=bool(terminate_on_arrival),
    )
