"""The stability of the two-PID loop: the interconnection, its eigenvalues and the nonlinear check."""

import numpy as np
import pytest

from gantrylab.app.jobs.paper import closed_loop_run, measured_slowest_rate
from gantrylab.control.law import TwoLoopGains, TwoLoopPID, gains_preset
from gantrylab.control.path import TanhPath
from gantrylab.control.pid import PID
from gantrylab.studies.stability import closed_loop_system, stability


def test_interconnect_equals_jacobian_of_the_nonlinear_loop(forced_model):
    """The block-diagram A matrix equals the complex-step Jacobian of our nonlinear closed loop."""
    gains = TwoLoopGains(x=PID(5.0, 2.0, 1.0, Tf=0.02), theta=PID(-1.0, 0.3, 0.2), name="t")
    sysl = closed_loop_system(forced_model, gains)
    ctl = TwoLoopPID(forced_model, gains, path=None)
    names = list(sysl.state_labels)
    idx = [list(ctl.state_names).index(n.replace("pid_", "")) for n in names[4:]]

    def f(y):
        z = y[:4]
        s = np.zeros(ctl.n_states, dtype=complex)
        s[idx] = y[4:]
        dz = forced_model.rhs(0.0, z, ctl.output(0.0, z, s))
        ds = ctl.derivative(0.0, z, s)
        return np.concatenate([dz, ds[idx]])

    n = len(names)
    J = np.zeros((n, n))
    for k in range(n):
        dy = np.zeros(n, dtype=complex)
        dy[k] = 1e-30j
        J[:, k] = f(dy).imag / 1e-30
    np.testing.assert_allclose(J, np.asarray(sysl.A), atol=1e-12 * np.abs(J).max())


def test_structural_zero_for_any_gains(forced_model):
    rng = np.random.default_rng(8)
    for _ in range(5):
        g = rng.uniform(-3, 3, 6)
        gains = TwoLoopGains(x=PID(*g[:3]), theta=PID(*g[3:]), name="r")
        st = stability(forced_model, gains)
        assert st.structural.size == 1 and abs(st.structural[0]) < 1e-12
        assert np.min(np.abs(st.eigenvalues)) < 1e-9
        assert st.physical.size == st.eigenvalues.size - 1


def test_paper_gains_are_unstable_in_this_plant(forced_model, paper):
    st = stability(forced_model, gains_preset("paper"))
    assert not st.stable
    assert st.max_real_part == pytest.approx(0.054375, abs=1e-5)
    assert st.slowest_frequency == pytest.approx(0.829308, abs=1e-5)
    # and the nonlinear crane diverges along the default path: |x - d| grows
    _, res = closed_loop_run(paper, gains_preset("paper"), TanhPath(), t_end=80.0, dt=0.05)
    dev = np.abs(res["x"] - 0.5)
    assert dev[res.t > 60].max() > 3 * dev[(res.t > 15) & (res.t < 35)].max()


@pytest.mark.parametrize("preset", ["paper", "tuned"])
def test_linear_rate_predicts_the_nonlinear_one(paper, preset):
    predicted, measured = measured_slowest_rate(paper, gains_preset(preset))
    assert abs(measured - predicted) <= 0.02 * abs(predicted)


def test_sampled_stability_verdict(forced_model):
    """Judged on the discrete loop: the tuned gains lose stability between Ts = 0.02 and 0.03 s."""
    assert stability(forced_model, gains_preset("tuned").replace(Ts=0.01)).stable
    st = stability(forced_model, gains_preset("tuned").replace(Ts=0.03))
    assert not st.stable and np.exp(st.max_real_part * 0.03) == pytest.approx(1.0743, abs=1e-3)


def test_marginal_line_of_equilibria(forced_model):
    st = stability(forced_model, TwoLoopGains(x=PID(5.0, 0.0, 2.0), theta=PID(-1.0, 0.3, -0.5), name="g"))
    assert not st.stable and any("marginal" in n for n in st.notes)
    assert not any("diverges from" in n for n in st.notes)
