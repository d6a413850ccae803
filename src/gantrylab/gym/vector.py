"""Many cranes stepped in one compiled call: a Gymnasium vector environment.

:class:`CraneVectorEnv` runs ``num_envs`` copies of :class:`~gantrylab.gym.env.CraneEnv`
(the same options) as one batch of the compiled step: one call advances every
crane by one period.  Sub-environment ``i`` behaves as a ``CraneEnv`` reset with
``seed + i`` (a list of seeds gives each its own), episode for episode, bit for
bit.  Finished episodes are reset in Gymnasium's ``NEXT_STEP`` autoreset mode:
the step after a sub-environment terminated or truncated ignores its action,
resets it and returns its first observation with reward 0 and neither flag.
"""

from __future__ import annotations

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from gantrylab import _checks
from gantrylab.errors import OptionError
from gantrylab.gym.config import checked_render_mode, make_config
from gantrylab.gym.env import _bank
from gantrylab.gym.runs import Runs

__all__ = ["CraneVectorEnv"]


class CraneVectorEnv(VectorEnv):
    """``num_envs`` cranes on rest-to-rest moves, stepped together (module notes).

    Parameters
    ----------
    num_envs : int
        The number of sub-environments (>= 1).
    crane, distance, **options
        Those of :class:`~gantrylab.gym.env.CraneEnv` (``render_mode`` "rgb_array": the first sub-environment's scene).
    """

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, crane="paper", *, distance, render_mode: str | None = None, **options):
        self.num_envs = _checks.integer("num_envs", num_envs, 1, 1 << 20)
        cfg = make_config(crane, distance=distance, **options)
        self.render_mode = checked_render_mode(render_mode)
        self.config = cfg
        self.plant = cfg.plant
        self.single_observation_space, self.single_action_space = cfg.spaces()
        m = self.single_action_space.shape[0]
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / cfg.period))}
        self._runs = Runs(cfg.task, self.num_envs, cfg.period, cfg.substeps, cfg.action_scale)
        self._rngs = [seeding.np_random(None)[0] for _ in range(self.num_envs)]
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._done = np.zeros(self.num_envs, dtype=bool)
        self._banks: list = [None] * self.num_envs
        self._act = np.zeros((self.num_envs, m))

    def _reset_one(self, e: int, target=None) -> np.ndarray:
        task = self.config.task
        zt = task.target_from(target) if target is not None else task.sample(self._rngs[e])
        self._runs.reset(e, zt)
        self._steps[e] = 0
        obs = self._runs.obs[e].copy()
        if self.config.sensors is not None:
            self._banks[e] = _bank(self.config, self._rngs[e])
            obs = self._banks[e].read(0.0, self.plant.z0) - zt
        return obs

    def reset(self, *, seed=None, options: dict | None = None):
        """Reset every sub-environment (``seed``: an int, ``seed + i`` for sub-environment i, or a list)."""
        super().reset(seed=int(seed) if isinstance(seed, int | np.integer) else None)
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise OptionError(f"seed has {len(seeds)} entries; allowed: an int or {self.num_envs} seeds")
        for i, s in enumerate(seeds):
            if s is not None or seed is None:
                self._rngs[i] = seeding.np_random(s)[0]
        opts = dict(options or {})
        unknown = set(opts) - {"target"}
        if unknown:
            raise OptionError(f"reset option {sorted(unknown)[0]!r} is unknown; allowed: target")
        obs = np.stack([self._reset_one(e, opts.get("target")) for e in range(self.num_envs)])
        self._done[:] = False
        return obs, {}

    def step(self, actions):
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != self._act.shape or not np.isfinite(a).all():
            raise OptionError(f"actions have shape {a.shape}; allowed: {self._act.shape} finite numbers in [-1, 1]")
        cfg, runs = self.config, self._runs
        self._act[:] = a
        runs.step(self._act)
        self._steps += 1
        arrived, failed = runs.arrived.copy(), runs.failed.copy()
        obs = runs.obs.copy()
        if cfg.reward is None:
            reward = np.where(failed, -cfg.task.failure_penalty, -cfg.period * runs.cost)
        else:
            reward = np.asarray(cfg.reward(obs, np.clip(self._act, -1.0, 1.0), arrived, failed), dtype=float)
            if reward.shape != (self.num_envs,):
                raise OptionError(f"reward returned shape {reward.shape}; allowed: ({self.num_envs},)")
        if cfg.sensors is not None:
            for e in range(self.num_envs):
                t = self._steps[e] * cfg.period
                z = runs.state(e)
                self._banks[e].take(t, z)
                obs[e] = self._banks[e].read(t, z) - runs.ZT[e]
        terminated = failed | (arrived & cfg.terminate_on_arrival)
        truncated = ~terminated & (self._steps >= cfg.max_steps)
        done_before = np.flatnonzero(self._done)
        for e in done_before:
            obs[e] = self._reset_one(int(e))
        if done_before.size:
            reward[done_before] = 0.0
            terminated[done_before] = False
            truncated[done_before] = False
            arrived[done_before] = False
            failed[done_before] = False
        self._done = terminated | truncated
        return obs, reward, terminated, truncated, {"arrived": arrived, "failed": failed}

    def render(self):
        """The first sub-environment's scene (``render_mode="rgb_array"``), else None."""
        if self.render_mode != "rgb_array":
            return None
        from gantrylab.gym.render import scene

        return scene(self.plant, self._runs.state(0), self._runs.ZT[0].copy(), self.config.task.scale)
