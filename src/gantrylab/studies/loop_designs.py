r"""Designs that know the realistic loop: planned through its drive, at its period, filtered for its sensors.

The comparison's designs (:mod:`gantrylab.studies.scaled`) are made for an ideal
force actuator with perfect continuous measurements; behind a lagging,
slew-limited drive (:mod:`gantrylab.studies.campaign.realistic`) a feedback made
without the drive meets a rate limiter in its loop and a design made without the
slew asks for forces the drive cannot follow.  The designs here take the loop
(its period :math:`T_s`, its drive, its sensors' resolution and noise):

=================  ===========================================================================
name               design
=================  ===========================================================================
``time-optimal``   the fastest move the loop allows: the time-optimal move planned through
                   the drive (:func:`~gantrylab.control.optimal.time_optimal_move` with the
                   drive's linear model among the states, the command held over each
                   period, the drive's rating on its command and output and its slew limit
                   on the rate of its output), open loop
``plan+lqg``       a move planned the same way with margins for the feedback (the command
                   and output within :data:`PLAN_FORCE_SHARE` of the rating, the rate within
                   :data:`PLAN_SLEW_SHARE` of the slew limit) and the sway within
                   :data:`PLAN_SWAY_BANDS` sway bands (so that a plant whose sway frequency
                   is a tenth off still ends close to rest), followed by
                   :class:`~gantrylab.control.plan_lqg.PlanLQG`: a discrete LQR (Bryson's
                   weights of the task, the drive's output weighted as the command) on a
                   Kalman estimate of the error from the measured angle and position, the
                   command kept where the drive's slew limit does not act
=================  ===========================================================================

The Kalman filter's measurement noise is the sensors' (a reading quantised to a
count :math:`q` has the variance :math:`q^2/12`, plus the sensor's own noise;
half a count is added to the readings of a sensor that rounds down, the cart's
encoder);
its process noise is an unknown force on the cart of :data:`FORCE_NOISE_SHARE` of
the rating over a period, standing for the draws' mass and friction errors and
the wind.  The planned moves are kept on disk
(:class:`~gantrylab.studies.compare.store.DesignStore`), keyed by their inputs.
"""

from __future__ import annotations

import math

import numpy as np

from gantrylab.control import scaling
from gantrylab.control.optimal import DriveMove
from gantrylab.control.task import Task
from gantrylab.errors import OptionError
from gantrylab.model.numeric import NumericModel
from gantrylab.studies.compare.controllers import Design
from gantrylab.studies.compare.store import DesignStore, code_files

__all__ = [
    "LOOP_DESIGNS",
    "loop_design",
    "drive_move",
    "PLAN_FORCE_SHARE",
    "PLAN_SLEW_SHARE",
    "PLAN_SWAY_BANDS",
    "FORCE_NOISE_SHARE",
    "PLAN_INTERVALS",
]

#: The designs of this module (``time-optimal`` is also a registry name: designed here with a loop).
LOOP_DESIGNS = ("time-optimal", "plan+lqg")
#: The feedback's plan keeps its command and the drive's output within this share of the rating.
PLAN_FORCE_SHARE = 0.8
#: The feedback's plan keeps the rate of the drive's output within this share of its slew limit.
PLAN_SLEW_SHARE = 0.7
#: The feedback's plan keeps the sway within this many sway bands of the task.
PLAN_SWAY_BANDS = 7.0
#: The Kalman filter's unknown force on the cart, as a share of the rating.
FORCE_NOISE_SHARE = 0.05
#: Intervals of the free-time estimate of a planned move, and RK4 steps per period.
PLAN_INTERVALS, PLAN_SUBSTEPS = 40, 2

_FILES = code_files(("model",), ("control/optimal.py", "sim/drives.py", "studies/loop_designs.py"))


def _casadi_version() -> tuple[str, ...]:
    import casadi

    return (f"casadi {casadi.__version__}",)


def _record(mv: DriveMove) -> dict:
    return {
        "d": mv.d,
        "T": mv.T,
        "h": mv.h,
        "command": [float(v) for v in mv.command],
        "force": [float(v) for v in mv.force],
        "states": [[float(v) for v in row] for row in mv.states],
        "state_names": list(mv.state_names),
        "command_unit": mv.command_unit,
        "solver": _plain(mv.solver),
    }


def _plain(value):
    """A solver record as JSON-ready values (numpy scalars as Python's)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _decode(v: dict) -> DriveMove:
    command = np.array(v["command"], dtype=float)
    force = np.array(v["force"], dtype=float)
    states = np.array(v["states"], dtype=float)
    T, h, d = float(v["T"]), float(v["h"]), float(v["d"])
    N = command.shape[0]
    if force.shape != (N + 1,) or states.ndim != 2 or states.shape[1] != N + 1 or not (T > 0 and h > 0):
        raise ValueError("a stored move through a drive has the wrong shape")
    if not all(np.all(np.isfinite(a)) for a in (command, force, states)) or not math.isfinite(d):
        raise ValueError("a stored move through a drive is not finite")
    names = tuple(str(n) for n in v["state_names"])
    if len(names) != states.shape[0]:
        raise ValueError("a stored move through a drive has the wrong state names")
    unit = v["command_unit"]
    solver = dict(v["solver"])
    if not isinstance(solver.get("status"), str):
        raise ValueError("a stored move through a drive has no solver status")
    return DriveMove(d, T, h, command, force, states, names, None if unit is None else str(unit), solver)


def drive_move(
    model: NumericModel,
    task: Task,
    drive,
    Ts: float,
    *,
    force_share: float = 1.0,
    slew_share: float = 1.0,
    sway_limit: float | None = None,
    store: DesignStore | None = None,
) -> DriveMove:
    """The time-optimal move of the task planned through a lag drive at the period ``Ts`` (kept on disk).

    Parameters
    ----------
    model : NumericModel
        The nominal forced crane.
    task : Task
        The move (distance, force limit).
    drive : ForceActuator
        The drive (a lag with a slew limit and a rating: ``time_constant``, ``slew_rate``, ``limit``).
    Ts : float
        The control period [s].
    force_share, slew_share : float
        Shares of the rating and of the slew limit the move may use, in (0, 1].
    sway_limit : float, optional
        :math:`|\\theta|` bound along the move [rad] (kept between the nodes as
        :func:`~gantrylab.control.optimal.time_optimal_move` documents).
    store : DesignStore, optional
        Where moves are kept (default: the user's cache folder).
    """
    from gantrylab.control.optimal import time_optimal_move

    if model.config.spring:
        raise OptionError("drive_move needs the forced crane (config 'forced')")
    F = min(task.force_limit, float(getattr(drive, "limit", None) or math.inf))
    slew = getattr(drive, "slew_rate", None)
    limits = {"command_limit": force_share * F}
    if slew is not None and math.isfinite(slew):
        limits["slew_limit"] = slew_share * float(slew)
    inputs = {
        "params": model.params.as_dict(),
        "config": "forced",
        "d": task.distance,
        "force_limit": force_share * F,
        "drive": drive.describe(),
        "Ts": float(Ts),
        "sway_limit": sway_limit,
        "N": PLAN_INTERVALS,
        "substeps": PLAN_SUBSTEPS,
        **limits,
    }

    def make():
        mv = time_optimal_move(
            model, task.distance, force_share * F, drive=drive, Ts=float(Ts), N=PLAN_INTERVALS,
            substeps=PLAN_SUBSTEPS, sway_limit=sway_limit, **limits,
        )  # fmt: skip
        return _record(mv)

    store = DesignStore() if store is None else store
    return store.get("drive_move", inputs, _FILES, make, _decode, versions=_casadi_version())


def _rounding_offset(loop, channel: str) -> float:
    """Half a count for a channel of the loop's sensors that rounds down (its mean error), else 0."""
    sensor = loop.sensors(0).channels.get(channel)
    if getattr(sensor, "rounding", None) == "floor" and getattr(sensor, "counts", None):
        return 0.5 / sensor.counts
    return 0.0


def loop_design(name: str, model: NumericModel, task: Task, loop, store: DesignStore | None = None) -> Design:
    """The design ``name`` of :data:`LOOP_DESIGNS` for the crane, the task and the realistic loop (module notes).

    Parameters
    ----------
    name : str
        ``"time-optimal"`` or ``"plan+lqg"``.
    model : NumericModel
        The nominal forced crane.
    task : Task
        The move, with a force limit.
    loop : RealisticLoop
        The loop (:func:`gantrylab.studies.campaign.realistic.realistic_loop`): its ``Ts``,
        its ``drive`` (a :class:`~gantrylab.sim.drives.ForceActuator`), its sensors'
        ``x_counts``, ``theta_counts`` and ``theta_noise``.
    store : DesignStore, optional
        Where the planned moves are kept.

    Returns
    -------
    Design
        A sampled controller at the loop's period; its ``planned_end`` the plan's end.

    Raises
    ------
    OptionError
        On an unknown name, a task without a force limit or a drive that is not a lag with a slew limit.
    SimulationError
        If a move cannot be planned.
    """
    from gantrylab import _checks
    from gantrylab.control.optimal import SampledCommands
    from gantrylab.control.plan_lqg import plan_lqg
    from gantrylab.sim.drives import ForceActuator

    _checks.choice("controller", name, LOOP_DESIGNS)
    if task.force_limit is None:
        raise OptionError("task.force_limit = None; allowed: a force limit > 0 [N] (the drive's rating)")
    drive = getattr(loop, "drive", None)
    if drive is None or not all(hasattr(loop, k) for k in ("Ts", "x_counts", "theta_counts", "theta_noise")):
        raise OptionError(
            f"loop = {_checks.show(loop)}; allowed: a RealisticLoop (gantrylab.studies.campaign.realistic)"
        )
    if not isinstance(drive, ForceActuator) or not math.isfinite(drive.slew_rate) or drive.time_constant <= 0:
        raise OptionError(
            f"drive = {_checks.show(drive)}; allowed: a ForceActuator with a lag and a slew limit (the loop's drive)"
        )
    info = {"module": "gantrylab.studies.loop_designs", "Ts_s": loop.Ts, "drive": drive.describe()}
    if name == "time-optimal":
        mv = drive_move(model, task, drive, loop.Ts, store=store)
        info.update(move_time_s=mv.T, through_drive=True)
        return Design(SampledCommands(tuple(mv.command), mv.h), mv.T, True, None, info)
    bound = PLAN_SWAY_BANDS * task.theta_band
    mv = drive_move(
        model, task, drive, loop.Ts, force_share=PLAN_FORCE_SHARE, slew_share=PLAN_SLEW_SHARE,
        sway_limit=bound, store=store,
    )  # fmt: skip
    w = scaling.bryson_weights(model, task)
    F = min(task.force_limit, drive.limit if drive.limit is not None else math.inf)
    n_drive = mv.states.shape[0] - 4
    Q = np.concatenate([w.Q, np.full(n_drive, 1.0)])  # the drive's output allowed the rating, as the command
    noise = (
        math.sqrt((1.0 / loop.theta_counts) ** 2 / 12.0 + loop.theta_noise**2),
        (1.0 / loop.x_counts) / math.sqrt(12.0),
    )
    # a reading rounded down (the cart's encoder) is low by half a count on average
    offsets = tuple(_rounding_offset(loop, ch) for ch in ("theta", "x"))
    ctl = plan_lqg(
        model, mv, drive, Q, w.R, measurement_noise=noise, force_noise=FORCE_NOISE_SHARE * F,
        command_band=drive.time_constant * drive.slew_rate, command_limit=F, offsets=offsets,
    )  # fmt: skip
    info.update(
        move_time_s=mv.T,
        sway_limit_rad=bound,
        plan_force_share=PLAN_FORCE_SHARE,
        plan_slew_share=PLAN_SLEW_SHARE,
        K=ctl.K.tolist(),
        measurement_noise=list(noise),
        force_noise_N=FORCE_NOISE_SHARE * F,
    )
    return Design(ctl, mv.T, True, None, info)
