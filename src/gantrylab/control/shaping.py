r"""Input shapers: ZV, ZVD, EI and two-hump EI, with their sensitivity curves.

A shaper is a sequence of impulses :math:`(A_i, t_i)` with :math:`\sum A_i = 1`;
convolving a command with it cancels the residual vibration of a mode of
natural frequency :math:`\omega` and damping ratio :math:`\zeta < 1`.  The
residual vibration of a shaper on a mode :math:`(\omega', \zeta)`, relative to
an unshaped impulse, is

.. math::

    V(\omega') = e^{-\zeta\omega' t_n}\sqrt{C^2 + S^2},\quad
    C = \sum_i A_i e^{\zeta\omega' t_i}\cos(\omega'_d t_i),\quad
    S = \sum_i A_i e^{\zeta\omega' t_i}\sin(\omega'_d t_i),

with :math:`\omega'_d = \omega'\sqrt{1-\zeta^2}`.  Designs (Singer & Seering;
Singhose et al.):

- ZV: :math:`A = (1, K)/(1+K)` at :math:`(0, T_d)`, :math:`K = e^{-\zeta\pi/\sqrt{1-\zeta^2}}`,
  :math:`T_d = \pi/\omega_d` (half the damped period);
- ZVD: :math:`(1, 2K, K^2)/(1+K)^2` at :math:`(0, T_d, 2T_d)`;
- EI (tolerance :math:`V_{tol}`): :math:`((1+V)/4, (1-V)/2, (1+V)/4)` at :math:`(0, T_d, 2T_d)`,
  the undamped design (exact for :math:`\zeta = 0`; used with the damped half period otherwise);
- two-hump EI: :math:`X = (V^2(\sqrt{1-V^2}+1))^{1/3}`, :math:`A_1 = A_4 = (3X^2+2X+3V^2)/(16X)`,
  :math:`A_2 = A_3 = 1/2 - A_1` at :math:`(0, T_d, 2T_d, 3T_d)` (undamped design).

An overdamped mode (:math:`\zeta \ge 1`, e.g. the paper's pendulum with
b1 = 0.1 N m s/rad) does not oscillate: there is nothing to shape, and the
design raises.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from gantrylab import _checks
from gantrylab.errors import OptionError

__all__ = ["Shaper", "design_shaper", "SHAPERS", "residual_vibration", "insensitivity_width"]

#: The shaper kinds :func:`design_shaper` accepts.
SHAPERS = ("ZV", "ZVD", "EI", "2EI")


@dataclass(frozen=True)
class Shaper:
    """A sequence of impulses designed for a mode.

    Attributes
    ----------
    kind : str
        ``ZV``, ``ZVD``, ``EI`` or ``2EI``.
    amplitudes, times : ndarray
        Impulse amplitudes (sum 1) and times [s] (first 0).
    omega, zeta : float
        Design frequency [rad/s] and damping ratio.
    vtol : float
        Tolerable vibration of the EI designs.
    """

    kind: str
    amplitudes: np.ndarray
    times: np.ndarray
    omega: float
    zeta: float
    vtol: float = 0.05

    @property
    def duration(self) -> float:
        """Time of the last impulse [s] (the delay the shaper adds)."""
        return float(self.times[-1])

    def residual(self, omega, zeta: float | None = None) -> np.ndarray:
        """Residual vibration on a mode of frequency ``omega`` (see :func:`residual_vibration`).

        Parameters
        ----------
        omega : float or array_like
            Mode frequency [rad/s].
        zeta : float, optional
            Mode damping (default: the design damping).
        """
        return residual_vibration(self.amplitudes, self.times, omega, self.zeta if zeta is None else zeta)

    def shape(self, signal, t) -> np.ndarray:
        """Convolve a command ``signal(t)`` with the shaper: ``sum_i A_i signal(t - t_i)``.

        Parameters
        ----------
        signal : callable
            The unshaped command, a function of time (0 before the start).
        t : array_like
            Times [s].
        """
        t = np.asarray(t, dtype=float)
        return sum(a * np.asarray(signal(t - ti)) for a, ti in zip(self.amplitudes, self.times))


def residual_vibration(amplitudes, times, omega, zeta: float = 0.0) -> np.ndarray:
    """Residual vibration V of impulses on a mode ``(omega, zeta)``, relative to one unit impulse.

    Parameters
    ----------
    amplitudes, times : array_like
        The impulses.
    omega : float or array_like
        Mode frequency [rad/s].
    zeta : float
        Mode damping ratio, 0 <= zeta < 1.
    """
    A = np.asarray(amplitudes, dtype=float)[:, None]
    t = np.asarray(times, dtype=float)[:, None]
    w = np.atleast_1d(np.asarray(omega, dtype=float))[None, :]
    wd = w * math.sqrt(1 - zeta**2)
    decay = np.exp(-zeta * w * (t[-1] - t))
    C = np.sum(A * decay * np.cos(wd * t), axis=0)
    S = np.sum(A * decay * np.sin(wd * t), axis=0)
    out = np.sqrt(C**2 + S**2)
    return out if np.ndim(omega) else out[0]


def design_shaper(kind: str, omega: float, zeta: float = 0.0, vtol: float = 0.05) -> Shaper:
    """Design a shaper for a mode.

    Parameters
    ----------
    kind : {"ZV", "ZVD", "EI", "2EI"}
        The design.
    omega : float
        Natural frequency [rad/s], > 0.
    zeta : float
        Damping ratio, 0 <= zeta < 1.
    vtol : float
        Tolerable vibration of EI designs, 0 < vtol < 1 (default 5 %).

    Raises
    ------
    OptionError
        On an unknown kind, omega <= 0, an overdamped mode (zeta >= 1) or a bad vtol.
    """
    _checks.choice("shaper", kind, SHAPERS)
    _checks.positive("omega", omega, unit="rad/s")
    _checks.number(
        "zeta",
        zeta,
        0.0,
        1.0,
        low_open=False,
        allowed="0 <= zeta < 1 (an overdamped mode does not oscillate: there is nothing to shape)",
    )
    _checks.number("vtol", vtol, 0.0, 1.0, allowed="0 < vtol < 1")
    wd = omega * math.sqrt(1 - zeta**2)
    Td = math.pi / wd
    K = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    if kind == "ZV":
        A = np.array([1.0, K]) / (1 + K)
        n = 2
    elif kind == "ZVD":
        A = np.array([1.0, 2 * K, K**2]) / (1 + K) ** 2
        n = 3
    elif kind == "EI":
        A = np.array([(1 + vtol) / 4, (1 - vtol) / 2, (1 + vtol) / 4])
        n = 3
    else:
        X = (vtol**2 * (math.sqrt(1 - vtol**2) + 1)) ** (1 / 3)
        a1 = (3 * X**2 + 2 * X + 3 * vtol**2) / (16 * X)
        A = np.array([a1, 0.5 - a1, 0.5 - a1, a1])
        n = 4
    return Shaper(
        kind=kind, amplitudes=A, times=Td * np.arange(n), omega=float(omega), zeta=float(zeta), vtol=float(vtol)
    )


def insensitivity_width(shaper: Shaper, level: float = 0.05, span: float = 0.9) -> float:
    """Width of the band of frequency ratios around 1 where V <= ``level``.

    The band is the connected interval of :math:`r = \\omega'/\\omega` containing
    the design frequency (found on a fine grid, edges refined with Brent's
    method); the width is :math:`r_{high} - r_{low}`.

    Parameters
    ----------
    shaper : Shaper
        The design.
    level : float
        Vibration level (default 5 %).
    span : float
        Search r in [1 - span, 1 + span].
    """
    f = lambda r: float(shaper.residual(r * shaper.omega)) - level  # noqa: E731
    touch = 1e-9  # EI designs touch the level at their humps: count those as inside
    if f(1.0) > touch:
        raise OptionError(f"the residual at the design frequency exceeds {level:g}")
    r = np.linspace(1 - span, 1 + span, 200001)
    v = shaper.residual(r * shaper.omega) - level
    i0 = int(np.argmin(np.abs(r - 1.0)))
    below = v <= touch
    lo = i0
    while lo > 0 and below[lo - 1]:
        lo -= 1
    hi = i0
    while hi < r.size - 1 and below[hi + 1]:
        hi += 1
    if lo == 0 or hi == r.size - 1:
        raise OptionError("the insensitive band reaches the search span; widen span")
    r_lo = brentq(f, r[lo - 1], r[lo], xtol=1e-14)
    r_hi = brentq(f, r[hi], r[hi + 1], xtol=1e-14)
    return r_hi - r_lo
