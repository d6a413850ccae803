"""Verification of a planned open-loop move on the nonlinear crane."""

from __future__ import annotations

import numpy as np

from gantrylab.model.numeric import NumericModel
from gantrylab.sim.simulate import simulate

__all__ = ["verify_move"]


def verify_move(model: NumericModel, move, tail: float = 5.0) -> dict:
    """Simulate a planned force profile on the nonlinear model and measure how it ends.

    Parameters
    ----------
    model : NumericModel
        The forced crane the move was planned for.
    move : TimeOptimalMove
        A move with ``d`` [m], ``T`` [s], ``force`` (one value per interval [N]),
        ``h`` (the interval [s]) and ``controller()`` (the profile, 0 after ``T``),
        e.g. from :func:`gantrylab.control.optimal.time_optimal_move`.
    tail : float, default 5
        How long the run goes on after ``T`` [s].

    Returns
    -------
    dict
        ``position_error_at_T_m``, ``max_position_error_after_T_m``,
        ``residual_sway_deg`` (max ``|theta|`` after T) and ``max_force_N``.
    """
    n = len(move.force)
    t_eval = np.concatenate([np.linspace(0, move.T, 4 * n + 1), np.linspace(move.T, move.T + tail, 501)[1:]])
    res = simulate(model, (0.0, move.T + tail), model.state(), controller=move.controller(), t_eval=t_eval)
    at = np.searchsorted(res.t, move.T)
    after = res.t >= move.T
    return {
        "position_error_at_T_m": float(res["x"][at] - move.d),
        "max_position_error_after_T_m": float(np.max(np.abs(res["x"][after] - move.d))),
        "residual_sway_deg": float(np.degrees(np.max(np.abs(res["theta"][after])))),
        "max_force_N": float(np.max(np.abs(move.force))),
    }
