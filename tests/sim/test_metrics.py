"""Run, step and move metrics (gantrylab.sim.metrics) on hand-built signals and against python-control."""

import math

import numpy as np
import pytest

from gantrylab.control.path import TanhPath
from gantrylab.errors import OptionError
from gantrylab.sim.metrics import arrival_time, move_metrics, run_metrics, step_metrics


def test_negative_step_metrics():
    import control as ct

    G = ct.tf([-4.0], [1.0, 1.2, 4.0])
    t = np.linspace(0, 15, 15001)
    y = ct.step_response(G, T=t).outputs
    info = ct.step_info(G, T=t)
    ours = step_metrics(t, y, y_final=float(ct.dcgain(G)))
    assert ours["Overshoot"] == pytest.approx(info["Overshoot"], abs=1e-3)
    assert abs(ours["RiseTime"] - info["RiseTime"]) <= 2e-3


def test_goes_back_catches_a_retreat_during_the_move():
    from gantrylab.sim.result import SimResult

    t = np.linspace(0, 20, 2001)
    path = TanhPath()
    x = path.position(t) - 0.08 * np.exp(-(((t - 8.0) / 0.3) ** 2))  # backs up 8 cm after arriving, then returns
    sig = {"theta": 0 * t, "theta_dot": 0 * t, "x": x, "x_dot": np.gradient(x, t), "F": 0 * t}
    res = SimResult(
        t=t,
        signals=sig,
        units={k: "" for k in sig},
        state_names=("theta", "theta_dot", "x", "x_dot"),
        success=True,
        message="",
    )
    assert run_metrics(res, path)["goes_back_m"] > 0.05


def _signals(n=1001, t_end=10.0):
    t = np.linspace(0.0, t_end, n)
    return t, np.full(n, 0.5), np.zeros(n)


def test_move_time_needs_to_stay_in_the_band():
    t, x, th = _signals()
    x[t < 2.0] = 0.0
    assert arrival_time(t, x, th, 0.5) == pytest.approx(2.0)
    x[(t > 4.0) & (t < 4.5)] = 0.5 + 2.5e-3  # enters, leaves again, comes back
    assert arrival_time(t, x, th, 0.5) == pytest.approx(4.5)
    x[(t > 6.0) & (t < 6.2)] = 0.5 - 1.9e-3  # just inside the band
    assert arrival_time(t, x, th, 0.5) == pytest.approx(4.5)
    th[(t > 7.0) & (t < 7.5)] = math.radians(0.1)  # |theta| < 0.1 deg is strict
    assert arrival_time(t, x, th, 0.5) == pytest.approx(7.5)
    th[-1] = math.radians(0.2)  # out at the last sample: not arrived
    assert arrival_time(t, x, th, 0.5) == math.inf
    t, x, th = _signals()
    assert arrival_time(t, x, th, 0.5) == 0.0  # inside from the start


def test_move_metrics_on_a_hand_built_move():
    t = np.linspace(0.0, 10.0, 10001)
    x = np.where(t < 1.0, 0.5 * t, 0.5)
    th = np.where(t < 3.0, 0.0, math.radians(0.3) * np.exp(-(t - 3.0)))
    F = np.where(t < 1.0, 1.5, 0.0)
    v = np.where(t < 1.0, 0.5, 0.0)
    m = move_metrics(t, x, th, F, v, 0.5, planned_end=2.0, force_limit=1.5)
    assert m["residual_sway_deg"] == pytest.approx(0.3)
    # sway above 0.1 deg until 3 + ln 3 s
    assert m["move_time_s"] == pytest.approx(3.0 + math.log(3.0), abs=1.5e-3)
    assert m["peak_force_N"] == 1.5
    assert m["control_energy_N2s"] == pytest.approx(1.5**2 * 1.0, abs=2e-3)
    assert m["mechanical_work_J"] == pytest.approx(0.75, abs=1e-3)
    assert m["time_at_limit_s"] == pytest.approx(1.0, abs=2e-3)
    assert m["overshoot_m"] == 0.0 and m["final_position_error_m"] == 0.0
    with pytest.raises(OptionError, match="before the planned end"):
        move_metrics(t, x, th, F, v, 0.5, planned_end=11.0)
