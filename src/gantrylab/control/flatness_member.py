r"""Flatness feed-forward for the point-mass members of the crane family: the load's position is a flat output.

**Which members.**  A load that is a point mass on a massless line (a rope, or
a massless rod: ``payload.type = "point"``, with or without a hook at the same
point, no rigging) with a moving hoist and every travel axis of its type moving
(planar: the trolley; overhead: the bridge and the trolley).  Its inputs are
then as many as the load's coordinates in the crane's space (``F_x`` and the
hoist in the plane; ``F_x, F_y`` and the hoist overhead), and the load's
position :math:`Y` is a flat output: every coordinate, speed and input follows
from :math:`Y` and its first four derivatives.  Refused with an
:class:`~gantrylab.errors.OptionError` that says why: a rigid payload or a rod
pendulum with inertia (the swing has inertia of its own), a double pendulum
(the hook's mass swings on its own), a fixed rope (with one input per travel
axis, the sway's dynamics are not determined by the load's path; the
single-input cart-pendulum is not flat), a locked travel axis, and a viscous
torque on the rope's swing (it makes the rope's angle an ODE of its own).

**The inverse, from the model's own expressions.**  Nothing is typed twice: the
load's position :math:`P(q)` is the member's geometry
(:func:`gantrylab.model.family.build.geometry`), the mass matrix :math:`M(q)`
and the forcing :math:`f(q, \dot q, u)` the member's equations
(:func:`~gantrylab.model.family.build.member_system`), each translated into
CasADi by :func:`~gantrylab.control.optimal_member.casadi_expression`.  With
:math:`q = (q_a, q_s)` (the travel coordinates and the rope's length, then the
sway angles) and :math:`J_a = \partial P/\partial q_a`, the sway rows of
:math:`M\ddot q - f` at rest speeds with :math:`\ddot q_a = J_a^{-1} A`,
:math:`\ddot q_s = 0`,

.. math::

    R_s(q, A) = \big[M(q)\,\ddot q^* - f(q, 0, 0)\big]_s,

say where the load accelerating at :math:`A` hangs.  For a point mass on a
massless line the sway rows of the model depend on the motion only through
the load's acceleration :math:`\ddot P = J\ddot q + \dot J\dot q`, so that
:math:`R_s(q, \ddot P)` *is* the sway rows; this is checked on the model at
random states when the inverse is built (it fails for every member refused
above).  The coordinates along the move solve

.. math::

    G(q; Y, \ddot Y) = \begin{bmatrix} P(q) - Y \\ R_s(q, \ddot Y) \end{bmatrix} = 0

by Newton's method from the rest; the speeds and accelerations follow from its
first and second total time derivatives (CasADi's forward derivatives), each
affine in the highest one with the matrix :math:`\partial G/\partial q`:
:math:`\dot q` needs :math:`Y^{(3)}`, :math:`\ddot q` needs :math:`Y^{(4)}`.
The inputs then solve the actuated rows,
:math:`B_a(q)\,u = [M(q)\,\ddot q - f(q, \dot q, 0)]_a` (:math:`B` the
forcing's Jacobian in the inputs); the sway rows, which hold no input, are met
to round-off (checked).

**The trajectory.**  The load goes in a straight line from its rest at the
start to its rest at the target (the travel positions and the rope's final
length), :math:`Y(t) = Y_0 + (Y_1 - Y_0)\,P(t/T)` with :math:`P` the
rest-to-rest polynomial of :func:`gantrylab.control.flatness.rest_to_rest_polynomial`
(``smoothness`` :math:`r` zero derivatives at both ends; :math:`r \ge 4` gives
inputs continuous at both ends).  The duration :math:`T` is, unless given, the
shortest whose inputs stay within the member's ranges
(:func:`~gantrylab.control.optimal_member.member_limits`, the task's force
limit on the travel forces) and whose travel speeds within the task's speed
limit, on :data:`DURATION_SAMPLES` samples of the move, as
:func:`gantrylab.control.scaling.flatness` chooses the paper crane's (Brent's
method on the peak's ratio to its limit).  Along the move the rope must stay
taut and within its range (refused otherwise).

**The controller.**  The reference is held as Chebyshev interpolants on
:math:`[0, T]` (the degree doubled until the coefficients' tail falls below
:data:`CHEBYSHEV_TAIL` of the largest), so that evaluating it costs no Newton
solve.  Continuous (``Ts`` None), the output is :math:`u^*(t)`; sampled, it is
the mean of :math:`u^*` over the sample :math:`[t_k, t_k + T_s)` (the
interpolant's exact integral), which keeps every sample's impulse and leaves an
error of order :math:`T_s^2` where the value at :math:`t_k` would leave one of
order :math:`T_s`.  From :math:`T` on, the inputs that hold the rest at the
target.  :meth:`MemberFlatness.schedule` gives the same means as the
piecewise-constant profiles :func:`gantrylab.sim.member.simulate_member` takes.
Exact for the model it was built from; a plant whose values differ leaves
residual sway no feed-forward removes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import Chebyshev

from gantrylab import _checks
from gantrylab.control.base import Controller
from gantrylab.control.flatness import rest_to_rest_polynomial
from gantrylab.control.optimal_member import (
    _checked_limits,
    _member,
    _member_casadi,
    _rope,
    _target,
    casadi_expression,
)
from gantrylab.control.task import Task
from gantrylab.errors import OptionError
from gantrylab.model.family.build import geometry
from gantrylab.model.family.description import CraneDescription
from gantrylab.model.family.linear import equilibrium
from gantrylab.model.family.numeric import MemberModel

__all__ = [
    "flat_refusal",
    "FlatInverse",
    "flat_inverse",
    "MemberFlatness",
    "member_flatness",
    "DURATION_SAMPLES",
    "CHEBYSHEV_TAIL",
    "STRUCTURE_TOLERANCE",
]

#: Samples of the move on which the duration search checks the inputs' and the speeds' peaks.
DURATION_SAMPLES = 401
#: The Chebyshev interpolants' last coefficients must fall below this fraction of the largest.
CHEBYSHEV_TAIL = 1e-11
#: The largest mismatch (relative to the load's weight times the rope's length) between the model's
#: sway rows and their value from the load's acceleration at a random state: beyond it, not a point load.
STRUCTURE_TOLERANCE = 1e-9

_NEWTON_STEPS = 60
_NEWTON_TOL = 1e-13  # on the Newton step, in metres and radians
_MAX_DEGREE = 2048


# --------------------------------------------------------------------------- which members
def flat_refusal(crane: MemberModel | CraneDescription, friction: bool = True) -> str | None:
    """Why the load's position of ``crane`` is not a flat output this module can use, or None if it is.

    Decided from the description alone (no equations are derived); :func:`flat_inverse`
    checks the equations as well.

    Parameters
    ----------
    crane : MemberModel or CraneDescription
        The member (a model's own friction setting is used).
    friction : bool, default True
        With a description: whether its friction is part of the model.

    Returns
    -------
    str or None
        The reason in one sentence, naming the field.
    """
    if isinstance(crane, MemberModel):
        desc, friction = crane.desc, crane.friction
    elif isinstance(crane, CraneDescription) and crane.type != "paper":
        desc = crane
    else:
        raise OptionError(
            f"crane = {_checks.show(crane)} is invalid; allowed: a member of the crane family (a MemberModel or its "
            "CraneDescription)"
        )
    name = desc.name or f"this {desc.type} crane"
    if desc.rigid:
        return (
            f"{name} carries a rigid payload (payload.type = 'rigid', inertia {_inertia(desc)}): the swing has "
            "inertia of its own and the load's position is not a flat output; allowed: a point load "
            "(payload.type = 'point') on a rope"
        )
    if desc.double:
        return (
            f"{name} is a double pendulum (a hook of {desc.values['m_h']:g} kg and a payload on its rigging): the "
            "hook swings on its own and the load's position is not a flat output; allowed: a point load on a "
            "single rope"
        )
    if not desc.hoisted:
        return (
            f"{name} has a fixed rope (crane.moving has no 'hoist'): with one input per travel axis the load's "
            "position is not a flat output (the single-input cart-pendulum is not flat); allowed: a member with a "
            "moving hoist (the paper-type crane's linear flatness is gantrylab.control.flatness)"
        )
    travel = {"planar": ("trolley",), "overhead": ("bridge", "trolley")}[desc.type]
    locked = [j for j in travel if j not in desc.moving]
    if locked:
        return (
            f"{name} has its {', '.join(locked)} locked (crane.moving = {list(desc.moving)}): fewer inputs than the "
            f"load's coordinates; allowed: every travel axis moving ({', '.join(travel)}) and the hoist"
        )
    if friction and desc.values["b_1"] != 0.0:
        return (
            f"{name} has a viscous torque on the rope's swing (rope.friction = {desc.values['b_1']:g} N*m*s/rad): "
            "the rope's angle follows an ODE of its own and the load's position is not a flat output; allowed: "
            "rope.friction = 0 (or the model without friction, member_model(desc, friction=False))"
        )
    return None


def _inertia(desc) -> str:
    v = desc.values
    if "I_p" in v:
        return f"{v['I_p']:g} kg*m^2"
    return f"({v['Ixx_p']:g}, {v['Iyy_p']:g}, {v['Izz_p']:g}) kg*m^2"


# --------------------------------------------------------------------------- the inverse
@dataclass(frozen=True)
class FlatInverse:
    """The map from the load's position and its derivatives to the member's state and inputs.

    Built by :func:`flat_inverse` (which refuses the members it does not hold for).

    Attributes
    ----------
    model : MemberModel
        The member.
    components : tuple of int
        The axes of the load's position that are the flat output (planar: along
        the travel and up; overhead: x, y and up).
    """

    model: MemberModel
    components: tuple[int, ...]
    _position: object  # casadi Function q -> P(q) (flat components)
    _newton: object  # casadi Function (q, Y, A) -> (G, dG/dq)
    _speed: object  # (q, Yd, A, Y3) -> qd
    _accel: object  # (q, qd, Yd, A, Y3, Y4) -> qdd
    _inputs: object  # (q, qd, qdd) -> (u, sway rows' residual)
    _sway_rows: object  # (q, A) -> R_s
    _model_sway: object  # (q, qd, qdd) -> the model's sway rows, and the load's acceleration

    @property
    def m(self) -> int:
        """The number of inputs (and of the flat output's components)."""
        return self.model.m

    def position(self, q) -> np.ndarray:
        """The flat output, the load's position, at coordinates ``q`` (shape (n,)) [m]."""
        return np.asarray(self._position(np.asarray(q, dtype=float)), dtype=float).ravel()

    def coordinates(self, Y: np.ndarray, A: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """The coordinates (shape (n, K)) where the load is at ``Y`` accelerating at ``A`` (each (m, K)).

        Newton's method from ``q0`` (shape (n,) or (n, K)).

        Raises
        ------
        OptionError
            If it does not converge (a load accelerating beyond the hanging branch).
        """
        n, K = self.model.n, Y.shape[1]
        q = np.array(np.broadcast_to(np.asarray(q0, dtype=float).reshape(n, -1), (n, K)))
        fn = self._newton.map(K)
        for _ in range(_NEWTON_STEPS):
            G, dG = fn(q, Y, A)
            G = np.asarray(G, dtype=float)
            dG = np.asarray(dG, dtype=float).reshape(n, K, n).transpose(1, 0, 2)
            step = np.linalg.solve(dG, G.T[:, :, None])[:, :, 0].T
            q -= step
            if np.max(np.abs(step)) < _NEWTON_TOL * max(1.0, float(np.max(np.abs(q)))):
                return q
        raise OptionError(
            "the load's path asks for a sway the rope cannot hang at (Newton's method did not converge); "
            "allowed: a longer duration"
        )

    def state_and_inputs(self, Y, Yd, A, Y3, Y4, q0) -> tuple[np.ndarray, np.ndarray, float]:
        """The states (2n, K), the inputs (m, K) and the sway rows' largest residual of the load's path.

        ``Y, Yd, A, Y3, Y4``: the load's position and its first four derivatives, each (m, K).
        """
        K = Y.shape[1]
        q = self.coordinates(Y, A, q0)
        qd = np.asarray(self._speed.map(K)(q, Yd, A, Y3), dtype=float)
        qdd = np.asarray(self._accel.map(K)(q, qd, Yd, A, Y3, Y4), dtype=float)
        u, res = self._inputs.map(K)(q, qd, qdd)
        return np.vstack([q, qd]), np.asarray(u, dtype=float), float(np.max(np.abs(np.asarray(res, dtype=float))))

    def structure_error(self, samples: int = 8, seed: int = 0) -> float:
        """The largest mismatch of the model's sway rows and their value from the load's acceleration.

        At random states near the rest (sway within 0.4 rad, the rope within its
        range), relative to the load's weight times the rope's length: round-off
        for a point load on a massless line.
        """
        model, n = self.model, self.model.n
        rng = np.random.default_rng(seed)
        z_rest = model.state()
        lo, hi = model.desc.rope_range
        il = model.state_names.index("l")
        scale = model.desc.suspended_mass() * model.desc.values["g"] * hi
        worst = 0.0
        for _ in range(samples):
            q = z_rest[:n] + rng.uniform(-0.4, 0.4, n)
            q[il] = rng.uniform(lo, hi)
            qd, qdd = rng.normal(0.0, 1.0, n), rng.normal(0.0, 3.0, n)
            rows, acc = self._model_sway(q, qd, qdd)
            fit = self._sway_rows(q, acc)
            worst = max(worst, float(np.max(np.abs(np.asarray(rows) - np.asarray(fit)))) / scale)
        return worst


def flat_inverse(model: MemberModel) -> FlatInverse:
    """The flat inverse of a point-mass member (see the module notes).

    Parameters
    ----------
    model : MemberModel
        A member with a point load on a rope, a moving hoist and every travel axis moving.

    Returns
    -------
    FlatInverse

    Raises
    ------
    OptionError
        For a member whose load position is not a flat output (the reason in words), or
        one whose sway rows do not depend on the load's acceleration alone.
    """
    import casadi as ca

    model = _member(model)
    why = flat_refusal(model)
    if why is not None:
        raise OptionError(why)
    desc, s = model.desc, model.system
    n, m = model.n, model.m
    fns = _member_casadi(model)
    geo = geometry(desc)
    components = (0, geo.up) if desc.type == "planar" else (0, 1, 2)
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    Y, Yd, A = ca.SX.sym("Y", m), ca.SX.sym("Yd", m), ca.SX.sym("A", m)
    Y3, Y4 = ca.SX.sym("Y3", m), ca.SX.sym("Y4", m)
    env: dict = {sym: float(v) for sym, v in zip(s.parameters, model.p)}
    env.update({sym: q[i] for i, sym in enumerate(s.plain_symbols["q"])})
    memo: dict = {}
    P = ca.vertcat(*[casadi_expression(s.to_plain(geo.payload[k]), env, memo) for k in components])
    J = ca.jacobian(P, q)
    zero_u = ca.DM.zeros(max(m, 1))
    # the sway rows at rest speeds, the actuated coordinates accelerating so that the load does at A
    qdd_star = ca.vertcat(ca.solve(J[:, :m], A), ca.DM.zeros(n - m))
    rows = ca.mtimes(fns.mass(q), qdd_star) - fns.forcing(ca.vertcat(q, ca.DM.zeros(n)), zero_u)
    R_s = rows[m:]
    sway_rows = ca.Function("sway_rows", [q, A], [R_s])
    # the model's own sway rows at any motion, and the load's acceleration there
    full = ca.mtimes(fns.mass(q), qdd) - fns.forcing(ca.vertcat(q, qd), zero_u)
    acc = ca.mtimes(J, qdd) + ca.mtimes(ca.jacobian(ca.mtimes(J, qd), q), qd)
    model_sway = ca.Function("model_sway", [q, qd, qdd], [full[m:], acc])
    G = ca.vertcat(P - Y, R_s)
    dG = ca.jacobian(G, q)
    newton = ca.Function("flat_newton", [q, Y, A], [G, dG])

    def total(e):  # the total time derivative along the load's path
        x = ca.vertcat(q, qd, Y, Yd, A, Y3)
        return ca.jtimes(e, x, ca.vertcat(qd, qdd, Yd, A, Y3, Y4))

    G1 = total(G)  # affine in qd with the matrix dG
    speed = -ca.solve(dG, ca.substitute(G1, qd, ca.DM.zeros(n)))
    G2 = total(G1)  # affine in qdd with the matrix dG
    accel = -ca.solve(dG, ca.substitute(G2, qdd, ca.DM.zeros(n)))
    speed_fn = ca.Function("flat_speed", [q, Yd, A, Y3], [speed])
    accel_fn = ca.Function("flat_accel", [q, qd, Yd, A, Y3, Y4], [accel])
    # the inputs: B u = M qdd - f(q, qd, 0) on the actuated rows; the sway rows hold no input
    u_sym = ca.SX.sym("u", m)
    B = ca.jacobian(fns.forcing(ca.vertcat(q, qd), u_sym), u_sym)
    need = ca.mtimes(fns.mass(q), qdd) - fns.forcing(ca.vertcat(q, qd), zero_u)
    u = ca.solve(B[:m, :], need[:m])
    residual = need[m:] - ca.mtimes(B[m:, :], u)
    inputs = ca.Function("flat_inputs", [q, qd, qdd], [u, residual])
    out = FlatInverse(
        model, components, ca.Function("load", [q], [P]), newton, speed_fn, accel_fn, inputs, sway_rows, model_sway
    )
    worst = out.structure_error()
    if not worst < STRUCTURE_TOLERANCE:
        raise OptionError(
            f"the sway equations of {desc.name or s.name} depend on more than the load's acceleration (mismatch "
            f"{worst:.3g} of m g l; allowed: < {STRUCTURE_TOLERANCE:g}): its load's position is not a flat output"
        )
    return out


# --------------------------------------------------------------------------- the move
class MemberFlatness(Controller):
    r"""The flatness feed-forward of a point-mass member's rest-to-rest move (module notes).

    Built by :func:`member_flatness`.  Its output is the array of the member's
    inputs in ``model.input_names``' order: :math:`u^*(t)` (continuous) or its
    mean over the sample (``Ts`` given), the hold from ``move_time`` on.

    Attributes
    ----------
    model : MemberModel
        The member the feed-forward is exact for.
    inverse : FlatInverse
        Its flat inverse.
    move_time : float
        The duration :math:`T` [s].
    target : dict
        The end position of each travel coordinate and the rope's length [m].
    limits : dict
        Each input's range ``(low, high)`` the duration respects.
    speed_limit : float or None
        The travel speeds' limit [m/s] the duration respects.
    peak : float
        The largest ratio of an input's departure from its hold to its range's side
        (or of a travel speed to its limit) along the move: at most 1 for the
        shortest duration.
    smoothness : int
        Zero derivatives of the load's path at both ends.
    degree : int
        The Chebyshev interpolants' degree.
    sway_residual : float
        The largest residual of the sway rows along the reference [N m] (round-off).
    Ts : float or None
        The sample period [s]; None: continuous.
    """

    state_names = ()

    def __init__(self, inverse: FlatInverse, target, Y0, Y1, T, smoothness, limits, speed_limit, Ts) -> None:
        model = inverse.model
        self.inverse = inverse
        self.model, self.target, self.limits, self.speed_limit = model, dict(target), dict(limits), speed_limit
        self.move_time, self.smoothness, self.Ts = float(T), int(smoothness), Ts
        self._Y0, self._Y1 = np.asarray(Y0, dtype=float), np.asarray(Y1, dtype=float)
        # the inputs that hold the rests: the model's, at the path's ends
        ends = _solve(inverse, self._Y0, self._Y1, T, smoothness, np.array([0.0, T]))[1]
        self._start_hold, self.hold = ends[:, 0].copy(), ends[:, 1].copy()
        self._z_end = _end_state(model, target)
        z, u, res, deg = _interpolate(inverse, self._Y0, self._Y1, T, smoothness)
        self.degree, self.sway_residual = deg, res
        # each family's coefficients as the columns of one array: one chebval evaluates them all
        self._cz = np.array([c.coef for c in z]).T
        self._cu = np.array([c.coef for c in u]).T
        self._cU = np.array([c.integ(lbnd=0.0).coef for c in u]).T
        z_ref, u_ref = self.reference(np.linspace(0.0, T, DURATION_SAMPLES))
        self.peak = _peak(model, z_ref, u_ref, self.limits, speed_limit)

    def reference(self, t):
        """``(z*, u*)`` at time(s) ``t``: shapes (2n,) and (m,), or (2n, K) and (m, K); the rests outside [0, T]."""
        t = np.asarray(t, dtype=float)
        tt = np.atleast_1d(t)
        z, u = self._series(self._cz, tt), self._series(self._cu, tt)
        before, after = tt <= 0.0, tt >= self.move_time
        z[:, before], u[:, before] = self.model.state()[:, None], self._start_hold[:, None]
        z[:, after], u[:, after] = self._z_end[:, None], self.hold[:, None]
        return (z[:, 0], u[:, 0]) if t.ndim == 0 else (z, u)

    def _series(self, coef: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The interpolants with coefficients ``coef`` (one column each) at times ``t`` in [0, T] (clipped): (k, K)."""
        x = np.clip(2.0 * np.asarray(t, dtype=float) / self.move_time - 1.0, -1.0, 1.0)
        # T_k(x) = cos(k arccos x): one matrix product, where Clenshaw's recurrence loops over the degree
        basis = np.cos(np.multiply.outer(np.arccos(x), np.arange(coef.shape[0])))
        return (basis @ coef).T

    def mean_input(self, t0: float, t1: float) -> np.ndarray:
        """The mean of :math:`u^*` over ``[t0, t1]`` (the hold beyond T, the start's hold before 0)."""
        T = self.move_time
        ends = self._series(self._cU, np.array([t0, t1]))
        inside = ends[:, 1] - ends[:, 0]
        total = inside + self.hold * max(t1 - max(t0, T), 0.0) + self._start_hold * max(min(t1, 0.0) - t0, 0.0)
        return total / (t1 - t0)

    def output(self, t, z, s):
        """The inputs at time ``t``: :math:`u^*(t)`, or its mean over the sample when sampled."""
        if self.Ts is not None:
            return self.mean_input(t, t + self.Ts)
        if t <= 0.0:
            return self._start_hold.copy()
        if t >= self.move_time:
            return self.hold.copy()
        return self._series(self._cu, np.array([t]))[:, 0]

    def breakpoints(self):
        """The end of the move (the inputs' derivatives may jump there)."""
        return (self.move_time,)

    def schedule(self, dt: float) -> dict[str, tuple[tuple[float, ...], tuple[float, ...]]]:
        """``{input: (times, values)}``: each input's mean over each step of ``dt`` [s] up to T, then the hold.

        Each pair is what :class:`gantrylab.sim.member.Profile` takes.
        """
        dt = _checks.positive("dt", dt, unit="s", high=self.move_time, words=_checks.RANGE)
        k = math.ceil(self.move_time / dt - 1e-9)
        edges = np.minimum(np.arange(k + 1) * dt, self.move_time)
        means = np.array([self.mean_input(a, b) for a, b in zip(edges[:-1], edges[1:])]).T
        times = tuple(float(t) for t in edges)
        return {
            name: (times, (*map(float, means[j]), float(self.hold[j]))) for j, name in enumerate(self.model.input_names)
        }

    def signals(self, t, Z, S):
        """The reference ``NAME_ref`` of every state entry and the feed-forward ``NAME_ff`` of every input."""
        z, u = self.reference(np.asarray(t, dtype=float))
        units = self.model.desc.units()
        out = {f"{k}_ref": (z[i], units[k]) for i, k in enumerate(self.model.state_names)}
        out.update({f"{k}_ff": (u[j], units[k]) for j, k in enumerate(self.model.input_names)})
        return out


def _end_state(model: MemberModel, target: Mapping[str, float]) -> np.ndarray:
    z = model.state()
    for c, v in target.items():
        z[model.state_names.index(c)] = v
    return z


def _path(Y0, Y1, T, smoothness, t):
    """The load's position and its first four time derivatives at ``t``, each (m, K)."""
    P = rest_to_rest_polynomial(smoothness)
    s = np.clip(np.asarray(t, dtype=float) / T, 0.0, 1.0)
    d = (Y1 - Y0)[:, None]
    out = [Y0[:, None] + d * P(s)[None, :]]
    for k in range(1, 5):
        out.append(d * (P.deriv(k)(s) / T**k)[None, :])
    return out


def _solve(inverse: FlatInverse, Y0, Y1, T, smoothness, t):
    """The reference's states, inputs and sway residual at times ``t`` of a move of duration T."""
    Y, Yd, A, Y3, Y4 = _path(Y0, Y1, T, smoothness, t)
    q0 = inverse.model.state()[: inverse.model.n]
    return inverse.state_and_inputs(Y, Yd, A, Y3, Y4, q0)


def _interpolate(inverse: FlatInverse, Y0, Y1, T, smoothness):
    """Chebyshev interpolants of the states and inputs on [0, T], the degree doubled until converged."""
    deg = 32
    while True:
        k = np.arange(deg + 1)
        t = T * (1.0 - np.cos(np.pi * (k + 0.5) / (deg + 1))) / 2.0  # Chebyshev points of the first kind
        z, u, res = _solve(inverse, Y0, Y1, T, smoothness, t)
        rows = np.vstack([z, u])
        series = [Chebyshev.fit(t, row, deg, domain=[0.0, T]) for row in rows]
        tail = max(float(np.max(np.abs(c.coef[-4:]))) / max(float(np.max(np.abs(c.coef))), 1e-300) for c in series)
        if tail < CHEBYSHEV_TAIL or deg >= _MAX_DEGREE:
            break
        deg *= 2
    if not tail < CHEBYSHEV_TAIL:
        raise OptionError(
            f"the reference of duration {T:g} s did not converge on {_MAX_DEGREE + 1} Chebyshev points "
            f"(tail {tail:.3g}); allowed: a longer duration"
        )
    n2 = z.shape[0]
    return series[:n2], series[n2:], res, deg


def _peak(model: MemberModel, z: np.ndarray, u: np.ndarray, limits: dict, speed_limit: float | None) -> float:
    """The largest ratio of an input's departure from its hold to its range's side, or of a speed to its limit."""
    hold = equilibrium(model)[1]
    worst = 0.0
    for j, name in enumerate(model.input_names):
        lo, hi = limits[name]
        dev = u[j] - hold[j]
        up, down = hi - hold[j], hold[j] - lo
        worst = max(worst, float(np.max(np.maximum(dev / up, -dev / down))))
    if speed_limit is not None:
        for c in ("x", "y"):
            if c in model.desc.coordinates:
                v = z[model.n + model.state_names.index(c)]
                worst = max(worst, float(np.max(np.abs(v))) / speed_limit)
    return worst


def _check_path(model: MemberModel, T: float, z: np.ndarray, u: np.ndarray) -> None:
    """Refuse a reference whose rope goes slack or leaves its range."""
    lo, hi = model.desc.rope_range
    l_ = z[model.state_names.index("l")]
    if np.min(l_) < lo - 1e-12 or np.max(l_) > hi + 1e-12:
        raise OptionError(
            f"the reference's rope leaves [rope.min, rope.max] = [{lo:g}, {hi:g}] m (from {np.min(l_):.6g} to "
            f"{np.max(l_):.6g} m) in {T:g} s; allowed: a rope length farther from the range's ends"
        )
    tension = np.array([model.tension(z[:, k], u[:, k])[0] for k in range(z.shape[1])])
    if np.min(tension) <= 0.0:
        raise OptionError(
            f"the reference's rope goes slack (tension {np.min(tension):.4g} N) in {T:g} s: the load would fall "
            "faster than gravity; allowed: a longer duration"
        )


def member_flatness(
    model: MemberModel,
    target: Mapping[str, float] | None = None,
    *,
    task: Task | None = None,
    rope: float | None = None,
    limits: Mapping[str, float | tuple[float, float]] | None = None,
    duration: float | None = None,
    smoothness: int = 4,
    Ts: float | None = None,
    tol: float = 1e-6,
) -> MemberFlatness:
    """The flatness feed-forward of a rest-to-rest move of a point-mass member (see the module notes).

    Parameters
    ----------
    model : MemberModel
        A point load on a rope, with a moving hoist and every travel axis moving.
    target : mapping of str to float, optional
        End position of each travel coordinate [m], as for
        :func:`~gantrylab.control.optimal_member.member_time_optimal`; default:
        the task's distance along the first travel axis.
    task : Task, optional
        Its ``force_limit`` bounds each travel force, its ``speed_limit`` each
        travel speed; a target, if given, lies at its distance.
    rope : float, optional
        The rope's length at the end [m], within ``[rope.min, rope.max]``; default: the initial one.
    limits : mapping, optional
        Ranges replacing :func:`~gantrylab.control.optimal_member.member_limits`'s
        (as for ``member_time_optimal``).
    duration : float, optional
        :math:`T` [s], > 0; default: the shortest within the limits (module notes).
    smoothness : int, default 4
        Zero derivatives of the load's path at both ends, 3..8 (4: inputs continuous).
    Ts : float, optional
        The sample period [s], > 0: the output is the mean of the feed-forward over each
        sample; default None: continuous.
    tol : float, default 1e-6
        The duration search's tolerance [s], > 0.

    Returns
    -------
    MemberFlatness

    Raises
    ------
    OptionError
        On a bad option (the field, the value and the allowed range), a member whose
        load position is not a flat output (the reason), a move of nothing, or a
        reference whose rope would go slack or leave its range.
    """
    from scipy.optimize import brentq

    model = _member(model)
    why = flat_refusal(model)
    if why is not None:
        raise OptionError(why)
    desc = model.desc
    if task is not None and not isinstance(task, Task):
        raise OptionError(f"task = {_checks.show(task)} is invalid; allowed: a gantrylab.control.task.Task or None")
    rest_to_rest_polynomial(smoothness)  # validates it
    R = _checks.RANGE
    T_given = _checks.positive("duration", duration, unit="s", none=True, high=1e6, words=R)
    Ts = _checks.positive("Ts", Ts, unit="s", none=True, words=R)
    tol = _checks.positive("tol", tol, unit="s", words=R)
    end = dict(_target(model, target, task))
    end["l"] = _rope(desc, rope)
    z_start, z_end = model.state(), _end_state(model, end)
    if np.array_equal(z_start, z_end):
        raise OptionError(
            f"target = {_checks.show(target)} and rope = {_checks.show(rope)} make no move; allowed: a target away "
            "from the start or a new rope length"
        )
    rng = _checked_limits(model, limits, task)
    inverse = flat_inverse(model)  # the options checked, the equations translated
    speed = task.speed_limit if task is not None else None
    n = model.n
    Y0, Y1 = inverse.position(z_start[:n]), inverse.position(z_end[:n])
    grid = np.linspace(0.0, 1.0, DURATION_SAMPLES)

    def peak(T: float) -> float:
        try:
            z, u, _ = _solve(inverse, Y0, Y1, T, smoothness, grid * T)
        except OptionError:  # no hanging sway for so short a move
            return math.inf
        return _peak(model, z, u, rng, speed)

    if T_given is None:
        # from 1 s, doubled until within the limits, halved until not: a bracket for Brent's method
        hi = 1.0
        while peak(hi) > 1.0:
            hi *= 2.0
            if hi > 1e6:
                raise OptionError(
                    f"limits = {_checks.show(rng)} cannot hold the move (the peak never falls within them); "
                    "allowed: wider limits"
                )
        lo = hi / 2.0
        while peak(lo) <= 1.0:
            lo, hi = lo / 2.0, lo
            if lo < 1e-9:
                raise OptionError(
                    f"no shortest duration within limits = {_checks.show(rng)}: the move fits them in under 1 ns; "
                    "allowed: a move with limits that bind (or a duration)"
                )
        if math.isfinite(peak(lo)):
            T = brentq(lambda T: peak(T) - 1.0, lo, hi, xtol=tol / 4, rtol=1e-12)
        else:
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if peak(mid) > 1.0 else (lo, mid)
            T = hi
        while peak(T) > 1.0:  # never a duration beyond the limits
            T += tol / 4
    else:
        T = T_given
    out = MemberFlatness(inverse, end, Y0, Y1, T, smoothness, rng, speed, Ts)
    _check_path(model, T, *out.reference(np.linspace(0.0, T, DURATION_SAMPLES)))
    return out
