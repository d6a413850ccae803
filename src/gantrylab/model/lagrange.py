r"""Generic Lagrangian mechanics for systems of bodies, in mass-matrix form.

A :class:`LagrangianSystem` is built from named energy terms and named
generalised forces in generalised coordinates :math:`q(t)`.  It derives the
Euler-Lagrange equations

.. math::

    \frac{d}{dt}\frac{\partial \mathcal{L}}{\partial \dot q_i}
    - \frac{\partial \mathcal{L}}{\partial q_i} = Q_i,
    \qquad \mathcal{L} = T - U,

and writes them as :math:`M(q)\,\ddot q = f(q, \dot q, u, t)`.  Nothing here
knows about cranes: a varying rope length (a coordinate, or a prescribed
function of time), a second horizontal axis or another payload are further
bodies, coordinates or energy terms for the same machinery.

:class:`Body` turns a body's centre-of-mass position and angular velocity
(both in the inertial frame) into its translational and rotational kinetic
energies, so the energies of a new configuration are computed, never typed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import sympy as sp
from sympy.physics.vector import dynamicsymbols

__all__ = ["Body", "LagrangianSystem", "t"]

#: The time symbol used by every system.
t = dynamicsymbols._t


@dataclass(frozen=True)
class Body:
    r"""A rigid body described by its centre of mass and angular velocity.

    Parameters
    ----------
    name : str
        Human-readable name (used to label energy terms).
    mass : sympy.Expr
        Mass [kg].
    com : sympy.Matrix
        Position of the centre of mass in the inertial frame, a 3-vector
        depending on the coordinates :math:`q(t)` (and possibly on :math:`t`).
    omega : sympy.Matrix, optional
        Angular velocity in the inertial frame (3-vector).  ``None`` for a
        body whose rotation stores no energy (a translating block).
    inertia : sympy.Matrix, optional
        Inertia tensor about the centre of mass, in the inertial frame (3x3).
    simplify : bool, default True
        Simplify the energies (``False``: only expand them, for large systems).

    Notes
    -----
    .. math::

        T_\text{trans} = \tfrac12 m\, \dot r_G \cdot \dot r_G, \qquad
        T_\text{rot} = \tfrac12\, \omega^T I_G\, \omega .
    """

    name: str
    mass: sp.Expr
    com: sp.Matrix
    omega: sp.Matrix | None = None
    inertia: sp.Matrix | None = None
    simplify: bool = True

    def translational_energy(self) -> sp.Expr:
        """Kinetic energy of the motion of the centre of mass."""
        v = self.com.diff(t)
        e = sp.expand(sp.Rational(1, 2) * self.mass * (v.T * v)[0, 0])
        return sp.trigsimp(e) if self.simplify else e

    def rotational_energy(self) -> sp.Expr:
        """Kinetic energy of the rotation about the centre of mass (0 if none)."""
        if self.omega is None or self.inertia is None:
            return sp.Integer(0)
        w = self.omega
        e = sp.Rational(1, 2) * (w.T * self.inertia * w)[0, 0]
        return sp.simplify(e) if self.simplify else sp.expand(e)

    def height_energy(self, g: sp.Expr, up: int = 1) -> sp.Expr:
        """Gravitational potential energy ``m g z``, with axis ``up`` vertical."""
        return self.mass * g * self.com[up]


@dataclass(frozen=True)
class LagrangianSystem:
    r"""Euler-Lagrange equations of a holonomic system in mass-matrix form.

    Parameters
    ----------
    name : str
        Name of the configuration.
    coordinates : sequence of sympy.Function
        Generalised coordinates :math:`q_i(t)` (``dynamicsymbols``).
    kinetic : mapping of str to sympy.Expr
        Named kinetic-energy terms; :math:`T` is their sum.
    potential : mapping of str to sympy.Expr
        Named potential-energy terms; :math:`U` is their sum.
    forces : mapping of str to sequence of sympy.Expr
        Named generalised-force contributions, each a vector with one entry
        per coordinate (non-conservative forces: inputs, friction).
    parameters : sequence of sympy.Symbol
        Parameter symbols, in the order numeric code expects them.
    inputs : sequence of sympy.Symbol
        Input symbols (e.g. the force on the cart), possibly empty.
    labels : mapping of str to str
        Optional plain names of the coordinates (e.g. ``{"theta": ...}``).
    simplify : bool, default True
        Simplify each entry of the mass matrix and the forcing (``False``: only
        expand them; the same equations, larger expressions, derived much faster).
    """

    name: str
    coordinates: tuple
    kinetic: Mapping[str, sp.Expr]
    potential: Mapping[str, sp.Expr]
    forces: Mapping[str, tuple]
    parameters: tuple
    inputs: tuple = ()
    description: str = ""
    extra: Mapping[str, object] = field(default_factory=dict)
    simplify: bool = True

    # ----------------------------------------------------------------- basics
    @property
    def n(self) -> int:
        """Number of degrees of freedom."""
        return len(self.coordinates)

    @cached_property
    def speeds(self) -> tuple:
        """Generalised velocities :math:`\\dot q_i(t)`."""
        return tuple(q.diff(t) for q in self.coordinates)

    @cached_property
    def accelerations(self) -> tuple:
        """Generalised accelerations :math:`\\ddot q_i(t)`."""
        return tuple(q.diff(t, 2) for q in self.coordinates)

    @cached_property
    def T(self) -> sp.Expr:
        """Total kinetic energy."""
        return sp.Add(*self.kinetic.values())

    @cached_property
    def U(self) -> sp.Expr:
        """Total potential energy."""
        return sp.Add(*self.potential.values())

    @cached_property
    def energy(self) -> sp.Expr:
        """Total mechanical energy :math:`T + U`."""
        return self.T + self.U

    @cached_property
    def lagrangian(self) -> sp.Expr:
        """The Lagrangian :math:`T - U`."""
        return self.T - self.U

    @cached_property
    def generalized_forces(self) -> sp.Matrix:
        """Sum of the named generalised-force contributions, an n-vector."""
        Q = sp.zeros(self.n, 1)
        for vec in self.forces.values():
            Q += sp.Matrix(vec)
        return Q

    # ------------------------------------------------------------- equations
    @cached_property
    def euler_lagrange(self) -> sp.Matrix:
        r"""Left minus right side: :math:`\frac{d}{dt}\partial_{\dot q}L - \partial_q L - Q`."""
        L = self.lagrangian
        rows = []
        for qi, qdi, Qi in zip(self.coordinates, self.speeds, self.generalized_forces):
            rows.append(sp.diff(L, qdi).diff(t) - sp.diff(L, qi) - Qi)
        return sp.Matrix(rows)

    @cached_property
    def mass_matrix(self) -> sp.Matrix:
        """:math:`M(q)`: the coefficients of the accelerations (symmetric)."""
        EL = self.euler_lagrange
        Mm = EL.jacobian(sp.Matrix(self.accelerations))
        if not self.simplify:
            return Mm.applyfunc(sp.expand)
        return Mm.applyfunc(lambda e: sp.trigsimp(sp.simplify(e)))

    @cached_property
    def forcing(self) -> sp.Matrix:
        """:math:`f(q, \\dot q, u, t)` such that :math:`M(q)\\ddot q = f`."""
        zero_acc = {a: 0 for a in self.accelerations}
        f = -self.euler_lagrange.xreplace(zero_acc)
        if not self.simplify:
            return f.applyfunc(sp.expand)
        return f.applyfunc(lambda e: sp.expand(sp.trigsimp(sp.simplify(e))))

    @cached_property
    def equations(self) -> list[sp.Eq]:
        """The equations of motion as ``Eq(M q'' - (f - Q), Q)``.

        Each equation keeps the generalised forces on the right-hand side,
        the way the paper writes them.
        """
        lhs = self.mass_matrix * sp.Matrix(self.accelerations) - (self.forcing - self.generalized_forces)
        return [sp.Eq(sp.expand(lhs[i]), sp.expand(self.generalized_forces[i])) for i in range(self.n)]

    @cached_property
    def power_balance(self) -> sp.Expr:
        r"""Consistency of the energy with the equations (conservative part only).

        Computes :math:`\dot E - \dot q^T r - Q\cdot\dot q` with :math:`r` the
        Euler-Lagrange residual (:attr:`euler_lagrange`, zero along solutions),
        as an identity in :math:`q, \dot q, \ddot q`.  It simplifies to zero for a
        time-invariant system whose kinetic energy is a quadratic form in the
        velocities, so that :math:`E = T + U` is the conserved quantity of the
        conservative equations.  The generalised forces cancel in it by
        construction: whether they have the right sign and size must be checked
        against an independently stated power (the tests do, with
        :math:`F\dot x - b_1\dot\theta^2 - b_2\dot x^2`).
        """
        qd = sp.Matrix(self.speeds)
        dE = sp.diff(self.energy, t)
        power = (self.generalized_forces.T * qd)[0, 0]
        residual = (qd.T * self.euler_lagrange)[0, 0]
        return sp.simplify(sp.expand(dE - residual - power))

    # --------------------------------------------------- plain-symbol forms
    @cached_property
    def plain_symbols(self) -> dict[str, tuple]:
        """Plain symbols for q, q' and q'' (for code generation and display)."""
        names = [str(q.func) for q in self.coordinates]
        return {
            "q": tuple(sp.Symbol(n, real=True) for n in names),
            "qd": tuple(sp.Symbol(f"{n}_dot", real=True) for n in names),
            "qdd": tuple(sp.Symbol(f"{n}_ddot", real=True) for n in names),
        }

    def to_plain(self, expr):
        """Replace q(t), q'(t), q''(t) by plain symbols (a derivative as a whole, not the function in it)."""
        ps = self.plain_symbols
        sub = {}
        sub.update(dict(zip(self.accelerations, ps["qdd"])))
        sub.update(dict(zip(self.speeds, ps["qd"])))
        sub.update(dict(zip(self.coordinates, ps["q"])))
        # one exact replacement, from the top of the tree down: a derivative is replaced before the function in it
        return expr.xreplace(sub)

    def coordinate_names(self) -> list[str]:
        """Plain names of the coordinates, in order."""
        return [str(q.func) for q in self.coordinates]

    def substitute(self, values: Mapping[sp.Symbol, float] | Sequence[float]):
        """The equations with numbers substituted for the parameters.

        Parameters
        ----------
        values : mapping or sequence
            Either a mapping from parameter symbols to values, or the values in
            the order of :attr:`parameters`.

        Returns
        -------
        list of sympy.Eq
            Numeric equations of motion.
        """
        if not isinstance(values, Mapping):
            values = dict(zip(self.parameters, values))
        sub = {s: sp.Float(v, 17) for s, v in values.items()}
        return [sp.Eq(sp.expand(e.lhs.xreplace(sub)), sp.expand(e.rhs.xreplace(sub))) for e in self.equations]
