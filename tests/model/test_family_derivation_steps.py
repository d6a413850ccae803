"""The short cuts of a member's derivation give the expressions of the long way, exactly.

The angular velocity of a frame comes from its elementary turns instead of a trigonometric
simplification of :math:`\\dot R R^T`; the Jacobians of the numeric model are generated on their
first call; a replacement of q(t), q'(t), q''(t) by plain symbols is one ``xreplace``.  Each is
compared here with the expression it stands for.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from sympy.physics.vector import dynamicsymbols

from gantrylab.model.codegen import generate_function
from gantrylab.model.family.build import _frame_factors, _omega, _rotation, geometry, member_system
from gantrylab.model.family.description import parse_description
from gantrylab.model.family.presets import member_preset
from gantrylab.model.lagrange import t
from gantrylab.model.numeric import _OnFirstCall, generate_numeric

G = 9.81
OVERHEAD_DOUBLE = {
    "crane": {"type": "overhead", "moving": ["bridge", "trolley"], "g": G},
    "bridge": {"mass": 3.0},
    "trolley": {"mass": 1.0},
    "rope": {"length": 0.6},
    "hook": {"mass": 0.1},
    "rigging": {"length": 0.25},
    "payload": {"type": "rigid", "mass": 0.5, "inertia": [0.004, 0.006, 0.002]},
}


def _simplified_omega(R: sp.Matrix) -> sp.Matrix:
    """The vector of :math:`[\\omega]_\\times = \\dot R R^T`, each entry simplified with trigonometric identities."""
    W = (R.diff(t) * R.T).applyfunc(lambda e: sp.trigsimp(sp.expand(e)))
    return sp.Matrix([W[2, 1], W[0, 2], W[1, 0]])


@pytest.mark.parametrize(
    "desc", [member_preset("two-load"), parse_description(OVERHEAD_DOUBLE)], ids=["planar", "overhead"]
)
def test_the_angular_velocity_of_the_turns_is_the_simplified_one(desc):
    q = {n: dynamicsymbols(n) for n in desc.coordinates}
    factors = _frame_factors(desc, q)
    frames = geometry(desc).frames
    assert len(factors) == len(frames) == 2
    for f, R in zip(factors, frames):
        assert _rotation(f) == R
        w = _omega(f)
        assert w == _simplified_omega(R)  # the same expression, not only an equal one


def test_to_plain_replaces_each_derivative_as_a_whole():
    s = member_system(member_preset("ip02-pendulum"))
    (x, th), (xd, thd), (xdd, thdd) = (s.plain_symbols[k] for k in ("q", "qd", "qdd"))
    X, TH = s.coordinates
    e = sp.sin(TH) * X.diff(t, 2) + TH.diff(t) ** 2 * X + sp.cos(X.diff(t))
    assert s.to_plain(e) == sp.sin(th) * xdd + thd**2 * x + sp.cos(xd)
    assert s.to_plain(sp.Matrix([e, TH])) == sp.Matrix([sp.sin(th) * xdd + thd**2 * x + sp.cos(xd), th])
    assert isinstance(s.to_plain(sp.Matrix([TH])), sp.MutableDenseMatrix)


def test_a_jacobian_is_generated_on_its_first_call_as_it_would_be_at_once():
    s = member_system(member_preset("ip02-pendulum"))
    fns = generate_numeric(s)
    assert isinstance(fns.dforcing_dq, _OnFirstCall)
    ps = s.plain_symbols
    args = [("q", ps["q"], "q"), ("qd", ps["qd"], "qd"), ("u", tuple(s.inputs), "u"), ("p", s.parameters, "p")]
    f = s.to_plain(s.forcing)
    eager = generate_function("dforcing_dq", args, f.jacobian(sp.Matrix(ps["q"])), "J", "J")
    rng = np.random.default_rng(3)
    q, qd, u, p = rng.normal(size=2), rng.normal(size=2), rng.normal(size=1), rng.uniform(0.5, 2.0, len(s.parameters))
    assert np.array_equal(fns.dforcing_dq(q, qd, u, p), eager(q, qd, u, p))
    assert fns.dforcing_dq.argument_order == eager.argument_order
    assert fns.dforcing_dq.__name__ == "dforcing_dq"
    assert "def dforcing_dq(q, qd, u, p)" in fns.dforcing_dq.__source__
