r"""Controllers as expressions: the form in which the compiled engine runs a law.

A :class:`LawForm` says everything the engine needs to compile a control law
together with a plant (a :class:`~gantrylab.model.lagrange.LagrangianSystem`):

- its per-run values (``gains``: gains, limits, the path's options), in order;
- its internal states, their initial values and their rates;
- one raw command per input of the plant, and an optional limit for each;
- the named signals it adds to a run's output (the reference, the force).

Every expression is written in the plant's plain symbols (``q``, ``q_dot``,
its parameters), the time ``t``, the law's states and gains, and the engine's
symbols for each input ``k``: :func:`raw` (the unlimited command),
:func:`applied` (the command after the limit) and :func:`saturation` (+1 at
the upper limit, -1 at the lower, 0 inside).  A limit makes the loop switch:
the engine locates each crossing of :math:`u_\text{raw} = \pm u_\text{max}`,
ends its step there and goes on in the other mode, so that a saturated run is
as accurate as a smooth one.  A law that switches on its own conditions (the
clamping anti-windup stops an integrator when its error pushes further into
the limit) lists the switching functions in ``switches``; within a step the
engine holds their signs fixed (the symbols in ``signs``, each +1 or -1), and
a sign change ends the step the same way.

``key`` names the structure of the expressions (what changes the generated
code); the values in ``gains`` do not enter it.  The engine's cache is keyed by
it (and gantrylab's source files): a law of one's own must change its key
whenever its expressions change.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from gantrylab.errors import OptionError

__all__ = ["LawForm", "raw", "applied", "saturation", "two_pid_form", "state_feedback_form", "tanh_reference"]


def raw(k: int) -> sp.Symbol:
    """The engine's symbol for the raw (unlimited) command of input ``k``."""
    return sp.Symbol(f"_raw{k}", real=True)


def applied(k: int) -> sp.Symbol:
    """The engine's symbol for the applied (limited) command of input ``k``."""
    return sp.Symbol(f"_u{k}", real=True)


def saturation(k: int) -> sp.Symbol:
    """The engine's symbol for the saturation of input ``k``: +1 upper limit, -1 lower, 0 inside."""
    return sp.Symbol(f"_sat{k}", real=True)


@dataclass(frozen=True)
class LawForm:
    """A control law as expressions (see the module docstring for the symbols it may use).

    Attributes
    ----------
    key : str
        The structure of the law (changes of it give new generated code).
    t : sympy.Symbol
        Time.
    gains : tuple of sympy.Symbol
        Per-run values, in the order of ``gain_names``.
    gain_names : tuple of str
        Their public names (``x.kp``, ``limit``, ``path.d``, ...).
    states, state_names : tuple
        The law's internal states (symbols) and their names.
    initial : tuple of sympy.Expr
        Their values at the start, in the plant's state at the start and the gains.
    rates : tuple of sympy.Expr
        Their time derivatives.
    commands : tuple of sympy.Expr
        The raw command of each plant input, in the order of the plant's inputs.
    limits : tuple of (sympy.Symbol or None)
        The gain holding each input's limit (``|u| <= limit``), or None.
    switches, signs : tuple
        The law's own switching functions and the symbols of their held signs.
    signals : tuple of (str, sympy.Expr)
        Named outputs of the law at each output time.
    tables : tuple of (sympy.Symbol, sympy.Symbol)
        Piecewise-constant functions of time (:mod:`gantrylab.fast.tables`): the
        symbol of the value and the gain that names the run's table.
    """

    key: str
    t: sp.Symbol
    gains: tuple
    gain_names: tuple
    states: tuple
    state_names: tuple
    initial: tuple
    rates: tuple
    commands: tuple
    limits: tuple
    switches: tuple = ()
    signs: tuple = ()
    signals: tuple = ()
    tables: tuple = ()

    def __post_init__(self) -> None:
        for value, row in self.tables:
            if row not in self.gains:
                raise OptionError(f"law {self.key}: the table {value} names its row by {row}, which is not a gain")
        if len(self.gains) != len(self.gain_names):
            raise OptionError(f"law {self.key}: {len(self.gains)} gains but {len(self.gain_names)} gain names")
        if not (len(self.states) == len(self.state_names) == len(self.initial) == len(self.rates)):
            raise OptionError(f"law {self.key}: states, state_names, initial and rates differ in length")
        if len(self.commands) != len(self.limits):
            raise OptionError(f"law {self.key}: one limit (or None) per command")
        if len(self.switches) != len(self.signs):
            raise OptionError(f"law {self.key}: one sign symbol per switching function")


def tanh_reference(t: sp.Symbol, prefix: str = "path"):
    r"""The tanh path :math:`x^*(t)` and its first two derivatives, with its three options as gains.

    Returns
    -------
    (tuple of sympy.Symbol, tuple of str, tuple of sympy.Expr)
        The gain symbols ``(d, T, alpha)``, their names (``path.d``, ``path.T``,
        ``path.alpha``) and :math:`(x^*, \dot x^*, \ddot x^*)`.
    """
    from gantrylab.control.path import path_expression

    (tp, d, T, alpha), x = path_expression(("_tp", "_pd", "_pT", "_palpha"))
    x = x.xreplace({tp: t})
    return (d, T, alpha), (f"{prefix}.d", f"{prefix}.T", f"{prefix}.alpha"), (x, sp.diff(x, t), sp.diff(x, t, 2))


def _coordinate(system, name: str) -> int:
    names = system.coordinate_names()
    if name not in names:
        raise OptionError(f"coordinate {name!r} is not one of {names}")
    return names.index(name)


_ANTI_WINDUP = ("none", "clamp", "back-calculation")


def two_pid_form(system, *, anti_windup=("clamp", "clamp"), limited: bool = True, cart="x", sway="theta") -> LawForm:
    r"""The paper's two PID loops on a crane with one cart coordinate and one sway angle.

    :math:`F = \mathrm{PID}_x(x^* - x) + \mathrm{PID}_\theta(\theta^* - \theta)`, derivatives from the
    measured velocities, the cart on the tanh path :math:`x^*(t)` and the sway on the
    reference :math:`\theta^*(t)` of the free pendulum under the cart's planned
    acceleration (two states of the law: :math:`\ddot\theta^* = (f_\theta - M_{\theta x}\ddot x^*)
    / M_{\theta\theta}` at :math:`(\theta^*, x^*, \dot\theta^*, \dot x^*)` with no force), and
    the integrals of the two errors.  With a limit, each integrator's anti-windup is
    ``"none"``, ``"clamp"`` (conditional integration: stopped while its error pushes into the
    limit) or ``"back-calculation"`` (the excess fed back with the gain :math:`1/(k_i T_t)`),
    as :meth:`gantrylab.control.pid.PID.integral_rate`.

    Parameters
    ----------
    system : LagrangianSystem
        Two coordinates (``cart`` and ``sway``) and one input (the force on the cart).
    anti_windup : (str, str)
        Of the x and the theta loop.
    limited : bool
        Whether the force has a limit (a gain ``limit``; inf is allowed).
    cart, sway : str
        The names of the two coordinates.
    """
    if system.n != 2 or len(system.inputs) != 1:
        raise OptionError(
            f"the two-PID law needs 2 coordinates and 1 input, {system.name} has {system.n} and {len(system.inputs)}"
        )
    for a in anti_windup:
        if a not in _ANTI_WINDUP:
            raise OptionError(f"anti_windup = {a!r}; allowed: {', '.join(_ANTI_WINDUP)}")
    ix, ith = _coordinate(system, cart), _coordinate(system, sway)
    ps = system.plain_symbols
    q, qd = ps["q"], ps["qd"]
    t = sp.Symbol("t", real=True)
    names = ("x.kp", "x.ki", "x.kd", "theta.kp", "theta.ki", "theta.kd")
    kpx, kix, kdx, kpt, kit, kdt = sp.symbols("_kpx _kix _kdx _kpt _kit _kdt", real=True)
    lim = sp.Symbol("_lim", positive=True)
    ttx, ttt = sp.symbols("_ttx _ttt", positive=True)
    (pd, pT, pa), pnames, (xr, vr, ar) = tanh_reference(t)
    thr, thrd, zx, zt = sp.symbols("theta_ref theta_ref_dot x_int theta_int", real=True)
    # the sway reference: the sway row with the cart's acceleration prescribed, no force
    Mm = system.to_plain(system.mass_matrix)
    f = system.to_plain(system.forcing)
    at_ref = {q[ith]: thr, q[ix]: xr, qd[ith]: thrd, qd[ix]: vr, system.inputs[0]: 0}
    acc = ((f[ith] - Mm[ith, ix] * ar) / Mm[ith, ith]).xreplace(at_ref)
    ex, exd = xr - q[ix], vr - qd[ix]
    eth, ethd = thr - q[ith], thrd - qd[ith]
    command = (kpx * ex + kix * zx + kdx * exd) + (kpt * eth + kit * zt + kdt * ethd)
    u, r_, sat = applied(0), raw(0), saturation(0)
    switches, signs, rates = [], [], []
    for err, ki, tt_, aw, tag in ((ex, kix, ttx, anti_windup[0], "x"), (eth, kit, ttt, anti_windup[1], "t")):
        if not limited or aw == "none":
            rates.append(err)
        elif aw == "clamp":
            s = sp.Symbol(f"_s_{tag}", real=True)
            switches.append(sp.Piecewise((ki * err, sp.Ne(sat, 0)), (1, True)))
            signs.append(s)
            rates.append(sp.Piecewise((0, sp.Eq(sat * s, 1)), (err, True)))
        else:
            rates.append(sp.Piecewise((err, sp.Eq(ki, 0)), (err + (u - r_) / (ki * tt_), True)))
    gains = [kpx, kix, kdx, kpt, kit, kdt]
    gnames = list(names)
    if limited:
        gains.append(lim)
        gnames.append("limit")
        gains += [s for s, a in zip((ttx, ttt), anti_windup) if a == "back-calculation"]
        gnames += [n for n, a in zip(("x.Tt", "theta.Tt"), anti_windup) if a == "back-calculation"]
    gains += [pd, pT, pa]
    gnames += list(pnames)
    key = f"two-pid|{cart},{sway}|" + (f"limit,{anti_windup[0]},{anti_windup[1]}" if limited else "free")
    return LawForm(
        key=key,
        t=t,
        gains=tuple(gains),
        gain_names=tuple(gnames),
        states=(thr, thrd, zx, zt),
        state_names=("theta_ref", "theta_ref_dot", "x_int", "theta_int"),
        initial=(sp.Integer(0), sp.Integer(0), sp.Integer(0), sp.Integer(0)),
        rates=(thrd, acc, rates[0], rates[1]),
        commands=(command,),
        limits=(lim if limited else None,),
        switches=tuple(switches),
        signs=tuple(signs),
        signals=(("F", u), ("x_ref", xr)),
    )


def state_feedback_form(system, *, axis: str = "x", limited: bool = False) -> LawForm:
    r"""Full-state feedback around a reference: :math:`u = u_0 - K (z - z^*(t))`.

    The reference :math:`z^*` holds every coordinate at a per-run offset (gains
    ``ref.<coordinate>``, the operating point) and moves the coordinate ``axis``
    along the tanh path from it (its speed on the path's speed); :math:`u_0` is a
    per-run feed-forward (``u0.<input>``, e.g. the hoist's weight), and :math:`K` a
    per-run gain matrix (``K.<input>.<state>``).  This is how an LQR (or any state
    feedback designed on the linearised crane) runs on the engine.  With
    ``limited``, every input has a limit ``limit.<input>``.
    """
    ia = _coordinate(system, axis)
    ps = system.plain_symbols
    z = list(ps["q"]) + list(ps["qd"])
    znames = system.coordinate_names() + [f"{c}_dot" for c in system.coordinate_names()]
    t = sp.Symbol("t", real=True)
    (pd, pT, pa), pnames, (xr, vr, _) = tanh_reference(t)
    offsets = [sp.Symbol(f"_ref_{c}", real=True) for c in system.coordinate_names()]
    zref = list(offsets) + [sp.Integer(0)] * system.n
    zref[ia] = offsets[ia] + xr
    zref[system.n + ia] = vr
    inputs = [str(u) for u in system.inputs]
    K = [[sp.Symbol(f"_K_{i}_{j}", real=True) for j in range(2 * system.n)] for i in range(len(inputs))]
    u0 = [sp.Symbol(f"_u0_{i}", real=True) for i in range(len(inputs))]
    lims = [sp.Symbol(f"_lim_{i}", positive=True) for i in range(len(inputs))] if limited else [None] * len(inputs)
    commands = tuple(u0[i] - sum(K[i][j] * (z[j] - zref[j]) for j in range(2 * system.n)) for i in range(len(inputs)))
    gains = list(offsets) + u0 + [k for row in K for k in row]
    gnames = [f"ref.{c}" for c in system.coordinate_names()] + [f"u0.{n}" for n in inputs]
    gnames += [f"K.{n}.{s}" for n in inputs for s in znames]
    if limited:
        gains += lims
        gnames += [f"limit.{n}" for n in inputs]
    gains += [pd, pT, pa]
    gnames += list(pnames)
    signals = tuple((n, applied(i)) for i, n in enumerate(inputs)) + ((f"{axis}_ref", zref[ia]),)
    return LawForm(
        key=f"state-feedback|{axis}|{'limit' if limited else 'free'}",
        t=t,
        gains=tuple(gains),
        gain_names=tuple(gnames),
        states=(),
        state_names=(),
        initial=(),
        rates=(),
        commands=commands,
        limits=tuple(lims),
        signals=signals,
    )
