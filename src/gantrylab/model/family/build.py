r"""The Euler-Lagrange equations of a family member, built from its bodies.

:func:`member_system` turns a :class:`~gantrylab.model.family.description.CraneDescription`
into a :class:`~gantrylab.model.lagrange.LagrangianSystem`: each body's
centre of mass and orientation are written in the coordinates, and
:class:`~gantrylab.model.lagrange.Body` computes the energies from them.
The inputs enter by virtual work, friction by a Rayleigh dissipation function
:math:`D`, with :math:`Q_i = -\partial D/\partial\dot q_i`.

:func:`rope_tensions` gives the force along the rope (and along the rigging)
as an expression in :math:`q, \dot q, \ddot q`: the generalised constraint
force of the length, found by letting the length vary (an auxiliary
coordinate :math:`\lambda`) in the Lagrangian of the bodies the rope carries,
:math:`T = -\big(\tfrac{d}{dt}\partial_{\dot\lambda}\mathcal L_\text{below} -
\partial_\lambda \mathcal L_\text{below}\big)`.  A rope pulls, never pushes:
a negative tension is a slack rope, outside the model.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp
from sympy.physics.vector import dynamicsymbols

from gantrylab.model.family.description import PARAMETER_INFO, CraneDescription
from gantrylab.model.lagrange import Body, LagrangianSystem, t

__all__ = ["member_system", "rope_tensions", "SYMBOLS", "INPUT_SYMBOLS", "Geometry", "geometry"]

#: Parameter symbols of the family by name (:data:`~gantrylab.model.family.description.PARAMETER_INFO`).
SYMBOLS: dict[str, sp.Symbol] = {name: sp.Symbol(name, positive=True) for name in PARAMETER_INFO}
#: Input symbols by name.
INPUT_SYMBOLS: dict[str, sp.Symbol] = {n: sp.Symbol(n, real=True) for n in ("F_x", "F_y", "F_h", "tau_h")}


def _rot_x(a):
    return sp.Matrix([[1, 0, 0], [0, sp.cos(a), -sp.sin(a)], [0, sp.sin(a), sp.cos(a)]])


def _rot_y(a):
    return sp.Matrix([[sp.cos(a), 0, sp.sin(a)], [0, 1, 0], [-sp.sin(a), 0, sp.cos(a)]])


def _rot_z(a):
    return sp.Matrix([[sp.cos(a), -sp.sin(a), 0], [sp.sin(a), sp.cos(a), 0], [0, 0, 1]])


_ROTATIONS = {0: _rot_x, 1: _rot_y, 2: _rot_z}


def _rotation(factors) -> sp.Matrix:
    """The rotation :math:`R_{a_1}(\\varphi_1) R_{a_2}(\\varphi_2) \\cdots` of ``factors``, pairs (axis, angle)."""
    R = sp.eye(3)
    for axis, angle in factors:
        R = R * _ROTATIONS[axis](angle)
    return R


def _omega(factors) -> sp.Matrix:
    r"""Angular velocity in the inertial frame of the rotation :func:`_rotation` of ``factors``.

    For :math:`R = R_1 R_2 \cdots R_k`, each :math:`R_j` a turn by :math:`\varphi_j(t)`
    about the unit axis :math:`e_j`, :math:`\omega = \sum_j R_1 \cdots R_{j-1} e_j \dot\varphi_j`,
    the vector of :math:`[\omega]_\times = \dot R R^T`: the same expression as simplifying
    :math:`\dot R R^T` with trigonometric identities (a test compares them), without the simplification.
    """
    w = sp.zeros(3, 1)
    R = sp.eye(3)
    for axis, angle in factors:
        w += R[:, axis] * angle.diff(t)
        R = R * _ROTATIONS[axis](angle)
    return w


@dataclass(frozen=True)
class Geometry:
    """Where the bodies of a member are, in its coordinates (inertial frame, vertical axis ``up``).

    Attributes
    ----------
    top : sympy.Matrix
        The rope's top (on the trolley).
    frames : tuple of sympy.Matrix
        Rotation of the rope's frame and, for a double pendulum, of the rigging's;
        each maps the hanging direction ``(0, -1, 0)`` (planar) or ``(0, 0, -1)`` to the line.
    down : tuple of sympy.Matrix
        The unit vectors along the rope and the rigging, from the top down.
    hook : sympy.Matrix
        The rope's end.
    payload : sympy.Matrix
        The payload's centre.
    up : int
        Index of the vertical axis (1 planar, 2 overhead).
    """

    top: sp.Matrix
    frames: tuple
    down: tuple
    hook: sp.Matrix
    payload: sp.Matrix
    up: int


def _coords(desc: CraneDescription) -> dict[str, object]:
    return {name: dynamicsymbols(name) for name in desc.coordinates}


def _frame_factors(desc: CraneDescription, q: dict) -> tuple:
    """The elementary turns of the rope's frame and (double pendulum) the rigging's: :attr:`Geometry.frames`
    is :func:`_rotation` of each.  Planar: a turn by the sway about z; overhead: by ``-alpha`` about y, then
    by ``beta`` about x."""
    names = desc.sway_names
    if desc.type == "planar":
        return tuple(((2, q[n]),) for n in names)
    return tuple(((1, -q[names[i]]), (0, q[names[i + 1]])) for i in range(0, len(names), 2))


def geometry(desc: CraneDescription, rope=None, rigging=None) -> Geometry:
    """The positions and frames of ``desc``'s bodies; ``rope``/``rigging`` replace the lengths if given."""
    q = _coords(desc)
    s = SYMBOLS
    L = rope if rope is not None else (q["l"] if desc.hoisted else s["l"])
    L2 = rigging if rigging is not None else s["l_2"]
    if desc.type == "planar":
        up = 1
        top = sp.Matrix([q.get("x", 0), 0, 0])
        hang = sp.Matrix([0, -1, 0])
    else:
        up = 2
        top = sp.Matrix([q.get("x", 0), q.get("y", 0), 0])
        hang = sp.Matrix([0, 0, -1])
    frames = tuple(_rotation(f) for f in _frame_factors(desc, q))
    down = tuple(R * hang for R in frames)
    hook = top + L * down[0]
    if desc.double:
        payload = hook + L2 * down[1]
    else:
        payload = hook + (s["d_p"] * down[0] if desc.rigid else sp.zeros(3, 1))
    return Geometry(top, frames, down, hook, payload, up)


def _payload_body(desc: CraneDescription, geo: Geometry) -> Body:
    s = SYMBOLS
    if not desc.rigid:
        return Body("payload", s["m_p"], geo.payload, simplify=_simplify(desc))
    R = geo.frames[-1]
    if desc.type == "planar":
        I_body = sp.diag(0, 0, s["I_p"])
    else:
        I_body = sp.diag(s["Ixx_p"], s["Iyy_p"], s["Izz_p"])
    simp = sp.trigsimp if _simplify(desc) else (lambda e: e)
    inertia = (R * I_body * R.T).applyfunc(lambda e: simp(sp.expand(e)))
    omega = _omega(_frame_factors(desc, _coords(desc))[-1])
    return Body("payload", s["m_p"], geo.payload, omega=omega, inertia=inertia, simplify=_simplify(desc))


def _simplify(desc: CraneDescription) -> bool:
    """Whether to simplify the equations: for the small members (readable equations), not the large
    ones (the same equations, only expanded: simplifying them costs more than it gains)."""
    return len(desc.coordinates) <= 3


def _suspended(desc: CraneDescription, geo: Geometry) -> list[Body]:
    """The bodies the rope carries: the hook, then the payload."""
    out = []
    if desc.hook:
        out.append(Body("hook", SYMBOLS["m_h"], geo.hook, simplify=_simplify(desc)))
    out.append(_payload_body(desc, geo))
    return out


def _energy(bodies, g, up) -> tuple[sp.Expr, sp.Expr]:
    T = sp.Add(*(b.translational_energy() + b.rotational_energy() for b in bodies))
    U = sp.Add(*(b.height_energy(g, up) for b in bodies))
    return T, U


def member_system(desc: CraneDescription, friction: bool = True, inputs: bool = True) -> LagrangianSystem:
    r"""Derive the equations of motion of a family member.

    Parameters
    ----------
    desc : CraneDescription
        A ``planar`` or ``overhead`` member (the ``paper`` type is
        :func:`gantrylab.model.crane.crane_system`).
    friction : bool
        Include the viscous terms (each a Rayleigh dissipation).
    inputs : bool
        Include the inputs (:attr:`CraneDescription.inputs`) as generalised forces.

    Returns
    -------
    LagrangianSystem
        Coordinates :attr:`CraneDescription.coordinates`; parameters the symbols
        of ``desc.values`` in the order of :data:`PARAMETER_INFO`; energy terms
        named after the bodies (``T_bridge``, ``T_trolley``, ``T_hook``,
        ``T_payload``, ``T_drum``, ``U_hook``, ``U_payload``).
    """
    if desc.type == "paper":
        raise ValueError("the paper's crane is gantrylab.model.crane.crane_system")
    return _member_system(desc.skeleton(), friction, inputs)


@cache
def _member_system(desc: CraneDescription, friction: bool, inputs: bool) -> LagrangianSystem:
    s = SYMBOLS
    q = _coords(desc)
    qs = tuple(q[n] for n in desc.coordinates)
    geo = geometry(desc)
    g = s["g"]
    kinetic: dict[str, sp.Expr] = {}
    potential: dict[str, sp.Expr] = {}
    if desc.type == "overhead" and "bridge" in desc.moving:
        kinetic["T_bridge"] = Body("bridge", s["M_b"], sp.Matrix([q["x"], 0, 0])).translational_energy()
    kinetic["T_trolley"] = Body("trolley", s["M_t"], geo.top).translational_energy()
    if desc.hoisted and desc.hoist_input == "torque":
        kinetic["T_drum"] = s["J_d"] * (q["l"].diff(t) / s["R_d"]) ** 2 / 2
    for b in _suspended(desc, geo):
        T, U = _energy([b], g, geo.up)
        kinetic[f"T_{b.name}"] = T
        potential[f"U_{b.name}"] = U

    forces: dict[str, tuple] = {}
    u_syms: tuple = ()
    if inputs:
        u_syms = tuple(INPUT_SYMBOLS[name] for name in desc.inputs)
        for name, sym in zip(desc.inputs, u_syms):
            if name == "F_x":
                target, Q = "x", sym
            elif name == "F_y":
                target, Q = "y", sym
            elif name == "F_h":
                target, Q = "l", -sym  # the pull shortens the rope
            else:
                target, Q = "l", -sym / s["R_d"]
            forces[name] = tuple(Q if c is q[target] else sp.Integer(0) for c in qs)
    if friction:
        D = _dissipation(desc, q, geo)
        for name, d in D.items():
            forces[name] = tuple(-sp.diff(d, c.diff(t)) for c in qs)
    # a hoisted rope's length is a coordinate, its value in the description the initial state
    params = tuple(s[name] for name in PARAMETER_INFO if name in desc.values and not (name == "l" and desc.hoisted))
    return LagrangianSystem(
        name=f"{desc.type}{'+hoist' if desc.hoisted else ''}{'+double' if desc.double else ''}",
        coordinates=qs,
        kinetic=kinetic,
        potential=potential,
        forces={k: v for k, v in forces.items() if any(e != 0 for e in v)} or {},
        parameters=params,
        inputs=u_syms,
        description=desc.description or TYPES_TEXT[desc.type],
        extra={"skeleton": desc},
        simplify=_simplify(desc),
    )


TYPES_TEXT = {"planar": "planar crane", "overhead": "overhead (bridge and trolley) crane"}


def _dissipation(desc: CraneDescription, q: dict, geo: Geometry) -> dict[str, sp.Expr]:
    """The Rayleigh dissipation of each friction coefficient, ``{symbol name: D}``."""
    s = SYMBOLS
    half = sp.Rational(1, 2)
    D: dict[str, sp.Expr] = {}
    if desc.type == "overhead":
        if "bridge" in desc.moving:
            D["b_x"] = half * s["b_x"] * q["x"].diff(t) ** 2
        if "trolley" in desc.moving:
            D["b_t"] = half * s["b_t"] * q["y"].diff(t) ** 2
    elif "trolley" in desc.moving:
        D["b_t"] = half * s["b_t"] * q["x"].diff(t) ** 2
    if desc.hoisted:
        D["b_l"] = half * s["b_l"] * q["l"].diff(t) ** 2
    factors = _frame_factors(desc, q)
    w1 = _omega(factors[0])
    simp = sp.trigsimp if _simplify(desc) else (lambda e: e)
    D["b_1"] = half * s["b_1"] * simp(sp.expand((w1.T * w1)[0, 0]))
    if desc.double:
        rel = _omega(factors[1]) - w1
        D["b_2"] = half * s["b_2"] * simp(sp.expand((rel.T * rel)[0, 0]))
    return D


def rope_tensions(desc: CraneDescription) -> dict[str, sp.Expr]:
    r"""The tension of the rope (``"rope"``) and of the rigging (``"rigging"``, double pendulum) [N].

    Each is an expression in the coordinates ``q(t)`` and their first and
    second derivatives (replace the accelerations by the solved ones to
    evaluate it along a motion).
    """
    return _rope_tensions(desc.skeleton())


@cache
def _rope_tensions(desc: CraneDescription) -> dict[str, sp.Expr]:
    s = SYMBOLS
    q = _coords(desc)
    lam1, lam2 = dynamicsymbols("lambda_1 lambda_2")
    out = {}
    rope_len = q["l"] if desc.hoisted else s["l"]
    geo = geometry(desc, rope=lam1)
    L1 = sp.Add(*(T - U for T, U in (_energy([b], s["g"], geo.up) for b in _suspended(desc, geo))))
    out["rope"] = _constraint_force(L1, lam1, rope_len, desc.hoisted)
    if desc.double:
        geo2 = geometry(desc, rigging=lam2)
        L2 = sp.Add(*_energy_pair(_payload_body(desc, geo2), s["g"], geo2.up))
        out["rigging"] = _constraint_force(L2, lam2, s["l_2"], False)
    return out


def _energy_pair(body: Body, g, up):
    T, U = _energy([body], g, up)
    return (T, -U)


def _constraint_force(L: sp.Expr, lam, length, moving: bool) -> sp.Expr:
    el = sp.diff(sp.diff(L, lam.diff(t)), t) - sp.diff(L, lam)
    # one exact replacement from the top of the tree down: each derivative of lambda as a whole
    if moving:
        el = el.xreplace({lam.diff(t, 2): length.diff(t, 2), lam.diff(t): length.diff(t), lam: length})
    else:
        el = el.xreplace({lam.diff(t, 2): 0, lam.diff(t): 0, lam: length})
    return sp.expand(-el)
