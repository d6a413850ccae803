"""The Gymnasium environments against Gymnasium's own CartPole-v1, in the same process.

Rows:

1. one environment's step: ``gym.make(id)`` (Gymnasium's wrappers included, as for CartPole),
   random actions from a seeded generator, reset when an episode ends; time per step, best of
   ``BENCH_GYM_ROUNDS`` rounds of ``BENCH_GYM_STEPS`` steps;
2. the vectorised environment at ``BENCH_GYM_WIDTH`` sub-environments
   (``gym.make_vec(id, vectorization_mode="vector_entry_point")``: one compiled call steps every crane)
   against CartPole's ``SyncVectorEnv`` of the same width; sub-environment steps per second.

The figures of the issue: one env step at most 2x CartPole's time (ratio <= 2), the vectorised
env at least 10x CartPole's ``SyncVectorEnv`` in steps per second (ratio >= 10).

Environment: ``BENCH_GYM_ROUNDS`` (default 5), ``BENCH_GYM_STEPS`` (default 5000),
``BENCH_GYM_WIDTH`` (default 1024), ``BENCH_GYM_VSTEPS`` (vector steps per round, default 20).
"""

from __future__ import annotations

import os
import time

import gymnasium as gym
import numpy as np

import gantrylab.gym  # noqa: F401  (registers the ids)

ROUNDS = int(os.environ.get("BENCH_GYM_ROUNDS", "5"))
STEPS = int(os.environ.get("BENCH_GYM_STEPS", "5000"))
WIDTH = int(os.environ.get("BENCH_GYM_WIDTH", "1024"))
VSTEPS = int(os.environ.get("BENCH_GYM_VSTEPS", "20"))
IDS = tuple(gantrylab.gym.REGISTERED)


def single_step_seconds(env_id: str) -> float:
    """Best-of-rounds time of one ``env.step`` [s]."""
    env = gym.make(env_id)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(STEPS)]
    best = np.inf
    for r in range(ROUNDS):
        env.reset(seed=r)
        t0 = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        best = min(best, (time.perf_counter() - t0) / STEPS)
    env.close()
    return best


def vector_steps_per_second(envs) -> float:
    """Best-of-rounds sub-environment steps per second of a vector environment."""
    envs.action_space.seed(0)
    actions = [envs.action_space.sample() for _ in range(VSTEPS)]
    envs.reset(seed=0)
    envs.step(actions[0])
    best = 0.0
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        for a in actions:
            envs.step(a)
        best = max(best, VSTEPS * envs.num_envs / (time.perf_counter() - t0))
    envs.close()
    return best


def main() -> None:
    cart = single_step_seconds("CartPole-v1")
    print(f"one env step, gym.make, best of {ROUNDS} x {STEPS} steps (ratio: time / CartPole-v1's, limit 2)")
    print(f"  {'CartPole-v1':28s} {cart * 1e6:8.2f} us")
    for env_id in IDS:
        s = single_step_seconds(env_id)
        print(f"  {env_id:28s} {s * 1e6:8.2f} us   ratio {s / cart:5.2f}")
    sync = vector_steps_per_second(gym.make_vec("CartPole-v1", num_envs=WIDTH, vectorization_mode="sync"))
    print(f"\nvectorised, {WIDTH} envs, best of {ROUNDS} x {VSTEPS} steps (ratio: steps/s over CartPole-v1's "
          "SyncVectorEnv, limit 10)")  # fmt: skip
    print(f"  {'CartPole-v1 SyncVectorEnv':28s} {sync:12.4g} steps/s")
    for env_id in IDS:
        envs = gym.make_vec(env_id, num_envs=WIDTH, vectorization_mode="vector_entry_point")
        v = vector_steps_per_second(envs)
        print(f"  {env_id:28s} {v:12.4g} steps/s   ratio {v / sync:6.1f}")


if __name__ == "__main__":
    main()
