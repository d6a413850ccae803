"""A reinforcement-learning policy for the light crane, against the LQR and shaped baselines on the same move.

The task: the light crane (preset ``light``: the paper's crane with a frictionless pivot, forced: no
spring; its sway rings, so that input shaping applies, while the paper's own pivot friction
overdamps it) moves 0.5 m rest to rest with |F| <= (M + m1 + m2) g / 20, the task of
gantrylab.control.task.task_for (bands 2 mm and 0.15 deg).  The policy: SAC (stable-baselines3) on
``CraneEnv("light", distance=0.5)`` at 50 Hz with
the default reward (gantrylab.gym.task), episodes of 8 s.  The baselines: the comparison's scaled
designs for the same crane and task (gantrylab.studies.scaled.run_nominal): ``lqr`` (LQR along a
tanh path) and ``zv+lqr``, ``zvd+lqr`` (input-shaped feed-forward with LQR feedback).

Every controller is measured with the same metrics (gantrylab.sim.metrics.move_metrics, the task's
bands): the move time (entering the bands for good), the residual sway (after the move's planned end,
the policy's arrival), the peak sway, the effort (the integral of F^2) and the final position error.
The trained policy runs deterministically, its force held over each 20 ms step.

Run: ``python examples/rl_train.py OUT [--timesteps N] [--seed S] [--baselines lqr,zv+lqr]`` (needs the ``rl`` extra:
stable-baselines3 and torch).  It writes ``OUT/rl_results.json`` and prints the table.
"""

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from gantrylab import CraneParams
from gantrylab.control.task import task_for
from gantrylab.gym import CraneEnv
from gantrylab.io import write_json
from gantrylab.sim.metrics import arrival_time, move_metrics
from gantrylab.studies.scaled import run_nominal

CRANE = "light"
DISTANCE = 0.5
PERIOD = 0.02
EPISODE = 8.0
BASELINES = ("lqr", "zv+lqr", "zvd+lqr")
SHOWN = ("arrived", "move_time_s", "residual_sway_deg", "max_sway_deg", "control_energy_N2s", "final_position_error_m")


def train(timesteps: int, seed: int):
    import torch
    from stable_baselines3 import SAC

    torch.set_num_threads(1)
    env = CraneEnv(CRANE, distance=DISTANCE, period=PERIOD, time_limit=EPISODE)
    model = SAC(
        "MlpPolicy",
        env,
        learning_rate=1e-3,
        buffer_size=200_000,
        learning_starts=min(1000, timesteps // 2),
        batch_size=256,
        gamma=0.99,
        policy_kwargs={"net_arch": [64, 64]},
        seed=seed,
        verbose=0,
    )
    model.learn(total_timesteps=timesteps)
    return model


def evaluate(model, t_end: float, task) -> dict:
    """The policy's deterministic run of the task for ``t_end`` seconds, measured as the baselines are."""
    env = CraneEnv(CRANE, distance=DISTANCE, period=PERIOD, time_limit=t_end, terminate_on_arrival=False)
    obs, _ = env.reset(seed=0, options={"target": {"x": DISTANCE}})
    names = env.state_names
    rows, forces = [env.crane_state()], []
    done = False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, _ = env.step(action)
        forces.append(env.commands()[0])
        rows.append(env.crane_state())
        done = terminated or truncated
    Z = np.array(rows)
    t = PERIOD * np.arange(len(Z))
    F = np.append(forces, forces[-1])
    x, th, xd = (Z[:, names.index(k)] for k in ("x", "theta", "x_dot"))
    arrive = arrival_time(t, x, th, task.distance, task.x_band, task.theta_band)
    planned = arrive if math.isfinite(arrive) else t[-1] / 2
    return move_metrics(t, x, th, F, xd, task.distance, planned, force_limit=task.force_limit,
                        x_band=task.x_band, theta_band=task.theta_band)  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--timesteps", type=int, default=25_000, help="SAC's training steps (default 25000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--baselines", default=",".join(BASELINES), help="comma-separated designs (default: %(default)s)")
    args = ap.parse_args()
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        sys.exit("this example needs the rl extra: pip install 'gantrylab[rl]'")
    params = CraneParams.preset(CRANE)
    task = task_for(params, DISTANCE)
    print(f"task: {task.describe()}")
    t0 = time.process_time()
    model = train(args.timesteps, args.seed)
    cpu = time.process_time() - t0
    print(f"SAC: {args.timesteps} steps in {cpu:.0f} s of CPU")
    rows = {}
    names = [n for n in args.baselines.split(",") if n]
    for run in run_nominal(params, task, names, engine=False) if names else []:
        rows[run.controller] = run.metrics if run.status == "ok" else {"status": run.status, "note": run.note}
    t_end = max([m["t_end_s"] for m in rows.values() if "t_end_s" in m] or [EPISODE])  # the baselines' length
    rows = {"sac": evaluate(model, t_end, task), **rows}
    print(f"\n{'controller':10s}" + "".join(f"{k:>24s}" for k in SHOWN))
    for name, m in rows.items():
        cells = "".join(f"{m.get(k, float('nan')):>24.4g}" if k != "arrived" else f"{str(m.get(k)):>24s}"
                        for k in SHOWN)  # fmt: skip
        print(f"{name:10s}{cells}")
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    clean = {n: {k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in m.items()}
             for n, m in rows.items()}  # fmt: skip
    write_json(out / "rl_results.json", {"task": task.as_dict(), "timesteps": args.timesteps,
                                         "train_cpu_s": cpu, "t_end_s": t_end, "controllers": clean})  # fmt: skip
    print(f"\nwrote {out / 'rl_results.json'}")


if __name__ == "__main__":
    main()
