"""The time-optimal move's limits (sway, cart speed, acceleration, jerk) and its design through a drive.

Each move is checked on the nonlinear crane by gantrylab's simulators (simulate, verify_move,
run_loop with the drive), not by the optimiser's own states.  The problems are small (N = 40, or
25 ms periods) to keep the solves cheap.
"""

import math

import numpy as np
import pytest

from gantrylab import CraneParams, crane_model, simulate
from gantrylab.control.optimal import DriveMove, RampedMove, SampledCommands, TimeOptimalMove, time_optimal_move
from gantrylab.control.protocol import Channel, DiscreteController
from gantrylab.errors import OptionError
from gantrylab.sim.drives import ForceActuator, SpeedDrive
from gantrylab.sim.loop import run_loop
from gantrylab.sim.verify import verify_move

pytest.importorskip("casadi")

D, LIMIT, N = 0.5, 2.0, 40
THETA_MAX = math.radians(10.0)


@pytest.fixture(scope="module")
def light():
    """The paper's crane with a frictionless pivot: its unbounded 0.5 m move swings the load past 30 deg."""
    return crane_model(CraneParams.preset("light"), "forced")


def _run(model, move, per=20):
    """The move's force profile on the nonlinear crane, ``per`` outputs in every interval, and the accelerations."""
    n = round(move.T / move.h)
    t = np.unique(np.concatenate([np.linspace(k * move.h, (k + 1) * move.h, per + 1) for k in range(n)]))
    t = np.append(t[t < move.T], move.T)
    ctl = move.controller()
    res = simulate(model, (0.0, move.T), model.state(), controller=ctl, t_eval=t)
    Z = np.vstack([res[s] for s in ("theta", "theta_dot", "x", "x_dot")])
    F = np.array([ctl.output(tk, None, None) for tk in t])
    qdd = np.array([model.accelerations(Z[:, i], F[i]) for i in range(t.size)])  # (theta'', x'')
    return t, res, qdd


def test_the_sway_bound_holds_between_the_nodes_on_the_nonlinear_crane(light):
    free = time_optimal_move(light, D, LIMIT, N=N)
    bounded = time_optimal_move(light, D, LIMIT, N=N, sway_limit=THETA_MAX)
    assert type(bounded) is TimeOptimalMove and bounded.solver["status"] == "Solve_Succeeded"
    assert np.max(np.abs(free.states[0])) > 2 * THETA_MAX  # the bound acts
    assert np.max(np.abs(bounded.states[0])) <= THETA_MAX * (1 + 1e-6)  # IPOPT's tolerance on a bound
    assert bounded.T > free.T  # what the bound costs
    t, res, qdd = _run(light, bounded)
    # the bound holds between the nodes too (the node bound is lowered where the RK4 check finds an
    # excess); 1e-5 rad is for the optimiser's RK4 against the simulation's adaptive steps (measured
    # 1e-7 rad), far below the excess of the node bound alone, max|theta''| h^2 / 8
    assert bounded.solver["sway_node_bound_rad"] < THETA_MAX
    assert np.max(np.abs(qdd[:, 0])) * bounded.h**2 / 8 > 1e-4
    assert np.max(np.abs(res["theta"])) <= THETA_MAX + 1e-5
    v = verify_move(light, bounded)
    assert abs(v["position_error_at_T_m"]) < 1e-3 and v["residual_sway_deg"] < 0.05


def test_the_sway_bound_holds_between_the_nodes_of_a_sampled_move(light):
    """On a grid of sample periods the bound is kept too, and the record names the bound imposed."""
    mv = time_optimal_move(light, D, LIMIT, N=20, sway_limit=THETA_MAX, Ts=0.05)
    node_bound = mv.solver["sway_node_bound_rad"]
    assert node_bound < THETA_MAX
    assert np.max(np.abs(mv.states[0])) <= node_bound * (1 + 1e-6)
    assert mv.solver["sway_peak_rad"] <= THETA_MAX
    _, res, _ = _run(light, mv)
    assert np.max(np.abs(res["theta"])) <= THETA_MAX + 1e-5


def test_cart_speed_and_acceleration_limits_hold_with_a_stepping_force(light):
    v_max, a_max = 0.6, 2.0
    mv = time_optimal_move(light, D, LIMIT, N=N, speed_limit=v_max, accel_limit=a_max)
    assert type(mv) is TimeOptimalMove and mv.solver["status"] == "Solve_Succeeded"
    t, res, qdd = _run(light, mv)
    # the limits hold at the nodes; between them within the curvature of the speed and the
    # acceleration over an interval (h = 29 ms): measured 0.03 % and 0.2 % of the limits
    assert np.max(np.abs(res["x_dot"])) <= 1.01 * v_max
    assert np.max(np.abs(qdd[:, 1])) <= 1.01 * a_max
    assert np.max(np.abs(qdd[:, 1])) > 0.99 * a_max  # the limit acts
    v = verify_move(light, mv)
    assert abs(v["position_error_at_T_m"]) < 1e-3 and v["residual_sway_deg"] < 0.05


def test_a_jerk_limit_makes_the_force_ramp_and_holds(light):
    j_max = 40.0
    mv = time_optimal_move(light, D, LIMIT, N=N, jerk_limit=j_max, sway_limit=THETA_MAX)
    assert type(mv) is RampedMove and mv.solver["status"] == "Solve_Succeeded"
    assert mv.force.size == N + 1 and mv.force[0] == pytest.approx(0.0, abs=1e-9)
    assert np.max(np.abs(mv.force)) <= LIMIT * (1 + 1e-6)
    t, res, qdd = _run(light, mv)
    # the jerk inside the intervals (the force linear there): differences of the acceleration
    inside = np.diff(np.floor(t / mv.h + 1e-9)) == 0
    jerk = np.diff(qdd[:, 1]) / np.diff(t)
    assert np.max(np.abs(jerk[inside])) <= 1.01 * j_max
    assert np.max(np.abs(jerk[inside])) > 0.99 * j_max
    v = verify_move(light, mv)
    assert abs(v["position_error_at_T_m"]) < 1e-3 and v["residual_sway_deg"] < 0.05


@pytest.mark.parametrize("which", ["speed", "force"])
def test_the_move_through_the_drive_arrives_behind_it_without_sway(light, which):
    Ts = 0.025
    mass = float(light.functions.mass_matrix(np.zeros(2), light.p)[1, 1])
    if which == "speed":
        drive = SpeedDrive(mass=mass, bandwidth=20.0, damping=1.0, force_limit=LIMIT)
        limits = {"command_limit": 1.0}
    else:
        drive = ForceActuator(time_constant=0.02, slew_rate=20.0, limit=LIMIT)
        limits = {"slew_limit": drive.slew_rate, "command_limit": drive.limit}
    mv = time_optimal_move(light, D, LIMIT, N=N, drive=drive, Ts=Ts, substeps=2, **limits)
    assert type(mv) is DriveMove and mv.h == Ts
    periods = mv.solver["periods"]
    assert mv.T == pytest.approx(periods * Ts, rel=1e-12) and mv.command.size == periods
    assert mv.solver["shorter"] not in (None, "Solve_Succeeded")  # one period fewer was tried and failed
    assert np.max(np.abs(mv.command)) <= limits["command_limit"] * (1 + 1e-6)
    span = (0.0, Ts * (periods + math.ceil(3.0 / Ts)))
    res = run_loop(light, mv.controller(), span, drive=drive, substeps=4)
    after = res.t >= mv.T - 1e-12
    assert np.max(np.abs(res["x"][after] - D)) < 1e-4
    # measured: 1e-4 deg behind either drive (the loop's RK4 against the plan's)
    assert np.degrees(np.max(np.abs(res["theta"][after]))) < 2e-3
    assert np.max(np.abs(res["F"])) <= LIMIT * (1 + 1e-3)
    ideal = time_optimal_move(light, D, LIMIT, N=N)
    span = (0.0, ideal.h * (N + math.ceil(3.0 / ideal.h)))
    if which == "force":  # the drive's own slew limit never acted: its force moved slower
        assert np.max(np.abs(np.diff(res["F_force"]))) / Ts <= drive.slew_rate * (1 + 1e-6)
        # the move for the ideal actuator, its force sent to the drive as the reference: the lag and the
        # slew limit leave the load swinging (measured 3.1 deg) and the cart off the target (0.42 m)
        plain = run_loop(light, DiscreteController(ideal.controller(), Ts=ideal.h), span, drive=drive, substeps=4)
        after = plain.t >= ideal.T
        assert np.degrees(np.max(np.abs(plain["theta"][after]))) > 0.5
        assert np.max(np.abs(plain["x"][after] - D)) > 0.1
    else:  # the move for the ideal actuator, commanded as its mean speeds, leaves the load swinging
        k = np.arange(N + 1)
        x = simulate(light, (0.0, ideal.T), light.state(), controller=ideal.controller(), t_eval=k * ideal.h)["x"]
        speeds = DiscreteController(
            SampledCommands(tuple(np.diff(x) / ideal.h), ideal.h), commands=(Channel("v", "m/s"),)
        )
        plain = run_loop(light, speeds, span, drive=drive, substeps=4)
        assert np.degrees(np.max(np.abs(plain["theta"][plain.t >= ideal.T]))) > 0.5


@pytest.mark.parametrize(
    "options, message",
    [
        ({"sway_limit": 0.0}, r"sway_limit = 0.0 is out of range; allowed: a finite number in \(0, 1.5708\) \[rad\]"),
        ({"sway_limit": 2.0}, r"sway_limit = 2.0 is out of range; allowed: a finite number in \(0, 1.5708\) \[rad\]"),
        ({"speed_limit": -1.0}, r"speed_limit = -1.0 is out of range; allowed: a finite number > 0 \[m/s\]"),
        ({"accel_limit": math.nan}, r"accel_limit = nan is invalid; allowed: a finite number > 0 \[m/s\^2\]"),
        ({"jerk_limit": "fast"}, r"jerk_limit = 'fast' is invalid; allowed: a finite number > 0 \[m/s\^3\]"),
        ({"slew_limit": 0}, r"slew_limit = 0 is out of range; allowed: a finite number > 0 \[N/s\]"),
        ({"Ts": -0.01}, r"Ts = -0.01 is out of range; allowed: a finite number > 0 \[s\]"),
        ({"command_limit": 1.0}, r"command_limit = 1.0 without a drive; allowed: None"),
        ({"drive": object()}, r"drive = object; allowed: a drive's linear model \(A, B, E, C, D, G"),
        (
            {"drive": {"A": [[0.0]], "B": [1.0, 2.0], "E": [0.0], "C": [1.0], "D": 0.0, "G": 0.0}},
            r"drive: A, B, E, C, D, G have the wrong shapes; allowed: A \(n, n\), B, E, C \(n,\)",
        ),
        (
            {"drive": {"A": [[-50.0]], "B": [math.inf], "E": [0.0], "C": [1.0], "D": 0.0, "G": 0.0}},
            r"drive.B = \[inf\] is invalid; allowed: finite numbers",
        ),
        (
            {"drive": SpeedDrive(mass=0.7, bandwidth=20.0), "jerk_limit": 10.0},
            r"jerk_limit = 10.0 with a drive whose output steps with its command \(D = 14\); allowed: None",
        ),
        (
            {"drive": SpeedDrive(mass=0.7, bandwidth=20.0), "slew_limit": 20.0},
            r"slew_limit = 20.0 with a drive whose output steps with its command \(D = 14\); allowed: None",
        ),
        ({"Ts": 1e-5}, r"Ts = 1e-05 s gives \d+ intervals for a move of .* s; allowed: at most 5000 \(raise Ts\)"),
    ],
)
def test_bad_options_are_one_line_naming_the_field_value_and_range(light, options, message):
    with pytest.raises(OptionError, match=message) as info:
        time_optimal_move(light, D, LIMIT, N=4, substeps=1, **options)
    assert "\n" not in str(info.value)
