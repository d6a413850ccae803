"""Figures.  The only package (with ``report``) that imports matplotlib.

Every function computes nothing: it takes a result object, draws it on a new
:class:`matplotlib.figure.Figure` (no pyplot, no global state, no ``show()``)
and returns the figure.  :func:`save_figure` writes PNG and SVG atomically.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from gantrylab.io import atomic_path

__all__ = ["save_figure", "response_plot", "energy_surface_plot", "energy_contour_plot",
           "LABELS"]

#: Axis labels with units for the standard signals.
LABELS = {
    "theta": r"$\theta$ [rad]",
    "theta_dot": r"$\dot\theta$ [rad/s]",
    "x": r"$x$ [m]",
    "x_dot": r"$\dot x$ [m/s]",
    "energy": r"$E$ [J]",
    "F": r"$F$ [N]",
}


def save_figure(fig: Figure, stem: str | Path, formats: Sequence[str] = ("png", "svg"),
                dpi: int = 150) -> list[Path]:
    """Write a figure as ``stem.png`` and ``stem.svg`` (atomically); return the paths."""
    paths = []
    for fmt in formats:
        path = Path(f"{stem}.{fmt}")
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=fmt, dpi=dpi, bbox_inches="tight")
        paths.append(path)
    return paths


def _label(result, name):
    if name in LABELS:
        return LABELS[name]
    return f"{name} [{result.units.get(name, '')}]"


def response_plot(result, *names: str, title: str | None = None, t_max: float | None = None,
                  figsize=(7.0, 3.2)) -> Figure:
    """Plot signals of a :class:`~gantrylab.sim.SimResult` against time, one axis each.

    Parameters
    ----------
    result : SimResult
        The run.
    *names : str
        Signals to draw (default: ``theta`` and ``x``).
    title : str, optional
        Figure title.
    t_max : float, optional
        Right end of the time axis [s].
    """
    names = names or ("theta", "x")
    fig = Figure(figsize=(figsize[0], figsize[1] * len(names)), layout="constrained")
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, names):
        ax.plot(result.t, result[name], lw=1.2, color="C0")
        ax.set_ylabel(_label(result, name))
        ax.grid(True, alpha=0.3)
        ax.axhline(0.0, color="k", lw=0.5)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(result.t[0], t_max if t_max is not None else result.t[-1])
    if title:
        fig.suptitle(title)
    return fig


def energy_surface_plot(surface, title: str | None = None) -> Figure:
    r"""The potential-energy surface :math:`U(\theta, x)` in 3-D, levels drawn on it (paper Fig. 3)."""
    fig = Figure(figsize=(7.5, 5.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    TH, X = np.meshgrid(surface.theta, surface.x)
    ax.plot_surface(TH, X, surface.U, cmap="viridis", linewidth=0, antialiased=True,
                    rcount=80, ccount=80, alpha=0.85)
    levels = sorted(surface.levels)
    floor = float(surface.U.min()) - 0.25 * float(np.ptp(surface.U))
    if levels:
        colors = [f"C{i}" for i in range(len(levels))]
        # the levels on the surface, and projected onto the floor as in Fig. 4
        ax.contour(TH, X, surface.U, levels=levels, colors=colors, linewidths=1.6)
        ax.contour(TH, X, surface.U, levels=levels, colors=colors, linewidths=1.2,
                   zdir="z", offset=floor)
        for c, v in zip(colors, levels):
            ax.plot([], [], color=c, label=f"U = {v:g} J")
        ax.legend(loc="upper left", fontsize=8)
    ax.set_zlim(floor, float(surface.U.max()))
    ax.set_xlabel(r"$\theta$ [rad]", labelpad=6)
    ax.set_ylabel(r"$x$ [m]", labelpad=14)
    ax.set_zlabel(r"$U$ [J]", labelpad=6)
    ax.view_init(elev=28, azim=-60)
    ax.set_title(title or r"Potential energy $U(\theta, x)$ (paper Fig. 3), levels projected below")
    return fig


def energy_contour_plot(surface, mark: tuple[float, float] | None = None,
                        title: str | None = None) -> Figure:
    r"""Contours of :math:`U(\theta, x)` at the surface's levels, labelled (paper Fig. 4).

    Parameters
    ----------
    surface : EnergySurface
        From :func:`gantrylab.model.energy.potential_surface`.
    mark : (theta, x), optional
        A point to mark, e.g. the initial condition taken on a level.
    """
    fig = Figure(figsize=(7.5, 4.8), layout="constrained")
    ax = fig.add_subplot()
    TH, X = np.meshgrid(surface.theta, surface.x)
    filled = ax.contourf(TH, X, surface.U, levels=30, cmap="Greys", alpha=0.35)
    fig.colorbar(filled, ax=ax, label=r"$U$ [J]")
    levels = sorted(surface.levels)
    colors = [f"C{i}" for i in range(len(levels))]
    cs = ax.contour(TH, X, surface.U, levels=levels, colors=colors, linewidths=1.8)
    ax.clabel(cs, fmt=lambda v: f"{v:g} J", fontsize=9)
    handles = [ax.plot([], [], color=c, lw=1.8, label=f"U = {v:g} J")[0] for c, v in zip(colors, levels)]
    if mark is not None:
        handles.append(ax.plot([mark[0]], [mark[1]], "o", color="C3", ms=7,
                               label=fr"initial condition ($\theta$={mark[0]:g}, x={mark[1]:.5f} m)")[0])
    ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.9)
    ax.set_xlabel(r"$\theta$ [rad]")
    ax.set_ylabel(r"$x$ [m]")
    ax.set_title(title or "Potential-energy contours")
    ax.grid(True, alpha=0.2)
    return fig
