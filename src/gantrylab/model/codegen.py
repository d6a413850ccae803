"""Generate numeric Python functions from sympy expressions.

Each generated function has documented positional array arguments (their
order is in the docstring and in the ``argument_order`` attribute), works on
scalars or on arrays of any trailing shape (``q`` of shape ``(n, ...)``), and
keeps its source in ``__source__`` for inspection.  Common subexpressions are
eliminated with :func:`sympy.cse`.  Nothing is typed by hand: the expressions
come from the symbolic model.
"""

from __future__ import annotations

import keyword
from collections.abc import Callable, Sequence
from functools import lru_cache

import numpy as np
import sympy as sp
from sympy.printing.numpy import NumPyPrinter

__all__ = ["generate_function", "ArgSpec"]

ArgSpec = tuple  # (name, symbols, description)


def _pack(shape, *entries):
    """Stack scalar or array entries into an array of ``shape + broadcast shape``.

    Real inputs give a float array; complex inputs (complex-step
    differentiation) a complex one.
    """
    if all(np.ndim(e) == 0 for e in entries):
        out = np.array(entries).reshape(shape)
    else:
        arrays = np.broadcast_arrays(*[np.asarray(e) for e in entries])
        out = np.array(arrays).reshape(tuple(shape) + arrays[0].shape)
    return out if out.dtype.kind in "fc" else out.astype(float)


@lru_cache(maxsize=32)
def _cse(entries: tuple) -> tuple:
    """:func:`sympy.cse` of ``entries``; remembered, since a function and its scalar variant share it."""
    return sp.cse(list(entries), symbols=sp.numbered_symbols("_c"), optimizations="basic")


def _identifier(sym: sp.Symbol) -> str:
    name = str(sym)
    if not name.isidentifier() or keyword.iskeyword(name):
        raise ValueError(f"symbol {name!r} cannot be used as a Python argument name")
    return name


def generate_function(
    name: str,
    args: Sequence[ArgSpec],
    expr: sp.Matrix | sp.Expr,
    summary: str,
    returns: str,
    as_vector: bool = False,
    scalar: bool = False,
) -> Callable:
    """Compile a sympy expression or matrix into a numpy function.

    Parameters
    ----------
    name : str
        Function name.
    args : sequence of (str, sequence of sympy.Symbol, str)
        Positional arguments: the argument name, the symbols it unpacks into
        (in order) and a description (units).
    expr : sympy.Expr or sympy.Matrix
        What the function returns.  A matrix gives an array of its shape
        (followed by the broadcast shape of the inputs; a column vector gives a
        1-d array when ``as_vector``); an expression a scalar
        or an array of the inputs' shape.
    summary : str
        First line of the docstring.
    returns : str
        Description of the return value.
    as_vector : bool, default False
        Return a column matrix as a 1-d array.
    scalar : bool, default False
        Generate a scalar-only variant with the ``math`` module that returns a
        tuple of floats (several times faster per call for one point).

    Returns
    -------
    callable
        With attributes ``argument_order`` (a dict from argument name to the
        tuple of symbol names) and ``__source__``.
    """
    is_matrix = isinstance(expr, sp.MatrixBase)
    entries = list(expr) if is_matrix else [expr]
    replacements, reduced = _cse(tuple(entries))
    if scalar:
        from sympy.printing.pycode import PythonCodePrinter

        printer = PythonCodePrinter({"fully_qualified_modules": False, "inline": True})
    else:
        printer = NumPyPrinter({"fully_qualified_modules": False, "inline": True})

    doc_lines = [summary, "", "Parameters", "----------"]
    body = []
    order: dict[str, tuple[str, ...]] = {}
    seen: set[str] = set()
    for arg_name, symbols, description in args:
        names = [_identifier(s) for s in symbols]
        taken = [n for n in names if n in seen]
        if taken:
            raise ValueError(f"symbol {taken[0]!r} of argument {arg_name!r} is also in an earlier argument")
        seen.update(names)
        order[arg_name] = tuple(names)
        doc_lines.append(f"{arg_name} : array_like, shape ({len(names)}, ...)")
        doc_lines.append(f"    {description}: ({', '.join(names)})")
        if names:
            body.append(f"    {', '.join(names)}{',' if len(names) == 1 else ''} = {arg_name}")
    doc_lines += ["", "Returns", "-------", "ndarray", f"    {returns}"]
    for sym, sub in replacements:
        body.append(f"    {sym} = {printer.doprint(sub)}")
    printed = [printer.doprint(e) for e in reduced]
    if scalar:
        body.append(f"    return ({', '.join(printed)},)")
    elif is_matrix:
        shape = tuple(expr.shape)
        if as_vector:  # a column vector returned as a 1-d array
            shape = (shape[0],)
        body.append(f"    return _pack({shape!r}, {', '.join(printed)})")
    else:
        body.append(f"    return {printed[0]} + 0.0 * _zeros_like({args[0][0]})")
    doc = "\n    ".join(doc_lines)
    source = f'def {name}({", ".join(a[0] for a in args)}):\n    """{doc}\n    """\n' + "\n".join(body) + "\n"
    namespace = {
        "_pack": _pack,
        "_zeros_like": lambda a: np.zeros(np.shape(a)[1:]) if np.ndim(a) > 1 else 0.0,
    }
    namespace.update(
        {
            k: getattr(np, k)
            for k in ("sin", "cos", "tan", "sqrt", "exp", "log", "tanh", "cosh", "sinh", "arctan2", "abs", "pi")
        }
    )
    namespace["numpy"] = np
    if scalar:
        import math

        namespace.update(
            {k: getattr(math, k) for k in ("sin", "cos", "tan", "sqrt", "exp", "log", "tanh", "cosh", "sinh", "pi")}
        )
        namespace["atan2"] = math.atan2
    code = compile(source, f"<gantrylab generated {name}>", "exec")
    exec(code, namespace)
    fn = namespace[name]
    fn.argument_order = order
    fn.__source__ = source
    return fn
