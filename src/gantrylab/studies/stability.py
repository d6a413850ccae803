r"""The paper's closed loop as named blocks, and its stability.

The plant is linearised about the hanging equilibrium by
:func:`gantrylab.model.linearize.linearize`.  The closed loop of the paper's
structure is assembled from named blocks with python-control's
:func:`control.interconnect`:

    set point (x*, x*', theta*, theta*') → summing junctions → PID_x, PID_theta → Σ → F → plant → feedback

Structural fact of this structure: two integrators fed by two errors, but one
input F.  Only the combination :math:`w = k_{i,x} I_x + k_{i,\theta} I_\theta`
reaches the force; the orthogonal combination
:math:`v = k_{i,\theta} I_x - k_{i,x} I_\theta` integrates the errors and
feeds nothing back.  The closed-loop matrix therefore has an eigenvalue at
exactly zero (whatever the gains), and the equilibria form a line: at rest
:math:`x = x^*` (the x integrator forces zero error) but only :math:`w` is
determined.  Stability is judged on the remaining, physical modes, by removing
:math:`v` with this exact change of coordinates.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from gantrylab.control.law import TwoLoopGains
from gantrylab.control.pid import PID
from gantrylab.errors import OptionError
from gantrylab.model.linearize import STATE_NAMES, linearize
from gantrylab.model.numeric import NumericModel

__all__ = ["pid_block", "closed_loop_system", "StabilityReport", "stability"]


def pid_block(pid: PID, name: str, err: str, out: str):
    """A PID (without limits) as a linear block with inputs ``(e, e_dot)`` and output ``out``."""
    import control as ct

    kp, ki, kd, Tf = pid.kp, pid.ki, pid.kd, pid.Tf
    if Tf is None:
        A = np.zeros((1, 1))
        B = np.array([[1.0, 0.0]])
        C = np.array([[ki]])
        D = np.array([[kp, kd]])
        states = ["int"]
    else:
        A = np.array([[0.0, 0.0], [0.0, -1.0 / Tf]])
        B = np.array([[1.0, 0.0], [1.0 / Tf, 0.0]])
        C = np.array([[ki, -kd / Tf]])
        D = np.array([[kp + kd / Tf, 0.0]])
        states = ["int", "filt"]
    return ct.ss(A, B, C, D, inputs=[err, f"{err}_dot"], outputs=[out], states=states, name=name)


def closed_loop_system(model: NumericModel, gains: TwoLoopGains):
    """The linear closed loop assembled from named blocks with :func:`control.interconnect`.

    Returns
    -------
    control.InterconnectedSystem (linear)
        Inputs ``x_ref, x_ref_dot, theta_ref, theta_ref_dot``; outputs the
        plant states and ``F``.  States: plant, then PID_x, then PID_theta.
    """
    import control as ct

    plant = linearize(model)
    px = pid_block(gains.x, "pid_x", "e_x", "F_x")
    pth = pid_block(gains.theta, "pid_theta", "e_theta", "F_theta")
    sums = [
        ct.summing_junction(["x_ref", "-x"], "e_x", name="sum_e_x"),
        ct.summing_junction(["x_ref_dot", "-x_dot"], "e_x_dot", name="sum_e_x_dot"),
        ct.summing_junction(["theta_ref", "-theta"], "e_theta", name="sum_e_theta"),
        ct.summing_junction(["theta_ref_dot", "-theta_dot"], "e_theta_dot", name="sum_e_theta_dot"),
        ct.summing_junction(["F_x", "F_theta"], "F", name="sum_F"),
    ]
    return ct.interconnect(
        [plant, px, pth, *sums],
        name="closed_loop",
        inplist=["x_ref", "x_ref_dot", "theta_ref", "theta_ref_dot"],
        outlist=[*STATE_NAMES, "F"],
    )


@dataclass(frozen=True)
class StabilityReport:
    """Eigen-analysis of the linearised closed loop.

    Attributes
    ----------
    eigenvalues : ndarray (complex)
        All closed-loop eigenvalues (python-control's state order).
    structural : ndarray (complex)
        Eigenvalues forced by the structure (the zero of the unobserved
        integrator combination), excluded from the judgement.
    physical : ndarray (complex)
        The others, sorted by decreasing real part.
    stable : bool
        All physical eigenvalues have negative real part.
    max_real_part : float
        Largest real part among the physical eigenvalues [1/s].
    slowest : complex
        The physical eigenvalue with the largest real part.
    margins : dict
        Gain margin (factor and dB), phase margin [deg] and their
        frequencies [rad/s], loop broken at the plant input F.
    notes : tuple of str
        Plain-language statements of what the structure forces.
    """

    eigenvalues: np.ndarray
    structural: np.ndarray
    physical: np.ndarray
    stable: bool
    max_real_part: float
    slowest: complex
    margins: dict
    notes: tuple[str, ...]
    gains_name: str = ""

    @property
    def slowest_rate(self) -> float:
        """Growth (> 0) or decay (< 0) rate of the slowest mode [1/s]."""
        return float(self.slowest.real)

    @property
    def slowest_frequency(self) -> float:
        """Angular frequency of the slowest mode [rad/s] (0 if real)."""
        return float(abs(self.slowest.imag))

    def as_dict(self) -> dict:
        """JSON-ready; eigenvalues as [re, im] pairs."""
        pair = lambda arr: [[float(v.real), float(v.imag)] for v in arr]  # noqa: E731
        return {
            "gains": self.gains_name,
            "eigenvalues": pair(self.eigenvalues),
            "structural_eigenvalues": pair(self.structural),
            "physical_eigenvalues": pair(self.physical),
            "max_real_part": self.max_real_part,
            "stable": self.stable,
            "slowest_mode": {
                "rate_1_s": self.slowest_rate,
                "frequency_rad_s": self.slowest_frequency,
                "time_constant_s": (math.inf if self.slowest_rate == 0 else 1 / abs(self.slowest_rate)),
            },
            "margins": self.margins,
            "notes": list(self.notes),
        }

    def text(self) -> str:
        """A readable summary."""
        lines = [f"Closed-loop eigenvalues (linearised about the hanging equilibrium), gains '{self.gains_name}':"]
        for v in self.physical:
            lines.append(f"  {v.real:+.6f} {v.imag:+.6f}j")
        for v in self.structural:
            lines.append(f"  {v.real:+.1e} {v.imag:+.1e}j   (structural: excluded, see below)")
        verdict = "STABLE" if self.stable else "UNSTABLE"
        kind = "grows" if self.slowest_rate > 0 else "decays"
        lines.append(
            f"{verdict}: max real part of the physical modes = {self.max_real_part:+.6f} 1/s; the slowest "
            f"mode {kind} at {abs(self.slowest_rate):.6f} 1/s, frequency {self.slowest_frequency:.6f} rad/s"
        )
        m = self.margins
        f = lambda v, spec: "inf (no crossing)" if v is None else format(v, spec)  # noqa: E731
        lines.append(
            f"Loop margins at the plant input: gain margin {f(m['gain_margin'], '.4g')} "
            f"({f(m['gain_margin_db'], '.3g')} dB) at {f(m['phase_crossover_rad_s'], '.4g')} rad/s, "
            f"phase margin {f(m['phase_margin_deg'], '.4g')} deg at {f(m['gain_crossover_rad_s'], '.4g')} "
            f"rad/s; stability margin (min |1 + L|) {f(m['stability_margin'], '.3g')}"
            + ("" if self.stable else " (for an unstable loop these are crossings, not robustness)")
        )
        lines += [f"Note: {n}" for n in self.notes]
        return "\n".join(lines)


def _margins(model, gains) -> dict:
    import control as ct

    plant = linearize(model)

    # u = -K(s) y with y = (theta, theta_dot, x, x_dot): K = [kp_th + ki_th/s, kd_th, kp_x + ki_x/s, kd_x]
    # (the loop broken at F; references set to zero)
    def row(p: PID):
        s = ct.tf("s")
        prop = p.kp + (p.ki / s if p.ki else 0)
        if p.Tf is None:
            return prop, p.kd
        return prop + p.kd * s / (p.Tf * s + 1), 0.0

    pth, dth = row(gains.theta)
    px, dx = row(gains.x)
    G = ct.ss2tf(plant)
    L = pth * G[0, 0] + dth * G[1, 0] + px * G[2, 0] + dx * G[3, 0]
    L = ct.minreal(L, verbose=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _, wpc, wgc, _ = ct.stability_margins(L)
    # the stability margin min |1 + L(jw)|, on a dense log grid (python-control may not report it)
    w = np.logspace(-3, 4, 20001)
    resp = np.abs(1 + np.asarray(L(1j * w)).ravel())
    k = int(np.argmin(resp))
    sm, wms = float(resp[k]), float(w[k])
    conv = lambda v: None if v is None or not np.isfinite(v) else float(v)  # noqa: E731
    return {
        "gain_margin": conv(gm) if gm is not None else None,
        "gain_margin_db": conv(20 * np.log10(gm)) if gm and np.isfinite(gm) and gm > 0 else None,
        "phase_margin_deg": conv(pm),
        "phase_crossover_rad_s": conv(wpc),
        "gain_crossover_rad_s": conv(wgc),
        "stability_margin": conv(sm),
        "stability_margin_rad_s": conv(wms),
        "convention": "L(s) = K(s) P(s), u = -K y, loop broken at the force F",
    }


def stability(model: NumericModel, gains: TwoLoopGains) -> StabilityReport:
    r"""Eigenvalues, structural features, stability and margins of the linearised closed loop.

    Parameters
    ----------
    model : NumericModel
        The forced crane.
    gains : TwoLoopGains
        The loop gains (limits are ignored: unsaturated).  With a sampling
        period ``Ts`` the verdict is on the sampled loop: the plant discretised
        with a zero-order hold, the PID integrators stepped by forward Euler and
        the filters exactly, as :func:`gantrylab.simulate` runs them; an
        eigenvalue :math:`z` is reported as the equivalent rate
        :math:`\ln z / T_s`.

    Returns
    -------
    StabilityReport

    Raises
    ------
    OptionError
        If the closed loop cannot be analysed (e.g. gains so large the matrices overflow).
    """
    try:
        return _stability(model, gains)
    except (np.linalg.LinAlgError, ValueError, OverflowError, FloatingPointError) as exc:
        raise OptionError(f"the closed loop of gains {gains.name!r} cannot be analysed: {exc}") from None


def _rates(z: np.ndarray, Ts: float | None) -> np.ndarray:
    """Continuous eigenvalues as they are; discrete ones as ln(z)/Ts (z = 0 maps to -inf)."""
    z = np.asarray(z, dtype=complex)
    if Ts is None:
        return z
    with np.errstate(divide="ignore"):
        return np.log(z) / Ts


def _sampled_matrix(model: NumericModel, gains: TwoLoopGains, sys) -> np.ndarray:
    """One-sample map y_{k+1} = Phi y_k of the sampled loop, in the continuous loop's state order.

    The plant holds F_k over a sample (zero-order hold, exact for the linear plant); the PID
    states step as PID.step does (forward-Euler integral, exactly discretised filter).
    """
    import scipy.linalg

    Ts = float(gains.Ts)
    names = list(sys.state_labels)
    n = len(names)
    P = linearize(model)
    Ap, Bp = np.asarray(P.A), np.asarray(P.B)
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4:] = Ap, Bp
    E = scipy.linalg.expm(M * Ts)
    Ad, Bd = E[:4, :4], E[:4, 4:]
    # F = Kf y: the force as a linear function of the closed-loop state (references zero)
    Kf = np.asarray(sys.C)[4]  # the fifth output of closed_loop_system is F
    Acl = np.asarray(sys.A)
    Phi = np.zeros((n, n))
    Phi[:4, :4] = Ad
    Phi[:4, :] += Bd @ Kf[None, :]
    for i in range(4, n):
        row = Acl[i]
        if names[i].endswith("_filt"):
            # f' = (e - f)/Tf  ->  f_{k+1} = f_k + (1 - exp(-Ts/Tf)) (e_k - f_k)
            pid = gains.x if names[i].startswith("pid_x") else gains.theta
            a = 1.0 - np.exp(-Ts / pid.Tf)
            Phi[i] = a * pid.Tf * row
            Phi[i, i] += 1.0
        else:
            Phi[i] = Ts * row
            Phi[i, i] += 1.0
    return Phi


def _stability(model: NumericModel, gains: TwoLoopGains) -> StabilityReport:
    sys = closed_loop_system(model, gains)
    A = np.asarray(sys.A, dtype=float)
    if not np.all(np.isfinite(A)):
        raise ValueError("its matrices have non-finite entries")
    names = list(sys.state_labels)
    notes = []
    if gains.Ts is not None:
        A = _sampled_matrix(model, gains, sys)
        notes.append(
            f"sampled at Ts = {gains.Ts:g} s with a zero-order hold: judged on the discrete closed loop "
            "(|z| < 1); eigenvalues are reported as ln(z)/Ts"
        )
    eig_all = _rates(np.linalg.eigvals(A), gains.Ts)
    ix = names.index("pid_x_int")
    ith = names.index("pid_theta_int")
    kix, kith = gains.x.ki, gains.theta.ki
    n = A.shape[0]
    # exact change of coordinates of the integrator pair; the dropped coordinate feeds nothing back
    T = np.eye(n)
    drop = []
    if kix != 0.0 and kith != 0.0:
        T[ix, ix], T[ix, ith] = kix, kith  # w = kix I_x + kith I_th reaches F
        T[ith, ix], T[ith, ith] = kith, -kix  # v = kith I_x - kix I_th does not
        drop = [ith]
        notes.append(
            "two integrators and one input: v = ki_theta*I_x - ki_x*I_theta integrates the errors but "
            "never reaches F, so one closed-loop eigenvalue is exactly 0 for any gains; the equilibria "
            "form a line (x = x*, theta = 0, and only ki_x*I_x + ki_theta*I_theta = 0 is fixed); v drifts "
            "during transients and keeps whatever value it reached. Stability is judged on the other modes."
        )
    else:
        for idx, ki, nm in ((ix, kix, "x"), (ith, kith, "theta")):
            if ki == 0.0:
                drop.append(idx)
                notes.append(
                    f"ki_{nm} = 0: the {nm} integrator feeds nothing back; its eigenvalue 0 is "
                    "excluded from the judgement"
                )
    At = T @ A @ np.linalg.inv(T)
    keep = [i for i in range(n) if i not in drop]
    for i in drop:
        if np.abs(At[keep, i]).max() > 1e-12 * max(1.0, np.abs(At).max()):  # pragma: no cover
            raise RuntimeError("an integrator combination unexpectedly feeds back")
    physical = _rates(np.linalg.eigvals(At[np.ix_(keep, keep)]), gains.Ts)
    structural = _rates(np.array([At[i, i] for i in drop], dtype=complex), gains.Ts)
    order = np.argsort(-physical.real, kind="stable")
    physical = physical[order]
    slowest = complex(physical[0])
    scale = max(1.0, float(np.max(np.abs(physical))))
    marginal = np.abs(physical) < 1e-9 * scale
    stable = bool(np.all(physical.real < 0) and not marginal.any())
    if marginal.any():
        notes.append(
            f"{int(marginal.sum())} further eigenvalue(s) at 0 (to rounding): a line of equilibria, e.g. "
            "without the x integrator the cart can come to rest away from x*. The loop neither diverges "
            "nor returns to a unique rest: marginal, not asymptotically stable"
        )
    if np.any((physical.real > 0) & ~marginal):
        n_unst = int(np.sum((physical.real > 0) & ~marginal))
        notes.append(
            f"{n_unst} physical eigenvalue(s) in the right half-plane: the loop diverges from "
            f"any small perturbation, growing like exp({slowest.real:.4f} t)"
        )
    return StabilityReport(
        eigenvalues=eig_all,
        structural=structural,
        physical=physical,
        stable=stable,
        max_real_part=float(physical.real.max()),
        slowest=slowest,
        margins=_margins(model, gains),
        notes=tuple(notes),
        gains_name=gains.name,
    )
