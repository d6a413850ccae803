"""Figures of the MuJoCo cross-check (paper Fig. 7 and the differences behind it).

Each function takes a :class:`~gantrylab.studies.crosscheck.runs.CrosscheckRun`, draws
on a new :class:`matplotlib.figure.Figure` (no pyplot) and returns it.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure

from gantrylab.plotting import axis_label, shown

__all__ = ["crosscheck_overlay_plot", "crosscheck_difference_plot", "crosscheck_energy_plot"]

_TITLES = {
    "free": "free response (Section 3)",
    "open-loop": "open-loop response (Section 5)",
    "closed-loop": "closed loop (Section 5)",
}


def _title(run) -> str:
    return _TITLES.get(run.name, run.name)


def _h(step: float) -> str:
    return f"{step:.3g} s"


#: Units of the trajectories' signals (SI).
UNITS = {"theta": "rad", "theta_dot": "rad/s", "x": "m", "x_dot": "m/s", "F": "N", "energy": "J"}


def crosscheck_overlay_plot(
    run,
    figsize: tuple[float, float] = (7.5, 2.6),
    *,
    labels: Mapping[str, str] | None = None,
    units: Mapping[str, str] | None = None,
) -> Figure:
    """Both trajectories overlaid, as the paper's Fig. 7: θ, x (and F when forced).

    The legend sits below the axes, off the data.

    Parameters
    ----------
    run : CrosscheckRun
        The compared run.
    figsize : (float, float), default (7.5, 2.6)
        Width and height per panel [in].
    labels, units : mapping, optional
        Symbols and shown units by signal name, as :func:`gantrylab.plotting.axis_label`
        (the data are in :data:`UNITS`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    ours, mj = run.ours, run.mujoco
    names = ["theta", "x"] + (["F"] if ours.force is not None else [])
    fig = Figure(figsize=(figsize[0], figsize[1] * len(names) + 0.4), layout="constrained")
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    every = max(1, ours.t.size // 70)
    for ax, name in zip(axes, names):
        u = UNITS[name]
        ax.plot(ours.t, shown(ours[name], name, u, units), color="C0", lw=1.6, label="gantrylab (Lagrange, DOP853)")
        ax.plot(
            mj.t[::every],
            shown(mj[name][::every], name, u, units),
            ls="none",
            marker="o",
            ms=3.5,
            mfc="none",
            color="C3",
            label=f"MuJoCo (RK4, h = {_h(run.timestep)}; one marker per {every} steps)",
        )
        ax.set_ylabel(axis_label(name, u, labels=labels, units=units))
        ax.grid(True, alpha=0.3)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=2, fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(ours.t[0], ours.t[-1])
    c = run.comparison
    fig.suptitle(
        f"MuJoCo vs gantrylab, {_title(run)}: max|Δθ| = {c.max_abs_theta_diff:.2e} rad, "
        f"max|Δx| = {c.max_abs_x_diff:.2e} m",
        fontsize=10,
    )
    return fig


def _positive(v: np.ndarray) -> np.ndarray:
    a = np.abs(np.asarray(v, dtype=float))
    return np.where(a > 0, a, np.nan)  # zeros (t = 0) cannot be drawn on a log axis


def crosscheck_difference_plot(run, figsize: tuple[float, float] = (7.5, 2.8)) -> Figure:
    """``|Δθ(t)|`` and ``|Δx(t)|`` (MuJoCo − gantrylab) at steps h and h/2, on log axes.

    For RK4 the h/2 curve lies a factor of about 16 below the h curve.

    Parameters
    ----------
    run : CrosscheckRun
        The compared run.
    figsize : (float, float), default (7.5, 2.8)
        Width and height per panel [in].

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(figsize[0], 2 * figsize[1] + 0.3), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    comps = [(run.comparison, "C0", "-")]
    if run.comparison_half is not None:
        comps.append((run.comparison_half, "C1", "-"))
    for ax, attr, label, ratio in (
        (axes[0], "theta_diff", r"$|\Delta\theta|$ [rad]", run.convergence_ratio),
        (axes[1], "x_diff", r"$|\Delta x|$ [m]", run.convergence_ratio_x),
    ):
        for comp, color, ls in comps:
            ax.semilogy(
                comp.t, _positive(getattr(comp, attr)), color=color, ls=ls, lw=1.0, label=f"h = {_h(comp.timestep)}"
            )
        ax.set_ylabel(label)
        ax.grid(True, which="major", alpha=0.3)
        peak = max(
            float(np.nanmax(_positive(getattr(c, attr)))) if np.any(getattr(c, attr)) else 0.0 for c, _, _ in comps
        )
        if peak > 0:  # show 8 decades below the peak, not the round-off floor
            ax.set_ylim(peak * 1e-8, peak * 3)
        if run.comparison_half is not None and np.isfinite(ratio):
            ax.text(
                0.01,
                0.04,
                f"max ratio h : h/2 = {ratio:.1f}  (RK4: 16)",
                transform=ax.transAxes,
                fontsize=8,
                bbox={"facecolor": "white", "alpha": 0.8, "lw": 0},
            )
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=2, fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(run.comparison.t[0], run.comparison.t[-1])
    fig.suptitle(f"Difference MuJoCo − gantrylab, {_title(run)}", fontsize=10)
    return fig


def crosscheck_energy_plot(
    run, figsize: tuple[float, float] = (7.5, 2.8), *, energy_zero: str = "pivot height, spring at rest"
) -> Figure:
    """Mechanical energy from both sides (MuJoCo's ``data.energy`` and the model's) and their difference.

    Parameters
    ----------
    run : CrosscheckRun
        The compared run.
    figsize : (float, float), default (7.5, 2.8)
        Width and height per panel [in].
    energy_zero : str, default "pivot height, spring at rest"
        Where the energy is zero, for the title (the crane without a spring has no spring term:
        the caller says so, e.g. ``"pivot height"``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    ours, mj = run.ours, run.mujoco
    fig = Figure(figsize=(figsize[0], 2 * figsize[1] + 0.4), layout="constrained")
    ax0, ax1 = fig.subplots(2, 1, sharex=True)
    every = max(1, ours.t.size // 70)
    ax0.plot(ours.t, ours.energy, color="C0", lw=1.6, label="gantrylab: model.energy (T + U)")
    ax0.plot(
        mj.t[::every],
        mj.energy[::every],
        ls="none",
        marker="o",
        ms=3.5,
        mfc="none",
        color="C3",
        label="MuJoCo: data.energy (potential + kinetic)",
    )
    ax0.set_ylabel(r"$E$ [J]")
    ax0.grid(True, alpha=0.3)
    lo, hi = float(np.min(ours.energy)), float(np.max(ours.energy))
    # at least 2 % of |E| around the curve: a conserved energy reads as a flat line, not as noise
    pad = max(0.1 * (hi - lo), 0.02 * max(abs(lo), abs(hi)), 1e-300)
    ax0.set_ylim(lo - pad, hi + pad)
    ax0.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3), useOffset=False)
    fig.legend(*ax0.get_legend_handles_labels(), loc="outside lower center", ncols=2, fontsize=8)
    ax1.plot(run.comparison.t, run.comparison.energy_diff, color="C2", lw=1.0)
    ax1.set_ylabel(r"$\Delta E = E_\mathrm{MuJoCo} - E_\mathrm{gantrylab}$ [J]")
    ax1.grid(True, alpha=0.3)
    ax1.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax1.set_xlabel("t [s]")
    ax1.set_xlim(ours.t[0], ours.t[-1])
    fig.suptitle(
        f"Energy, {_title(run)} (zero: {energy_zero}); "
        f"max|ΔE| / ((m1+m2) g l) = {run.comparison.max_abs_energy_diff / run.energy_scale:.1e}",
        fontsize=10,
    )
    return fig
