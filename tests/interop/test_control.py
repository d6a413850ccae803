"""gantrylab's cranes and controllers as python-control systems: names, responses, gains, closed loops."""

import control as ct
import numpy as np
import pytest

from gantrylab import simulate
from gantrylab.control.base import OpenLoop
from gantrylab.control.law import TwoLoopPID, gains_preset
from gantrylab.control.lqr import LQRTracker, lqr_gain
from gantrylab.control.member_lqr import MemberRegulator, member_lqr
from gantrylab.control.path import TanhPath
from gantrylab.errors import OptionError, ParameterError
from gantrylab.interop.control import (
    closed_loop,
    controller_to_control,
    crane_of,
    linear_to_control,
    operating_point,
    reference_to_control,
    signal_units,
    to_control,
)
from gantrylab.model.family.presets import preset_names
from gantrylab.model.numeric import NumericModel
from gantrylab.sim.member import simulate_member

#: Tight tolerances for both integrations (scipy's DOP853 on either side).
TIGHT = {"rtol": 1e-12, "atol": 1e-14}


def _ivp(tol):
    return {"solve_ivp_method": "DOP853", "solve_ivp_kwargs": dict(tol)}


# ---------------------------------------------------------------------- the cranes
@pytest.mark.parametrize("name", preset_names())
def test_every_preset_exports_with_its_names_and_shapes(name):
    model = crane_of(name)
    sys = to_control(name)
    lin = linear_to_control(name)
    states, inputs = list(model.state_names), list(model.input_names)
    assert isinstance(sys, ct.NonlinearIOSystem) and isinstance(lin, ct.StateSpace)
    assert sys.state_labels == states == sys.output_labels == lin.state_labels == lin.output_labels
    assert sys.input_labels == inputs == lin.input_labels
    n = len(states)
    assert lin.A.shape == (n, n) and lin.B.shape == (n, len(inputs))
    np.testing.assert_array_equal(lin.C, np.eye(n))
    assert set(signal_units(name)) == set(states) | set(inputs)
    # the analytic linearisation is python-control's finite-difference one of the exported system
    z_eq, u_eq = operating_point(name)
    fd = ct.linearize(sys, z_eq, u_eq)
    assert np.abs(fd.A - lin.A).max() <= 1e-6 * np.abs(lin.A).max()
    assert np.abs(fd.B - lin.B).max() <= 1e-6 * np.abs(lin.B).max()


def test_paper_configurations_export_their_inputs():
    free = to_control("paper", "free")
    assert free.ninputs == 0 and free.state_labels == ["theta", "theta_dot", "x", "x_dot"]
    assert to_control("paper", "full").input_labels == ["F"]
    assert signal_units("paper", "free") == {"theta": "rad", "theta_dot": "rad/s", "x": "m", "x_dot": "m/s"}
    lin = linear_to_control("light", "free")
    assert lin.B.shape == (4, 0) and np.all(np.linalg.eigvals(lin.A).real <= 1e-12)


def test_input_output_response_equals_simulate_paper_forced():
    model = crane_of("paper", "forced")
    T = np.linspace(0.0, 5.0, 501)
    a, b = 0.1, -0.03  # a ramp: python-control interpolates it exactly between its samples
    z0 = model.state(theta=0.05, x_dot=0.01)
    res = simulate(model, (0.0, 5.0), z0, controller=OpenLoop(lambda t: a + b * t), t_eval=T, **TIGHT)
    out = ct.input_output_response(to_control(model), T, a + b * T, z0, **_ivp(TIGHT))
    Z = np.array([res[k] for k in model.state_names])
    assert np.abs(Z).max() > 0.05  # it moves
    assert np.abs(out.states - Z).max() < 1e-8
    assert np.abs(out.outputs - Z).max() < 1e-8


def test_input_output_response_equals_simulate_member_3d():
    model = crane_of("inteco-3dcrane")
    z_eq, u_eq = operating_point(model)
    u = u_eq + np.array([2.0, -1.5, 0.3])  # both travel axes and a pull above the weight
    z0 = z_eq + 0.05 * np.eye(z_eq.size)[model.state_names.index("alpha")]
    T = np.linspace(0.0, 1.0, 101)
    res = simulate_member(model, 1.0, z0, dict(zip(model.input_names, u)), t_eval=T, **TIGHT)
    out = ct.input_output_response(to_control(model), T, np.repeat(u[:, None], T.size, 1), z0, **_ivp(TIGHT))
    Z = np.array([res[k] for k in model.state_names])
    assert np.abs(Z[model.state_names.index("l")] - z_eq[model.state_names.index("l")]).max() > 1e-4  # it hoists
    assert np.abs(out.states - Z).max() < 1e-8


# ---------------------------------------------------------------------- LQR
def test_lqr_on_the_exported_linearisation_equals_gantrylabs_gains():
    design = lqr_gain(crane_of("paper"))
    K, _, _ = ct.lqr(linear_to_control("paper"), design.Q, design.R)
    assert np.abs(K - design.K).max() <= 1e-10 * np.abs(design.K).max()
    for name, d in (("ip02-pendulum", 0.4), ("inteco-3dcrane", 0.5), ("two-load", 10.0)):
        member = member_lqr(crane_of(name), d)
        K, _, _ = ct.lqr(linear_to_control(name), np.diag(member.Q), np.diag(member.R))
        assert np.abs(K - member.K).max() <= 1e-10 * np.abs(member.K).max(), name  # relative: two-load's are 5e7


# ---------------------------------------------------------------------- the laws
@pytest.mark.parametrize("preset", ["paper", "robust"])
def test_two_loops_have_the_pids_transfer_functions(preset):
    gains = gains_preset(preset)
    law = controller_to_control(gains, ignore_limit=True)
    s = 1j * np.array([0.1, 1.0, 7.0, 60.0])
    for loop, pid in (("x", gains.x), ("theta", gains.theta)):
        # F from the set point: its own channel plus the rate channel times s (an unfiltered D reads the rate)
        got = law(s)[0, law.input_index[f"{loop}_ref"]] + s * law(s)[0, law.input_index[f"{loop}_ref_dot"]]
        want = pid.transfer_function()(s)
        np.testing.assert_allclose(got, want, rtol=1e-12)
        meas = law(s)[0, law.input_index[loop]] + s * law(s)[0, law.input_index[f"{loop}_dot"]]
        np.testing.assert_allclose(meas, -want, rtol=1e-12)


def _augmented_rhs(controller, model, t, z, s):
    u, ds = controller.output_and_derivative(t, z, s)
    return np.concatenate([model.rhs(t, z, u), np.asarray(ds, dtype=float)]), np.atleast_1d(u)


@pytest.mark.parametrize("kind", ["two-loop paper", "lqr tracker", "member lqi"])
def test_closed_loop_is_gantrylabs_augmented_system(kind):
    rng = np.random.default_rng(7)
    if kind == "member lqi":
        model = crane_of("inteco-3dcrane")
        controller = MemberRegulator(model, member_lqr(model, 0.5, integral=True), target={"x": 0.2, "y": -0.1})
        base, _ = operating_point(model)
    else:
        model = crane_of("paper")
        path = TanhPath(d=0.5, T=4.0)
        controller = (
            TwoLoopPID(model, gains_preset("paper"), path)
            if kind == "two-loop paper"
            else LQRTracker(model, lqr_gain(model), path)
        )
        base = np.zeros(4)
    loop = closed_loop(controller)
    n = len(model.state_names)
    assert loop.ninputs == 0 and loop.nstates == n + controller.n_states
    assert [k.split("_", 1)[1] for k in loop.state_labels] == [*model.state_names, *controller.state_names]
    for t in (0.5, 2.0, 3.3):
        z = base + 0.05 * rng.standard_normal(n)
        s = 0.02 * rng.standard_normal(controller.n_states)
        want, u = _augmented_rhs(controller, model, t, z, s)
        x = np.concatenate([z, s])
        np.testing.assert_allclose(loop.dynamics(t, x, np.zeros(0)), want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        np.testing.assert_allclose(loop.output(t, x, np.zeros(0))[n:], u, rtol=1e-12)


def test_interconnect_of_crane_and_filtered_pid_reproduces_gantrylabs_closed_loop():
    model = crane_of("paper")
    gains = gains_preset("robust")  # filtered derivatives, |F| <= 2 N
    controller = TwoLoopPID(model, gains, TanhPath(d=0.3, T=2.0, alpha=3.0))
    loop = ct.interconnect(
        [to_control(model), reference_to_control(controller), controller_to_control(controller, ignore_limit=True)],
        inplist=[],
        outlist=["theta", "x", "F"],
        outputs=["theta", "x", "F"],
    )
    z0 = model.state(theta=0.01)
    x0 = np.concatenate([z0, controller.initial_state(0.0, z0)])
    T = np.linspace(0.0, 2.0, 201)
    tol = {"rtol": 1e-10, "atol": 1e-12}  # gantrylab's defaults, on both sides
    out = ct.input_output_response(loop, T, 0.0, x0, **_ivp(tol))
    res = simulate(model, (0.0, 2.0), z0, controller=controller, t_eval=T, **tol)
    assert np.abs(res["F"]).max() < gains.limit  # the limit never acts: gantrylab's law is the linear one
    assert np.abs(res["x"][-1] - res["x"][0]) > 0.1  # the move happens
    Z = np.array([res[k] for k in (*model.state_names, *controller.state_names)])
    assert np.abs(out.states - Z).max() < 1e-8
    assert np.abs(out.outputs[2] - res["F"]).max() < 1e-8 * np.abs(res["F"]).max()


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "call, error, words",
    [
        (lambda: to_control("no-such-crane"), ParameterError, "'no-such-crane' is unknown; allowed: paper, light"),
        (lambda: to_control("paper", "sideways"), OptionError, "unknown configuration 'sideways'; known: free"),
        (lambda: to_control("paper", 3), OptionError, "config = 3 is invalid; allowed: free, forced, full"),
        (lambda: to_control("two-load", "forced"), OptionError, "config = 'forced' applies to the paper's crane"),
        (lambda: to_control("paper", friction=False), OptionError, "friction = False does not apply"),
        (lambda: to_control("ip02-pendulum", friction="yes"), OptionError, "friction = 'yes' is unknown"),
        (lambda: to_control(42), OptionError, "crane = 42 is invalid; allowed: a preset name"),
        (lambda: linear_to_control("paper", z0=[0.0, 1.0]), OptionError, "z0 = [0.0, 1.0] is invalid; allowed: 4"),
        (lambda: controller_to_control(gains_preset("robust")), OptionError, "|F| <= 2 N, which is not linear"),
        (
            lambda: controller_to_control(gains_preset("paper").replace(Ts=0.01)),
            OptionError,
            "is sampled (Ts = 0.01 s)",
        ),
        (lambda: controller_to_control("lqr"), OptionError, "controller = 'lqr' is invalid; allowed: a TwoLoopPID"),
        (
            lambda: reference_to_control(gains_preset("paper")),
            OptionError,
            "controller = a TwoLoopGains is invalid; allowed: a TwoLoopPID, LQRTracker",
        ),
    ],
)
def test_bad_input_gets_one_clear_line(call, error, words):
    with pytest.raises(error) as info:
        call()
    message = str(info.value)
    assert words in message and "\n" not in message


def test_a_built_model_is_used_as_it_is():
    model = crane_of("paper", "full")
    assert isinstance(model, NumericModel) and crane_of(model) is model
    with pytest.raises(OptionError, match="^friction = True is invalid with a built model; allowed: None"):
        crane_of(model, friction=True)
