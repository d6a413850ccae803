r"""An independent derivation of the crane with :mod:`sympy.physics.mechanics`.

Bodies, frames and points instead of energies typed as formulas: the cart is a
particle sliding along ``N.x``; the pendulum frame ``P`` is rotated by
:math:`\theta` about ``N.z``; the rod (a :class:`RigidBody` with central
inertia :math:`m_2 l^2/12`) and the sphere (central inertia
:math:`\tfrac25 m_1 r^2`) hang from the pivot.  Gravity, the spring, the
friction and the force enter as loads, and :class:`LagrangesMethod` forms the
equations.  This module exists to check :mod:`gantrylab.model.crane`; nothing
else uses it.
"""

from __future__ import annotations

import sympy as sp
from sympy.physics.mechanics import LagrangesMethod, Particle, Point, ReferenceFrame, RigidBody, inertia

from gantrylab.model.crane import SYMBOLS, F, theta, x
from gantrylab.model.lagrange import t

__all__ = ["mechanics_equations"]


def mechanics_equations(spring: bool = True, friction: bool = False, force: bool = False):
    """Mass matrix and forcing of the crane from ``LagrangesMethod``.

    Returns
    -------
    (sympy.Matrix, sympy.Matrix)
        ``M`` and ``f`` with ``M q'' = f`` for ``q = (theta, x)``, in the same
        symbols as :func:`gantrylab.model.crane.crane_system`.
    """
    s = SYMBOLS
    M, m1, m2, l, r, g, K, b1, b2 = (s[n] for n in ("M", "m1", "m2", "l", "r", "g", "K", "b1", "b2"))
    thd, xd = theta.diff(t), x.diff(t)

    N = ReferenceFrame("N")
    P = N.orientnew("P", "Axis", (theta, N.z))  # P.y points from the sphere up to the pivot
    O = Point("O")
    O.set_vel(N, 0)
    pivot = O.locatenew("pivot", x * N.x)
    pivot.set_vel(N, xd * N.x)
    rod_c = pivot.locatenew("rod_c", -(l / 2) * P.y)
    rod_c.v2pt_theory(pivot, N, P)
    ball_c = pivot.locatenew("ball_c", -l * P.y)
    ball_c.v2pt_theory(pivot, N, P)

    cart = Particle("cart", pivot, M)
    rod = RigidBody("rod", rod_c, P, m2, (inertia(P, 0, 0, m2 * l**2 / 12), rod_c))
    I_ball = sp.Rational(2, 5) * m1 * r**2
    ball = RigidBody("ball", ball_c, P, m1, (inertia(P, I_ball, I_ball, I_ball), ball_c))

    # gravity as a potential energy, like the paper's U2; the spring likewise
    rod.potential_energy = m2 * g * rod_c.pos_from(O).dot(N.y)
    ball.potential_energy = m1 * g * ball_c.pos_from(O).dot(N.y)
    cart.potential_energy = (K * x**2 / 2) if spring else sp.Integer(0)

    loads = []
    if force:
        loads.append((pivot, F * N.x))
    if friction:
        loads.append((pivot, -b2 * xd * N.x))
        loads.append((P, -b1 * thd * N.z))  # torque on the pendulum (the cart does not rotate)
    Lag = sp.physics.mechanics.Lagrangian(N, cart, rod, ball)
    lm = LagrangesMethod(Lag, [theta, x], forcelist=loads or None, frame=N)
    lm.form_lagranges_equations()
    return lm.mass_matrix, lm.forcing
