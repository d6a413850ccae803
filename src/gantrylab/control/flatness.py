r"""Flatness-based rest-to-rest feed-forward, with state feedback around it.

**The flat output of the linearised crane.**  For the single-input linear model
:math:`\dot z = A z + B F` (from :func:`gantrylab.model.linearize.linearize`,
i.e. from the generated Jacobians), controllable with controllability matrix
:math:`\mathcal C = [B, AB, A^2B, A^3B]`, the flat output is
:math:`y = \lambda^T z` with :math:`\lambda^T` the last row of
:math:`\mathcal C^{-1}`, here scaled so that :math:`y = x` at rest.  Since
:math:`\lambda^T A^k B = 0` for :math:`k < 3`,

.. math::

    \begin{bmatrix} y\\ \dot y\\ \ddot y\\ y^{(3)}\end{bmatrix} = \mathcal T z,\quad
    \mathcal T = \begin{bmatrix}\lambda^T\\ \lambda^T A\\ \lambda^T A^2\\ \lambda^T A^3\end{bmatrix},
    \qquad
    F = \frac{y^{(4)} - \lambda^T A^4 z}{\lambda^T A^3 B},

so every state and the force follow from :math:`y` and four derivatives.  With
no pivot friction (:math:`b_1 = 0`) the flat output is the swing-free point
:math:`y = x + \ell_e\theta` (linearised), :math:`\ell_e = J_O/(m\,d)` the
length of the equivalent simple pendulum (:math:`J_O` the pendulum's inertia
about the pivot, :math:`m\,d` its first moment); with :math:`b_1 > 0` it also
contains velocities.  Whatever the friction, :math:`\theta = -\ddot y/g` on
the linear model.

**The rest-to-rest profile.**  :math:`y(t) = d\,P(t/T)` with :math:`P` the
polynomial of degree :math:`2r+1` with :math:`P(0) = 0`, :math:`P(1) = 1` and
:math:`r` zero derivatives at both ends (``smoothness = r``): :math:`r \ge 3`
makes :math:`z^*` continuous, :math:`r \ge 4` also the force.

**What is exact, and what is not.**

- ``trajectory="linear"``: :math:`(z^*, F^*)` is an exact solution of the
  *linearised* model (tested to round-off).  On the nonlinear crane the
  feed-forward alone is not exact (the neglected :math:`\sin\theta - \theta`,
  :math:`\cos\theta - 1` and :math:`\dot\theta^2` terms): for a 0.5 m move at
  the 2 N limit it leaves 0.0004 degrees of residual sway on the paper's
  heavily damped crane, but 1.5 degrees and a 0.4 mm position error with
  :math:`b_1 = 0`; the feedback removes most of it (0.07 degrees).
- ``trajectory="nonlinear"``: an exact rest-to-rest solution of the
  *nonlinear* model, friction included.  The single-input cart-pendulum is not
  flat (it is not static-feedback linearisable), so this is not a flat output:
  the sway angle is prescribed instead,
  :math:`\theta^*(t) = \alpha\,\theta_{lin}(t) + \beta\,\psi(t/T)`
  (:math:`\theta_{lin}` the linear flat solution for a unit move, :math:`\psi`
  a bump with the same end conditions), the pendulum row of
  :math:`M(q)\ddot q = f(q, \dot q, F)` (which does not contain :math:`F`) is
  solved for the cart acceleration :math:`\ddot x^*`, the cart row for
  :math:`F^*`, and :math:`\alpha, \beta` are found by Powell's hybrid
  (Newton-type) method, :func:`scipy.optimize.root`, so that the cart arrives
  at :math:`x = d` with :math:`\dot x = 0` (residual < 1e-11).  :math:`\ddot x^*` is
  represented by a Chebyshev interpolant (converged to round-off) and
  integrated exactly, so :math:`z^*, F^*` satisfy the nonlinear equations to
  about 1e-11 (tested).  For the crane the velocity condition holds by
  symmetry (:math:`\theta_{lin}` is odd about :math:`T/2`) and :math:`\beta`
  comes out at round-off; it keeps the Newton system square for other models.
  Exact only for the *model*: a plant whose parameters differ (a rope 20 %
  longer) leaves residual sway that the feedback damps.

**Feedback.**  :math:`F = F^* - K (z - z^*)`, :math:`K` from
:func:`gantrylab.control.lqr.lqr_gain` on the linearised model, then limited
to :math:`|F| \le F_{max}`.  The default weights :data:`DEFAULT_Q` (a heavy
sway weight) were chosen on a small grid for the residual sway after the
nominal end of the move with the rope length 20 % off, over d = 0.2, 0.5,
1 m and b1 = 0.1 and 0: at most 0.42 degrees, against 0.66 degrees with a
position-heavy weight; the price is a slower return to d when the plant is
off-nominal (on the nominal plant the feedback has nothing to do).

Every equation comes from the model: :math:`A, B` from the generated
Jacobians, :math:`M` and :math:`f` from the generated numeric functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.polynomial import Chebyshev

from gantrylab import _checks
from gantrylab.control.base import Controller
from gantrylab.errors import OptionError
from gantrylab.model.numeric import NumericModel

__all__ = [
    "FlatOutput",
    "flat_output",
    "rest_to_rest_polynomial",
    "RestToRestTrajectory",
    "rest_to_rest_trajectory",
    "shortest_duration",
    "FlatnessController",
    "make_controller",
    "TRAJECTORIES",
    "DEFAULT_Q",
]

#: The kinds of feed-forward trajectory (see the module notes).
TRAJECTORIES = ("nonlinear", "linear")
#: Default LQR state weights of the feedback, diag(theta, theta_dot, x, x_dot).
DEFAULT_Q = (3e4, 1.0, 3e3, 30.0)

_MAX_SWAY = math.radians(80.0)  # beyond this the cart-acceleration inversion is refused
_HEADROOM = "a number 0 <= headroom < 1"


# --------------------------------------------------------------------------- validation
def _check_model(model, who):
    if not isinstance(model, NumericModel):
        raise OptionError(
            f"{who}: model must be a NumericModel (crane_model(params, 'forced')), got {type(model).__name__}"
        )
    if model.n_inputs != 1:
        raise OptionError(f"{who} needs a crane with the force input (config 'forced' or 'full')")


def _smoothness(r):
    return _checks.integer(
        "smoothness",
        r,
        3,
        8,
        allowed="an integer 3 <= r <= 8 (zero derivatives of y at both ends; 3: continuous state, 4: continuous force)",
    )


# --------------------------------------------------------------------------- flat output
@dataclass(frozen=True)
class FlatOutput:
    r"""The flat output :math:`y = \lambda^T z` of the linearised crane.

    Attributes
    ----------
    A, B : ndarray, shape (4, 4) and (4, 1)
        The linearised model (state order ``theta, theta_dot, x, x_dot``).
    lam : ndarray, shape (4,)
        :math:`\lambda`, scaled so that ``lam[2] = 1`` (``y = x`` at rest).
    T : ndarray, shape (4, 4)
        Rows :math:`\lambda^T A^k`, ``k = 0..3``: ``(y, y', y'', y''') = T z``.
    T_inv : ndarray, shape (4, 4)
        Its inverse: ``z = T_inv (y, y', y'', y''')``.
    a : ndarray, shape (4,)
        :math:`\lambda^T A^4`.
    b : float
        :math:`\lambda^T A^3 B`: ``y'''' = a z + b F``.
    controllability_condition : float
        Condition number of the controllability matrix.
    """

    A: np.ndarray
    B: np.ndarray
    lam: np.ndarray
    T: np.ndarray
    T_inv: np.ndarray
    a: np.ndarray
    b: float
    controllability_condition: float

    def __call__(self, z) -> np.ndarray:
        """The flat output ``y = lam . z`` [m] of states of shape (4, ...).

        Parameters
        ----------
        z : array_like, shape (4, ...)
            States ``(theta, theta_dot, x, x_dot)``.
        """
        return np.tensordot(self.lam, np.asarray(z, dtype=float), axes=1)

    def state(self, Y) -> np.ndarray:
        """The state from the flat output and its first three derivatives.

        Parameters
        ----------
        Y : array_like, shape (4, ...)
            ``(y, y', y'', y''')``.
        """
        return np.tensordot(self.T_inv, np.asarray(Y, dtype=float), axes=1)

    def force(self, Y) -> np.ndarray:
        """The force from the flat output and its first four derivatives.

        Parameters
        ----------
        Y : array_like, shape (5, ...)
            ``(y, y', y'', y''', y'''')``.
        """
        Y = np.asarray(Y, dtype=float)
        return (Y[4] - np.tensordot(self.a, self.state(Y[:4]), axes=1)) / self.b


def flat_output(model: NumericModel) -> FlatOutput:
    r"""The flat output of the crane linearised about the hanging equilibrium.

    Parameters
    ----------
    model : NumericModel
        The crane with the force input (config ``"forced"`` or ``"full"``).

    Returns
    -------
    FlatOutput

    Raises
    ------
    OptionError
        If the model has no force input, or the linearisation is not
        controllable (condition number of the controllability matrix > 1e12).

    Examples
    --------
    >>> from gantrylab import CraneParams, crane_model
    >>> fo = flat_output(crane_model(CraneParams.preset("paper").replace(b1=0.0), "forced"))
    >>> round(float(fo.lam[0]), 6), float(fo.lam[1]), float(fo.lam[3])  # y = x + l_e theta
    (0.193255, 0.0, 0.0)
    """
    from gantrylab.model.linearize import linearize

    _check_model(model, "flat_output")
    sys_ = linearize(model)
    A, B = np.asarray(sys_.A, dtype=float), np.asarray(sys_.B, dtype=float)
    C = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(4)])
    cond = float(np.linalg.cond(C))
    if not cond < 1e12:
        raise OptionError(
            f"the linearised crane is not controllable (cond of the controllability "
            f"matrix = {cond:.3g}; allowed: < 1e12)"
        )
    lam = np.linalg.solve(C.T, np.array([0.0, 0.0, 0.0, 1.0]))  # last row of C^-1
    if abs(lam[2]) < 1e-12 * np.abs(lam).max():
        raise OptionError("the flat output does not contain x; cannot scale it to y = x at rest")
    lam = lam / lam[2]
    lam[np.abs(lam) < 1e-14 * np.abs(lam).max()] = 0.0  # exact structural zeros (e.g. theta_dot when b1 = 0)
    T = np.vstack([lam @ np.linalg.matrix_power(A, k) for k in range(4)])
    a = lam @ np.linalg.matrix_power(A, 4)
    b = float(lam @ np.linalg.matrix_power(A, 3) @ B[:, 0])
    for arr in (lam, T, a):
        arr.setflags(write=False)
    return FlatOutput(A=A, B=B, lam=lam, T=T, T_inv=np.linalg.inv(T), a=a, b=b, controllability_condition=cond)


def _bump(power: int) -> Chebyshev:
    """:math:`s^p (1-s)^p` on [0, 1] in the Chebyshev basis (exact: interpolation of degree 2p)."""
    return Chebyshev.interpolate(lambda s: s**power * (1.0 - s) ** power, 2 * power, domain=[0.0, 1.0])


@cache
def rest_to_rest_polynomial(smoothness: int = 4) -> Chebyshev:
    r"""The rest-to-rest polynomial :math:`P` on :math:`[0, 1]`.

    :math:`P(0) = 0`, :math:`P(1) = 1` and :math:`P^{(k)}(0) = P^{(k)}(1) = 0` for
    :math:`k = 1..r`; degree :math:`2r + 1`:
    :math:`P(s) = \int_0^s \tau^r (1-\tau)^r d\tau \,/\, B(r+1, r+1)`.
    Held in the Chebyshev basis of [0, 1]: the power basis loses up to 1e-4
    (relative) in the end derivatives at r = 7 through cancellation, the
    Chebyshev basis about 1e-11.

    Parameters
    ----------
    smoothness : int, default 4
        :math:`r`, between 3 and 8.

    Returns
    -------
    numpy.polynomial.Chebyshev
        On the domain [0, 1].

    Examples
    --------
    >>> P = rest_to_rest_polynomial(3)
    >>> P.degree(), round(float(P(0.5)), 15)
    (7, 0.5)
    """
    r = _smoothness(smoothness)
    P = _bump(r).integ(lbnd=0.0)
    return P / P(1.0)


# --------------------------------------------------------------------------- trajectories
_STRUCTURE_OK: dict[int, object] = {}  # id(system) -> system, for systems already checked


def _nonlinear_structure(model: NumericModel) -> None:
    """Refuse models where the pendulum row depends on the cart's position or speed, or f is not affine in F."""
    import sympy as sp

    s = model.system
    if _STRUCTURE_OK.get(id(s)) is s:
        return
    ps = s.plain_symbols
    f = s.to_plain(s.forcing)
    Mm = s.to_plain(s.mass_matrix)
    cart = {ps["q"][1], ps["qd"][1]}
    (F,) = s.inputs
    if (f[0].free_symbols | Mm[0, 0].free_symbols | Mm[0, 1].free_symbols) & (cart | {F}):
        raise OptionError(
            "trajectory = 'nonlinear' needs a pendulum equation free of x, x_dot and F; "
            "allowed for this model: trajectory = 'linear'"
        )
    if sp.diff(f[1], F, 2) != 0:
        raise OptionError("trajectory = 'nonlinear' needs a forcing affine in F; allowed: trajectory = 'linear'")
    _STRUCTURE_OK[id(s)] = s


class RestToRestTrajectory:
    r"""A rest-to-rest reference :math:`(z^*(t), F^*(t))` from x = 0 to x = d in a time T.

    Built by :func:`rest_to_rest_trajectory` (which validates the arguments); see
    the module notes for what is exact.

    Parameters
    ----------
    model : NumericModel
        The crane with the force input.
    d : float
        Distance [m], nonzero.
    duration : float
        T [s], > 0.
    kind : {"nonlinear", "linear"}
        Which feed-forward.
    smoothness : int
        Zero derivatives of the profile at both ends, 3..8.
    flat : FlatOutput
        From :func:`flat_output` of the same model.

    Raises
    ------
    _Infeasible
        (internal) when no exact nonlinear profile exists for this duration;
        :func:`rest_to_rest_trajectory` turns it into an :class:`OptionError`.

    Attributes
    ----------
    d : float
        Distance [m].
    duration : float
        T [s]: at rest at x = 0 for t <= 0, at rest at x = d for t >= T.
    kind : str
        ``"linear"`` or ``"nonlinear"``.
    smoothness : int
        Zero derivatives of the profile at both ends.
    flat : FlatOutput
        The flat output of the linearised model.
    coefficients : tuple of float
        ``(alpha, beta)`` of the nonlinear sway profile (``(d, 0)`` for the linear one).
    peak_force : float
        max ``|F*|`` over the move [N].
    """

    def __init__(
        self, model: NumericModel, d: float, duration: float, kind: str, smoothness: int, flat: FlatOutput
    ) -> None:
        self.model, self.d, self.duration, self.kind, self.smoothness = model, d, duration, kind, smoothness
        self.flat = flat
        T = duration
        self._P = rest_to_rest_polynomial(smoothness)
        self._dP = [self._P.deriv(k) if k else self._P for k in range(5)]
        self._pc = [[float(c) for c in P.coef] for P in self._dP]
        # rest at the end: z = (0, 0, d, 0); the force that holds it (0 without a spring)
        self.z_end = np.array([0.0, 0.0, d, 0.0])
        self.F_end = float(self._hold_force(d)) + 0.0  # + 0.0: no negative zero
        self.coefficients = (d, 0.0)
        if kind == "nonlinear":
            _nonlinear_structure(model)
            # theta_lin(s) for a unit move, and a bump with the same end conditions
            rows = flat.T_inv[0]
            self._theta_P = sum((rows[k] / T**k) * self._dP[k] for k in range(4))
            psi = _bump(smoothness - 1)
            self._psi = psi / psi(0.5)
            self.coefficients = self._solve()
            self._build(*self.coefficients)
        self.peak_force = self._peak_force()

    # ------------------------------------------------------------------ the model's equations
    def _hold_force(self, x):
        fn, p = self.model.functions, self.model.p
        q = np.array([0.0, x])
        f0 = fn.forcing(q, np.zeros(2), np.zeros(1), p)[1]
        return -f0 / np.asarray(fn.dforcing_du(q, np.zeros(2), np.zeros(1), p))[1, 0]

    def _theta(self, alpha, beta):
        Th = alpha * self._theta_P + beta * self._psi
        return Th, Th.deriv(1), Th.deriv(2)

    def _cart_acceleration(self, t, alpha, beta):
        """x'' from the pendulum row of M q'' = f, with theta prescribed."""
        T = self.duration
        Th, dTh, ddTh = self._theta(alpha, beta)
        s = np.asarray(t, dtype=float) / T
        th, thd, thdd = Th(s), dTh(s) / T, ddTh(s) / T**2
        if np.max(np.abs(th)) > _MAX_SWAY:
            raise _Infeasible()
        fn, p = self.model.functions, self.model.p
        zeros = np.zeros_like(th)
        q = np.array([th, zeros])
        qd = np.array([thd, zeros])
        Mm = fn.mass_matrix(q, p)
        f0 = fn.forcing(q, qd, np.zeros(1), p)[0]
        return (f0 - Mm[0, 0] * thdd) / Mm[0, 1]

    def _interpolant(self, alpha, beta):
        T = self.duration
        degrees = (24, 48, 96, 192, 384)
        for deg in degrees[degrees.index(getattr(self, "_deg", 24)) :]:
            acc = Chebyshev.interpolate(self._cart_acceleration, deg, domain=[0.0, T], args=(alpha, beta))
            c = np.abs(acc.coef)
            if c[-4:].max() <= 1e-13 * max(c.max(), 1e-300):  # at the round-off plateau
                self._deg = deg  # start there next time (the root finder's iterates are alike)
                return acc
        raise _Infeasible("the Chebyshev interpolant of the cart acceleration does not converge")

    def _solve(self):
        from scipy.optimize import root

        d, T = self.d, self.duration

        def residual(v):
            try:
                acc = self._interpolant(v[0] * d, v[1])
            except _Infeasible:
                return np.array([1e3, 1e3])
            vel = acc.integ(1, lbnd=0.0)
            pos = vel.integ(1, lbnd=0.0)
            return np.array([vel(T) * T / d, pos(T) / d - 1.0])

        sol = root(residual, np.array([1.0, 0.0]), method="hybr", options={"xtol": 1e-14})
        # judged by the residual: at round-off, hybr may report "no progress" on a converged solution
        if np.max(np.abs(residual(sol.x))) > 1e-11:
            raise _Infeasible(f"the root finder failed: {sol.message}")
        return float(sol.x[0] * d), float(sol.x[1])

    def _build(self, alpha, beta):
        acc = self._interpolant(alpha, beta)
        self._acc = acc
        self._vel = acc.integ(1, lbnd=0.0)
        self._pos = self._vel.integ(1, lbnd=0.0)
        self._Th = self._theta(alpha, beta)
        # plain-float coefficients for the fast scalar path (the controller's evaluations)
        self._cheb = [[float(c) for c in ser.coef] for ser in (self._pos, self._vel, self._acc)]
        self._thc = [[float(c) for c in ser.coef] for ser in self._Th]
        self._pf = tuple(float(v) for v in self.model.p)

    # ------------------------------------------------------------------ evaluation
    def _during(self, t):
        """(z, zdot, F) for t inside [0, T] (arrays)."""
        T, d = self.duration, self.d
        s = t / T
        if self.kind == "linear":
            Y = np.array([d * self._dP[k](s) / T**k for k in range(5)])
            z = self.flat.state(Y[:4])
            zdot = self.flat.state(Y[1:])
            F = (Y[4] - self.flat.a @ z) / self.flat.b
            return z, zdot, F
        Th, dTh, ddTh = self._Th
        th, thd, thdd = Th(s), dTh(s) / T, ddTh(s) / T**2
        x, xd, xdd = self._pos(t), self._vel(t), self._acc(t)
        fn, p = self.model.functions, self.model.p
        q, qd = np.array([th, x]), np.array([thd, xd])
        Mm = fn.mass_matrix(q, p)
        f = fn.forcing(q, qd, np.zeros(1), p)
        dfdu = np.asarray(fn.dforcing_du(q, qd, np.zeros(1), p))[1, 0]
        F = (Mm[1, 0] * thdd + Mm[1, 1] * xdd - f[1]) / dfdu
        return np.array([th, thd, x, xd]), np.array([thd, thdd, xd, xdd]), F

    def evaluate(self, t):
        r"""Reference state, its time derivative and force at times ``t``.

        Parameters
        ----------
        t : float or array_like
            Times [s].

        Returns
        -------
        z : ndarray, shape (4,) or (4, n)
            :math:`z^*(t)`.
        zdot : ndarray, shape (4,) or (4, n)
            :math:`\dot z^*(t)` (analytic, not differenced).
        F : float or ndarray, shape (n,)
            :math:`F^*(t)` [N].
        """
        ta = np.atleast_1d(np.asarray(t, dtype=float))
        n = ta.size
        z = np.zeros((4, n))
        zd = np.zeros((4, n))
        F = np.zeros(n)
        after = ta >= self.duration
        inside = (ta > 0) & ~after
        z[:, after] = self.z_end[:, None]
        F[after] = self.F_end
        if inside.any():
            z[:, inside], zd[:, inside], F[inside] = self._during(ta[inside])
        if np.ndim(t) == 0:
            return z[:, 0], zd[:, 0], float(F[0])
        return z, zd, F

    def __call__(self, t):
        """``(z*, F*)`` at time(s) ``t`` [s] (see :meth:`evaluate`).

        Parameters
        ----------
        t : float or array_like
            Times [s].
        """
        if np.ndim(t) == 0 and 0.0 < t < self.duration:
            return self._scalar(float(t))
        z, _, F = self.evaluate(t)
        return z, F

    def _scalar(self, t):
        """(z*, F*) at one time inside the move, in plain floats (same values as :meth:`evaluate`)."""
        T = self.duration
        s = t / T
        if self.kind == "linear":
            Y = np.array([self.d * _clenshaw(c, 2.0 * s - 1.0) / T**k for k, c in enumerate(self._pc)])
            z = self.flat.T_inv @ Y[:4]
            return z, float((Y[4] - self.flat.a @ z) / self.flat.b)
        th, thd, thdd = (_clenshaw(c, 2.0 * s - 1.0) / T**k for k, c in enumerate(self._thc))
        u = (2.0 * t - T) / T
        x, xd, xdd = (_clenshaw(c, u) for c in self._cheb)
        fn = self.model.functions
        q, qd = (th, x), (thd, xd)
        m = fn.mass_matrix_scalar(q, self._pf)
        f = fn.forcing_scalar(q, qd, (0.0,), self._pf)
        dfdu = float(np.asarray(fn.dforcing_du(np.array(q), np.array(qd), np.zeros(1), self.model.p))[1, 0])
        return np.array([th, thd, x, xd]), (m[2] * thdd + m[3] * xdd - f[1]) / dfdu

    def _peak_force(self) -> float:
        from scipy.optimize import minimize_scalar

        T = self.duration
        t = np.linspace(0.0, T, 2001)
        _, _, F = self.evaluate(t[1:-1])
        F = np.concatenate(
            [[self._during(np.array([1e-15 * T]))[2][0]], F, [self._during(np.array([T * (1 - 1e-15)]))[2][0]]]
        )
        k = int(np.argmax(np.abs(F)))
        peak = float(abs(F[k]))
        if 0 < k < t.size - 1:
            sign = np.sign(F[k])
            res = minimize_scalar(
                lambda tt: -sign * self._during(np.array([tt]))[2][0],
                bounds=(t[k - 1], t[k + 1]),
                method="bounded",
                options={"xatol": 1e-12},
            )
            peak = max(peak, float(-res.fun))
        return peak


def _clenshaw(c, u):
    """Chebyshev series with coefficients ``c`` at ``u`` in [-1, 1] (Clenshaw's recurrence)."""
    b1 = b2 = 0.0
    for a in reversed(c[1:]):
        b1, b2 = 2.0 * u * b1 - b2 + a, b1
    return u * b1 - b2 + c[0]


class _Infeasible(Exception):
    """The nonlinear profile does not exist for this duration (sway too large, Newton fails)."""


def rest_to_rest_trajectory(
    model: NumericModel, d: float, duration: float, trajectory: str = "nonlinear", smoothness: int = 4
) -> RestToRestTrajectory:
    """A rest-to-rest reference of distance ``d`` and duration ``duration``.

    Parameters
    ----------
    model : NumericModel
        The crane with the force input.
    d : float
        Distance [m], finite and nonzero (negative: move to the left).
    duration : float
        Move duration T [s], > 0.
    trajectory : {"nonlinear", "linear"}, default "nonlinear"
        Exact for the nonlinear model, or for the linearised one (module notes).
    smoothness : int, default 4
        Zero derivatives of the profile at both ends, 3..8.

    Returns
    -------
    RestToRestTrajectory

    Raises
    ------
    OptionError
        On a bad option, or (``"nonlinear"``) if no exact profile exists for this
        duration (the sway would exceed 80 degrees or the root finder fails).

    Examples
    --------
    >>> from gantrylab import CraneParams, crane_model
    >>> m = crane_model(CraneParams.preset("paper"), "forced")
    >>> ref = rest_to_rest_trajectory(m, 0.5, 2.0)
    >>> z, F = ref(2.0)
    >>> z.tolist(), F
    ([0.0, 0.0, 0.5, 0.0], 0.0)
    """
    _check_model(model, "rest_to_rest_trajectory")
    d = _checks.number("d", d, nonzero=True, unit="m", words=_checks.RANGE)
    duration = _checks.positive("duration", duration, unit="s", words=_checks.RANGE)
    _checks.choice("trajectory", trajectory, TRAJECTORIES)
    smoothness = _smoothness(smoothness)
    try:
        return RestToRestTrajectory(model, d, duration, trajectory, smoothness, flat_output(model))
    except _Infeasible:
        raise OptionError(
            f"duration = {duration:g} s is too short for an exact nonlinear move of "
            f"d = {d:g} m (sway beyond 80 degrees or no solution); allowed: a longer duration "
            "or trajectory = 'linear'"
        ) from None


def shortest_duration(
    model: NumericModel,
    d: float,
    force_limit: float = 2.0,
    trajectory: str = "nonlinear",
    smoothness: int = 4,
    headroom: float = 0.0,
    tol: float = 1e-6,
) -> float:
    r"""The shortest duration whose peak feed-forward force stays within the limit.

    Bisection on T for :math:`\max_t |F^*(t)| \le (1 - h) F_{max}` (``h`` the
    headroom kept for the feedback); the peak is found on 2001 samples and
    refined by a bounded scalar search.  The returned T is on the feasible side.

    Parameters
    ----------
    model : NumericModel
        The crane with the force input.
    d : float
        Distance [m], finite and nonzero.
    force_limit : float, default 2
        :math:`F_{max}` [N], > 0.
    trajectory : {"nonlinear", "linear"}
        Which feed-forward (module notes).
    smoothness : int, default 4
        Zero derivatives of the profile at both ends, 3..8.
    headroom : float, default 0
        Fraction of the limit kept free for the feedback, 0 <= h < 1.
    tol : float, default 1e-6
        Tolerance on T [s], > 0.

    Returns
    -------
    float
        T [s].

    Examples
    --------
    >>> from gantrylab import CraneParams, crane_model
    >>> m = crane_model(CraneParams.preset("paper"), "forced")
    >>> T = shortest_duration(m, 0.5, 2.0)
    >>> 1.5 < T < 2.05
    True
    """
    _check_model(model, "shortest_duration")
    d = _checks.number("d", d, nonzero=True, unit="m", words=_checks.RANGE)
    force_limit = _checks.positive("force_limit", force_limit, unit="N", words=_checks.RANGE)
    headroom = _checks.number("headroom", headroom, 0.0, 1.0, low_open=False, allowed=_HEADROOM, words=_checks.RANGE)
    tol = _checks.positive("tol", tol, unit="s", words=_checks.RANGE)
    _checks.choice("trajectory", trajectory, TRAJECTORIES)
    smoothness = _smoothness(smoothness)
    from scipy.optimize import brentq

    flat = flat_output(model)
    target = (1.0 - headroom) * force_limit

    @cache
    def peak(T):
        try:
            return RestToRestTrajectory(model, d, T, trajectory, smoothness, flat).peak_force
        except _Infeasible:
            return math.inf

    if trajectory == "nonlinear":
        # the nonlinear profile is close to the linear one: bracket around its duration
        T_lin = shortest_duration(model, d, force_limit, "linear", smoothness, headroom, tol)
        lo, hi = 0.97 * T_lin, 1.03 * T_lin
    else:
        # the time-optimal move of the cart alone (no sway, no friction) is a lower bound
        C = float(model.functions.mass_matrix(np.zeros(2), model.p)[1, 1])
        lo = 2.0 * math.sqrt(abs(d) * C / force_limit)
        hi = 2.0 * lo
    while peak(lo) <= target:
        lo /= 1.5
        if lo < 1e-6:
            raise OptionError(f"no finite duration found for d = {d:g} m, force_limit = {force_limit:g} N")
    while peak(hi) > target:
        lo, hi = hi, 1.5 * hi
        if hi > 1e6:
            raise OptionError(
                f"force_limit = {force_limit:g} N cannot hold the move (peak force never "
                f"falls below {target:g} N); allowed: a larger force_limit"
            )
    # the peak is continuous in T (a maximum of continuous functions) but is inf where no
    # nonlinear profile exists: Brent's method where it is finite, bisection otherwise
    while not math.isfinite(peak(0.5 * (lo + hi))) and hi - lo > tol:
        lo = 0.5 * (lo + hi)
    if math.isfinite(peak(lo)):
        T = brentq(lambda T: peak(T) - target, lo, hi, xtol=tol / 4, rtol=1e-12)
        hi = T if peak(T) <= target else min(hi, T + tol / 4)
    while peak(hi) > target:  # never return an infeasible duration
        hi += tol / 4
    return hi


# --------------------------------------------------------------------------- the controller
class FlatnessController(Controller):
    r"""Rest-to-rest feed-forward with state feedback: :math:`F = \mathrm{sat}(F^* - K (z - z^*))`.

    Parameters
    ----------
    reference : RestToRestTrajectory
        The feed-forward (from :func:`rest_to_rest_trajectory`).
    K : array_like, shape (4,) or (1, 4), or None
        Feedback gain (e.g. ``lqr_gain(model).K``); ``None``: feed-forward only.
    force_limit : float or None
        ``|F|`` limit [N]; ``None``: none.
    Ts : float or None
        Sampling period [s] (zero-order hold); ``None``: continuous.

    Attributes
    ----------
    move_time : float
        The nominal duration of the reference [s].
    d : float
        Distance [m].

    Notes
    -----
    No internal states when continuous (the reference is a function of time);
    sampled, one: ``F_last``, the force applied over the previous sample.
    Built by :func:`make_controller`.
    """

    state_names = ()

    def __init__(
        self, reference: RestToRestTrajectory, K=None, force_limit: float | None = None, Ts: float | None = None
    ) -> None:
        if not isinstance(reference, RestToRestTrajectory):
            raise OptionError("reference must be a RestToRestTrajectory (from rest_to_rest_trajectory)")
        self._ref = reference
        self.K = None if K is None else np.asarray(K, dtype=float).reshape(4).copy()
        self.force_limit = _checks.positive("force_limit", force_limit, unit="N", none=True, words=_checks.RANGE)
        self.Ts = _checks.positive("Ts", Ts, unit="s", none=True, words=_checks.RANGE)
        if self.Ts is not None:
            # sampled: one state, the force applied over the previous sample (for the record; it also
            # keeps gantrylab.simulate's sampled loop away from a zero-state edge case)
            self.state_names = ("F_last",)
            self.state_units = {"F_last": "N"}
        self.d = reference.d

    @property
    def move_time(self) -> float:
        """The nominal duration of the reference [s]."""
        return self._ref.duration

    @property
    def trajectory(self) -> RestToRestTrajectory:
        """The feed-forward reference."""
        return self._ref

    def reference(self, t):
        """``(z*, F*)`` at time(s) ``t``.

        Parameters
        ----------
        t : float or array_like
            Time(s) [s].
        """
        return self._ref(t)

    def output(self, t, z, s):
        """The force: feed-forward plus feedback, limited.

        Parameters
        ----------
        t : float
            Time [s].
        z : ndarray
            Plant state ``(theta, theta_dot, x, x_dot)``.
        s : ndarray
            Internal states (none, or ``F_last`` when sampled).
        """
        zr, F = self._ref(t)
        if self.K is not None:
            F = F - float(self.K @ (np.asarray(z, dtype=float) - zr))
        if self.force_limit is not None:
            F = min(max(F, -self.force_limit), self.force_limit)
        return float(F)

    def step(self, t, z, s):
        """Sampled mode: the next internal state, the force applied now.

        Parameters
        ----------
        t : float
            Time [s].
        z : ndarray
            Plant state.
        s : ndarray
            Internal states ``(F_last,)``.
        """
        return np.array([self.output(t, z, s)])

    def breakpoints(self):
        """The end of the move (the feed-forward's derivatives may jump there)."""
        return (self._ref.duration,)

    def signals(self, t, Z, S):
        """The references ``theta_ref, x_ref`` [rad, m] and the feed-forward ``F_ff`` [N].

        Parameters
        ----------
        t : ndarray, shape (N,)
            Sample times [s].
        Z : ndarray, shape (4, N)
            Plant states.
        S : ndarray, shape (n_states, N)
            Internal states.
        """
        zr, F = self._ref(np.asarray(t, dtype=float))
        return {
            "theta_ref": (zr[0], "rad"),
            "theta_ref_dot": (zr[1], "rad/s"),
            "x_ref": (zr[2], "m"),
            "x_ref_dot": (zr[3], "m/s"),
            "F_ff": (F, "N"),
        }


def make_controller(
    model: NumericModel,
    d: float,
    force_limit: float | None = 2.0,
    *,
    duration: float | None = None,
    feedback: bool = True,
    trajectory: str = "nonlinear",
    smoothness: int = 4,
    headroom: float = 0.0,
    Q=None,
    R=None,
    Ts: float | None = None,
) -> FlatnessController:
    """A flatness-based rest-to-rest controller for a move of ``d`` from rest at x = 0.

    Parameters
    ----------
    model : NumericModel
        The (nominal) crane with the force input, e.g. ``crane_model(params, "forced")``.
    d : float
        Distance [m], finite and nonzero.
    force_limit : float or None, default 2
        ``|F|`` limit [N] (> 0), applied to the total force; ``None``: no limit (then
        ``duration`` is required).
    duration : float or None
        Duration of the reference [s], > 0; ``None``: the shortest whose peak
        feed-forward force is within ``(1 - headroom) * force_limit``
        (:func:`shortest_duration`).
    feedback : bool, default True
        State feedback ``-K (z - z*)`` with the LQR gain of the linearised model.
    trajectory : {"nonlinear", "linear"}, default "nonlinear"
        Feed-forward exact for the nonlinear model, or for the linearised one.
    smoothness : int, default 4
        Zero derivatives of the profile at both ends, 3..8 (4: continuous force).
    headroom : float, default 0
        Fraction of the force limit kept for the feedback when ``duration`` is
        chosen automatically, 0 <= headroom < 1.
    Q, R : array_like, optional
        LQR weights for :func:`gantrylab.control.lqr.lqr_gain`; default
        ``Q = diag(DEFAULT_Q) = diag(3e4, 1, 3e3, 30)``, ``R = 1`` (tuned for
        residual sway with the rope length 20 % off, module notes).
    Ts : float or None
        Sampling period [s] (zero-order hold); ``None``: continuous.

    Returns
    -------
    FlatnessController
        With ``move_time`` (the nominal duration [s]) and ``reference(t) -> (z*, F*)``.

    Raises
    ------
    OptionError
        On a bad option (named, with its allowed range).

    Examples
    --------
    >>> from gantrylab import CraneParams, crane_model, simulate
    >>> m = crane_model(CraneParams.preset("paper"), "forced")
    >>> ctl = make_controller(m, 0.5, 2.0)
    >>> res = simulate(m, (0.0, 4.0), m.state(), controller=ctl)
    >>> bool(abs(res["x"][-1] - 0.5) < 1e-3)
    True
    """
    from gantrylab.control.lqr import lqr_gain

    _check_model(model, "make_controller")
    d = _checks.number("d", d, nonzero=True, unit="m", words=_checks.RANGE)
    force_limit = _checks.positive("force_limit", force_limit, unit="N", none=True, words=_checks.RANGE)
    if not isinstance(feedback, bool):
        raise OptionError(f"feedback = {feedback!r} is invalid; allowed: True or False")
    _checks.positive("Ts", Ts, unit="s", none=True, words=_checks.RANGE)
    K = None
    if feedback:  # the cheap checks and the gain first, the duration search after
        K = lqr_gain(model, Q=np.diag(DEFAULT_Q) if Q is None else Q, R=R).K
    elif Q is not None or R is not None:
        raise OptionError("Q and R are the feedback's weights; allowed with feedback = True only")
    if duration is None:
        if force_limit is None:
            raise OptionError(
                "duration = None needs a force_limit; allowed: a duration > 0 [s] or a force_limit > 0 [N]"
            )
        duration = shortest_duration(
            model, d, force_limit, trajectory=trajectory, smoothness=smoothness, headroom=headroom
        )
    else:
        _checks.number("headroom", headroom, 0.0, 1.0, low_open=False, allowed=_HEADROOM, words=_checks.RANGE)
    ref = rest_to_rest_trajectory(model, d, duration, trajectory=trajectory, smoothness=smoothness)
    return FlatnessController(ref, K=K, force_limit=force_limit, Ts=Ts)
