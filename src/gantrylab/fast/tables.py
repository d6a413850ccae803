"""Piecewise-constant functions of time for the engine's laws: force profiles, phases of a move.

A law's table is a function :math:`v(t)` equal to :math:`v_0` before its first
breakpoint :math:`t_1`, :math:`v_k` on :math:`[t_k, t_{k+1})` and :math:`v_L`
after the last.  The tables of a batch are the rows of one array (see
:func:`table_array`); each run names its row by a gain.  The integrator lands
a step on every breakpoint and holds the values within a step, so that the
right-hand side is smooth in every step (:mod:`gantrylab.fast.dop853`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from gantrylab.errors import OptionError

__all__ = ["table_array", "table_index", "table_value", "next_breakpoint"]


def table_array(tables) -> np.ndarray:
    """The array of a batch's tables: one row ``[L, t_1 .. t_L, (pad), v_0 .. v_L, (pad)]`` each.

    Parameters
    ----------
    tables : sequence of (times, values)
        ``times`` increasing (L of them), ``values`` one more than ``times``.
    """
    rows = []
    for k, (times, values) in enumerate(tables):
        times = np.asarray(times, dtype=float).reshape(-1)
        values = np.asarray(values, dtype=float).reshape(-1)
        if values.size != times.size + 1:
            raise OptionError(f"table {k}: {times.size} breakpoints need {times.size + 1} values, got {values.size}")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values))):
            raise OptionError(f"table {k}: breakpoints and values must be finite")
        if np.any(np.diff(times) <= 0.0):
            raise OptionError(f"table {k}: the breakpoints must increase strictly")
        rows.append((times, values))
    width = max([t.size for t, _ in rows], default=0)
    out = np.zeros((max(len(rows), 1), 2 * width + 2))
    for k, (times, values) in enumerate(rows):
        out[k, 0] = times.size
        out[k, 1 : 1 + times.size] = times
        out[k, 1 + width : 2 + width + times.size] = values
    return out


@njit(nogil=True, error_model="numpy")
def table_index(TAB, row, t):
    """The number of breakpoints of table ``row`` at or before ``t``."""
    n = int(TAB[row, 0])
    k = 0
    while k < n and TAB[row, 1 + k] <= t:
        k += 1
    return k


@njit(nogil=True, error_model="numpy")
def table_value(TAB, row, k):
    """The value of table ``row`` after its ``k``-th breakpoint."""
    width = (TAB.shape[1] - 2) // 2
    return TAB[row, 1 + width + k]


@njit(nogil=True, error_model="numpy")
def next_breakpoint(TAB, row, k):
    """The breakpoint after the ``k``-th of table ``row`` (inf after the last)."""
    return TAB[row, 1 + k] if k < int(TAB[row, 0]) else np.inf
