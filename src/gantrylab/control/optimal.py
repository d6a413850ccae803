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

Options of :func:`time_optimal_move` add to this problem (each is off by default,
and the default problem is the one above):

- **path limits** at the interval boundaries (the *nodes*): the sway
  :math:`|\theta| \le \theta_{max}`, the cart's speed :math:`|\dot x| \le v_{max}`,
  acceleration :math:`|\ddot x| \le a_{max}` and jerk :math:`|\dddot x| \le j_{max}`,
  and the force's rate :math:`|\dot F| \le r`.  A quantity that jumps at a node
  (the acceleration when the force steps) is bounded on both sides of it.  A sway
  that peaks between two nodes exceeds their values by at most
  :math:`\max|\ddot\theta|\,h^2/8`, so the sway bound is also kept between
  the nodes: the solution is integrated with
  :data:`SWAY_CHECK_STEPS` RK4 steps per interval and, where it exceeds the bound,
  the bound at the nodes is lowered by twice the excess (at least a ten-thousandth
  of the bound) and the problem solved
  again from it (with ``Ts``: the period search again), at most
  :data:`SWAY_TIGHTENING` times, else a :class:`~gantrylab.errors.SimulationError`;
  ``solver["sway_peak_rad"]`` is the move's peak, ``solver["sway_node_bound_rad"]``
  the bound imposed at its nodes.  The other limits hold at the nodes only;
- **the force as a state**: a force that steps gives the cart an infinite jerk, so
  with a jerk or a force-rate limit and no drive the force becomes a state whose
  rate :math:`\dot F` is the piecewise-constant control (the force ramps between
  the nodes; :class:`RampedMove`);
- **a drive in the model**: the drive's small-signal linear model
  (:meth:`gantrylab.sim.drives.Drive.linear`: :math:`\dot x_d = A x_d + B u + E v`,
  :math:`F = C x_d + D u + G v`, with :math:`v = \dot x`) joins the crane, the
  optimiser chooses the drive's *command* :math:`u` (a force reference, a speed
  reference, a voltage), held over each interval, and :math:`F_{max}` bounds the
  drive's output; the drive's states start and end at 0 (:class:`DriveMove`).  The
  drive's limits are the options: ``force_limit`` (its rating), ``slew_limit``
  (the rate of its output, for a drive whose output does not step with its
  command, :math:`D = 0`), ``command_limit`` (a speed reference's range).  Inside
  these limits the linear model is the drive (a lag, a PI speed loop), so the
  move is planned on what the drive will do;
- **a sample period** ``Ts``: the intervals are exactly :math:`T_s` long, so that
  the command of each interval is the command of one sample of a digital loop (an
  interval of several periods would only hold the command longer).  The move time
  is then a whole number of periods: the free-time problem on ``N`` intervals, then
  on about :math:`T/T_s` of them, gives an estimate, and the move is solved on
  :math:`n` periods of :math:`T_s` (the smoothest command: least squared steps) for
  the fewest :math:`n` found feasible, searching down from the estimate while a
  shorter move exists and up while none does (at most :data:`PERIOD_SEARCH` solves
  beyond the first).

With a drive or a ramping force the problem starts from the ideal actuator's move
under the same crane limits, the drive's commands guessed by inverting its
discretised model along that move's force.
"""

from __future__ import annotations

import contextlib
import io
import math
import sys
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np
import sympy as sp

from gantrylab import _checks
from gantrylab._procs import ctrl_c_seen
from gantrylab.control.base import Controller, PiecewiseConstantForce
from gantrylab.errors import OptionError, SimulationError
from gantrylab.model.numeric import NumericModel

__all__ = ["DriveMove", "RampedForce", "RampedMove", "SampledCommands", "TimeOptimalMove", "time_optimal_move"]

#: The move time is sought in this range [s] (the free-time problem).
TIME_RANGE = (0.05, 60.0)
#: Most intervals of a move on a sample period (``T / Ts``).
MAX_PERIODS = 5000
#: Most solves of the search for the fewest periods (beyond the first).
PERIOD_SEARCH = 6
#: RK4 steps per interval at which a sway-bounded move is checked between its nodes.
SWAY_CHECK_STEPS = 16
#: Most solves that lower the sway bound at the nodes so that it holds between them.
SWAY_TIGHTENING = 4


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
        IPOPT's status and iteration count (with a sample period also ``periods``,
        the number of intervals, ``estimate_s``, the free-time estimate [s], and
        ``shorter``, IPOPT's status for a move of one period fewer, or
        ``"not tried (search limit)"``).
    """

    d: float
    T: float
    force: np.ndarray
    h: float
    states: np.ndarray
    verification: dict = field(default_factory=dict)
    solver: dict = field(default_factory=dict)

    def controller(self) -> Controller:
        """The force profile as a controller (for :func:`gantrylab.simulate`): 0 after T."""
        return _profile(self.force, self.h)


@dataclass(frozen=True)
class RampedMove(TimeOptimalMove):
    """A time-optimal move whose force ramps: the force is a state, its rate held over each interval.

    What :func:`time_optimal_move` returns with a jerk or a force-rate limit and
    no drive.  The fields are those of :class:`TimeOptimalMove`, except that
    ``force`` holds the force at the N+1 nodes (piecewise linear between them,
    0 at both ends) and ``states`` has the force as a fifth row.

    Attributes
    ----------
    force_rate : ndarray, shape (N,)
        :math:`\\dot F` on each interval [N/s].
    """

    force_rate: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def controller(self) -> Controller:
        """The force profile as a controller (for :func:`gantrylab.simulate`): linear between the nodes, 0 after T."""
        return RampedForce(tuple(self.h * np.arange(len(self.force))), tuple(self.force))


@dataclass(frozen=True)
class DriveMove:
    """A time-optimal move planned through a drive: the commands a loop sends to the drive.

    Attributes
    ----------
    d : float
        Distance [m].
    T : float
        Move time [s].
    h : float
        The interval [s]: the sample period if one was given, else T/N.
    command : ndarray, shape (N,)
        The drive's command on each interval (a force reference [N], a speed
        reference [m/s], ...), 0 after T.
    force : ndarray, shape (N+1,)
        The drive's output just after each node, the command of the interval that
        starts there applied (the last: at rest, 0) [N].
    states : ndarray, shape (4 + n, N+1)
        The crane's states and the drive's at the nodes.
    state_names : tuple of str
        Their names (the drive's as ``drive_NAME``).
    command_unit : str or None
        The command's unit, if the drive said (``Drive.command_unit``).
    solver : dict
        As in :class:`TimeOptimalMove`.
    """

    d: float
    T: float
    h: float
    command: np.ndarray
    force: np.ndarray
    states: np.ndarray
    state_names: tuple[str, ...]
    command_unit: str | None = None
    solver: dict = field(default_factory=dict)

    def controller(self, commands=None):
        """The command profile as a digital controller at the interval, for a loop with the drive.

        Parameters
        ----------
        commands : tuple of Channel, optional
            The command's channel (default: ``v`` [m/s] for a speed command, else
            ``F`` in :attr:`command_unit`, or [N] if the drive did not say).

        Returns
        -------
        DiscreteController
            The command of interval ``k`` at sample ``k``, 0 after the move (for
            :func:`gantrylab.sim.loop.run_loop` with the drive the move was planned on).
        """
        from gantrylab.control.protocol import Channel, DiscreteController

        if commands is None:
            unit = self.command_unit or "N"
            commands = (Channel("v" if unit == "m/s" else "F", unit),)
        return DiscreteController(SampledCommands(tuple(self.command), self.h), commands=commands)


def _profile(values: np.ndarray, h: float) -> PiecewiseConstantForce:
    """``values[k]`` on ``[k h, (k+1) h)``, then 0."""
    return PiecewiseConstantForce(tuple(h * np.arange(1, len(values) + 1)), (*values, 0.0))


@dataclass(frozen=True)
class RampedForce(Controller):
    """A force linear between given times (0 before the first, and 0 after the last of them).

    Parameters
    ----------
    times : sequence of float
        Increasing times [s], from 0.
    values : sequence of float
        The force at each [N].
    """

    times: tuple[float, ...]
    values: tuple[float, ...]

    def output(self, t, z, s):
        """The force at time ``t`` [N] (the state is ignored: an open-loop input)."""
        return float(np.interp(t, self.times, self.values, left=0.0, right=0.0))

    def breakpoints(self):
        """The nodes (the integration restarts there)."""
        return self.times[1:]


@dataclass(frozen=True)
class SampledCommands(Controller):
    """Commands held over sample periods: ``values[k]`` at sample ``k``, then 0 (an open loop).

    Parameters
    ----------
    values : sequence of float
        One command per sample.
    Ts : float
        The sample period [s], > 0.
    """

    values: tuple[float, ...]
    Ts: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "Ts", _checks.positive("Ts", self.Ts, unit="s", words=_checks.RANGE))
        object.__setattr__(self, "values", tuple(float(v) for v in self.values))

    def output(self, t, z, s):
        """The command of the sample at (or just before) time ``t``."""
        k = math.floor(t / self.Ts + 1e-6)
        return float(self.values[k]) if 0 <= k < len(self.values) else 0.0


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


# ------------------------------------------------------------------ the drive and the limits
@dataclass(frozen=True)
class _Drive:
    """A drive's linear model as arrays (see the module notes); ``ramp``: the force's own integrator."""

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C: np.ndarray
    D: float
    G: float
    names: tuple[str, ...]
    unit: str | None = None
    ramp: bool = False

    @property
    def n(self) -> int:
        return len(self.B)

    def rate_of_command_only(self) -> bool:
        """Whether the output's rate depends on the command alone (then it is constant over an interval)."""
        return self.G == 0.0 and not np.any(self.C @ self.A) and not float(self.C @ self.E)


#: The force as a state whose rate is the command.
_INTEGRATOR = _Drive(np.zeros((1, 1)), np.ones(1), np.zeros(1), np.ones(1), 0.0, 0.0, ("F",), "N/s", True)


def _drive(drive) -> _Drive:
    """The linear model of ``drive``: an object or mapping with A, B, E, C, D, G, or one with ``linear()``."""
    keys = ("A", "B", "E", "C", "D", "G")

    def has(obj) -> bool:
        return all(k in obj for k in keys) if isinstance(obj, Mapping) else all(hasattr(obj, k) for k in keys)

    lin = drive
    if not has(lin) and callable(getattr(drive, "linear", None)):
        lin = drive.linear()
    if not has(lin):
        raise OptionError(
            f"drive = {type(drive).__name__}; allowed: a drive's linear model (A, B, E, C, D, G, "
            "e.g. gantrylab.sim.drives.ForceActuator(...).linear()) or a drive with linear()"
        )
    get = (lambda k: lin[k]) if isinstance(lin, Mapping) else (lambda k: getattr(lin, k))
    try:
        B = np.asarray(get("B"), dtype=float).reshape(-1)
        n = B.size
        A = np.asarray(get("A"), dtype=float).reshape(n, n)
        E = np.asarray(get("E"), dtype=float).reshape(n)
        C = np.asarray(get("C"), dtype=float).reshape(n)
        D = float(np.asarray(get("D"), dtype=float).reshape(()))
        G = float(np.asarray(get("G"), dtype=float).reshape(()))
    except (TypeError, ValueError):
        raise OptionError(
            "drive: A, B, E, C, D, G have the wrong shapes; allowed: A (n, n), B, E, C (n,), D and G numbers"
        ) from None
    for k, v in zip(keys, (A, B, E, C, D, G)):
        if not np.all(np.isfinite(v)):
            raise OptionError(f"drive.{k} = {_checks.show(np.asarray(v).tolist())} is invalid; allowed: finite numbers")
    if D == 0.0 and not (n and np.any(C) and np.any(B)):
        raise OptionError(
            "drive: D = 0 and B or C zero (its command never reaches its output); allowed: D != 0, or B and C nonzero"
        )
    names = tuple(getattr(lin, "state_names", ()) or ()) if not isinstance(lin, Mapping) else ()
    names = names if len(names) == n else tuple(f"x{i}" for i in range(n))
    unit_of = getattr(drive, "command_unit", None)
    unit = unit_of("N") if callable(unit_of) else None
    return _Drive(A, B, E, C, D, G, names, unit)


@dataclass(frozen=True)
class _Limits:
    force: float
    sway: float | None = None
    speed: float | None = None
    accel: float | None = None
    jerk: float | None = None
    slew: float | None = None
    command: float | None = None


# ------------------------------------------------------------------ the problem
class _Problem:
    """The crane (and its drive) as CasADi functions, and the multiple-shooting problem built from them."""

    def __init__(self, model: NumericModel, d: float, rail, substeps: int, drive: _Drive | None, lim: _Limits):
        import casadi as ca

        self.d, self.substeps, self.drive, self.lim = d, substeps, drive, lim
        lo, hi = rail
        self.hi = d + 0.1 if hi is None else hi
        self.lo = -ca.inf if lo is None else lo
        self.rhs = rhs = _casadi_rhs(model)
        n = 0 if drive is None else drive.n
        self.nx = 4 + n
        xi = ca.SX.sym("xi", self.nx)
        c = ca.SX.sym("c", 1)
        z = xi[:4]
        zs, Fs = ca.SX.sym("zs", 4), ca.SX.sym("Fs", 1)
        acc = rhs(zs, Fs)[3]
        da = ca.Function("da", [zs, Fs], [ca.jacobian(acc, zs), ca.jacobian(acc, Fs)])
        if drive is None:
            F = c[0]
            zdot = rhs(z, F)
            self.f = rhs
            Fdot = ca.SX(0)
        else:
            xd = xi[4:]
            v = z[3]
            F = ca.dot(ca.DM(drive.C), xd) + drive.D * c[0] + drive.G * v
            zdot = rhs(z, F)
            xddot = ca.mtimes(ca.DM(drive.A), xd) + ca.DM(drive.B) * c[0] + ca.DM(drive.E) * v
            self.f = ca.Function("crane_drive_rhs", [xi, c], [ca.vertcat(zdot, xddot)])
            Fdot = ca.dot(ca.DM(drive.C), xddot) + drive.G * zdot[3]
        dz, dF = da(z, F)
        jerk = ca.mtimes(dz, zdot) + dF * Fdot
        # one interval: `substeps` RK4 steps of length h / substeps, the command held
        hs = ca.SX.sym("h")
        zk, dt = xi, hs / substeps
        for _ in range(substeps):
            k1 = self.f(zk, c)
            k2 = self.f(zk + dt / 2 * k1, c)
            k3 = self.f(zk + dt / 2 * k2, c)
            k4 = self.f(zk + dt * k3, c)
            zk = zk + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.interval = ca.Function("interval", [xi, c, hs], [zk])
        k1 = self.f(xi, c)
        k2 = self.f(xi + hs / 2 * k1, c)
        k3 = self.f(xi + hs / 2 * k2, c)
        k4 = self.f(xi + hs * k3, c)
        #: One RK4 step of length h, the command held (the check between the nodes).
        self.rk4_step = ca.Function("rk4_step", [xi, c, hs], [xi + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
        #: (output, cart acceleration, output rate, cart jerk) at a state and a command.
        self.out = ca.Function("outputs", [xi, c], [F, zdot[3], Fdot, jerk])

    def build(self, N: int, h_fixed: float | None, guess: dict | None):
        """The Opti problem on ``N`` intervals: the time free (``h_fixed`` None) or of intervals ``h_fixed``."""
        import casadi as ca

        drive, lim, d = self.drive, self.lim, self.d
        opti = ca.Opti()
        if h_fixed is None:
            T = opti.variable()
            h = T / N
        else:
            T, h = N * h_fixed, h_fixed
        Z = opti.variable(self.nx, N + 1)
        U = opti.variable(1, N)
        opti.subject_to(Z[:, 1:] == self.interval.map(N)(Z[:, :N], U, h))
        opti.subject_to(Z[:, 0] == 0)
        opti.subject_to(Z[:, N] == ca.vertcat(0, 0, d, 0, *([0] * (self.nx - 4))))
        # the output and the cart's acceleration: at the nodes if continuous, else on both sides of each
        steps = drive is None or drive.D != 0.0
        out = self.out
        ends = []
        if drive is not None or lim.accel is not None:
            if steps:
                ends = [out(Z[:, k], U[k]) for k in range(N)] + [out(Z[:, k + 1], U[k]) for k in range(N)]
            else:
                ends = [out(Z[:, k], U[k]) for k in range(1, N)]
        if drive is None:
            opti.subject_to(opti.bounded(-lim.force, U, lim.force))
        else:
            opti.subject_to(opti.bounded(-lim.force, ca.horzcat(*[e[0] for e in ends]), lim.force))
        opti.subject_to(opti.bounded(self.lo, Z[2, :], self.hi))
        if h_fixed is None:
            opti.subject_to(opti.bounded(TIME_RANGE[0], T, TIME_RANGE[1]))
        inner = slice(1, N)
        if lim.sway is not None and N > 1:
            opti.subject_to(opti.bounded(-lim.sway, Z[0, inner], lim.sway))
        if lim.speed is not None and N > 1:
            opti.subject_to(opti.bounded(-lim.speed, Z[3, inner], lim.speed))
        if lim.accel is not None and ends:
            opti.subject_to(opti.bounded(-lim.accel, ca.horzcat(*[e[1] for e in ends]), lim.accel))
        if lim.jerk is not None or lim.slew is not None:
            sides = [out(Z[:, k], U[k]) for k in range(N)] + [out(Z[:, k + 1], U[k]) for k in range(N)]
            if lim.jerk is not None:
                opti.subject_to(opti.bounded(-lim.jerk, ca.horzcat(*[e[3] for e in sides]), lim.jerk))
            if lim.slew is not None:
                rates = sides[:N] if drive.rate_of_command_only() else sides
                opti.subject_to(opti.bounded(-lim.slew, ca.horzcat(*[e[2] for e in rates]), lim.slew))
        if lim.command is not None:
            opti.subject_to(opti.bounded(-lim.command, U, lim.command))
        if guess is None:  # a bang-bang move of the cart alone, friction neglected
            opti.set_initial(T, self.T0)
            s = np.linspace(0, 1, N + 1)
            opti.set_initial(Z[2, :], d * (3 * s**2 - 2 * s**3))
            opti.set_initial(U, np.where(np.arange(N) < N / 2, lim.force * 0.5, -lim.force * 0.5))
        else:
            if h_fixed is None:
                opti.set_initial(T, guess["T"])
            opti.set_initial(Z, guess["Z"])
            opti.set_initial(U, guess["U"])
        if h_fixed is None:
            opti.minimize(T)
        else:  # any move of N periods: the smoothest command
            scale = max(float(np.max(np.abs(guess["U"]))) if guess is not None else 0.0, 1e-9)
            opti.minimize(ca.sumsqr(ca.horzcat(U, 0) - ca.horzcat(0, U)) / scale**2)
        opti.solver(
            "ipopt",
            {"print_time": False, "show_eval_warnings": False},
            {"print_level": 0, "max_iter": 3000, "tol": 1e-10, "sb": "yes"},
        )
        return opti, T, Z, U


def _solve(opti):
    """IPOPT's solution, or None and its status; Ctrl-C stops (CasADi turns it into a failed solve)."""
    failure, said = None, io.StringIO()
    with ctrl_c_seen() as ctrl_c, contextlib.redirect_stderr(said):  # CasADi writes through sys.stderr
        try:
            sol = opti.solve()
        except RuntimeError as exc:
            failure = exc
    if ctrl_c:  # CasADi turns Ctrl-C into a failed solve (and a warning line): it was the user's stop
        raise KeyboardInterrupt
    sys.stderr.write(said.getvalue())
    stats = opti.stats()
    status = stats.get("return_status", "failed")
    if failure is not None:
        return None, status
    return sol, status


def _values(sol, opti, T, Z, U) -> dict:
    stats = opti.stats()
    return {
        "T": float(sol.value(T)) if not isinstance(T, (int, float)) else float(T),
        "Z": np.atleast_2d(np.asarray(sol.value(Z), dtype=float)),
        "U": np.atleast_1d(np.asarray(sol.value(U), dtype=float)).ravel(),
        "solver": {"status": stats.get("return_status"), "iterations": int(stats.get("iter_count", -1))},
    }


def _peak_sway(problem: _Problem, sol: dict) -> float:
    """The largest ``|theta|`` of a solution at its nodes and at :data:`SWAY_CHECK_STEPS` RK4 steps per interval."""
    Z, U = sol["Z"], sol["U"]
    N = U.size
    step = problem.rk4_step.map(N)
    z = Z[:, :N]
    peak = float(np.max(np.abs(Z[0])))
    dt = sol["T"] / N / SWAY_CHECK_STEPS
    for _ in range(SWAY_CHECK_STEPS):
        z = step(z, U[None, :], dt)
        peak = max(peak, float(np.max(np.abs(np.asarray(z[0, :])))))
    return peak


def _within_the_sway(problem: _Problem, sol: dict, bound: float, solve) -> dict:
    """Lower the node bound by what the sway exceeds ``bound`` between the nodes, and solve again, until it holds.

    ``solve(problem, sol)`` solves the problem (with its ``lim``) from ``sol`` and returns the
    solution, or None if it finds none.  At most :data:`SWAY_TIGHTENING` solves; the returned
    solution's ``solver`` record gets ``sway_peak_rad`` (its peak, nodes and between them) and
    ``sway_node_bound_rad`` (the bound imposed at its nodes).

    Raises
    ------
    SimulationError
        If no solution keeps the bound between the nodes.
    """
    peak = _peak_sway(problem, sol)
    tries = 0
    while peak > bound * (1 + 1e-9):
        node_bound = problem.lim.sway - max(2.0 * (peak - bound), 1e-4 * bound)
        again = None
        if tries < SWAY_TIGHTENING and node_bound > 0:
            problem.lim = replace(problem.lim, sway=node_bound)
            again = solve(problem, sol)
        if again is None:
            raise SimulationError(
                f"time-optimal move: |theta| reaches {math.degrees(peak):.7g} deg between the nodes, over "
                f"sway_limit = {math.degrees(bound):.7g} deg, and no move with a lower bound at the nodes was "
                f"found (raise N or Ts, or the bound)"
            )
        sol, tries = again, tries + 1
        peak = _peak_sway(problem, sol)
    sol["solver"].update(sway_peak_rad=peak, sway_node_bound_rad=problem.lim.sway)
    return sol


def _again(N: int, h_fixed: float | None):
    """Solve a problem again on ``N`` intervals (of ``h_fixed``, or free) from a solution: the solution or None."""

    def solve(problem: _Problem, prev: dict):
        opti, T, Z, U = problem.build(N, h_fixed, prev)
        sol, _ = _solve(opti)
        if sol is None:
            return None
        out = _values(sol, opti, T, Z, U)
        out["solver"] = {**prev["solver"], **out["solver"]}
        return out

    return solve


def _resampled(sol: dict, N: int, T: float | None = None) -> dict:
    """A solution on N intervals of the same move (time scaled to ``T``): states at the nodes, commands held."""
    s_old = np.linspace(0.0, 1.0, sol["Z"].shape[1])
    s_new = np.linspace(0.0, 1.0, N + 1)
    Z = np.vstack([np.interp(s_new, s_old, row) for row in sol["Z"]])
    mid = (s_new[:-1] + s_new[1:]) / 2
    k = np.minimum((mid * sol["U"].size).astype(int), sol["U"].size - 1)
    return {"T": sol["T"] if T is None else T, "Z": Z, "U": sol["U"][k]}


def _through_the_drive(ideal: dict, drive: _Drive, lim: _Limits) -> dict:
    """A guess of the drive's move from the ideal actuator's: the commands that give its force, one interval late."""
    from scipy.linalg import expm

    Z, Fplan, N = ideal["Z"], ideal["U"], ideal["U"].size
    h = ideal["T"] / N
    n = drive.n
    M = np.zeros((n + 2, n + 2))
    M[:n, :n], M[:n, n], M[:n, n + 1] = drive.A, drive.B, drive.E
    P = expm(M * h)
    Phi, Gam, Game = P[:n, :n], P[:n, n], P[:n, n + 1]
    xd = np.zeros((n, N + 1))
    c = np.zeros(N)
    v = Z[3]
    for k in range(N):
        if drive.D != 0.0:
            ck = (Fplan[k] - drive.C @ xd[:, k] - drive.G * v[k]) / drive.D
        else:
            free = drive.C @ (Phi @ xd[:, k] + Game * v[k]) + drive.G * v[k + 1]
            gain = float(drive.C @ Gam)  # the output one interval after a unit command
            ck = (Fplan[k] - free) / gain if abs(gain) > 1e-12 else 0.0
        if lim.command is not None:
            ck = min(max(ck, -lim.command), lim.command)
        c[k] = ck
        xd[:, k + 1] = Phi @ xd[:, k] + Gam * ck + Game * v[k]
    return {"T": 1.1 * ideal["T"], "Z": np.vstack([Z, xd]), "U": c}


def _failed(d: float, lim: _Limits, status: str, where: str = "") -> SimulationError:
    return SimulationError(
        f"time-optimal move for d = {d:g} m with force_limit = {lim.force:g} N{where} did not converge "
        f"(IPOPT: {status})"
    )


def _on_the_grid(problem: _Problem, free: dict, Ts: float, lim: _Limits) -> dict:
    """The move on whole sample periods: the fewest found feasible, from the free-time estimate (module notes)."""
    estimate = free["T"]
    n = max(1, math.ceil(estimate / Ts - 1e-9))

    def attempt(m: int):
        opti, T, Z, U = problem.build(m, Ts, _resampled(free, m, m * Ts))
        sol, status = _solve(opti)
        return (None if sol is None else _values(sol, opti, T, Z, U)), status

    best, status = attempt(n)
    shorter = None
    tries = 0
    while best is None and tries < PERIOD_SEARCH:
        shorter = status  # no move of n periods: one more
        n, tries = n + 1, tries + 1
        best, status = attempt(n)
    if best is None:
        raise _failed(problem.d, lim, status, f" on {n} periods of Ts = {Ts:g} s")
    if tries == 0:
        shorter = "not tried (search limit)"
        while n > 1 and tries < PERIOD_SEARCH:
            fewer, status = attempt(n - 1)
            tries += 1
            if fewer is None:
                shorter = status
                break
            best, n = fewer, n - 1
    best["solver"].update(periods=n, estimate_s=estimate, shorter=shorter)
    return best


def time_optimal_move(
    model: NumericModel,
    d: float,
    force_limit: float = 2.0,
    rail=(-0.1, None),
    N: int = 80,
    substeps: int = 4,
    verify: bool | None = None,
    *,
    sway_limit: float | None = None,
    speed_limit: float | None = None,
    accel_limit: float | None = None,
    jerk_limit: float | None = None,
    slew_limit: float | None = None,
    drive=None,
    command_limit: float | None = None,
    Ts: float | None = None,
):
    r"""Solve the time-optimal rest-to-rest move of distance ``d`` (see the module notes).

    With the defaults: the force piecewise constant over ``N`` intervals of
    :math:`T/N`, :math:`|F| \le` ``force_limit``, the cart on the rail.  The
    keyword options add path limits at the nodes, the drive's dynamics and a
    sample period.

    Parameters
    ----------
    model : NumericModel
        The forced crane (no spring, friction, force input).
    d : float
        Distance [m], > 0.
    force_limit : float
        ``|F|`` limit [N] (with a drive: on the drive's output).
    rail : (float or None, float or None)
        Cart limits (low, high) [m]; ``None`` for none; default (-0.1, d + 0.1).
    N : int
        Control intervals (with ``Ts``: of the free-time estimate).
    substeps : int
        RK4 steps per interval.
    verify : bool, optional
        Deprecated and ignored (a ``DeprecationWarning``): the control layer does
        not simulate; verify a move with :func:`gantrylab.sim.verify.verify_move`.
    sway_limit : float, optional
        :math:`\theta_{max}` [rad] in (0, pi/2): :math:`|\theta| \le \theta_{max}` at every node
        and, checked by RK4 between them, along the move (module notes).
    speed_limit : float, optional
        :math:`|\dot x|` limit [m/s], > 0, at every node.
    accel_limit : float, optional
        :math:`|\ddot x|` limit [m/s²], > 0, on both sides of every node.
    jerk_limit : float, optional
        :math:`|\dddot x|` limit [m/s³], > 0, on both sides of every node.  Without a
        drive the force becomes a state (:class:`RampedMove`); a drive whose output
        steps with its command (:math:`D \ne 0`, a speed drive) gives no finite jerk
        and is refused.
    slew_limit : float, optional
        :math:`|\dot F|` limit [N/s], > 0 (a drive's slew rate), on both sides of every
        node; as ``jerk_limit`` for the drives it refuses.
    drive : LinearDrive, Drive or mapping, optional
        The drive between the command and the crane: its linear model (attributes or
        keys ``A, B, E, C, D, G``, as :meth:`gantrylab.sim.drives.Drive.linear` gives)
        or an object with ``linear()``.  The result is then a :class:`DriveMove`.
    command_limit : float, optional
        The drive's command limit :math:`|u| \le u_{max}`, > 0, in the command's unit
        (a force drive's rating [N], a speed drive's speed range [m/s]); needs a drive.
    Ts : float, optional
        The sample period [s], > 0: intervals of exactly ``Ts``, the move time a whole
        number of them (module notes).

    Returns
    -------
    TimeOptimalMove, RampedMove or DriveMove
        A :class:`DriveMove` with a drive; a :class:`RampedMove` with a jerk or
        slew limit and no drive; else a :class:`TimeOptimalMove`.

    Raises
    ------
    OptionError
        On bad options (the field, the value and what is allowed).
    SimulationError
        If IPOPT does not converge.

    Examples
    --------
    >>> from gantrylab import CraneParams, crane_model
    >>> model = crane_model(CraneParams.preset("light"), "forced")
    >>> move = time_optimal_move(model, 0.5, sway_limit=np.radians(10.0), N=40)  # doctest: +SKIP
    """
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
    R = _checks.RANGE
    lim = _Limits(
        force=float(force_limit),
        sway=_checks.number("sway_limit", sway_limit, 0.0, math.pi / 2, unit="rad", none=True, words=R),
        speed=_checks.positive("speed_limit", speed_limit, unit="m/s", none=True, words=R),
        accel=_checks.positive("accel_limit", accel_limit, unit="m/s^2", none=True, words=R),
        jerk=_checks.positive("jerk_limit", jerk_limit, unit="m/s^3", none=True, words=R),
        slew=_checks.positive("slew_limit", slew_limit, unit="N/s", none=True, words=R),
        command=_checks.positive("command_limit", command_limit, none=True, words=R),
    )
    Ts = _checks.positive("Ts", Ts, unit="s", none=True, words=R)
    dr = None if drive is None else _drive(drive)
    if dr is None and lim.command is not None:
        raise OptionError(
            f"command_limit = {_checks.show(command_limit)} without a drive; allowed: None "
            "(the force's limit is force_limit)"
        )
    if dr is not None and dr.D != 0.0:
        for name, value in (("jerk_limit", jerk_limit), ("slew_limit", slew_limit)):
            if value is not None:
                raise OptionError(
                    f"{name} = {_checks.show(value)} with a drive whose output steps with its command "
                    f"(D = {dr.D:g}); allowed: None (a held command gives no finite rate)"
                )
    if dr is None and (lim.jerk is not None or lim.slew is not None):
        dr = _INTEGRATOR  # the force as a state, its rate the command
        lim = _Limits(lim.force, lim.sway, lim.speed, lim.accel, lim.jerk, None, lim.slew)

    problem = _Problem(model, float(d), rail, substeps, dr, lim)
    C = float(model.functions.mass_matrix(np.zeros(2), model.p)[1, 1])
    problem.T0 = 2 * math.sqrt(d * C / force_limit) * 1.5
    guess = None
    if dr is not None:  # start from the ideal actuator's move (its own limits), if it has one
        crane_side = _Limits(lim.force, lim.sway, lim.speed, lim.accel)
        ideal_problem = _Problem(model, float(d), rail, substeps, None, crane_side)
        ideal_problem.T0 = problem.T0
        opti, T, Z, U = ideal_problem.build(N, None, None)
        sol, _ = _solve(opti)
        if sol is not None:
            guess = _through_the_drive(_values(sol, opti, T, Z, U), dr, lim)
    opti, T, Z, U = problem.build(N, None, guess)
    sol, status = _solve(opti)
    if sol is None:
        raise _failed(d, lim, status)
    best = _values(sol, opti, T, Z, U)
    if lim.sway is not None and Ts is None:
        best = _within_the_sway(problem, best, lim.sway, _again(N, None))
    if Ts is not None:
        n = max(4, round(best["T"] / Ts))
        if n > MAX_PERIODS:
            raise OptionError(
                f"Ts = {Ts:g} s gives {n} intervals for a move of {best['T']:.3g} s; allowed: at most "
                f"{MAX_PERIODS} (raise Ts)"
            )
        if n != N:  # the free-time move on intervals of about Ts: the estimate the search starts from
            opti, T, Z, U = problem.build(n, None, _resampled(best, n))
            sol, status = _solve(opti)
            if sol is None:
                raise _failed(d, lim, status)
            best = _values(sol, opti, T, Z, U)
        best = _on_the_grid(problem, best, Ts, lim)
        if lim.sway is not None:  # the period search again with the lowered node bound
            best = _within_the_sway(problem, best, lim.sway, lambda pb, prev: _on_the_grid(pb, prev, Ts, lim))
    Tv, Zv, Uv = best["T"], best["Z"], best["U"]
    n = Uv.size
    h = Tv / n if Ts is None else Ts
    if dr is None:
        return TimeOptimalMove(d=float(d), T=Tv, force=Uv, h=h, states=Zv, solver=best["solver"])
    if dr.ramp:
        return RampedMove(d=float(d), T=Tv, force=Zv[4], h=h, states=Zv, solver=best["solver"], force_rate=Uv)
    outputs = problem.out.map(n)(Zv[:, :n], Uv[None, :])
    force = np.append(np.asarray(outputs[0], dtype=float).ravel(), 0.0)
    return DriveMove(
        d=float(d),
        T=Tv,
        h=h,
        command=Uv,
        force=force,
        states=Zv,
        state_names=("theta", "theta_dot", "x", "x_dot", *(f"drive_{s}" for s in dr.names)),
        command_unit=dr.unit,
        solver=best["solver"],
    )
