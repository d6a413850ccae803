"""Consistency of the crane's Kalman filters, and LQR on their estimate against LQR on the true state.

The light crane (``light``: the sway damped by the rail's friction alone) moves 0.5 m on
the tanh path of :func:`gantrylab.control.scaling.tanh_path` under the LQR tracker of
:func:`gantrylab.control.scaling.lqr_tracker`, with a seeded random force on the cart
(:class:`gantrylab.sim.observers.ForceNoise`, its std ``--force`` N at each 10 ms
sample: the drive's force error) as the truth's process noise.  The observed loop reads
only the cart's encoder (``--counts`` per metre, counting down) and knows its commands;
the reference loop reads the true state.  For each seed and filter (EKF, UKF) it prints:

- ``inside``: the fraction of the samples whose NEES (full state, 4 dof) is inside the
  two-sided 95 % chi-square band of one run (per-sample check);
- ``resid`` and ``ratio``: the residual sway (max ``|theta|`` from T + 3 s to the end,
  :func:`gantrylab.sim.metrics.run_metrics`) on the estimate, and its ratio to the
  reference loop's with the same noise.

Then, over the seeds (M Monte-Carlo runs), the fraction of the samples whose mean NEES is
inside the 95 % band of the mean, chi2(4M)/M (Bar-Shalom, Li and Kirubarajan, 2001, 5.4.2).

With ``--member NAME`` (e.g. ``inteco-3dcrane``) the same is done on a member of the crane
family: its LQR (:func:`gantrylab.control.member_lqr.member_lqr`) takes it from the rest to
x = 0.4 m, y = 0.3 m with encoders on x, y and the rope's length, the random force on every
input; the residual sway is the largest of its sway angles' max ``|angle|`` from 5 s to the end
of an 8 s run.

Run: ``PYTHONPATH=src python benchmarks/observer_consistency.py --seeds 8``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gantrylab import CraneParams, crane_model
from gantrylab.control import scaling
from gantrylab.control.estimation import ExtendedKalmanFilter, UnscentedKalmanFilter, nees_band
from gantrylab.control.observed import ObservedController
from gantrylab.control.task import task_for
from gantrylab.sim.loop import Sampled, run_loop
from gantrylab.sim.metrics import run_metrics
from gantrylab.sim.observers import ForceNoise, nees, readings
from gantrylab.sim.sensors import Sensor, Sensors

TS = 0.01
INITIAL_STD = (0.01, 0.05, 1e-3, 0.01)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--force", type=float, default=0.01, help="std of the cart's random force [N]")
    ap.add_argument("--counts", type=float, default=1e5, help="encoder counts per metre")
    ap.add_argument("--preset", default="light")
    ap.add_argument("--member", default=None, help="a family member's preset instead of the paper crane's")
    args = ap.parse_args()
    if args.member:
        member(args)
        return
    model = crane_model(CraneParams.preset(args.preset), "forced")
    task = task_for(model, 0.5)
    path = scaling.tanh_path(model, task)
    lqr = scaling.lqr_tracker(model, task, path)
    t_end = round(path.T + 5.5)
    filters = {"EKF": ExtendedKalmanFilter, "UKF": UnscentedKalmanFilter}
    curves = {k: [] for k in filters}
    ratios = {k: [] for k in filters}
    print(f"{args.preset}: d 0.5 m, T {path.T:.2f} s, run to {t_end} s; force noise {args.force} N, {args.counts:g}/m")
    print(f"{'seed':>4} {'filter':>6} {'inside':>7} {'mean':>6} {'resid':>9} {'truth':>9} {'ratio':>6} {'cpu s':>6}")
    for seed in range(args.seeds):
        plant = ForceNoise(model, args.force, TS, t_end, seed=seed)
        sensors = Sensors({"x": Sensor(counts=args.counts)}, seed=seed)
        truth = run_loop(plant, Sampled(lqr, TS, substeps=2), (0.0, t_end), z0=np.zeros(4))
        r_truth = run_metrics(truth, path)["residual_sway_rad"]
        for name, kind in filters.items():
            f = kind(model, readings(sensors, ["x"], TS), TS, input_noise=plant.density)
            ctrl = ObservedController(f, lqr, INITIAL_STD, substeps=2)
            c0 = time.process_time()
            res = run_loop(plant, ctrl, (0.0, t_end), z0=np.zeros(4), sensors=sensors)
            cpu = time.process_time() - c0
            e = nees(res, ctrl)
            r = run_metrics(res, path)["residual_sway_rad"]
            curves[name].append(e["nees"])
            ratios[name].append(r / r_truth)
            print(
                f"{seed:4d} {name:>6} {e['inside']:7.3f} {e['nees'].mean():6.2f} {r:9.2e} {r_truth:9.2e} "
                f"{r / r_truth:6.2f} {cpu:6.2f}",
                flush=True,
            )
    M = args.seeds
    lo, hi = nees_band(4, M)
    for name in filters:
        mean = np.mean(curves[name], axis=0)
        inside = np.mean((mean >= lo) & (mean <= hi))
        rs = np.array(ratios[name])
        print(
            f"{name}: mean NEES over {M} runs inside [{lo:.2f}, {hi:.2f}] on {inside:.3f} of the samples; "
            f"residual ratio median {np.median(rs):.2f}, max {rs.max():.2f}, > 2 in {int(np.sum(rs > 2))} of {M}"
        )


def member(args) -> None:
    from gantrylab.control.member_lqr import MemberRegulator, member_lqr
    from gantrylab.model.family.linear import equilibrium
    from gantrylab.model.family.numeric import MemberModel
    from gantrylab.model.family.presets import member_preset

    model = MemberModel(member_preset(args.member))
    z0, u0 = equilibrium(model)
    inputs0 = dict(zip(model.input_names, u0))
    reg = MemberRegulator(model, member_lqr(model, 0.5), target={"x": 0.4, "y": 0.3}, Ts=TS)
    measured = [c for c in ("x", "y", "l") if c in model.state_names]
    sway = [n for n in model.state_names if n not in measured and not n.endswith("_dot")]
    std = [1e-3 if n in measured else (0.05 if n.endswith("_dot") else 0.01) for n in model.state_names]
    t_end = 8.0
    print(f"{args.member}: to x 0.4, y 0.3 m; force noise {args.force} N on {', '.join(model.input_names)}")
    curves, ratios = [], []
    for seed in range(args.seeds):
        plant = ForceNoise(model, args.force, TS, t_end, seed=seed)
        sensors = Sensors({c: Sensor(counts=args.counts) for c in measured}, seed=seed)
        ekf = ExtendedKalmanFilter(model, readings(sensors, measured, TS), TS, input_noise=plant.density)
        ctrl = ObservedController(ekf, reg, std, initial_state=z0)
        res = run_loop(plant, ctrl, (0.0, t_end), z0=z0, sensors=sensors, inputs0=inputs0)
        ref = run_loop(plant, reg, (0.0, t_end), z0=z0, inputs0=inputs0)
        e = nees(res, ctrl)
        tail = res.t >= 5.0
        r = max(np.abs(res[n][tail]).max() for n in sway)
        r0 = max(np.abs(ref[n][tail]).max() for n in sway)
        curves.append(e["nees"])
        ratios.append(r / r0)
        print(
            f"seed {seed}: EKF NEES ({e['dof']} dof) inside {e['inside']:.3f}, "
            f"residual {r:.2e} / {r0:.2e} = {r / r0:.2f}"
        )
    lo, hi = nees_band(len(model.state_names), args.seeds)
    inside = np.mean((np.mean(curves, axis=0) >= lo) & (np.mean(curves, axis=0) <= hi))
    print(f"mean NEES over {args.seeds} runs inside [{lo:.2f}, {hi:.2f}] on {inside:.3f}; ratio max {max(ratios):.2f}")


if __name__ == "__main__":
    main()
