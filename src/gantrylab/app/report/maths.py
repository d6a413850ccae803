r"""Typeset equations offline: LaTeX (as sympy prints it) to SVG with matplotlib's mathtext.

mathtext draws the glyphs as paths in the SVG, so the images need no font and
no network.  It has no ``matrix`` environment: a matrix is split into its
entries and each entry typeset as ``M_{ij} = ...``.
"""

from __future__ import annotations

import re
from pathlib import Path

from matplotlib.figure import Figure

from gantrylab.io import atomic_path

__all__ = ["render_latex", "render_equations", "split_matrix", "TITLES"]

#: What each derived expression is, for the report.
TITLES = {
    "T1": "kinetic energy of the cart (paper eq. 2)",
    "T2": "kinetic energy of the sphere's translation (eq. 3)",
    "T3": "kinetic energy of the rod's translation (eq. 4)",
    "T4": "kinetic energy of the rod's rotation about its centre (eq. 5)",
    "T5": "kinetic energy of the sphere's spin (eq. 6)",
    "U1": "potential energy of the spring (eq. 7)",
    "U2": "potential energy of the pendulum (eq. 8)",
    "L": "Lagrangian L = T - U (eq. 9)",
    "EL_theta": "Euler-Lagrange equation in theta (eq. 14)",
    "EL_x": "Euler-Lagrange equation in x (eq. 15)",
    "M": "mass matrix M(q), with M(q) q'' = f(q, q', F)",
    "f": "forcing f(q, q', F)",
    "J": "pendulum inertia about the pivot, J = l^2 A",
    "A": "coefficient A (eq. 16)",
    "B": "coefficient B (eq. 17)",
    "C": "coefficient C (eq. 18)",
    "numeric_theta": "numeric equation in theta (eq. 19)",
    "numeric_x": "numeric equation in x (eq. 20)",
}

_SYMBOL = {"M": "M", "f": "f"}


def split_matrix(tex: str) -> list[list[str]] | None:
    r"""Entries of ``\left[\begin{matrix} a & b\\ c & d \end{matrix}\right]``, or None if not a matrix."""
    m = re.search(r"\\begin\{matrix\}(.*)\\end\{matrix\}", tex, re.S)
    if not m:
        return None
    return [[c.strip() for c in row.split("&")] for row in m.group(1).split(r"\\")]


def render_latex(tex: str, path: str | Path, fontsize: float = 13.0) -> Path:
    """Typeset one LaTeX formula (math mode, without ``$``) to SVG.

    Parameters
    ----------
    tex : str
        The formula, in the subset of LaTeX that mathtext reads.
    path : str or Path
        Target ``.svg`` (written atomically).
    fontsize : float
        Size [pt].

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        If mathtext cannot parse the formula.
    """
    fig = Figure(figsize=(1.0, 0.4))
    fig.text(0.0, 0.0, f"${tex}$", fontsize=fontsize, math_fontfamily="cm")
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="svg", bbox_inches="tight", pad_inches=0.03, transparent=True)
    return path


def render_equations(eqs: dict[str, str], out: Path) -> tuple[list[Path], dict[str, list[dict]]]:
    """Typeset a dict of formulas (matrices entry by entry) into ``out``.

    Returns
    -------
    files : list of Path
        The SVG files.
    shown : dict
        Per formula: a list of ``{"file", "tex"}`` (several for a matrix); a
        formula mathtext cannot read is given as ``{"file": None, "tex", "error"}``.
    """
    files: list[Path] = []
    shown: dict[str, list[dict]] = {}
    for key, tex in eqs.items():
        base = key.split("_", 1)[1]
        cells = split_matrix(tex)
        if cells is not None:
            sym = _SYMBOL.get(base, base)
            parts = [
                (f"{sym}_{{{i + 1}{j + 1}}} = {c}" if len(row) > 1 else f"{sym}_{{{i + 1}}} = {c}")
                for i, row in enumerate(cells)
                for j, c in enumerate(row)
            ]
        else:
            lhs = "" if "=" in tex else (f"{base} = " if len(base) <= 2 else "")
            parts = [lhs + tex]
        items = []
        for n, part in enumerate(parts):
            target = out / f"{key}{'' if len(parts) == 1 else f'_{n + 1}'}.svg"
            try:
                files.append(render_latex(part, target))
                items.append({"file": str(target), "tex": part})
            except ValueError as exc:
                items.append({"file": None, "tex": part, "error": str(exc).splitlines()[0]})
        shown[key] = items
    return files, shown
