"""Runs of one crane on one task, stepped together by the compiled step: the core of both environments.

:class:`Runs` holds ``n`` runs in the engine's lane blocks and advances all of
them by one sample period per :meth:`Runs.step`, each with its own action held
(:func:`gantrylab.fast.stepper.step`).  The single environment is ``n = 1``;
the vectorised one is ``n`` envs in one call.  Each run's result depends on its
own state, action and target only, never on the other runs.
"""

from __future__ import annotations

import math

import numpy as np

from gantrylab import _checks
from gantrylab.errors import OptionError
from gantrylab.fast.dop853 import LANES
from gantrylab.fast.stepper import StepBuffers, stepper_for
from gantrylab.gym.task import MoveTask
from gantrylab.sim.drives import IdealDrive

__all__ = ["Runs", "default_substeps", "STEP_RATIO", "DAMPING_RATIO"]

#: The largest step, as a fraction of the fastest sway period (or of a drive's period :math:`2\pi\tau`).
STEP_RATIO = 1.0 / 40.0
#: The largest step, as a multiple of the fastest friction time constant :math:`1/\lambda_{max}(M^{-1}D)`.
DAMPING_RATIO = 0.75


def default_substeps(task: MoveTask, period: float) -> int:
    """Steps per period for the fixed-step DOP853 to stay within 1e-9 of gantrylab's adaptive simulation.

    Each step is at most :data:`STEP_RATIO` of the fastest sway period (the shortest rope of the
    range) and of a drive's period, and :data:`DAMPING_RATIO` of the friction's time constant.
    """
    p = task.plant
    g = float(p.params.g if p.params is not None else p.description.values["g"])
    shortest = 2 * math.pi * math.sqrt(min(p.pendulum_length, *(p.rope_range or (math.inf,))) / g)
    if p.description is not None and p.description.double:
        shortest /= 4.0  # the second mode of a double pendulum is faster
    for d in p.drives:
        shortest = min(shortest, 2 * math.pi * d.time_scale())
    h = STEP_RATIO * shortest
    if p.damping_rate > 0:
        h = min(h, DAMPING_RATIO / p.damping_rate)
    return max(1, math.ceil(period / h))


class Runs:
    """``n`` runs of ``task``'s crane, advanced one ``period`` per :meth:`step`.

    Parameters
    ----------
    task : MoveTask
    n : int
        Runs (>= 1).
    period : float
        The sample period [s].
    substeps : int
        Fixed steps per period.
    action_scale : numpy.ndarray
        Per input, the command of a full action (+1): a force [N] (ideal drive) or a speed [m/s] (speed drive).

    Attributes
    ----------
    obs : numpy.ndarray
        ``(n, ns)``: the true state's deviations from the targets after the last step or reset.
    cost, arrived, failed : numpy.ndarray
        ``(n,)``: the last step's cost rate, and whether each run arrived or failed.
    """

    def __init__(self, task: MoveTask, n: int, period: float, substeps: int, action_scale: np.ndarray):
        p = task.plant
        self.task, self.plant = task, p
        self.n = _checks.integer("num_envs", n, 1, 1 << 20)
        self.period = _checks.positive("period", period, unit="s")
        self.substeps = _checks.integer("substeps", substeps, 1, 100_000)
        ns, m = len(p.observed), len(p.inputs)
        ny = len(p.loop.state_names)
        self._icmd = p.command_row
        buf = StepBuffers(self.n, ny, p.loop.n_constants, ns, m, p.rows, self._icmd)
        buf.substeps, buf.period_s = self.substeps, self.period
        self._y0 = p.loop_state(p.z0, self._offsets())
        buf.Y[:] = np.repeat(self._y0, LANES)[None, :]
        buf.C[:] = p.constants[None, :]
        scale = np.asarray(action_scale, dtype=float)
        if scale.shape != (m,) or not np.all(np.isfinite(scale)) or not np.all(scale > 0):
            raise OptionError(f"action_scale = {scale.tolist()} is invalid; allowed: {m} finite numbers > 0 "
                              f"({', '.join(p.inputs)})")  # fmt: skip
        buf.CMD[0], buf.CMD[1] = self._offsets(), scale
        buf.WQ[:] = task.weights()[None, :]
        buf.CU[:] = task.effort()
        buf.BOUND[:] = task.bounds()
        self.buf = buf
        self.Y, self.A, self.ZT, self.BAND, self.obs, self.OUT = buf.Y, buf.A, buf.ZT, buf.BAND, buf.OBS, buf.OUT
        self._args = (buf.buffer, buf.layout)
        self._step = stepper_for(p.loop)

    def _offsets(self) -> np.ndarray:
        """The commands of a zero action: the holding force through an ideal drive, speed 0 through a speed drive."""
        p = self.plant
        return np.array([h if isinstance(d, IdealDrive) else 0.0 for h, d in zip(p.holding, p.drives)])

    def reset(self, e: int, target: np.ndarray) -> None:
        """Put run ``e`` at rest at the crane's initial state, with ``target`` (observed order)."""
        b, j = divmod(e, LANES)
        self.Y[b, j::LANES] = self._y0
        self.ZT[e] = target
        self.BAND[e] = self.task.bands(target)
        self.obs[e] = self.plant.z0 - target
        self.OUT[e] = 0.0

    def state(self, e: int) -> np.ndarray:
        """Run ``e``'s true plant state (observed order)."""
        b, j = divmod(e, LANES)
        return self.Y[b, self.plant.rows * LANES + j]

    def command(self, e: int) -> np.ndarray:
        """Run ``e``'s held commands."""
        b, j = divmod(e, LANES)
        i = self._icmd
        return self.Y[b, (i + np.arange(len(self.plant.inputs))) * LANES + j]

    def step(self, actions) -> None:
        """Advance every run by one period with ``actions`` ``(n, m)`` held (clipped to [-1, 1])."""
        self.A[:] = actions
        self._step(*self._args)

    @property
    def cost(self) -> np.ndarray:
        return self.OUT[:, 0]

    @property
    def arrived(self) -> np.ndarray:
        return self.OUT[:, 1] > 0.5

    @property
    def failed(self) -> np.ndarray:
        return self.OUT[:, 2] > 0.5
