"""What the paper prints, encoded as data (strings keep the printed digits).

Ospina-Henao & Lopez-Suspes, "Dynamic analysis and control PID path of a model
type gantry crane".  These values are never used to compute anything: they are
compared against our derivation (``gantrylab derive``, and the audit).
"""

from __future__ import annotations

from decimal import ROUND_DOWN, ROUND_HALF_EVEN, Decimal

__all__ = ["NUMERIC_EQUATIONS", "INITIAL_X", "POTENTIAL_UT", "printed_match"]

#: Eqs. (18)-(19): coefficient of each term, by equation and term, as printed.
#: Terms are written in our plain symbols (theta_ddot = second derivative of theta).
NUMERIC_EQUATIONS: dict[str, dict[str, str]] = {
    "theta": {
        "theta_ddot": "0.003844",
        "sin(theta)": "0.19514",
        "x_ddot*cos(theta)": "0.01989",
    },
    "x": {
        "x_ddot": "0.6586",
        "theta_dot**2*sin(theta)": "-0.01989",
        "theta_ddot*cos(theta)": "0.01989",
        "x": "100",
    },
}

#: Section 3: x on the energy level 0 at theta = 0, as printed.
INITIAL_X = "0.0624"

#: Section 3: U_T = -0.19514 cos(theta) + 50 x^2, as printed.
POTENTIAL_UT: dict[str, str] = {"cos(theta)": "-0.19514", "x**2": "50"}


def printed_match(value: float, printed: str) -> str | None:
    """How ``value`` agrees with a number printed to some digits.

    Returns
    -------
    str or None
        ``"rounded"`` if ``value`` rounded to the printed decimals gives the
        printed number, ``"truncated"`` if only truncation does, ``None`` if
        neither (a real disagreement).
    """
    p = Decimal(printed)
    quantum = Decimal(1).scaleb(p.as_tuple().exponent)
    v = Decimal(repr(float(value)))
    if v.quantize(quantum, rounding=ROUND_HALF_EVEN) == p:
        return "rounded"
    if v.quantize(quantum, rounding=ROUND_DOWN) == p:
        return "truncated"
    return None


def energies():
    """The paper's eqs. (2)-(8), typed as printed, as sympy expressions.

    Returns
    -------
    dict
        ``T1`` ... ``T5``, ``U1``, ``U2`` in the symbols of
        :mod:`gantrylab.model.crane` (``theta(t)``, ``x(t)``).
    """
    import sympy as sp

    from .model.crane import SYMBOLS, theta, x
    from .model.lagrange import t

    s = SYMBOLS
    M, m1, m2, l, r, g, K = (s[n] for n in ("M", "m1", "m2", "l", "r", "g", "K"))
    th, xd = theta.diff(t), x.diff(t)
    half = sp.Rational(1, 2)
    return {
        "T1": half * M * xd**2,
        "T2": half * m1 * (l**2 * th**2 + 2 * l * th * xd * sp.cos(theta) + xd**2),
        "T3": half * m2 * (sp.Rational(1, 4) * l**2 * th**2 + l * th * xd * sp.cos(theta) + xd**2),
        "T4": sp.Rational(1, 24) * m2 * th**2 * l**2,
        "T5": half * m1 * th**2 * (sp.Rational(2, 5) * r**2),
        "U1": half * K * x**2,
        "U2": -g * l * sp.cos(theta) * (m1 + m2 / 2),
    }
