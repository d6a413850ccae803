r"""The rest-to-rest task of the environments: targets, bands, bounds and the default reward.

A move starts at rest with the load hanging at the crane's initial state (the
travel coordinates at 0, the rope at its length) and ends at rest at a target:
each travel coordinate at a distance drawn uniformly from ``distance`` (a
range [m]), and, on a hoisting crane, the rope at a length drawn uniformly
from ``rope`` (a range [m] inside the rope's range).

**Default reward.**  Per step of period :math:`T_s`, with the new state's
deviations from the target (travel coordinates :math:`e_i`, rope length
:math:`e_l`, sway angles :math:`\theta_j`) and the clipped action
:math:`a \in [-1, 1]^m`:

.. math::

    r = -T_s \Big[\sum_i \frac{e_i^2}{D^2} + \frac{e_l^2}{D^2}
        + w_\theta \sum_j \frac{\ell_e^2\,\theta_j^2}{D^2}
        + w_u \sum_k a_k^2\Big]

with :math:`D` the largest distance of the range, :math:`\ell_e` the
equivalent pendulum length at the start (so that :math:`\ell_e\theta` is the
load's swing in metres), :math:`w_\theta` = ``sway_weight`` (default 1) and
:math:`w_u` = ``effort_weight`` (default 0.01).  A move that starts at the
largest distance costs 1 per second at first; the reward is 0 at rest on the
target.  A step on which the crane leaves its bounds gets
:math:`-\text{failure\_penalty}` instead (default: the episode's time limit in
seconds, more than a move that stands still would lose).

**Target reached** (terminated): every state within its band at the end of a
step: travel and rope within :math:`\Delta x = d/250` of the target
(:data:`~gantrylab.control.task.X_BAND_FRACTION` of the move's own distance
:math:`d`, the largest coordinate's), sway within
:math:`\Delta\theta = \Delta x/(2\ell_e)` (the task's rule,
:func:`~gantrylab.control.task.task_for`), speeds within the band times the sway
frequency :math:`\omega = \sqrt{g/\ell_e}` (at rest).
**Failed** (terminated): a travel coordinate beyond :math:`\pm 2D` from the
start, the rope outside its range, a sway angle beyond :math:`\pm\pi/2`, or a
state that is not finite.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gantrylab import _checks
from gantrylab.control.task import SWAY_SHARE, X_BAND_FRACTION
from gantrylab.errors import OptionError
from gantrylab.gym.plant import Plant

__all__ = ["MoveTask", "RewardFunction"]

#: A reward of one's own: ``reward(observation, action, arrived, failed) -> rewards``, every argument with a
#: leading axis of the runs (``(n, ns)``, ``(n, m)``, ``(n,)``, ``(n,)``), returning ``(n,)`` floats.
RewardFunction = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def _range(name: str, value, low: float, high: float, unit: str, low_open: bool = True) -> tuple[float, float]:
    if isinstance(value, int | float):
        value = (value, value)
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise OptionError(f"{name} = {value!r} is invalid; allowed: a number or (low, high) [{unit}]") from None
    lo = _checks.number(f"{name} low", lo, low, high, unit=unit, low_open=low_open, high_open=False)
    hi = _checks.number(f"{name} high", hi, low, high, unit=unit, low_open=low_open, high_open=False)
    if hi < lo:
        raise OptionError(f"{name} = ({lo:g}, {hi:g}) is invalid; allowed: low <= high [{unit}]")
    return lo, hi


@dataclass(frozen=True)
class MoveTask:
    """The rest-to-rest task on a plant (module notes); validated on creation.

    Parameters
    ----------
    plant : Plant
    distance : float or (float, float)
        The range the travel targets are drawn from [m], > 0.
    rope : float or (float, float), optional
        The range the rope's target is drawn from [m] (a hoisting crane only; default its length).
    sway_weight, effort_weight : float
        :math:`w_\\theta`, :math:`w_u` (>= 0).
    failure_penalty : float
        The reward's loss on a failed step (>= 0).
    """

    plant: Plant
    distance: tuple
    rope: tuple | None = None
    sway_weight: float = 1.0
    effort_weight: float = 0.01
    failure_penalty: float = 10.0

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        set_("distance", _range("distance", self.distance, 0.0, 1000.0, "m"))
        p = self.plant
        if p.rope:
            lo, hi = p.rope_range
            length = float(p.z0[p.observed.index("l")])
            set_("rope", _range("rope", self.rope if self.rope is not None else length, lo, hi, "m", low_open=False))
        elif self.rope is not None:
            raise OptionError("rope: this crane does not hoist; allowed: None")
        for k in ("sway_weight", "effort_weight", "failure_penalty"):
            set_(k, _checks.nonnegative(k, getattr(self, k)))

    @property
    def scale(self) -> float:
        """:math:`D`, the largest distance [m]."""
        return self.distance[1]

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """A target state (observed order): travel and rope drawn from their ranges, the rest 0."""
        p = self.plant
        zt = np.zeros(len(p.observed))
        for c in p.travel:
            zt[p.observed.index(c)] = rng.uniform(*self.distance)
        if p.rope:
            zt[p.observed.index("l")] = rng.uniform(*self.rope)
        return zt

    def target_from(self, given) -> np.ndarray:
        """A target state from ``{coordinate: value}`` (travel coordinates and ``l``); the others as :meth:`sample`."""
        p = self.plant
        allowed = (*p.travel, *p.rope)
        zt = np.zeros(len(p.observed))
        if p.rope:
            zt[p.observed.index("l")] = float(p.z0[p.observed.index("l")])
        for c, v in dict(given).items():
            if c not in allowed:
                raise OptionError(f"target: {c!r} is not a target coordinate; allowed: {', '.join(allowed)}")
            zt[p.observed.index(c)] = _checks.number(f"target[{c!r}]", v)
        return zt

    def weights(self) -> np.ndarray:
        """The cost weights of the observed states (module notes)."""
        p = self.plant
        w = np.zeros(len(p.observed))
        D2 = self.scale**2
        for c in (*p.travel, *p.rope):
            w[p.observed.index(c)] = 1.0 / D2
        for c in p.sway:
            w[p.observed.index(c)] = self.sway_weight * p.pendulum_length**2 / D2
        return w

    def effort(self) -> np.ndarray:
        """The action cost weights."""
        return np.full(len(self.plant.inputs), self.effort_weight)

    def bands(self, zt: np.ndarray) -> np.ndarray:
        """The bands of a target's move (module notes)."""
        p = self.plant
        start = np.array([p.z0[p.observed.index(c)] for c in (*p.travel, *p.rope)])
        goal = np.array([zt[p.observed.index(c)] for c in (*p.travel, *p.rope)])
        d = float(np.max(np.abs(goal - start))) if goal.size else self.scale
        dx = X_BAND_FRACTION * max(d, 1e-3 * self.scale)
        dth = SWAY_SHARE * dx / p.pendulum_length
        g = float(p.params.g if p.params is not None else p.description.values["g"])
        w = math.sqrt(g / p.pendulum_length)
        out = np.zeros(len(p.observed))
        for i, name in enumerate(p.observed):
            speed = name.endswith("_dot")
            base = name[: -len("_dot")] if speed else name
            out[i] = (dth if base in p.sway else dx) * (w if speed else 1.0)
        return out

    def bounds(self) -> np.ndarray:
        """``(2, ns)``: the absolute bounds of the observed states (module notes)."""
        p = self.plant
        out = np.vstack([np.full(len(p.observed), -np.inf), np.full(len(p.observed), np.inf)])
        for c in p.travel:
            i = p.observed.index(c)
            out[:, i] = (-2 * self.scale, 2 * self.scale)
        for c in p.sway:
            i = p.observed.index(c)
            out[:, i] = (-math.pi / 2, math.pi / 2)
        if p.rope:
            out[:, p.observed.index("l")] = p.rope_range
        return out
