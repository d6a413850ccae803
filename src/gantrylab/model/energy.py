r"""Potential-energy surface, level sets, and initial conditions on a level.

The paper (Section 3) plots :math:`U(\theta, x)` over
:math:`\theta\in[-\pi,\pi]`, :math:`x\in[-0.1, 0.1]` m, its contours at 0,
0.1 and 0.2 J, and takes the initial condition on the level 0 at
:math:`\theta = 0`.  Everything here uses the model's own potential energy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np
import sympy as sp

from gantrylab import _checks
from gantrylab.errors import OptionError
from gantrylab.model.crane import SYMBOLS, crane_system
from gantrylab.model.numeric import NumericModel

__all__ = [
    "EnergySurface",
    "potential_surface",
    "level_x",
    "level_x_expression",
    "initial_condition_on_level",
    "PAPER_LEVELS",
]

#: The contour levels of the paper's Figure 4 [J].
PAPER_LEVELS = (0.0, 0.1, 0.2)


@dataclass(frozen=True)
class EnergySurface:
    """Potential energy on a (theta, x) grid.

    Attributes
    ----------
    theta : ndarray, shape (n_theta,)
        Pendulum angles [rad].
    x : ndarray, shape (n_x,)
        Cart positions [m].
    U : ndarray, shape (n_x, n_theta)
        Potential energy [J], ``U[i, j]`` at ``(theta[j], x[i])``.
    levels : tuple of float
        Contour levels [J] to draw.
    """

    theta: np.ndarray
    x: np.ndarray
    U: np.ndarray
    levels: tuple[float, ...] = PAPER_LEVELS

    @property
    def minimum(self) -> float:
        """Smallest potential on the grid [J]."""
        return float(self.U.min())


def potential_surface(
    model: NumericModel,
    theta_range=(-math.pi, math.pi),
    x_range=(-0.1, 0.1),
    n_theta: int = 241,
    n_x: int = 201,
    levels=PAPER_LEVELS,
) -> EnergySurface:
    r"""Evaluate the model's potential energy :math:`U(\theta, x)` on a grid.

    Parameters
    ----------
    model : NumericModel
        The crane (its potential includes the spring only if the configuration has one).
    theta_range : (float, float), default (-pi, pi)
        Angle range [rad].
    x_range : (float, float), default (-0.1, 0.1)
        Cart-position range [m].
    n_theta, n_x : int
        Grid sizes (>= 2).
    levels : sequence of float
        Contour levels [J] carried with the result.

    Returns
    -------
    EnergySurface
    """
    a, b = _checks.pair("theta_range", theta_range)
    c, d = _checks.pair("x_range", x_range)
    n_theta = _checks.integer("n_theta", n_theta, 2)
    n_x = _checks.integer("n_x", n_x, 2)
    th = np.linspace(a, b, n_theta)
    xs = np.linspace(c, d, n_x)
    TH, X = np.meshgrid(th, xs)
    q = np.array([TH, X])
    U = np.asarray(model.functions.potential_energy(q, model.p), dtype=float)
    levels = tuple(sorted({float(v) for v in levels}))
    for v in levels:
        if not (math.isfinite(v) and U.min() < v < U.max()):
            raise OptionError(
                f"levels: {v!r} J is outside the surface; allowed: between {U.min():.6g} and "
                f"{U.max():.6g} J on this grid"
            )
    return EnergySurface(theta=th, x=xs, U=U, levels=levels)


@cache
def level_x_expression() -> tuple[sp.Expr, ...]:
    r"""The roots x of :math:`U(\theta, x) = E` from the spring model, symbolically.

    Returns
    -------
    tuple of sympy.Expr
        Expressions in the parameter symbols, ``theta`` and ``E`` (sympy
        symbols named ``theta`` and ``E``), ordered negative root first.
    """
    system = crane_system(spring=True)
    th, xs = system.plain_symbols["q"]
    E = sp.Symbol("E", real=True)
    U = system.to_plain(system.U)
    roots = sp.solve(sp.Eq(U, E), xs)
    # order the two roots by their sign (evaluate at a generic admissible point)
    roots = sorted(roots, key=lambda r: float(r.subs({s: 1 for s in r.free_symbols})))
    return tuple(sp.simplify(r) for r in roots)


def level_x(model: NumericModel, level: float, theta: float = 0.0, branch: str = "positive") -> float:
    r"""Cart position x on the potential level :math:`U(\theta, x) = E` at rest.

    For the paper's crane, level 0 and :math:`\theta = 0` give the exact value
    :math:`x = \sqrt{2 g l (m_1 + m_2/2) / K}` (which the paper prints as 0.0624).

    Parameters
    ----------
    model : NumericModel
        A crane with the spring (config ``"free"`` or ``"full"``).
    level : float
        Energy level E [J].
    theta : float, default 0
        Pendulum angle [rad].
    branch : {"positive", "negative"}
        Which of the two roots.

    Raises
    ------
    OptionError
        If the model has no spring, the branch is unknown, or the level is
        below the potential at x = 0 for this theta (no real root).
    """
    if model.config is None or not model.config.spring:
        raise OptionError("level_x needs the spring: without it U does not depend on x (use config 'free' or 'full')")
    _checks.choice("branch", branch, ("positive", "negative"))
    _checks.number("level", level)
    _checks.number("theta", theta)
    u0 = float(model.functions.potential_energy(np.array([theta, 0.0]), model.p))
    if level < u0:
        raise OptionError(
            f"level = {level!r} J is below U(theta={theta:g}, x=0) = {u0:.6g} J; "
            f"allowed: level >= {u0:.6g} J for this theta"
        )
    roots = level_x_expression()
    sub = {SYMBOLS[n]: getattr(model.params, n) for n in ("M", "m1", "m2", "l", "r", "g", "K")}
    sub[sp.Symbol("theta", real=True)] = theta
    sub[sp.Symbol("E", real=True)] = level
    vals = [complex(sp.N(r.subs(sub), 20)) for r in roots]
    # at the boundary level the radicand is zero up to rounding: accept a tiny imaginary part
    scale = max(1e-300, max(abs(v) for v in vals))
    real = sorted(v.real for v in vals if abs(v.imag) <= 1e-6 * scale or abs(v.imag) < 1e-9)
    if not real:  # pragma: no cover - excluded by the check above
        raise OptionError(f"no real x on level {level} J at theta = {theta}")
    return real[-1] if branch == "positive" else real[0]


def initial_condition_on_level(
    model: NumericModel, level: float, theta: float = 0.0, branch: str = "positive"
) -> np.ndarray:
    """A state at rest on a potential level: ``(theta, 0, x, 0)`` with ``U = level``.

    Parameters
    ----------
    model : NumericModel
        A crane with the spring.
    level : float
        Energy level E [J].
    theta : float, default 0
        Pendulum angle [rad].
    branch : {"positive", "negative"}
        Sign of x.

    Raises
    ------
    OptionError
        See :func:`level_x`.
    """
    xv = level_x(model, level, theta, branch)
    return model.state(theta=theta, x=xv)
