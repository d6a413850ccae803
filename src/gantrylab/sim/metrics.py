r"""Metrics of a run that cannot be gamed: tracking, arrival, sway, effort.

:func:`run_metrics` measures a closed-loop (or any forced) run, a
:class:`~gantrylab.sim.SimResult`, against the path it was asked to follow;
:func:`move_metrics` measures one rest-to-rest move from sampled signals.
Both share :func:`move_quantities`.  Every metric is computed on the samples
given, so it is exact on that grid and no finer.

Move metrics
------------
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
    distance under the same force limit (the comparison, :mod:`gantrylab.studies.compare.run`, says which
    plant's optimum).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import trapezoid

from gantrylab.errors import OptionError

__all__ = [
    "run_metrics",
    "PATH_METRIC_NAMES",
    "move_quantities",
    "step_metrics",
    "decay_rate",
    "X_BAND",
    "THETA_BAND",
    "arrival_time",
    "move_metrics",
]

#: The numeric metrics of :func:`run_metrics`, in the order the compiled cores return them.
PATH_METRIC_NAMES = (
    "rms_tracking_error_m",
    "max_tracking_error_m",
    "overshoot_m",
    "overshoot_percent",
    "goes_back_m",
    "settling_time_s",
    "settling_after_T_s",
    "max_sway_rad",
    "max_sway_deg",
    "residual_sway_rad",
    "residual_sway_deg",
    "final_position_error_m",
    "max_force_N",
    "control_energy_N2s",
    "mechanical_work_J",
)


def move_quantities(t, x, theta, F, x_dot, d: float) -> dict:
    r"""The quantities of a move that every metric set shares, from samples.

    Parameters
    ----------
    t, x, theta, F, x_dot : ndarray, shape (N,)
        Time [s], cart position [m], sway [rad], force [N], cart speed [m/s].
    d : float
        Target position [m].

    Returns
    -------
    dict
        ``overshoot_m`` (max x - d, >= 0), ``goes_back_m`` (largest retreat of x below its
        running maximum, >= 0), ``max_sway_rad``, ``final_position_error_m``, ``max_force_N``,
        ``control_energy_N2s`` (:math:`\int F^2 dt`) and ``mechanical_work_J``
        (:math:`\int |F\dot x| dt`), both by the trapezoid rule on the samples.
    """
    return {
        "overshoot_m": float(max(0.0, x.max() - d)),
        "goes_back_m": float(np.max(np.maximum.accumulate(x) - x)),
        "max_sway_rad": float(np.max(np.abs(theta))),
        "final_position_error_m": float(x[-1] - d),
        "max_force_N": float(np.max(np.abs(F))),
        "control_energy_N2s": float(trapezoid(F**2, t)),
        "mechanical_work_J": float(trapezoid(np.abs(F * x_dot), t)),
    }


def _last_outside(t, y, center, band):
    outside = np.abs(y - center) > band
    if not outside.any():
        return float(t[0])
    k = int(np.nonzero(outside)[0][-1])
    return float(t[min(k + 1, t.size - 1)]) if k + 1 < t.size else math.inf


def run_metrics(result, path, residual_delay: float = 3.0, settle_band: float = 0.02) -> dict:
    r"""Metrics of a path-following run.

    Parameters
    ----------
    result : SimResult
        The run (signals ``theta, x, x_dot`` and ``F``).
    path : TanhPath
        The path asked for (distance ``d``, time scale ``T``).
    residual_delay : float, default 3
        The residual sway is measured over :math:`t \ge T + \text{residual\_delay}` [s].
    settle_band : float, default 0.02
        Settling band as a fraction of ``d`` (2 %).

    Notes
    -----
    Every metric is computed on the samples of ``result``: sample finely (the
    CLI requires ``dt <= 0.05`` s; the default is 0.01 s).

    Returns
    -------
    dict
        ``rms_tracking_error_m``, ``max_tracking_error_m`` (x - x* over the run),
        ``overshoot_m`` and ``overshoot_percent`` (max x - d, >= 0), ``goes_back_m``
        (largest retreat of x below its running maximum, >= 0),
        ``settling_time_s`` (last exit from d +- 2 % d; inf if it never settles),
        ``settling_after_T_s``, ``max_sway_rad``/``_deg``,
        ``residual_sway_rad``/``_deg`` (max ``|theta|`` after T + residual_delay),
        ``final_position_error_m``, ``max_force_N``, ``control_energy_N2s``
        (:math:`\int F^2 dt`) and ``mechanical_work_J`` (:math:`\int |F\dot x| dt`).
        When the run never settles, ``settling_time_s`` and ``settling_after_T_s``
        are ``inf`` and ``settling_time_note`` and ``settling_after_T_note`` say
        why (written to JSON as ``null`` with that note beside it).
    """
    t = result.t
    x = result["x"]
    th = result["theta"]
    F = result["F"] if "F" in result.names else np.zeros_like(t)
    xr = path.position(t)
    d, T = path.d, path.T
    err = x - xr
    q = move_quantities(t, x, th, F, result["x_dot"], d)
    settle = _last_outside(t, x, d, settle_band * d)
    tail = t >= T + residual_delay
    if not tail.any():
        raise OptionError(
            f"t_end: the run ends at {t[-1]:g} s, before T + residual_delay = {T + residual_delay:g} s; "
            "run longer to measure the residual sway"
        )
    notes = {}
    if math.isinf(settle):
        why = (
            f"never settles within the run: x is still farther than {settle_band * 100:g} % of d from d "
            f"at its last sample (t = {t[-1]:g} s)"
        )
        notes = {"settling_time_note": why, "settling_after_T_note": why}
    return {
        "path": {"d_m": d, "T_s": T, "alpha_1_s": path.alpha},
        "rms_tracking_error_m": float(np.sqrt(np.mean(err**2))),
        "max_tracking_error_m": float(np.max(np.abs(err))),
        "overshoot_m": q["overshoot_m"],
        "overshoot_percent": q["overshoot_m"] / d * 100,
        "goes_back_m": q["goes_back_m"],
        "settling_time_s": settle,
        "settling_after_T_s": settle - T,
        **notes,
        "max_sway_rad": q["max_sway_rad"],
        "max_sway_deg": float(np.degrees(q["max_sway_rad"])),
        "residual_sway_rad": float(np.max(np.abs(th[tail]))),
        "residual_sway_deg": float(np.degrees(np.max(np.abs(th[tail])))),
        "residual_window_s": [float(T + residual_delay), float(t[-1])],
        "final_position_error_m": q["final_position_error_m"],
        "max_force_N": q["max_force_N"],
        "control_energy_N2s": q["control_energy_N2s"],
        "mechanical_work_J": q["mechanical_work_J"],
    }


def step_metrics(t, y, settling_threshold: float = 0.02, rise_limits=(0.1, 0.9), y_final: float | None = None) -> dict:
    """Step-response metrics with python-control's ``step_info`` definitions.

    Parameters
    ----------
    t, y : array_like
        Time and response to a unit (or any) step from 0; the final value is ``y[-1]``.
    settling_threshold : float
        Settling band, fraction of the final value.
    rise_limits : (float, float)
        Rise time from the first to the second fraction of the final value.
    y_final : float, optional
        Steady-state value (python-control uses the DC gain); default ``y[-1]``.

    Returns
    -------
    dict
        ``RiseTime, SettlingTime, Overshoot (%), Peak, PeakTime, SteadyStateValue``.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    yf = y[-1] if y_final is None else float(y_final)
    if yf == 0:
        raise OptionError("step_metrics needs a nonzero final value")
    lo, hi = rise_limits
    yn = y / yf  # normalised, so that negative steps are measured like positive ones

    def first_cross(level):
        k = int(np.nonzero(yn >= level)[0][0])
        if k == 0:
            return t[0]
        return t[k - 1] + (level - yn[k - 1]) * (t[k] - t[k - 1]) / (yn[k] - yn[k - 1])

    rise = first_cross(hi) - first_cross(lo)
    outside = np.nonzero(np.abs(yn - 1) > settling_threshold)[0]
    settling = t[outside[-1] + 1] if outside.size and outside[-1] + 1 < t.size else t[0]
    peak_idx = int(np.argmax(np.abs(y)))
    return {
        "RiseTime": float(rise),
        "SettlingTime": float(settling),
        "Overshoot": float(max(0.0, (yn.max() - 1) * 100)),
        "Peak": float(abs(y[peak_idx])),
        "PeakTime": float(t[peak_idx]),
        "SteadyStateValue": float(yf),
    }


def decay_rate(t, p) -> float:
    r"""Growth (> 0) or decay (< 0) rate of a modal amplitude: slope of :math:`\log|p(t)|`.

    ``p`` is a complex modal coordinate (projection on a left eigenvector);
    the rate is the least-squares slope of ``log|p|`` against ``t``.
    """
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(p))
    if np.any(a == 0):
        raise OptionError("the modal amplitude vanishes; start the run on the mode")
    return float(np.polyfit(t, np.log(a), 1)[0])


# ----------------------------------------------------------------------------- rest-to-rest moves
#: Arrival band on the cart position [m].
X_BAND = 2e-3
#: Arrival band on the sway [rad] (0.1 degree).
THETA_BAND = math.radians(0.1)


def arrival_time(t, x, theta, d: float, x_band: float = X_BAND, theta_band: float = THETA_BAND) -> float:
    r"""First sample time after which :math:`|x - d| \le` ``x_band`` and :math:`|\theta| <` ``theta_band`` hold to
    the end.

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


def move_metrics(
    t,
    x,
    theta,
    F,
    x_dot,
    d: float,
    planned_end: float,
    *,
    force_limit: float | None = None,
    x_band: float = X_BAND,
    theta_band: float = THETA_BAND,
) -> dict:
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
        ``|F|`` limit [N]: the time spent at it is reported.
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
