r"""The gantry crane of the paper as a :class:`~gantrylab.model.lagrange.LagrangianSystem`.

Sketch (planar, y up, the pivot on the cart)::

        F →  ┌──────┐
    K ╱╲╱╲╱  │ cart │ M      x: cart position along the rail (spring rest at x = 0)
   ─────────┴──o───┴─────  rail (friction b2·x')
               │╲ θ          θ: pendulum angle from the downward vertical,
               │ ╲ rod m2, length l    positive counter-clockwise
               │  ●  sphere m1, radius r, centre at distance l from the pivot

Generalised coordinates :math:`q = (\theta, x)`; state
:math:`z = (\theta, \dot\theta, x, \dot x)`, the order of the paper's
:math:`\mathbf{Z}`.  The load's horizontal position is :math:`x + l\sin\theta`.
The zero of potential energy is at the pivot height and at the spring's rest
length.

The energies are computed from the bodies (:class:`Body`), and named as in
the paper: ``T1`` cart, ``T2`` sphere translation, ``T3`` rod translation,
``T4`` rod rotation, ``T5`` sphere rotation, ``U1`` spring, ``U2`` gravity.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp
from sympy.physics.vector import dynamicsymbols

from gantrylab.model.lagrange import Body, LagrangianSystem, t
from gantrylab.params import FIELDS

__all__ = [
    "CraneConfig",
    "CONFIGS",
    "SYMBOLS",
    "F",
    "theta",
    "x",
    "crane_system",
    "crane_coefficients",
    "point_force",
    "crane_bodies",
]

#: Parameter symbols, in the order of :data:`gantrylab.params.FIELDS`.
SYMBOLS: dict[str, sp.Symbol] = {name: sp.Symbol(name, positive=True) for name in FIELDS}
#: The horizontal force on the cart [N] (the control input of Section 5).
F = sp.Symbol("F", real=True)
#: The generalised coordinates: the pendulum angle theta(t) [rad] (0 hanging
#: down) and the cart position x(t) [m], as sympy dynamic symbols.
theta, x = dynamicsymbols("theta x")


@dataclass(frozen=True)
class CraneConfig:
    """Which terms of the crane model are switched on.

    Parameters
    ----------
    spring : bool
        The spring of stiffness K between the frame and the cart (Section 3).
    friction : bool
        Viscous friction b1 at the pivot and b2 on the rail (Section 5).
    force : bool
        The horizontal force F on the cart, the model's input (Section 5).
    """

    spring: bool = True
    friction: bool = False
    force: bool = False

    @property
    def name(self) -> str:
        """Short name such as ``"spring"`` or ``"friction+force"``."""
        parts = [n for n in ("spring", "friction", "force") if getattr(self, n)]
        return "+".join(parts) if parts else "bare"


#: Named configurations: ``free`` is Section 3 (spring, conservative),
#: ``forced`` is Section 5 (no spring, friction, force input).
CONFIGS: dict[str, CraneConfig] = {
    "free": CraneConfig(spring=True, friction=False, force=False),
    "forced": CraneConfig(spring=False, friction=True, force=True),
    "full": CraneConfig(spring=True, friction=True, force=True),
}


def point_force(position: sp.Matrix, force: sp.Matrix, coordinates) -> sp.Matrix:
    r"""Generalised force of a force applied at a point: :math:`Q_i = F\cdot\partial r/\partial q_i`."""
    J = position.jacobian(sp.Matrix(coordinates))
    return (J.T * force).applyfunc(sp.simplify)


def crane_bodies(rope_length: sp.Expr):
    """The cart, rod and sphere as :class:`Body` objects for a given rope length.

    Parameters
    ----------
    rope_length : sympy.Expr
        The pendulum length: the symbol ``l``, or a coordinate ``L(t)`` for hoisting.

    Returns
    -------
    (Body, Body, Body)
        Cart, rod, sphere.
    """
    s = SYMBOLS
    M, m1, m2, r = s["M"], s["m1"], s["m2"], s["r"]
    L = rope_length
    ez = sp.Matrix([0, 0, 1])
    wdot = theta.diff(t)
    down = sp.Matrix([sp.sin(theta), -sp.cos(theta), 0])  # unit vector pivot -> sphere
    pivot = sp.Matrix([x, 0, 0])
    cart = Body("cart", M, pivot)
    rod = Body(
        "rod",
        m2,
        pivot + L / 2 * down,
        omega=wdot * ez,
        inertia=sp.diag(0, 0, m2 * L**2 / 12),  # uniform slender rod about its centre
    )
    sphere = Body(
        "sphere",
        m1,
        pivot + L * down,
        omega=wdot * ez,
        inertia=sp.eye(3) * sp.Rational(2, 5) * m1 * r**2,  # solid sphere
    )
    return cart, rod, sphere


@cache
def crane_system(spring: bool = True, friction: bool = False, force: bool = False) -> LagrangianSystem:
    r"""Derive the crane's Euler-Lagrange equations for one configuration.

    Parameters
    ----------
    spring : bool, default True
        Include the spring energy :math:`U_1 = \tfrac12 K x^2`.
    friction : bool, default False
        Include the viscous friction torque :math:`-b_1\dot\theta` at the pivot
        and force :math:`-b_2\dot x` on the rail.
    force : bool, default False
        Include the horizontal force :math:`F` on the cart (the input).

    Returns
    -------
    LagrangianSystem
        Coordinates ``(theta, x)``, parameters in the order of
        :data:`gantrylab.params.FIELDS`, inputs ``(F,)`` or ``()``.

    Examples
    --------
    >>> sysm = crane_system(spring=False, friction=True, force=True)
    >>> sysm.mass_matrix[1, 1]
    M + m1 + m2
    """
    s = SYMBOLS
    cart, rod, sphere = crane_bodies(s["l"])
    kinetic = {
        "T1": cart.translational_energy(),
        "T2": sphere.translational_energy(),
        "T3": rod.translational_energy(),
        "T4": rod.rotational_energy(),
        "T5": sphere.rotational_energy(),
    }
    potential = {}
    if spring:
        potential["U1"] = sp.Rational(1, 2) * s["K"] * x**2
    potential["U2"] = sp.simplify(sphere.height_energy(s["g"]) + rod.height_energy(s["g"]))
    q = (theta, x)
    forces: dict[str, tuple] = {}
    inputs: tuple = ()
    if force:
        forces["F"] = tuple(point_force(cart.com, sp.Matrix([F, 0, 0]), q))
        inputs = (F,)
    if friction:
        # torque -b1*theta' on the pendulum (relative to the non-rotating cart)
        forces["b1"] = (-s["b1"] * theta.diff(t), 0)
        forces["b2"] = tuple(point_force(cart.com, sp.Matrix([-s["b2"] * x.diff(t), 0, 0]), q))
    cfg = CraneConfig(spring, friction, force)
    return LagrangianSystem(
        name=f"crane[{cfg.name}]",
        coordinates=q,
        kinetic=kinetic,
        potential=potential,
        forces=forces,
        parameters=tuple(s[n] for n in FIELDS),
        inputs=inputs,
        description="cart + pendulum (rod and sphere), paper of Ospina-Henao & Lopez-Suspes",
        extra={"config": cfg},
    )


def crane_coefficients(system: LagrangianSystem) -> dict[str, sp.Expr]:
    r"""The correct counterparts of the paper's A, B, C, read off the derived equations.

    The derived mass matrix is

    .. math::

        M(\theta) = \begin{bmatrix} J & B\,l\cos\theta \\ B\,l\cos\theta & C\end{bmatrix},
        \qquad J = l^2 A,

    so these coefficients are extracted from it (not typed): ``J`` the
    pendulum's moment of inertia about the pivot, ``A = J / l**2`` (what the
    paper's eq. (16) should read), ``B`` the first moment of the pendulum
    mass per unit length, ``C`` the total translating mass.

    Parameters
    ----------
    system : LagrangianSystem
        A crane system from :func:`crane_system` (any configuration).

    Returns
    -------
    dict
        ``{"J", "A", "B", "C"}`` as sympy expressions in the parameter symbols.
    """
    Mm = system.mass_matrix
    l = SYMBOLS["l"]
    J = sp.simplify(Mm[0, 0])
    B = sp.simplify(Mm[0, 1] / (l * sp.cos(theta)))
    C = sp.simplify(Mm[1, 1])
    if B.has(theta) or C.has(theta) or J.has(theta):
        raise RuntimeError("mass matrix is not of the expected crane form")
    return {"J": J, "A": sp.expand(J / l**2), "B": B, "C": C}
