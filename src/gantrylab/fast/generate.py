r"""Print a closed loop's expressions as the numba functions the engine's integrator calls.

A loop is a plant (a :class:`~gantrylab.model.lagrange.LagrangianSystem`: its
mass matrix :math:`M(q)` and forcing :math:`f(q, \dot q, u)`) with a law (a
:class:`~gantrylab.control.form.LawForm`).  Its state is the plant's
:math:`(q, \dot q)` followed by the law's states.  :func:`loop_source` prints
six straight-line functions of it, the only generated code of the engine:

``prep(P, G, TAB, C)``
    The run's constants: the plant parameters ``P``, the law's gains ``G``, and
    every term of the expressions that depends on them only (inertias, the
    reciprocal of a constant pivot of :math:`M`, the path's factors), computed
    once per run instead of at every evaluation.
``init(y0, C, y)``
    The loop's initial state from the plant's.
``rhs(t, y, C, s, TV, V, dy)``
    The derivative, with the switching signs ``s`` and the tables ``TV`` held
    (and in ``V`` the lowest product of a held sign and its switching function,
    negative where a stage lies across a switching surface): the raw commands, the
    applied commands (each at its limit where its signs say so), :math:`M` and
    :math:`f`, the accelerations by Gaussian elimination of the symmetric
    positive-definite :math:`M` (unrolled, no pivoting: never inverted
    symbolically), and the law's rates.
``rhs1(j, tv, y, C, s, TV, V, dy)``
    The same derivative for lane ``j`` alone (a step of one run, :mod:`gantrylab.fast.stepper`).
``switches(t, y, C, s, g)``
    The switching functions: for each limited input :math:`u_\max - u_\text{raw}`
    and :math:`u_\text{raw} + u_\max` (both positive inside the limits), then the
    law's own.
``signals(j, TG, YG, k0, k1, C)``
    The law's output signals at the grid points ``k0 .. k1-1`` from the states
    there (``YG``'s rows after the states: row c holds column c at every grid point), each limited command as
    :math:`\min(\max(u_\text{raw}, -u_\max), u_\max)`: the applied command,
    but for grid points within the location tolerance of a switch.

The expressions are reduced with :func:`sympy.cse` and printed with Python's
:mod:`math`, each compiled with its type from
:data:`gantrylab.fast.dop853.FUNCTION_TYPES` (the integrator takes them as
first-class functions) and cached by numba beside the source.
"""

from __future__ import annotations

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from gantrylab.control.form import LawForm, applied, raw, saturation
from gantrylab.errors import OptionError

__all__ = ["loop_source", "LoopLayout"]

_DECO = "@njit(FUNCTION_TYPES[{name!r}], cache=True, nogil=True, error_model='numpy', fastmath={{'contract'}})"


class _Printer(PythonCodePrinter):
    def _print_Piecewise(self, expr):
        out = self._print(expr.args[-1].expr)
        for e, c in reversed(expr.args[:-1]):
            out = f"(({self._print(e)}) if ({self._print(c)}) else ({out}))"
        return out

    def _print_Pow(self, expr, rational=False):
        b, e = expr.args
        if e.is_Integer and 1 < abs(int(e)) <= 4:
            base = self.parenthesize(b, 60)
            prod = " * ".join([base] * abs(int(e)))
            return f"({prod})" if e > 0 else f"(1.0 / ({prod}))"
        if e == -1:
            return f"(1.0 / {self.parenthesize(b, 60)})"
        if e == sp.Rational(1, 2):
            return f"math.sqrt({self._print(b)})"
        return super()._print_Pow(expr, rational=rational)

    def _print_sin(self, expr):
        return f"vsin({self._print(expr.args[0])})"

    def _print_cos(self, expr):
        return f"vcos({self._print(expr.args[0])})"

    def _print_tanh(self, expr):
        return f"vtanh({self._print(expr.args[0])})"


class _ScalarPrinter(_Printer):
    """The C library's functions: for the one-lane functions, which are not vectorised (less code to compile)."""

    def _print_sin(self, expr):
        return f"math.sin({self._print(expr.args[0])})"

    def _print_cos(self, expr):
        return f"math.cos({self._print(expr.args[0])})"

    def _print_tanh(self, expr):
        return f"math.tanh({self._print(expr.args[0])})"


class _SmallAnglePrinter(_Printer):
    """Sine and cosine of arguments known to lie within pi/4 (no reduction: the same bits as vsin, vcos there)."""

    def _print_sin(self, expr):
        return f"vsin_small({self._print(expr.args[0])})"

    def _print_cos(self, expr):
        return f"vcos_small({self._print(expr.args[0])})"


_PRINTERS = {
    True: _Printer({"fully_qualified_modules": True, "standard": "python3"}),
    False: _ScalarPrinter({"fully_qualified_modules": True, "standard": "python3"}),
    "small": _SmallAnglePrinter({"fully_qualified_modules": True, "standard": "python3"}),
}


def _pr(e, vector: bool | str = False) -> str:
    """``e`` printed for one lane (False), for the lanes' loop (True) or for its small-angle loop ("small")."""
    return _PRINTERS[vector].doprint(e)


class LoopLayout:
    """Names and sizes of a loop's arrays (state, constants, switches, signals)."""

    def __init__(self, system, law: LawForm):
        ps = system.plain_symbols
        self.n = system.n
        self.q, self.qd = tuple(ps["q"]), tuple(ps["qd"])
        self.params = tuple(system.parameters)
        self.inputs = tuple(system.inputs)
        if len(law.commands) != len(self.inputs):
            raise OptionError(f"law {law.key} gives {len(law.commands)} commands for {len(self.inputs)} inputs")
        self.states = self.q + self.qd + tuple(law.states)
        self.state_names = tuple(system.coordinate_names()) + tuple(f"{c}_dot" for c in system.coordinate_names())
        self.state_names += tuple(law.state_names)
        self.ny = len(self.states)
        self.limited = [k for k, lim in enumerate(law.limits) if lim is not None]
        self.nsw = 2 * len(self.limited) + len(law.switches)
        self.signal_names = tuple(n for n, _ in law.signals)
        self.nsig = len(law.signals)
        self.gain_names = tuple(law.gain_names)
        self.param_names = tuple(str(p) for p in self.params)


def _hoist(exprs, consts, table):
    """Replace the parts of ``exprs`` that depend on ``consts`` only by symbols ``_c<k>`` (recorded in ``table``).

    In a sum or a product the constant operands are grouped first, so that
    ``a * b * sin(theta)`` becomes ``_c0 * sin(theta)``.
    """

    def const(e):
        return not e.is_Number and bool(e.free_symbols) and e.free_symbols <= consts

    def name(e):
        if e.is_Symbol:
            return e
        if e not in table:
            table[e] = sp.Symbol(f"_c{len(table)}", real=True)
        return table[e]

    def rec(e):
        if e.is_Atom:
            return e
        if const(e):
            return name(e)
        if isinstance(e, (sp.Add, sp.Mul)):
            fixed = [a for a in e.args if const(a)]
            rest = [rec(a) for a in e.args if not const(a)]
            fixed = [name(e.func(*fixed))] if len(fixed) > 1 else [name(a) for a in fixed]
            return e.func(*(fixed + rest), evaluate=False)
        if isinstance(e, sp.Piecewise):
            return sp.Piecewise(*[(rec(a), c) for a, c in e.args], evaluate=False)
        return e.func(*[rec(a) for a in e.args])

    return [rec(sp.sympify(e)) for e in exprs]


def _cse_lines(targets, exprs, prefix, indent="    ", vector=False):
    subs, reduced = sp.cse(list(exprs), symbols=sp.numbered_symbols(prefix), optimizations="basic")
    lines = [f"{indent}{s} = {_pr(v, vector)}" for s, v in subs]
    lines += [f"{indent}{t} = {_pr(e, vector)}" for t, e in zip(targets, reduced)]
    return lines


def _solve_spd(n, m, f, out, indent):
    """Unrolled Gaussian elimination for ``M a = f`` (M symmetric positive definite, no pivoting)."""
    i = indent
    lines = []
    a = [[m(r, c) for c in range(n)] for r in range(n)]
    b = [f(r) for r in range(n)]
    for k in range(n):
        lines.append(f"{i}_inv{k} = 1.0 / {a[k][k]}")
        for r in range(k + 1, n):
            lines.append(f"{i}_l{r}_{k} = {a[r][k]} * _inv{k}")
            for c in range(k + 1, n):
                lines.append(f"{i}_a{r}_{c}_{k} = {a[r][c]} - _l{r}_{k} * {a[k][c]}")
                a[r][c] = f"_a{r}_{c}_{k}"
            lines.append(f"{i}_b{r}_{k} = {b[r]} - _l{r}_{k} * {b[k]}")
            b[r] = f"_b{r}_{k}"
    for k in range(n - 1, -1, -1):
        acc = b[k]
        for c in range(k + 1, n):
            acc = f"({acc} - {a[k][c]} * {out[c]})"
        lines.append(f"{i}{out[k]} = {acc} * _inv{k}")
    return lines


def _function(name, args, body, doc):
    return "\n".join([_DECO.format(name=name), f"def {name}({args}):", f'    """{doc}"""', *body, ""])


def _lane_function(body):
    """``rhs1``: one lane's derivative, typed as :data:`gantrylab.fast.stepper.RHS1_TYPE`."""
    deco = _DECO.format(name="rhs1").replace("FUNCTION_TYPES['rhs1']", "RHS1_TYPE")
    doc = '    """Lane j\'s derivative alone, switching signs held."""'
    return "\n".join([deco, "def rhs1(j, tv, y, C, s, TV, V, dy):", doc, *body, ""])


def _named_odd(exprs, fn, table):
    """Replace every ``fn(a)`` (an odd function) by ``±_<fn><k>``, one symbol per argument up to its sign."""

    def canon(arg):
        e = sp.expand(arg)
        return (e, 1) if sp.default_sort_key(e) <= sp.default_sort_key(-e) else (sp.expand(-e), -1)

    def rep(node):
        e, sign = canon(node.args[0])
        if e not in table:
            table[e] = sp.Symbol(f"_{fn.__name__}{len(table)}", real=True)
        return sign * table[e]

    return [sp.sympify(x).replace(lambda a: isinstance(a, fn), rep) for x in exprs]


def loop_source(system, law: LawForm, title: str) -> tuple[str, LoopLayout]:
    """The generated module of a closed loop, and the layout of its arrays.

    Parameters
    ----------
    system : LagrangianSystem
        The plant.
    law : LawForm
        The law.
    title : str
        A line saying what the loop is (the module docstring's first line).
    """
    L = LoopLayout(system, law)
    n = L.n
    # parameters under names that cannot clash with the functions' arguments (g, s, t, y, C)
    rename = {p: sp.Symbol(f"_P_{p}", real=True) for p in L.params}
    rename.update({z: sp.Symbol(f"_z_{z}", real=True) for z in L.states})
    # the law's own symbols too (a gain named k, j, t or s would shadow a local), and its time as t
    rename.update({g: sp.Symbol(f"_G{k}", real=True) for k, g in enumerate(law.gains)})
    rename.update({v: sp.Symbol(f"_T{k}", real=True) for k, (v, _) in enumerate(law.tables)})
    rename.update({v: sp.Symbol(f"_S{k}", real=True) for k, v in enumerate(law.signs)})
    rename[law.t] = sp.Symbol("t", real=True)
    params = tuple(rename[p] for p in L.params)
    G = tuple(rename[g] for g in law.gains)
    limits = [None if lim is None else rename[lim] for lim in law.limits]
    signs = [rename[v] for v in law.signs]
    consts = set(params) | set(G)

    def own(e):
        return sp.sympify(e).xreplace(rename)

    Mm = system.to_plain(system.mass_matrix).xreplace(rename)
    fvec = system.to_plain(system.forcing).xreplace(rename)
    ui = {u: applied(k) for k, u in enumerate(L.inputs)}
    groups = {
        "raw": [sp.expand(own(c)) for c in law.commands],
        "plant": [sp.expand(Mm[r, c]) for r in range(n) for c in range(r, n)]
        + [sp.expand(fvec[r].xreplace(ui)) for r in range(n)],
        "rates": [own(e) for e in law.rates],
        "sw": [own(e) for e in law.switches],
        "sig": [own(e) for _, e in law.signals],
        "init": [own(e) for e in law.initial],
    }
    # one tanh per argument (the path's, whatever sign or form its copies took)
    tanhs: dict = {}
    for k in groups:
        groups[k] = _named_odd(groups[k], sp.tanh, tanhs)
    table: dict = {}
    aux_args = _hoist(list(tanhs.keys()), consts, table)
    for k in groups:
        groups[k] = _hoist(groups[k], consts, table)
    aux_exprs = [sp.tanh(a) for a in aux_args]
    aux_names = [str(v) for v in tanhs.values()]

    cnames = [str(p) for p in params] + [str(g) for g in G] + [str(c) for c in table.values()]
    mnames = [f"_m{r}_{c}" for r in range(n) for c in range(r, n)]
    fnames = [f"_f{r}" for r in range(n)]

    def load(arr, names, ind, lane=True):
        return [f"{ind}{nm} = {arr}[{k} * W + j]" if lane else f"{ind}{nm} = {arr}[{k}]" for k, nm in enumerate(names)]

    tab_syms = [str(rename[v]) for v, _ in law.tables]
    tab_rows = [cnames.index(str(rename[rg])) for _, rg in law.tables]

    def commands(ind, vector=False):
        lines = [f"{ind}{v} = TV[{k} * W + j]" for k, v in enumerate(tab_syms)]
        lines += _cse_lines(aux_names, aux_exprs, "_x", ind, vector)
        lines += _cse_lines([str(raw(k)) for k in range(len(law.commands))], groups["raw"], "_w", ind, vector)
        j = 0
        for k, lim in enumerate(limits):
            u, r_, sat = applied(k), raw(k), saturation(k)
            if lim is None:
                lines += [f"{ind}{sat} = 0.0", f"{ind}{u} = {r_}"]
                continue
            # a held sign of 0: the switching function's own sign (a lane freed from the events)
            hi_, lo_ = f"s[{j} * W + j]", f"s[{j + 1} * W + j]"
            lines.append(f"{ind}_e{j} = {hi_} if {hi_} != 0.0 else (1.0 if {lim} - {r_} >= 0.0 else -1.0)")
            lines.append(f"{ind}_e{j + 1} = {lo_} if {lo_} != 0.0 else (1.0 if {r_} + {lim} >= 0.0 else -1.0)")
            lines.append(f"{ind}{sat} = 1.0 if _e{j} < 0.0 else (-1.0 if _e{j + 1} < 0.0 else 0.0)")
            lines.append(f"{ind}{u} = {lim} if {sat} > 0.0 else (-{lim} if {sat} < 0.0 else {r_})")
            j += 2
        for k, sgn in enumerate(signs):
            held = f"s[{j + k} * W + j]"
            live = _pr(groups["sw"][k], vector)
            lines.append(f"{ind}{sgn} = {held} if {held} != 0.0 else (1.0 if {live} >= 0.0 else -1.0)")
        return lines

    state_syms = [str(rename[v]) for v in L.states]
    # prep: parameters, gains, then the hoisted constants
    npg = len(params) + len(G)
    prep = [f"    C[{k} * W + j] = P[r, {k}]" for k in range(len(params))]
    prep += [f"    C[{len(params) + k} * W + j] = G[r, {k}]" for k in range(len(G))]
    prep += load("C", cnames[:npg], "    ")
    prep += _cse_lines([f"C[{npg + k} * W + j]" for k in range(len(table))], list(table.keys()), "_h")

    def _rhs_loop(vector, i0):
        """The lanes' loop of rhs, its body printed by the printer ``vector``, indented from i0."""
        i8 = i0 + "    "
        body = [f"{i0}for j in range(W):", f"{i8}t = tv[j]"] + load("y", state_syms, i8) + load("C", cnames, i8)
        body += commands(i8, vector=vector)
        # the lowest held sign times its switching function at this stage: negative if a stage is across
        viol = []
        j = 0
        for k in L.limited:
            lim = limits[k]
            viol += [f"s[{j} * W + j] * ({lim} - {raw(k)})", f"s[{j + 1} * W + j] * ({raw(k)} + {lim})"]
            j += 2
        if groups["sw"]:
            body += _cse_lines([f"_g{k}" for k in range(len(groups["sw"]))], groups["sw"], "_sv", i8, vector=vector)
            viol += [f"s[{j + k} * W + j] * _g{k}" for k in range(len(groups["sw"]))]
        if viol:
            low = f"min(V[j], {', '.join(viol)})" if len(viol) > 1 else f"min(V[j], {viol[0]})"
            body.append(f"{i8}V[j] = {low}")
        nr = len(groups["rates"])
        targets = mnames + fnames + [f"_rate{k}" for k in range(nr)]
        body += _cse_lines(targets, groups["plant"] + groups["rates"], "_p", i8, vector=vector)

        def mij(r, c):
            r, c = min(r, c), max(r, c)
            return f"_m{r}_{c}"

        acc = [f"_acc{k}" for k in range(n)]
        body += _solve_spd(n, mij, lambda r: f"_f{r}", acc, i8)
        body += [f"{i8}dy[{k} * W + j] = {state_syms[n + k]}" for k in range(n)]
        body += [f"{i8}dy[{n + k} * W + j] = {a}" for k, a in enumerate(acc)]
        body += [f"{i8}dy[{2 * n + k} * W + j] = _rate{k}" for k in range(nr)]
        return body

    # rhs: every lane, no branch; a second loop without the angles' reduction when every lane's
    # sine and cosine arguments lie within pi/4 (the same bits, fewer operations)
    trig = sorted(
        {a.args[0] for k in ("raw", "plant", "rates", "sw") for e in groups[k] for a in e.atoms(sp.sin, sp.cos)},
        key=sp.default_sort_key,
    )
    i8 = "        "
    if trig:
        loops = [("small", "    if _big < SMALL_ANGLE:", "        "), (True, "    else:", "        ")]
        body = ["    _big = 0.0", "    for j in range(W):"] + load("y", state_syms, i8) + load("C", cnames, i8)
        body.append(f"{i8}_big = max(_big, {', '.join(f'abs({_pr(a, True)})' for a in trig)})")
        for mode, head, ind in loops:
            body += [head] + _rhs_loop(mode, ind)
    else:
        body = _rhs_loop(True, "    ")
    # rhs1: one lane, the same expressions and functions as a lane of rhs (the same bits)
    lane_body = _rhs_loop(True, "")[1:]
    # switches: one lane
    sw = load("y", state_syms, "    ") + load("C", cnames, "    ") + commands("    ")
    j = 0
    for k in L.limited:
        lim = limits[k]
        sw += [f"    g[{j}] = {lim} - {raw(k)}", f"    g[{j + 1}] = {raw(k)} + {lim}"]
        j += 2
    sw += _cse_lines([f"g[{j + k}]" for k in range(len(groups["sw"]))], groups["sw"], "_v")

    # signals: one lane, at every grid point (a loop over the points, no branch: vectorised)
    def grid_commands(ind):
        lines = [
            f"{ind}{v} = table_value(TAB, int({cnames[c]}), table_index(TAB, int({cnames[c]}), t))"
            for v, c in zip(tab_syms, tab_rows)
        ]
        lines += _cse_lines(aux_names, aux_exprs, "_x", ind, vector=True)
        lines += _cse_lines([str(raw(k)) for k in range(len(law.commands))], groups["raw"], "_w", ind, vector=True)
        for k, lim in enumerate(limits):
            u, r_ = applied(k), raw(k)
            lines.append(f"{ind}{u} = {r_}" if lim is None else f"{ind}{u} = min(max({r_}, -{lim}), {lim})")
        return lines

    sig = load("C", cnames, "    ") + ["    for k in range(k0, k1):", "        t = TG[k]"]
    sig += [f"        {nm} = YG[{i}, k]" for i, nm in enumerate(state_syms)]
    sig += grid_commands("        ")
    sig += _cse_lines([f"YG[{L.ny + i}, k]" for i in range(len(groups["sig"]))], groups["sig"], "_o", "        ", True)
    # init: one lane
    ini = [f"    {state_syms[k]} = Y0[r, {k}]" for k in range(2 * n)] + load("C", cnames, "    ")
    ini += [f"    y[{k} * W + j] = Y0[r, {k}]" for k in range(2 * n)]
    ini += _cse_lines([f"y[{2 * n + k} * W + j]" for k in range(len(groups["init"]))], groups["init"], "_i")

    parts = [
        f'"""{title}\n\nGenerated by gantrylab.fast.generate from the symbolic model: do not edit.\n"""',
        "import math",
        "",
        "from numba import njit",
        "",
        "from gantrylab.fast.dop853 import FUNCTION_TYPES",
        "from gantrylab.fast.dop853 import LANES as W",
        "from gantrylab.fast.stepper import RHS1_TYPE",
        "from gantrylab.fast.tables import table_index, table_value",
        "from gantrylab.fast.vmath import SMALL_ANGLE",
        "from gantrylab.fast.vmath import cos as vcos",
        "from gantrylab.fast.vmath import cos_small as vcos_small",
        "from gantrylab.fast.vmath import sin as vsin",
        "from gantrylab.fast.vmath import sin_small as vsin_small",
        "from gantrylab.fast.vmath import tanh as vtanh",
        "",
        f"NY, NC, NSW, NSIG = {L.ny}, {len(cnames)}, {L.nsw}, {L.nsig}",
        f"STATE_NAMES = {L.state_names!r}",
        f"PARAM_NAMES = {L.param_names!r}",
        f"GAIN_NAMES = {L.gain_names!r}",
        f"SIGNAL_NAMES = {L.signal_names!r}",
        f"PLANT_STATES = {2 * n}",
        f"TABLE_ROWS = {tuple(tab_rows)!r}",
        "",
        "",
        _function("prep", "P, G, TAB, r, C, j", prep, "Lane j's constants for run r."),
        _function("init", "Y0, r, C, y, j", ini, "Lane j's initial state for run r."),
        _function("rhs", "tv, y, C, s, TV, V, dy", body, "Every lane's derivative, switching signs held."),
        _lane_function(lane_body),
        _function("switches", "j, t, y, C, s, TV, g", sw, "Lane j's switching functions."),
        _function("signals", "j, TG, YG, k0, k1, C, TAB", sig, "Lane j's signals at the grid points k0 .. k1-1."),
    ]
    return "\n".join(parts), L
