r"""The time-optimal rest-to-rest move of a crane-family member: every axis at once, hoisting included.

Minimise the move time :math:`T` such that the member's nonlinear forced model
(:class:`~gantrylab.model.family.numeric.MemberModel`, friction included) goes
from rest, hanging still at the origin, to rest at the target: each travel
coordinate (``x``, and ``y`` on an overhead crane) at its target position, a
hoisted rope at its final length :math:`l_1` (by default the initial one,
:math:`l_0`), every speed and every sway angle zero at :math:`T`.  Every input
of the member is used (:attr:`CraneDescription.inputs`: the travel forces and
the hoist's pull or drum torque), each within its range (:func:`member_limits`).
Along the move, on every interval boundary:

- each travel coordinate stays within :data:`~gantrylab.control.scaling.RAIL_MARGIN` of the move's
  length beyond the start and the target (as the paper's crane's rail,
  :func:`gantrylab.control.scaling.rail_for`), a travel speed within the task's
  speed limit if it gives one;
- a hoisted rope's length stays within ``[rope.min, rope.max]``;
- with a ``sway_limit`` :math:`\varphi_{max}`, every sway angle of the member
  (:attr:`CraneDescription.sway_names`: ``theta``, ``theta1, theta2``, or
  ``alpha, beta`` and their rigging's) within :math:`\pm\varphi_{max}` at
  every collocation point (each element's start and its three Radau stages),
  not between them: a simulation of the move can exceed the bound there by
  the little the angle bulges between points a fraction of a sway period apart;
- with an ``accel_limit`` :math:`a_{max}`, every travel coordinate's
  acceleration (the model's, :math:`M^{-1}f`) within :math:`\pm a_{max}` at
  every element's start under the element's input and at its Radau stages:
  on both sides of each switch of the inputs, where the acceleration jumps.
  There is no jerk limit: an input held over each interval steps at the
  switches, which gives an infinite jerk (the paper crane's
  :func:`~gantrylab.control.optimal.time_optimal_move` makes its force a state
  for one);
- every rope and rigging (not a rod) pulls at least :data:`TENSION_FLOOR` of
  the weight it carries, on both sides of each switch of the inputs: a slack
  rope is outside the model.

Direct collocation with CasADi and IPOPT: ``N`` intervals of equal length
:math:`h = T/N`, every input piecewise constant (a zero-order hold, as a drive
applies it), each interval cut into ``elements`` collocation elements of three
Radau IIA stages (L-stable, so that the strong
viscous friction of a laboratory crane's drives, the INTECO crane's lift line
decaying at 75 s⁻¹, needs no small steps, as an explicit scheme would).  The
dynamics enter in their implicit form :math:`\dot q = v`,
:math:`M(q)\,\dot v = f(q, v, u)` at every stage, with the member's own mass
matrix and forcing (:func:`~gantrylab.model.family.build.member_system`), and
the tensions are the member's own expressions
(:func:`~gantrylab.model.family.build.rope_tensions`), each translated node by
node into CasADi by :func:`casadi_expression`: nothing is typed twice.  The
number of intervals is raised until :math:`\omega\,h \le` :data:`HOLD_REACH`
on the guessed move (:math:`1.5\,T_r`, below), for the fastest swing frequency
:math:`\omega` of the model linearised at the rest (at :math:`l_0` and
:math:`l_1`): an input held for a good part of a sway period cannot shape the
sway, and the problem has then as many poor local optima as the move has
periods.  The number of elements per interval is then raised until
:math:`\omega\,h/\text{elements} \le` :data:`ELEMENT_REACH` on the guessed
move: with the fast friction modes the scheme's order falls to its stage
order, three, so that the elements' length, not the intervals', bounds the
error of the collocated sway against the nonlinear model's.

The problem is solved in scaled variables: lengths in units of the move's
size, time in units of :math:`T_r` (the slowest axis's rigid move: the
bang-bang time :math:`2\sqrt{d/a}` for the drive's acceleration :math:`a`, plus
the distance over the speed at which its friction takes the whole force), a
length's speed in units of the move's size over :math:`T_r`, a sway angle in
units of the tilt the drives' largest acceleration gives the load (its speed
that times the fastest swing frequency), each input as the fraction of its
range.  The objective is :math:`T/T_r` plus :data:`GENTLENESS` times the
inputs' mean squared departure from the hold (in units of their ranges): a
bang-bang on the slowest axis leaves the others time to spare and their inputs
free, and the small term picks the gentlest of those moves, so that IPOPT
converges to one of them.  The scaled inputs and the hold lie in
:math:`[-1, 1]`, so the term is at most four times :data:`GENTLENESS`: the
move found is at most :math:`4 \times` :data:`GENTLENESS` :math:`\times T_r`
longer than any feasible move near it.  The move time is sought in
:math:`[0.05, 20]\,T_r`.

The move is a schedule (:meth:`MemberMove.schedule`): for each input, its
value on each interval and, from :math:`T` on, the value that holds the rest
(travel forces 0, the hoist carrying the suspended weight).  Simulate it on
the nonlinear model with :func:`gantrylab.sim.member.simulate_member`
(``Profile(*schedule[name])`` for each input).
"""

from __future__ import annotations

import contextlib
import io
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from gantrylab import _checks
from gantrylab._procs import ctrl_c_seen
from gantrylab.control.scaling import RAIL_MARGIN
from gantrylab.control.task import ACCELERATION_FRACTION, Task
from gantrylab.errors import OptionError, SimulationError
from gantrylab.model.family.build import rope_tensions
from gantrylab.model.family.linear import equilibrium, linearize
from gantrylab.model.family.numeric import MemberModel

__all__ = [
    "MemberMove",
    "member_time_optimal",
    "member_limits",
    "casadi_expression",
    "HOLD_REACH",
    "ELEMENT_REACH",
    "GENTLENESS",
    "TENSION_FLOOR",
]

#: The largest :math:`\omega\,h` of a control interval on the guessed move, for the fastest swing
#: frequency :math:`\omega` of the linearised member: about four intervals per sway period.
HOLD_REACH = 1.5
#: The largest :math:`\omega\,h` of a collocation element on the guessed move (module notes).
ELEMENT_REACH = 0.5
#: The weight of the inputs' mean squared departure from the hold in the objective (module notes).
GENTLENESS = 1e-6
#: The least tension of a rope (or rigging) along the move, as a fraction of the weight it carries.
TENSION_FLOOR = 0.1

_DEGREE = 3  # Radau IIA stages per element
_IPOPT = {"print_level": 0, "max_iter": 3000, "tol": 1e-8, "sb": "yes"}

_TRAVEL_INPUT = {"x": "F_x", "y": "F_y"}
_HOIST_INPUTS = ("F_h", "tau_h")


# --------------------------------------------------------------------------- sympy -> CasADi
def casadi_expression(expr: sp.Expr, env: Mapping[sp.Symbol, object], _memo: dict | None = None):
    """The CasADi expression of a sympy expression, built node by node.

    Parameters
    ----------
    expr : sympy.Expr
        Built of numbers, symbols, sums, products, powers and the functions
        ``sin``, ``cos``, ``tan``, ``exp``, ``log``, ``sqrt``.
    env : mapping of sympy.Symbol to casadi.SX (or float)
        The value of every free symbol.
    _memo : dict, optional
        Shared between calls to translate a repeated sub-expression once.

    Returns
    -------
    casadi.SX or float

    Raises
    ------
    OptionError
        On a free symbol ``env`` does not give, or a node of another kind (named).

    Examples
    --------
    >>> import casadi as ca
    >>> a = sp.Symbol("a")
    >>> casadi_expression(a**2 * sp.cos(a), {a: ca.SX.sym("z")})
    SX((sq(z)*cos(z)))
    >>> round(float(casadi_expression(2 * sp.sin(a) ** 2, {a: 0.5})), 12)
    0.459697694132
    """
    import casadi as ca

    funcs = {sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.exp: ca.exp, sp.log: ca.log}
    memo = {} if _memo is None else _memo

    def walk(e):
        hit = memo.get(e)
        if hit is not None:
            return hit
        if e.is_Number:
            out = float(e)
        elif e.is_Symbol:
            if e not in env:
                raise OptionError(f"symbol {e} has no value; known: {', '.join(sorted(map(str, env)))}")
            out = env[e]
        elif e.is_Add:
            terms = [walk(a) for a in e.args]
            out = terms[0]
            for term in terms[1:]:
                out = out + term
        elif e.is_Mul:
            factors = [walk(a) for a in e.args]
            out = factors[0]
            for factor in factors[1:]:
                out = out * factor
        elif e.is_Pow:
            base, power = e.args
            b = walk(base)
            if power == sp.Rational(1, 2):
                out = ca.sqrt(b)
            elif power == -1:
                out = 1.0 / b
            elif power.is_Integer and power > 0:
                out = b ** int(power)
            else:
                out = b ** walk(power)
        elif e.func in funcs and len(e.args) == 1:
            out = funcs[e.func](walk(e.args[0]))
        else:
            raise OptionError(f"cannot translate {type(e).__name__} ({e}) to CasADi")
        memo[e] = out
        return out

    return walk(sp.sympify(expr))


@dataclass(frozen=True)
class _Casadi:
    """The member's functions in CasADi: the right-hand side and the taut lines' tensions."""

    rhs: object  #: Function (z, u) -> dz/dt
    mass: object  #: Function q -> M(q)
    forcing: object  #: Function (z, u) -> f(q, qd, u), with M(q) qdd = f
    tension: object  #: Function (z, u) -> tensions of the taut lines (may be empty)
    tension_names: tuple[str, ...]


def _member_casadi(model: MemberModel) -> _Casadi:
    import casadi as ca

    s = model.system
    n, m = model.n, model.m
    ps = s.plain_symbols
    q = ca.SX.sym("q", n)
    z = ca.vertcat(q, ca.SX.sym("qd", n))
    u = ca.SX.sym("u", max(m, 1))
    env: dict = {sym: float(v) for sym, v in zip(s.parameters, model.p)}
    env.update({sym: z[i] for i, sym in enumerate(ps["q"])})
    env.update({sym: z[n + i] for i, sym in enumerate(ps["qd"])})
    env.update({w: u[j] for j, w in enumerate(s.inputs)})
    memo: dict = {}
    Mm = ca.SX(n, n)
    fv = ca.SX(n, 1)
    M_plain = s.to_plain(s.mass_matrix)
    f_plain = s.to_plain(s.forcing)
    for i in range(n):
        fv[i] = casadi_expression(f_plain[i], env, memo)
        for j in range(n):
            Mm[i, j] = casadi_expression(M_plain[i, j], env, memo)
    qdd = ca.solve(Mm, fv)
    rhs = ca.Function("member_rhs", [z, u], [ca.vertcat(z[n:], qdd)])
    mass = ca.Function("member_mass", [q], [Mm])
    forcing = ca.Function("member_forcing", [z, u], [fv])
    # the tensions: expressions in q, qd, qdd; the accelerations are the solved ones
    tens = rope_tensions(model.desc)
    names = tuple(k for k in model.tension_names if not (k == "rope" and model.desc.rod))
    env2 = dict(env)
    env2.update({a: qdd[i] for i, a in enumerate(ps["qdd"])})
    memo2: dict = {}
    rows = [casadi_expression(s.to_plain(tens[k]), env2, memo2) for k in names]
    tension = ca.Function("member_tension", [z, u], [ca.vertcat(*rows) if rows else ca.SX(0, 1)])
    return _Casadi(rhs, mass, forcing, tension, names)


# --------------------------------------------------------------------------- limits
def _travel(model: MemberModel) -> tuple[str, ...]:
    return tuple(c for c in model.desc.coordinates if c in _TRAVEL_INPUT)


def _moved_mass(model: MemberModel, coordinate: str) -> float:
    """The mass an axis's drive moves [kg] (a drum's inertia counted as a mass on the rope)."""
    v, desc = model.desc.values, model.desc
    suspended = desc.suspended_mass()
    if coordinate == "l":
        return suspended + (v["J_d"] / v["R_d"] ** 2 if desc.hoist_input == "torque" else 0.0)
    if desc.type == "overhead" and coordinate == "x":
        return v["M_b"] + v["M_t"] + suspended
    return v["M_t"] + suspended


def _friction(model: MemberModel, coordinate: str) -> float:
    """The viscous friction on an axis [N s/m] (a drum's: on the rope speed)."""
    v, desc = model.desc.values, model.desc
    if not model.friction:
        return 0.0
    if coordinate == "l":
        return v["b_l"]
    if desc.type == "overhead" and coordinate == "x":
        return v["b_x"]
    return v["b_t"]


def member_limits(model: MemberModel, task: Task | None = None) -> dict[str, tuple[float, float]]:
    r"""The range ``(low, high)`` of every input of ``model`` in the time-optimal move [N or N m].

    The rule of :mod:`gantrylab.control.task` for each drive: it accelerates what it
    moves at :math:`a_{max} = g` × :data:`~gantrylab.control.task.ACCELERATION_FRACTION`
    (1/20) beyond what holds the rest.

    - a travel force: :math:`\pm a_{max} m_a` with :math:`m_a` the mass the axis
      moves (overhead ``x``: bridge, trolley, hook and payload; ``y`` and the planar
      ``x``: trolley, hook and payload), or :math:`\pm` ``task.force_limit`` when
      a task gives one;
    - the hoist's pull: the suspended weight :math:`W` plus or minus
      :math:`a_{max}` times the suspended mass, :math:`W(1 \pm 1/20)`; a drum
      torque: that times the drum radius, its inertia counted as a mass
      :math:`J_d/R_d^2` on the rope.  A task's force limit is a travel drive's,
      not the hoist's.

    Parameters
    ----------
    model : MemberModel
        The member.
    task : Task, optional
        Its ``force_limit`` (if given) bounds each travel force.

    Returns
    -------
    dict
        ``{input name: (low, high)}`` in the order of ``model.input_names``.
    """
    _member(model)
    desc = model.desc
    a = ACCELERATION_FRACTION * desc.values["g"]
    hold = equilibrium(model)[1]
    out: dict[str, tuple[float, float]] = {}
    by_input = {v: k for k, v in _TRAVEL_INPUT.items()}
    for k, name in enumerate(model.input_names):
        if name in by_input:
            given = task.force_limit if task is not None else None
            F = given if given is not None else a * _moved_mass(model, by_input[name])
            out[name] = (-F, F)
        else:
            extra = a * _moved_mass(model, "l") * (desc.values["R_d"] if name == "tau_h" else 1.0)
            out[name] = (float(hold[k] - extra), float(hold[k] + extra))
    return out


def _member(model) -> MemberModel:
    if not isinstance(model, MemberModel):
        raise OptionError(
            f"model = {_checks.show(model)} is invalid; allowed: a MemberModel "
            "(gantrylab.model.family.numeric.member_model(desc))"
        )
    if model.m == 0:
        raise OptionError("model has no inputs; allowed: a member built with its inputs (member_model(desc))")
    return model


def _checked_limits(model: MemberModel, limits, task: Task | None) -> dict[str, tuple[float, float]]:
    out = member_limits(model, task)
    if limits is None:
        return out
    if not isinstance(limits, Mapping):
        raise OptionError(
            f"limits = {_checks.show(limits)} is invalid; allowed: a mapping of input names "
            f"({', '.join(model.input_names)}) to a limit or a (low, high) pair"
        )
    hold = dict(zip(model.input_names, equilibrium(model)[1]))
    for name, value in limits.items():
        if name not in model.input_names:
            raise OptionError(f"limits: input {name!r} is unknown here; allowed: {', '.join(model.input_names)}")
        field_ = f"limits[{name!r}]"
        if name in _HOIST_INPUTS:
            lo, hi = _checks.pair(field_, value)
            if not lo < hold[name] < hi:
                unit = "N*m" if name == "tau_h" else "N"
                raise OptionError(
                    f"{field_} = {_checks.show(value)} is out of range; allowed: low < {hold[name]:.6g} < high "
                    f"[{unit}] (the hoist must hold the suspended weight)"
                )
        else:
            F = _checks.positive(field_, value, unit="N", high=_checks.MAGNITUDE)
            lo, hi = -F, F
        out[name] = (float(lo), float(hi))
    return out


# --------------------------------------------------------------------------- the move
@dataclass(frozen=True)
class MemberMove:
    """A time-optimal rest-to-rest move of a family member.

    Attributes
    ----------
    T : float
        Move time [s].
    input_names : tuple of str
        The member's inputs, in order.
    inputs : ndarray, shape (m, N)
        Each input on each interval [N or N m].
    hold : ndarray, shape (m,)
        The inputs from T on: those that hold the rest.
    state_names : tuple of str
        The member's state entries.
    states : ndarray, shape (2n, N+1)
        The optimiser's states at the interval boundaries.
    target : dict
        The end position of each travel coordinate [m] and, with a hoist, ``l`` [m].
    limits : dict
        The range ``(low, high)`` of each input.
    elements : int
        Collocation elements per interval.
    solver : dict
        IPOPT's status and iteration count.
    sway_limit : float or None
        The bound on every sway angle at the collocation points [rad], if one was given.
    accel_limit : float or None
        The bound on every travel acceleration [m/s²], if one was given.
    """

    T: float
    input_names: tuple[str, ...]
    inputs: np.ndarray
    hold: np.ndarray
    state_names: tuple[str, ...]
    states: np.ndarray
    target: dict = field(default_factory=dict)
    limits: dict = field(default_factory=dict)
    elements: int = 1
    solver: dict = field(default_factory=dict)
    sway_limit: float | None = None
    accel_limit: float | None = None

    @property
    def N(self) -> int:
        """The number of intervals."""
        return self.inputs.shape[1]

    @property
    def h(self) -> float:
        """The interval length T/N [s]."""
        return self.T / self.N

    def schedule(self) -> dict[str, tuple[tuple[float, ...], tuple[float, ...]]]:
        """``{input: (times, values)}``: ``values[k]`` from ``times[k]`` on, the last from T on (the hold).

        Each pair is what :class:`gantrylab.sim.member.Profile` takes.
        """
        times = tuple(float(k * self.h) for k in range(self.N + 1))
        return {
            name: (times, (*map(float, self.inputs[j]), float(self.hold[j]))) for j, name in enumerate(self.input_names)
        }


def _target(model: MemberModel, target, task: Task | None) -> dict[str, float]:
    travel = _travel(model)
    if target is None:
        if task is None:
            raise OptionError(f"target is missing; allowed: a mapping of {', '.join(travel)} to end positions [m]")
        return {c: (task.distance if i == 0 else 0.0) for i, c in enumerate(travel)}
    if not isinstance(target, Mapping):
        raise OptionError(
            f"target = {_checks.show(target)} is invalid; allowed: a mapping of {', '.join(travel)} "
            "to end positions [m]"
        )
    out = dict.fromkeys(travel, 0.0)
    for name, value in target.items():
        if name not in travel:
            raise OptionError(f"target: {name!r} is unknown here; allowed: {', '.join(travel)}")
        out[name] = _checks.number(f"target[{name!r}]", value, -1e3, 1e3, unit="m", low_open=False, high_open=False)
    if task is not None:
        length = math.hypot(*out.values())
        if not math.isclose(length, task.distance, rel_tol=1e-9):
            raise OptionError(
                f"target = {_checks.show(dict(target))} is {length:.6g} m from the start; allowed: a target at the "
                f"task's distance {task.distance:g} m (or no target: the move along {travel[0]})"
            )
    return out


def member_time_optimal(
    model: MemberModel,
    target: Mapping[str, float] | None = None,
    *,
    task: Task | None = None,
    rope: float | None = None,
    limits: Mapping[str, float | tuple[float, float]] | None = None,
    N: int = 40,
    elements: int = 1,
    sway_limit: float | None = None,
    accel_limit: float | None = None,
) -> MemberMove:
    r"""Solve the time-optimal rest-to-rest move of ``model`` (see the module notes).

    Parameters
    ----------
    model : MemberModel
        A family member with its inputs (friction as built).
    target : mapping of str to float, optional
        End position of each travel coordinate [m] (``x``; ``x`` and ``y`` on an
        overhead crane), those not given 0; in [-1000, 1000] m.  Default: the
        task's distance along the first travel axis.
    task : Task, optional
        Its ``force_limit`` bounds each travel force (see :func:`member_limits`),
        its ``speed_limit`` each travel speed; a target, if given, lies at its distance.
    rope : float, optional
        The rope length at the end [m], within ``[rope.min, rope.max]`` (a member
        with a moving hoist only); default: the initial length (the description's).
    limits : mapping, optional
        Ranges replacing :func:`member_limits`'s: a travel force's limit ``F``
        (``|F_x| <= F``) [N], the hoist's ``(low, high)`` pull [N] or drum torque
        [N m], which must hold the suspended weight (low < W < high).
    N : int
        The fewest control intervals, in [4, 1000] (raised as the module notes say).
    elements : int
        The fewest collocation elements per interval, in [1, 100] (raised as the module notes say).
    sway_limit : float, optional
        :math:`\varphi_{max}` [rad] in (0, pi/2): every sway angle of the member
        (each of ``alpha`` and ``beta`` on an overhead crane, both lines of a double
        pendulum) within :math:`\pm\varphi_{max}`, enforced at the collocation
        points (every element's start and its Radau stages), not between them.
        Default: no bound.
    accel_limit : float, optional
        :math:`a_{max}` [m/s²], > 0: every travel coordinate's acceleration within
        :math:`\pm a_{max}` at every element's start (under its input) and at its
        Radau stages, so on both sides of each switch.  Default: no bound.

    Returns
    -------
    MemberMove

    Raises
    ------
    OptionError
        On a bad option (the field, the value and the allowed range), or a move of nothing.
    SimulationError
        If IPOPT does not converge.
    """
    model = _member(model)
    desc = model.desc
    if task is not None and not isinstance(task, Task):
        raise OptionError(f"task = {_checks.show(task)} is invalid; allowed: a gantrylab.control.task.Task or None")
    N = _checks.integer("N", N, 4, 1000)
    elements = _checks.integer("elements", elements, 1, 100)
    sway_limit = _checks.number(
        "sway_limit", sway_limit, 0.0, math.pi / 2, unit="rad", none=True, words=_checks.RANGE
    )  # fmt: skip
    accel_limit = _checks.positive("accel_limit", accel_limit, unit="m/s^2", none=True, words=_checks.RANGE)
    goal = _target(model, target, task)
    end = dict(goal)
    if desc.hoisted:
        end["l"] = _rope(desc, rope)
    elif rope is not None:
        raise OptionError(
            f"rope = {_checks.show(rope)} applies only to a member with a moving hoist (crane.moving has no 'hoist')"
        )
    if all(end[c] == model.state()[model.state_names.index(c)] for c in end):
        raise OptionError(
            f"target = {_checks.show(goal)} and rope = {_checks.show(rope)} make no move; allowed: a target away "
            "from the start or a new rope length"
        )
    rng = _checked_limits(model, limits, task)
    speed = task.speed_limit if task is not None else None
    problem = _Problem.build(model, end, rng, N, elements, speed, sway_limit, accel_limit)
    return problem.solve()


def _rope(desc, rope) -> float:
    if rope is None:
        return desc.values["l"]
    lo, hi = desc.rope_range
    return _checks.number(
        "rope", rope, lo, hi, low_open=False, high_open=False, unit="m",
        allowed=f"a finite number in [rope.min, rope.max] = [{lo:g}, {hi:g}] [m]",
    )  # fmt: skip


@dataclass(frozen=True)
class _Problem:
    """The scaled collocation problem of one move (:meth:`build`), and its solution (:meth:`solve`)."""

    model: MemberModel
    fns: _Casadi
    end: dict  #: the end position of every travel coordinate and the rope
    rng: dict  #: each input's range
    speed: float | None  #: the travel speeds' limit
    sway: float | None  #: every sway angle's limit [rad]
    accel: float | None  #: every travel acceleration's limit [m/s^2]
    N: int
    elements: int
    L: float  #: the move's size: the longest distance a travel coordinate or the rope goes [m]
    T_r: float  #: the time scale [s]
    T0: float  #: the guessed move time [s]
    z0: np.ndarray  #: the start and end states
    z1: np.ndarray
    scale: np.ndarray  #: state = z0 + scale * scaled state
    acc_scale: np.ndarray  #: each coordinate's acceleration scale
    hold: np.ndarray

    @classmethod
    def build(cls, model, end, rng, N, elements, speed, sway_limit=None, accel_limit=None) -> _Problem:
        desc, n = model.desc, model.n
        fns = _member_casadi(model)
        hold = equilibrium(model)[1]
        z0 = model.state()
        z1 = z0.copy()
        for c, v in end.items():
            z1[model.state_names.index(c)] = v
        spans = {c: abs(z1[i] - z0[i]) for i, c in enumerate(desc.coordinates) if c in end}
        L = max(spans.values())  # the move's size
        T_r = max(_rigid_time(model, c, d, rng, hold) for c, d in spans.items() if d > 0)
        # the swing frequencies at the rest, at both rope lengths: the slowest period bounds the guess
        # of T from below, the fastest sets the elements per interval and the sway's time scale
        swings = []
        for rest in (z0, z1):
            lam = np.linalg.eigvals(linearize(model, rest, hold)[0])
            swings.extend(abs(lam.imag[lam.imag > 0]))
        fastest = max(swings, default=2 * math.pi / T_r)
        slowest = 2 * math.pi / min(swings) if swings else 0.0
        T0 = max(1.5 * T_r, slowest)
        N = max(N, math.ceil(fastest * T0 / HOLD_REACH))
        elements = max(elements, math.ceil(fastest * T0 / N / ELEMENT_REACH))
        # a length: the move's size, its speed the size over T_r, its acceleration the drive's; a sway
        # angle: the tilt the drives' largest acceleration gives the load, the fastest swing's rates
        acc = {c: _drive_acceleration(model, c, rng, hold) for c in desc.coordinates if c in ("x", "y", "l")}
        sway = min(1.0, max(acc.values()) / desc.values["g"])
        scale, acc_scale = np.ones(2 * n), np.ones(n)
        for i, c in enumerate(desc.coordinates):
            if c in acc:
                scale[i], scale[n + i], acc_scale[i] = L, L / T_r, max(acc[c], L / T_r**2)
            else:
                scale[i], scale[n + i], acc_scale[i] = sway, sway * fastest, sway * fastest**2
        return cls(
            model, fns, end, rng, speed, sway_limit, accel_limit, N, elements, L, T_r, T0, z0, z1, scale, acc_scale,
            hold,
        )  # fmt: skip

    # ------------------------------------------------------------------ pieces
    @property
    def E(self) -> int:
        """The collocation elements, ``elements`` per interval."""
        return self.N * self.elements

    def _inputs(self) -> tuple[np.ndarray, np.ndarray]:
        """Each input's mid-range and half-range: input = mid + half * scaled input."""
        lo = np.array([self.rng[k][0] for k in self.model.input_names])
        hi = np.array([self.rng[k][1] for k in self.model.input_names])
        return (hi + lo) / 2, (hi - lo) / 2

    def _element(self, tau_c: np.ndarray):
        """The residuals of one element in scaled variables, mapped over every element."""
        import casadi as ca

        n, m, E = self.model.n, self.model.m, self.E
        D = _derivative_matrix(tau_c)
        mid, half = self._inputs()
        x0, x1 = ca.SX.sym("x0", 2 * n), ca.SX.sym("x1", 2 * n)  # the last Radau stage is the element's end
        inner = ca.SX.sym("inner", 2 * n, _DEGREE - 1)
        uh, tau = ca.SX.sym("uh", m), ca.SX.sym("tau")
        he, h_ref = tau * self.T_r / E, self.T_r / E
        pts = [self.z0 + self.scale * p for p in (x0, *ca.horzsplit(inner), x1)]
        u = mid + half * uh
        rest_inverse = np.linalg.inv(self.model.mass_matrix(self.z0[:n]))
        out = []
        for r in range(_DEGREE):
            slope = sum(D[r, i] * pts[i] for i in range(_DEGREE + 1))  # h dz/dt at stage r
            z = pts[r + 1]
            out.append((slope[:n] - he * z[n:]) / (self.scale[n:] * h_ref))  # h (dq/dt - qd) = 0
            # h (M(q) dqd/dt - f(q, qd, u)) = 0, as accelerations (the rest's inverse mass matrix)
            dyn = ca.mtimes(self.fns.mass(z[:n]), slope[n:]) - he * self.fns.forcing(z, u)
            out.append(ca.mtimes(rest_inverse, dyn) / (self.acc_scale * h_ref))
        return ca.Function("element", [x0, inner, x1, uh, tau], [ca.vertcat(*out)]).map(E)

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The scaled states' bounds at the element boundaries: rail, speeds, rope range, the two rests."""
        model, n, E = self.model, self.model.n, self.E
        desc, names = model.desc, model.state_names
        lo, hi = np.full((2 * n, E + 1), -np.inf), np.full((2 * n, E + 1), np.inf)
        travel = {c: v for c, v in self.end.items() if c != "l"}
        for c, v in travel.items():
            i = names.index(c)
            lo[i] = (min(0.0, v) - RAIL_MARGIN * self.L) / self.scale[i]
            hi[i] = (max(0.0, v) + RAIL_MARGIN * self.L) / self.scale[i]
            if self.speed is not None:
                lo[n + i], hi[n + i] = -self.speed / self.scale[n + i], self.speed / self.scale[n + i]
        if desc.hoisted:
            i = names.index("l")
            lo[i] = (desc.rope_range[0] - self.z0[i]) / self.scale[i]
            hi[i] = (desc.rope_range[1] - self.z0[i]) / self.scale[i]
        for i in self._sway_rows():
            lo[i], hi[i] = -self.sway / self.scale[i], self.sway / self.scale[i]
        lo[:, 0] = hi[:, 0] = 0.0
        lo[:, E] = hi[:, E] = (self.z1 - self.z0) / self.scale
        return lo, hi

    def _sway_rows(self) -> list[int]:
        """The state rows of the sway angles a ``sway_limit`` bounds (none without one)."""
        if self.sway is None:
            return []
        return [self.model.state_names.index(a) for a in self.model.desc.sway_names]

    def _stage_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The scaled states' bounds at the inner Radau stages: the sway limit's, else none."""
        n = self.model.n
        lo, hi = np.full((2 * n, (_DEGREE - 1) * self.E), -np.inf), np.full((2 * n, (_DEGREE - 1) * self.E), np.inf)
        for i in self._sway_rows():
            lo[i], hi[i] = -self.sway / self.scale[i], self.sway / self.scale[i]
        return lo, hi

    def _initial_inputs(self) -> np.ndarray:
        """Every input half on towards its axis's target, then half back; the hoist towards the new length."""
        model, N = self.model, self.N
        mid, half = self._inputs()
        out = np.zeros((model.m, N))
        first = np.arange(N) < N / 2
        axis = {v: k for k, v in _TRAVEL_INPUT.items()}
        for j, name in enumerate(model.input_names):
            c = "l" if name in _HOIST_INPUTS else axis[name]
            i = model.state_names.index(c)
            toward = np.sign(self.z1[i] - self.z0[i]) * (-1.0 if c == "l" else 1.0)  # a pull shortens the rope
            lo, hi = self.rng[name]
            u = self.hold[j] + 0.5 * toward * np.where(first, hi - self.hold[j], self.hold[j] - lo)
            out[j] = (u - mid[j]) / half[j]
        return out

    # ------------------------------------------------------------------ the solve
    def solve(self) -> MemberMove:
        import casadi as ca

        model, n, m, N, E, k = self.model, self.model.n, self.model.m, self.N, self.E, self.elements
        desc = model.desc
        tau_c = np.array(ca.collocation_points(_DEGREE, "radau"))
        element = self._element(tau_c)
        mid, half = self._inputs()
        # the variables: tau = T / T_r, the element boundaries X (every k-th a control node), the inner
        # stages C (element by element), the inputs U
        tv = ca.MX.sym("tau")
        X = ca.MX.sym("X", 2 * n, E + 1)
        C = ca.MX.sym("C", 2 * n, (_DEGREE - 1) * E)
        U = ca.MX.sym("U", m, N)
        Ue = ca.kron(U, ca.DM.ones(1, k)) if k > 1 else U  # each input held over its elements
        w = ca.vertcat(tv, ca.vec(X), ca.vec(C), ca.vec(U))
        lo_X, hi_X = self._bounds()
        lo_C, hi_C = self._stage_bounds()
        lbw = np.concatenate([[0.05], lo_X.ravel("F"), lo_C.ravel("F"), np.full(U.numel(), -1.0)])
        ubw = np.concatenate([[20.0], hi_X.ravel("F"), hi_C.ravel("F"), np.full(U.numel(), 1.0)])
        g = [ca.vec(element(X[:, :E], C, X[:, 1:], Ue, ca.repmat(tv, 1, E)))]
        lbg, ubg = [np.zeros(g[0].numel())], [np.zeros(g[0].numel())]
        if self.fns.tension_names:
            zh, uh = ca.SX.sym("zh", 2 * n), ca.SX.sym("uh", m)
            weight = np.array([_carried_weight(model, line) for line in self.fns.tension_names])
            taut = ca.Function(
                "taut", [zh, uh], [self.fns.tension(self.z0 + self.scale * zh, mid + half * uh) / weight]
            )
            # each line's tension at both ends of every interval, under the interval's input
            for ends in (X[:, 0:E:k], X[:, k::k]):
                g.append(ca.vec(taut.map(N)(ends, U)))
                lbg.append(np.full(g[-1].numel(), TENSION_FLOOR))
                ubg.append(np.full(g[-1].numel(), np.inf))
        if self.accel is not None:
            zh, uh = ca.SX.sym("zh", 2 * n), ca.SX.sym("uh", m)
            rows = [n + model.state_names.index(c) for c in self.end if c != "l"]
            qdd = self.fns.rhs(self.z0 + self.scale * zh, mid + half * uh)[rows]
            acc = ca.Function("travel_acceleration", [zh, uh], [qdd / self.accel])
            # each element's start under its own input (the right side of a switch), then its stages (the
            # last one the element's end: the left side of the next switch)
            stages = ca.horzcat(*[C[:, j :: _DEGREE - 1] for j in range(_DEGREE - 1)], X[:, 1:])
            starts = ca.vec(acc.map(E)(X[:, :E], Ue))
            g.append(ca.vertcat(starts, ca.vec(acc.map(E * _DEGREE)(stages, ca.repmat(Ue, 1, _DEGREE)))))
            lbg.append(np.full(g[-1].numel(), -1.0))
            ubg.append(np.full(g[-1].numel(), 1.0))
        u_hold = ca.repmat(ca.DM((self.hold - mid) / half), 1, N)
        objective = tv + GENTLENESS * ca.sumsqr(U - u_hold) / U.numel()
        # the initial guess: a smooth move of every coordinate (a cubic in time), the inputs half on, then half back
        s_x = np.linspace(0.0, 1.0, E + 1)
        s_c = ((np.arange(E)[:, None] + tau_c[None, : _DEGREE - 1]) / E).ravel()
        w0 = np.concatenate(
            [
                [self.T0 / self.T_r],
                np.clip(self._guess(s_x), lo_X, hi_X).ravel("F"),
                self._guess(s_c).ravel("F"),
                self._initial_inputs().ravel("F"),
            ]
        )
        solver = ca.nlpsol(
            "member_time_optimal",
            "ipopt",
            {"x": w, "f": objective, "g": ca.vertcat(*g)},
            {"print_time": False, "show_eval_warnings": False, "ipopt": dict(_IPOPT)},
        )
        said = io.StringIO()
        with ctrl_c_seen() as ctrl_c, contextlib.redirect_stderr(said):  # CasADi writes through sys.stderr
            sol = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
        if ctrl_c:  # CasADi turns Ctrl-C into a failed solve: it was the user's stop
            raise KeyboardInterrupt
        sys.stderr.write(said.getvalue())
        stats = solver.stats()
        if not stats.get("success", False):
            raise SimulationError(
                f"time-optimal move of {desc.name or desc.type} to {_checks.show(self.end)} did not converge "
                f"(IPOPT: {stats.get('return_status', 'failed')})"
            )
        wv = np.asarray(sol["x"], dtype=float).ravel()
        T = float(wv[0]) * self.T_r
        Xv = wv[1 : 1 + X.numel()].reshape(2 * n, E + 1, order="F")[:, ::k]
        Uv = wv[w.numel() - U.numel() :].reshape(m, N, order="F")
        return MemberMove(
            T=T,
            input_names=model.input_names,
            inputs=mid[:, None] + half[:, None] * Uv,
            hold=self.hold,
            state_names=model.state_names,
            states=self.z0[:, None] + self.scale[:, None] * Xv,
            target=dict(self.end),
            limits=dict(self.rng),
            elements=k,
            solver={"status": stats.get("return_status"), "iterations": int(stats.get("iter_count", -1))},
            sway_limit=self.sway,
            accel_limit=self.accel,
        )

    def _guess(self, s: np.ndarray) -> np.ndarray:
        """The scaled states of a smooth move (a cubic in time) from the start to the end over T0, at ``s T0``."""
        n = self.model.n
        out = np.zeros((2 * n, s.size))
        for i in range(n):
            delta = self.z1[i] - self.z0[i]
            out[i] = delta * (3 * s**2 - 2 * s**3) / self.scale[i]
            out[n + i] = delta * 6 * s * (1 - s) / (self.T0 * self.scale[n + i])
        return out


def _derivative_matrix(tau: np.ndarray) -> np.ndarray:
    """``D[r, i]``: the derivative at stage ``r`` of the Lagrange basis polynomial of point ``i`` on
    the points ``(0, *tau)`` of an element of unit length."""
    pts = np.concatenate([[0.0], tau])
    D = np.zeros((len(tau), len(pts)))
    for i in range(len(pts)):
        others = np.delete(pts, i)
        basis = np.poly1d(others, r=True) / np.prod(pts[i] - others)
        D[:, i] = basis.deriv()(tau)
    return D


def _drive_acceleration(model: MemberModel, coordinate: str, rng: dict, hold: np.ndarray) -> float:
    """The acceleration an axis's drive gives what it moves, from rest [m/s^2]."""
    if coordinate == "l":
        k = next(j for j, nm in enumerate(model.input_names) if nm in _HOIST_INPUTS)
        lo, hi = rng[model.input_names[k]]
        F = min(hi - hold[k], hold[k] - lo)
        if model.input_names[k] == "tau_h":
            F /= model.desc.values["R_d"]
    else:
        F = rng[_TRAVEL_INPUT[coordinate]][1]
    return F / _moved_mass(model, coordinate)


def _carried_weight(model: MemberModel, line: str) -> float:
    """The weight a line carries at rest [N]: the rope the hook and the payload, the rigging the payload."""
    v = model.desc.values
    mass = v["m_p"] if line == "rigging" else model.desc.suspended_mass()
    return mass * v["g"]


def _rigid_time(model: MemberModel, coordinate: str, d: float, rng: dict, hold: np.ndarray) -> float:
    r"""The rigid move of one axis over ``d`` [s]: :math:`2\sqrt{d/a}` for the drive's acceleration
    :math:`a = F/m`, plus ``d`` over the speed :math:`F/c` at which its friction :math:`c` takes the
    whole force (no term without friction)."""
    a = _drive_acceleration(model, coordinate, rng, hold)
    m, c = _moved_mass(model, coordinate), _friction(model, coordinate)
    return 2.0 * math.sqrt(d / a) + (d * c / (a * m) if c > 0 else 0.0)
