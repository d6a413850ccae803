"""The crane's Kalman filters: consistency on a noisy move, LQR on their estimate, the protocol, bad input."""

import numpy as np
import pytest
import scipy.linalg

from gantrylab import CraneParams, crane_model
from gantrylab.control import scaling
from gantrylab.control.estimation import (
    ExtendedKalmanFilter,
    Reading,
    UnscentedKalmanFilter,
    _expm,
    nees_band,
    van_loan,
)
from gantrylab.control.observed import ObservedController
from gantrylab.control.protocol import Channel, DiscreteController
from gantrylab.control.task import task_for
from gantrylab.errors import OptionError
from gantrylab.sim.loop import Sampled, run_loop
from gantrylab.sim.metrics import run_metrics
from gantrylab.sim.observers import ForceNoise, nees, readings
from gantrylab.sim.sensors import Difference, Sensor, Sensors

TS = 0.01
INITIAL_STD = (0.01, 0.05, 1e-3, 0.01)


@pytest.fixture(scope="module")
def light():
    return crane_model(CraneParams.preset("light"), "forced")


@pytest.fixture(scope="module")
def move(light):
    """The light crane's 0.5 m move under the LQR tracker, a random force on the cart, an encoder of 1e5/m."""
    task = task_for(light, 0.5)
    path = scaling.tanh_path(light, task)
    lqr = scaling.lqr_tracker(light, task, path)
    t_end = round(path.T + 5.5)
    plant = ForceNoise(light, 0.01, TS, t_end, seed=3)
    sensors = Sensors({"x": Sensor(counts=1e5)}, seed=3)
    ekf = ExtendedKalmanFilter(light, readings(sensors, ["x"], TS), TS, input_noise=plant.density)
    ctrl = ObservedController(ekf, lqr, INITIAL_STD, substeps=2)
    observed = run_loop(plant, ctrl, (0.0, t_end), z0=np.zeros(4), sensors=sensors)
    truth = run_loop(plant, Sampled(lqr, TS, substeps=2), (0.0, t_end), z0=np.zeros(4))
    return {"path": path, "ctrl": ctrl, "observed": observed, "truth": truth, "plant": plant, "sensors": sensors}


def test_ekf_nees_is_inside_the_chi_square_band_on_most_samples(move):
    e = nees(move["observed"], move["ctrl"])
    lo, hi = e["band"]
    assert (lo, hi) == pytest.approx(nees_band(4))
    assert e["inside"] >= 0.9
    # the error is not hidden by a covariance grown large: the sway's 2-sigma stays a small fraction of the sway
    assert np.max(e["std"][0, e["t"] > 2.0]) < 0.25 * np.max(np.abs(move["truth"]["theta"]))
    # the sway estimate itself, against its own block of the covariance
    sway = nees(move["observed"], move["ctrl"], channels=("theta", "theta_dot"))
    assert sway["dof"] == 2 and sway["band"] == pytest.approx(nees_band(2))
    assert sway["inside"] >= 0.9


def test_lqr_on_the_estimate_keeps_the_residual_sway_within_twice_the_true_states(move):
    on_estimate = run_metrics(move["observed"], move["path"])
    on_truth = run_metrics(move["truth"], move["path"])
    assert on_estimate["residual_sway_rad"] <= 2.0 * on_truth["residual_sway_rad"]
    # paired runs (the same force): what the estimate adds to the sway is below the sway itself
    tail = move["observed"].t >= on_truth["residual_window_s"][0]
    added = np.max(np.abs(move["observed"]["theta"][tail] - move["truth"]["theta"][tail]))
    assert added < on_truth["residual_sway_rad"]
    assert abs(on_estimate["final_position_error_m"]) < 0.01 * 0.5  # it also arrives


def test_the_loop_measured_only_the_encoder(move):
    res = move["observed"]
    counts = res["x_meas"] * 1e5
    assert np.allclose(counts, np.round(counts), rtol=0.0, atol=1e-6)  # whole encoder counts
    assert np.array_equal(res["theta_meas"], res["theta"])  # unread channels are reported, not used
    # the first prediction is the rest, and the estimate then follows the true sway
    assert res["theta_hat"][0] == 0.0
    late = res.t > 2.0
    err = res["theta_hat"][late] - res["theta"][late]
    assert np.sqrt(np.mean(err**2)) < 0.3 * np.sqrt(np.mean(res["theta"][late] ** 2))
    assert np.all(res["theta_std"] > 0)


def test_ekf_and_ukf_agree_on_a_small_sway(light, move):
    """Near the rest the crane is nearly linear: the two filters give the same estimate on the same readings."""
    res = move["observed"]
    rd = move["ctrl"].observer.readings
    kw = {"input_noise": move["plant"].density}
    ekf = ExtendedKalmanFilter(light, rd, TS, **kw)
    ukf = UnscentedKalmanFilter(light, rd, TS, **kw)
    P0 = np.diag(np.square(INITIAL_STD))
    (ze, Pe), (zu, Pu) = (np.zeros(4), P0), (np.zeros(4), P0)
    worst = 0.0
    for k in range(300):
        y, u = [res["x_meas"][k]], [res["F_cmd"][k]]
        ze, Pe = ekf.update(ze, Pe, y, k)
        zu, Pu = ukf.update(zu, Pu, y, k)
        worst = max(worst, float(np.max(np.abs(ze - zu) / np.sqrt(np.diag(Pe)))))
        ze, Pe = ekf.predict(ze, Pe, u)
        zu, Pu = ukf.predict(zu, Pu, u)
    assert worst < 0.05
    assert np.allclose(Pu, Pe, rtol=0.05, atol=0.0)


def test_van_loan_gives_the_exact_discretisation(light):
    A, B = light.jacobian(np.zeros(4), [0.0])
    W = B @ B.T * 2e-5
    Phi, Qd = van_loan(A, W, TS)
    assert np.allclose(Phi, scipy.linalg.expm(A * TS), rtol=1e-13, atol=1e-15)
    tau = np.linspace(0.0, TS, 21)
    vals = np.array([scipy.linalg.expm(A * s) @ W @ scipy.linalg.expm(A * s).T for s in tau])
    quad = scipy.integrate.simpson(vals, x=tau, axis=0)
    assert np.abs(Qd - quad).max() < 1e-9 * np.abs(quad).max()
    for scale in (3.0, 100.0):  # a norm of tens, and of hundreds (a dozen squarings)
        X = np.random.default_rng(0).standard_normal((8, 8)) * scale
        E = scipy.linalg.expm(X)
        assert np.allclose(_expm(X), E, rtol=1e-12, atol=1e-12 * np.abs(E).max())


def test_readings_take_the_sensors_quantisation_noise_and_rate():
    s = Sensors({"x": Sensor(counts=2e4, noise=1e-5), "theta": Sensor.camera(rate=50.0, delay=0, noise=2e-3)}, seed=1)
    x, th = readings(s, ["x", "theta"], 0.01)
    assert x.variance == pytest.approx(1e-10 + (1 / 2e4) ** 2 / 12, rel=1e-12)
    assert x.offset == pytest.approx(-0.5 / 2e4) and x.every == 1
    assert th.variance == pytest.approx(4e-6) and th.offset == 0.0 and th.every == 2


def test_a_slow_reading_is_used_only_when_fresh(light):
    f = ExtendedKalmanFilter(light, [Reading("x", 1e-10), Reading("theta", 1e-6, every=3)], TS, input_noise=[1e-4])
    assert f.fresh(0).tolist() == [True, True] and f.fresh(1).tolist() == [True, False]
    z, P = np.zeros(4), 1e-4 * np.eye(4)
    z1, _ = f.update(z, P, [0.0, 0.01], 1)
    z3, _ = f.update(z, P, [0.0, 0.01], 3)
    assert z1[0] == 0.0 and z3[0] > 0.005


def test_the_protocol_runs_the_observed_controller_from_the_encoder_alone(light, move):
    dc = DiscreteController(move["ctrl"])
    assert dc.measurements == (Channel("x", "m"),)
    assert dc.commands == (Channel("F", "N"),)
    assert dc.Ts == TS
    dc.reset(0.0, {"x": 0.0})
    u0 = dc.step(0.0, {"x": 0.0})
    u1 = dc.step(TS, [1e-5])
    assert u0.shape == (1,) and np.isfinite(u1).all()
    assert dc.state[0] == 2  # two samples taken
    assert "theta_hat" in dc.state_names and "P_theta_theta" in dc.state_names
    with pytest.raises(OptionError, match="unknown theta"):
        dc.step(2 * TS, {"x": 0.0, "theta": 0.0})


def test_the_filter_runs_on_a_three_dimensional_member():
    from gantrylab.model.family.linear import equilibrium
    from gantrylab.model.family.numeric import MemberModel
    from gantrylab.model.family.presets import member_preset

    model = MemberModel(member_preset("inteco-3dcrane"))
    z, u = equilibrium(model)
    f = ExtendedKalmanFilter(model, [Reading(c, 1e-9) for c in ("x", "y", "l")], TS, input_noise=np.full(model.m, 1e-3))
    P = 1e-4 * np.eye(z.size)
    zc, Pc = f.update(z, P, [0.0, 0.0, z[model.state_names.index("l")]], 0)
    z1, P1 = f.predict(zc, Pc, u)
    assert np.allclose(z1, z, atol=1e-12)  # the rest, held by the hoist's pull, stays the rest
    i = model.state_names.index("x")
    assert np.all(np.linalg.eigvalsh(P1) > 0) and P1[i, i] > Pc[i, i]  # the position's certainty is lost again


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda m: Reading("x", 0.0), r"reading x variance = 0(\.0)? is out of range; allowed: a finite number > 0"),
        (lambda m: Reading("x", 1e-8, every=0), "reading x every = 0 is invalid; allowed: an integer >= 1"),
        (lambda m: ExtendedKalmanFilter(m, [Reading("y", 1e-8)], TS, input_noise=[1]), "reading 'y': no such state"),
        (lambda m: ExtendedKalmanFilter(m, [], TS, input_noise=[1]), "readings: none given"),
        (lambda m: ExtendedKalmanFilter(m, {"x": 1e-8}, TS), "input_noise and process_noise are both zero"),
        (lambda m: ExtendedKalmanFilter(m, {"x": 1e-8}, TS, input_noise=[-1]), "input_noise is not symmetric pos"),
        (lambda m: ExtendedKalmanFilter(m, {"x": 1e-8}, 0.0, input_noise=[1]), "Ts = 0(\\.0)? is out of range"),
        (lambda m: UnscentedKalmanFilter(m, {"x": 1e-8}, TS, input_noise=[1], alpha=2), "alpha = 2 is out of range"),
        (
            lambda m: ExtendedKalmanFilter(m, {"x": 1e-8}, TS, input_noise=[1]).update(np.zeros(4), np.eye(4), [1, 2]),
            r"y = \[1.0, 2.0\] is invalid; allowed: 1 finite readings \(x\)",
        ),
    ],
)
def test_bad_filter_input_is_one_clear_line(light, make, match):
    with pytest.raises(OptionError, match=match) as info:
        make(light)
    assert "\n" not in str(info.value)


def test_bad_observer_setup_is_one_clear_line(light, move):
    ekf = move["ctrl"].observer
    lqr = move["ctrl"].inner
    with pytest.raises(OptionError, match=r"initial_std = \[1, 2\] is invalid; allowed: 4 standard deviations > 0"):
        ObservedController(ekf, lqr, [1, 2])
    with pytest.raises(OptionError, match="controller Ts = 0.02 s; allowed: the observer's period 0.01 s"):
        ObservedController(ekf, Sampled(lqr, 0.02), INITIAL_STD)
    delayed = Sensors({"x": Sensor(counts=1e4, delay=1)})
    with pytest.raises(OptionError, match="sensor 'x' delay = 1; allowed: 0 .the filters do not model latency."):
        readings(delayed, ["x"], TS)
    with pytest.raises(OptionError, match="channel 'x_dot' is a Difference of 'x'"):
        readings(Sensors({"x": Sensor(counts=1e4), "x_dot": Difference("x")}), ["x_dot"], TS)
    with pytest.raises(OptionError, match=r"channel 'theta' has no Sensor \(a perfect reading\); allowed: .* \(x\)"):
        readings(Sensors({"x": Sensor(counts=1e4)}), ["theta"], TS)
    with pytest.raises(OptionError, match="sensor 'theta' period = 0.015 s; allowed: a whole number of control"):
        readings(Sensors({"theta": Sensor(period=0.015, noise=1e-3)}, seed=0), ["theta"], TS)
    with pytest.raises(OptionError, match=r"channels = \['phi'\] is invalid; allowed: distinct state channels"):
        nees(move["observed"], move["ctrl"], channels=["phi"])
    with pytest.raises(OptionError, match="t = 5 s is outside the random force's record; allowed: 0 to 1.01 s"):
        ForceNoise(light, 0.01, TS, 1.0, seed=0).force(5.0)
