r"""State feedback on an estimate: a Kalman filter and a full-state controller as one sampled controller.

:class:`ObservedController` runs a full-state controller (an
:class:`~gantrylab.control.lqr.LQRTracker`, a
:class:`~gantrylab.control.member_lqr.MemberRegulator`, any gantrylab
controller that reads the whole state) on the estimate of a filter of
:mod:`gantrylab.control.estimation`, so that it needs only the channels the
filter reads (the cart's encoder) and the commands it sends itself.  At the
sample :math:`t_k = t_0 + kT_s`, with the readings :math:`y_k`:

1. the filter corrects its prediction :math:`(\hat z_k^-, P_k^-)` with the
   fresh readings: :math:`(\hat z_k, P_k)`;
2. the command is the inner controller's at the estimate,
   :math:`u_k = h(t_k, \hat z_k, s_k)`; its own state steps to :math:`s_{k+1}`
   (its :meth:`~gantrylab.control.base.Controller.step` if it is sampled, else
   :func:`~gantrylab.control.protocol.held_rk4_step` over the period);
3. the filter predicts :math:`(\hat z_{k+1}^-, P_{k+1}^-)` with :math:`u_k`
   held: the plant's input, for an ideal drive (a drive with dynamics of its
   own is not in the filter's model).

Its internal state is the sample's number, the prediction :math:`\hat z^-`
(``NAME_hat``), the upper triangle of :math:`P^-` (``P_A_B``) and the inner
controller's states, so a loop that records the controller's state
(:func:`gantrylab.sim.loop.run_loop`) records the prediction and its covariance
at each sample, against which the true state is judged.  Its channels are the
filter's readings (``measurement_channels``) and the inner controller's
commands, which :class:`~gantrylab.control.protocol.DiscreteController` takes.
"""

from __future__ import annotations

import numpy as np

from gantrylab import _checks
from gantrylab.control.base import Controller
from gantrylab.control.estimation import _KalmanFilter
from gantrylab.control.protocol import Channel, _channels, held_rk4_step
from gantrylab.errors import OptionError

__all__ = ["ObservedController"]


class ObservedController(Controller):
    """A full-state controller on a Kalman filter's estimate (module notes).

    Parameters
    ----------
    observer : ExtendedKalmanFilter or UnscentedKalmanFilter
        The filter; its period is the controller's.
    controller : Controller
        The full-state controller, continuous or sampled at the same period, on
        the filter's model (its commands are the model's inputs).
    initial_std : array_like
        Standard deviations of the first prediction's error, one per state, > 0
        (the state's units), about the model's rest.
    initial_state : array_like, optional
        The first prediction (default: the model's rest).
    substeps : int
        RK4 steps per period of a continuous inner controller's states, >= 1.

    Attributes
    ----------
    measurement_channels : tuple of Channel
        The filter's readings, in order.
    command_channels : tuple of Channel
        The model's inputs.
    """

    def __init__(
        self,
        observer: _KalmanFilter,
        controller: Controller,
        initial_std,
        *,
        initial_state=None,
        substeps: int = 8,
    ) -> None:
        if not isinstance(observer, _KalmanFilter):
            raise OptionError(
                f"observer is a {type(observer).__name__}; allowed: an ExtendedKalmanFilter or UnscentedKalmanFilter"
            )
        if not isinstance(controller, Controller):
            raise OptionError(f"controller is a {type(controller).__name__}; allowed: a gantrylab Controller")
        own = controller.Ts
        if own is not None and abs(own - observer.Ts) > 1e-12 * observer.Ts:
            raise OptionError(
                f"controller Ts = {own:g} s; allowed: the observer's period {observer.Ts:g} s, or None (continuous)"
            )
        self.observer, self.inner = observer, controller
        self.Ts = observer.Ts
        self.substeps = _checks.integer("substeps", substeps, 1, 10**6)
        names = observer.state_names
        N = observer.N
        std = np.array(initial_std, dtype=float).reshape(-1) if np.ndim(initial_std) <= 1 else np.full(0, np.nan)
        if std.shape != (N,) or not np.all(np.isfinite(std)) or np.any(std <= 0):
            raise OptionError(
                f"initial_std = {_checks.show(initial_std)} is invalid; allowed: {N} standard deviations > 0 "
                f"({', '.join(names)})"
            )
        self.P0 = np.diag(std**2)
        rest = observer.dynamics.rest.copy()
        if initial_state is None:
            self.z0 = rest
        else:
            z0 = np.array(initial_state, dtype=float).reshape(-1)
            if z0.shape != (N,) or not np.all(np.isfinite(z0)):
                raise OptionError(
                    f"initial_state = {_checks.show(initial_state)} is invalid; allowed: {N} finite numbers "
                    f"({', '.join(names)})"
                )
            self.z0 = z0
        states, inputs = _channels(observer.model)
        units = {c.name: c.unit for c in states}
        self.measurement_channels = tuple(Channel(r.name, units[r.name]) for r in observer.readings)
        self.command_channels = tuple(inputs)
        self._iu = np.triu_indices(N)
        cov = [f"P_{names[i]}_{names[j]}" for i, j in zip(*self._iu)]
        self.state_names = ("sample", *(f"{n}_hat" for n in names), *cov, *controller.state_names)
        inner_units = getattr(controller, "state_units", {})
        self.state_units = {
            "sample": "1",
            **{f"{n}_hat": units[n] for n in names},
            **{c: _product(units[names[i]], units[names[j]]) for c, i, j in zip(cov, *self._iu)},
            **{n: inner_units.get(n, "") for n in controller.state_names},
        }
        self._nP = len(cov)
        self._memo: tuple | None = None

    def __repr__(self) -> str:
        return f"ObservedController({type(self.inner).__name__} on {self.observer!r})"

    # -- the internal state ------------------------------------------------------------------------
    def _pack(self, k: int, z, P, s) -> np.ndarray:
        return np.concatenate([[float(k)], z, P[self._iu], np.asarray(s, dtype=float).reshape(-1)])

    def _unpack(self, s) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        N = self.observer.N
        s = np.asarray(s, dtype=float)
        k = int(round(s[0]))
        z = s[1 : 1 + N]
        P = np.zeros((N, N))
        P[self._iu] = s[1 + N : 1 + N + self._nP]
        P = P + np.triu(P, 1).T
        return k, z, P, s[1 + N + self._nP :]

    def covariance(self, s) -> np.ndarray:
        """The covariance :math:`P^-` held in an internal state ``s``.

        Parameters
        ----------
        s : ndarray
            An internal state of this controller.
        """
        return self._unpack(s)[2]

    def initial_state(self, t0, z0):
        """The first prediction (:attr:`z0`, :attr:`P0`) and the inner controller's start at it.

        Parameters
        ----------
        t0 : float
            Start time [s].
        z0 : ndarray
            The readings at ``t0`` (used at the first sample's update, not here).
        """
        return self._pack(0, self.z0, self.P0, self.inner.initial_state(t0, self.z0))

    def estimate(self, t, y, s) -> tuple[np.ndarray, np.ndarray]:
        """The corrected estimate :math:`(\\hat z_k, P_k)` at sample ``t`` from the readings ``y``.

        Parameters
        ----------
        t : float
            The sample's time [s].
        y : ndarray
            The readings, in the order of :attr:`measurement_channels`.
        s : ndarray
            The internal state (the prediction).
        """
        return self._corrected(t, y, s)[1:3]

    def _corrected(self, t, y, s):
        y = np.asarray(y, dtype=float)
        key = (float(t), y.tobytes(), np.asarray(s, dtype=float).tobytes())
        if self._memo is not None and self._memo[0] == key:
            return self._memo[1]
        k, z, P, si = self._unpack(s)
        z, P = self.observer.update(z, P, y, k)
        u = self.inner.output(t, z, si)
        out = (k, z, P, si, u)
        self._memo = (key, out)
        return out

    def output(self, t, z, s):
        """The inner controller's command at the corrected estimate.

        Parameters
        ----------
        t : float
            The sample's time [s].
        z : ndarray
            The readings (the filter's channels).
        s : ndarray
            The internal state.
        """
        return self._corrected(t, z, s)[4]

    def step(self, t, z, s):
        """The internal state at the next sample: the filter's prediction, the inner controller's step.

        Parameters
        ----------
        t : float
            The sample's time [s].
        z : ndarray
            The readings.
        s : ndarray
            The internal state.
        """
        k, zc, P, si, u = self._corrected(t, z, s)
        if self.inner.Ts is not None:
            si_next = self.inner.step(t, zc, si) if si.size else si
        else:
            si_next = held_rk4_step(self.inner, t, zc, si, self.Ts, self.substeps)
        zn, Pn = self.observer.predict(zc, P, u)
        return self._pack(k + 1, zn, Pn, si_next)

    def signals(self, t, Z, S):
        """The prediction's standard deviations ``NAME_std``, and the inner controller's signals.

        Parameters
        ----------
        t : ndarray, shape (K,)
            Sample times [s].
        Z : ndarray
            The readings at the samples.
        S : ndarray, shape (n_states, K)
            The internal states.
        """
        names = self.observer.state_names
        out = {}
        for i, n in enumerate(names):
            row = 1 + len(names) + _diagonal_position(i, len(names))
            out[f"{n}_std"] = (np.sqrt(np.maximum(S[row], 0.0)), self.state_units[f"{n}_hat"])
        inner_rows = S[1 + len(names) + self._nP :]
        out.update(self.inner.signals(t, Z, inner_rows))
        return out

    def breakpoints(self):
        return self.inner.breakpoints()


def _diagonal_position(i: int, N: int) -> int:
    """Where the diagonal entry ``(i, i)`` is among the upper triangle's entries in row order."""
    return i * N - i * (i - 1) // 2


def _product(a: str, b: str) -> str:
    return f"{a}^2" if a == b else f"{a}*{b}"
