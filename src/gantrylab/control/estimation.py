r"""Kalman filters on the crane's generated model: an extended and an unscented one, sample by sample.

Both filters estimate the whole state :math:`z` of a crane (the paper's
:class:`~gantrylab.model.numeric.NumericModel` or a family member's
:class:`~gantrylab.model.family.numeric.MemberModel`) from a few measured
channels, with the plant inputs :math:`u` known (the commands of an ideal
drive).  The model is the continuous one with white process noise,

.. math::

    \dot z = f(z, u) + B(z)\,w_u + G(z)\,w_q, \qquad
    G(z) = \begin{pmatrix} 0 \\ M(q)^{-1} \end{pmatrix},

:math:`w_u` a force on each input (spectral density ``input_noise``
[N²·s]: a drive's force error, friction the model lacks) and :math:`w_q` a
generalised force on the coordinates (``process_noise``, a matrix of
spectral densities: a wind on the load), sampled at :math:`t_k = t_0 + kT_s`
with the inputs held over a period.  The measurements are channels of the
state read with an offset and white noise,

.. math::

    y_{k,i} = z_{c_i}(t_k) + o_i + v_{k,i}, \qquad v_{k,i} \sim N(0, r_i),

each channel (:class:`Reading`) at every sample or at a period of its own (a
camera's frames, a whole number of samples).

**Prediction.**  The mean goes one period on by ``substeps`` RK4 steps of
:math:`\dot z = f(z, u)` (the model's generated right-hand side).  The
covariance of the extended filter goes by the exact discretisation of the
model linearised at the period's start, :math:`A = \partial f/\partial z` from
the generated Jacobians, with Van Loan's matrix exponential (C. F. Van Loan,
*Computing integrals involving the matrix exponential*, IEEE Trans. Automatic
Control 23(3), 1978):

.. math::

    \exp\!\left(\begin{pmatrix} -A & W_c \\ 0 & A^T \end{pmatrix} T_s\right)
    = \begin{pmatrix} \cdot & \Phi^{-1} Q_d \\ 0 & \Phi^T \end{pmatrix},
    \qquad P^- = \Phi P \Phi^T + Q_d,

:math:`W_c = B S_u B^T + G S_q G^T`.  It is chosen over the sensitivity of the
RK4 step because it gives the transition :math:`\Phi` and the noise's
covariance :math:`Q_d = \int_0^{T_s} e^{A\tau} W_c e^{A^T\tau} d\tau` from the
same exponential, both exact for the linearised model whatever the period,
at the cost of one exponential of a :math:`4n \times 4n` matrix (``n``
coordinates); over a control period (a few hundredths of a sway period) the
linearisation at the start differs from the RK4 step's own sensitivity by
far less than the covariances it propagates.

The unscented filter (S. J. Julier and J. K. Uhlmann, *Unscented filtering and
nonlinear estimation*, Proc. IEEE 92(3), 2004; the scaled weights of E. A. Wan
and R. van der Merwe, *The unscented Kalman filter for nonlinear estimation*,
IEEE AS-SPCC 2000) propagates :math:`2N + 1` sigma points
:math:`\hat z,\ \hat z \pm (\sqrt{(N+\lambda)P})_i`,
:math:`\lambda = \alpha^2(N + \kappa) - N`, each by the same RK4 steps, and
forms the predicted mean and covariance with the weights
:math:`W^m_0 = \lambda/(N+\lambda)`, :math:`W^c_0 = W^m_0 + 1 - \alpha^2 + \beta`,
:math:`W_i = 1/(2(N+\lambda))`; the process noise enters additively, with the
:math:`Q_d` above at the mean.

**Update.**  The measurement model is linear in the state, so its unscented
transform is exact and both filters update as the Kalman filter does, in
Joseph's form: :math:`S = HP^-H^T + R`, :math:`K = P^-H^TS^{-1}`,
:math:`\hat z = \hat z^- + K(y - H\hat z^- - o)`,
:math:`P = (I - KH)P^-(I - KH)^T + KRK^T`.

Latency is not modelled: a reading is taken as the state at the sample that
reports it (:func:`gantrylab.sim.observers.readings` refuses a delayed sensor).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from gantrylab import _checks
from gantrylab.errors import OptionError
from gantrylab.model.family.linear import linearize as member_linearize
from gantrylab.model.family.numeric import MemberModel
from gantrylab.model.numeric import NumericModel

__all__ = ["Reading", "ExtendedKalmanFilter", "UnscentedKalmanFilter", "van_loan", "nees_band"]


@dataclass(frozen=True)
class Reading:
    """One measured channel: which state it reads, its noise variance, offset and period.

    Parameters
    ----------
    name : str
        The state channel read (``"x"``, ``"theta"``...).
    variance : float
        Variance of the reading's error [unit²], > 0 (an encoder's quantisation
        :math:`q^2/12` plus its noise's variance).
    offset : float
        The reading's mean error [unit]: :math:`-q/2` for an encoder that
        counts down to the last count passed, 0 for one that rounds.
    every : int
        The reading comes at every ``every``-th sample (a camera slower than
        the controller), >= 1.
    """

    name: str
    variance: float
    offset: float = 0.0
    every: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise OptionError(f"reading name = {_checks.show(self.name)} is invalid; allowed: a state channel's name")
        object.__setattr__(
            self, "variance", _checks.positive(f"reading {self.name} variance", self.variance, words=_checks.RANGE)
        )
        object.__setattr__(self, "offset", _checks.number(f"reading {self.name} offset", self.offset))
        object.__setattr__(self, "every", _checks.integer(f"reading {self.name} every", self.every, 1, 10**6))


def van_loan(A: np.ndarray, W: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    r"""The exact discretisation of :math:`\dot z = Az + w`, :math:`E[w w^T] = W\delta`, over ``Ts``.

    Parameters
    ----------
    A : ndarray, shape (N, N)
        The state matrix.
    W : ndarray, shape (N, N)
        The noise's spectral density matrix (symmetric, >= 0).
    Ts : float
        The period [s].

    Returns
    -------
    Phi : ndarray, shape (N, N)
        :math:`e^{AT_s}`.
    Qd : ndarray, shape (N, N)
        :math:`\int_0^{T_s} e^{A\tau} W e^{A^T\tau} d\tau` (symmetrised).

    Examples
    --------
    A random walk: :math:`Q_d = W T_s`.

    >>> Phi, Qd = van_loan(np.zeros((1, 1)), np.array([[2.0]]), 0.5)
    >>> float(Phi[0, 0]), float(Qd[0, 0])
    (1.0, 1.0)
    """
    N = A.shape[0]
    C = np.zeros((2 * N, 2 * N))
    C[:N, :N] = -A
    C[:N, N:] = W
    C[N:, N:] = A.T
    E = _expm(C * Ts)
    Phi = E[N:, N:].T
    Qd = Phi @ E[:N, N:]
    return Phi, (Qd + Qd.T) / 2


def _expm(X: np.ndarray) -> np.ndarray:
    r"""The matrix exponential by scaling and squaring of its Taylor series.

    :math:`e^X = (e^{X/2^s})^{2^s}` with :math:`s` the least integer that brings
    :math:`\|X\|_1/2^s` to at most 1/2, and :math:`e^{Y}` summed to the 14th
    power, whose remainder is below :math:`0.5^{15}/15! \approx 2\cdot10^{-17}`
    of :math:`\|e^Y\|`.  A control period's matrices are small (a few
    entries of :math:`\|AT_s\| \lesssim 1`), and for them this costs a few
    dozen small products, where :func:`scipy.linalg.expm` goes through compiled
    routines whose thread pool, on a loaded machine, costs more than the sum.
    """
    norm = float(np.abs(X).sum(axis=0).max())
    s = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    Y = X / 2.0**s
    E = np.eye(X.shape[0])
    term = np.eye(X.shape[0])
    for k in range(1, 15):
        term = term @ Y / k
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def nees_band(dof: int, samples: int = 1, probability: float = 0.95) -> tuple[float, float]:
    r"""The two-sided chi-square band of the normalised estimation error squared.

    For a consistent filter the NEES :math:`\epsilon_k = e_k^T P_k^{-1} e_k` of an
    ``dof``-dimensional error is :math:`\chi^2_{dof}`; its mean over ``samples``
    independent runs is :math:`\chi^2_{M\,dof}/M` (Y. Bar-Shalom, X. R. Li and
    T. Kirubarajan, *Estimation with Applications to Tracking and Navigation*,
    Wiley 2001, Section 5.4.2).

    Parameters
    ----------
    dof : int
        The error's dimension, >= 1.
    samples : int
        The number of runs averaged, :math:`M` >= 1.
    probability : float
        The band's probability, in (0, 1).

    Returns
    -------
    (float, float)
        The band's ends for the (mean) NEES.

    Examples
    --------
    >>> lo, hi = nees_band(4)
    >>> round(lo, 3), round(hi, 2)
    (0.484, 11.14)
    """
    from scipy.stats import chi2

    dof = _checks.integer("dof", dof, 1)
    samples = _checks.integer("samples", samples, 1)
    p = _checks.number("probability", probability, 0.0, 1.0, words=_checks.RANGE)
    a = (1 - p) / 2
    return float(chi2.ppf(a, dof * samples) / samples), float(chi2.ppf(1 - a, dof * samples) / samples)


class _Dynamics:
    """What a filter needs of a crane model: its state, right-hand side, Jacobians and mass matrix."""

    def __init__(self, model) -> None:
        if isinstance(model, NumericModel):
            if model.n_inputs == 0:
                raise OptionError("the model has no input; allowed: a crane with the force (config 'forced' or 'full')")
            self.member = False
            self.q = np.arange(0, 2 * model.n, 2)
            self.qd = np.arange(1, 2 * model.n, 2)
            self.m = model.n_inputs
            self.rest = np.zeros(2 * model.n)
        elif isinstance(model, MemberModel):
            if model.m == 0:
                raise OptionError("the member has no input; allowed: a member with travel or hoist inputs")
            self.member = True
            self.q = np.arange(model.n)
            self.qd = np.arange(model.n, 2 * model.n)
            self.m = model.m
            self.rest = model.state()
        else:
            raise OptionError(f"model is a {type(model).__name__}; allowed: a NumericModel or a MemberModel")
        self.model = model
        self.n = model.n
        self.state_names = tuple(model.state_names)
        self.input_names = tuple(model.input_names)

    def rhs(self, z, u) -> np.ndarray:
        return self.model.rhs(0.0, z, u)

    def jacobian(self, z, u) -> tuple[np.ndarray, np.ndarray]:
        if self.member:
            return member_linearize(self.model, z, u)
        return self.model.jacobian(z, u)

    def noise_input(self, z) -> np.ndarray:
        """:math:`G(z)`: a generalised force's effect on the state's derivative, shape (2n, n)."""
        G = np.zeros((2 * self.n, self.n))
        G[self.qd] = np.linalg.inv(np.asarray(self.model.mass_matrix(z[self.q]), dtype=float).reshape(self.n, self.n))
        return G


def _matrix(name: str, value, size: int, what: str) -> np.ndarray:
    """A symmetric positive-semidefinite (size, size) matrix from a matrix or its diagonal."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise OptionError(f"{name} = {_checks.show(value)} is invalid; allowed: {what}") from None
    if a.ndim == 0 and size == 1 or a.ndim == 1 and a.size == size:
        a = np.diag(a.reshape(size))
    if a.shape != (size, size) or not np.all(np.isfinite(a)):
        raise OptionError(f"{name} has the shape {a.shape}; allowed: {what}, finite")
    if not np.allclose(a, a.T, rtol=1e-12, atol=0.0) or np.min(np.linalg.eigvalsh((a + a.T) / 2)) < -1e-12 * max(
        1.0, float(np.abs(a).max())
    ):
        raise OptionError(f"{name} is not symmetric positive semidefinite; allowed: {what}")
    return (a + a.T) / 2


class _KalmanFilter:
    """The common part of the two filters: options, process noise, the Kalman update."""

    def __init__(
        self,
        model,
        readings: Sequence[Reading],
        Ts: float,
        *,
        input_noise=None,
        process_noise=None,
        substeps: int = 4,
    ) -> None:
        dyn = _Dynamics(model)
        self.dynamics = dyn
        self.model = model
        self.Ts = _checks.positive("Ts", Ts, unit="s", words=_checks.RANGE)
        self.substeps = _checks.integer("substeps", substeps, 1, 10**4)
        readings = _as_readings(readings)
        if not readings:
            raise OptionError("readings: none given; allowed: at least one Reading of a state channel")
        for r in readings:
            if not isinstance(r, Reading):
                raise OptionError(f"reading {_checks.show(r)} is a {type(r).__name__}; allowed: a Reading")
            if r.name not in dyn.state_names:
                raise OptionError(f"reading {r.name!r}: no such state; allowed: one of {', '.join(dyn.state_names)}")
        names = [r.name for r in readings]
        if len(set(names)) != len(names):
            raise OptionError(f"readings {', '.join(names)}: a channel twice; allowed: each state at most once")
        self.readings = readings
        self.state_names = dyn.state_names
        self.N = 2 * dyn.n
        self._rows = np.array([dyn.state_names.index(r.name) for r in readings])
        self._var = np.array([r.variance for r in readings])
        self._off = np.array([r.offset for r in readings])
        self._every = np.array([r.every for r in readings])
        m, n = dyn.m, dyn.n
        self.input_noise = (
            np.zeros((m, m))
            if input_noise is None
            else _matrix("input_noise", input_noise, m, f"{m} spectral densities >= 0 [N^2 s], one per input")
        )
        self.process_noise = (
            np.zeros((n, n))
            if process_noise is None
            else _matrix("process_noise", process_noise, n, f"a ({n}, {n}) spectral density matrix of the coordinates")
        )
        if not self.input_noise.any() and not self.process_noise.any():
            raise OptionError("input_noise and process_noise are both zero; allowed: some process noise (> 0)")

    def __repr__(self) -> str:
        meas = ", ".join(r.name for r in self.readings)
        return f"{type(self).__name__}(measures {meas}, Ts={self.Ts:g} s, RK4 x{self.substeps})"

    # -- the model over one period -----------------------------------------------------------------
    def _u(self, u) -> np.ndarray:
        u = np.atleast_1d(np.asarray(u, dtype=float)).reshape(-1)
        if u.shape != (self.dynamics.m,) or not np.all(np.isfinite(u)):
            raise OptionError(
                f"u = {_checks.show(u.tolist())} is invalid; allowed: {self.dynamics.m} finite inputs "
                f"({', '.join(self.dynamics.input_names)})"
            )
        return u

    def propagate(self, z, u) -> np.ndarray:
        """The state one period on: ``substeps`` RK4 steps of the model with ``u`` held.

        Parameters
        ----------
        z : ndarray, shape (N,)
            The state now.
        u : array_like
            The inputs over the period.
        """
        f = self.dynamics.rhs
        h = self.Ts / self.substeps
        z = np.asarray(z, dtype=float)
        for _ in range(self.substeps):
            k1 = f(z, u)
            k2 = f(z + h / 2 * k1, u)
            k3 = f(z + h / 2 * k2, u)
            k4 = f(z + h * k3, u)
            z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return z

    def discretised(self, z, u) -> tuple[np.ndarray, np.ndarray]:
        """``(Phi, Qd)`` of the model linearised at ``(z, u)`` over one period (:func:`van_loan`).

        Parameters
        ----------
        z : ndarray, shape (N,)
            The state.
        u : array_like
            The inputs.
        """
        A, B = self.dynamics.jacobian(z, u)
        B = np.asarray(B, dtype=float).reshape(self.N, self.dynamics.m)
        G = self.dynamics.noise_input(z)
        W = B @ self.input_noise @ B.T + G @ self.process_noise @ G.T
        return van_loan(np.asarray(A, dtype=float), W, self.Ts)

    # -- the update --------------------------------------------------------------------------------
    def fresh(self, k: int) -> np.ndarray:
        """Which readings come at sample ``k`` (a boolean mask over :attr:`readings`).

        Parameters
        ----------
        k : int
            The sample's number from the start (0 at ``t0``).
        """
        return (int(k) % self._every) == 0

    def update(self, z, P, y, k: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The estimate after the readings of sample ``k`` (Joseph's form).

        Parameters
        ----------
        z : ndarray, shape (N,)
            The predicted state.
        P : ndarray, shape (N, N)
            Its covariance.
        y : array_like
            The readings, in the order of :attr:`readings` (a stale one is ignored).
        k : int
            The sample's number (which readings are fresh, :meth:`fresh`).

        Returns
        -------
        (ndarray, ndarray)
            The corrected state and covariance.
        """
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.shape != (len(self.readings),) or not np.all(np.isfinite(y)):
            raise OptionError(
                f"y = {_checks.show(y.tolist())} is invalid; allowed: {len(self.readings)} finite readings "
                f"({', '.join(r.name for r in self.readings)})"
            )
        use = self.fresh(k)
        if not use.any():
            return np.array(z, dtype=float), np.array(P, dtype=float)
        rows = self._rows[use]
        H = np.zeros((rows.size, self.N))
        H[np.arange(rows.size), rows] = 1.0
        R = np.diag(self._var[use])
        S = H @ P @ H.T + R
        K = np.linalg.solve(S, H @ P).T
        innovation = y[use] - z[rows] - self._off[use]
        z = z + K @ innovation
        I_KH = np.eye(self.N) - K @ H
        P = I_KH @ P @ I_KH.T + K @ R @ K.T
        return z, (P + P.T) / 2

    def predict(self, z, P, u) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - each filter has its own
        raise NotImplementedError


class ExtendedKalmanFilter(_KalmanFilter):
    """The extended Kalman filter of a crane (module notes).

    Parameters
    ----------
    model : NumericModel or MemberModel
        The crane, with its inputs.
    readings : sequence of Reading, or mapping of str to float
        The measured channels (a mapping: channel name to variance, no offset, every sample).
    Ts : float
        The sample period [s], > 0.
    input_noise : array_like, optional
        Spectral densities [N²·s] of a white force on each input (a vector, or an
        (m, m) matrix).
    process_noise : array_like, optional
        Spectral density matrix of a white generalised force on the coordinates
        (an (n, n) matrix, or its diagonal).  Some process noise must be given.
    substeps : int
        RK4 steps of the mean per period, >= 1 (default 4).

    Examples
    --------
    >>> from gantrylab import CraneParams, crane_model
    >>> m = crane_model(CraneParams.preset("light"), "forced")
    >>> ekf = ExtendedKalmanFilter(m, [Reading("x", 1e-8)], 0.01, input_noise=[1e-3])
    >>> z, P = ekf.predict(np.zeros(4), 1e-4 * np.eye(4), [0.1])
    >>> z, P = ekf.update(z, P, [0.0])
    >>> P.shape
    (4, 4)
    """

    def predict(self, z, P, u) -> tuple[np.ndarray, np.ndarray]:
        """The state and covariance one period on, the inputs ``u`` held.

        Parameters
        ----------
        z : ndarray, shape (N,)
            The estimate now.
        P : ndarray, shape (N, N)
            Its covariance.
        u : array_like
            The inputs over the period.
        """
        u = self._u(u)
        z = np.asarray(z, dtype=float)
        Phi, Qd = self.discretised(z, u)
        P = Phi @ P @ Phi.T + Qd
        return self.propagate(z, u), (P + P.T) / 2


class UnscentedKalmanFilter(_KalmanFilter):
    """The unscented Kalman filter of a crane (module notes): sigma points through the RK4 steps.

    Parameters
    ----------
    model, readings, Ts, input_noise, process_noise, substeps
        As for :class:`ExtendedKalmanFilter`.
    alpha : float
        The sigma points' spread, in (0, 1] (default 1).
    beta : float
        Prior knowledge of the distribution, >= 0 (2 for a Gaussian, the default).
    kappa : float
        Secondary scaling, >= 0 (default 0).
    """

    def __init__(
        self,
        model,
        readings: Sequence[Reading],
        Ts: float,
        *,
        input_noise=None,
        process_noise=None,
        substeps: int = 4,
        alpha: float = 1.0,
        beta: float = 2.0,
        kappa: float = 0.0,
    ) -> None:
        super().__init__(model, readings, Ts, input_noise=input_noise, process_noise=process_noise, substeps=substeps)
        self.alpha = _checks.number("alpha", alpha, 0.0, 1.0, high_open=False, words=_checks.RANGE)
        self.beta = _checks.nonnegative("beta", beta, words=_checks.RANGE)
        self.kappa = _checks.nonnegative("kappa", kappa, words=_checks.RANGE)
        N = self.N
        lam = self.alpha**2 * (N + self.kappa) - N
        self._scale = N + lam
        wm = np.full(2 * N + 1, 1.0 / (2 * self._scale))
        wc = wm.copy()
        wm[0] = lam / self._scale
        wc[0] = wm[0] + 1 - self.alpha**2 + self.beta
        self.weights_mean, self.weights_cov = wm, wc

    def sigma_points(self, z, P) -> np.ndarray:
        """The 2N + 1 sigma points of ``(z, P)`` as the rows of an array.

        Parameters
        ----------
        z : ndarray, shape (N,)
            The mean.
        P : ndarray, shape (N, N)
            The covariance (positive definite).
        """
        try:
            L = np.linalg.cholesky(self._scale * np.asarray(P, dtype=float))
        except np.linalg.LinAlgError:
            raise OptionError("P is not positive definite; allowed: a covariance with every eigenvalue > 0") from None
        z = np.asarray(z, dtype=float)
        return np.vstack([z, z + L.T, z - L.T])

    def predict(self, z, P, u) -> tuple[np.ndarray, np.ndarray]:
        """The state and covariance one period on, the inputs ``u`` held.

        Parameters
        ----------
        z : ndarray, shape (N,)
            The estimate now.
        P : ndarray, shape (N, N)
            Its covariance.
        u : array_like
            The inputs over the period.
        """
        u = self._u(u)
        X = self.sigma_points(z, P)
        Y = np.array([self.propagate(x, u) for x in X])
        mean = self.weights_mean @ Y
        D = Y - mean
        _, Qd = self.discretised(np.asarray(z, dtype=float), u)
        Pn = (D * self.weights_cov[:, None]).T @ D + Qd
        return mean, (Pn + Pn.T) / 2


def _as_readings(readings) -> tuple[Reading, ...]:
    """Readings from a sequence of Reading or a mapping ``name -> variance``."""
    if isinstance(readings, Mapping):
        return tuple(Reading(k, v) for k, v in readings.items())
    return tuple(readings)
