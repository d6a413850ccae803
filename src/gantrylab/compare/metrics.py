r"""Metrics of one rest-to-rest move, from sampled signals.

All metrics are computed on the samples given (the comparison samples every
1 ms), so they are exact on that grid and no finer.

Definitions
-----------
move time
    :math:`t_m` = the first sample time after which *both*
    :math:`|x - d| \le 2` mm and :math:`|\theta| < 0.1°` hold at every sample up to
    the end of the run.  A run that enters the band and leaves it again has not
    arrived at its first entry; a run whose last sample is outside has not arrived
    (:math:`t_m = \infty`).  The verdict can only be as good as the run is long:
    the comparison runs 10 s or more, several times the slowest planned move.
residual sway
    :math:`\max |\theta(t)|` over :math:`t \ge t_p`, where :math:`t_p` is the
    controller's *planned end* of the move: the instant its design says the move is
    over (the end of the force profile of a feed-forward design, the time the tanh
    reference enters the 2 mm band, the flatness trajectory's move time), the same
    on the nominal and on the perturbed plants.  It is the sway the load still has
    when the crane should be done.  (Measured after the move time instead, it would
    be below 0.1° by definition.)
peak force, control energy
    :math:`\max|F|` and :math:`\int F^2\,dt` over the run (trapezoid rule).
ratio
    :math:`t_m / T^*`, with :math:`T^*` the time-optimal move time of the same
    distance under the same force limit (see :mod:`gantrylab.compare.run` for which
    plant's optimum).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import trapezoid

from ..control.metrics import move_quantities
from ..errors import OptionError

__all__ = ["X_BAND", "THETA_BAND", "arrival_time", "move_metrics"]

#: Arrival band on the cart position [m].
X_BAND = 2e-3
#: Arrival band on the sway [rad] (0.1 degree).
THETA_BAND = math.radians(0.1)


def arrival_time(t, x, theta, d: float, x_band: float = X_BAND, theta_band: float = THETA_BAND) -> float:
    r"""First sample time after which :math:`|x - d| \le` ``x_band`` and :math:`|\theta| <` ``theta_band`` hold to the end.

    Parameters
    ----------
    t, x, theta : array_like, shape (N,)
        Sample times [s], cart position [m], sway [rad].
    d : float
        Target position [m].
    x_band : float
        Position band [m] (default 2 mm).
    theta_band : float
        Sway band [rad] (default 0.1°).

    Returns
    -------
    float
        The move time [s]; ``inf`` if the last sample is outside the band.

    Examples
    --------
    >>> arrival_time([0, 1, 2, 3], [0, 0.5, 0.5, 0.5], [0, 0, 0, 0], 0.5)
    1.0
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    th = np.asarray(theta, dtype=float)
    if not (t.ndim == 1 and t.size and x.shape == t.shape and th.shape == t.shape):
        raise OptionError("t, x and theta must be 1-D arrays of the same non-zero length")
    inside = (np.abs(x - d) <= x_band) & (np.abs(th) < theta_band)
    if not inside[-1]:
        return math.inf
    out = np.nonzero(~inside)[0]
    return float(t[0] if out.size == 0 else t[out[-1] + 1])


def move_metrics(t, x, theta, F, x_dot, d: float, planned_end: float, *, force_limit: float | None = None,
                 x_band: float = X_BAND, theta_band: float = THETA_BAND) -> dict:
    """Metrics of one move (see the module's definitions).

    Parameters
    ----------
    t, x, theta, F, x_dot : array_like, shape (N,)
        Samples: time [s], cart position [m], sway [rad], force [N], cart speed [m/s].
    d : float
        Target position [m].
    planned_end : float
        The controller's planned end of the move [s]; the residual sway is measured from it.
    force_limit : float, optional
        |F| limit [N]: the time spent at it is reported.
    x_band, theta_band : float
        Arrival bands [m], [rad].

    Returns
    -------
    dict
        ``move_time_s`` (inf if not arrived), ``arrived``, ``residual_sway_deg``, ``residual_from_s``,
        ``max_sway_deg``, ``peak_force_N``, ``control_energy_N2s``, ``mechanical_work_J``,
        ``overshoot_m``, ``goes_back_m``, ``final_position_error_m``, ``time_at_limit_s``.

    Raises
    ------
    OptionError
        If the run ends before ``planned_end``.
    """
    t = np.asarray(t, dtype=float)
    x, th, F, v = (np.asarray(a, dtype=float) for a in (x, theta, F, x_dot))
    tm = arrival_time(t, x, th, d, x_band, theta_band)
    tail = t >= planned_end
    if not tail.any():
        raise OptionError(f"the run ends at {t[-1]:g} s, before the planned end {planned_end:g} s of the move")
    q = move_quantities(t, x, th, F, v, d)
    out = {
        "move_time_s": tm,
        "arrived": bool(math.isfinite(tm)),
        "residual_sway_deg": float(np.degrees(np.max(np.abs(th[tail])))),
        "residual_from_s": float(planned_end),
        "max_sway_deg": float(np.degrees(q["max_sway_rad"])),
        "peak_force_N": q["max_force_N"],
        "control_energy_N2s": q["control_energy_N2s"],
        "mechanical_work_J": q["mechanical_work_J"],
        "overshoot_m": q["overshoot_m"],
        "goes_back_m": q["goes_back_m"],
        "final_position_error_m": q["final_position_error_m"],
    }
    if force_limit is not None:
        at = np.abs(F) >= force_limit * (1 - 1e-9)
        out["time_at_limit_s"] = float(trapezoid(at.astype(float), t))
    return out
