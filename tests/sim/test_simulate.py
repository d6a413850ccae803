"""Simulation invariants: energy, equilibrium, symmetry, solver agreement, errors."""

import numpy as np
import pytest

from gantrylab import OptionError, SimulationError, simulate
from gantrylab.app.jobs.paper import PAPER_X0


@pytest.fixture(scope="module")
def free_run(free_model):
    return simulate(free_model, (0.0, 10.0), free_model.state(x=PAPER_X0))


def test_energy_conserved(free_run, paper):
    assert free_run.success
    assert free_run.energy_drift(paper.energy_scale) < 1e-8


def test_energy_conserved_over_100_periods(free_model, paper):
    # the slow mode has a period of about 0.85 s: 100 periods in ~ 90 s
    res = simulate(free_model, (0.0, 90.0), free_model.state(x=PAPER_X0), dt=0.05)
    assert res.energy_drift(paper.energy_scale) < 1e-8


def test_rest_at_bottom_stays_exactly(free_model, forced_model):
    for m in (free_model, forced_model):
        res = simulate(m, (0.0, 10.0), m.state())
        assert np.all(res.states == 0.0)


def test_mirrored_initial_conditions(free_model):
    z0 = free_model.state(theta=0.3, theta_dot=-0.2, x=0.04, x_dot=0.1)
    a = simulate(free_model, (0.0, 5.0), z0)
    b = simulate(free_model, (0.0, 5.0), -z0)
    np.testing.assert_allclose(b.states, -a.states, rtol=0, atol=1e-12)


def test_repeated_runs_bit_identical(free_model):
    z0 = free_model.state(x=PAPER_X0)
    a = simulate(free_model, (0.0, 3.0), z0)
    b = simulate(free_model, (0.0, 3.0), z0)
    assert np.array_equal(a.states, b.states)


def test_solvers_agree(free_model, free_run):
    radau = simulate(free_model, (0.0, 10.0), free_model.state(x=PAPER_X0), method="Radau")
    assert np.max(np.abs(radau.states - free_run.states)) < 1e-7
    lsoda = simulate(free_model, (0.0, 10.0), free_model.state(x=PAPER_X0), method="LSODA", rtol=1e-11, atol=1e-13)
    assert np.max(np.abs(lsoda.states - free_run.states)) < 1e-6


def test_friction_never_raises_energy(paper):
    from gantrylab import crane_model

    m = crane_model(paper, "full")
    res = simulate(m, (0.0, 10.0), m.state(theta=1.0, x=0.05))
    assert np.all(np.diff(res["energy"]) <= 1e-12 * paper.energy_scale)
    assert res["energy"][-1] < res["energy"][0] - 0.1 * paper.energy_scale


def test_open_loop_force_work_balance(forced_model, paper):
    """E(T) - E(0) = int F x' dt - int (b1 theta'^2 + b2 x'^2) dt."""
    from scipy.integrate import trapezoid

    res = simulate(
        forced_model,
        (0.0, 6.0),
        forced_model.state(),
        controller=lambda t, z: 0.1 if t < 2.0 else 0.0,
        breakpoints=[2.0],
        dt=1e-4,
    )
    work = trapezoid(res["F"] * res["x_dot"], res.t)
    loss = trapezoid(paper.b1 * res["theta_dot"] ** 2 + paper.b2 * res["x_dot"] ** 2, res.t)
    assert abs(res["energy"][-1] - res["energy"][0] - (work - loss)) < 1e-6


def test_result_object(free_run, tmp_path):
    assert free_run.t[0] == 0.0 and free_run.t[-1] == pytest.approx(10.0, abs=1e-12)
    assert np.allclose(np.diff(free_run.t), 0.01)
    assert free_run.names == ("theta", "theta_dot", "x", "x_dot", "energy")
    assert free_run.stats["nfev"] > 0 and free_run.stats["method"] == "DOP853"
    path = free_run.to_csv(tmp_path / "free.csv")
    header = path.read_text().splitlines()[0]
    assert header == "t [s],theta [rad],theta_dot [rad/s],x [m],x_dot [m/s],energy [J]"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert np.array_equal(data[:, 1], free_run["theta"])
    with pytest.raises(KeyError, match="no signal 'phi'"):
        free_run["phi"]


def test_controller_exception_propagates(forced_model):
    class Boom(Exception):
        pass

    def ctl(t, z):
        raise Boom("from the user's controller")

    with pytest.raises(Boom, match="from the user's controller"):
        simulate(forced_model, (0.0, 1.0), forced_model.state(), controller=ctl)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_divergence_raises(forced_model):
    with pytest.raises(SimulationError):
        simulate(forced_model, (0.0, 1.0), forced_model.state(), controller=lambda t, z: 1e300 * (1 + z[3]))


@pytest.mark.parametrize(
    "kwargs,msg",
    [
        ({"method": "Euler"}, "method = 'Euler' is unknown; allowed: DOP853"),
        ({"rtol": -1.0}, "rtol = -1.0 is invalid; allowed: a finite number > 0"),
        ({"atol": float("nan")}, "atol = nan is invalid"),
        ({"dt": 0.0}, "dt = 0.0 is invalid"),
    ],
)
def test_bad_options(free_model, kwargs, msg):
    with pytest.raises(OptionError, match=msg.replace("(", r"\(").replace(")", r"\)")):
        simulate(free_model, (0.0, 1.0), free_model.state(), **kwargs)


def test_bad_span_and_state(free_model):
    with pytest.raises(OptionError, match="t_span"):
        simulate(free_model, (1.0, 0.0), free_model.state())
    with pytest.raises(OptionError, match=r"z0 has shape \(3,\)"):
        simulate(free_model, (0.0, 1.0), [0.0, 0.0, 0.0])
    with pytest.raises(OptionError, match="no input"):
        simulate(free_model, (0.0, 1.0), free_model.state(), controller=lambda t, z: 0.0)
    with pytest.raises(TypeError):
        simulate(free_model, (0.0, 1.0), free_model.state(), unknown_option=1)
    with pytest.raises(OptionError, match="unknown state 'y'"):
        free_model.state(y=1.0)


def test_sampled_controller_without_internal_states(forced_model):
    """A sampled controller with no internal state (a plain sampled P law) runs; S has shape (0, N)."""
    from gantrylab.control.base import Controller

    class SampledP(Controller):
        Ts = 0.01

        def output(self, t, z, s):
            return -2.0 * z[2]

    z0 = forced_model.state(x=0.1)
    res = simulate(forced_model, (0.0, 1.0), z0, controller=SampledP(), dt=0.01)
    assert res.t.size == 101 and abs(res["x"][-1]) < 0.1


def test_t_eval_nan(free_model):
    with pytest.raises(OptionError, match="t_eval"):
        simulate(free_model, (0.0, 1.0), free_model.state(), t_eval=[0.0, np.nan, 0.5, 1.0])
