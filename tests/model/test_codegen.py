"""Generated numeric functions against the symbolic expressions they come from."""

import dataclasses

import numpy as np
import pytest
import sympy as sp

from gantrylab import OptionError, crane_model, crane_system
from gantrylab.model.crane import SYMBOLS
from gantrylab.model.numeric import NumericModel
from gantrylab.params import FIELDS


def _random_points(rng, n=25):
    q = rng.uniform([-np.pi, -0.2], [np.pi, 0.2], size=(n, 2))
    qd = rng.uniform(-5, 5, size=(n, 2))
    u = rng.uniform(-3, 3, size=(n, 1))
    return q, qd, u


@pytest.mark.parametrize("config", ["free", "forced", "full"])
def test_generated_equal_symbolic(paper, config):
    model = crane_model(paper, config)
    s = model.system
    ps = s.plain_symbols
    values = {SYMBOLS[k]: v for k, v in paper.as_dict().items()}
    exprs = {
        "mass_matrix": s.to_plain(s.mass_matrix),
        "forcing": s.to_plain(s.forcing),
        "kinetic_energy": s.to_plain(s.T),
        "potential_energy": s.to_plain(s.U),
    }
    rng = np.random.default_rng(1)
    for q, qd, u in zip(*_random_points(rng)):
        sub = dict(values)
        sub.update(zip(ps["q"], q))
        sub.update(zip(ps["qd"], qd))
        sub.update(zip(s.inputs, u))
        for name, expr in exprs.items():
            exact = np.array(
                sp.N(sp.Matrix([expr]) if not isinstance(expr, sp.MatrixBase) else expr, 30)
                .xreplace({k: sp.Float(v, 30) for k, v in sub.items()})
                .evalf(30),
                dtype=float,
            )
            fn = model.functions.all()[name]
            args = {"q": q, "qd": qd, "u": u[: model.n_inputs], "p": model.p}
            got = np.asarray(fn(*[args[a] for a in fn.argument_order]), dtype=float)
            np.testing.assert_allclose(
                got.reshape(exact.squeeze().shape) if got.size == exact.size else got,
                exact.squeeze() if exact.size > 1 else exact.item(),
                rtol=1e-12,
                atol=1e-15,
                err_msg=name,
            )


def test_argument_order_documented(free_model, forced_model):
    for model in (free_model, forced_model):
        fns = model.functions.all()
        for name, fn in fns.items():
            order = fn.argument_order
            assert order["q"] == tuple(model.system.coordinate_names())
            assert order["p"] == tuple(FIELDS)
            assert "qd" not in order or order["qd"] == tuple(f"{n}_dot" for n in order["q"])
            for arg, names in order.items():
                assert f"({', '.join(names)})" in fn.__doc__, (name, arg)
            # the state labels agree with the coordinate order
            assert model.state_names == ("theta", "theta_dot", "x", "x_dot")


def test_inputs_documented(forced_model):
    assert forced_model.functions.forcing.argument_order["u"] == ("F",)


@pytest.mark.parametrize("config", ["free", "forced"])
def test_jacobian_against_complex_step(paper, config):
    """Complex-step derivatives are exact to rounding: the analytic Jacobian must match to 1e-12."""
    model = crane_model(paper, config)
    rng = np.random.default_rng(2)
    h = 1e-30
    worst = 0.0
    for _ in range(20):
        z = rng.uniform([-2, -3, -0.1, -1], [2, 3, 0.1, 1])
        u = rng.uniform(-2, 2, size=model.n_inputs) if model.n_inputs else None
        A, B = model.jacobian(z, u)
        for k in range(4):
            dz = np.zeros(4, dtype=complex)
            dz[k] = 1j * h
            cs = model.rhs(0, z + dz, u).imag / h
            worst = max(worst, np.max(np.abs(cs - A[:, k]) / (1 + np.abs(A[:, k]))))
        for k in range(model.n_inputs):
            du = np.zeros(model.n_inputs, dtype=complex)
            du[k] = 1j * h
            cs = model.rhs(0, z, u + du).imag / h
            worst = max(worst, np.max(np.abs(cs - B[:, k]) / (1 + np.abs(B[:, k]))))
    assert worst < 1e-12


@pytest.mark.parametrize("config", ["free", "forced"])
def test_jacobian_against_finite_differences(paper, config):
    """Central differences, h = 1e-6, over the states the paper's runs visit.

    The rounding floor of central differences is about eps*|f|/h: with the
    paper's crane |f| reaches ~50 (m/s^2, rad/s^2), a floor of ~1e-8 absolute,
    so the 1e-8 bound is applied to the error scaled by (1 + max|f|).  The
    complex-step test above is the strict check (1e-12).
    """
    model = crane_model(paper, config)
    rng = np.random.default_rng(3)
    h = 1e-6
    worst = 0.0
    for _ in range(20):
        z = rng.uniform([-0.8, -3, -0.07, -0.8], [0.8, 3, 0.07, 0.8])
        u = rng.uniform(-0.5, 0.5, size=model.n_inputs) if model.n_inputs else None
        A, B = model.jacobian(z, u)
        scale = 1.0 + np.max(np.abs(model.rhs(0, z, u)))
        for k in range(4):
            e = np.zeros(4)
            e[k] = h
            fd = (model.rhs(0, z + e, u) - model.rhs(0, z - e, u)) / (2 * h)
            worst = max(worst, np.max(np.abs(fd - A[:, k])) / scale)
        for k in range(model.n_inputs):
            e = np.zeros(model.n_inputs)
            e[k] = h
            fd = (model.rhs(0, z, u + e) - model.rhs(0, z, u - e)) / (2 * h)
            worst = max(worst, np.max(np.abs(fd - B[:, k])) / scale)
    assert worst < 1e-8


def test_vectorised_evaluation(free_model):
    Z = np.random.default_rng(3).normal(size=(4, 7, 3))
    E = free_model.energy(Z)
    assert E.shape == (7, 3)
    single = np.array([[free_model.energy(Z[:, i, j]) for j in range(3)] for i in range(7)])
    np.testing.assert_allclose(E, single, rtol=1e-15)
    assert free_model.functions.mass_matrix(Z[[0, 2]], free_model.p).shape == (2, 2, 7, 3)


def test_model_is_immutable(free_model):
    with pytest.raises(AttributeError):
        free_model.params = None
    with pytest.raises(ValueError):
        free_model.p[0] = 1.0


def test_source_kept(free_model):
    src = free_model.functions.mass_matrix.__source__
    assert src.startswith("def mass_matrix(q, p):")


@pytest.mark.parametrize("config", ["free", "forced"])
def test_scalar_fast_path_equals_the_array_path(paper, config):
    """rhs at one real state uses scalar code and Cramer's rule; it equals the numpy/linalg path."""
    model = crane_model(paper, config)
    rng = np.random.default_rng(12)
    for _ in range(50):
        z = rng.uniform([-3, -5, -0.2, -2], [3, 5, 0.2, 2])
        u = rng.uniform(-3, 3, model.n_inputs) if model.n_inputs else None
        fast = model.rhs(0.0, z, u)
        slow = model.rhs(0.0, z.astype(complex), u).real  # complex input takes the array path
        np.testing.assert_allclose(fast, slow, rtol=1e-13, atol=1e-13)


def test_generated_code_is_keyed_by_content(paper):
    base = crane_system()
    doubled = dataclasses.replace(base, potential={k: 2 * v for k, v in base.potential.items()})
    a, b = NumericModel(base, paper), NumericModel(doubled, paper)
    z = a.state(x=0.05)
    assert b.potential_energy(z) == pytest.approx(2 * a.potential_energy(z))


def test_pack_keeps_trailing_axes(free_model):
    q = np.zeros((2, 1))
    assert free_model.functions.forcing(q, q, np.zeros(0), free_model.p).shape == (2, 1)
    assert free_model.functions.mass_matrix(q, free_model.p).shape == (2, 2, 1)


def test_input_to_model_without_inputs(free_model, forced_model):
    with pytest.raises(OptionError, match="has none"):
        free_model.rhs(0.0, free_model.state(), 5.0)
    with pytest.raises(OptionError, match=r"input has shape \(2,\)"):
        forced_model.rhs(0.0, forced_model.state(), [1.0, 2.0])


@pytest.mark.parametrize("config", ["free", "forced"])
def test_all_generated_functions_equal_symbolic_at_random_parameters(config):
    """Every generated function, Jacobians included, at random parameters and states: rtol 1e-12."""
    from gantrylab import CraneParams
    from gantrylab.model.crane import SYMBOLS

    rng = np.random.default_rng(11)
    base = crane_model(CraneParams.preset("paper"), config)
    s = base.system
    ps = s.plain_symbols
    q, qd = sp.Matrix(ps["q"]), sp.Matrix(ps["qd"])
    Mm, f = s.to_plain(s.mass_matrix), s.to_plain(s.forcing)
    u = sp.Matrix(s.inputs) if s.inputs else None
    exprs = {
        "mass_matrix": Mm,
        "forcing": f,
        "kinetic_energy": s.to_plain(s.T),
        "potential_energy": s.to_plain(s.U),
        "dforcing_dq": f.jacobian(q),
        "dforcing_dqd": f.jacobian(qd),
        "dmass_dq": Mm.reshape(4, 1).jacobian(q),
    }
    if u is not None:
        exprs["dforcing_du"] = f.jacobian(u)
    for _ in range(8):
        l = rng.uniform(0.05, 2)
        p = CraneParams(
            M=rng.uniform(0.1, 5),
            m1=rng.uniform(0.01, 2),
            m2=rng.uniform(0, 1),
            l=l,
            r=rng.uniform(0, 0.9) * l,
            g=rng.uniform(1, 20),
            K=rng.uniform(0, 100),
            b1=rng.uniform(0, 1),
            b2=rng.uniform(0, 1),
        )
        m = crane_model(p, config)
        qv, qdv = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        uv = rng.uniform(-2, 2, m.n_inputs)
        sub = {SYMBOLS[k]: sp.Float(v, 30) for k, v in p.as_dict().items()}
        sub.update({a: sp.Float(b, 30) for a, b in zip(ps["q"], qv)})
        sub.update({a: sp.Float(b, 30) for a, b in zip(ps["qd"], qdv)})
        sub.update({a: sp.Float(b, 30) for a, b in zip(s.inputs, uv)})
        args = {"q": qv, "qd": qdv, "u": uv, "p": m.p}
        for name, e in exprs.items():
            exact = np.array(
                sp.Matrix([e]).xreplace(sub).evalf(30)
                if not isinstance(e, sp.MatrixBase)
                else e.xreplace(sub).evalf(30),
                dtype=float,
            ).squeeze()
            fn = m.functions.all()[name]
            got = np.asarray(fn(*[args[a] for a in fn.argument_order]), dtype=float).reshape(exact.shape)
            np.testing.assert_allclose(got, exact, rtol=1e-12, atol=1e-14 * (1 + np.abs(exact).max()), err_msg=name)
