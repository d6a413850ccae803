"""The Gymnasium environments against Gymnasium's own CartPole-v1, in the same process.

Rows:

1. one environment's step: ``gym.make(id)`` (Gymnasium's wrappers included, as for CartPole),
   random actions from a seeded generator, reset when an episode ends; time per step, best of
   ``BENCH_GYM_ROUNDS`` rounds of ``BENCH_GYM_STEPS`` steps, the environments' rounds in turn (so that
   a change of the machine's load reaches every one);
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

import gantrylab.gym  # noqa: F401  (registers the ids)

ROUNDS = int(os.environ.get("BENCH_GYM_ROUNDS", "5"))
STEPS = int(os.environ.get("BENCH_GYM_STEPS", "5000"))
WIDTH = int(os.environ.get("BENCH_GYM_WIDTH", "1024"))
VSTEPS = int(os.environ.get("BENCH_GYM_VSTEPS", "20"))
IDS = tuple(gantrylab.gym.REGISTERED)


def single_step_timer(env_id: str):
    """A function that times one round of ``STEPS`` steps of ``gym.make(env_id)``: seconds per step."""
    env = gym.make(env_id)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(STEPS)]

    def one_round(r: int) -> float:
        env.reset(seed=r)
        t0 = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        return (time.perf_counter() - t0) / STEPS

    return one_round


def vector_timer(envs):
    """A function that times one round of ``VSTEPS`` steps of a vector environment: sub-env steps per second."""
    envs.action_space.seed(0)
    actions = [envs.action_space.sample() for _ in range(VSTEPS)]
    envs.reset(seed=0)
    envs.step(actions[0])

    def one_round(r: int) -> float:
        t0 = time.perf_counter()
        for a in actions:
            envs.step(a)
        return VSTEPS * envs.num_envs / (time.perf_counter() - t0)

    return one_round


def interleaved(timers: dict, best) -> dict:
    """Each timer once per round, in turn (so that a change of the machine's load reaches all), best of rounds."""
    out: dict = {}
    for r in range(ROUNDS):
        for name, timer in timers.items():
            v = timer(r)
            out[name] = v if name not in out else best(out[name], v)
    return out


def main() -> None:
    single = interleaved({i: single_step_timer(i) for i in ("CartPole-v1", *IDS)}, min)
    cart = single["CartPole-v1"]
    print(f"one env step, gym.make, best of {ROUNDS} interleaved rounds of {STEPS} steps "
          "(ratio: time / CartPole-v1's, limit 2)")  # fmt: skip
    print(f"  {'CartPole-v1':28s} {cart * 1e6:8.2f} us")
    for env_id in IDS:
        print(f"  {env_id:28s} {single[env_id] * 1e6:8.2f} us   ratio {single[env_id] / cart:5.2f}")
    timers = {"CartPole-v1": vector_timer(gym.make_vec("CartPole-v1", num_envs=WIDTH, vectorization_mode="sync"))}
    for env_id in IDS:
        timers[env_id] = vector_timer(gym.make_vec(env_id, num_envs=WIDTH, vectorization_mode="vector_entry_point"))
    vec = interleaved(timers, max)
    sync = vec["CartPole-v1"]
    print(f"\nvectorised, {WIDTH} envs, best of {ROUNDS} interleaved rounds of {VSTEPS} steps (ratio: steps/s "
          "over CartPole-v1's SyncVectorEnv, limit 10)")  # fmt: skip
    print(f"  {'CartPole-v1 SyncVectorEnv':28s} {sync:12.4g} steps/s")
    for env_id in IDS:
        print(f"  {env_id:28s} {vec[env_id]:12.4g} steps/s   ratio {vec[env_id] / sync:6.1f}")


if __name__ == "__main__":
    main()
