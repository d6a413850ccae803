"""Figures of the forced crane and its control: references, tracking, block diagram."""

from __future__ import annotations

from matplotlib.figure import Figure
from matplotlib.patches import Circle, FancyArrowPatch, FancyBboxPatch

from gantrylab.plotting import LABELS

__all__ = ["tracking_plot", "block_diagram_plot", "eigenvalue_plot"]


def tracking_plot(result, pairs, title: str = "", note: str = "") -> Figure:
    """Signals against their references, one axis per pair.

    Parameters
    ----------
    result : SimResult
        A closed-loop run (with ``*_ref`` signals).
    pairs : sequence of (str, str or None)
        ``(signal, reference)`` names, e.g. ``[("x", "x_ref"), ("x_dot", "x_ref_dot")]``.
    title : str
        Figure title.
    note : str
        A line under the title (path options, gains).
    """
    fig = Figure(figsize=(7.5, 2.9 * len(pairs) + 0.4), layout="constrained")
    axes = fig.subplots(len(pairs), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (name, ref) in zip(axes, pairs):
        ax.plot(result.t, result[name], color="C3", lw=1.4, label="crane")
        if ref is not None:
            ax.plot(result.t, result[ref], color="k", lw=1.0, ls="--", label="reference")
        ax.set_ylabel(LABELS.get(name, f"{name} [{result.units.get(name, '')}]"))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(result.t[0], result.t[-1])
    if title:
        fig.suptitle(title + (f"\n{note}" if note else ""), fontsize=10)
    return fig


def _box(ax, xy, w, h, text, fc="#e8eef7"):
    ax.add_patch(FancyBboxPatch((xy[0] - w / 2, xy[1] - h / 2), w, h, boxstyle="round,pad=0.02",
                                fc=fc, ec="k", lw=1.2))
    ax.text(xy[0], xy[1], text, ha="center", va="center", fontsize=9)


def _arrow(ax, a, b, text="", offset=(0, 0.12), **kw):
    ax.add_patch(FancyArrowPatch(a, b, arrowstyle="-|>", mutation_scale=12, lw=1.1, color="k",
                                 shrinkA=0, shrinkB=0, **kw))
    if text:
        ax.text((a[0] + b[0]) / 2 + offset[0], (a[1] + b[1]) / 2 + offset[1], text, ha="center",
                va="bottom", fontsize=8)


def _sum(ax, xy, r=0.18, signs=("+", "-")):
    ax.add_patch(Circle(xy, r, fc="white", ec="k", lw=1.1))
    ax.text(xy[0], xy[1], "Σ", ha="center", va="center", fontsize=10)
    ax.text(xy[0] - r - 0.05, xy[1] + 0.12, signs[0], fontsize=8, ha="right")
    ax.text(xy[0] + 0.03, xy[1] - r - 0.05, signs[1], fontsize=9, va="top")


def block_diagram_plot(gains=None) -> Figure:
    """The closed loop as named blocks (the paper's Figure 11), as built by the stability analysis."""
    fig = Figure(figsize=(11, 4.6), layout="constrained")
    ax = fig.add_subplot()
    ax.set_xlim(0, 11)
    ax.set_ylim(0, 4.6)
    ax.axis("off")
    _box(ax, (1.1, 2.7), 1.9, 1.5,
         "Set point\n(Consigna)\n$x^*$: tanh path\n$\\theta^*$: pendulum eq.\ndriven by $\\ddot x^*$",
         fc="#f4efe1")
    gx = gains.x.describe() if gains is not None else ""
    gth = gains.theta.describe() if gains is not None else ""
    _sum(ax, (3.0, 3.5))
    _sum(ax, (3.0, 1.9))
    _box(ax, (4.75, 3.5), 2.2, 0.8, "PID$_x$\n" + gx.replace(", ", ", ", 2), fc="#e3f1e3")
    _box(ax, (4.75, 1.9), 2.2, 0.8, "PID$_\\theta$\n" + gth, fc="#e3f1e3")
    ax.add_patch(Circle((6.6, 2.7), 0.18, fc="white", ec="k"))
    ax.text(6.6, 2.7, "Σ", ha="center", va="center", fontsize=10)
    _box(ax, (8.4, 2.7), 1.8, 1.2, "Plant (Planta)\ncart + pendulum\n$M(q)\\ddot q = f(q,\\dot q,F)$", fc="#f7e3e3")
    _arrow(ax, (2.05, 3.2), (2.82, 3.5), "$x^*, \\dot x^*$", offset=(-0.1, 0.08))
    _arrow(ax, (2.05, 2.2), (2.82, 1.9), "$\\theta^*, \\dot\\theta^*$", offset=(-0.1, -0.32))
    _arrow(ax, (3.18, 3.5), (3.65, 3.5), "$e_x$", offset=(0, 0.05))
    _arrow(ax, (3.18, 1.9), (3.65, 1.9), "$e_\\theta$", offset=(0, 0.05))
    _arrow(ax, (5.85, 3.5), (6.47, 2.83), "$F_x$", offset=(0.15, 0.05))
    _arrow(ax, (5.85, 1.9), (6.47, 2.57), "$F_\\theta$", offset=(0.15, -0.3))
    _arrow(ax, (6.78, 2.7), (7.5, 2.7), "$F$", offset=(0, 0.05))
    # feedback paths
    ax.plot([9.3, 10.3, 10.3, 3.0, 3.0], [3.0, 3.0, 4.35, 4.35, 3.68], color="k", lw=1.1)
    _arrow(ax, (3.0, 3.9), (3.0, 3.68))
    ax.text(6.6, 4.42, "$x, \\dot x$ (measured)", ha="center", fontsize=8)
    ax.plot([9.3, 10.3, 10.3, 3.0, 3.0], [2.4, 2.4, 0.55, 0.55, 1.72], color="k", lw=1.1)
    _arrow(ax, (3.0, 1.2), (3.0, 1.72))
    ax.text(6.6, 0.62, "$\\theta, \\dot\\theta$ (measured)", ha="center", fontsize=8)
    ax.text(5.5, 0.1, "errors = set point - measurement; derivative terms act on $\\dot e$ from measured "
            "velocities; $F = F_x + F_\\theta$", ha="center", fontsize=8, style="italic")
    ax.set_title("Closed loop of the paper's Figure 11 (blocks as assembled with control.interconnect)")
    return fig


def eigenvalue_plot(reports) -> Figure:
    """Closed-loop eigenvalues of several gain sets in the complex plane."""
    fig = Figure(figsize=(7, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for k, rep in enumerate(reports):
        ev = rep.physical
        ax.plot(ev.real, ev.imag, "x" if k else "o", ms=8, mfc="none", color=f"C{k}",
                label=f"{rep.gains_name}: max Re = {rep.max_real_part:+.3f} 1/s "
                      f"({'stable' if rep.stable else 'UNSTABLE'})")
        if rep.structural.size:
            ax.plot(rep.structural.real, rep.structural.imag, "s", color=f"C{k}", ms=5, alpha=0.5)
    ax.axvline(0, color="k", lw=0.8)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_xlabel("Re [1/s] (symmetric log scale)")
    ax.set_ylabel("Im [rad/s]")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.set_title("Closed-loop eigenvalues (squares: the structural zero, excluded)")
    return fig
