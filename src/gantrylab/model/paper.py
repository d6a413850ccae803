"""What the paper prints, encoded as data (strings keep the printed digits).

Ospina-Henao & Lopez-Suspes, "Dynamic analysis and control PID path of a model
type gantry crane".  These values are never used to compute anything: they are
compared against our derivation (``gantrylab derive``, and the audit).
"""

from __future__ import annotations

from decimal import ROUND_DOWN, ROUND_HALF_EVEN, Decimal, InvalidOperation, localcontext

__all__ = ["NUMERIC_EQUATIONS", "INITIAL_X", "POTENTIAL_UT", "printed_match"]

#: Eqs. (19)-(20) (numbered as the LaTeX source numbers them): coefficient of each term, by equation and term,
#: as printed.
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
    with localcontext() as ctx:
        ctx.prec = 400
        try:
            p = Decimal(printed)
            quantum = Decimal(1).scaleb(p.as_tuple().exponent)
            v = Decimal(repr(float(value)))
            if v.quantize(quantum, rounding=ROUND_HALF_EVEN) == p:
                return "rounded"
            if v.quantize(quantum, rounding=ROUND_DOWN) == p:
                return "truncated"
        except InvalidOperation:
            return None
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

    from gantrylab.model.crane import SYMBOLS, theta, x
    from gantrylab.model.lagrange import t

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


def printed():
    """Every formula of the paper's Sections 2 to 5, typed as printed (for the audit only).

    Equation numbers are those the LaTeX source produces (jpconf numbers every
    ``equation`` and every line of ``eqnarray``).  Plain symbols stand for the
    coordinates and their derivatives: ``theta, theta_dot, theta_ddot, x,
    x_dot, x_ddot``; ``F`` is the force; parameters are those of
    :data:`gantrylab.model.crane.SYMBOLS`.

    Returns
    -------
    dict
        Name to sympy object (expression, matrix or tuple), as the paper prints it.
    """
    import sympy as sp

    from gantrylab.model.crane import SYMBOLS

    s = SYMBOLS
    M, m1, m2, l, r, g, K, b1, b2 = (s[n] for n in ("M", "m1", "m2", "l", "r", "g", "K", "b1", "b2"))
    th, thd, thdd, x, xd, xdd = sp.symbols("theta theta_dot theta_ddot x x_dot x_ddot", real=True)
    F = sp.Symbol("F", real=True)
    half = sp.Rational(1, 2)
    sin, cos = sp.sin(th), sp.cos(th)

    # Section 2: eqs. (16)-(18)
    A = (m1 + m2 / 3) + 2 * m1 * r**2 / 5
    B = m1 + m2 / 2
    C = m1 + m2 + M
    # Section 4: eqs. (31)-(34); the inner root is the same in both
    root = sp.sqrt(g**2 * (M + m2) ** 2 + K * l * (K * l + 4 * m1 * g - 2 * M * g))
    den = l * (2 * M - 2 * m1 + m2)
    w1 = sp.sqrt((g * (M + m2) + K * l + root) / den)
    w2 = sp.sqrt((g * (M + m2) + K * l - root) / den)
    # Section 4: eqs. (41)-(43), the "normal modes"
    om1, om2 = sp.symbols("omega_1 omega_2", positive=True)
    A_xi = (
        2 * M * (g**2 + l**2 * om1**4 - 2 * g * l * om1**2)
        + 2 * m2 * g * (g - l * om1**2)
        + 2 * om1**2 * m1 * l * (2 * g - l * om1**2)
    )
    B_xi = (
        2 * M * x * (g - l * om2**2)
        + m2 * (2 * g * x - l * x * om2**2 + th * g * l)
        + 2 * m1 * l * (x * om2**2 + th * g)
    )
    xi = sp.Matrix([sp.sqrt(2) * B_xi / (2 * sp.sqrt(A_xi)), -sp.sqrt(2) * B_xi / (2 * sp.sqrt(A_xi))])
    # Section 5: eq. (47), and the state space (49) with its epsilons
    D = sp.Rational(2, 5) * m1 * r**2
    e1 = F - b2 * xd + thd**2 * l * B * sin
    e2 = b1 * thd + g * l * B * sin
    e3 = l**2 * B**2 * cos**2 - l**2 * B * C - D * C
    zdot = sp.Matrix([thd, (l * B * cos * e1 + C * e2) / e3, xd, ((l**2 * B + D) * e1 + (l * B * cos) * e2) / (-e3)])
    return {
        "symbols": {
            "theta": th,
            "theta_dot": thd,
            "theta_ddot": thdd,
            "x": x,
            "x_dot": xd,
            "x_ddot": xdd,
            "F": F,
            "omega_1": om1,
            "omega_2": om2,
        },
        # (14), (15): residuals lhs - rhs
        "eq14": thdd * l**2 * A + (xdd * l * cos + g * l * sin) * B,
        "eq15": xdd * C - (thdd * l * cos - l * thd**2 * sin) * B + K * x,
        "A": A,
        "B": B,
        "C": C,
        # (21), (22)
        "U_T": -g * l * cos * (m1 + m2 / 2) + half * K * x**2,
        "U_T_numeric": {"cos(theta)": "-0.19514", "x**2": "50"},
        # (24)-(27)
        "T_small": (
            half * thd**2 * (m1 * l**2 + sp.Rational(7, 12) * m2 * l**2)
            + half * xd**2 * (m2 + M)
            + thd * xd * l * (m1 + half * m2)
        ),
        "U_small": half * K * x**2 + half * th**2 * g * l * (m1 + half * m2),
        "T_matrix": sp.Matrix(
            [[l**2 * (m1 + sp.Rational(7, 12) * m2), l * (m1 + half * m2)], [l * (m1 + half * m2), m2 + M]]
        ),
        "U_matrix": sp.Matrix([[g * l * (m1 + half * m2), 0], [0, K]]),
        # (31)-(34)
        "omega_1": w1,
        "omega_2": w2,
        "omega_2_limit_K_M_0": sp.sqrt(g / l * 2 * m2 / (m2 - 2 * m1)),
        "omega_1_limit_m_0": sp.sqrt(K / M),
        # (41)-(43)
        "xi": xi,
        "A_xi": A_xi,
        "B_xi": B_xi,
        # (45)-(47): residuals lhs - rhs
        "D": D,
        "eq45": thdd * D + (xdd * l * cos + g * l * sin) * B + b1 * thd,
        "eq46": xdd * C + (xdd * l * cos + g * l * sin) * B - (F - b2 * xd),
        # (49)
        "zdot": zdot,
        # (50), with d, T, alpha
        "x_star": None,
    }


#: Tables 3 and 4: the PID gains the paper tuned (parallel form), theta loop and x loop.
GAINS = {
    "theta": {"kp": 3.0, "ki": 0.25, "kd": 0.5},  # Table 3
    "x": {"kp": 0.01, "ki": 1.7, "kd": 2.0},  # Table 4
}
