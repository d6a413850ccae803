"""Figures of the normal modes: mode shapes drawn on the crane, modal decomposition."""

from __future__ import annotations

import re

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

__all__ = ["draw_crane", "mode_shapes_plot", "modal_decomposition_plot"]


def draw_crane(ax, params, theta: float, x: float, color="C0", alpha=1.0, lw=2.0, cart_size=(0.08, 0.035)) -> None:
    """Draw the cart, rod and sphere at ``(theta, x)`` on an axis (metres, y up, pivot at y = 0)."""
    w, h = cart_size
    ax.add_patch(Rectangle((x - w / 2, -h / 4), w, h, fc=color, ec="k", alpha=0.35 * alpha, lw=1))
    tip = np.array([x + params.l * np.sin(theta), -params.l * np.cos(theta)])
    ax.plot([x, tip[0]], [0.0, tip[1]], color=color, lw=lw, alpha=alpha, solid_capstyle="round")
    ax.add_patch(Circle(tuple(tip), params.r, fc=color, ec="k", alpha=0.8 * alpha, lw=0.8))
    ax.plot([x], [0.0], "o", color="k", ms=3, alpha=alpha)


def _unit_tex(unit: str) -> str:
    """``kg^-1/2 m^-1`` -> mathtext with the exponents raised."""
    return re.sub(r"\^(\S+)", lambda m: f"$^{{{m.group(1)}}}$", unit)


def mode_shapes_plot(
    modes, params, theta_amplitude: float = 0.35, *, shape_units: tuple[str, str] = ("kg^-1/2 m^-1", "kg^-1/2")
) -> Figure:
    r"""Both mode shapes drawn on the crane at their two extremes (amplitude exaggerated).

    Each panel gives the mass-normalised shape :math:`a_k` (:math:`a_k^T\mathbf{T}a_k = 1`, so its
    components are not an angle and a length: :math:`\eta = A\xi` with :math:`\xi` in kg^1/2 m)
    and the ratio x/θ [m/rad], which is what the drawing shows.

    Parameters
    ----------
    modes : Modes
        From :func:`gantrylab.model.modes.normal_modes`.
    params : CraneParams
        For the geometry.
    theta_amplitude : float
        Angle of the drawn extremes [rad] (the motion is linear; the scale is arbitrary).
    shape_units : (str, str)
        Units of the θ and x components of the mass-normalised shapes, as written.
    """
    fig = Figure(figsize=(10, 5.6), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for k, ax in enumerate(axes):
        a = modes.A[:, k]
        ratio = a[1] / a[0]
        span = max(0.12, abs(ratio) * theta_amplitude + params.l * np.sin(theta_amplitude) + 0.06)
        ax.axhline(0.0, color="0.3", lw=3, zorder=0)
        draw_crane(ax, params, 0.0, 0.0, color="0.6", alpha=0.6, lw=1.5)
        for sign, color in ((1, "C0"), (-1, "C3")):
            th = sign * theta_amplitude
            draw_crane(ax, params, th, ratio * th, color=color)
        phase = "in phase" if ratio > 0 else "in anti-phase"
        ax.set_title(
            f"mode {k + 1}: $\\omega_{k + 1}$ = {modes.omega[k]:.4f} rad/s, "
            f"f = {modes.frequency_hz[k]:.4f} Hz, T = {modes.period_s[k]:.4f} s",
            fontsize=10,
        )
        ax.text(
            0.0,
            -0.16,
            f"mass-normalised shape $a_{k + 1}$ ($a^T\\mathbf{{T}}a = 1$):\n"
            f"$a_\\theta$ = {a[0]:.4g} {_unit_tex(shape_units[0])}, $a_x$ = {a[1]:.4g} "
            f"{_unit_tex(shape_units[1])}\n"
            f"x/$\\theta$ = {ratio:+.5f} m/rad: cart and pendulum {phase}\n"
            f"drawn at $\\theta$ = $\\pm${theta_amplitude:g} rad (blue/red), rest in grey",
            transform=ax.transAxes,
            fontsize=8,
            va="top",
        )
        ax.set_xlim(-span, span)
        ax.set_ylim(-params.l - 0.1, 0.06)
        ax.set_aspect("equal")
        ax.set_xlabel("horizontal position [m]")
        ax.grid(True, alpha=0.2)
    axes[0].set_ylabel("height [m]")
    fig.suptitle("Normal modes of the crane (small oscillations about the hanging equilibrium)")
    return fig


def modal_decomposition_plot(runs, modes, t_max: float | None = None, *, xi_unit: str = "kg^1/2 m") -> Figure:
    r"""Free responses and their normal coordinates :math:`\xi = A^T T \eta`.

    Parameters
    ----------
    runs : sequence of (str, SimResult)
        Titled free responses, one column each.
    modes : Modes
        For the projection.
    t_max : float, optional
        Right end of the time axis [s].
    xi_unit : str, default "kg^1/2 m"
        Unit of the normal coordinates, as written.
    """
    from gantrylab.model.modes import normal_coordinates

    fig = Figure(figsize=(5.2 * len(runs), 7.5), layout="constrained")
    axes = fig.subplots(3, len(runs), sharex=True, squeeze=False)
    for j, (title, res) in enumerate(runs):
        eta = np.array([res["theta"], res["x"]])
        xi = normal_coordinates(modes, eta)
        ax = axes[0, j]
        ax.plot(res.t, res["theta"], color="C0", lw=1)
        ax.set_ylabel(r"$\theta$ [rad]", color="C0")
        ax2 = ax.twinx()
        ax2.plot(res.t, res["x"], color="C1", lw=1)
        ax2.set_ylabel(r"$x$ [m]", color="C1")
        ax.set_title(title, fontsize=10)
        for k in range(2):
            a = axes[k + 1, j]
            a.plot(res.t, xi[k], color=f"C{k + 2}", lw=1)
            a.set_ylabel(rf"$\xi_{k + 1}$ [{_unit_tex(xi_unit)}]")
            a.set_title(rf"mode {k + 1}, $\omega_{k + 1}$ = {modes.omega[k]:.3f} rad/s", loc="right", fontsize=8)
            a.grid(True, alpha=0.3)
        axes[-1, j].set_xlabel("t [s]")
        axes[-1, j].set_xlim(res.t[0], t_max if t_max is not None else res.t[-1])
        ax.grid(True, alpha=0.3)
    fig.suptitle(r"Modal decomposition of free responses: $\xi = A^T\mathbf{T}\eta$, $\eta = (\theta, x)$")
    return fig
