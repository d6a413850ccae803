"""The engine's loops for gantrylab's cranes and controllers, and their per-run rows.

Each function returns the :class:`~gantrylab.fast.engine.CompiledLoop` of a
plant and a law (generated and compiled on first use, then cached), with keys
that name their structure only: every value (parameters, gains, the path's
options) is a per-run row, built by the ``*_rows`` functions from gantrylab's
objects.
"""

from __future__ import annotations

import numpy as np

from gantrylab import _checks
from gantrylab.errors import OptionError
from gantrylab.fast.engine import CompiledLoop, compile_loop

__all__ = [
    "two_pid_loop",
    "two_pid_rows",
    "member_feedback_loop",
    "member_feedback_rows",
    "PATH_METRICS",
]

_CONFIGS = ("forced", "full")
_AW = ("none", "clamp", "back-calculation")

#: The path metrics' columns and gains in a two-PID loop (see :meth:`CompiledLoop.run`).
PATH_METRICS = {"x": "x", "x_dot": "x_dot", "theta": "theta", "F": "F", "x_ref": "x_ref", "d": "path.d", "T": "path.T"}


def two_pid_loop(config: str = "forced", anti_windup=("clamp", "clamp"), limited: bool = True) -> CompiledLoop:
    """The paper's crane (``forced``: no spring; ``full``: with the spring) with the two-PID law.

    See :func:`gantrylab.control.form.two_pid_form` for the law and its anti-windup.
    """
    _checks.choice("config", config, _CONFIGS)
    aw = tuple(anti_windup)
    for a in aw:
        _checks.choice("anti_windup", a, _AW)
    law_key = "two-pid|x,theta|" + (f"limit,{aw[0]},{aw[1]}" if limited else "free")

    def build():
        from gantrylab.control.form import two_pid_form
        from gantrylab.model.crane import crane_system

        system = crane_system(spring=config == "full", friction=True, force=True)
        law = two_pid_form(system, anti_windup=aw, limited=limited)
        return system, law, f"The paper's crane ({config}) with the two-PID law ({law_key})."

    return compile_loop(f"paper-{config}", law_key, build)


def two_pid_rows(loop: CompiledLoop, params, gains, path, limit=None):
    """The rows ``(P, G)`` of one run of a two-PID loop.

    Parameters
    ----------
    loop : CompiledLoop
        From :func:`two_pid_loop`.
    params : CraneParams
    gains : TwoLoopGains
    path : TanhPath
    limit : float, optional
        The force limit [N] (default: the gains', inf if none).
    """
    lim = limit if limit is not None else (gains.limit if gains.limit is not None else np.inf)
    values = {
        "x.kp": gains.x.kp,
        "x.ki": gains.x.ki,
        "x.kd": gains.x.kd,
        "theta.kp": gains.theta.kp,
        "theta.ki": gains.theta.ki,
        "theta.kd": gains.theta.kd,
        "limit": lim,
        "x.Tt": _tracking_time(gains.x),
        "theta.Tt": _tracking_time(gains.theta),
        "path.d": path.d,
        "path.T": path.T,
        "path.alpha": path.alpha,
    }
    P = np.array([float(getattr(params, n)) for n in loop.param_names])
    G = np.array([float(values[n]) for n in loop.gain_names])
    return P, G


def _tracking_time(pid) -> float:
    """The back-calculation time constant as :meth:`gantrylab.control.pid.PID.integral_rate` takes it."""
    if pid.Tt is not None:
        return float(pid.Tt)
    ratio = pid.kd / pid.ki if pid.ki else 0.0
    return float(np.sqrt(abs(ratio))) if ratio else 1.0


def member_feedback_loop(desc, axis: str = "x", limited: bool = False, friction: bool = True) -> CompiledLoop:
    """A family member with full-state feedback on the tanh path.

    See :func:`~gantrylab.control.form.state_feedback_form` for the law.
    """
    skeleton = desc.skeleton()
    law_key = f"state-feedback|{axis}|{'limit' if limited else 'free'}"

    def build():
        from gantrylab.control.form import state_feedback_form
        from gantrylab.model.family.build import member_system

        system = member_system(skeleton, friction=friction)
        if axis not in system.coordinate_names():
            raise OptionError(f"axis = {axis!r}; allowed: {', '.join(system.coordinate_names())}")
        law = state_feedback_form(system, axis=axis, limited=limited)
        return system, law, f"A {desc.type} crane ({system.name}) with state feedback on {axis} ({law_key})."

    return compile_loop(f"member|{skeleton!r}|friction={friction}", law_key, build)


def member_feedback_rows(loop: CompiledLoop, desc, K, path, *, z_ref=None, u0=None, limits=None):
    """The rows ``(P, G)`` of one run of a member's state-feedback loop.

    Parameters
    ----------
    loop : CompiledLoop
        From :func:`member_feedback_loop`.
    desc : CraneDescription
        The member and its values.
    K : array_like, shape (m, 2n)
        The gain matrix (inputs by states, in the member's state order).
    path : TanhPath
        The move of the axis coordinate.
    z_ref : mapping of str to float, optional
        The operating point's coordinates (default 0; the rope length: the description's).
    u0 : array_like, shape (m,), optional
        The feed-forward (default 0).
    limits : array_like, shape (m,), optional
        The inputs' limits, for a limited loop.
    """
    K = np.asarray(K, dtype=float)
    inputs = [n.split(".", 1)[1] for n in loop.gain_names if n.startswith("u0.")]
    coords = [n.split(".", 1)[1] for n in loop.gain_names if n.startswith("ref.")]
    m, nz = len(inputs), 2 * len(coords)
    if K.shape != (m, nz):
        raise OptionError(f"K: shape {K.shape}; allowed: ({m}, {nz}) (inputs by states)")
    values = {f"ref.{c}": 0.0 for c in coords}
    if "l" in coords:
        values["ref.l"] = float(desc.values["l"])
    for c, v in (z_ref or {}).items():
        if f"ref.{c}" not in values:
            raise OptionError(f"z_ref: {c!r} is not a coordinate; allowed: {', '.join(coords)}")
        values[f"ref.{c}"] = float(v)
    u0 = np.zeros(m) if u0 is None else np.asarray(u0, dtype=float)
    states = coords + [f"{c}_dot" for c in coords]
    for i, name in enumerate(inputs):
        values[f"u0.{name}"] = float(u0[i])
        for k, s in enumerate(states):
            values[f"K.{name}.{s}"] = float(K[i, k])
        if limits is not None:
            values[f"limit.{name}"] = float(np.asarray(limits, dtype=float)[i])
    values.update({"path.d": path.d, "path.T": path.T, "path.alpha": path.alpha})
    missing = [n for n in loop.gain_names if n not in values]
    if missing:
        raise OptionError(f"gains {', '.join(missing)} are not set (a limited loop needs limits)")
    P = np.array([float(desc.values[n]) for n in loop.param_names])
    G = np.array([values[n] for n in loop.gain_names])
    return P, G
