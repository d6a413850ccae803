"""The comparison's closed loops on the compiled engine: which designs run there, and their runs.

Every design of the registry but MPC is one of the laws of
:func:`gantrylab.fast.loops.design_loop` (one compiled loop for all of them):
the two-PID law and the LQR tracker on the tanh path, the force profiles
(shaped, bang-bang, time-optimal) with or without LQR around the nominal
motion, and the flatness move.  Each runs on the perturbed plant with its
internal model on the nominal crane, its force limited as
:class:`~gantrylab.studies.compare.designs.Saturated` clips it (the limit is
located as a switching event).  A design the loop does not run (MPC, a sampled
or otherwise different controller) is left to :func:`gantrylab.simulate`.
"""

from __future__ import annotations

import numpy as np

from gantrylab.control.base import PiecewiseConstantForce
from gantrylab.control.flatness import FlatnessController
from gantrylab.control.law import TwoLoopPID
from gantrylab.control.lqr import LQRTracker
from gantrylab.errors import OptionError
from gantrylab.sim.result import SimResult
from gantrylab.studies.compare.designs import FeedforwardLQR

__all__ = ["design_rows", "engine_rows", "run_batch", "verify_move", "PLANT_COLUMNS"]

#: The plant's signals of a run, as :func:`gantrylab.simulate` names them.
PLANT_COLUMNS = ("theta", "theta_dot", "x", "x_dot")


def design_rows(loop, controller, plant, force_limit: float):
    """The rows ``(P, G, tables)`` of a controller on a plant, clipped at ``force_limit`` (None: not a law of the loop).

    A controller with a limit of its own runs on the engine when that limit is
    the comparison's (then the clip changes nothing and the law's anti-windup
    sees the same limit).

    Parameters
    ----------
    loop : CompiledLoop
        From :func:`gantrylab.fast.loops.design_loop`.
    controller : Controller
        The design's controller (designed on the nominal crane).
    plant : CraneParams
        The crane it runs on.
    force_limit : float
        The comparison's limit [N].
    """
    from gantrylab.fast import loops

    own = None
    try:
        if isinstance(controller, TwoLoopPID):
            own = controller.gains.limit
            rows = loops.pid_rows(loop, plant, controller)
        elif isinstance(controller, LQRTracker):
            own = controller.limit
            rows = loops.lqr_tracker_rows(loop, plant, controller)
        elif isinstance(controller, FlatnessController):
            own = controller.force_limit
            rows = loops.flatness_rows(loop, plant, controller)
        elif isinstance(controller, FeedforwardLQR):
            own = force_limit  # it has no limit of its own: the comparison's clip is its limit
            rows = loops.feedforward_rows(
                loop, plant, controller.force, controller.K, controller.model, controller.d, force_limit
            )
        elif type(controller) is PiecewiseConstantForce:
            own = force_limit
            rows = loops.feedforward_rows(loop, plant, controller, limit=force_limit)
        else:
            return None
    except OptionError:
        return None
    if own is None or float(own) != float(force_limit):
        return None
    return rows


def engine_rows(jobs, force_limit: float):
    """The design loop and each pending run's rows (None for a run left to simulate); no loop if none runs there."""
    from gantrylab.fast.loops import design_loop

    if not any(_candidate(job.design.controller) for job in jobs):
        return None, [None] * len(jobs)
    loop = design_loop()
    return loop, [design_rows(loop, job.design.controller, job.scenario.plant, force_limit) for job in jobs]


def _candidate(controller) -> bool:
    return isinstance(controller, (TwoLoopPID, LQRTracker, FlatnessController, FeedforwardLQR)) or (
        type(controller) is PiecewiseConstantForce
    )


def run_batch(loop, rows, dt: float, t_end: float, rtol: float, atol: float):
    """The engine's runs of ``rows`` (None entries skipped) from rest over ``[0, t_end]``, sampled every ``dt``.

    Returns
    -------
    list
        Per entry: ``(result, raw_peak)`` (a :class:`~gantrylab.sim.result.SimResult`
        with the plant's signals, ``F`` and, for the two-PID law, ``theta_ref``; a
        function giving the largest ``|F|`` before the limit) or None (not run, or
        the run did not succeed: left to simulate).
    """
    from gantrylab.fast.loops import DESIGN_LAWS, stack_rows

    out: list = [None] * len(rows)
    idx = [k for k, r in enumerate(rows) if r is not None]
    if not idx:
        return out
    P, G, TAB = stack_rows(loop, [rows[k] for k in idx])
    res = loop.run(
        P, G, np.zeros(loop.plant_states), (0.0, t_end), dt=dt, rtol=rtol, atol=atol, trajectories=True, tables=TAB,
        threads=None, chunk=16,
    )  # fmt: skip
    law = G[:, loop.gain_names.index("law")]
    pid = float(DESIGN_LAWS.index("pid"))
    cols = {c: loop.column(c) for c in PLANT_COLUMNS + ("F", "F_raw", "pid.theta_ref")}
    for i, k in enumerate(idx):
        if res.status[i, 0] != 1:
            continue
        Y = res.trajectories[i]
        signals = {c: np.ascontiguousarray(Y[:, cols[c]]) for c in PLANT_COLUMNS + ("F",)}
        if law[i] == pid:
            signals["theta_ref"] = np.ascontiguousarray(Y[:, cols["pid.theta_ref"]])
        raw = float(np.max(np.abs(Y[:, cols["F_raw"]])))
        result = SimResult(res.t, signals, {}, PLANT_COLUMNS, True, "the compiled engine (DOP853, events)")
        out[k] = (result, lambda raw=raw: raw)
    return out


def verify_move(model, move, tail: float = 5.0, rtol: float = 1e-12, atol: float = 1e-14) -> dict:
    """:func:`gantrylab.sim.verify.verify_move` on the compiled engine: the profile simulated on ``model``.

    The same samples (``4 N + 1`` over the move, then 500 over the ``tail``) and
    the same figures; the move and its tail are two runs, the tail's from the
    state the move ends in, with no force.

    Returns
    -------
    dict
        ``position_error_at_T_m``, ``max_position_error_after_T_m``,
        ``residual_sway_deg`` (max ``|theta|`` after T) and ``max_force_N``.
    """
    from gantrylab.fast.loops import design_loop, feedforward_rows, stack_rows

    loop = design_loop()
    n = len(move.force)
    ix, ith = loop.column("x"), loop.column("theta")
    P, G, TAB = stack_rows(loop, [feedforward_rows(loop, model.params, move.controller())])
    first = loop.run(P, G, np.zeros(loop.plant_states), (0.0, move.T), dt=move.T / (4 * n), rtol=rtol, atol=atol,
                     trajectories=True, tables=TAB, threads=1)  # fmt: skip
    P, G, TAB = stack_rows(loop, [feedforward_rows(loop, model.params, PiecewiseConstantForce((), (0.0,)))])
    end = first.trajectories[0, -1, : loop.plant_states]
    t_end = float(first.t[-1])
    rest = loop.run(P, G, end, (t_end, t_end + tail), dt=tail / 500, rtol=rtol, atol=atol, trajectories=True,
                    tables=TAB, threads=1)  # fmt: skip
    if first.status[0, 0] != 1 or rest.status[0, 0] != 1:
        from gantrylab.sim.verify import verify_move as simulated

        return simulated(model, move, tail)
    after = rest.trajectories[0]
    return {
        "position_error_at_T_m": float(end[ix] - move.d),
        "max_position_error_after_T_m": float(np.max(np.abs(after[:, ix] - move.d))),
        "residual_sway_deg": float(np.degrees(np.max(np.abs(after[:, ith])))),
        "max_force_N": float(np.max(np.abs(move.force))),
    }
