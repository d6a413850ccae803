r"""A sampled move through the drive: a planned command, LQR on a Kalman estimate of the error, slew kept.

:class:`PlanLQG` follows a move planned through the drive (the states and
commands at the samples :math:`t_k = kT_s` of a
:class:`~gantrylab.control.optimal.DriveMove`) with feedback on the error
:math:`e = \xi - \xi_k^{plan}` of the crane's and the drive's states
:math:`\xi = (\theta, \dot\theta, x, \dot x, \xi_d)`:

.. math::

    u_k = u_k^{plan} - K \hat e_{k|k}, \qquad
    \hat e_{k|k} = \hat e_{k|k-1} + L\,(y_k - y_k^{plan} - C \hat e_{k|k-1}), \qquad
    \hat e_{k+1|k} = A_d \hat e_{k|k} + B_d\,(u_k - u_k^{plan}),

with :math:`y = (\theta, x)` the measured angle and position (the measured
speeds are not used: a backward difference of quantised readings is mostly
noise), :math:`(A_d, B_d)` the zero-order-hold discretisation of the crane's
linearisation at rest with the drive's linear model
(:meth:`gantrylab.sim.drives.Drive.linear`), :math:`K` the discrete LQR gain and
:math:`L` the steady-state Kalman gain (a current estimator) whose rows of the
drive's states are zero when those states follow the commands alone (a force lag,
:math:`E = 0`): they are then known, not estimated.  After the plan the
reference is the rest at the target.

The command is then kept where the drive stays linear: within
``command_band`` of the estimated drive output (a first-order lag of time constant
:math:`\tau` whose rate is limited to :math:`r` never reaches that limit while
:math:`|u - F| \le \tau r`) and within ``command_limit``.  A slew limit that acts
is a rate limiter in the loop, whose phase lag destabilises a feedback designed
without it; keeping the command inside the band avoids it, and the estimator's
drive model stays exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gantrylab import _checks
from gantrylab.control.base import Controller
from gantrylab.errors import OptionError

__all__ = ["PlanLQG", "plan_lqg"]

#: The measured channels of the crane's state ``(theta, theta_dot, x, x_dot)`` the estimator reads.
MEASURED = (0, 2)


@dataclass(frozen=True, eq=False)
class PlanLQG(Controller):
    """Follow a planned move with LQR on a Kalman estimate of the error (module notes).

    Attributes
    ----------
    plan : ndarray, shape (n, N + 1)
        The planned states at the samples (the crane's four, then the drive's).
    commands : ndarray, shape (N,)
        The planned command of each period.
    Ad, Bd : ndarray, shapes (n, n) and (n,)
        The discretised error model.
    K : ndarray, shape (n,)
        The feedback gain on the error.
    L : ndarray, shape (n, 2)
        The Kalman gain on the innovations of ``(theta, x)``.
    output_row : ndarray, shape (n,)
        The drive's output (the force) as a row over the states.
    Ts : float
        The sample period [s].
    command_band : float or None
        Largest ``|u - F|`` [N] (module notes); None: no band.
    command_limit : float or None
        Largest ``|u|``; None: no limit.
    offsets : (float, float)
        Added to the measured angle and position before they are used: the readings'
        known mean error (half a count for a sensor that rounds down).
    """

    plan: np.ndarray
    commands: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    K: np.ndarray
    L: np.ndarray
    output_row: np.ndarray
    Ts: float = None
    command_band: float | None = None
    command_limit: float | None = None
    offsets: tuple[float, float] = (0.0, 0.0)
    state_names: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "Ts", _checks.positive("Ts", self.Ts, unit="s", words=_checks.RANGE))
        if np.ndim(self.plan) != 2 or np.shape(self.plan)[0] < 4 or np.shape(self.plan)[1] < 2:
            raise OptionError(f"plan has the shape {np.shape(self.plan)}; allowed: (n >= 4, N + 1 >= 2)")
        n = self.plan.shape[0]
        shapes = {
            "commands": (np.shape(self.commands) == (self.plan.shape[1] - 1,), f"({self.plan.shape[1] - 1},)"),
            "Ad": (np.shape(self.Ad) == (n, n), f"({n}, {n})"),
            "Bd": (np.shape(self.Bd) == (n,), f"({n},)"),
            "K": (np.shape(self.K) == (n,), f"({n},)"),
            "L": (np.shape(self.L) == (n, len(MEASURED)), f"({n}, {len(MEASURED)})"),
            "output_row": (np.shape(self.output_row) == (n,), f"({n},)"),
        }
        for name, (ok, want) in shapes.items():
            if not ok:
                raise OptionError(f"{name} has the shape {np.shape(getattr(self, name))}; allowed: {want}")
        if not self.state_names:
            object.__setattr__(self, "state_names", tuple(f"error_{i}" for i in range(n)))

    @property
    def planned_end(self) -> float:
        """The end of the plan [s]."""
        return self.Ts * len(self.commands)

    def _sample(self, t: float) -> int:
        return max(0, math.floor(t / self.Ts + 1e-6))

    def _reference(self, k: int) -> tuple[np.ndarray, float]:
        N = len(self.commands)
        if k < N:
            return self.plan[:, k], float(self.commands[k])
        return self.plan[:, N], 0.0

    def _corrected(self, t, z, s):
        k = self._sample(t)
        ref, u_ref = self._reference(k)
        y = np.array([z[i] + o - ref[i] for i, o in zip(MEASURED, self.offsets)])
        innovation = y - np.array([s[i] for i in MEASURED])
        return k, ref, u_ref, s + self.L @ innovation

    def _command(self, ref, u_ref, e) -> float:
        u = u_ref - float(self.K @ e)
        if self.command_band is not None:
            F = float(self.output_row @ (ref + e))
            u = min(max(u, F - self.command_band), F + self.command_band)
        if self.command_limit is not None:
            u = min(max(u, -self.command_limit), self.command_limit)
        return u

    def output(self, t, z, s):
        """The command at sample ``t`` from the measurement ``z`` and the predicted error ``s``."""
        _, ref, u_ref, e = self._corrected(t, z, s)
        return self._command(ref, u_ref, e)

    def step(self, t, z, s):
        """The predicted error at the next sample."""
        _, ref, u_ref, e = self._corrected(t, z, s)
        u = self._command(ref, u_ref, e)
        return self.Ad @ e + self.Bd * (u - u_ref)


def _discretise(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    from scipy.linalg import expm

    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = A, B
    E = expm(M * Ts)
    return E[:n, :n], E[:n, n]


def plan_lqg(
    model,
    plan,
    drive,
    Q,
    R: float,
    *,
    measurement_noise,
    force_noise: float,
    command_band: float | None = None,
    command_limit: float | None = None,
    offsets=(0.0, 0.0),
) -> PlanLQG:
    r"""The :class:`PlanLQG` of a move planned through a drive.

    Parameters
    ----------
    model : NumericModel
        The forced crane the move was planned on.
    plan : DriveMove
        The planned move (:func:`gantrylab.control.optimal.time_optimal_move` with a drive
        and a sample period ``Ts``); its interval ``h`` is taken as the sample period.
    drive : LinearDrive or object with ``linear()``
        The drive's linear model (``A, B, E, C, D, G``), the one the move was planned through.
    Q : array_like, shape (4 + n,)
        The LQR's state weights (the crane's four, then the drive's states).
    R : float
        The LQR's command weight, > 0.
    measurement_noise : (float, float)
        Standard deviations of the measured angle [rad] and position [m], > 0.
    force_noise : float
        Standard deviation of an unknown force on the cart over a period [N], > 0 (wind,
        friction and mass errors seen as a force).
    command_band, command_limit : float, optional
        Module notes.
    offsets : (float, float)
        Added to the measured angle [rad] and position [m] (:class:`PlanLQG`).

    Returns
    -------
    PlanLQG

    Raises
    ------
    OptionError
        On a bad weight, noise or limit, or a plan whose states do not match the drive.
    """
    from scipy.linalg import solve_discrete_are

    lin = drive.linear() if hasattr(drive, "linear") else drive
    try:
        Ad_, Bd_, Ed_ = (np.atleast_2d(np.asarray(lin.A, float)), np.asarray(lin.B, float), np.asarray(lin.E, float))
        Cd_, Dd, Gd = np.asarray(lin.C, float), float(lin.D), float(lin.G)
    except (AttributeError, TypeError, ValueError):
        raise OptionError(
            f"drive = {_checks.show(drive)}; allowed: a drive's linear model (A, B, E, C, D, G) "
            "or a drive with linear()"
        ) from None
    if Dd != 0.0:
        raise OptionError(f"drive: its output steps with its command (D = {Dd:g}); allowed: a lag drive (D = 0)")
    nd = Ad_.shape[0] if Ad_.size else 0
    n = 4 + nd
    states = np.asarray(getattr(plan, "states", None), dtype=object)
    if states.ndim != 2 or not hasattr(plan, "command") or not hasattr(plan, "h"):
        raise OptionError(f"plan = {_checks.show(plan)}; allowed: a DriveMove (time_optimal_move with a drive and Ts)")
    states = np.asarray(plan.states, dtype=float)
    if states.shape[0] != n:
        raise OptionError(f"plan has {states.shape[0]} states; allowed: 4 + the drive's {nd}")
    try:
        Q = np.asarray(Q, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        Q = np.full(0, np.nan)
    if Q.shape != (n,) or not np.all(np.isfinite(Q)) or np.any(Q < 0):
        raise OptionError(f"Q = {_checks.show(Q)} is invalid; allowed: {n} finite weights >= 0")
    R = _checks.positive("R", R)
    noise = np.atleast_1d(np.asarray(measurement_noise, dtype=object))
    if noise.shape != (2,):
        raise OptionError(f"measurement_noise = {_checks.show(measurement_noise)}; allowed: (angle, position) std > 0")
    sx = [_checks.positive(f"measurement_noise[{i}]", v) for i, v in enumerate(noise)]
    force_noise = _checks.positive("force_noise", force_noise, unit="N")
    if command_band is not None:
        command_band = _checks.positive("command_band", command_band)
    if command_limit is not None:
        command_limit = _checks.positive("command_limit", command_limit)
    offsets = tuple(_checks.number(f"offsets[{i}]", v) for i, v in enumerate(offsets))
    if len(offsets) != 2:
        raise OptionError(f"offsets = {offsets}; allowed: (angle, position)")
    Ts = _checks.positive("plan.h", plan.h, unit="s")

    Ac, Bc = model.jacobian(np.zeros(4), 0.0)
    Ac, Bc = np.asarray(Ac, dtype=float), np.asarray(Bc, dtype=float).reshape(-1)
    # F = Cd xd + Dd u + Gd x_dot: the crane driven by the drive's output
    A = np.zeros((n, n))
    B = np.zeros(n)
    A[:4, :4] = Ac + np.outer(Bc, Gd * np.eye(4)[3])
    A[:4, 4:] = np.outer(Bc, Cd_)
    B[:4] = Bc * Dd
    if nd:
        A[4:, 4:] = Ad_
        A[4:, 3] = Ed_
        B[4:] = Bd_
    Ad, Bd = _discretise(A, B, Ts)
    # the LQR on the error
    P = solve_discrete_are(Ad, Bd[:, None], np.diag(Q), np.array([[R]]))
    K = (Bd @ P @ Ad) / (R + Bd @ P @ Bd)
    # the Kalman filter: a force on the cart as process noise, the readings' noise
    Cm = np.zeros((2, n))
    for row, i in enumerate(MEASURED):
        Cm[row, i] = 1.0
    _, Bf = _discretise(A, np.concatenate([Bc, np.zeros(nd)]), Ts)
    # a tiny diagonal keeps the Riccati equation regular (its states' units differ; 1e-12 is below
    # every variance that matters here)
    W = force_noise**2 * np.outer(Bf, Bf) + 1e-12 * np.eye(n)
    V = np.diag([sx[0] ** 2, sx[1] ** 2])
    Pk = solve_discrete_are(Ad.T, Cm.T, W, V)
    L = Pk @ Cm.T @ np.linalg.inv(Cm @ Pk @ Cm.T + V)
    if nd and not np.any(Ed_):
        L[4:, :] = 0.0  # a drive state driven by the commands alone is known: propagated, never corrected
    out = np.zeros(n)
    out[4:] = Cd_
    out[3] = Gd
    return PlanLQG(
        plan=states,
        commands=np.asarray(plan.command, dtype=float),
        Ad=Ad,
        Bd=Bd,
        K=K,
        L=L,
        Ts=Ts,
        output_row=out,
        command_band=command_band,
        command_limit=command_limit,
        offsets=offsets,
    )
