"""LQR from the cart's encoder alone: an extended Kalman filter estimates the sway.

The light crane moves 0.5 m under gantrylab's scaled LQR tracker.  A random force on the
cart (the drive's force error, 0.01 N at each 10 ms sample) disturbs it.  The observed
loop reads only an encoder of 1e5 counts per metre and its own commands; the EKF gives the
LQR the sway angle, its rate and the cart's speed.  The same move with the true state fed
back is run beside it.  Printed: the share of samples whose NEES is inside the 95 %
chi-square band, and the residual sway of the two loops.  With an output folder as the
argument, it also saves a figure of the true and estimated sway with the 2-sigma band.
"""

import sys
from pathlib import Path

import numpy as np

from gantrylab import CraneParams, crane_model
from gantrylab.control import scaling
from gantrylab.control.estimation import ExtendedKalmanFilter
from gantrylab.control.observed import ObservedController
from gantrylab.control.task import task_for
from gantrylab.sim.loop import Sampled, run_loop
from gantrylab.sim.metrics import run_metrics
from gantrylab.sim.observers import ForceNoise, nees, readings
from gantrylab.sim.sensors import Sensor, Sensors

Ts = 0.01
model = crane_model(CraneParams.preset("light"), "forced")
task = task_for(model, 0.5)
path = scaling.tanh_path(model, task)
lqr = scaling.lqr_tracker(model, task, path)
t_end = round(path.T + 5.5)

plant = ForceNoise(model, 0.01, Ts, t_end, seed=3)  # the truth: the crane with a random force on the cart
sensors = Sensors({"x": Sensor(counts=1e5)}, seed=3)  # what the controller reads
ekf = ExtendedKalmanFilter(model, readings(sensors, ["x"], Ts), Ts, input_noise=plant.density)
observed = ObservedController(ekf, lqr, initial_std=[0.01, 0.05, 1e-3, 0.01], substeps=2)
print(observed)

res = run_loop(plant, observed, (0.0, t_end), z0=np.zeros(4), sensors=sensors)
ref = run_loop(plant, Sampled(lqr, Ts, substeps=2), (0.0, t_end), z0=np.zeros(4))
e = nees(res, observed)
on_estimate = run_metrics(res, path)["residual_sway_rad"]
on_truth = run_metrics(ref, path)["residual_sway_rad"]
print(f"NEES inside [{e['band'][0]:.2f}, {e['band'][1]:.2f}] on {100 * e['inside']:.1f} % of the samples")
print(f"residual sway: {np.degrees(on_estimate):.3f} deg on the estimate, {np.degrees(on_truth):.3f} deg on the truth")

if len(sys.argv) > 1:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.2), layout="constrained")
    ax.fill_between(
        res.t,
        np.degrees(res["theta_hat"] - 2 * res["theta_std"]),
        np.degrees(res["theta_hat"] + 2 * res["theta_std"]),
        color="C0",
        alpha=0.25,
        lw=0,
        label="EKF ±2σ",
    )
    ax.plot(res.t, np.degrees(res["theta"]), "k", lw=1.0, label="true sway")
    ax.plot(res.t, np.degrees(res["theta_hat"]), "C0--", lw=1.0, label="EKF estimate (encoder only)")
    ax.set(xlabel="t [s]", ylabel="θ [deg]", title="Sway estimated from the cart's encoder and the commands")
    ax.legend(loc="upper right", fontsize=8)
    out = Path(sys.argv[1]) / "observer_sway.png"
    fig.savefig(out, dpi=120)
    print(f"figure: {out}")
