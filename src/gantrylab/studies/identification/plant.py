r"""The crane as identification sees it: a parameter vector, a state, and their derivatives.

:class:`IdPlant` wraps the paper's forced crane (:func:`~gantrylab.model.numeric.crane_model`,
config ``"forced"``) or a member of the family (:func:`~gantrylab.model.family.numeric.member_model`)
and evaluates, for many states at once (trailing axis ``K``), the state derivative
:math:`\dot z = (\dot q, \ddot q)` with :math:`M(q, p)\,\ddot q = f(q, \dot q, u, p)`, and its
Jacobians with respect to the state and to the parameters:

.. math::

    \frac{\partial \ddot q}{\partial \xi} = M^{-1}\Big(\frac{\partial f}{\partial \xi}
    - \frac{\partial M}{\partial \xi}\,\ddot q\Big), \qquad \xi \in \{q, \dot q, u, p\}.

Every derivative comes from the symbolic model: the state and input Jacobians are the model's
generated functions (:class:`~gantrylab.model.numeric.GeneratedFunctions`), the parameter
Jacobians :math:`\partial f/\partial p` and :math:`\partial\,\mathrm{vec}(M)/\partial p` are
generated here from the same expressions (:func:`parameter_jacobians`).

A drive lag (a :class:`~gantrylab.sim.drives.ForceActuator` of time constant :math:`\tau`, its
small-signal model :meth:`~gantrylab.sim.drives.ForceActuator.linear`) adds one state per input,
the force the crane feels; the logged input is then the drive's command.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import sympy as sp

from gantrylab.errors import ParameterError
from gantrylab.model.codegen import generate_function
from gantrylab.model.family.description import PARAMETER_INFO, CraneDescription
from gantrylab.model.family.numeric import member_model
from gantrylab.model.family.presets import member_preset
from gantrylab.model.lagrange import LagrangianSystem
from gantrylab.model.numeric import GeneratedFunctions, crane_model, generate_numeric
from gantrylab.params import FIELDS, PRESETS, CraneParams
from gantrylab.sim.drives import ForceActuator

__all__ = ["IdPlant", "parameter_jacobians", "plant_for", "DRIVE_LAG"]

#: The name of the drive's lag time constant among the free parameters [s].
DRIVE_LAG = "tau"

_JAC_CACHE: dict[int, tuple[GeneratedFunctions, object, object]] = {}


def parameter_jacobians(system: LagrangianSystem):
    r"""Generated :math:`\partial f/\partial p` and :math:`\partial\,\mathrm{vec}(M)/\partial p` of a system.

    Parameters
    ----------
    system : LagrangianSystem
        The crane's symbolic system.

    Returns
    -------
    (callable, callable)
        ``dforcing_dp(q, qd, u, p) -> (n, P, ...)`` and ``dmass_dp(q, p) -> (n*n, P, ...)``
        (row-major :math:`M`), ``P`` the parameters in the order of ``system.parameters``.
    """
    fns = generate_numeric(system)
    hit = _JAC_CACHE.get(id(fns))
    if hit is not None and hit[0] is fns:
        return hit[1], hit[2]
    ps = system.plain_symbols
    p = tuple(system.parameters)
    pv = sp.Matrix(p)
    Mm = system.to_plain(system.mass_matrix)
    f = system.to_plain(system.forcing)
    a_q = ("q", ps["q"], "generalised coordinates")
    a_qd = ("qd", ps["qd"], "generalised velocities")
    a_u = ("u", tuple(system.inputs), "inputs")
    a_p = ("p", p, "parameters, SI")
    nm = system.name
    dfdp = generate_function(
        "dforcing_dp", [a_q, a_qd, a_u, a_p], f.jacobian(pv), f"Jacobian df/dp of {nm}.", "shape (n, P, ...)"
    )
    dmdp = generate_function(
        "dmass_dp",
        [a_q, a_p],
        Mm.reshape(system.n**2, 1).jacobian(pv),
        f"Jacobian of vec(M) (row-major) with respect to p, {nm}.",
        "shape (n*n, P, ...)",
    )
    _JAC_CACHE[id(fns)] = (fns, dfdp, dmdp)
    return dfdp, dmdp


def _bounds_paper(name: str) -> tuple[float, float]:
    f = FIELDS[name]
    return f.lower, f.upper


def _bounds_member(name: str) -> tuple[float, float]:
    _, lo, hi, _ = PARAMETER_INFO[name][2]
    return lo, hi


@dataclass(frozen=True, eq=False)
class IdPlant:
    """A crane with its parameters as a vector, for simulation-error identification.

    Build it with :func:`plant_for`.

    Attributes
    ----------
    name : str
        The crane's name (its preset, or ``crane.name``).
    crane : CraneParams or CraneDescription
        The crane with its nominal values.
    system : LagrangianSystem
        Its symbolic equations.
    param_names : tuple of str
        Every parameter of the model, in the model's order (``system.parameters``).
    values : numpy.ndarray
        Their nominal values (SI).
    state_names : tuple of str
        The crane's state, in its order.
    input_names : tuple of str
        The inputs.
    units : dict of str to str
        The unit of every state and input.
    """

    name: str
    crane: object
    system: LagrangianSystem
    param_names: tuple[str, ...]
    values: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    units: dict[str, str]
    q_idx: np.ndarray
    qd_idx: np.ndarray

    @property
    def n(self) -> int:
        """Number of generalised coordinates."""
        return len(self.q_idx)

    @property
    def coordinates(self) -> tuple[str, ...]:
        """The generalised coordinates' names (the states a position sensor reads)."""
        return tuple(self.state_names[i] for i in self.q_idx)

    @property
    def m(self) -> int:
        """Number of inputs."""
        return len(self.input_names)

    @cached_property
    def functions(self) -> GeneratedFunctions:
        """The model's generated functions."""
        return generate_numeric(self.system)

    @cached_property
    def _pjac(self):
        return parameter_jacobians(self.system)

    def bounds(self, name: str) -> tuple[float, float]:
        """The admissible range of a parameter (the range its file would be checked against)."""
        if isinstance(self.crane, CraneParams):
            return _bounds_paper(name)
        return _bounds_member(name)

    def unit(self, name: str) -> str:
        """The unit of a parameter."""
        if isinstance(self.crane, CraneParams):
            return FIELDS[name].unit
        return PARAMETER_INFO[name][2][0]

    def with_values(self, changes: dict[str, float]):
        """The crane (``CraneParams`` or ``CraneDescription``) with some parameter values changed (checked)."""
        if isinstance(self.crane, CraneParams):
            return self.crane.replace(**changes)
        return self.crane.replace(**changes)

    def parameter_file(self, changes: dict[str, float], header: str = "") -> str:
        """The TOML text of the crane with ``changes``: a file every command reads with ``--params``.

        The paper's crane is written as its parameters, a member as its description.  The fit sees
        the paper's forced crane, which has no spring: when the crane's ``K`` is its preset's, the
        file names the preset and leaves ``K`` to it (so that a command of the forced crane reads it,
        and the free crane keeps the preset's spring); otherwise all nine are written.
        """
        crane = self.with_values(changes)
        lines = [f"# {line}" for line in header.splitlines()] if header else []
        if isinstance(crane, CraneParams):
            values = crane.as_dict()
            if self.name in PRESETS and PRESETS[self.name]["K"] == values["K"]:
                lines.append(f"preset = {self.name!r}".replace("'", '"'))
                del values["K"]
            lines += [f"{k} = {v!r}" for k, v in values.items()]
            return "\n".join(lines) + "\n"
        return "\n".join(lines) + ("\n" if lines else "") + _toml(crane.as_table())

    @property
    def crane_state_defaults(self) -> dict[str, float]:
        """A state entry's value when nothing measures it: the rope length of a hoist (else 0)."""
        if isinstance(self.crane, CraneDescription) and "l" in self.coordinates:
            return {"l": self.crane.values["l"]}
        return {}

    # ------------------------------------------------------------ dynamics
    def derivatives(self, z, u, p, free: np.ndarray, *, jacobians: bool = True):
        r"""State derivatives of ``K`` states and, optionally, their Jacobians.

        Parameters
        ----------
        z : ndarray, shape (2n, K)
            States.
        u : ndarray, shape (m, K)
            The inputs (forces on the crane).
        p : ndarray, shape (P,)
            Every parameter's value, in the model's order.
        free : ndarray of int
            Indices into ``p`` of the parameters to differentiate by.
        jacobians : bool
            Also return the Jacobians.

        Returns
        -------
        zdot : ndarray, shape (2n, K)
        dz : ndarray, shape (2n, 2n, K)
            :math:`\partial\dot z/\partial z` (only with ``jacobians``).
        du : ndarray, shape (2n, m, K)
            :math:`\partial\dot z/\partial u`.
        dp : ndarray, shape (2n, len(free), K)
            :math:`\partial\dot z/\partial p_\text{free}`.
        """
        fn = self.functions
        n, K = self.n, z.shape[1]
        q, qd = z[self.q_idx], z[self.qd_idx]
        uu = u if self.m else np.zeros((1, K))
        if not jacobians and K <= 8:  # few states: the scalar generated code, column by column
            zdot = np.empty((2 * n, K))
            zdot[self.q_idx] = qd
            pt = tuple(map(float, p))
            for k in range(K):
                qk, qdk, uk = tuple(q[:, k]), tuple(qd[:, k]), tuple(uu[:, k])
                Mk = np.array(fn.mass_matrix_scalar(qk, pt)).reshape(n, n)
                zdot[self.qd_idx, k] = np.linalg.solve(Mk, np.array(fn.forcing_scalar(qk, qdk, uk, pt)))
            return zdot
        Mm = np.moveaxis(_trail(fn.mass_matrix(q, p), K, 2), -1, 0)  # (K, n, n)
        f = _trail(fn.forcing(q, qd, uu, p), K, 1).T  # (K, n)
        if not jacobians:
            zdot = np.empty((2 * n, K))
            zdot[self.q_idx] = qd
            zdot[self.qd_idx] = np.linalg.solve(Mm, f[..., None])[..., 0].T
            return zdot
        Minv = np.linalg.inv(Mm)  # one factorisation for the accelerations and every Jacobian
        qdd = np.einsum("Kij,Kj->Ki", Minv, f)  # (K, n)
        zdot = np.empty((2 * n, K))
        zdot[self.q_idx] = qd
        zdot[self.qd_idx] = qdd.T
        dfdp_fn, dmdp_fn = self._pjac
        dM = np.moveaxis(_trail(fn.dmass_dq(q, p), K, 2), -1, 0).reshape(K, n, n, n)  # [K, i, j, k]
        dfq = np.moveaxis(_trail(fn.dforcing_dq(q, qd, uu, p), K, 2), -1, 0) - np.einsum("Kijk,Kj->Kik", dM, qdd)
        dfqd = np.moveaxis(_trail(fn.dforcing_dqd(q, qd, uu, p), K, 2), -1, 0)
        nf = len(free)
        dMp = np.moveaxis(_trail(dmdp_fn(q, p), K, 2), -1, 0).reshape(K, n, n, -1)[..., free]
        dfp = np.moveaxis(_trail(dfdp_fn(q, qd, uu, p), K, 2), -1, 0)[..., free] - np.einsum("Kijk,Kj->Kik", dMp, qdd)
        blocks = [dfq, dfqd, dfp]
        if self.m:
            blocks.append(np.moveaxis(_trail(fn.dforcing_du(q, qd, uu, p), K, 2), -1, 0))
        sol = Minv @ np.concatenate(blocks, axis=2)  # (K, n, n + n + nf + m)
        dz = np.zeros((2 * n, 2 * n, K))
        dz[self.q_idx[:, None], self.qd_idx[None, :]] = np.eye(n)[..., None]
        dz[self.qd_idx[:, None], self.q_idx[None, :]] = np.moveaxis(sol[..., :n], 0, -1)
        dz[self.qd_idx[:, None], self.qd_idx[None, :]] = np.moveaxis(sol[..., n : 2 * n], 0, -1)
        dp = np.zeros((2 * n, nf, K))
        dp[self.qd_idx] = np.moveaxis(sol[..., 2 * n : 2 * n + nf], 0, -1)
        du = np.zeros((2 * n, self.m, K))
        if self.m:
            du[self.qd_idx] = np.moveaxis(sol[..., 2 * n + nf :], 0, -1)
        return zdot, dz, du, dp


def _trail(a, K: int, nd: int) -> np.ndarray:
    """``a`` (``nd`` axes of its own) with a trailing axis of length ``K``: generated code returns an
    entry that depends on no state without it."""
    a = np.asarray(a, dtype=float)
    if a.ndim == nd + 1:
        return a
    return np.broadcast_to(a[..., None], (*a.shape, K))


def drive_lag(tau: float):
    r"""The drive lag's linear model :math:`\dot F = a F + b u` and its derivatives by :math:`\tau`.

    From :meth:`ForceActuator.linear` of ``ForceActuator(time_constant=tau)``; the derivatives by a
    central difference of that model (relative step 1e-6).

    Returns
    -------
    (float, float, float, float)
        ``a, b, da/dtau, db/dtau``.
    """

    def ab(t):
        lin = ForceActuator(time_constant=t).linear()
        return float(lin.A[0, 0]), float(lin.B[0])

    a, b = ab(tau)
    h = 1e-6 * tau
    (a1, b1), (a0, b0) = ab(tau + h), ab(tau - h)
    return a, b, (a1 - a0) / (2 * h), (b1 - b0) / (2 * h)


def _toml(table: dict) -> str:
    """A description's table as TOML text (tables of scalars, strings and lists)."""

    def value(v):
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list | tuple):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(float(v))

    out = []
    for sect, body in table.items():
        out.append(f"[{sect}]")
        out += [f"{k} = {value(v)}" for k, v in body.items()]
        out.append("")
    return "\n".join(out)


def plant_for(crane) -> IdPlant:
    """The identification plant of a crane: a preset name, ``CraneParams`` or a ``CraneDescription``.

    The paper's crane is its forced configuration (no spring, friction, the force input); a member
    of the family has its viscous terms.

    Raises
    ------
    ParameterError
        On an unknown preset name.
    """
    name = ""
    if isinstance(crane, str):
        name = crane
        desc = member_preset(crane)
        crane = CraneParams.from_mapping(desc.paper) if desc.type == "paper" else desc
    if isinstance(crane, CraneDescription) and crane.type == "paper":
        name = name or crane.name
        crane = CraneParams.from_mapping(crane.paper)
    if isinstance(crane, CraneParams):
        model = crane_model(crane, "forced")
        sysm = model.system
        names = tuple(str(s) for s in sysm.parameters)
        units = {s: u for s, u in zip(model.state_names, model.state_units)}
        units["F"] = "N"
        return IdPlant(
            name or "paper",
            crane,
            sysm,
            names,
            np.array(model.p, dtype=float),
            model.state_names,
            model.input_names,
            units,
            np.arange(0, 4, 2),
            np.arange(1, 4, 2),
        )
    if not isinstance(crane, CraneDescription):
        raise ParameterError(f"crane = {crane!r} is invalid; allowed: a preset name, CraneParams or CraneDescription")
    model = member_model(crane)
    n = model.n
    return IdPlant(
        name or crane.name or crane.type,
        crane,
        model.system,
        tuple(str(s) for s in model.system.parameters),
        np.array(model.p, dtype=float),
        model.state_names,
        model.input_names,
        crane.units(),
        np.arange(0, n),
        np.arange(n, 2 * n),
    )
