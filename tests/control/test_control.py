"""Section 5: the forced crane, the PID object, the paper's law, stability, sampling, tuned gains."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gantrylab import simulate
from gantrylab.app.jobs.paper import closed_loop_run
from gantrylab.control.base import OpenLoop
from gantrylab.control.law import TwoLoopPID, gains_preset, load_gains
from gantrylab.control.path import TanhPath
from gantrylab.control.pid import PID
from gantrylab.errors import ConfigFileError, OptionError
from gantrylab.model.linearize import linearize
from gantrylab.sim.metrics import run_metrics, step_metrics
from gantrylab.studies.stability import stability


# ------------------------------------------------------------------ the PID object
def _pid_loop(pid, wn=2.0, zeta=0.3, t_end=15.0, ref=1.0, plant="second-order", s0=None):
    """Unit step through PID + plant; returns t, y, u, integral."""
    t = np.linspace(0, t_end, 15001)

    def plant_rhs(y, u):
        if plant == "second-order":
            return np.array([y[1], wn**2 * (u - y[0]) - 2 * zeta * wn * y[1]])
        return np.array([y[1], u - y[1]])  # 1/(s(s+1))

    def rhs(tt, w):
        y, s = w[:2], w[2:]
        e, ed = ref - y[0], -y[1]
        u = pid.output(e, ed, s)
        return np.concatenate([plant_rhs(y, u), pid.derivative(e, ed, s)])

    w0 = np.concatenate([[0.0, 0.0], pid.initial_state(ref) if s0 is None else s0])
    sol = solve_ivp(rhs, (0, t_end), w0, t_eval=t, rtol=1e-10, atol=1e-12, method="LSODA")
    y = sol.y[0]
    u = np.array([pid.output(ref - sol.y[0, k], -sol.y[1, k], sol.y[2:, k]) for k in range(t.size)])
    return t, y, u, sol.y[2]


def test_pid_step_metrics_agree_with_python_control():
    import control as ct

    pid = PID(kp=1.0, ki=0.5, kd=0.2, Tf=0.05)
    # zero filter state, as the transfer function assumes (the derivative kick included)
    t, y, *_ = _pid_loop(pid, s0=np.zeros(2))
    G = ct.tf([4.0], [1.0, 1.2, 4.0])
    T = ct.feedback(pid.transfer_function() * G, 1)
    info = ct.step_info(T, T=t)
    ours = step_metrics(t, y, y_final=float(ct.dcgain(T)))
    dt = t[1] - t[0]
    assert ours["Overshoot"] == pytest.approx(info["Overshoot"], abs=1e-3)
    assert ours["Peak"] == pytest.approx(info["Peak"], rel=1e-5)
    assert abs(ours["RiseTime"] - info["RiseTime"]) <= 2 * dt
    assert abs(ours["SettlingTime"] - info["SettlingTime"]) <= 2 * dt
    assert abs(ours["PeakTime"] - info["PeakTime"]) <= 2 * dt


def test_ideal_form_equals_parallel():
    a = PID.ideal(2.0, Ti=4.0, Td=0.25)
    b = PID(2.0, 0.5, 0.5)
    s = a.initial_state(0.3)
    assert a.output(0.3, 0.1, s) == b.output(0.3, 0.1, s) and a.form == "ideal"


def test_anti_windup_bounds_overshoot():
    """Integrating plant, output limited to +-0.5: without anti-windup the integral winds up."""
    lim = (-0.5, 0.5)
    res = {}
    for aw in ("none", "clamp", "back-calculation"):
        pid = PID(kp=2.0, ki=1.0, kd=0.5, limits=lim, anti_windup=aw)
        t, y, u, integ = _pid_loop(pid, plant="integrator", t_end=40.0)
        assert np.all(u <= 0.5 + 1e-12) and np.all(u >= -0.5 - 1e-12)
        res[aw] = (step_metrics(t, y)["Overshoot"], np.max(np.abs(integ)))
    assert res["none"][0] > 30.0  # wind-up: a large overshoot
    assert res["clamp"][0] < 0.5 * res["none"][0]  # anti-windup bounds it
    assert res["back-calculation"][0] < 0.5 * res["none"][0]
    assert res["clamp"][1] < res["none"][1]


def test_pid_validation():
    with pytest.raises(OptionError, match="Tf = -1.0 is invalid"):
        PID(1.0, Tf=-1.0)
    with pytest.raises(OptionError, match="limits"):
        PID(1.0, limits=(1.0, -1.0))
    with pytest.raises(OptionError, match="anti_windup = 'x' is unknown"):
        PID(1.0, anti_windup="x")


# ------------------------------------------------------------------ plant, open loop, path
def test_linearisation_is_a_statespace(forced_model):
    P = linearize(forced_model)
    assert P.ninputs == 1 and P.nstates == 4
    assert list(P.output_labels) == ["theta", "theta_dot", "x", "x_dot"]


def test_open_loop_comes_to_rest_at_impulse_over_b2(forced_model, paper):
    """Momentum balance: at rest, b2 x(inf) = int F dt = 0.1 N * 2 s, so x(inf) = 0.4 m."""
    ctl = OpenLoop(lambda t: 0.1 if t < 2.0 else 0.0, breaks=(2.0,))
    res = simulate(forced_model, (0.0, 40.0), forced_model.state(), controller=ctl, dt=0.1)
    assert res["x"][-1] == pytest.approx(0.1 * 2.0 / paper.b2, abs=1e-7)
    assert abs(res["theta"][-1]) < 1e-9


def test_path_derivatives():
    p = TanhPath(d=0.7, T=8.0, alpha=2.0)
    t = np.linspace(0, 8, 2001)
    D = p.derivatives(t)
    np.testing.assert_allclose(np.gradient(D[0], t), D[1], atol=2e-4)
    np.testing.assert_allclose(np.gradient(D[1], t), D[2], atol=2e-3)
    assert p.position(4.0) == pytest.approx(0.35)
    with pytest.raises(OptionError, match="path option d"):
        TanhPath(d=-1.0)


def test_sway_reference_is_the_driven_pendulum(forced_model, paper):
    import control as ct  # noqa: F401

    """At a tiny distance theta* obeys the linear pendulum J th'' + b1 th' + B g l th = -B l x*''."""

    path = TanhPath(d=1e-4)
    ctl = TwoLoopPID(forced_model, gains_preset("paper"), path)
    res = simulate(forced_model, (0.0, 20.0), forced_model.state(), controller=ctl, dt=0.01, atol=1e-18)
    J = paper.m1 * paper.l**2 + paper.m2 * paper.l**2 / 3 + 0.4 * paper.m1 * paper.r**2
    B = paper.m1 + paper.m2 / 2

    def lin_rhs(t, y):
        return [y[1], (-B * paper.l * float(path.acceleration(t)) - paper.b1 * y[1] - B * paper.g * paper.l * y[0]) / J]

    lin = solve_ivp(lin_rhs, (0.0, 20.0), [0.0, 0.0], t_eval=res.t, rtol=1e-12, atol=1e-18).y[0]
    assert np.max(np.abs(res["theta_ref"] - lin)) < 1e-6 * np.max(np.abs(lin))


# ------------------------------------------------------------------ tuned gains and sampling
@pytest.mark.parametrize("d", [0.2, 0.5, 1.0])
def test_tuned_gains_meet_the_objective(paper, forced_model, d):
    g = gains_preset("tuned")
    st = stability(forced_model, g)
    assert st.stable and st.max_real_part <= -0.2
    path = TanhPath(d=d)
    _, res = closed_loop_run(paper, g, path)
    m = run_metrics(res, path)
    assert m["overshoot_m"] <= 0.005 * d
    assert m["goes_back_m"] <= 0.005 * d
    assert m["residual_sway_deg"] < 0.1
    assert m["max_force_N"] <= 2.0
    assert abs(m["final_position_error_m"]) < 0.01 * d


def test_sampled_1ms_matches_continuous(paper):
    g = gains_preset("tuned")
    path = TanhPath()
    _, cont = closed_loop_run(paper, g, path)
    _, samp = closed_loop_run(paper, g.replace(Ts=1e-3), path)
    assert samp.stats["method"].startswith("RK4")
    assert np.max(np.abs(samp["x"] - cont["x"])) < 1e-3 * path.d


def test_force_limit_saturates_with_antiwindup(paper):
    path = TanhPath()
    over = {}
    for aw in ("none", "clamp", "back-calculation"):
        t = gains_preset("tuned")
        g = t.replace(limit=0.2, x=t.x.replace(anti_windup=aw), theta=t.theta.replace(anti_windup=aw))
        _, res = closed_loop_run(paper, g, path)
        assert np.max(np.abs(res["F"])) <= 0.2 + 1e-12
        over[aw] = run_metrics(res, path)["overshoot_percent"]
    assert over["clamp"] < over["none"] and over["back-calculation"] < over["none"]


def test_back_calculation_with_opposite_gain_signs():
    pid = PID(-4.9, 0.0047, -2.59, limits=(-0.2, 0.2), anti_windup="back-calculation")
    s = pid.initial_state(0.0)
    assert np.isfinite(pid.derivative(1.0, 0.0, s)).all()


# ------------------------------------------------------------------ gains files
def test_gains_file(tmp_path):
    f = tmp_path / "g.toml"
    f.write_text("[x]\nkp = 1\nki = 0.5\nkd = 2\n[theta]\nK = 2\nTi = 4\nTd = 0.25\n[loop]\nlimit = 2\nTs = 0.001\n")
    g = load_gains(f)
    assert g.x.kd == 2.0 and g.theta.ki == 0.5 and g.theta.form == "ideal" and g.Ts == 0.001
    for text, msg in [
        ("[x]\nkp = 1\n", "missing table [theta]"),
        ("[x]\nkp = 1\nkq = 2\n[theta]\nkp = 1\n", "unknown key 'kq'"),
        ("[x]\nkp = 'a'\n[theta]\nkp = 1\n", "is not a number"),
        ("[x]\nkp = 1\nki = 0\nkd = 0\n[theta]\nkp = 1\nki = 0\nkd = 0\n[loop]\nTs = -1\n", "Ts = -1 is invalid"),
        ("x = = 1", "is not valid TOML"),
        ("info = 5\n[x]\nkp = 1\n[theta]\nkp = 1\n", "info must be a table"),
        ("[x]\nkp = 1\nform = 'weird'\n[theta]\nkp = 1\n", "form = 'weird' is unknown"),
    ]:
        f.write_text(text)
        with pytest.raises(ConfigFileError, match=msg.replace("[", r"\[").replace("]", r"\]")):
            load_gains(f)
    with pytest.raises(OptionError, match="unknown gains preset 'fast'"):
        gains_preset("fast")
