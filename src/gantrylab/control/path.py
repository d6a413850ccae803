r"""Reference paths for the cart.

The paper's path (its eq. (50)) is

.. math::

    x^*(t) = \frac{d}{2}\tanh\!\Big(\alpha\big(t - \tfrac{T}{2}\big)\Big) + \frac{d}{2},

with ``d`` the distance to travel [m], ``T`` the time scale [s] (the move is
centred at ``T/2``) and ``alpha`` the steepness [1/s].  The derivatives are
obtained from this one expression with sympy and generated as code.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import sympy as sp

from gantrylab import _checks
from gantrylab.model.codegen import generate_function
from gantrylab.params import DISTANCE, DURATION

__all__ = ["TanhPath", "PATH_DEFAULTS", "path_expression"]

#: The defaults of the paper's Section 5 as used throughout gantrylab: d [m], T [s], alpha [1/s].
PATH_DEFAULTS = {"d": 0.5, "T": 10.0, "alpha": 1.5}


def path_expression(names=("t", "d", "T", "alpha")):
    """The tanh path as one sympy expression, the single source of its formula.

    Parameters
    ----------
    names : tuple of 4 str
        Names of the symbols for time, distance, time scale and steepness.

    Returns
    -------
    (tuple of sympy.Symbol, sympy.Expr)
        ``(t, d, T, alpha)`` and :math:`x^*(t)`.
    """
    t, d, T, alpha = sp.symbols(" ".join(names), real=True)
    return (t, d, T, alpha), d / 2 * sp.tanh(alpha * (t - T / 2)) + d / 2


@cache
def _path_functions(scalar: bool = False):
    (t, d, T, alpha), x = path_expression()
    derivs = [x] + [sp.diff(x, t, k) for k in (1, 2, 3)]
    return generate_function(
        "tanh_path",
        [("tt", (t,), "time [s]"), ("p", (d, T, alpha), "path parameters")],
        sp.Matrix(derivs),
        "x*, x*', x*'', x*''' of the tanh path.",
        "shape (4, ...)",
        as_vector=True,
        scalar=scalar,
    )


@dataclass(frozen=True)
class TanhPath:
    """The paper's tanh reference path for the cart, with analytic derivatives.

    Parameters
    ----------
    d : float, default 0.5
        Distance to travel [m], in (0, 1e3] (:data:`gantrylab.params.DISTANCE`).
    T : float, default 10
        Time scale [s] (the path is centred at T/2), in (0, 1e6] (:data:`gantrylab.params.DURATION`).
    alpha : float, default 1.5
        Steepness [1/s], in (0, 1e12].

    Examples
    --------
    >>> p = TanhPath()
    >>> round(float(p.position(5.0)), 12)
    0.25
    """

    d: float = PATH_DEFAULTS["d"]
    T: float = PATH_DEFAULTS["T"]
    alpha: float = PATH_DEFAULTS["alpha"]

    def __post_init__(self) -> None:
        for name, unit, bounds in (("d", "m", DISTANCE), ("T", "s", DURATION), ("alpha", "1/s", _checks.USER_POSITIVE)):
            object.__setattr__(self, name, bounds.check(f"path option {name} [{unit}]", getattr(self, name)))

    def derivatives(self, t) -> np.ndarray:
        """``(x*, x*', x*'', x*''')`` at times ``t``, shape ``(4,) + shape(t)``.

        Parameters
        ----------
        t : float or array_like
            Times [s].
        """
        return _path_functions()(np.asarray(t, dtype=float)[None], (self.d, self.T, self.alpha))

    def at(self, t: float) -> tuple[float, float, float, float]:
        """The four derivatives (position to jerk) at one time, as floats (fast scalar path).

        Parameters
        ----------
        t : float
            Time [s].
        """
        return _path_functions(True)((float(t),), (self.d, self.T, self.alpha))

    def position(self, t):
        """x*(t) [m].

        Parameters
        ----------
        t : float or array_like
            Times [s].
        """
        return self.derivatives(t)[0]

    def velocity(self, t):
        """x*'(t) [m/s].

        Parameters
        ----------
        t : float or array_like
            Times [s].
        """
        return self.derivatives(t)[1]

    def acceleration(self, t):
        """x*''(t) [m/s^2].

        Parameters
        ----------
        t : float or array_like
            Times [s].
        """
        return self.derivatives(t)[2]

    def describe(self) -> str:
        """The options, for captions: ``d = 0.5 m, T = 10 s, alpha = 1.5 1/s``."""
        return f"d = {self.d:g} m, T = {self.T:g} s, alpha = {self.alpha:g} 1/s"
