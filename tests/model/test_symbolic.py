"""The derivation: against the paper's energies, an independent assembly, invariants."""

import itertools

import numpy as np
import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

from gantrylab import crane_coefficients, crane_system, derive
from gantrylab.model import paper as paper_data
from gantrylab.model.crane import SYMBOLS, theta
from gantrylab.model.independent import mechanics_equations

CONFIGS = list(itertools.product([False, True], repeat=3))


def test_energies_are_the_papers():
    ours = crane_system(True, False, False)
    printed = paper_data.energies()
    energies = {**ours.kinetic, **ours.potential}
    assert set(energies) == set(printed)
    for name, expr in printed.items():
        assert sp.simplify(energies[name] - expr) == 0, name


@pytest.mark.parametrize("spring,friction,force", CONFIGS)
def test_equals_sympy_mechanics_exactly(spring, friction, force):
    s = crane_system(spring, friction, force)
    Mi, fi = mechanics_equations(spring, friction, force)
    assert sp.simplify(s.mass_matrix - Mi) == sp.zeros(2, 2)
    assert sp.simplify(s.forcing - fi) == sp.zeros(2, 1)


def test_switches_change_the_right_terms():
    b1, b2, K = SYMBOLS["b1"], SYMBOLS["b2"], SYMBOLS["K"]
    free = crane_system(True, False, False)
    forced = crane_system(False, True, True)
    assert free.forcing.has(K) and not free.forcing.has(b1) and not free.inputs
    assert not forced.forcing.has(K) and forced.forcing.has(b1) and forced.forcing.has(b2)
    assert [str(u) for u in forced.inputs] == ["F"]


@pytest.mark.parametrize("spring,friction,force", CONFIGS)
def test_power_balance(spring, friction, force):
    """dE/dt along the equations equals the power of the generalised forces, symbolically.

    Substitutes the accelerations solved from M q'' = f into dE/dt, and compares with
    F x' - b1 theta'^2 - b2 x'^2 typed from the physics (input power minus dissipation).
    """
    s = crane_system(spring, friction, force)
    assert s.power_balance == 0
    qdd = s.mass_matrix.LUsolve(s.forcing)
    dE = sp.diff(s.energy, s.coordinates[0].args[0]).subs(dict(zip(s.accelerations, qdd)))
    th_d, x_d = s.speeds
    expected = 0
    if force:
        expected += sp.Symbol("F", real=True) * x_d
    if friction:
        expected -= SYMBOLS["b1"] * th_d**2 + SYMBOLS["b2"] * x_d**2
    assert sp.simplify(dE - expected) == 0


def test_mass_matrix_symmetric_and_pd_symbolically():
    Mm = crane_system().mass_matrix
    assert sp.simplify(Mm - Mm.T) == sp.zeros(2, 2)
    # det M = J C - (B l cos)^2 >= J C - B^2 l^2: show the lower bound is a sum of positive terms
    c = crane_coefficients(crane_system())
    l = SYMBOLS["l"]
    bound = sp.expand(c["J"] * c["C"] - c["B"] ** 2 * l**2)
    assert all(term.is_positive for term in bound.as_ordered_terms())


pos = st.floats(min_value=1e-3, max_value=1e3, allow_nan=False)


@given(M=pos, m1=pos, m2=st.floats(0, 1e3), l=st.floats(1e-2, 1e2), rfrac=st.floats(0, 0.99), th=st.floats(-10, 10))
def test_mass_matrix_spd_property(free_model, M, m1, m2, l, rfrac, th):
    from gantrylab import CraneParams, crane_model

    p = CraneParams(M=M, m1=m1, m2=m2, l=l, r=rfrac * l, g=9.81, K=1.0, b1=0.0, b2=0.0)
    Mm = free_model.functions.mass_matrix(np.array([th, 0.0]), crane_model(p).p)
    assert np.array_equal(Mm, Mm.T)
    eig = np.linalg.eigvalsh(Mm)
    assert eig.min() > 0


def test_coefficients_are_read_off_the_mass_matrix():
    c = crane_coefficients(crane_system())
    s = SYMBOLS
    m1, m2, M, l, r = s["m1"], s["m2"], s["M"], s["l"], s["r"]
    # the expected closed forms (the correct counterparts of eqs. (16)-(18))
    assert sp.simplify(c["J"] - (m1 * l**2 + m2 * l**2 / 3 + sp.Rational(2, 5) * m1 * r**2)) == 0
    assert sp.simplify(c["B"] - (m1 + m2 / 2)) == 0
    assert sp.simplify(c["C"] - (M + m1 + m2)) == 0
    assert sp.simplify(c["A"] * l**2 - c["J"]) == 0


def test_numeric_coefficients_match_paper_to_printed_digits(paper):
    d = derive(paper, "free")
    printed = {(t.equation, t.term): t for t in d.terms if t.paper is not None}
    # every printed coefficient of eqs. (19)-(20) is found among our terms
    expected = {(eq, term) for eq, terms in paper_data.NUMERIC_EQUATIONS.items() for term in terms}
    assert set(printed) == expected
    for key, tm in printed.items():
        assert tm.match in ("rounded", "truncated"), (key, tm.value, tm.paper)
    # the one the paper truncates: C = 0.658653... printed 0.6586 (rounding gives 0.6587)
    assert printed[("x", "x_ddot")].match == "truncated"
    assert sum(t.match == "rounded" for t in printed.values()) == 6


def test_printed_match():
    assert paper_data.printed_match(0.658653, "0.6586") == "truncated"
    assert paper_data.printed_match(0.0038442, "0.003844") == "rounded"
    assert paper_data.printed_match(0.0038, "0.003844") is None
    assert paper_data.printed_match(100.0, "100") == "rounded"


def test_latex_of_every_equation(paper):
    tex = derive(paper, "forced").latex()
    for key in [
        "T1",
        "T2",
        "T3",
        "T4",
        "T5",
        "U2",
        "L",
        "EL_theta",
        "EL_x",
        "M",
        "f",
        "A",
        "B",
        "C",
        "numeric_theta",
        "numeric_x",
    ]:
        assert tex[key], key
    assert r"\ddot{\theta}" in tex["EL_theta"] and r"b_{1} \dot{\theta}" in tex["EL_theta"]


def test_equations_form():
    s = crane_system(False, True, True)
    th_dd, x_dd = s.accelerations
    # M q'' - (f - Q) = Q: with q'' -> 0 and q' -> 0 the theta equation is the gravity torque only
    lhs = s.equations[0].lhs
    assert (
        sp.simplify(
            lhs.subs({th_dd: 0, x_dd: 0})
            - SYMBOLS["g"] * SYMBOLS["l"] * (SYMBOLS["m1"] + SYMBOLS["m2"] / 2) * sp.sin(theta)
        )
        == 0
    )


def test_machinery_extends_to_hoisting():
    """The same bodies with a varying rope length L(t) as a third coordinate (hoisting).

    Nothing crane-specific is re-typed: the generic machinery derives a 3x3 system that
    conserves energy and reduces to the fixed-length crane when L(t) = l.
    """
    from sympy.physics.vector import dynamicsymbols

    from gantrylab.model.crane import crane_bodies, theta, x
    from gantrylab.model.lagrange import LagrangianSystem, t

    L = dynamicsymbols("L")
    s = SYMBOLS
    cart, rod, sphere = crane_bodies(L)
    hoist = LagrangianSystem(
        name="crane[hoist]",
        coordinates=(theta, x, L),
        kinetic={
            "cart": cart.translational_energy(),
            "rod": rod.translational_energy() + rod.rotational_energy(),
            "sphere": sphere.translational_energy() + sphere.rotational_energy(),
        },
        potential={"gravity": rod.height_energy(s["g"]) + sphere.height_energy(s["g"])},
        forces={},
        parameters=tuple(SYMBOLS.values()),
    )
    Mm = hoist.mass_matrix
    assert Mm.shape == (3, 3) and sp.simplify(Mm - Mm.T) == sp.zeros(3, 3)
    assert hoist.power_balance == 0
    fixed = crane_system(False, False, False)
    sub = {L.diff(t, 2): 0, L.diff(t): 0}
    for i in range(2):
        row = (Mm[i, :2] * sp.Matrix(fixed.accelerations))[0] - hoist.forcing[i]
        ref = (fixed.mass_matrix[i, :] * sp.Matrix(fixed.accelerations))[0] - fixed.forcing[i]
        assert sp.simplify(row.xreplace(sub).subs(L, s["l"]) - ref) == 0


def test_printed_match_extreme_values():
    assert paper_data.printed_match(1e300, "0.6586") is None
    assert paper_data.printed_match(1e-300, "0.0624") is None
