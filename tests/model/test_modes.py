"""Small oscillations: matrices from the model, closed forms, modes, and the nonlinear check."""

import numpy as np
import pytest
import sympy as sp

from gantrylab import CraneParams, simulate
from gantrylab.model.crane import SYMBOLS, crane_coefficients, crane_system
from gantrylab.model.modes import (
    closed_form_omega,
    limit_cases,
    measure_frequencies,
    mode_initial_state,
    mode_motion,
    normal_coordinates,
    normal_modes,
    small_oscillation_matrices,
    symbolic_modes,
)

s = SYMBOLS


def random_params(rng, n=20):
    for _ in range(n):
        l = rng.uniform(0.05, 3.0)
        yield CraneParams(
            M=rng.uniform(0.05, 5),
            m1=rng.uniform(0.01, 3),
            m2=rng.uniform(0, 2),
            l=l,
            r=rng.uniform(0, 0.9) * l,
            g=9.81,
            K=rng.uniform(0.1, 500),
            b1=0.0,
            b2=0.0,
        )


def test_matrices_from_the_model():
    Tm, Um = small_oscillation_matrices(crane_system())
    c = crane_coefficients(crane_system())
    l, g, K = s["l"], s["g"], s["K"]
    assert sp.simplify(Tm - sp.Matrix([[c["J"], c["B"] * l], [c["B"] * l, c["C"]]])) == sp.zeros(2, 2)
    assert sp.simplify(Um - sp.Matrix([[c["B"] * g * l, 0], [0, K]])) == sp.zeros(2, 2)


def test_secular_roots_solve_the_determinant():
    sm = symbolic_modes()
    for w2 in sm.omega_squared:
        A = sm.U - w2 * sm.T
        assert A.shape == (2, 2)
        # the 2 x 2 determinant written out: Matrix.det's fraction-free elimination costs seconds a root here
        assert sp.simplify(A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]) == 0


def test_orthonormality_and_closed_forms(paper):
    rng = np.random.default_rng(4)
    worst = [0.0, 0.0, 0.0]
    for p in [paper, *random_params(rng)]:
        m = normal_modes(p)
        e1, e2 = m.orthogonality_errors()
        closed = closed_form_omega(p)
        worst = [
            max(worst[0], e1),
            max(worst[1], e2 / np.max(m.omega**2)),
            max(worst[2], np.max(np.abs(closed - m.omega) / m.omega)),
        ]
        assert np.all(np.diff(m.omega) > 0)
    assert worst[0] < 1e-12 and worst[1] < 1e-12 and worst[2] < 1e-12


def test_paper_frequencies(paper):
    m = normal_modes(paper)
    np.testing.assert_allclose(m.omega, [6.884735953800, 13.882035011900], rtol=1e-10)
    assert m.frequency_hz == pytest.approx(m.omega / (2 * np.pi))
    assert m.period_s == pytest.approx(2 * np.pi / m.omega)
    # mode 1: cart and pendulum in phase; mode 2: anti-phase
    assert m.A[1, 0] > 0 > m.A[1, 1] and np.all(m.A[0] > 0)


def test_order_does_not_depend_on_solver_order(paper, monkeypatch):
    """Reversing the order in which the eigenproblem returns the modes changes nothing."""
    import scipy.linalg

    import gantrylab.model.modes as mm

    ref = normal_modes(paper)
    real = scipy.linalg.eigh

    def reversed_eigh(a, b):
        w, v = real(a, b)
        return w[::-1], v[:, ::-1]

    monkeypatch.setattr(mm.scipy.linalg, "eigh", reversed_eigh)
    try:
        got = normal_modes(paper)
    except AssertionError:  # pragma: no cover
        raise
    np.testing.assert_allclose(got.omega, ref.omega, rtol=1e-15)
    np.testing.assert_allclose(got.A, ref.A, rtol=1e-14)


def _num(expr, p):
    return float(sp.N(expr.xreplace({SYMBOLS[k]: v for k, v in p.as_dict().items()}), 30))


@pytest.mark.parametrize("case", ["K,M->0", "M->oo", "m2,m1->0"])
def test_limit_cases_equal_textbook(case, paper):
    c = limit_cases()[case]
    rng = np.random.default_rng(5)
    for p in [paper, *random_params(rng, 8)]:
        ours = sorted(_num(w, p) for w in c["omega_squared"])
        book = sorted(_num(w, p) for w in c["textbook"])
        for a, b in zip(ours, book):
            assert abs(a - b) <= 1e-12 * max(abs(b), 1.0)


def test_limit_symbolic_forms():
    lc = limit_cases()
    # K, M -> 0: one zero root; fixed pivot: B g l / J
    assert sp.simplify(lc["K,M->0"]["omega_squared"][0]) == 0
    assert sp.simplify(lc["M->oo"]["omega_squared"][1] - lc["M->oo"]["textbook"][1]) == 0
    assert sp.simplify(lc["K,M->0"]["omega_squared"][1] - lc["K,M->0"]["textbook"][1]) == 0


def test_normal_coordinates_diagonalise(paper):
    m = normal_modes(paper)
    # a pure mode motion has a single nonzero normal coordinate, for all t
    t = np.linspace(0, 2, 50)
    for k in range(2):
        xi = normal_coordinates(m, mode_motion(m, k, t, amplitude=0.3))
        np.testing.assert_allclose(xi[k], 0.3 * np.cos(m.omega[k] * t), atol=1e-15)
        assert np.max(np.abs(xi[1 - k])) < 1e-15


@pytest.mark.parametrize("k", [0, 1])
def test_nonlinear_single_mode_run(paper, free_model, k):
    """Start on mode k at 1e-3 rad: the frequency matches within 1e-5, the other mode stays ~0."""
    m = normal_modes(paper)
    z0 = mode_initial_state(free_model, m, k, 1e-3)
    res = simulate(free_model, (0.0, 30.0), z0, dt=1e-3, rtol=1e-12, atol=1e-15)
    meas = measure_frequencies(m, res)
    assert meas["relative_error"][k] < 1e-5
    assert meas["crossings"][k] > 25
    assert meas["xi_max"][1 - k] / meas["xi_max"][k] < 1e-5


def test_nonlinear_mixed_run_spectrum(paper, free_model):
    """A small-amplitude start on both modes: each normal coordinate oscillates at its own omega."""
    m = normal_modes(paper)
    res = simulate(free_model, (0.0, 30.0), free_model.state(x=1e-4), dt=1e-3, rtol=1e-12, atol=1e-15)
    meas = measure_frequencies(m, res)
    assert max(meas["relative_error"]) < 1e-5
    # and the FFT of theta peaks at both frequencies (coarser: the bin width)
    f = np.fft.rfftfreq(res.t.size, d=1e-3)
    spec = np.abs(np.fft.rfft(res["theta"] * np.hanning(res.t.size)))
    from scipy.signal import find_peaks

    idx, _ = find_peaks(spec)
    peaks = f[idx[np.argsort(spec[idx])[-2:]]]
    df = f[1]
    for fk in m.frequency_hz:  # both modes show as the two largest local maxima
        assert any(abs(pk - fk) < df for pk in peaks)


def test_mode_errors(paper, free_model):
    from gantrylab import OptionError

    with pytest.raises(OptionError, match="mode = 2 is invalid"):
        mode_initial_state(free_model, normal_modes(paper), 2, 1e-3)
    with pytest.raises(OptionError, match="too few oscillations"):
        measure_frequencies(normal_modes(paper), simulate(free_model, (0.0, 0.2), free_model.state(x=1e-4), dt=1e-3))


def test_no_spring_gives_zero_frequency(paper):
    m = normal_modes(paper.replace(K=0.0))
    assert m.omega[0] == 0.0 and m.omega[1] > 0
