r"""Small oscillations about the hanging equilibrium: matrices, frequencies, normal modes.

For small :math:`\eta = (\theta, x)` about :math:`\eta = 0` the energies are
quadratic forms :math:`T = \tfrac12\dot\eta^T\mathbf{T}\dot\eta`,
:math:`U = \tfrac12\eta^T\mathbf{U}\eta`.  Both matrices are read off the
symbolic model (Hessians of its kinetic energy in the velocities and of its
potential energy in the coordinates, at the equilibrium), never typed.  The
natural frequencies solve the secular equation
:math:`\det(\mathbf{U} - \omega^2\mathbf{T}) = 0`; the modal matrix
:math:`A` satisfies :math:`A^T\mathbf{T}A = I`, :math:`A^T\mathbf{U}A =
\mathrm{diag}(\omega^2)`, and the normal coordinates are
:math:`\xi = A^T\mathbf{T}\eta`.  Modes are ordered by frequency, lowest first.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import scipy.linalg
import sympy as sp
from scipy.interpolate import CubicSpline

from gantrylab import _checks
from gantrylab.errors import OptionError
from gantrylab.model.crane import SYMBOLS, crane_coefficients, crane_system
from gantrylab.model.lagrange import LagrangianSystem
from gantrylab.model.numeric import NumericModel
from gantrylab.params import CraneParams

__all__ = [
    "SymbolicModes",
    "Modes",
    "symbolic_modes",
    "small_oscillation_matrices",
    "normal_modes",
    "normal_coordinates",
    "frequency_difference",
    "mode_motion",
    "mode_initial_state",
    "measure_frequencies",
    "limit_cases",
]

#: The symbol for omega**2 in the secular equation.
LAM = sp.Symbol("lambda", positive=True)


def small_oscillation_matrices(system: LagrangianSystem) -> tuple[sp.Matrix, sp.Matrix]:
    r"""The matrices :math:`\mathbf{T}` and :math:`\mathbf{U}` at :math:`q = 0`, symbolically.

    Parameters
    ----------
    system : LagrangianSystem
        A system whose equilibrium is at ``q = 0`` (the hanging crane).

    Returns
    -------
    (sympy.Matrix, sympy.Matrix)
        :math:`\mathbf{T}_{ij} = \partial^2 T/\partial\dot q_i\partial\dot q_j` and
        :math:`\mathbf{U}_{ij} = \partial^2 U/\partial q_i\partial q_j` at rest at ``q = 0``.

    Raises
    ------
    OptionError
        If ``q = 0`` is not an equilibrium (the gradient of U does not vanish there).
    """
    T = system.to_plain(system.T)
    U = system.to_plain(system.U)
    q = sp.Matrix(system.plain_symbols["q"])
    qd = sp.Matrix(system.plain_symbols["qd"])
    at_rest = {s: 0 for s in list(q) + list(qd)}
    grad = sp.Matrix([U]).jacobian(q).xreplace(at_rest)
    if any(sp.simplify(g) != 0 for g in grad):
        raise OptionError("q = 0 is not an equilibrium of this system")
    Tm = sp.hessian(T, qd).xreplace(at_rest).applyfunc(sp.simplify)
    Um = sp.hessian(U, q).xreplace(at_rest).applyfunc(sp.simplify)
    return Tm, Um


@dataclass(frozen=True)
class SymbolicModes:
    r"""The small-oscillation problem in closed form.

    Attributes
    ----------
    T, U : sympy.Matrix
        Kinetic and potential matrices at the equilibrium.
    secular : sympy.Expr
        :math:`\det(\mathbf{U} - \lambda\mathbf{T})` as a polynomial in :math:`\lambda = \omega^2`.
    omega_squared : tuple of sympy.Expr
        The two roots :math:`\omega_1^2 \le \omega_2^2` (lowest first).
    """

    T: sp.Matrix
    U: sp.Matrix
    secular: sp.Expr
    omega_squared: tuple[sp.Expr, sp.Expr]

    def omega(self) -> tuple[sp.Expr, sp.Expr]:
        """:math:`(\\omega_1, \\omega_2)` [rad/s], lowest first."""
        return tuple(sp.sqrt(w2) for w2 in self.omega_squared)


@cache
def symbolic_modes() -> SymbolicModes:
    """Closed forms of the crane's natural frequencies (spring on), from the secular equation.

    The secular equation is solved with :func:`sympy.solve`; the two roots are
    ordered so that the first is the lower frequency for every positive parameter set
    (the discriminant term is subtracted in the first).
    """
    system = crane_system(spring=True)
    Tm, Um = small_oscillation_matrices(system)
    secular = sp.expand((Um - LAM * Tm).det())
    roots = sp.solve(secular, LAM)
    if len(roots) != 2:  # pragma: no cover - the crane always has two roots
        raise RuntimeError(f"expected two roots of the secular equation, got {roots}")
    # order: evaluate at a generic positive point (the order is the same for all
    # positive parameters since the discriminant is positive)
    probe = {s: sp.Rational(k + 2, 3) for k, s in enumerate(SYMBOLS.values())}
    roots = sorted(roots, key=lambda r: float(r.xreplace(probe)))
    return SymbolicModes(T=Tm, U=Um, secular=secular, omega_squared=(roots[0], roots[1]))


@dataclass(frozen=True)
class Modes:
    r"""Natural frequencies and normal modes of one parameter set (numeric).

    Attributes
    ----------
    omega : ndarray, shape (2,)
        Natural angular frequencies [rad/s], ascending.
    T, U : ndarray, shape (2, 2)
        Kinetic and potential matrices, coordinates :math:`\eta = (\theta, x)`.
    A : ndarray, shape (2, 2)
        Modal matrix, columns :math:`a_k` with :math:`A^T\mathbf{T}A = I`;
        sign fixed so that the theta component of each column is positive.
    coordinates : tuple of str
        ``("theta", "x")``.
    """

    omega: np.ndarray
    T: np.ndarray
    U: np.ndarray
    A: np.ndarray
    coordinates: tuple[str, ...] = ("theta", "x")

    @property
    def frequency_hz(self) -> np.ndarray:
        """Natural frequencies [Hz]."""
        return self.omega / (2 * np.pi)

    @property
    def period_s(self) -> np.ndarray:
        """Natural periods [s] (inf for a zero frequency)."""
        with np.errstate(divide="ignore"):
            return 2 * np.pi / self.omega

    @property
    def mode_shapes(self) -> np.ndarray:
        """Columns of A scaled so that each mode's largest component has magnitude 1."""
        A = self.A
        return A / np.abs(A).max(axis=0, keepdims=True) * np.sign(A[np.abs(A).argmax(axis=0), np.arange(A.shape[1])])

    def orthogonality_errors(self) -> tuple[float, float]:
        """``max|A^T T A - I|`` and ``max|A^T U A - diag(omega^2)|``."""
        A = self.A
        e1 = np.abs(A.T @ self.T @ A - np.eye(len(self.omega))).max()
        e2 = np.abs(A.T @ self.U @ A - np.diag(self.omega**2)).max()
        return float(e1), float(e2)

    def as_dict(self) -> dict:
        """JSON-ready summary; the period of a zero frequency is ``inf``, with ``period_note`` saying why."""
        zero = [k + 1 for k, w in enumerate(self.omega) if w == 0.0]
        note = (
            {"period_note": f"mode {', '.join(map(str, zero))}: zero frequency (a free translation), no period"}
            if zero
            else {}
        )
        return {
            "coordinates": list(self.coordinates),
            "omega_rad_s": self.omega.tolist(),
            "frequency_hz": self.frequency_hz.tolist(),
            "period_s": self.period_s.tolist(),
            **note,
            "mode_shapes": self.mode_shapes.T.tolist(),
            "modal_matrix": self.A.tolist(),
            "T": self.T.tolist(),
            "U": self.U.tolist(),
        }


def normal_modes(params: CraneParams) -> Modes:
    r"""Natural frequencies and mass-normalised modes, from the generalised eigenproblem.

    Solves :math:`\mathbf{U}a = \omega^2\mathbf{T}a` with
    :func:`scipy.linalg.eigh` (symmetric-definite), which returns the
    eigenvalues ascending and :math:`a_k^T\mathbf{T}a_k = 1`.

    Parameters
    ----------
    params : CraneParams
        Parameter values (the spring is included: K = 0 gives a zero frequency).

    Returns
    -------
    Modes
    """
    sm = symbolic_modes()
    values = {SYMBOLS[k]: v for k, v in params.as_dict().items()}
    T = np.array(sm.T.xreplace(values), dtype=float)
    U = np.array(sm.U.xreplace(values), dtype=float)
    lam, A = scipy.linalg.eigh(U, T)
    order = np.argsort(lam, kind="stable")  # by frequency, whatever order the solver returns
    lam, A = lam[order], A[:, order]
    lam = np.clip(lam, 0.0, None)  # K = 0: a rigid-body mode, roundoff may give -1e-17
    A = A * np.where(A[0] < 0, -1.0, 1.0)  # deterministic sign: theta component > 0
    return Modes(omega=np.sqrt(lam), T=T, U=U, A=A)


def closed_form_omega(params: CraneParams) -> np.ndarray:
    """The closed forms of :func:`symbolic_modes` evaluated at ``params`` [rad/s]."""
    values = {SYMBOLS[k]: sp.Float(v, 30) for k, v in params.as_dict().items()}
    return np.array([float(sp.sqrt(w2.xreplace(values)).evalf(30)) for w2 in symbolic_modes().omega_squared])


#: A frequency below this fraction of the highest is not resolved by the eigenproblem
#: (its omega**2 is below 1e-12 of the largest, a few thousand round-offs of it).
UNRESOLVED = 1e-6


def frequency_difference(omega_a, omega_b) -> tuple[float, list[int]]:
    """The largest relative difference between two sets of frequencies, mode by mode.

    A mode whose frequency is below :data:`UNRESOLVED` times the highest in both sets
    (``K = 0``: the cart's free translation, a zero frequency) has no relative
    difference to speak of: both are zero to round-off.  It is left out and listed.

    Parameters
    ----------
    omega_a, omega_b : array_like, shape (n,)
        Frequencies of the same modes [rad/s], e.g. closed forms and the eigenproblem's.

    Returns
    -------
    max_rel : float
        ``max |a_k - b_k| / b_k`` over the resolved modes (0.0 if there are none).
    unresolved : list of int
        The modes left out, numbered from 1.

    Examples
    --------
    >>> frequency_difference([2e-15, 7.0], [0.0, 7.0])
    (0.0, [1])
    """
    a = np.asarray(omega_a, dtype=float)
    b = np.asarray(omega_b, dtype=float)
    top = max(float(np.max(np.abs(a))), float(np.max(np.abs(b))))
    low = np.maximum(np.abs(a), np.abs(b)) <= UNRESOLVED * top
    rel = np.abs(a - b)[~low] / np.abs(b)[~low]
    return (float(np.max(rel)) if rel.size else 0.0), [int(k) + 1 for k in np.flatnonzero(low)]


def normal_coordinates(modes: Modes, eta) -> np.ndarray:
    r""":math:`\xi = A^T\mathbf{T}\eta` for coordinates ``eta`` of shape ``(2, ...)``."""
    eta = np.asarray(eta, dtype=float)
    return np.tensordot(modes.A.T @ modes.T, eta, axes=1)


def mode_initial_state(model: NumericModel, modes: Modes, k: int, theta_amplitude: float) -> np.ndarray:
    """A state at rest on mode ``k`` (0 = lowest) with the given theta amplitude [rad].

    Parameters
    ----------
    model : NumericModel
        The crane (for the state layout).
    modes : Modes
        From :func:`normal_modes`.
    k : int
        Mode index, 0 or 1, lowest frequency first.
    theta_amplitude : float
        Initial angle [rad]; x follows the mode shape.
    """
    k = _checks.integer("mode", k, 0, 1, allowed="0 (lowest) or 1")
    a = modes.A[:, k]
    eta = a * (theta_amplitude / a[0])
    return model.state(theta=eta[0], x=eta[1])


def mode_motion(modes: Modes, k: int, t, amplitude: float = 1.0, phase: float = 0.0) -> np.ndarray:
    r"""Motion of mode ``k`` alone: :math:`\eta(t) = c\,a_k\cos(\omega_k t + \varphi)`.

    Parameters
    ----------
    modes : Modes
        From :func:`normal_modes`.
    k : int
        Mode index (0 = lowest).
    t : array_like
        Times [s].
    amplitude : float
        Amplitude ``c`` of the normal coordinate.
    phase : float
        Phase [rad].

    Returns
    -------
    ndarray, shape (2, len(t))
        ``(theta(t), x(t))``.
    """
    t = np.asarray(t, dtype=float)
    return amplitude * np.outer(modes.A[:, k], np.cos(modes.omega[k] * t + phase))


def _period_from_crossings(t: np.ndarray, y: np.ndarray) -> tuple[float, int]:
    spline = CubicSpline(t, y)
    roots = spline.roots(extrapolate=False)
    slope = spline(roots, 1)
    up = roots[slope > 0]
    if up.size < 3:
        raise OptionError("too few oscillations to measure a period; simulate longer")
    n = np.arange(up.size)
    period = np.polyfit(n, up, 1)[0]
    return float(period), int(up.size)


def measure_frequencies(modes: Modes, result) -> dict:
    r"""Measure the frequency of each normal coordinate of a simulated free response.

    Method: project the response on the normal coordinates
    (:math:`\xi = A^T\mathbf{T}\eta`); in each :math:`\xi_k` find the upward
    zero crossings (roots of a cubic spline through the samples), and take the
    period as the least-squares slope of crossing time against crossing index.
    At small amplitude each :math:`\xi_k` is a sinusoid at :math:`\omega_k`.

    Parameters
    ----------
    modes : Modes
        From :func:`normal_modes`.
    result : SimResult
        A free response (signals ``theta`` and ``x``).

    Returns
    -------
    dict
        ``omega_measured`` (rad/s), ``relative_error`` against ``modes.omega``,
        ``crossings`` used, ``xi_max`` (max ``|xi_k|``).
    """
    eta = np.array([result["theta"], result["x"]])
    xi = normal_coordinates(modes, eta)
    measured, crossings = [], []
    for k in range(xi.shape[0]):
        period, n = _period_from_crossings(result.t, xi[k])
        measured.append(2 * np.pi / period)
        crossings.append(n)
    measured = np.array(measured)
    return {
        "omega_measured": measured.tolist(),
        "relative_error": (np.abs(measured - modes.omega) / modes.omega).tolist(),
        "crossings": crossings,
        "xi_max": np.abs(xi).max(axis=1).tolist(),
    }


@cache
def limit_cases() -> dict[str, dict]:
    r"""Limits of the closed-form frequencies, with the textbook forms they must equal.

    Returns
    -------
    dict
        For each case, ``"omega_squared"`` (our two roots in the limit, lowest
        first, as sympy expressions), ``"textbook"`` (the expected expressions)
        and ``"description"``.

    Notes
    -----
    - ``K, M -> 0`` (the paper's "pendulum alone"): the cart is massless and
      free, so one root is 0 (free translation) and the other is the pendulum
      swinging about its own centre of mass,
      :math:`\omega^2 = m g d / I_G` with :math:`m = m_1 + m_2`,
      :math:`d = B l / m`, :math:`I_G = J - m d^2`.
    - ``m1, m2 -> 0`` (masses of the pendulum to zero, ``m2`` first): the cart
      on its spring, :math:`\omega^2 = K/M`, and the sphere as a compound
      pendulum, :math:`g l / (l^2 + \tfrac25 r^2)`.
    - ``M -> oo`` (an immovable cart): 0, and the compound pendulum about a
      fixed pivot, :math:`\omega^2 = B g l / J`.
    """
    s = SYMBOLS
    M, m1, m2, l, r, g, K = (s[n] for n in ("M", "m1", "m2", "l", "r", "g", "K"))
    c = crane_coefficients(crane_system())
    J, B = c["J"], c["B"]
    w2 = symbolic_modes().omega_squared

    def lim(expr, *pairs):
        for sym, val in pairs:
            expr = sp.limit(expr, sym, val)
        # sqrt of a perfect square: factor the radicand so sympy can take the root
        expr = expr.replace(
            lambda e: isinstance(e, sp.Pow) and e.exp == sp.Rational(1, 2), lambda e: sp.sqrt(sp.factor(e.base))
        )
        return sp.simplify(expr)

    m = m1 + m2
    d = B * l / m
    cases = {
        "K,M->0": {
            "description": "spring and cart mass to zero: a free, massless pivot",
            "omega_squared": tuple(lim(w, (K, 0), (M, 0)) for w in w2),
            "textbook": (sp.Integer(0), sp.simplify(m * g * d / (J - m * d**2))),
        },
        "m2,m1->0": {
            "description": "pendulum masses to zero: the cart on its spring, and the compound pendulum",
            "omega_squared": None,
            "textbook": None,
        },
        "M->oo": {
            "description": "an immovable cart: the compound pendulum about a fixed pivot",
            "omega_squared": tuple(lim(w, (M, sp.oo)) for w in w2),
            "textbook": (sp.Integer(0), sp.simplify(B * g * l / J)),
        },
    }
    pair = [lim(w, (m2, 0), (m1, 0)) for w in w2]
    spring_mass, pendulum = K / M, g * l / (l**2 + sp.Rational(2, 5) * r**2)
    # which root tends to which depends on the sign of K/M - g l/(l^2 + 2r^2/5): both orders
    # are the same set; report ours in the order that matches
    cases["m2,m1->0"]["omega_squared"] = tuple(pair)
    cases["m2,m1->0"]["textbook"] = (sp.Min(spring_mass, pendulum), sp.Max(spring_mass, pendulum))
    return cases
