"""Regression tests for edge cases found in review: each once produced a wrong result or a traceback."""

import dataclasses

import numpy as np
import pytest
import sympy as sp

from gantrylab import OptionError, crane_model, crane_system, level_x, simulate
from gantrylab.model import paper as paper_data
from gantrylab.app.cli import main
from gantrylab.model.numeric import NumericModel


def one_line_exit_2(capsys, argv, fragment):
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1 and fragment in err, (code, err)


def test_generated_code_is_keyed_by_content(paper):
    base = crane_system()
    doubled = dataclasses.replace(base, potential={k: 2 * v for k, v in base.potential.items()})
    a, b = NumericModel(base, paper), NumericModel(doubled, paper)
    z = a.state(x=0.05)
    assert b.potential_energy(z) == pytest.approx(2 * a.potential_energy(z))


def test_printed_match_extreme_values():
    assert paper_data.printed_match(1e300, "0.6586") is None
    assert paper_data.printed_match(1e-300, "0.0624") is None


def test_cli_extreme_parameters(capsys, tmp_path):
    assert main(["derive", "--set", "K=1e30", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    big = tmp_path / "big.toml"
    big.write_text('preset = "paper"\nl = ' + "9" * 401 + "\n")
    one_line_exit_2(capsys, ["derive", "--params", str(big), "--out", str(tmp_path)], "is not finite")
    one_line_exit_2(capsys, ["derive", "--set", "l=1_0", "--out", str(tmp_path)], "is not a number")


def test_cli_unwritable_out(capsys, tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    one_line_exit_2(capsys, ["derive", "--out", str(f)], "cannot write")
    (tmp_path / "o2" / "derivation.txt").mkdir(parents=True)
    one_line_exit_2(capsys, ["derive", "--out", str(tmp_path / "o2")], "cannot write")


def test_cli_levels(capsys, tmp_path):
    assert main(["energy", "--levels", "0,0,0.1", "--json", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    one_line_exit_2(capsys, ["energy", "--levels", "-5", "--out", str(tmp_path)], "outside the surface")


def test_sample_cap(capsys, tmp_path):
    one_line_exit_2(capsys, ["simulate", "free", "--t-end", "1e300", "--out", str(tmp_path)], "output samples")
    one_line_exit_2(capsys, ["simulate", "free", "--dt", "1e-9", "--t-end", "1", "--out", str(tmp_path)],
                    "output samples")


def test_level_at_its_boundary(free_model):
    u0 = float(free_model.potential_energy(free_model.state(theta=-0.2)))
    assert abs(level_x(free_model, u0, -0.2)) < 1e-6


def test_pack_keeps_trailing_axes(free_model):
    q = np.zeros((2, 1))
    assert free_model.functions.forcing(q, q, np.zeros(0), free_model.p).shape == (2, 1)
    assert free_model.functions.mass_matrix(q, free_model.p).shape == (2, 2, 1)


def test_input_to_model_without_inputs(free_model, forced_model):
    with pytest.raises(OptionError, match="has none"):
        free_model.rhs(0.0, free_model.state(), 5.0)
    with pytest.raises(OptionError, match=r"input has shape \(2,\)"):
        forced_model.rhs(0.0, forced_model.state(), [1.0, 2.0])


def test_t_eval_nan(free_model):
    with pytest.raises(OptionError, match="t_eval"):
        simulate(free_model, (0.0, 1.0), free_model.state(), t_eval=[0.0, np.nan, 0.5, 1.0])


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
    exprs = {"mass_matrix": Mm, "forcing": f, "kinetic_energy": s.to_plain(s.T),
             "potential_energy": s.to_plain(s.U), "dforcing_dq": f.jacobian(q), "dforcing_dqd": f.jacobian(qd),
             "dmass_dq": Mm.reshape(4, 1).jacobian(q)}
    if u is not None:
        exprs["dforcing_du"] = f.jacobian(u)
    for _ in range(8):
        l = rng.uniform(0.05, 2)
        p = CraneParams(M=rng.uniform(0.1, 5), m1=rng.uniform(0.01, 2), m2=rng.uniform(0, 1), l=l,
                        r=rng.uniform(0, 0.9) * l, g=rng.uniform(1, 20), K=rng.uniform(0, 100),
                        b1=rng.uniform(0, 1), b2=rng.uniform(0, 1))
        m = crane_model(p, config)
        qv, qdv = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        uv = rng.uniform(-2, 2, m.n_inputs)
        sub = {SYMBOLS[k]: sp.Float(v, 30) for k, v in p.as_dict().items()}
        sub.update({a: sp.Float(b, 30) for a, b in zip(ps["q"], qv)})
        sub.update({a: sp.Float(b, 30) for a, b in zip(ps["qd"], qdv)})
        sub.update({a: sp.Float(b, 30) for a, b in zip(s.inputs, uv)})
        args = {"q": qv, "qd": qdv, "u": uv, "p": m.p}
        for name, e in exprs.items():
            exact = np.array(sp.Matrix([e]).xreplace(sub).evalf(30) if not isinstance(e, sp.MatrixBase)
                             else e.xreplace(sub).evalf(30), dtype=float).squeeze()
            fn = m.functions.all()[name]
            got = np.asarray(fn(*[args[a] for a in fn.argument_order]), dtype=float).reshape(exact.shape)
            np.testing.assert_allclose(got, exact, rtol=1e-12, atol=1e-14 * (1 + np.abs(exact).max()),
                                       err_msg=name)


def test_atomic_output_has_the_usual_mode(tmp_path):
    """Outputs get the mode open() would give (mkstemp's 0600 is not kept)."""
    import os
    import stat

    from gantrylab.io import FILE_MODE, write_text

    p = write_text(tmp_path / "a.txt", "x")
    assert stat.S_IMODE(os.stat(p).st_mode) == FILE_MODE == 0o666 & ~_umask()


def _umask():
    import os

    m = os.umask(0)
    os.umask(m)
    return m
