r"""A crane as a Gymnasium environment: rest-to-rest moves with a continuous action.

The environment holds each action over one sample period (a zero-order hold)
and integrates the crane over it on the compiled engine
(:mod:`gantrylab.fast.stepper`: a fixed-step DOP853 of the equations generated
from the symbolic model, ``substeps`` steps per period, chosen so that a run
stays within 1e-9 of :func:`gantrylab.simulate` or
:func:`gantrylab.sim.member.simulate_member` driven by the same held inputs).

**Action**: one number per input in :math:`[-1, 1]` (clipped), the command
:math:`r_k = u_{0,k} + s_k a_k`: through an ideal drive a force (the holding
force :math:`u_0` of a hoist plus the scale :math:`s_k`, by default the force
that accelerates the axis at g/20), through a
:class:`~gantrylab.sim.drives.SpeedDrive` a speed command (:math:`u_0 = 0`,
``action_scale`` the speed of a full action).

**Observation**: the crane's state in the order of its simulation, each travel
coordinate and the rope length less its target (so the target is at 0), as
``float64``; with ``sensors`` (:class:`~gantrylab.sim.sensors.Sensors`) the
sensors' sampled, delayed, quantised and noisy readings instead, their noise
seeded from the environment's generator at each reset.

**Reward, termination**: :mod:`gantrylab.gym.task` (the default reward written
out); ``terminated`` when the target is reached (if ``terminate_on_arrival``)
or the crane leaves its bounds, ``truncated`` at ``time_limit``.  A reward of
one's own, ``reward(observation, action, arrived, failed)`` on arrays with a
leading axis of runs (the true state's deviations from the target, the clipped
actions), replaces the default.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from gantrylab.errors import OptionError
from gantrylab.gym.config import checked_render_mode, make_config
from gantrylab.gym.runs import Runs

__all__ = ["CraneEnv"]


class CraneEnv(gym.Env):
    """A crane on rest-to-rest moves (module notes).

    Parameters
    ----------
    crane : str, CraneParams or CraneDescription
        ``"paper"`` (or another preset of the paper's crane), ``"hoisting"``
        (:func:`~gantrylab.gym.cranes.hoisting_crane`), a family preset
        (``"inteco-3dcrane"``) or a crane object.
    distance : float or (float, float)
        The range of the travel targets [m].
    rope : float or (float, float), optional
        The range of the rope's target [m] (hoisting cranes; default its length).
    period : float, default 0.02
        The sample period [s].
    substeps : int, optional
        Fixed steps per period (default :func:`~gantrylab.gym.runs.default_substeps`).
    time_limit : float, default 10
        The episode's length [s] (truncation).
    drives : mapping, optional
        A drive per input (:class:`~gantrylab.sim.drives.IdealDrive`, default, or a
        :class:`~gantrylab.sim.drives.SpeedDrive` without limits).
    action_scale : mapping or sequence, optional
        The command of a full action per input (needed for speed drives) [N, N m or m/s].
    sensors : Sensors, optional
        What the observation measures (periods None or whole multiples of ``period``).
    reward : callable, optional
        A reward of one's own (module notes).
    sway_weight, effort_weight, failure_penalty : float
        The default reward's weights (:mod:`gantrylab.gym.task`; the penalty defaults to ``time_limit``).
    terminate_on_arrival : bool, default True
        End the episode when the target is reached.
    render_mode : {"rgb_array", None}
        ``render()`` returns the scene as an RGB array.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, crane="paper", *, distance, render_mode: str | None = None, **options):
        cfg = make_config(crane, distance=distance, **options)
        self.render_mode = checked_render_mode(render_mode)
        self.config = cfg
        self.plant = cfg.plant
        self.observation_space, self.action_space = cfg.spaces()
        m = self.action_space.shape[0]
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / cfg.period))}
        self._runs = Runs(cfg.task, 1, cfg.period, cfg.substeps, cfg.action_scale)
        self._act = np.zeros((1, m))
        self._steps = 0
        self._bank = None
        self._target = np.zeros(self.observation_space.shape[0])

    @property
    def state_names(self) -> tuple[str, ...]:
        """The observation's entries."""
        return self.plant.observed

    @property
    def input_names(self) -> tuple[str, ...]:
        """The action's entries (the plant's inputs)."""
        return self.plant.inputs

    @property
    def target(self) -> np.ndarray:
        """The episode's target state (observed order)."""
        return self._target.copy()

    @property
    def time(self) -> float:
        """The time since the reset [s]."""
        return self._steps * self.config.period

    def crane_state(self) -> np.ndarray:
        """The true state of the crane (observed order, not relative to the target)."""
        return self._runs.state(0).copy()

    def commands(self) -> np.ndarray:
        """The held commands of the last step (force [N] or speed [m/s] per input)."""
        return self._runs.command(0).copy()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start a move at rest; ``options={"target": {"x": 0.4, ...}}`` fixes the target, else it is drawn."""
        super().reset(seed=seed)
        opts = dict(options or {})
        unknown = set(opts) - {"target"}
        if unknown:
            raise OptionError(f"reset option {sorted(unknown)[0]!r} is unknown; allowed: target")
        task = self.config.task
        zt = task.target_from(opts["target"]) if "target" in opts else task.sample(self.np_random)
        self._target = zt
        self._runs.reset(0, zt)
        self._steps = 0
        obs = self._runs.obs[0].copy()
        if self.config.sensors is not None:
            self._bank = _bank(self.config, self.np_random)
            obs = self._bank.read(0.0, self.plant.z0) - zt
        return obs, {"target": zt.copy()}

    def step(self, action):
        """Advance the crane by one sample period with ``action`` held: ``(obs, reward, terminated,
        truncated, info)`` as Gymnasium defines them; ``info`` holds ``arrived`` and ``failed``.

        An action outside [-1, 1] is clipped; one of the wrong shape or not finite is refused with
        an :class:`~gantrylab.errors.OptionError`.
        """
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self._act.shape[1:] or not np.isfinite(a).all():
            raise OptionError(f"action = {a.tolist()} is invalid; allowed: {self._act.shape[1]} finite numbers in "
                              "[-1, 1] (clipped)")  # fmt: skip
        runs = self._runs
        self._act[0] = a
        runs.step(self._act)
        self._steps += 1
        out = runs.OUT[0]
        arrived, failed = bool(out[1] > 0.5), bool(out[2] > 0.5)
        obs = runs.obs[0].copy()
        cfg = self.config
        if cfg.reward is None:
            reward = -cfg.task.failure_penalty if failed else -cfg.period * float(out[0])
        else:
            clipped = np.clip(self._act, -1.0, 1.0)
            reward = float(np.asarray(cfg.reward(obs[None, :], clipped, np.array([arrived]), np.array([failed])))[0])
        if self._bank is not None:
            t = self._steps * cfg.period
            z = runs.state(0)
            self._bank.take(t, z)
            obs = self._bank.read(t, z) - self._target
        terminated = failed or (arrived and cfg.terminate_on_arrival)
        truncated = (not terminated) and self._steps >= cfg.max_steps
        return obs, reward, terminated, truncated, {"arrived": arrived, "failed": failed}

    def render(self):
        """The scene as an RGB array ``(height, width, 3)`` (``render_mode="rgb_array"``), else None."""
        if self.render_mode != "rgb_array":
            return None
        from gantrylab.gym.render import scene

        return scene(self.plant, self._runs.state(0), self._target, self.config.task.scale)


def _bank(cfg, rng: np.random.Generator):
    """A run's sensor bank, its noise seeded from the environment's generator."""
    from gantrylab.sim.sensors import Sensors

    seed = int(rng.integers(0, 2**62))
    sensors = Sensors(cfg.sensors.channels, seed=seed)
    return sensors.start(cfg.plant.observed, cfg.period, 0.0, cfg.plant.z0)
