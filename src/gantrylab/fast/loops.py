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
    "design_loop",
    "DESIGN_LAWS",
    "pid_rows",
    "lqr_tracker_rows",
    "feedforward_rows",
    "flatness_rows",
    "stack_rows",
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


#: The laws of :func:`design_loop`, in the order of their ``law`` gain.
DESIGN_LAWS = ("pid", "ff", "flat")
_FLAT_TERMS = 9


def design_loop() -> CompiledLoop:
    """The paper's forced crane with the anti-sway designs of the comparison: one law chosen per run.

    The laws (:func:`~gantrylab.control.form.law_choice` of them, the gain ``law``
    their index in :data:`DESIGN_LAWS`), each with the force limit ``limit`` and
    its internal model on nominal parameters (``<law>.nom.<parameter>``):

    - ``pid``: :func:`~gantrylab.control.form.two_pid_form` with clamping
      anti-windup and the sway reference on the nominal crane; also the LQR
      tracker (:func:`lqr_tracker_rows`);
    - ``ff``: :func:`~gantrylab.control.form.feedforward_lqr_form` (force
      profiles with feedback around the nominal motion, or alone);
    - ``flat``: :func:`~gantrylab.control.form.flatness_form` (the nonlinear
      rest-to-rest trajectory of :mod:`gantrylab.control.flatness`, sway
      polynomials of up to 9 coefficients).

    Signals: ``F``, ``x_ref`` and ``F_raw`` (the command before the limit).
    The rows of a run come from :func:`pid_rows`, :func:`lqr_tracker_rows`,
    :func:`feedforward_rows` or :func:`flatness_rows`, a batch's from :func:`stack_rows`.
    """
    laws = (
        "pid=two-pid|x,theta|limit,clamp,clamp|ref=nominal;ff=feedforward-lqr|x|limit;"
        f"flat=flatness|x,theta|terms={_FLAT_TERMS}|limit"
    )
    law_key = f"choice({laws})+F_raw"

    def build():
        from gantrylab.control.form import (
            feedforward_lqr_form,
            flatness_form,
            law_choice,
            raw,
            two_pid_form,
        )
        from gantrylab.model.crane import crane_system

        system = crane_system(spring=False, friction=True, force=True)
        forms = {
            "pid": two_pid_form(system, reference="nominal"),
            "ff": feedforward_lqr_form(system),
            "flat": flatness_form(system, terms=_FLAT_TERMS),
        }
        law = law_choice(forms, signals=(("F_raw", raw(0)),))
        return system, law, "The paper's crane (forced) with the comparison's anti-sway designs, one per run."

    return compile_loop("paper-forced", law_key, build)


def _design_values(loop: CompiledLoop, law: str, nominal, limit) -> dict:
    """Every gain of a design loop's run: the chosen law, the limit, the nominal parameters, the rest neutral.

    The laws that do not act get finite values (their time scales 1) and the
    empty table (row 0 of :func:`stack_rows`).
    """
    values = {n: 0.0 for n in loop.gain_names}
    for n in loop.gain_names:
        rest = n.partition(".")[2]
        if rest.startswith("nom."):
            values[n] = float(getattr(nominal, rest[4:]))
    values.update({"pid.path.T": 1.0, "pid.path.alpha": 1.0, "flat.T": 1.0})
    values["law"] = float(DESIGN_LAWS.index(law))
    lim = np.inf if limit is None else float(limit)
    if not lim > 0:
        raise OptionError(f"limit = {limit!r}; allowed: a number > 0 [N] (or None: no limit)")
    values["limit"] = lim
    return values


def _finish(loop: CompiledLoop, params, values: dict, tables: dict):
    missing = [n for n in values if n not in loop.gain_names]
    if missing:
        raise OptionError(f"gains {', '.join(missing)} are not gains of {loop.key}")
    P = np.array([float(getattr(params, n)) for n in loop.param_names])
    G = np.array([float(values[n]) for n in loop.gain_names])
    return P, G, dict(tables)


def _model_state(model, K) -> dict:
    """A gain row ``K`` (1 x 4 or 4, in the model's state order) by state name."""
    K = np.asarray(K, dtype=float).reshape(-1)
    if K.size != len(model.state_names):
        raise OptionError(f"K: {K.size} entries; allowed: one per state ({', '.join(model.state_names)})")
    return dict(zip(model.state_names, K.tolist()))


def _forced(model, who: str) -> None:
    if model.n_inputs != 1 or model.config.spring:
        raise OptionError(f"{who}: the design loop runs the forced crane (no spring, the force input)")


def pid_rows(loop: CompiledLoop, params, controller):
    """The rows ``(P, G, tables)`` of a :class:`~gantrylab.control.law.TwoLoopPID` on the plant ``params``.

    Its sway reference runs on its own model's parameters (the nominal crane).

    Raises
    ------
    OptionError
        For a controller the loop does not run: sampled, without a path, with a
        derivative filter or with another anti-windup than clamping.
    """
    g = controller.gains
    _forced(controller.model, "pid_rows")
    if g.Ts is not None or controller.path is None:
        raise OptionError("pid_rows: a continuous TwoLoopPID on a path only (Ts = None, a path)")
    for name, pid in (("x", g.x), ("theta", g.theta)):
        if pid.Tf is not None or pid.anti_windup != "clamp" or pid.limits is not None:
            raise OptionError(f"pid_rows: PID_{name} must have no derivative filter, no own limits and clamping")
    values = _design_values(loop, "pid", controller.model.params, g.limit)
    for name, pid in (("x", g.x), ("theta", g.theta)):
        values.update({f"pid.{name}.kp": pid.kp, f"pid.{name}.ki": pid.ki, f"pid.{name}.kd": pid.kd})
    path = controller.path
    values.update({"pid.path.d": path.d, "pid.path.T": path.T, "pid.path.alpha": path.alpha})
    return _finish(loop, params, values, {})


def lqr_tracker_rows(loop: CompiledLoop, params, controller):
    r"""The rows ``(P, G, tables)`` of a :class:`~gantrylab.control.lqr.LQRTracker` on the plant ``params``.

    :math:`F = -K (z - z^*)` with :math:`z^* = (\theta^*, \dot\theta^*, x^*, \dot x^*)` is
    the two-PID law without integral action: proportional gains :math:`K_x,
    K_\theta`, derivative gains :math:`K_{\dot x}, K_{\dot\theta}`, the same
    path and sway reference (on the tracker's model).
    """
    _forced(controller.model, "lqr_tracker_rows")
    if controller.Ts is not None:
        raise OptionError("lqr_tracker_rows: a continuous LQRTracker only (Ts = None)")
    K = _model_state(controller.model, controller.K)
    values = _design_values(loop, "pid", controller.model.params, controller.limit)
    values.update(
        {
            "pid.x.kp": K["x"],
            "pid.x.kd": K["x_dot"],
            "pid.theta.kp": K["theta"],
            "pid.theta.kd": K["theta_dot"],
            "pid.x.ki": 0.0,
            "pid.theta.ki": 0.0,
        }
    )
    path = controller.path
    values.update({"pid.path.d": path.d, "pid.path.T": path.T, "pid.path.alpha": path.alpha})
    return _finish(loop, params, values, {})


def feedforward_rows(loop: CompiledLoop, params, force, K=None, model=None, target: float = 0.0, limit=None):
    """The rows ``(P, G, tables)`` of a force profile, alone or with feedback around the nominal motion.

    Parameters
    ----------
    loop : CompiledLoop
        From :func:`design_loop`.
    params : CraneParams
        The plant.
    force : PiecewiseConstantForce
        The profile; the feed-forward ends at its last switch (none: at once).
    K : array_like, optional
        The feedback gain in the model's state order (None: the profile alone).
    model : NumericModel, optional
        The nominal forced crane whose motion under the profile is the reference
        (needed with ``K``; without, the plant's parameters).
    target : float
        The cart's rest position after the feed-forward [m].
    limit : float, optional
        The force limit [N] (None: none).
    """
    if K is not None and model is None:
        raise OptionError("feedforward_rows: K needs the model of the reference (the nominal crane)")
    if model is not None:
        _forced(model, "feedforward_rows")
    values = _design_values(loop, "ff", params if model is None else model.params, limit)
    if K is not None:
        for name, k in _model_state(model, K).items():
            values[f"ff.K.{name}"] = k
    values["ff.target.x"] = float(target)
    times = tuple(float(v) for v in force.switch_times)
    end = times[-1] if times else 0.0
    tables = {"ff.table.force": (times, force.values), "ff.table.phase": ((end,), (1.0, 0.0))}
    return _finish(loop, params, values, tables)


def flatness_rows(loop: CompiledLoop, params, controller):
    """The rows ``(P, G, tables)`` of a :class:`~gantrylab.control.flatness.FlatnessController` on ``params``.

    The sway of its (nonlinear) trajectory is a polynomial of the normalised
    time; its coefficients are found by interpolation at Chebyshev points and
    checked at other times.

    Raises
    ------
    OptionError
        For a controller the loop does not run: sampled, a linear trajectory, or
        a sway polynomial of more coefficients than the loop has.
    """
    ref = controller.trajectory
    _forced(ref.model, "flatness_rows")
    if controller.Ts is not None or ref.kind != "nonlinear":
        raise OptionError("flatness_rows: a continuous controller on the nonlinear trajectory only")
    T = float(ref.duration)
    a = _sway_polynomial(ref, _FLAT_TERMS)
    values = _design_values(loop, "flat", ref.model.params, controller.force_limit)
    values["flat.T"] = T
    values.update({f"flat.theta.a{k}": float(c) for k, c in enumerate(a)})
    if controller.K is not None:
        for name, k in _model_state(ref.model, controller.K).items():
            values[f"flat.K.{name}"] = k
    values["flat.target.theta"] = float(ref.z_end[0])
    values["flat.target.x"] = float(ref.z_end[2])
    values["flat.F_end"] = float(ref.F_end)
    return _finish(loop, params, values, {"flat.table.phase": ((T,), (1.0, 0.0))})


def _sway_polynomial(ref, terms: int) -> np.ndarray:
    """The power coefficients in s = t/T of the trajectory's sway, a polynomial of at most ``terms`` coefficients."""
    from numpy.polynomial import Chebyshev, Polynomial

    T = float(ref.duration)

    def theta(s):
        return ref.evaluate(np.asarray(s, dtype=float) * T)[0][0]

    fit = Chebyshev.interpolate(theta, terms - 1, domain=[0.0, 1.0])
    check = np.linspace(0.0, 1.0, 4 * terms + 3)[1:-1]
    scale = max(float(np.max(np.abs(theta(check)))), 1e-300)
    if np.max(np.abs(fit(check) - theta(check))) > 1e-12 * scale:
        raise OptionError(f"flatness_rows: the sway is not a polynomial of {terms} coefficients (a lower smoothness)")
    return fit.convert(kind=Polynomial, domain=[0.0, 1.0], window=[0.0, 1.0]).coef


def stack_rows(loop: CompiledLoop, runs):
    """The arrays ``(P, G, TAB)`` of a batch from its runs' ``(P, G, tables)``.

    Row 0 of ``TAB`` is a table without breakpoints (valued 0): every table
    gain a run does not set points there; the others get their own rows.
    """
    from gantrylab.fast.tables import table_array

    runs = list(runs)
    if not runs:
        raise OptionError("stack_rows: no runs")
    tabs = [((), (0.0,))]
    Ps, Gs = [], []
    for P, G, tables in runs:
        G = np.array(G, dtype=float)
        for name, tab in tables.items():
            if name not in loop.table_gains:
                raise OptionError(f"table {name!r}: not a table of {loop.key}; allowed: {', '.join(loop.table_gains)}")
            G[loop.gain_names.index(name)] = len(tabs)
            tabs.append(tab)
        Ps.append(P)
        Gs.append(G)
    return np.array(Ps), np.array(Gs), table_array(tabs)
