"""The paper audit: every printed formula appears, and every verdict is backed by a check here."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from gantrylab.model import paper as paper_data
from gantrylab.model.crane import SYMBOLS, crane_coefficients, crane_system
from gantrylab.model.modes import normal_modes, symbolic_modes
from gantrylab.studies.audit import VERDICTS, audit

P = paper_data.printed()
S = P["symbols"]
th, thd, thdd, x, xd, xdd, F = (S[k] for k in ("theta", "theta_dot", "theta_ddot", "x", "x_dot", "x_ddot", "F"))
s = SYMBOLS
M, m1, m2, l, r, g, K, b1, b2 = (s[n] for n in ("M", "m1", "m2", "l", "r", "g", "K", "b1", "b2"))
C = crane_coefficients(crane_system())
J, B = C["J"], C["B"]


@pytest.fixture(scope="module")
def report(paper):
    return audit(paper)


@pytest.fixture(scope="module")
def vals(paper):
    return {SYMBOLS[k]: v for k, v in paper.as_dict().items()}


def num(e, v):
    return complex(sp.N(sp.sympify(e).xreplace(v), 20))


EXPECTED = {
    "eq14": "typo without numeric effect",
    "eq15": "typo without numeric effect",
    "eq16_A": "typo without numeric effect",
    "eq17_B": "agrees",
    "eq18_C": "agrees",
    "eq19": "agrees",
    "eq20": "agrees",
    "eq21": "agrees",
    "eq22": "agrees",
    "table2_x0": "agrees",
    "eq24": "wrong",
    "eq25": "agrees",
    "eq26": "wrong",
    "eq27": "agrees",
    "eq28_29": "typo without numeric effect",
    "eq31": "wrong",
    "eq32": "wrong",
    "eq33": "wrong",
    "eq34": "agrees",
    "eq35": "typo without numeric effect",
    "eq41_43": "wrong",
    "eq45": "wrong",
    "eq46": "wrong",
    "eq47_D": "wrong",
    "eq49": "wrong",
    "eq50": "agrees",
    **{f"eq_{k}": "agrees" for k in ("T1", "T2", "T3", "T4", "T5", "U1", "U2")},
    "eq10": "agrees",
}


def test_verdicts(report):
    got = {it.key: it.verdict for it in report.items}
    for key, verdict in EXPECTED.items():
        assert got[key] == verdict, key
    assert all(it.verdict in VERDICTS for it in report.items)


def test_every_numbered_formula_of_sections_2_to_5_is_audited(report):
    covered = set()
    for it in report.items:
        for a, b in re.findall(r"\((\d+)\)(?:-\((\d+)\))?", it.item.split(" ")[0] + " " + it.item):
            covered.update(range(int(a), int(b or a) + 1))
    assert set(range(1, 51)) <= covered
    # and the paper has exactly 50 numbered equations (counted from its LaTeX source)
    src = sorted((Path(__file__).resolve().parents[3] / "shared" / "paper").glob("*.txt"))
    if src:
        text = re.sub(r"(?m)^%.*$", "", src[0].read_text())
        n = 0
        for m in re.finditer(r"\\begin\{(equation|eqnarray)\}(.*?)\\end\{\1\}", text, re.S):
            n += len(m.group(2).split("\\\\")) if m.group(1) == "eqnarray" else 1
        assert n == 50


# ---------------------------------------------------------------- the evidence, item by item
def test_eq14_eq16_A_is_a_typo_the_numbers_did_not_use(vals):
    # the printed A multiplies the sphere's spin by l^2 ...
    assert sp.simplify(P["A"] * l**2 - J) != 0
    # ... but the printed numeric eq. (19) carries the correct J, not l^2 A
    assert paper_data.printed_match(num(J, vals).real, "0.003844") == "rounded"
    assert paper_data.printed_match(num(P["A"] * l**2, vals).real, "0.003844") is None


def test_eq15_sign_typo_the_numbers_did_not_use():
    ours = sp.expand(crane_system().equations[1].lhs)
    ours = crane_system().to_plain(ours)
    # the minus before the bracket flips both coupling terms
    assert sp.expand(P["eq15"]).coeff(thdd) == -sp.expand(ours).coeff(thdd)
    coupling = sp.sin(th) * thd**2
    assert sp.simplify(sp.expand(P["eq15"]).coeff(thd, 2) + sp.expand(ours).coeff(thd, 2)) == 0
    assert sp.expand(ours).coeff(thd, 2) != 0 and coupling.has(th)
    # eq. (20) prints the correct signs of both
    assert float(paper_data.NUMERIC_EQUATIONS["x"]["theta_ddot*cos(theta)"]) > 0
    assert float(paper_data.NUMERIC_EQUATIONS["x"]["theta_dot**2*sin(theta)"]) < 0


def test_eq24_eq26_T_matrix_wrong_and_its_frequencies(vals, paper):
    Tm = symbolic_modes().T
    diff = (P["T_matrix"] - Tm).applyfunc(sp.simplify)
    assert diff[0, 1] == 0 and diff[0, 0] != 0 and diff[1, 1] != 0
    assert sp.simplify(diff[1, 1] + m1) == 0  # the x'^2 term misses m1
    import scipy.linalg

    U = np.array(symbolic_modes().U.xreplace(vals), dtype=float)
    w_p = np.sqrt(scipy.linalg.eigh(U, np.array(P["T_matrix"].xreplace(vals), dtype=float), eigvals_only=True))
    w = normal_modes(paper).omega
    assert np.max(np.abs(w_p / w - 1)) > 0.05


def test_eq31_32_closed_forms_wrong(vals, paper):
    w = normal_modes(paper).omega
    w1p, w2p = num(P["omega_1"], vals).real, num(P["omega_2"], vals).real
    assert w1p / w[1] - 1 == pytest.approx(0.0820, abs=5e-4)
    assert w2p / w[0] - 1 == pytest.approx(-0.0130, abs=5e-4)
    # they do not solve the secular equation, with our T or with the paper's own T
    for Tm in (symbolic_modes().T, P["T_matrix"]):
        for wp in (w1p, w2p):
            det = num((symbolic_modes().U - wp**2 * Tm).det(), vals).real
            scale = num(symbolic_modes().U.det(), vals).real
            assert abs(det) > 1e-3 * scale


def test_eq33_limit_is_imaginary_at_table1_masses(vals):
    assert num(P["omega_2_limit_K_M_0"], vals).imag != 0


def test_eq35_omega_not_squared():
    sm = symbolic_modes()
    w2 = sm.omega_squared[1]
    probe = {v: sp.Rational(k + 2, 3) for k, v in enumerate(SYMBOLS.values())}
    assert sp.simplify((sm.U - w2 * sm.T).det().xreplace(probe)) == 0
    assert sp.N((sm.U - sp.sqrt(w2) * sm.T).det().xreplace(probe)) != 0


def test_eq28_29_notation():
    # (1/2) sum_ij T_ij eta'_i eta'_j is the kinetic energy; a single product theta' x' is not
    Tm = symbolic_modes().T
    ed = sp.Matrix([thd, xd])
    quad = (ed.T * Tm * ed)[0] / 2
    assert sp.simplify(quad - sp.Rational(1, 2) * (Tm[0, 0] * thd**2 + 2 * Tm[0, 1] * thd * xd + Tm[1, 1] * xd**2)) == 0
    assert sp.simplify(quad - Tm[0, 1] * thd * xd / 2) != 0


def test_eq41_components_always_opposite(report):
    xi = P["xi"]
    assert sp.simplify(xi[0] + xi[1]) == 0
    assert report["eq41_43"].relative_difference > 0.1


def test_eq45_47_D_and_eq46_bracket(vals):
    assert sp.simplify(P["D"] - J) != 0
    # eq. (46) carries gravity: at rest with theta != 0 it accelerates the cart with F = 0
    e46 = P["eq46"].xreplace({thd: 0, xd: 0, F: 0, thdd: 0, th: 0.3})
    xdd_p = float(sp.solve(e46.xreplace(vals), xdd)[0])
    assert abs(xdd_p) > 0.01


def test_eq49_wrong_only_through_its_inertia():
    """Replacing J by l^2 B + D in our accelerations reproduces the paper's state space exactly."""
    sysm = crane_system(False, True, True)
    Mm = sysm.to_plain(sysm.mass_matrix)
    f = sysm.to_plain(sysm.forcing)
    Jp = P["B"] * l**2 + P["D"]
    qdd = Mm.subs(Mm[0, 0], Jp).LUsolve(f)
    zd = P["zdot"]
    assert sp.simplify(zd[1] - qdd[0]) == 0
    assert sp.simplify(zd[3] - qdd[1]) == 0
    assert sp.simplify(Jp - J) == l**2 * m2 / 6


def test_eq49_open_loop_consequence(report):
    it = report["eq49"]
    assert "max |d theta|" in it.consequence
    assert it.relative_difference > 0.01


def test_eq50_path_does_not_start_exactly_at_rest(report):
    x0, v0 = report["eq50"].derived_value
    assert 0 < x0 < 1e-6 and 0 < v0 < 1e-6


def test_table2_x0_truncated(report):
    it = report["table2_x0"]
    assert "truncated" in it.consequence and it.relative_difference == pytest.approx(1.16e-3, rel=1e-2)


def test_views(report):
    md = report.markdown()
    assert md.startswith("| item |") and md.count("\n|") >= len(report.items)
    assert "WRONG" in report.text()
    data = report.as_list()
    json.dumps(data)
    for d in data:
        assert {"item", "paper_value", "derived_value", "relative_difference", "verdict"} <= set(d)
