"""Input shapers (against the published figures) and LQR (against scipy's Riccati solver)."""

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from gantrylab import simulate
from gantrylab.control.lqr import LQRTracker, lqr_gain
from gantrylab.control.path import TanhPath
from gantrylab.control.shaping import SHAPERS, design_shaper, insensitivity_width
from gantrylab.errors import OptionError
from gantrylab.sim.metrics import run_metrics


@pytest.mark.parametrize("kind", SHAPERS)
@pytest.mark.parametrize("zeta", [0.0, 0.01, 0.1])
def test_amplitudes_sum_to_one_and_cancel_the_design_mode(kind, zeta):
    s = design_shaper(kind, 7.75, zeta)
    assert s.amplitudes.sum() == pytest.approx(1.0, abs=1e-15)
    assert np.all(s.amplitudes > 0) and s.times[0] == 0
    if kind in ("ZV", "ZVD") or zeta == 0.0:
        expected = s.vtol if kind == "EI" else 0.0
        assert abs(s.residual(7.75) - expected) < 1e-12


@pytest.mark.parametrize("kind,width", [("ZV", 0.064), ("ZVD", 0.287), ("EI", 0.399)])
def test_published_insensitivity_widths(kind, width):
    assert insensitivity_width(design_shaper(kind, 7.75)) == pytest.approx(width, abs=0.002)


def test_robustness_ordering_and_cost():
    widths = {k: insensitivity_width(design_shaper(k, 7.75)) for k in SHAPERS}
    assert widths["ZV"] < widths["ZVD"] < widths["EI"] < widths["2EI"]
    d = {k: design_shaper(k, 7.75).duration for k in SHAPERS}
    assert d["ZV"] < d["ZVD"] == d["EI"] < d["2EI"]  # robustness costs time


def test_shaper_errors():
    with pytest.raises(OptionError, match="overdamped mode"):
        design_shaper("ZV", 7.0, 1.8)
    with pytest.raises(OptionError, match="shaper = 'ZX' is unknown"):
        design_shaper("ZX", 7.0)


def test_the_papers_pendulum_is_overdamped(forced_model):
    """With b1 = 0.1 the forced crane's sway poles are real: the paper's 'overdamped answer'."""
    from gantrylab.model.linearize import linearize

    ev = np.linalg.eigvals(np.asarray(linearize(forced_model).A))
    assert np.all(np.abs(ev.imag) < 1e-12)


def test_lqr_equals_scipy_riccati(forced_model):
    from gantrylab.model.linearize import linearize

    d = lqr_gain(forced_model)
    P = linearize(forced_model)
    A, B = np.asarray(P.A), np.asarray(P.B)
    X = solve_continuous_are(A, B, d.Q, d.R)
    K = np.linalg.solve(d.R, B.T @ X)
    assert d.riccati_residual < 1e-9
    np.testing.assert_allclose(d.K, K, rtol=1e-9, atol=1e-12)
    assert np.all(d.eigenvalues.real < 0)


def test_lqr_tracks_the_path(forced_model):
    path = TanhPath()
    ctl = LQRTracker(forced_model, lqr_gain(forced_model, Q=[1.0, 0.1, 1e4, 10.0]), path, limit=2.0)
    res = simulate(forced_model, (0.0, 20.0), forced_model.state(), controller=ctl)
    m = run_metrics(res, path)
    assert abs(m["final_position_error_m"]) < 1e-3 and m["overshoot_percent"] < 0.5
    assert m["max_force_N"] <= 2.0


def test_time_optimal_move_verified_on_the_nonlinear_crane(forced_model):
    from gantrylab.control.optimal import time_optimal_move
    from gantrylab.sim.verify import verify_move

    moves = {d: time_optimal_move(forced_model, d) for d in (0.2, 0.5)}
    for mv in moves.values():
        v = verify_move(forced_model, mv)
        assert mv.solver["status"] == "Solve_Succeeded"
        assert abs(v["position_error_at_T_m"]) < 1e-3 and v["max_position_error_after_T_m"] < 1e-3
        assert v["residual_sway_deg"] < 0.05
        assert v["max_force_N"] <= 2.0 + 1e-6
    assert moves[0.2].T < moves[0.5].T
    # a bang-bang limit: no move at |F| <= 2 N can beat the frictionless double integrator's bound
    C = float(forced_model.functions.mass_matrix(np.zeros(2), forced_model.p)[1, 1])
    assert moves[0.5].T >= 2 * np.sqrt(0.5 * C / 2.0) - 1e-9
