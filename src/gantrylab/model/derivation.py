"""The derivation as a document: energies, Lagrangian, equations, coefficients.

:func:`derive` collects, for one configuration and one parameter set, every
equation of the symbolic model in text and LaTeX, the coefficients A, B, C
read off the derived mass matrix, and the numeric equations, with each
numeric coefficient compared with the one the paper prints.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.physics.vector import vlatex

from gantrylab.model import paper
from gantrylab.model.crane import SYMBOLS, CraneConfig, crane_coefficients
from gantrylab.model.lagrange import LagrangianSystem
from gantrylab.params import CraneParams

__all__ = ["Derivation", "NumericTerm", "derive", "numeric_terms"]


@dataclass(frozen=True)
class NumericTerm:
    """One term of a numeric equation and its comparison with the paper."""

    equation: str  #: which equation ("theta" or "x")
    term: str  #: the term, e.g. ``"x_ddot*cos(theta)"``
    value: float  #: our coefficient
    paper: str | None  #: the paper's printed coefficient, if it prints one
    match: str | None  #: "rounded", "truncated" or None (see :func:`gantrylab.model.paper.printed_match`)

    def as_dict(self) -> dict:
        return {
            "equation": self.equation,
            "term": self.term,
            "value": self.value,
            "paper": self.paper,
            "match": self.match,
        }


@dataclass(frozen=True)
class Derivation:
    """Everything :func:`derive` computed, as sympy objects and strings.

    Parameters
    ----------
    system : LagrangianSystem
        The derived symbolic system.
    params : CraneParams
        The parameter values of the numeric equations.
    energies : dict
        Named energy terms (``T1`` ... ``U2``).
    coefficients : dict
        ``J, A, B, C`` as sympy expressions.
    coefficient_values : dict
        The same at ``params``.
    terms : list of NumericTerm
        Every coefficient of the numeric equations, compared with the paper.
    """

    system: LagrangianSystem
    params: CraneParams
    energies: dict[str, sp.Expr]
    coefficients: dict[str, sp.Expr]
    coefficient_values: dict[str, float]
    terms: list[NumericTerm]

    def text(self) -> str:
        """The derivation as plain text."""
        s = self.system
        lines = [f"Model {s.name}: coordinates (theta, x); state z = (theta, theta_dot, x, x_dot)", ""]
        lines.append("Energies:")
        for k, v in self.energies.items():
            lines.append(f"  {k} = {s.to_plain(v)}")
        lines += [
            "",
            f"Lagrangian L = {sp.simplify(s.to_plain(s.lagrangian))}",
            "",
            "Euler-Lagrange equations, M(q) q'' = f(q, q', u):",
        ]
        for name, eq in zip(s.coordinate_names(), self.collected_equations()):
            lines.append(f"  [{name}]  {s.to_plain(eq.lhs)} = {s.to_plain(eq.rhs)}")
        lines += ["", "Mass matrix M(q):"]
        for i in range(s.n):
            lines.append("  [" + ", ".join(str(s.to_plain(e)) for e in s.mass_matrix.row(i)) + "]")
        lines += ["", "Coefficients (read off M(q); the paper's eqs. (16)-(18)):"]
        for k, v in self.coefficients.items():
            lines.append(f"  {k} = {v} = {self.coefficient_values[k]:.10g}")
        lines += ["", "Numeric equations at the given parameters:"]
        for name, eq in zip(s.coordinate_names(), self.numeric_equations()):
            lines.append(f"  [{name}]  {eq}")
        lines += [
            "",
            "Numeric coefficients against the paper's eqs. (19)-(20):",
            f"  {'equation':8s} {'term':26s} {'ours':>14s} {'paper':>10s}  agreement",
        ]
        for tm in self.terms:
            lines.append(f"  {tm.equation:8s} {tm.term:26s} {tm.value:14.8g} {tm.paper or '-':>10s}  {_match_text(tm)}")
        return "\n".join(lines)

    def latex(self) -> dict[str, str]:
        """LaTeX of every equation, by name."""
        s = self.system
        out = {k: vlatex(v) for k, v in self.energies.items()}
        out["L"] = vlatex(sp.simplify(s.lagrangian))
        for name, eq in zip(s.coordinate_names(), self.collected_equations()):
            out[f"EL_{name}"] = vlatex(eq)
        out["M"] = vlatex(s.mass_matrix)
        out["f"] = vlatex(s.forcing)
        for k, v in self.coefficients.items():
            out[k] = sp.latex(v)
        for name, eq in zip(s.coordinate_names(), self.numeric_equations(sp_eq=True)):
            out[f"numeric_{name}"] = vlatex(eq)
        return out

    def collected_equations(self) -> list[sp.Eq]:
        """The equations with terms collected by acceleration, velocity and angle functions."""
        s = self.system
        th, xx = s.coordinates
        keys = [*s.accelerations, sp.sin(th) * th.diff(s.coordinates[0].args[0]) ** 2, sp.sin(th), *s.coordinates]
        out = []
        for eq in s.equations:
            parts = sp.collect(sp.expand(eq.lhs), keys, evaluate=False)
            lhs = sp.Add(*[sp.factor(c) * k for k, c in parts.items()], evaluate=False)
            out.append(sp.Eq(lhs, eq.rhs, evaluate=False))
        return out

    def numeric_equations(self, digits: int = 6, sp_eq: bool = False):
        """The equations with the parameter values substituted (``digits`` significant)."""
        s = self.system
        eqs = s.substitute({SYMBOLS[k]: v for k, v in self.params.as_dict().items()})
        out = []
        for eq in eqs:
            e = sp.Eq(eq.lhs.evalf(digits), eq.rhs.evalf(digits))
            out.append(e if sp_eq else f"{s.to_plain(e.lhs)} = {s.to_plain(e.rhs)}")
        return out

    def as_dict(self) -> dict:
        """A JSON-ready summary."""
        s = self.system
        return {
            "model": s.name,
            "coordinates": s.coordinate_names(),
            "energies": {k: str(s.to_plain(v)) for k, v in self.energies.items()},
            "equations": [f"{s.to_plain(e.lhs)} = {s.to_plain(e.rhs)}" for e in s.equations],
            "mass_matrix": [[str(s.to_plain(e)) for e in s.mass_matrix.row(i)] for i in range(s.n)],
            "forcing": [str(s.to_plain(e)) for e in s.forcing],
            "coefficients": {
                k: {"expression": str(v), "value": self.coefficient_values[k]} for k, v in self.coefficients.items()
            },
            "numeric_equations": self.numeric_equations(),
            "numeric_terms": [tm.as_dict() for tm in self.terms],
            "latex": self.latex(),
        }


def _match_text(tm: NumericTerm) -> str:
    if tm.paper is None:
        return "(not printed)"
    if tm.match == "rounded":
        return "agrees (rounded to the printed digits)"
    if tm.match == "truncated":
        return "agrees if truncated (rounding would print a different last digit)"
    return "DISAGREES"


def numeric_terms(system: LagrangianSystem, params: CraneParams) -> list[NumericTerm]:
    """Coefficient of every term of every numeric equation, with the paper's.

    Each equation ``lhs - rhs = 0`` is expanded into a sum of
    coefficient x monomial (in the plain symbols of q, q', q'', the input).
    """
    values = {SYMBOLS[k]: v for k, v in params.as_dict().items()}
    out = []
    for name, eq in zip(system.coordinate_names(), system.equations):
        expr = sp.expand(system.to_plain(eq.lhs - eq.rhs).xreplace(values))
        printed = paper.NUMERIC_EQUATIONS.get(name, {})
        for mono, coeff in sorted(expr.as_coefficients_dict().items(), key=lambda kv: str(kv[0])):
            key = str(mono)
            pv = printed.get(key)
            match = paper.printed_match(float(coeff), pv) if pv is not None else None
            out.append(NumericTerm(name, key, float(coeff), pv, match))
    return out


def derive(params: CraneParams, config: str | CraneConfig = "free") -> Derivation:
    """Derive the crane's equations for a configuration and evaluate them at ``params``.

    Parameters
    ----------
    params : CraneParams
        Values for the numeric equations and coefficients.
    config : str or CraneConfig, default ``"free"``
        See :func:`gantrylab.model.numeric.crane_model`.

    Returns
    -------
    Derivation
    """
    from gantrylab.model.numeric import crane_model  # validates config

    model = crane_model(params, config)
    system = model.system
    energies = dict(system.kinetic)
    energies.update(system.potential)
    coeffs = crane_coefficients(system)
    values = {SYMBOLS[k]: v for k, v in params.as_dict().items()}
    coeff_values = {k: float(v.xreplace(values)) for k, v in coeffs.items()}
    return Derivation(
        system=system,
        params=params,
        energies=energies,
        coefficients=coeffs,
        coefficient_values=coeff_values,
        terms=numeric_terms(system, params),
    )
