"""Figures.  The only package (with ``report``) that imports matplotlib.

Every function computes nothing: it takes a result object, draws it on a new
:class:`matplotlib.figure.Figure` (no pyplot, no global state, no ``show()``)
and returns the figure.  :func:`save_figure` writes PNG and SVG atomically.

Labels and units come from the caller.  A signal is named; its axis label is
``symbol [unit]``, the symbol from ``labels`` (default: :data:`SYMBOLS` for the
standard signals, else the name) and the unit the result's own (SI).  A caller
that wants another unit on an axis asks for it in ``units`` (e.g.
``{"theta": "deg"}``): the plot converts the data with :data:`CONVERSIONS` and
says so on the axis, so that what is drawn and what is written agree.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from gantrylab.io import atomic_path

__all__ = [
    "save_figure",
    "response_plot",
    "energy_surface_plot",
    "energy_contour_plot",
    "LABELS",
    "SYMBOLS",
    "CONVERSIONS",
    "LIMIT_STYLE",
    "axis_label",
    "shown",
]

#: Axis symbols of the standard signals (mathtext); other names are drawn as given by the caller.
SYMBOLS = {
    "theta": r"$\theta$",
    "theta_dot": r"$\dot\theta$",
    "x": r"$x$",
    "x_dot": r"$\dot x$",
    "energy": r"$E$",
    "F": r"$F$",
    "x_ref": r"$x^*$",
    "x_ref_dot": r"$\dot x^*$",
    "theta_ref": r"$\theta^*$",
    "theta_ref_dot": r"$\dot\theta^*$",
}

#: Units of the standard signals (SI), for a caller that gives none.
_SI = {
    "theta": "rad",
    "theta_dot": "rad/s",
    "x": "m",
    "x_dot": "m/s",
    "energy": "J",
    "F": "N",
    "x_ref": "m",
    "x_ref_dot": "m/s",
    "theta_ref": "rad",
    "theta_ref_dot": "rad/s",
}

#: Axis labels with units (SI) of the standard signals.
LABELS = {name: f"{SYMBOLS[name]} [{_SI[name]}]" for name in ("theta", "theta_dot", "x", "x_dot", "energy", "F")}

#: Unit conversions a plot may make for display: ``(SI unit, shown unit) -> factor``.
CONVERSIONS = {
    ("rad", "deg"): 180.0 / math.pi,
    ("rad/s", "deg/s"): 180.0 / math.pi,
    ("m", "mm"): 1e3,
    ("m/s", "mm/s"): 1e3,
}

#: Style of a limit or threshold line: thin, near-black, dash-dot-dot; no data series is drawn so.
LIMIT_STYLE = {"color": "0.2", "lw": 0.8, "ls": (0, (8, 2, 1, 2, 1, 2))}

#: How a unit is written on an axis.
_UNIT_TEXT = {"deg": "°", "deg/s": "°/s", "m/s^2": "m/s²", "N^2 s": "N² s"}


def _factor(unit: str, show: str | None) -> float:
    if show is None or show == unit:
        return 1.0
    try:
        return CONVERSIONS[(unit, show)]
    except KeyError:
        raise ValueError(
            f"unit = {show!r} for data in {unit!r} is unknown; allowed: "
            + ", ".join(f"{b!r} for {a!r}" for a, b in CONVERSIONS)
        ) from None


def axis_label(
    name: str, unit: str, *, labels: Mapping[str, str] | None = None, units: Mapping[str, str] | None = None
) -> str:
    """The axis label of signal ``name`` whose data are in ``unit``: ``symbol [shown unit]``.

    Parameters
    ----------
    name : str
        The signal.
    unit : str
        The unit of its data (SI).
    labels : mapping, optional
        Symbol (or whole description) of a signal, by name; default :data:`SYMBOLS`, else the name.
    units : mapping, optional
        Unit to show a signal in, by name (one of :data:`CONVERSIONS`); default: ``unit``.
        The data (and the CSV beside a figure) stay in SI; only the axis is scaled.
    """
    symbol = (labels or {}).get(name, SYMBOLS.get(name, name))
    show = (units or {}).get(name, unit)
    _factor(unit, show)
    return f"{symbol} [{_UNIT_TEXT.get(show, show)}]"


def shown(values, name: str, unit: str, units: Mapping[str, str] | None = None) -> np.ndarray:
    """``values`` of signal ``name`` (in ``unit``) converted to the unit ``units`` asks for (a copy)."""
    return np.asarray(values, dtype=float) * _factor(unit, (units or {}).get(name, unit))


def _unit(result, name: str) -> str:
    return getattr(result, "units", {}).get(name, _SI.get(name, ""))


def save_figure(fig: Figure, stem: str | Path, formats: Sequence[str] = ("png", "svg"), dpi: int = 150) -> list[Path]:
    """Write a figure as ``stem.png`` and ``stem.svg`` (atomically); return the paths."""
    paths = []
    for fmt in formats:
        path = Path(f"{stem}.{fmt}")
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=fmt, dpi=dpi, bbox_inches="tight")
        paths.append(path)
    return paths


def response_plot(
    result,
    *names: str,
    title: str | None = None,
    t_max: float | None = None,
    figsize=(7.0, 3.2),
    labels: Mapping[str, str] | None = None,
    units: Mapping[str, str] | None = None,
) -> Figure:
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
    figsize : (float, float)
        Width and height per axis [in].
    labels, units : mapping, optional
        Symbols and shown units by signal name, as :func:`axis_label`.
    """
    names = names or ("theta", "x")
    fig = Figure(figsize=(figsize[0], figsize[1] * len(names)), layout="constrained")
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, names):
        u = _unit(result, name)
        ax.plot(result.t, shown(result[name], name, u, units), lw=1.2, color="C0")
        ax.set_ylabel(axis_label(name, u, labels=labels, units=units))
        ax.grid(True, alpha=0.3)
        ax.axhline(0.0, color="k", lw=0.5)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(result.t[0], t_max if t_max is not None else result.t[-1])
    if title:
        fig.suptitle(title)
    return fig


def energy_surface_plot(surface, title: str | None = None, *, unit: str = "J") -> Figure:
    r"""The potential-energy surface :math:`U(\theta, x)` in 3-D, levels drawn on it (paper Fig. 3).

    Parameters
    ----------
    surface : EnergySurface
        From :func:`gantrylab.model.energy.potential_surface` (θ [rad], x [m], U [J]).
    title : str, optional
        Axis title.
    unit : str, default "J"
        Unit of ``surface.U`` and of its levels, as written on the axis and in the legend.
    """
    fig = Figure(figsize=(7.5, 6.2), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    TH, X = np.meshgrid(surface.theta, surface.x)
    ax.plot_surface(TH, X, surface.U, cmap="viridis", linewidth=0, antialiased=True, rcount=80, ccount=80, alpha=0.85)
    levels = sorted(surface.levels)
    floor = float(surface.U.min()) - 0.25 * float(np.ptp(surface.U))
    if levels:
        colors = [f"C{i}" for i in range(len(levels))]
        # the levels on the surface, and projected onto the floor as in Fig. 4
        ax.contour(TH, X, surface.U, levels=levels, colors=colors, linewidths=1.6)
        ax.contour(TH, X, surface.U, levels=levels, colors=colors, linewidths=1.2, zdir="z", offset=floor)
        handles = [ax.plot([], [], color=c, label=f"U = {v:g} {unit}")[0] for c, v in zip(colors, levels)]
        fig.legend(
            handles=handles,
            loc="outside lower center",
            ncols=len(levels),
            fontsize=8,
            title="levels, drawn on the surface and projected below",
            title_fontsize=8,
        )
    ax.set_zlim(floor, float(surface.U.max()))
    ax.set_xlabel(r"$\theta$ [rad]", labelpad=6)
    ax.set_ylabel(r"$x$ [m]", labelpad=14)
    ax.set_zlabel(f"$U$ [{unit}]", labelpad=6)
    ax.view_init(elev=28, azim=-60)
    ax.set_title(title or r"Potential energy $U(\theta, x)$ (paper Fig. 3), levels projected below")
    return fig


def energy_contour_plot(
    surface,
    mark: tuple[float, float] | None = None,
    title: str | None = None,
    *,
    mark_label: str = "initial condition",
    unit: str = "J",
) -> Figure:
    r"""Contours of :math:`U(\theta, x)` at the surface's levels, labelled (paper Fig. 4).

    The legend sits below the axes, off the data.

    Parameters
    ----------
    surface : EnergySurface
        From :func:`gantrylab.model.energy.potential_surface` (θ [rad], x [m], U [J]).
    mark : (theta, x), optional
        A point to mark [rad, m], e.g. the initial condition taken on a level.
    title : str, optional
        Axis title.
    mark_label : str, default "initial condition"
        What the marked point is, for the legend.
    unit : str, default "J"
        Unit of ``surface.U`` and of its levels.
    """
    fig = Figure(figsize=(7.5, 5.4), layout="constrained")
    ax = fig.add_subplot()
    TH, X = np.meshgrid(surface.theta, surface.x)
    filled = ax.contourf(TH, X, surface.U, levels=30, cmap="Greys", alpha=0.35)
    fig.colorbar(filled, ax=ax, label=f"$U$ [{unit}]")
    levels = sorted(surface.levels)
    colors = [f"C{i}" for i in range(len(levels))]
    cs = ax.contour(TH, X, surface.U, levels=levels, colors=colors, linewidths=1.8)
    ax.clabel(cs, fmt=lambda v: f"{v:g} {unit}", fontsize=9)
    handles = [ax.plot([], [], color=c, lw=1.8, label=f"U = {v:g} {unit}")[0] for c, v in zip(colors, levels)]
    if mark is not None:
        handles.append(
            ax.plot(
                [mark[0]],
                [mark[1]],
                "o",
                color="C3",
                ms=7,
                label=rf"{mark_label} ($\theta$ = {mark[0]:g} rad, x = {mark[1]:.5f} m)",
            )[0]
        )
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8)
    ax.set_xlabel(r"$\theta$ [rad]")
    ax.set_ylabel(r"$x$ [m]")
    ax.set_title(title or "Potential-energy contours")
    ax.grid(True, alpha=0.2)
    return fig
