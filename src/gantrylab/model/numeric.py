r"""The numeric crane model, generated from the symbolic one.

:func:`crane_model` derives (or fetches from cache) the symbolic system of a
configuration, generates numeric functions from it, and binds them to a
:class:`~gantrylab.params.CraneParams`.  The result is immutable, like
MuJoCo's ``mjModel``: states are arrays passed in and out.

State order is :math:`z = (\theta, \dot\theta, x, \dot x)`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp

from gantrylab.errors import OptionError
from gantrylab.model.codegen import generate_function
from gantrylab.model.crane import CONFIGS, CraneConfig, crane_system
from gantrylab.model.lagrange import LagrangianSystem
from gantrylab.params import CraneParams

__all__ = ["GeneratedFunctions", "NumericModel", "crane_model", "generate_numeric"]


@dataclass(frozen=True)
class GeneratedFunctions:
    """Numeric functions generated from one :class:`LagrangianSystem`.

    All take arrays whose first axis is the vector index; the parameter vector
    ``p`` holds the parameters in the order of ``system.parameters``.
    """

    mass_matrix: Callable  #: M(q, p) -> (n, n)
    forcing: Callable  #: f(q, qd, u, p) -> (n,)
    kinetic_energy: Callable  #: T(q, qd, p)
    potential_energy: Callable  #: U(q, p)
    dforcing_dq: Callable  #: df/dq (q, qd, u, p) -> (n, n)
    dforcing_dqd: Callable  #: df/dqd (q, qd, u, p) -> (n, n)
    dforcing_du: Callable  #: df/du (q, qd, u, p) -> (n, m)
    dmass_dq: Callable  #: d vec(M) / dq (q, p) -> (n*n, n)
    mass_matrix_scalar: Callable | None = None  #: M(q, p) at one point, a row-major tuple (math module)
    forcing_scalar: Callable | None = None  #: f(q, qd, u, p) at one point, a tuple (math module)

    def all(self) -> dict[str, Callable]:
        """The functions by name."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


_CACHE: dict[str, GeneratedFunctions] = {}


class _OnFirstCall:
    # A generated function that is generated when it is first called (or inspected).  Calls,
    # argument_order, __source__, __name__ and the docstring are those of the function make()
    # returns; make runs once, under a lock (sympy is not thread-safe).  The Jacobians are deferred
    # so: generating them is most of the cost of generate_numeric, and many models are only simulated.

    __slots__ = ("_make", "_fn", "_lock")

    @property
    def __doc__(self):
        return self._function().__doc__

    def __init__(self, make: Callable[[], Callable]) -> None:
        import threading

        self._make = make
        self._fn = None
        self._lock = threading.Lock()

    def _function(self) -> Callable:
        if self._fn is None:
            with self._lock:
                if self._fn is None:
                    self._fn = self._make()
                    self._make = None
        return self._fn

    def __call__(self, *args):
        return self._function()(*args)

    def __getattr__(self, name):
        if name.startswith("__") and name not in ("__source__", "__name__"):
            raise AttributeError(name)
        return getattr(self._function(), name)


def _system_key(system: LagrangianSystem) -> str:
    """A key that identifies a system by its content (not just its name)."""
    parts = [
        system.coordinates,
        tuple(system.kinetic.items()),
        tuple(system.potential.items()),
        tuple(system.forces.items()),
        system.parameters,
        system.inputs,
    ]
    return sp.srepr(parts)


def generate_numeric(system: LagrangianSystem) -> GeneratedFunctions:
    """Generate (once per distinct system) the numeric functions of a system."""
    key = _system_key(system)
    if key in _CACHE:
        return _CACHE[key]
    ps = system.plain_symbols
    q, qd = ps["q"], ps["qd"]
    u = tuple(system.inputs)
    p = tuple(system.parameters)
    qv, qdv = sp.Matrix(q), sp.Matrix(qd)
    Mm = system.to_plain(system.mass_matrix)
    f = system.to_plain(system.forcing)
    T = system.to_plain(system.T)
    U = system.to_plain(system.U)
    a_q = ("q", q, "generalised coordinates [rad, m]")
    a_qd = ("qd", qd, "generalised velocities [rad/s, m/s]")
    a_u = ("u", u, "inputs [N]")
    a_p = ("p", p, "parameters, SI")
    nm = system.name

    def dfdu():
        # without inputs, a shape placeholder (unused)
        return f.jacobian(sp.Matrix(u)) if u else sp.zeros(system.n, 1)

    fns = GeneratedFunctions(
        mass_matrix=generate_function(
            "mass_matrix", [a_q, a_p], Mm, f"Mass matrix M(q) of {nm}.", "M, shape (n, n, ...)"
        ),
        forcing=generate_function(
            "forcing",
            [a_q, a_qd, a_u, a_p],
            f,
            f"Forcing f(q, qd, u) of {nm}, M(q) qdd = f.",
            "f, shape (n, ...)",
            as_vector=True,
        ),
        kinetic_energy=generate_function("kinetic_energy", [a_q, a_qd, a_p], T, f"Kinetic energy of {nm}.", "T [J]"),
        potential_energy=generate_function("potential_energy", [a_q, a_p], U, f"Potential energy of {nm}.", "U [J]"),
        dforcing_dq=_OnFirstCall(
            lambda: generate_function(
                "dforcing_dq", [a_q, a_qd, a_u, a_p], f.jacobian(qv), f"Jacobian df/dq of {nm}.", "shape (n, n, ...)"
            )
        ),
        dforcing_dqd=_OnFirstCall(
            lambda: generate_function(
                "dforcing_dqd", [a_q, a_qd, a_u, a_p], f.jacobian(qdv), f"Jacobian df/dqd of {nm}.", "shape (n, n, ...)"
            )
        ),
        dforcing_du=_OnFirstCall(
            lambda: generate_function(
                "dforcing_du", [a_q, a_qd, a_u, a_p], dfdu(), f"Jacobian df/du of {nm}.", "shape (n, m, ...)"
            )
        ),
        dmass_dq=_OnFirstCall(
            lambda: generate_function(
                "dmass_dq",
                [a_q, a_p],
                Mm.reshape(system.n**2, 1).jacobian(qv),
                f"Jacobian of vec(M) (row-major) with respect to q, {nm}.",
                "shape (n*n, n, ...)",
            )
        ),
        mass_matrix_scalar=generate_function(
            "mass_matrix_scalar",
            [a_q, a_p],
            Mm,
            f"Mass matrix M(q) of {nm} at one point (row-major tuple).",
            "tuple of n*n floats",
            scalar=True,
        ),
        forcing_scalar=generate_function(
            "forcing_scalar",
            [a_q, a_qd, a_u, a_p],
            f,
            f"Forcing f(q, qd, u) of {nm} at one point.",
            "tuple of n floats",
            scalar=True,
        ),
    )
    _CACHE[key] = fns
    return fns


_UNITS = {"theta": "rad", "x": "m"}


class NumericModel:
    r"""A crane configuration bound to parameter values; immutable.

    Parameters
    ----------
    system : LagrangianSystem
        The symbolic system (e.g. from :func:`~gantrylab.model.crane_system`).
    params : CraneParams
        Parameter values.

    Notes
    -----
    The accelerations solve :math:`M(q)\ddot q = f(q,\dot q,u)` numerically
    (the mass matrix is never inverted symbolically).
    """

    __slots__ = (
        "system",
        "params",
        "p",
        "functions",
        "config",
        "n",
        "state_names",
        "state_units",
        "input_names",
        "_q_idx",
        "_qd_idx",
        "_pf",
    )

    def __init__(self, system: LagrangianSystem, params: CraneParams) -> None:
        set_ = object.__setattr__
        set_(self, "system", system)
        set_(self, "params", params)
        p = np.array([getattr(params, str(s)) for s in system.parameters], dtype=float)
        p.setflags(write=False)
        set_(self, "p", p)
        set_(self, "_pf", tuple(float(v) for v in p))
        set_(self, "functions", generate_numeric(system))
        set_(self, "config", system.extra.get("config"))
        n = system.n
        set_(self, "n", n)
        names = system.coordinate_names()
        state_names = []
        state_units = []
        for name in names:
            unit = _UNITS.get(name, "")
            state_names += [name, f"{name}_dot"]
            state_units += [unit, f"{unit}/s"]
        set_(self, "state_names", tuple(state_names))
        set_(self, "state_units", tuple(state_units))
        set_(self, "input_names", tuple(str(u) for u in system.inputs))
        set_(self, "_q_idx", np.arange(0, 2 * n, 2))
        set_(self, "_qd_idx", np.arange(1, 2 * n, 2))

    def __setattr__(self, name, value):
        raise AttributeError(f"NumericModel is immutable; cannot set {name!r}")

    def __repr__(self) -> str:
        return f"NumericModel({self.system.name}, {self.params!r})"

    # ------------------------------------------------------------ helpers
    @property
    def n_inputs(self) -> int:
        """Number of inputs (0 or 1 for the crane)."""
        return len(self.input_names)

    def state(self, **values: float) -> np.ndarray:
        """A state vector from named entries; unnamed entries are 0.

        Raises
        ------
        OptionError
            On an unknown state name.
        """
        z = np.zeros(2 * self.n)
        for k, v in values.items():
            if k not in self.state_names:
                raise OptionError(f"unknown state {k!r}; known: {', '.join(self.state_names)}")
            z[self.state_names.index(k)] = float(v)
        return z

    def split(self, z):
        """Return ``(q, qd)`` from a state array of shape ``(2n, ...)``.

        Parameters
        ----------
        z : array_like, shape (2n, ...)
            States ``(theta, theta_dot, x, x_dot)``; trailing axes for many states.
        """
        z = np.asarray(z)
        return z[self._q_idx], z[self._qd_idx]

    def _u(self, u):
        if self.n_inputs == 0:
            if u is not None:
                raise OptionError("an input was given, but this model has none (use config 'forced' or 'full')")
            return np.zeros(0)
        if u is None:
            return np.zeros(self.n_inputs)
        uu = np.atleast_1d(np.asarray(u))
        if uu.shape != (self.n_inputs,):
            raise OptionError(f"input has shape {uu.shape}; allowed: ({self.n_inputs},) = {self.input_names}")
        return uu

    # ------------------------------------------------------------ dynamics
    def mass_matrix(self, q) -> np.ndarray:
        """M(q), shape (n, n).

        Parameters
        ----------
        q : array_like, shape (n, ...)
            Coordinates ``(theta, x)``.
        """
        return self.functions.mass_matrix(q, self.p)

    def forcing(self, q, qd, u=None) -> np.ndarray:
        """f(q, qd, u), shape (n,).

        Parameters
        ----------
        q, qd : array_like, shape (n, ...)
            Coordinates and velocities.
        u : array_like, optional
            Inputs (the force [N]); ``None`` for zero or for a model without inputs.
        """
        return self.functions.forcing(q, qd, self._u(u), self.p)

    def accelerations(self, z, u=None) -> np.ndarray:
        """Solve M(q) q'' = f for q'' at one state.

        Parameters
        ----------
        z : array_like, shape (2n,)
            State ``(theta, theta_dot, x, x_dot)``.
        u : float or array_like, optional
            Input (the force [N]); must be ``None`` for a model without inputs.
        """
        q, qd = self.split(z)
        return np.linalg.solve(self.mass_matrix(q), self.forcing(q, qd, u))

    def rhs(self, t: float, z, u=None) -> np.ndarray:
        """State derivative dz/dt at one state, for an input value ``u``.

        Parameters
        ----------
        t : float
            Time [s] (the crane is time-invariant; kept for ODE solvers).
        z : array_like, shape (2n,)
            State ``(theta, theta_dot, x, x_dot)``.
        u : float or array_like, optional
            Input (the force [N]); must be ``None`` for a model without inputs.
        """
        z = np.asarray(z)
        ua = self._u(u)
        if self.n == 2 and z.dtype == np.float64 and z.shape == (4,) and not np.iscomplexobj(ua):
            # one real state of a 2-dof system: scalar generated code and Cramer's rule (numeric)
            fn = self.functions
            q = (z[0], z[2])
            qd = (z[1], z[3])
            uu = tuple(float(v) for v in ua)
            a, b, c, d = fn.mass_matrix_scalar(q, self._pf)
            f0, f1 = fn.forcing_scalar(q, qd, uu, self._pf)
            det = a * d - b * c
            return np.array([z[1], (d * f0 - b * f1) / det, z[3], (a * f1 - c * f0) / det])
        q, qd = self.split(z)
        qdd = np.linalg.solve(self.functions.mass_matrix(q, self.p), self.functions.forcing(q, qd, ua, self.p))
        out = np.empty(2 * self.n, dtype=np.result_type(qdd, qd))
        out[self._q_idx] = qd
        out[self._qd_idx] = qdd
        return out

    def jacobian(self, z, u=None) -> tuple[np.ndarray, np.ndarray]:
        r"""Jacobians of :meth:`rhs`: ``(d zdot/dz, d zdot/du)``.

        From :math:`M\ddot q = f`:
        :math:`\partial\ddot q/\partial q_k = M^{-1}(\partial f/\partial q_k - \partial M/\partial q_k\,\ddot q)`.

        Parameters
        ----------
        z : array_like, shape (2n,)
            State ``(theta, theta_dot, x, x_dot)``.
        u : float or array_like, optional
            Input (the force [N]); ``None`` for a model without inputs.
        """
        n = self.n
        q, qd = self.split(z)
        uu = self._u(u)
        fn = self.functions
        Mm = fn.mass_matrix(q, self.p)
        f = fn.forcing(q, qd, uu, self.p)
        qdd = np.linalg.solve(Mm, f)
        dM = fn.dmass_dq(q, self.p).reshape(n, n, n)  # [i, j, k] = dM_ij/dq_k
        dfdq = fn.dforcing_dq(q, qd, uu, self.p) - np.einsum("ijk,j->ik", dM, qdd)
        dqdd_dq = np.linalg.solve(Mm, dfdq)
        dqdd_dqd = np.linalg.solve(Mm, fn.dforcing_dqd(q, qd, uu, self.p))
        A = np.zeros((2 * n, 2 * n))
        A[self._q_idx[:, None], self._qd_idx[None, :]] = np.eye(n)
        A[self._qd_idx[:, None], self._q_idx[None, :]] = dqdd_dq
        A[self._qd_idx[:, None], self._qd_idx[None, :]] = dqdd_dqd
        B = np.zeros((2 * n, self.n_inputs))
        if self.n_inputs:
            B[self._qd_idx, :] = np.linalg.solve(Mm, fn.dforcing_du(q, qd, uu, self.p))
        return A, B

    # ------------------------------------------------------------ energies
    def kinetic_energy(self, z) -> np.ndarray:
        """T [J] at states of shape (2n, ...).

        Parameters
        ----------
        z : array_like, shape (2n, ...)
            States ``(theta, theta_dot, x, x_dot)``; trailing axes for many states.
        """
        q, qd = self.split(z)
        return self.functions.kinetic_energy(q, qd, self.p)

    def potential_energy(self, z) -> np.ndarray:
        """U [J] at states of shape (2n, ...).

        Parameters
        ----------
        z : array_like, shape (2n, ...)
            States ``(theta, theta_dot, x, x_dot)``; trailing axes for many states.
        """
        q, _ = self.split(z)
        return self.functions.potential_energy(q, self.p)

    def energy(self, z) -> np.ndarray:
        """Total mechanical energy T + U [J] at states of shape (2n, ...).

        Parameters
        ----------
        z : array_like, shape (2n, ...)
            States ``(theta, theta_dot, x, x_dot)``; trailing axes for many states.
        """
        return self.kinetic_energy(z) + self.potential_energy(z)


def crane_model(
    params: CraneParams,
    config: str | CraneConfig = "free",
) -> NumericModel:
    """Numeric crane model for a parameter set and a configuration.

    Parameters
    ----------
    params : CraneParams
        Parameter values.
    config : str or CraneConfig, default ``"free"``
        ``"free"`` (Section 3: spring, no friction, no force), ``"forced"``
        (Section 5: no spring, friction, force input), ``"full"``, or a
        :class:`CraneConfig`.

    Raises
    ------
    OptionError
        On an unknown configuration name.

    Examples
    --------
    >>> from gantrylab import CraneParams
    >>> m = crane_model(CraneParams.preset("paper"), "free")
    >>> m.state_names
    ('theta', 'theta_dot', 'x', 'x_dot')
    """
    if isinstance(config, str):
        if config not in CONFIGS:
            raise OptionError(f"unknown configuration {config!r}; known: {', '.join(CONFIGS)}")
        config = CONFIGS[config]
    if not isinstance(params, CraneParams):
        raise TypeError(f"params must be a CraneParams, got {type(params).__name__}")
    system = crane_system(config.spring, config.friction, config.force)
    return NumericModel(system, params)
