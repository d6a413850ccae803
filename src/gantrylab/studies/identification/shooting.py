r"""Shooting segments: the crane integrated from many initial states at once, with sensitivities.

Each segment starts from its own state :math:`s_k` and runs :math:`L` fixed steps of the classical
Runge-Kutta scheme at the log's sample period :math:`h`, the input held over each sample (a
zero-order hold, as a drive receives it).  The sensitivities
:math:`S = \partial w/\partial(s_k, \vartheta)` obey the variational equation
:math:`\dot S = J_w S + [0, J_\vartheta]`, integrated with the same stages, so they are the exact
derivatives of the discrete scheme.  All segments advance together: every stage is one call of the
plant's vectorised derivatives (:meth:`IdPlant.derivatives`) over all of them.

The integrated state :math:`w` is the crane's state, followed (with a drive lag) by the force on
each input, :math:`\dot F = a F + b u` (:func:`~gantrylab.studies.identification.plant.drive_lag`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gantrylab.studies.identification.plant import IdPlant, drive_lag

__all__ = ["Dynamics", "integrate_segments"]


@dataclass(frozen=True)
class Dynamics:
    """What the integration needs besides the states: the parameters and which ones are free.

    Attributes
    ----------
    plant : IdPlant
    p : ndarray
        Every model parameter's value.
    free : ndarray of int
        Indices into ``p`` of the free model parameters.
    tau : float or None
        The drive lag's time constant [s]; None: no drive lag (the log's input is the force).
    tau_free : bool
        The lag is a free parameter (its sensitivity follows the free model parameters).
    """

    plant: IdPlant
    p: np.ndarray
    free: np.ndarray
    tau: float | None = None
    tau_free: bool = False

    @property
    def n_states(self) -> int:
        """Size of the integrated state."""
        return 2 * self.plant.n + (self.plant.m if self.tau is not None else 0)

    @property
    def n_params(self) -> int:
        """Number of parameters the sensitivities follow."""
        return len(self.free) + (1 if self.tau_free else 0)

    def rates(self, w, u, jacobians: bool = True):
        """``wdot`` of shape (nw, K), with ``J_w`` (nw, nw, K) and ``J_p`` (nw, n_params, K)."""
        pl = self.plant
        nz, m = 2 * pl.n, pl.m
        force = w[nz:] if self.tau is not None else u
        out = pl.derivatives(w[:nz], force, self.p, self.free, jacobians=jacobians)
        if self.tau is None:
            return (out[0], out[1], out[3]) if jacobians else out
        a, b, da, db = drive_lag(self.tau)
        fdot = a * w[nz:] + b * u
        if not jacobians:
            return np.concatenate([out, fdot])
        zdot, dz, du, dp = out
        K = w.shape[1]
        nw = self.n_states
        J = np.zeros((nw, nw, K))
        J[:nz, :nz] = dz
        J[:nz, nz:] = du
        J[nz:, nz:] = a * np.eye(m)[..., None]
        Jp = np.zeros((nw, self.n_params, K))
        Jp[:nz, : len(self.free)] = dp
        if self.tau_free:
            Jp[nz:, -1] = da * w[nz:] + db * u
        return np.concatenate([zdot, fdot]), J, Jp


def integrate_segments(dyn: Dynamics, s0: np.ndarray, u: np.ndarray, h: float, sensitivities: bool = True):
    """Integrate ``K`` segments of ``L`` steps from their initial states.

    Parameters
    ----------
    dyn : Dynamics
        The model and its parameters.
    s0 : ndarray, shape (nw, K)
        Each segment's initial integrated state.
    u : ndarray, shape (L, m, K)
        The input held over each step.
    h : float
        The step (the log's sample period) [s].
    sensitivities : bool
        Also integrate the sensitivities.

    Returns
    -------
    w : ndarray, shape (L + 1, nw, K)
        The states at the segment's samples (the first is ``s0``).
    S : ndarray, shape (L + 1, nw, nw + n_params, K)
        Their sensitivities to the initial state and the parameters (only with ``sensitivities``).
    """
    L = u.shape[0]
    nw, K = s0.shape
    npar = dyn.n_params
    w = np.empty((L + 1, nw, K))
    w[0] = s0
    if not sensitivities:
        for i in range(L):
            x, ui = w[i], u[i]
            k1 = dyn.rates(x, ui, False)
            k2 = dyn.rates(x + 0.5 * h * k1, ui, False)
            k3 = dyn.rates(x + 0.5 * h * k2, ui, False)
            k4 = dyn.rates(x + h * k3, ui, False)
            w[i + 1] = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return w
    S = np.zeros((L + 1, nw, nw + npar, K))
    S[0, :, :nw] = np.eye(nw)[..., None]

    def stage(x, Sx, ui):
        f, J, Jp = dyn.rates(x, ui)
        dS = np.einsum("ijK,jkK->ikK", J, Sx)
        dS[:, nw:] += Jp
        return f, dS

    for i in range(L):
        x, Si, ui = w[i], S[i], u[i]
        k1, K1 = stage(x, Si, ui)
        k2, K2 = stage(x + 0.5 * h * k1, Si + 0.5 * h * K1, ui)
        k3, K3 = stage(x + 0.5 * h * k2, Si + 0.5 * h * K2, ui)
        k4, K4 = stage(x + h * k3, Si + h * K3, ui)
        w[i + 1] = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        S[i + 1] = Si + h / 6.0 * (K1 + 2 * K2 + 2 * K3 + K4)
    return w, S
