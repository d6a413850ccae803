r"""LQR state feedback on the linearised crane, tracking a reference path.

:func:`lqr_gain` solves the continuous algebraic Riccati equation of the
linearised forced crane (python-control's :func:`control.lqr`) and reports its
residual.  :class:`LQRTracker` applies :math:`F = -K (z - z^*)` with
:math:`z^* = (\theta^*, \dot\theta^*, x^*, \dot x^*)` from the same path and sway
reference as the paper's law (the sway reference integrated as internal states),
so it plugs into :func:`gantrylab.simulate` like every controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gantrylab.control.base import Controller
from gantrylab.control.path import TanhPath
from gantrylab.errors import OptionError
from gantrylab.model.numeric import NumericModel

__all__ = ["LQRDesign", "lqr_gain", "LQRTracker"]


@dataclass(frozen=True)
class LQRDesign:
    """An LQR design: gain, Riccati solution, closed-loop eigenvalues and the residual.

    Attributes
    ----------
    K : ndarray, shape (1, 4)
        State-feedback gain, ``F = -K z``.
    P : ndarray, shape (4, 4)
        Stabilising solution of the Riccati equation.
    eigenvalues : ndarray
        Eigenvalues of ``A - B K``.
    riccati_residual : float
        max ``|A^T P + P A - P B R^-1 B^T P + Q|``.
    Q, R : ndarray
        Weights.
    """

    K: np.ndarray
    P: np.ndarray
    eigenvalues: np.ndarray
    riccati_residual: float
    Q: np.ndarray
    R: np.ndarray


def lqr_gain(model: NumericModel, Q=None, R=None) -> LQRDesign:
    """LQR gain of the linearised crane about the hanging equilibrium.

    Parameters
    ----------
    model : NumericModel
        The forced crane.
    Q : array_like, shape (4, 4) or (4,), optional
        State weight (a vector means a diagonal); default ``diag(1, 0.1, 100, 1)``.
    R : float or array_like, optional
        Input weight; default 1.

    Raises
    ------
    OptionError
        On weights of the wrong shape or not positive (semi)definite.
    """
    import control as ct

    from gantrylab.model.linearize import linearize

    Q = np.diag([1.0, 0.1, 100.0, 1.0]) if Q is None else np.asarray(Q, dtype=float)
    if Q.ndim == 1:
        Q = np.diag(Q)
    R = np.array([[1.0]]) if R is None else np.atleast_2d(np.asarray(R, dtype=float))
    if Q.shape != (4, 4) or R.shape != (1, 1):
        raise OptionError(f"Q must be 4x4 (or 4 diagonal entries) and R 1x1; got {Q.shape} and {R.shape}")
    if np.min(np.linalg.eigvalsh((Q + Q.T) / 2)) < 0 or R[0, 0] <= 0:
        raise OptionError("Q must be positive semidefinite and R > 0")
    P_ = linearize(model)
    A, B = np.asarray(P_.A), np.asarray(P_.B)
    K, P, E = ct.lqr(A, B, Q, R)
    K, P = np.asarray(K), np.asarray(P)
    res = A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T) @ P + Q
    return LQRDesign(K=K, P=P, eigenvalues=np.asarray(E), riccati_residual=float(np.abs(res).max()), Q=Q, R=R)


class LQRTracker(Controller):
    """State feedback ``F = -K (z - z*)`` along the tanh path, with the paper's sway reference.

    Parameters
    ----------
    model : NumericModel
        The forced crane.
    design : LQRDesign
        From :func:`lqr_gain`.
    path : TanhPath
        The cart's reference.
    limit : float, optional
        Force limit ``|F|`` [N].
    Ts : float, optional
        Sampling period [s] (zero-order hold); ``None``: continuous.
    """

    state_names = ("theta_ref", "theta_ref_dot")
    state_units = {"theta_ref": "rad", "theta_ref_dot": "rad/s"}

    def __init__(
        self,
        model: NumericModel,
        design: LQRDesign,
        path: TanhPath,
        limit: float | None = None,
        Ts: float | None = None,
    ) -> None:
        if model.n_inputs != 1:
            raise OptionError("LQRTracker needs a crane with the force input (config 'forced' or 'full')")
        self.model, self.K, self.path, self.limit, self.Ts = model, design.K[0].copy(), path, limit, Ts
        self._fns, self._p = model.functions, model.p

    def _ref(self, t, s):
        x, v, a, _ = self.path.at(t)
        return x, v, a

    def output(self, t, z, s):
        x, v, _ = self._ref(t, s)
        zr = np.array([s[0], s[1], x, v])
        F = float(-self.K @ (np.asarray(z) - zr))
        if self.limit is not None:
            F = min(max(F, -self.limit), self.limit)
        return F

    def derivative(self, t, z, s):
        x, v, a = self._ref(t, s)
        q = np.array([s[0], x])
        qd = np.array([s[1], v])
        Mm = self._fns.mass_matrix(q, self._p)
        f = self._fns.forcing(q, qd, np.zeros(1), self._p)
        return np.array([s[1], (f[0] - Mm[0, 1] * a) / Mm[0, 0]])

    def signals(self, t, Z, S):
        D = self.path.derivatives(t)
        return {
            "x_ref": (D[0], "m"),
            "x_ref_dot": (D[1], "m/s"),
            "theta_ref": (S[0], "rad"),
            "theta_ref_dot": (S[1], "rad/s"),
        }
