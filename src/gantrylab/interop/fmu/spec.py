r"""What an FMU of a crane holds: its variables, their value references, and the symbolic model.

:func:`fmu_model` reads a crane (the paper's, in one of its configurations,
or a member of the family) into an :class:`FmuModel`: the state, input,
parameter and output variables with their units and start values, and the
expressions the C code is generated from, :math:`M(q)`, :math:`f(q, \dot q, u)`
(with :math:`M(q)\,\ddot q = f`) and the energy :math:`T + U`, in plain
symbols.  Nothing here is typed by hand: the expressions are the symbolic
model's own.

Value references (one real array in the FMU, in this order): the states
:math:`z`, their derivatives, the inputs, the parameters, then the outputs
(:data:`OUTPUTS`).  The variable of value reference ``k`` has index ``k + 1``
in ``modelDescription.xml``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import sympy as sp

from gantrylab.errors import OptionError
from gantrylab.model.crane import CONFIGS
from gantrylab.model.family.build import member_system
from gantrylab.model.family.description import PARAMETER_INFO, CraneDescription
from gantrylab.model.numeric import crane_model
from gantrylab.params import FIELDS, CraneParams

__all__ = ["Variable", "FmuModel", "fmu_model", "OUTPUTS", "derivative_unit"]

#: The outputs beside the states, by name: (unit, description).
OUTPUTS = {"energy": ("J", "total mechanical energy T + U of the symbolic model")}

_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class Variable:
    """One scalar variable of the FMU: its name, unit (SI), description and start value (None: calculated)."""

    name: str
    unit: str
    description: str
    start: float | None = None


def derivative_unit(unit: str) -> str:
    """The unit of a time derivative: ``"m"`` gives ``"m/s"``, ``"m/s"`` gives ``"m/s^2"``."""
    return unit[:-2] + "/s^2" if unit.endswith("/s") else unit + "/s"


@dataclass(frozen=True)
class FmuModel:
    """A crane as an FMU sees it.

    Attributes
    ----------
    identifier : str
        The FMI ``modelIdentifier``: a C identifier, the binary's name.
    title : str
        What the crane is (the ``description`` attribute of the model).
    states : tuple of Variable
        The state :math:`z`, in the order of the continuous-state vector.
    inputs, parameters : tuple of Variable
        In the order of the symbolic model's ``inputs`` and of ``p_symbols``.
    q_index, qd_index : tuple of int
        Where each coordinate :math:`q_i` and each speed :math:`\\dot q_i` sits in :math:`z`.
    q_symbols, qd_symbols, u_symbols, p_symbols : tuple of sympy.Symbol
        The plain symbols of the expressions, in the order of the variables.
    mass_matrix : sympy.Matrix
        :math:`M(q)`, n x n.
    forcing : sympy.Matrix
        :math:`f(q, \\dot q, u)`, n x 1, with :math:`M\\ddot q = f`.
    energy : sympy.Expr
        :math:`T + U` [J].
    """

    identifier: str
    title: str
    states: tuple[Variable, ...]
    inputs: tuple[Variable, ...]
    parameters: tuple[Variable, ...]
    q_index: tuple[int, ...]
    qd_index: tuple[int, ...]
    q_symbols: tuple
    qd_symbols: tuple
    u_symbols: tuple
    p_symbols: tuple
    mass_matrix: sp.Matrix
    forcing: sp.Matrix
    energy: sp.Expr

    @property
    def derivatives(self) -> tuple[Variable, ...]:
        """``der(NAME)`` of every state, in the state's order."""
        return tuple(
            Variable(f"der({s.name})", derivative_unit(s.unit), f"time derivative of {s.name}") for s in self.states
        )

    @property
    def outputs(self) -> tuple[Variable, ...]:
        """The outputs beside the states (:data:`OUTPUTS`)."""
        return tuple(Variable(k, unit, text) for k, (unit, text) in OUTPUTS.items())

    def sections(self) -> dict[str, tuple[int, tuple[Variable, ...]]]:
        """Each kind of variable with its first value reference: states, derivatives, inputs, parameters, outputs."""
        out, vr = {}, 0
        for kind in ("states", "derivatives", "inputs", "parameters", "outputs"):
            group = getattr(self, kind)
            out[kind] = (vr, group)
            vr += len(group)
        return out

    def variables(self) -> list[tuple[int, str, Variable]]:
        """Every variable as ``(value reference, kind, variable)``, by value reference."""
        return [(first + i, kind, v) for kind, (first, group) in self.sections().items() for i, v in enumerate(group)]

    def dependencies(self) -> dict[int, tuple[int, ...]]:
        r"""What each derivative and each output is computed from, by value reference.

        For every derivative and output, the value references of the states,
        inputs and parameters whose symbols enter its expression: a state's own
        value reference for the state as output, :math:`\dot q_i` for
        :math:`\mathrm{der}(q_i)`, the symbols of :math:`M` and :math:`f` in
        the rows coupled to :math:`i` through :math:`M` (its inverse mixes
        those rows) for :math:`\mathrm{der}(\dot q_i)`, those of :math:`T + U`
        for the energy.  A symbol that cancels in the expression may be listed;
        none that enters is left out.
        """
        sec = self.sections()
        z0, d0, u0, p0, y0 = (sec[k][0] for k in ("states", "derivatives", "inputs", "parameters", "outputs"))
        vr_of = {s: z0 + k for s, k in zip(self.q_symbols, self.q_index)}
        vr_of.update({s: z0 + k for s, k in zip(self.qd_symbols, self.qd_index)})
        vr_of.update({s: u0 + i for i, s in enumerate(self.u_symbols)})
        vr_of.update({s: p0 + i for i, s in enumerate(self.p_symbols)})

        def known(*exprs) -> tuple[int, ...]:
            free = set().union(*(sp.sympify(e).free_symbols for e in exprs))
            return tuple(sorted(vr_of[s] for s in free if s in vr_of))

        n = len(self.q_symbols)
        root = list(range(n))

        def find(i: int) -> int:
            while root[i] != i:
                i = root[i]
            return i

        for i in range(n):
            for j in range(i + 1, n):
                if self.mass_matrix[i, j] != 0 or self.mass_matrix[j, i] != 0:
                    root[find(i)] = find(j)
        out = {z0 + k: (z0 + k,) for k in range(len(self.states))}
        for i in range(n):
            out[d0 + self.q_index[i]] = (z0 + self.qd_index[i],)
            rows = [r for r in range(n) if find(r) == find(i)]
            out[d0 + self.qd_index[i]] = known(
                *(self.mass_matrix[r, c] for r in rows for c in range(n)), *(self.forcing[r] for r in rows)
            )
        for k, v in enumerate(self.outputs):
            if v.name == "energy":
                out[y0 + k] = known(self.energy)
        return dict(sorted(out.items()))


def _check_names(variables) -> None:
    seen: set[str] = set()
    for v in variables:
        if v.name in seen:  # pragma: no cover - the models' names are distinct
            raise ValueError(f"two variables of the FMU are named {v.name!r}")
        seen.add(v.name)


def _identifier(text: str) -> str:
    ident = "gantrylab_" + re.sub(r"[^A-Za-z0-9_]", "_", text)
    if not _IDENTIFIER.match(ident):  # pragma: no cover - the substitution leaves only identifier characters
        raise ValueError(f"{ident!r} is no C identifier")
    return ident


def _used(symbols, *exprs) -> tuple:
    free = set().union(*(e.free_symbols for e in exprs))
    return tuple(s for s in symbols if s in free)


def _where(names, wanted) -> tuple[int, ...]:
    return tuple(list(names).index(w) for w in wanted)


def _paper(params: CraneParams, config: str, name: str) -> FmuModel:
    model = crane_model(params, config)
    s = model.system
    ps = s.plain_symbols
    M = s.to_plain(s.mass_matrix)
    f = s.to_plain(s.forcing)
    E = s.to_plain(s.energy)
    p_syms = _used(s.parameters, M, f, E)
    params_ = tuple(
        Variable(str(p), FIELDS[str(p)].unit, FIELDS[str(p)].description, float(getattr(params, str(p))))
        for p in p_syms
    )
    states = tuple(
        Variable(n, u, f"{'speed' if n.endswith('_dot') else 'coordinate'} {n}", 0.0)
        for n, u in zip(model.state_names, model.state_units)
    )
    inputs = tuple(Variable(str(u), "N", "horizontal force on the cart", 0.0) for u in s.inputs)
    return FmuModel(
        identifier=_identifier(f"{name}_{config}"),
        title=f"{s.description}; configuration {config!r} ({s.name})",
        states=states,
        inputs=inputs,
        parameters=params_,
        q_index=_where(model.state_names, s.coordinate_names()),
        qd_index=_where(model.state_names, [f"{c}_dot" for c in s.coordinate_names()]),
        q_symbols=ps["q"],
        qd_symbols=ps["qd"],
        u_symbols=tuple(s.inputs),
        p_symbols=p_syms,
        mass_matrix=M,
        forcing=f,
        energy=E,
    )


_INPUT_TEXT = {
    "F_x": "force along x (bridge, or the planar trolley)",
    "F_y": "force along y on the trolley",
    "F_h": "hoist pull on the rope (positive lifts)",
    "tau_h": "hoist drum torque (positive lifts)",
}


def _member(desc: CraneDescription, name: str) -> FmuModel:
    s = member_system(desc, friction=True, inputs=True)
    ps = s.plain_symbols
    M = s.to_plain(s.mass_matrix)
    f = s.to_plain(s.forcing)
    E = s.to_plain(s.energy)
    p_syms = _used(s.parameters, M, f, E)
    params_ = tuple(
        Variable(str(p), PARAMETER_INFO[str(p)][2][0], PARAMETER_INFO[str(p)][1], float(desc.values[str(p)]))
        for p in p_syms
    )
    units = desc.units()
    names = desc.state_names()
    # at rest, hanging; a hoisted rope at the description's length (its initial state)
    start = {"l": float(desc.values["l"])} if desc.hoisted else {}
    states = tuple(
        Variable(n, units[n], f"{'speed' if n.endswith('_dot') else 'coordinate'} {n}", start.get(n, 0.0))
        for n in names
    )
    inputs = tuple(Variable(str(u), units[str(u)], _INPUT_TEXT[str(u)], 0.0) for u in s.inputs)
    return FmuModel(
        identifier=_identifier(name),
        title=desc.description or s.description,
        states=states,
        inputs=inputs,
        parameters=params_,
        q_index=_where(names, s.coordinate_names()),
        qd_index=_where(names, [f"{c}_dot" for c in s.coordinate_names()]),
        q_symbols=ps["q"],
        qd_symbols=ps["qd"],
        u_symbols=tuple(s.inputs),
        p_symbols=p_syms,
        mass_matrix=M,
        forcing=f,
        energy=E,
    )


def fmu_model(crane: CraneParams | CraneDescription, config: str = "forced", name: str | None = None) -> FmuModel:
    """The FMU's view of a crane.

    Parameters
    ----------
    crane : CraneParams or CraneDescription
        The paper's crane (its parameters, or a description of type ``paper``)
        or a member of the family (a ``planar`` or ``overhead`` description,
        with friction and every input of the description).
    config : str, default ``"forced"``
        The paper's crane only: ``"forced"`` (friction, the force ``F`` on the
        cart, no spring), ``"full"`` (the same with the spring) or ``"free"``
        (spring, no friction, no input).
    name : str, optional
        The crane's name in the model identifier ``gantrylab_NAME``
        (default: the description's name, ``paper`` for :class:`CraneParams`).

    Returns
    -------
    FmuModel

    Raises
    ------
    OptionError
        On an unknown configuration, or a configuration given for a member.
    """
    if isinstance(crane, CraneDescription) and crane.type == "paper":
        name = name or crane.name or "paper"
        crane = CraneParams.from_mapping(crane.paper)
    if isinstance(crane, CraneParams):
        if config not in CONFIGS:
            raise OptionError(f"config = {config!r} is unknown; allowed: {', '.join(CONFIGS)}")
        fm = _paper(crane, config, name or "paper")
    elif isinstance(crane, CraneDescription):
        if config != "forced":
            raise OptionError(
                f"config = {config!r} applies to the paper's crane only; a member of the family is exported with "
                "its friction and every input (leave config at 'forced')"
            )
        fm = _member(crane, name or crane.name or crane.type)
    else:
        raise TypeError(f"crane must be a CraneParams or a CraneDescription, got {type(crane).__name__}")
    _check_names(v for _, _, v in fm.variables())
    return fm
