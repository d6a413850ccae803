r"""A labelled schematic of the crane drawn from its parameters (the paper's Figures 1 and 8).

The drawing is to scale in the pendulum: the rod length is ``l`` and the
sphere's radius ``r`` as given, so a change of parameters shows.  The cart,
rail and spring are drawn at a size proportioned to ``l`` (their real sizes
are not parameters of the model).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Arc, Circle, FancyArrowPatch, Rectangle

__all__ = ["crane_schematic_plot", "draw_schematic"]

#: Colours shared with the animation: cart, rod, sphere, reference, forces.
COLORS = {
    "cart": "#4c72b0",
    "rod": "#555555",
    "sphere": "#c44e52",
    "ref": "#2ca02c",
    "force": "#dd8452",
    "spring": "#8172b3",
    "friction": "#7f7f7f",
}


def _spring(x0: float, x1: float, y: float, amp: float, n: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Zig-zag polyline of a coil spring from ``x0`` to ``x1`` at height ``y``."""
    lead = 0.12 * (x1 - x0)
    xs = [x0, x0 + lead]
    ys = [y, y]
    pts = np.linspace(x0 + lead, x1 - lead, 2 * n + 1)
    for i, p in enumerate(pts[1:-1], 1):
        xs.append(p)
        ys.append(y + (amp if i % 2 else -amp))
    xs += [x1 - lead, x1]
    ys += [y, y]
    return np.array(xs), np.array(ys)


def _arrow(ax, a, b, color, lw=1.6, style="-|>", ms=12, **kw):
    ax.add_patch(
        FancyArrowPatch(a, b, arrowstyle=style, mutation_scale=ms, color=color, lw=lw, shrinkA=0, shrinkB=0, **kw)
    )


def draw_schematic(
    ax, params, theta: float = 0.45, x: float = 0.0, *, spring: bool = True, forced: bool = False, labels: bool = True
) -> None:
    r"""Draw the labelled crane on an axis (metres; pivot at height 0, y up).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Target axis (its aspect is set to equal).
    params : CraneParams
        The crane; ``l`` and ``r`` set the pendulum, ``l`` the scale of the rest.
    theta : float
        Drawn angle [rad] (θ = 0 hangs down; positive swings the load to +x).
    x : float
        Drawn cart displacement from the origin [m].
    spring : bool
        Draw the spring of stiffness K to the wall (Sections 2-4; Figure 1).
    forced : bool
        Draw the force F and the frictions b1, b2 (Section 5; Figure 8).
    labels : bool
        Write the labels (symbols and parameter values).
    """
    L = params.l
    w, h = 0.55 * L, 0.22 * L  # cart size, proportional to l (not a model parameter)
    wall = -1.05 * L
    rail_y = -h / 2 - 0.03 * L
    fs = 9
    # rail and ground hatching
    ax.plot([wall, 1.25 * L], [rail_y, rail_y], color="k", lw=1.5)
    for xs in np.arange(wall, 1.25 * L, 0.06 * L):
        ax.plot([xs, xs - 0.04 * L], [rail_y, rail_y - 0.04 * L], color="0.5", lw=0.6)
    # cart (centre at x; the pivot is the cart's centre)
    ax.add_patch(Rectangle((x - w / 2, -h / 2), w, h, fc=COLORS["cart"], ec="k", alpha=0.35, lw=1.2))
    for wx in (x - w / 3, x + w / 3):
        ax.add_patch(Circle((wx, rail_y + 0.025 * L), 0.025 * L, fc="0.3", ec="k", lw=0.6))
    if labels:
        ax.text(x, h / 2 + 0.02 * L, f"cart M = {params.M:.4g} kg", fontsize=fs - 1, va="bottom", ha="center")
    if spring:
        ax.plot([wall, wall], [rail_y, h], color="k", lw=2.5)
        for ys in np.linspace(rail_y, h, 7):
            ax.plot([wall, wall - 0.04 * L], [ys, ys - 0.04 * L], color="0.5", lw=0.6)
        sx, sy = _spring(wall, x - w / 2, 0.0, 0.035 * L)
        ax.plot(sx, sy, color=COLORS["spring"], lw=1.4)
        if labels:
            ax.text(
                (wall + x - w / 2) / 2,
                0.06 * L,
                f"spring K = {params.K:.4g} N/m",
                fontsize=fs - 1,
                ha="center",
                va="bottom",
                color=COLORS["spring"],
            )
    # coordinate x: from the origin (dashed line) to the cart's centre
    y_ax = h / 2 + 0.22 * L
    ax.plot([0, 0], [rail_y - 0.05 * L, y_ax + 0.04 * L], color="0.4", lw=0.8, ls=":")
    if labels:
        if abs(x) > 1e-9:
            _arrow(ax, (0.0, y_ax), (x, y_ax), "k")
        else:
            _arrow(ax, (0.0, y_ax), (0.3 * L, y_ax), "k")
        ax.text(
            0.15 * L if abs(x) < 1e-9 else x / 2,
            y_ax + 0.02 * L,
            "x",
            fontsize=fs + 3,
            style="italic",
            ha="center",
            va="bottom",
        )
    # pendulum: rod of length l to the sphere's centre
    tip = np.array([x + L * np.sin(theta), -L * np.cos(theta)])
    ax.plot([x, x], [0, -1.02 * L], color="0.4", lw=0.8, ls="--")
    ax.plot([x, tip[0]], [0.0, tip[1]], color=COLORS["rod"], lw=3, solid_capstyle="round")
    ax.add_patch(Circle(tuple(tip), params.r, fc=COLORS["sphere"], ec="k", lw=0.8, alpha=0.9))
    ax.plot([x], [0.0], "o", color="k", ms=4)
    if labels:
        ax.add_patch(Arc((x, 0.0), 0.7 * L, 0.7 * L, theta1=-90, theta2=-90 + np.degrees(theta), color="k", lw=1.2))
        mid = -np.pi / 2 + theta / 2
        ax.text(
            x + 0.43 * L * np.cos(mid), 0.43 * L * np.sin(mid), r"$\theta$", fontsize=fs + 4, ha="center", va="center"
        )
        mid_rod = np.array([x, 0.0]) + 0.5 * (tip - np.array([x, 0.0]))
        ax.text(
            mid_rod[0] + 0.12 * L,
            mid_rod[1],
            f"rod $m_2$ = {params.m2:.4g} kg\n$l$ = {params.l:.4g} m",
            fontsize=fs - 1,
            ha="left",
            va="center",
        )
        ax.text(
            tip[0],
            tip[1] - params.r - 0.04 * L,
            f"sphere $m_1$ = {params.m1:.4g} kg, $r$ = {params.r:.4g} m",
            fontsize=fs - 1,
            ha="center",
            va="top",
        )
        # gravity
        gx = -0.85 * L
        _arrow(ax, (gx, -0.55 * L), (gx, -0.8 * L), "0.3")
        ax.text(gx + 0.03 * L, -0.67 * L, f"g = {params.g:.4g} m/s²", fontsize=fs - 1, va="center")
    if forced:
        fy = -0.02 * L
        _arrow(ax, (x + w / 2, fy), (x + w / 2 + 0.35 * L, fy), COLORS["force"], lw=2.2, ms=16)
        if labels:
            ax.text(
                x + w / 2 + 0.2 * L,
                fy + 0.03 * L,
                "F",
                fontsize=fs + 3,
                style="italic",
                color=COLORS["force"],
                ha="center",
                va="bottom",
            )
            # rail friction: opposite to the motion, below the cart
            _arrow(ax, (x - 0.1 * L, rail_y - 0.1 * L), (x - 0.45 * L, rail_y - 0.1 * L), COLORS["friction"], lw=1.4)
            ax.text(
                x - 0.1 * L,
                rail_y - 0.14 * L,
                rf"rail friction $b_2\,\dot x$, $b_2$ = {params.b2:.4g} N s/m",
                fontsize=fs - 1,
                ha="right",
                va="top",
                color="0.25",
            )
            # pivot friction: a torque opposite to the swing
            ax.add_patch(Arc((x, 0.0), 0.22 * L, 0.22 * L, theta1=200, theta2=330, color=COLORS["friction"], lw=1.4))
            _arrow(
                ax,
                (x + 0.11 * L * np.cos(np.radians(205)), 0.11 * L * np.sin(np.radians(205))),
                (x + 0.11 * L * np.cos(np.radians(190)), 0.11 * L * np.sin(np.radians(190))),
                COLORS["friction"],
                lw=1.4,
                ms=9,
            )
            a = np.radians(250)
            ax.annotate(
                rf"pivot friction $b_1\,\dot\theta$, $b_1$ = {params.b1:.4g} N m s/rad",
                xy=(x + 0.11 * L * np.cos(a), 0.11 * L * np.sin(a)),
                xytext=(-1.05 * L, 0.12 * L),
                fontsize=fs - 1,
                ha="left",
                va="center",
                color="0.25",
                arrowprops={"arrowstyle": "-", "color": "0.5", "lw": 0.7},
            )
    ax.set_aspect("equal")


def crane_schematic_plot(params, theta: float = 0.45, x: float | None = None) -> Figure:
    r"""The crane as the paper draws it: with the spring (its Fig. 1) and controlled (its Fig. 8).

    Parameters
    ----------
    params : CraneParams
        The crane (the pendulum is drawn to scale: rod ``l``, sphere ``r``).
    theta : float
        Drawn angle [rad].
    x : float, optional
        Drawn cart displacement [m] (default ``0.4 l``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    L = params.l
    x = 0.4 * L if x is None else x
    fig = Figure(figsize=(11.5, 4.6), layout="constrained")
    axes = fig.subplots(1, 2)
    draw_schematic(axes[0], params, theta, x, spring=True, forced=False)
    axes[0].set_title("Sections 2-4: free crane, cart held by a spring (paper Fig. 1)", fontsize=10)
    draw_schematic(axes[1], params, theta, x, spring=False, forced=True)
    axes[1].set_title("Section 5: no spring; force F, frictions b1, b2 (paper Fig. 8)", fontsize=10)
    for ax in axes:
        ax.set_xlim(-1.15 * L, 1.35 * L)
        ax.set_ylim(-1.3 * L - params.r, 0.5 * L)
        ax.set_xlabel("horizontal position [m]")
        ax.grid(True, alpha=0.15)
    axes[0].set_ylabel("height above the pivot [m]")
    fig.suptitle(
        f"The crane drawn from its parameters (pendulum to scale), θ = {theta:g} rad, x = {x:.3g} m", fontsize=11
    )
    return fig
