"""Numbers at the edge: the bounds of the validators, the physical ranges, and the trust of a run.

Each test is a case of the hardening review (an overflow in the generated code, a TOML integer
Python cannot convert, a sweep of impossible cranes, a run that exits 0 with nonsense), checked
where the library decides it; tests/app/test_cli_edges.py checks the same cases on the command line.
"""

import math

import numpy as np
import pytest

from gantrylab import _checks
from gantrylab.control.law import TwoLoopPID, gains_preset, load_gains
from gantrylab.control.path import TanhPath
from gantrylab.control.pid import PID
from gantrylab.errors import ConfigFileError, OptionError, ParameterError, SimulationError
from gantrylab.model.modes import closed_form_omega, frequency_difference, normal_modes
from gantrylab.model.numeric import crane_model
from gantrylab.params import FIELDS, STATE_BOUNDS, CraneParams, load_params
from gantrylab.sim import simulate
from gantrylab.sim.verify import ENERGY_DRIFT_CAP, check_energy, energy_drift_bound
from gantrylab.studies.sweep.spec import load_spec, spec_from_mapping

DIGITS_4301 = "1" * 4301


# ------------------------------------------------------------------ parsing
def test_parse_float_refuses_a_page_of_digits():
    assert _checks.parse_float("1" * _checks.MAX_TEXT) == float("1" * _checks.MAX_TEXT)
    with pytest.raises(ValueError):
        _checks.parse_float("1" * (_checks.MAX_TEXT + 1))
    with pytest.raises(OptionError) as info:
        _checks.number_text("--x0", "9" * 100_000)
    assert (
        str(info.value) == "--x0 '999999999999'...'99999999' (100000 characters) is invalid; allowed: a finite number"
    )


@pytest.mark.parametrize(
    "loader, what, text",
    [
        (load_params, "parameter", f'preset = "paper"\nl = {DIGITS_4301}\n'),
        (load_gains, "gains", f"[x]\nkp = {DIGITS_4301}\n"),
        (load_spec, "sweep", f"runs = {DIGITS_4301}\n"),
    ],
    ids=["params", "gains", "sweep"],
)
def test_toml_integer_beyond_python_digits_is_one_line(tmp_path, loader, what, text):
    f = tmp_path / "f.toml"
    f.write_text(text)
    with pytest.raises(ConfigFileError) as info:
        loader(f)
    assert str(info.value) == (
        f"{what} file {str(f)!r} holds an integer of more than 4300 digits; allowed: numbers a float holds"
    )


def test_gains_beyond_the_magnitude_bound_are_refused():
    big = 10**400
    for make, start in [
        (lambda: PID(kp=big), "kp = 10000...00000 (401 digits) is invalid; allowed: a finite number in [-1e12, 1e12]"),
        (lambda: PID(kp=1e300), "kp = 1e+300 is invalid; allowed: a finite number in [-1e12, 1e12]"),
        (lambda: PID(kp=1.0, ki=-2e12), "ki = -2000000000000.0 is invalid"),
        (lambda: PID.ideal(1.0, Ti=1e300), "Ti = 1e+300 is invalid; allowed: a finite number in (0, 1e12]"),
        (lambda: gains_preset("paper").replace(limit=big), "limit = 10000...00000 (401 digits) is invalid"),
        (lambda: TanhPath(T=1e7), "path option T [s] = 10000000.0 is invalid; allowed: a finite number in (0, 1e6]"),
    ]:
        with pytest.raises(OptionError) as info:
            make()
        assert str(info.value).startswith(start), str(info.value)
    assert PID(kp=-1e12).kp == -1e12  # the bound itself is allowed


# ------------------------------------------------------------------ physical ranges
@pytest.mark.parametrize("name", list(FIELDS))
def test_each_crane_parameter_has_a_range_with_its_reason(paper, name):
    info = FIELDS[name]
    if name != "r":  # r < l: its bound is l's
        assert getattr(paper.replace(**{name: info.upper}), name) == info.upper
    with pytest.raises(ParameterError) as exc:
        paper.replace(**{name: 1e308})
    message = str(exc.value)
    assert message.startswith(f"{name} ({info.description} [{info.unit}]) = 1e+308 is out of range; allowed: ")
    assert message.endswith(f"({info.why})") and "\n" not in message


def test_the_ranges_cover_real_cranes(paper):
    """From a bench model to a heavy harbour crane (the reference sets of the users' notes)."""
    CraneParams(M=1000.0, m1=100.0, m2=100.0, l=20.0, r=0.5, g=9.81, K=0.0, b1=0.0, b2=0.0)
    CraneParams(M=4e5, m1=4e4, m2=500.0, l=50.0, r=1.0, g=9.81, K=0.0, b1=10.0, b2=1e4)
    paper.replace(g=1.62, l=1e-3, r=0.0, m1=1e-6)  # the Moon, a millimetre, a milligram


def test_sweep_of_l_up_to_2e307_is_refused_not_run():
    spec = {"sway_bound_deg": 0.1, "runs": 20, "seed": 1}
    for vary in (
        {"l": {"dist": "uniform", "low": 0.1, "high": 2e307}},
        {"l": {"dist": "grid", "values": [0.2, 2e307]}},
        {"z0.theta": {"dist": "grid", "values": [0.0, 1e308]}},
    ):
        with pytest.raises(ConfigFileError, match=r"is out of range of (l|z0\.theta) \("):
            spec_from_mapping({**spec, "vary": vary})
    with pytest.raises(ConfigFileError, match=r"^z0\.theta = 10\.0 is invalid; allowed: a finite number in \[-2 pi"):
        spec_from_mapping({**spec, "z0": {"theta": 10.0}, "vary": {"l": {"dist": "uniform", "low": 0.1, "high": 0.3}}})


def test_state_bounds_name_their_reason():
    assert STATE_BOUNDS["theta"].admits(2 * math.pi) and not STATE_BOUNDS["theta"].admits(1e308)
    assert not STATE_BOUNDS["x"].admits(1e308) and "kilometre" in STATE_BOUNDS["x"].text


def test_force_bounds_follow_the_crane(paper):
    b = paper.force_bounds()
    weight = (paper.M + paper.m1 + paper.m2) * paper.g
    assert b.admits(100 * weight) and not b.admits(100.001 * weight) and not b.admits(-1e308)


# ------------------------------------------------------------------ the integrator at the floating-point edge
def test_a_state_beyond_float_range_raises_simulation_error(free_model):
    with pytest.raises(SimulationError, match=r"integration failed .*: Required step size is less than spacing"):
        simulate(free_model, (0.0, 0.1), free_model.state(x=1e308))


def test_closed_loop_tuned_long_duration_finishes(paper):
    """``closed-loop --gains tuned --duration 1e4``: the first large step into the move overflowed the
    generated code at a trial stage (math domain error); the step is rejected now, the move tracked.

    The run stops 300 s after the move and uses rtol 1e-6 (the same overflow, at half the cost).
    """
    model = crane_model(paper, "forced")
    path = TanhPath(T=1e4)
    ctl = TwoLoopPID(model, gains_preset("tuned"), path)
    res = simulate(model, (0.0, 5300.0), model.state(), controller=ctl, dt=10.0, rtol=1e-6, atol=1e-8)
    assert res["x"][-1] == pytest.approx(path.d, abs=1e-8)
    assert np.all(np.isfinite(res.states)) and 0.02 < np.max(np.abs(res["theta"])) < 0.04


# ------------------------------------------------------------------ the energy guard
def test_energy_drift_bound():
    assert energy_drift_bound(1e-10, 1e-12) == pytest.approx(1e-6)
    assert energy_drift_bound(1e-10, 1e-6) == ENERGY_DRIFT_CAP  # atol dominates, then the cap
    assert energy_drift_bound(1e-3, 1e-6) == ENERGY_DRIFT_CAP
    assert energy_drift_bound(1e-16, 1e-16) == pytest.approx(1e4 * 100 * np.finfo(float).eps)


def test_energy_guard_passes_the_paper_and_flags_what_the_review_found(paper, free_model):
    ok = simulate(free_model, (0.0, 10.0), free_model.state(x=0.0624))
    check = check_energy(ok, paper.energy_scale, 1e-10, 1e-12)
    assert check.ok and check.drift == ok.energy_drift(paper.energy_scale) and check.drift < check.bound / 100
    spun = simulate(free_model, (0.0, 1.0), free_model.state(theta=1e308, x=0.0624))  # theta0 = 1e308 rad
    stiff = paper.replace(K=1e7)
    whipped = simulate(crane_model(stiff, "free"), (0.0, 0.05), free_model.state(x=0.0624))
    for res, p in ((spun, paper), (whipped, stiff)):
        bad = check_energy(res, p.energy_scale, 1e-10, 1e-12)
        assert not bad.ok and bad.drift > 100 * bad.bound
        assert bad.text.startswith(f"energy drift max |E(t)-E(0)| / ((m1+m2) g l) = {bad.drift:.3e}, bound 1.0e-06: ")
        assert bad.as_dict() == {"relative_energy_drift": bad.drift, "bound": bad.bound, "ok": False}


# ------------------------------------------------------------------ modes without a spring
def test_zero_frequency_mode_is_not_a_relative_difference(paper):
    p = paper.replace(K=0.0)
    rel, unresolved = frequency_difference(closed_form_omega(p), normal_modes(p).omega)
    assert unresolved == [1] and rel < 1e-12
    rel, unresolved = frequency_difference(closed_form_omega(paper), normal_modes(paper).omega)
    assert unresolved == [] and rel < 1e-12
