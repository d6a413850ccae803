r"""The time-optimal rest-to-rest move: the physical limit the other controllers are measured against.

Minimise the move time :math:`T` such that the nonlinear forced crane goes from
rest at :math:`x = 0` to rest at :math:`x = d` with no residual sway
(:math:`\theta = \dot\theta = \dot x = 0` at :math:`T`), the force within
:math:`|F| \le F_{max}` and the cart on the rail, :math:`x_{min} \le x \le x_{max}`.

Direct multiple shooting with CasADi and IPOPT: ``N`` intervals of equal
length :math:`T/N`, the force piecewise constant (a zero-order hold, as a
drive applies it), the dynamics integrated over each interval by ``substeps``
RK4 steps.  The right-hand side is the model's own mass matrix and forcing,
converted from the sympy expressions to CasADi (nothing retyped).
:func:`gantrylab.sim.verify.verify_move` checks a result by simulating its force
profile on the nonlinear model (adaptive DOP853, restarts at every switch).
"""

from __future__ import annotations

import contextlib
import io
import math
import sys
import warnings
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from gantrylab import _checks
from gantrylab._procs import ctrl_c_seen
from gantrylab.control.base import PiecewiseConstantForce
from gantrylab.errors import OptionError, SimulationError
from gantrylab.model.numeric import NumericModel

__all__ = ["TimeOptimalMove", "time_optimal_move"]


@dataclass(frozen=True)
class TimeOptimalMove:
    """A time-optimal rest-to-rest move.

    Attributes
    ----------
    d : float
        Distance [m].
    T : float
        Move time [s].
    force : ndarray
        Force on each of the N intervals [N].
    h : float
        Interval length T/N [s].
    states : ndarray, shape (4, N+1)
        The optimiser's states at the interval boundaries.
    verification : dict
        Empty, or :func:`gantrylab.sim.verify.verify_move` of the move (the nonlinear
        simulation of its force profile: final position error, residual sway, max ``|F|``).
    solver : dict
        IPOPT's status and iteration count.
    """

    d: float
    T: float
    force: np.ndarray
    h: float
    states: np.ndarray
    verification: dict = field(default_factory=dict)
    solver: dict = field(default_factory=dict)

    def controller(self) -> PiecewiseConstantForce:
        """The force profile as a controller (for :func:`gantrylab.simulate`): 0 after T."""
        return _profile(self.force, self.h)


def _profile(values: np.ndarray, h: float) -> PiecewiseConstantForce:
    """``values[k]`` on ``[k h, (k+1) h)``, then 0."""
    return PiecewiseConstantForce(tuple(h * np.arange(1, len(values) + 1)), (*values, 0.0))


def _casadi_rhs(model: NumericModel):
    import casadi as ca

    s = model.system
    ps = s.plain_symbols
    q, qd = ps["q"], ps["qd"]
    values = {sym: float(v) for sym, v in zip(s.parameters, model.p)}
    Mm = s.to_plain(s.mass_matrix).xreplace(values)
    f = s.to_plain(s.forcing).xreplace(values)
    args = [*q, *qd, *s.inputs]
    mods = [{"sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "sqrt": ca.sqrt, "exp": ca.exp}, "math"]
    Mf = sp.lambdify(args, list(Mm), modules=mods)
    ff = sp.lambdify(args, list(f), modules=mods)
    z = ca.SX.sym("z", 4)
    u = ca.SX.sym("u", 1)
    vals = [z[0], z[2], z[1], z[3], u[0]]
    Mz = ca.SX(2, 2)
    fz = ca.SX(2, 1)
    Mn = Mf(*vals)
    fn = ff(*vals)
    for i in range(2):
        fz[i] = fn[i]
        for j in range(2):
            Mz[i, j] = Mn[2 * i + j]
    qdd = ca.solve(Mz, fz)
    zdot = ca.vertcat(z[1], qdd[0], z[3], qdd[1])
    return ca.Function("crane_rhs", [z, u], [zdot])


def time_optimal_move(
    model: NumericModel,
    d: float,
    force_limit: float = 2.0,
    rail=(-0.1, None),
    N: int = 80,
    substeps: int = 4,
    verify: bool | None = None,
) -> TimeOptimalMove:
    """Solve the time-optimal rest-to-rest move of distance ``d`` (see the module notes).

    Parameters
    ----------
    model : NumericModel
        The forced crane (no spring, friction, force input).
    d : float
        Distance [m], > 0.
    force_limit : float
        ``|F|`` limit [N].
    rail : (float or None, float or None)
        Cart limits (low, high) [m]; ``None`` for none; default (-0.1, d + 0.1).
    N : int
        Control intervals.
    substeps : int
        RK4 steps per interval.
    verify : bool, optional
        Deprecated and ignored (a ``DeprecationWarning``): the control layer does
        not simulate; verify a move with :func:`gantrylab.sim.verify.verify_move`.

    Raises
    ------
    OptionError
        On bad options.
    SimulationError
        If IPOPT does not converge.
    """
    import casadi as ca

    if verify is not None:
        warnings.warn(
            "time_optimal_move(verify=...) is deprecated and ignored: "
            "verify the move with gantrylab.sim.verify.verify_move(model, move)",
            DeprecationWarning,
            stacklevel=2,
        )
    if model.n_inputs != 1 or model.config.spring:
        raise OptionError("time_optimal_move needs the forced crane (config 'forced')")
    _checks.positive("d", d)
    _checks.positive("force_limit", force_limit)
    _checks.integer("N", N, 4)
    _checks.integer("substeps", substeps, 1)
    lo, hi = rail
    hi = d + 0.1 if hi is None else hi
    lo = -ca.inf if lo is None else lo
    rhs = _casadi_rhs(model)

    opti = ca.Opti()
    T = opti.variable()
    Z = opti.variable(4, N + 1)
    U = opti.variable(1, N)
    h = T / N
    for k in range(N):
        zk = Z[:, k]
        dt = h / substeps
        for _ in range(substeps):
            k1 = rhs(zk, U[k])
            k2 = rhs(zk + dt / 2 * k1, U[k])
            k3 = rhs(zk + dt / 2 * k2, U[k])
            k4 = rhs(zk + dt * k3, U[k])
            zk = zk + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        opti.subject_to(Z[:, k + 1] == zk)
    opti.subject_to(Z[:, 0] == 0)
    opti.subject_to(Z[:, N] == ca.vertcat(0, 0, d, 0))
    opti.subject_to(opti.bounded(-force_limit, U, force_limit))
    opti.subject_to(opti.bounded(lo, Z[2, :], hi))
    opti.subject_to(opti.bounded(0.05, T, 60.0))
    # initial guess: a bang-bang move of the cart alone, friction neglected
    C = float(model.functions.mass_matrix(np.zeros(2), model.p)[1, 1])
    T0 = 2 * math.sqrt(d * C / force_limit) * 1.5
    opti.set_initial(T, T0)
    s = np.linspace(0, 1, N + 1)
    opti.set_initial(Z[2, :], d * (3 * s**2 - 2 * s**3))
    opti.set_initial(U, np.where(np.arange(N) < N / 2, force_limit * 0.5, -force_limit * 0.5))
    opti.minimize(T)
    opti.solver(
        "ipopt",
        {"print_time": False, "show_eval_warnings": False},
        {"print_level": 0, "max_iter": 3000, "tol": 1e-10, "sb": "yes"},
    )
    failure, said = None, io.StringIO()
    with ctrl_c_seen() as ctrl_c, contextlib.redirect_stderr(said):  # CasADi writes through sys.stderr
        try:
            sol = opti.solve()
        except RuntimeError as exc:
            failure = exc
    if ctrl_c:  # CasADi turns Ctrl-C into a failed solve (and a warning line): it was the user's stop
        raise KeyboardInterrupt
    sys.stderr.write(said.getvalue())
    if failure is not None:
        status = opti.stats().get("return_status", "failed")
        raise SimulationError(
            f"time-optimal move for d = {d:g} m with force_limit = {force_limit:g} N did not converge (IPOPT: {status})"
        ) from None
    Tv = float(sol.value(T))
    Uv = np.atleast_1d(np.asarray(sol.value(U), dtype=float)).ravel()
    Zv = np.asarray(sol.value(Z), dtype=float)
    stats = opti.stats()
    solver = {"status": stats.get("return_status"), "iterations": int(stats.get("iter_count", -1))}
    return TimeOptimalMove(d=float(d), T=Tv, force=Uv, h=Tv / N, states=Zv, solver=solver)
