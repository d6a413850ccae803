"""Flatness-based feed-forward with feedback, and the constrained MPC."""

import math
import time

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gantrylab import CraneParams, crane_model, simulate
from gantrylab.control import flatness as fl
from gantrylab.control import mpc
from gantrylab.control.base import PiecewiseConstantForce
from gantrylab.errors import OptionError

POS_TOL = 2e-3  # arrival band [m]
SWAY_TOL = math.radians(0.1)  # arrival sway band [rad]
TIME_OPTIMAL = {0.2: 1.093, 0.5: 1.578, 1.0: 2.068}  # s, |F| <= 2 N, paper crane (control.optimal)


def move_time(res, d):
    """Time from the start after which |x - d| <= 2 mm and |theta| < 0.1 deg for ever (inf if never)."""
    bad = (np.abs(res["x"] - d) > POS_TOL) | (np.abs(res["theta"]) >= SWAY_TOL)
    if not bad.any():
        return float(res.t[0])
    k = int(np.nonzero(bad)[0][-1])
    return float(res.t[k + 1]) if k + 1 < res.t.size else math.inf


@pytest.fixture(scope="module")
def paper_model():
    return crane_model(CraneParams.preset("paper"), "forced")


@pytest.fixture(scope="module")
def undamped():
    """The lightly damped crane: no pivot friction (pendulum zeta ~ 0.009)."""
    return CraneParams.preset("paper").replace(b1=0.0)


@pytest.fixture(scope="module")
def undamped_model(undamped):
    return crane_model(undamped, "forced")


@pytest.fixture(scope="module")
def flat_half(paper_model):
    """The default flatness controller for the 0.5 m move at |F| <= 2 N."""
    return fl.make_controller(paper_model, 0.5, 2.0)


# ----------------------------------------------------------------------------- the flat output
def test_flat_output_is_the_swing_free_point_without_pivot_friction(undamped, undamped_model):
    p = undamped
    J_O = p.m1 * (p.l**2 + 0.4 * p.r**2) + p.m2 * p.l**2 / 3  # inertia about the pivot
    md = p.m1 * p.l + p.m2 * p.l / 2  # first moment
    l_e = J_O / md  # equivalent simple pendulum
    fo = fl.flat_output(undamped_model)
    np.testing.assert_allclose(fo.lam, [l_e, 0.0, 1.0, 0.0], rtol=1e-12, atol=1e-12)
    z = np.random.default_rng(0).normal(size=(4, 50))
    np.testing.assert_allclose(fo(z), z[2] + l_e * z[0], rtol=0, atol=1e-12)
    # the defining property: y, y', y'' and y''' do not see F; y'''' does
    AkB = [fo.lam @ np.linalg.matrix_power(fo.A, k) @ fo.B[:, 0] for k in range(4)]
    assert max(abs(v) for v in AkB[:3]) < 1e-12 * abs(AkB[3])


def test_flat_output_with_pivot_friction_holds_velocities(paper_model):
    fo = fl.flat_output(paper_model)
    assert abs(fo.lam[1]) > 1e-3 and abs(fo.lam[3]) > 1e-3
    # theta = -y''/g on the linear model, whatever the friction
    np.testing.assert_allclose(fo.T_inv[0], [0.0, 0.0, -1.0 / paper_model.params.g, 0.0], atol=1e-14)


@pytest.mark.parametrize("smoothness", [3, 4])
def test_linear_reference_satisfies_the_linear_model(paper_model, smoothness):
    ref = fl.rest_to_rest_trajectory(paper_model, 0.5, 1.9, trajectory="linear", smoothness=smoothness)
    fo = ref.flat
    t = np.linspace(0.0, 1.9, 401)[1:-1]
    z, zd, F = ref.evaluate(t)
    scale = np.abs(zd).max()
    assert np.abs(fo.A @ z + fo.B * F - zd).max() < 1e-12 * scale
    h = 1e-5  # and zdot is the derivative of z (central differences, independent of T_inv)
    zd_fd = (ref.evaluate(t + h)[0] - ref.evaluate(t - h)[0]) / (2 * h)
    assert np.abs(zd_fd - zd).max() < 1e-7 * scale
    np.testing.assert_allclose(ref.evaluate(1.9 - 1e-9)[0], [0, 0, 0.5, 0], atol=1e-7)


@pytest.mark.parametrize("r", [3, 4, 6, 8])
def test_polynomial_end_conditions(r):
    P = fl.rest_to_rest_polynomial(r)
    s = np.linspace(0.0, 1.0, 201)
    assert P.degree() == 2 * r + 1 and abs(P(0.0)) < 1e-15 and abs(P(1.0) - 1.0) < 1e-15
    assert np.all(np.diff(P(s)) > -1e-15)  # monotone (to round-off): the flat output never goes back
    for k in range(1, r + 1):
        scale = np.abs(P.deriv(k)(s)).max()
        assert abs(P.deriv(k)(0.0)) < 1e-10 * scale and abs(P.deriv(k)(1.0)) < 1e-10 * scale
    assert abs(P.deriv(r + 1)(0.0)) > 1.0


@pytest.mark.parametrize("b1", [0.1, 0.0])
def test_nonlinear_reference_is_exact_on_the_nonlinear_model(b1):
    model = crane_model(CraneParams.preset("paper").replace(b1=b1), "forced")
    ref = fl.rest_to_rest_trajectory(model, 0.5, 1.9 if b1 else 1.2)
    T = ref.duration
    t = np.linspace(0.0, T, 301)[1:-1]
    z, zd, F = ref.evaluate(t)
    rhs = np.array([model.rhs(0.0, z[:, j], F[j]) for j in range(t.size)]).T
    assert np.abs(rhs - zd).max() < 1e-10 * np.abs(zd).max()
    assert np.degrees(np.abs(z[0]).max()) > 5  # a large-sway move, where the linear model is off
    # continuous at both ends (smoothness 4: the force too)
    z0, F0 = ref(1e-9)
    z1, F1 = ref(T - 1e-9)
    assert np.abs(z0).max() < 1e-8 and abs(F0) < 1e-6
    np.testing.assert_allclose(z1, [0, 0, 0.5, 0], atol=1e-8)
    assert abs(F1 - ref.F_end) < 1e-6 and ref.F_end == 0.0


def test_feedforward_alone_arrives_exactly_on_the_linear_model(paper_model):
    ctl = fl.make_controller(paper_model, 0.5, 2.0, trajectory="linear", feedback=False)
    fo, T = ctl.trajectory.flat, ctl.move_time
    sol = solve_ivp(
        lambda t, z: fo.A @ z + fo.B[:, 0] * ctl.output(t, z, ()),
        (0.0, T),
        np.zeros(4),
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
    )
    np.testing.assert_allclose(sol.y[:, -1], [0.0, 0.0, 0.5, 0.0], atol=1e-10)


@pytest.mark.parametrize("b1", [0.1, 0.0])
def test_nonlinear_feedforward_alone_arrives_exactly_on_the_nonlinear_crane(b1):
    model = crane_model(CraneParams.preset("paper").replace(b1=b1), "forced")
    ctl = fl.make_controller(model, 0.5, 2.0, feedback=False)
    res = simulate(model, (0.0, ctl.move_time + 1.0), model.state(), controller=ctl, dt=0.005)
    after = res.t >= ctl.move_time
    assert np.abs(res["x"][after] - 0.5).max() < 1e-8
    assert np.abs(res["theta"][after]).max() < 1e-8
    # the linear feed-forward alone is not exact there (large sway without friction)
    lin = fl.make_controller(model, 0.5, 2.0, trajectory="linear", feedback=False)
    rl = simulate(model, (0.0, lin.move_time + 1.0), model.state(), controller=lin, dt=0.005)
    assert np.abs(rl["theta"][rl.t >= lin.move_time]).max() > (1e-6 if b1 else 1e-2)


# ----------------------------------------------------------------------------- closed loop
@pytest.mark.parametrize("b1,trajectory", [(0.1, "nonlinear"), (0.0, "nonlinear"), (0.1, "linear"), (0.0, "linear")])
def test_flatness_with_feedback_arrives_on_the_nonlinear_crane(b1, trajectory):
    model = crane_model(CraneParams.preset("paper").replace(b1=b1), "forced")
    ctl = fl.make_controller(model, 0.5, 2.0, trajectory=trajectory)
    res = simulate(model, (0.0, ctl.move_time + 2.0), model.state(), controller=ctl, dt=0.002)
    after = res.t >= ctl.move_time + 0.1
    assert np.abs(res["x"][after] - 0.5).max() < POS_TOL
    assert np.degrees(np.abs(res["theta"][after]).max()) < 0.1
    assert np.abs(res["F"]).max() <= 2.0 + 1e-12
    assert move_time(res, 0.5) <= ctl.move_time + 0.1


def test_sampled_flatness_controller(paper_model):
    ctl = fl.make_controller(paper_model, 0.5, 2.0, Ts=0.01)
    res = simulate(paper_model, (0.0, 3.0), paper_model.state(), controller=ctl, dt=0.01)
    assert ctl.state_names == ("F_last",) and np.array_equal(res["F_last"][1:], res["F"][:-1])
    assert np.abs(res["F"]).max() <= 2.0 + 1e-12
    assert move_time(res, 0.5) <= ctl.move_time  # the zero-order hold costs little at 10 ms


def test_the_target_on_the_paper_crane(paper_model, flat_half):
    """0.5 m within 1.3x the time-optimal move with < 0.1 deg; < 0.5 deg with the rope 20 % off."""
    res = simulate(paper_model, (0.0, 5.0), paper_model.state(), controller=flat_half, dt=0.001)
    tm = move_time(res, 0.5)
    assert tm <= 1.3 * TIME_OPTIMAL[0.5]
    assert tm < flat_half.move_time  # inside the band before the reference ends
    nominal = paper_model.params
    for scale in (0.8, 1.2):
        plant = crane_model(nominal.replace(l=nominal.l * scale), "forced")
        r = simulate(plant, (0.0, 6.0), plant.state(), controller=flat_half, dt=0.002)
        residual = np.degrees(np.abs(r["theta"][r.t >= tm]).max())
        assert residual < 0.5, (scale, residual)
        assert math.isfinite(move_time(r, 0.5)) and np.abs(r["F"]).max() <= 2.0 + 1e-12


def test_rope_length_error_on_the_lightly_damped_crane(undamped, undamped_model):
    ctl = fl.make_controller(undamped_model, 0.5, 2.0)
    for scale in (0.8, 1.2):
        plant = crane_model(undamped.replace(l=undamped.l * scale), "forced")
        r = simulate(plant, (0.0, 5.0), plant.state(), controller=ctl, dt=0.002)
        assert np.degrees(np.abs(r["theta"][r.t >= ctl.move_time]).max()) < 0.5
        assert move_time(r, 0.5) < 3.0


def test_shortest_duration_is_at_the_force_limit(paper_model, flat_half):
    ref = flat_half.trajectory
    assert ref.peak_force <= 2.0 + 1e-9
    assert ref.peak_force >= 2.0 * (1 - 1e-4)  # the shortest: the limit is reached
    shorter = fl.rest_to_rest_trajectory(paper_model, 0.5, ref.duration * 0.999)
    assert shorter.peak_force > 2.0
    t = np.linspace(0, ref.duration, 20001)
    assert np.abs(ref.evaluate(t)[2]).max() <= 2.0 + 1e-9  # dense check, independent of the refinement
    half = fl.make_controller(paper_model, 0.5, 2.0, headroom=0.2, feedback=False).trajectory
    assert abs(half.peak_force - 1.6) < 1e-3 and half.duration > ref.duration


def test_move_times_against_the_time_optimal_move(paper_model):
    """The figures of the closing note (measured here, not stored)."""
    ratios = {}
    for d in (0.2, 0.5, 1.0):
        ctl = fl.make_controller(paper_model, d, 2.0)
        res = simulate(paper_model, (0.0, ctl.move_time + 1.0), paper_model.state(), controller=ctl, dt=0.001)
        ratios[d] = move_time(res, d) / TIME_OPTIMAL[d]
        assert np.abs(res["F"]).max() <= 2.0 + 1e-12
    assert all(1.0 < r < 1.3 for r in ratios.values()), ratios


# ----------------------------------------------------------------------------- MPC
@pytest.fixture(scope="module")
def mpc_half(paper_model):
    return mpc.make_controller(paper_model, 0.5, 2.0)


def test_mpc_discretisation_and_terminal_cost(mpc_half):
    import control as ct
    from scipy.linalg import expm

    from gantrylab.model.linearize import linearize

    lin = linearize(mpc_half.model)
    A, B = np.asarray(lin.A), np.asarray(lin.B)
    E = expm(np.block([[A, B], [np.zeros((1, 5))]]) * mpc_half.Ts)  # exact ZOH, independently
    np.testing.assert_allclose(mpc_half.Ad, E[:4, :4], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(mpc_half.Bd, E[:4, 4:], rtol=1e-12, atol=1e-14)
    assert mpc_half.dare_residual < 1e-9 * np.abs(mpc_half.P).max()
    K, _, _ = ct.dlqr(mpc_half.Ad, mpc_half.Bd, mpc_half.Q, mpc_half.R)
    np.testing.assert_allclose(mpc_half.K_lqr, K, rtol=1e-8)


def test_mpc_unconstrained_equals_the_discrete_lqr(paper_model):
    ctl = mpc.make_controller(paper_model, 0.5, None, N=60)
    ctl.initial_state(0.0, np.zeros(4))
    z = np.array([0.01, -0.02, 0.49, 0.01])  # near the target: no force limit anyway
    F = ctl.solve(0.0, z)[0]
    assert F == pytest.approx(float(-ctl.K_lqr[0] @ (z - [0, 0, 0.5, 0])), rel=1e-7)


def test_mpc_force_limit_and_arrival(paper_model, mpc_half):
    t0 = time.perf_counter()
    res = simulate(paper_model, (0.0, 10.0), paper_model.state(), controller=mpc_half, dt=mpc_half.Ts, substeps=4)
    wall = time.perf_counter() - t0
    assert np.abs(res["F"]).max() <= 2.0 + 1e-9
    assert mpc_half.max_bound_violation <= 1e-9
    assert np.abs(res["F"]).max() == pytest.approx(2.0)  # the limit is active
    tm = move_time(res, 0.5)
    assert tm < 3.0 and abs(res["x"][-1] - 0.5) < 1e-6  # arrives, settles, stays
    assert len(mpc_half.solve_times) == res.t.size
    assert wall < 5.0 and np.median(mpc_half.solve_times) < 0.01


def test_mpc_sway_limit(paper_model):
    free = mpc.make_controller(paper_model, 0.5, 2.0)
    r_free = simulate(paper_model, (0.0, 6.0), paper_model.state(), controller=free, dt=free.Ts)
    limit = math.radians(5.0)
    assert np.abs(r_free["theta"]).max() > 1.3 * limit  # the unconstrained MPC exceeds it
    ctl = mpc.make_controller(paper_model, 0.5, 2.0, sway_limit=limit)
    res = simulate(paper_model, (0.0, 6.0), paper_model.state(), controller=ctl, dt=ctl.Ts)
    assert np.abs(res["theta"]).max() <= 1.001 * limit and ctl.max_slack < 1e-6
    assert np.abs(res["F"]).max() <= 2.0 + 1e-9
    # between the samples too: replay the held forces on a fine grid
    F = res["F"][:-1]
    fine = simulate(
        paper_model,
        (0.0, 6.0),
        paper_model.state(),
        dt=0.001,
        controller=PiecewiseConstantForce(tuple(ctl.Ts * np.arange(1, F.size)), tuple(F)),
    )
    assert np.abs(fine["theta"]).max() <= 1.01 * limit
    assert math.isfinite(move_time(fine, 0.5)) and move_time(fine, 0.5) < 4.0


def test_mpc_lightly_damped_crane_and_repeatability(undamped_model):
    ctl = mpc.make_controller(undamped_model, 0.5, 2.0, sway_limit=math.radians(8.0))
    a = simulate(undamped_model, (0.0, 8.0), undamped_model.state(), controller=ctl, dt=ctl.Ts)
    b = simulate(undamped_model, (0.0, 8.0), undamped_model.state(), controller=ctl, dt=ctl.Ts)
    assert np.array_equal(a["x"], b["x"]) and np.array_equal(a["F"], b["F"])
    assert np.abs(a["F"]).max() <= 2.0 + 1e-9
    assert move_time(a, 0.5) < 5.0


@pytest.mark.parametrize("solver", ["daqp", "qrqp"])
def test_mpc_solvers_agree(paper_model, mpc_half, solver):
    other = mpc.make_controller(paper_model, 0.5, 2.0, solver=solver)
    z = np.array([-0.05, 0.1, 0.2, 0.4])
    mpc_half.initial_state(0.0, z)
    other.initial_state(0.0, z)
    np.testing.assert_allclose(other.solve(0.0, z), mpc_half.solve(0.0, z), atol=1e-6)


def test_mpc_tracking_the_flat_reference(paper_model):
    ctl = mpc.make_controller(paper_model, 0.5, 2.0, reference="flatness")
    res = simulate(paper_model, (0.0, 4.0), paper_model.state(), controller=ctl, dt=ctl.Ts)
    assert move_time(res, 0.5) <= 1.3 * TIME_OPTIMAL[0.5]
    assert np.abs(res["F"]).max() <= 2.0 + 1e-9 and ctl.move_time == pytest.approx(1.9036, abs=1e-3)


# ----------------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"d": 0.0}, r"d = 0.0 is out of range; allowed: a finite number != 0 \[m\]"),
        ({"d": math.nan}, r"d = nan is invalid"),
        ({"force_limit": -2.0}, r"force_limit = -2.0 is out of range; allowed: a finite number > 0 \[N\]"),
        ({"duration": -1.0}, r"duration = -1.0 is out of range; allowed: a finite number > 0 \[s\]"),
        ({"smoothness": 2}, r"smoothness = 2 is invalid; allowed: an integer 3 <= r <= 8"),
        ({"trajectory": "cubic"}, r"trajectory = 'cubic' is unknown; allowed: nonlinear, linear"),
        ({"headroom": 1.0}, r"headroom = 1.0 is out of range; allowed: a number 0 <= headroom < 1"),
        ({"feedback": "yes"}, r"feedback = 'yes' is invalid; allowed: True or False"),
        ({"force_limit": None}, r"duration = None needs a force_limit"),
        ({"Ts": 0.0}, r"Ts = 0.0 is out of range; allowed: a finite number > 0 \[s\]"),
        ({"duration": 0.3}, r"duration = 0.3 s is too short for an exact nonlinear move"),
        ({"Q": np.eye(3)}, r"Q must be 4x4"),
    ],
)
def test_flatness_option_errors(paper_model, kwargs, match):
    args = {"d": 0.5, **kwargs}
    with pytest.raises(OptionError, match=match):
        fl.make_controller(paper_model, args.pop("d"), **args)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"Ts": 0.0}, r"Ts = 0.0 is out of range; allowed: a finite number 0 < Ts <= 1 \[s\]"),
        ({"N": 1}, r"N = 1 is invalid; allowed: an integer 2 <= N <= 400"),
        ({"sway_limit": 2.0}, r"sway_limit = 2.0 is out of range; allowed: a finite number 0 < sway_limit < pi/2"),
        ({"solver": "gurobi"}, r"solver = 'gurobi' is unknown; allowed: qpoases, daqp, qrqp"),
        ({"R": 0.0}, r"R = 0.0 is out of range; allowed: a finite number > 0"),
        ({"Q": [1.0, 2.0]}, r"Q = \[1.0, 2.0\] is invalid; allowed: 4 non-negative diagonal weights"),
        ({"reference": "tanh"}, r"reference = 'tanh' is unknown; allowed: None, 'flatness'"),
        ({"force_limit": 0.0}, r"force_limit = 0.0 is out of range; allowed: a finite number > 0 \[N\] or None"),
        ({"slack_weight": -1.0}, r"slack_weight = -1.0 is out of range"),
    ],
)
def test_mpc_option_errors(paper_model, kwargs, match):
    with pytest.raises(OptionError, match=match):
        mpc.make_controller(paper_model, 0.5, **kwargs)


def test_unknown_keywords_and_models_are_refused(paper_model, free_model):
    with pytest.raises(TypeError):
        fl.make_controller(paper_model, 0.5, duraton=2.0)
    with pytest.raises(TypeError):
        mpc.make_controller(paper_model, 0.5, horizon=20)
    with pytest.raises(OptionError, match="force input"):
        fl.make_controller(free_model, 0.5)
    with pytest.raises(OptionError, match="force input"):
        mpc.make_controller(free_model, 0.5)
    with pytest.raises(OptionError, match="Q and R are the feedback's weights"):
        fl.make_controller(paper_model, 0.5, feedback=False, Q=[1, 1, 1, 1])
