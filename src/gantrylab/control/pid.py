r"""A PID controller worth reusing.

Parallel form (internally)

.. math::

    u = k_p\,e + k_i\!\int e\,dt + k_d\,\dot e_f ,

with the ideal form :math:`u = K\,(e + \tfrac1{T_i}\int e\,dt + T_d\,\dot e_f)`
available through :meth:`PID.ideal` (``k_p = K``, ``k_i = K/T_i``,
``k_d = K T_d``).  The derivative :math:`\dot e_f` is either the error's
derivative supplied by the caller (from measured velocities: the paper's
reading, ``Tf=None``) or the derivative of the error through a first-order
filter :math:`1/(T_f s + 1)`.  Output limits come with anti-windup: conditional
integration (``"clamp"``, the default) or back-calculation with tracking time
``Tt``.

The PID is a dynamic system with states ``(integral[, filter])``; it is
evaluated by the loop that owns it (continuous, or sampled with a zero-order
hold: see :mod:`gantrylab.control.base`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from gantrylab import _checks

__all__ = ["PID"]

_ANTI_WINDUP = ("clamp", "back-calculation", "none")


@dataclass(frozen=True)
class PID:
    """PID controller, parallel form, with derivative filter and anti-windup.

    Parameters
    ----------
    kp, ki, kd : float
        Proportional [u/e], integral [u/(e s)] and derivative [u s/e] gains, each of
        magnitude at most 1e12 (:data:`gantrylab._checks.MAGNITUDE`).
    Tf : float or None, default None
        Derivative filter time constant [s], in (0, 1e12]; ``None``: use the error
        derivative given by the caller (e.g. from measured velocities), unfiltered.
    limits : (float, float) or None
        Output limits ``(low, high)``; ``None`` for none.
    anti_windup : {"clamp", "back-calculation", "none"}
        What the integrator does while the output saturates.
    Tt : float or None
        Tracking time constant [s] for back-calculation (default
        ``sqrt(Ti Td)`` if both exist, else 1 s).
    form : {"parallel", "ideal"}
        How the gains were given (for display; the law is the same).

    Examples
    --------
    >>> pid = PID(kp=3.0, ki=0.25, kd=0.5)
    >>> s = pid.initial_state(0.0)
    >>> float(pid.output(0.1, 0.0, s))
    0.30000000000000004
    """

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    Tf: float | None = None
    limits: tuple[float, float] | None = None
    anti_windup: str = "clamp"
    Tt: float | None = None
    form: str = "parallel"

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            object.__setattr__(self, name, _checks.USER_NUMBER.check(name, getattr(self, name)))
        object.__setattr__(self, "Tf", _checks.USER_POSITIVE.check("Tf", self.Tf, none=True))
        object.__setattr__(self, "Tt", _checks.USER_POSITIVE.check("Tt", self.Tt, none=True))
        if self.limits is not None:
            object.__setattr__(self, "limits", _checks.pair("limits", self.limits, finite=False))
        _checks.choice("anti_windup", self.anti_windup, _ANTI_WINDUP)
        _checks.choice("form", self.form, ("parallel", "ideal"))

    @classmethod
    def ideal(cls, K: float, Ti: float | None = None, Td: float = 0.0, **kwargs) -> PID:
        """A PID from the ideal (ISA) form ``K (e + 1/Ti int e + Td de/dt)``.

        Parameters
        ----------
        K : float
            Gain.
        Ti : float or None
            Integral time [s] (``None``: no integral action).
        Td : float
            Derivative time [s].
        **kwargs
            ``Tf``, ``limits``, ``anti_windup``, ``Tt`` as for :class:`PID`.
        """
        K = _checks.USER_NUMBER.check("K", K)
        Ti = _checks.USER_POSITIVE.check("Ti", Ti, none=True)
        Td = _checks.USER_NUMBER.check("Td", Td)
        return cls(kp=K, ki=0.0 if Ti is None else K / Ti, kd=K * Td, form="ideal", **kwargs)

    def replace(self, **changes) -> PID:
        """A copy with some fields changed (validated)."""
        return replace(self, **changes)

    # ------------------------------------------------------------------ states
    @property
    def n_states(self) -> int:
        """1 (the integral) or 2 (integral and derivative filter)."""
        return 1 if self.Tf is None else 2

    @property
    def state_suffixes(self) -> tuple[str, ...]:
        """Names of the states, to be prefixed by the loop."""
        return ("int",) if self.Tf is None else ("int", "filt")

    def initial_state(self, e0: float) -> np.ndarray:
        """Zero integral; the filter starts at the initial error (no derivative kick).

        Parameters
        ----------
        e0 : float
            The error at the start.
        """
        return np.array([0.0]) if self.Tf is None else np.array([0.0, float(e0)])

    def _d_term(self, e, e_dot, s):
        if self.Tf is None:
            return self.kd * e_dot
        return self.kd * (e - s[1]) / self.Tf

    def unsaturated(self, e: float, e_dot: float, s: np.ndarray) -> float:
        """``kp e + ki int e + kd de_f/dt`` before the limits.

        Parameters
        ----------
        e, e_dot : float
            Error and its derivative (``e_dot`` is unused with a filter).
        s : ndarray
            States ``(integral[, filter])``.
        """
        return self.kp * e + self.ki * s[0] + self._d_term(e, e_dot, s)

    def saturate(self, u: float) -> float:
        """Apply the output limits.

        Parameters
        ----------
        u : float
            Raw output.
        """
        if self.limits is None:
            return u
        return min(max(u, self.limits[0]), self.limits[1])

    def output(self, e: float, e_dot: float, s: np.ndarray) -> float:
        """The (limited) output.

        Parameters
        ----------
        e, e_dot : float
            Error and its derivative (``e_dot`` is unused with a filter).
        s : ndarray
            States ``(integral[, filter])``.
        """
        return self.saturate(self.unsaturated(e, e_dot, s))

    def integral_rate(self, e: float, u_raw: float, u_sat: float) -> float:
        """d(int e)/dt with anti-windup, given the raw and the limited output of the loop.

        ``u_raw`` and ``u_sat`` may be those of a larger sum this PID feeds
        (the paper's two loops share one saturated force).

        Parameters
        ----------
        e : float
            Error.
        u_raw, u_sat : float
            The loop's output before and after its limits.
        """
        if u_raw == u_sat or self.anti_windup == "none" or self.ki == 0.0:
            return e
        if self.anti_windup == "clamp":
            # stop integrating when the integral would push further into the limit
            return 0.0 if (self.ki * e) * (u_raw - u_sat) > 0 else e
        Tt = self.Tt
        if Tt is None:
            ratio = self.kd / self.ki  # Ti * Td in the ideal form
            Tt = math.sqrt(abs(ratio)) if ratio else 1.0
        return e + (u_sat - u_raw) / (self.ki * Tt)

    def derivative(
        self, e: float, e_dot: float, s: np.ndarray, u_raw: float | None = None, u_sat: float | None = None
    ) -> np.ndarray:
        """ds/dt: integral (with anti-windup) and, if present, the filter.

        Parameters
        ----------
        e, e_dot : float
            Error and its derivative.
        s : ndarray
            States.
        u_raw, u_sat : float, optional
            Raw and limited output of the loop (default: this PID's own).
        """
        if u_raw is None:
            u_raw = self.unsaturated(e, e_dot, s)
            u_sat = self.saturate(u_raw)
        di = self.integral_rate(e, u_raw, u_sat)
        if self.Tf is None:
            return np.array([di])
        return np.array([di, (e - s[1]) / self.Tf])

    def step(self, e: float, e_dot: float, s: np.ndarray, Ts: float, u_raw=None, u_sat=None) -> np.ndarray:
        """States at the next sample: forward-Euler integral, exactly discretised filter.

        Parameters
        ----------
        e, e_dot : float
            Error and its derivative at the sample.
        s : ndarray
            States.
        Ts : float
            Sampling period [s].
        u_raw, u_sat : float, optional
            Raw and limited output of the loop (default: this PID's own).
        """
        d = self.derivative(e, e_dot, s, u_raw, u_sat)
        out = s + Ts * d
        if self.Tf is not None:
            out[1] = s[1] + (1.0 - math.exp(-Ts / self.Tf)) * (e - s[1])
        return out

    def transfer_function(self):
        """The linear law from the error as a python-control transfer function (filtered D).

        With ``Tf = None`` the derivative is taken as an ideal ``kd s``, which is
        what the unfiltered law does when ``e_dot`` is the exact derivative of ``e``.
        """
        import control as ct

        s = ct.tf("s")
        d = self.kd * s if self.Tf is None else self.kd * s / (self.Tf * s + 1)
        return self.kp + self.ki / s + d if self.ki else self.kp + d

    def describe(self) -> str:
        """One line with the gains."""
        text = f"kp = {self.kp:g}, ki = {self.ki:g}, kd = {self.kd:g}"
        if self.Tf is not None:
            text += f", Tf = {self.Tf:g} s"
        if self.limits is not None:
            text += f", limits = [{self.limits[0]:g}, {self.limits[1]:g}]"
        return text
