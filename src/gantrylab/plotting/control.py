"""Figures of the forced crane and its control: references, tracking, block diagram, eigenvalues."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, FancyArrowPatch, FancyBboxPatch

from gantrylab.plotting import LIMIT_STYLE, SYMBOLS, _unit, axis_label, shown

__all__ = ["tracking_plot", "block_diagram_plot", "eigenvalue_plot"]


def tracking_plot(
    result,
    pairs,
    title: str = "",
    note: str = "",
    *,
    errors: Sequence[tuple[str, str]] = (),
    signals: Sequence[str] = (),
    labels: Mapping[str, str] | None = None,
    units: Mapping[str, str] | None = None,
    error_units: Mapping[str, str] | None = None,
    limits: Mapping[str, float] | None = None,
    panel_height: float = 2.2,
) -> Figure:
    r"""Signals against their references, their tracking errors and further signals, one axis each.

    The panels, top to bottom: one per ``pairs`` (the signal solid, its reference dashed), one per
    ``errors`` (signal minus reference: the tuned loops follow their references within a line
    width, so the error needs its own axis) and one per ``signals`` (e.g. the force ``F``).

    Parameters
    ----------
    result : SimResult
        A closed-loop run (with ``*_ref`` signals).
    pairs : sequence of (str, str or None)
        ``(signal, reference)`` names, e.g. ``[("x", "x_ref"), ("x_dot", "x_ref_dot")]``.
    title : str
        Figure title.
    note : str
        A line under the title (path options, gains, error figures).
    errors : sequence of (str, str)
        ``(signal, reference)``: draw ``signal - reference``.
    signals : sequence of str
        Signals drawn alone, e.g. ``("F",)``.
    labels : mapping, optional
        Symbol of a signal, by name (default :data:`gantrylab.plotting.SYMBOLS`).
    units : mapping, optional
        Unit to show a signal (and its reference) in, by name, e.g. ``{"theta": "deg"}``:
        the data are converted in the plot and the axis says so.
    error_units : mapping, optional
        Unit to show the error of a signal in, by the signal's name, e.g. ``{"x": "mm"}``.
    limits : mapping, optional
        A symmetric limit (±value, in the signal's SI unit), by signal name, e.g. ``{"F": 2.0}``: drawn
        as a line when within twice the signal's peak, else written on the axis.
    panel_height : float, default 2.2
        Height of one panel [in].
    """
    units = dict(units or {})
    n = len(pairs) + len(errors) + len(signals)
    fig = Figure(figsize=(7.5, panel_height * n + 1.0), layout="constrained")
    axes = list(fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0])
    sym = {**SYMBOLS, **(labels or {})}
    handles = {}
    for ax, (name, ref) in zip(axes, pairs):
        u = _unit(result, name)
        (h,) = ax.plot(result.t, shown(result[name], name, u, units), color="C3", lw=1.4)
        handles.setdefault("crane (measured)", h)
        if ref is not None:
            (h,) = ax.plot(result.t, shown(result[ref], name, u, units), color="k", lw=1.0, ls="--")
            handles.setdefault("reference", h)
        ax.set_ylabel(axis_label(name, u, labels=labels, units=units))
    for ax, (name, ref) in zip(axes[len(pairs) :], errors):
        u = _unit(result, name)
        eu = {name: (error_units or {}).get(name, units.get(name, u))}
        e = shown(np.asarray(result[name]) - np.asarray(result[ref]), name, u, eu)
        (h,) = ax.plot(result.t, e, color="C0", lw=1.2)
        handles.setdefault("tracking error (measured − reference)", h)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(axis_label(name, u, labels={name: f"{sym.get(name, name)} $-$ {sym.get(ref, ref)}"}, units=eu))
    for ax, name in zip(axes[len(pairs) + len(errors) :], signals):
        u = _unit(result, name)
        (h,) = ax.plot(result.t, shown(result[name], name, u, units), color="C2", lw=1.2)
        handles.setdefault(f"{name} (applied)" if name == "F" else name, h)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(axis_label(name, u, labels=labels, units=units))
    for ax in axes:
        ax.grid(True, alpha=0.3)
    for name, lim in (limits or {}).items():
        where = [ax for ax, nm in zip(axes, [p[0] for p in pairs] + [None] * len(errors) + list(signals)) if nm == name]
        for ax in where:
            u = _unit(result, name)
            peak = float(np.max(np.abs(result[name]))) if np.size(result[name]) else 0.0
            if lim <= 2.0 * peak:  # a limit far off the data would flatten the curve: name it instead
                for y in (lim, -lim):
                    ax.axhline(float(shown(y, name, u, units)), **LIMIT_STYLE)
                handles.setdefault(f"±{lim:g} {u} limit", Line2D([], [], **LIMIT_STYLE))
            else:
                ax.text(
                    0.995,
                    0.96,
                    f"limit ±{lim:g} {u}: off this scale (peak {peak:.3g} {u})",
                    transform=ax.transAxes,
                    ha="right",
                    va="top",
                    fontsize=8,
                    color="0.25",
                )
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(result.t[0], result.t[-1])
    fig.legend(
        list(handles.values()), list(handles), loc="outside lower center", ncols=min(4, len(handles)), fontsize=8
    )
    if title:
        fig.suptitle(title + (f"\n{note}" if note else ""), fontsize=10)
    return fig


def _box(ax, xy, w, h, text, fc="#e8eef7"):
    ax.add_patch(FancyBboxPatch((xy[0] - w / 2, xy[1] - h / 2), w, h, boxstyle="round,pad=0.02", fc=fc, ec="k", lw=1.2))
    ax.text(xy[0], xy[1], text, ha="center", va="center", fontsize=9)


def _arrow(ax, a, b, text="", offset=(0, 0.12), **kw):
    ax.add_patch(
        FancyArrowPatch(a, b, arrowstyle="-|>", mutation_scale=12, lw=1.1, color="k", shrinkA=0, shrinkB=0, **kw)
    )
    if text:
        ax.text(
            (a[0] + b[0]) / 2 + offset[0], (a[1] + b[1]) / 2 + offset[1], text, ha="center", va="bottom", fontsize=8
        )


def _sum(ax, xy, r=0.18, plus="left", minus="bottom"):
    """A summing junction; ``plus`` and ``minus`` name the side where that input enters."""
    ax.add_patch(Circle(xy, r, fc="white", ec="k", lw=1.1))
    ax.text(xy[0], xy[1], "Σ", ha="center", va="center", fontsize=10)
    # each sign sits beside its input's arrowhead, in the quadrant counter-clockwise of it
    place = {
        "left": (-r - 0.05, 0.12, "right", "bottom"),
        "top": (-0.06, r + 0.04, "right", "bottom"),
        "bottom": (-0.06, -r - 0.04, "right", "top"),
        "right": (r + 0.05, 0.12, "left", "bottom"),
    }
    for sign, side, size in (("+", plus, 8), ("−", minus, 10)):
        dx, dy, ha, va = place[side]
        ax.text(xy[0] + dx, xy[1] + dy, sign, fontsize=size, ha=ha, va=va)


def _two_lines(text: str) -> str:
    """``"kp = 1, ki = 2, kd = 3"`` -> the terms on two lines (they fit the PID boxes)."""
    terms = text.split(", ")
    k = (len(terms) + 1) // 2
    return ", ".join(terms[:k]) + ("\n" + ", ".join(terms[k:]) if terms[k:] else "")


def block_diagram_plot(gains=None) -> Figure:
    """The closed loop as named blocks (the paper's Figure 11), as built by the stability analysis."""
    fig = Figure(figsize=(11, 4.6), layout="constrained")
    ax = fig.add_subplot()
    ax.set_xlim(0, 11)
    ax.set_ylim(0, 4.6)
    ax.axis("off")
    _box(
        ax,
        (1.1, 2.7),
        1.9,
        1.5,
        "Set point\n(Consigna)\n$x^*$: tanh path\n$\\theta^*$: pendulum eq.\ndriven by $\\ddot x^*$",
        fc="#f4efe1",
    )
    gx = _two_lines(gains.x.describe()) if gains is not None else ""
    gth = _two_lines(gains.theta.describe()) if gains is not None else ""
    _sum(ax, (3.0, 3.5), minus="top")  # the x feedback comes down from the top
    _sum(ax, (3.0, 1.9), minus="bottom")  # the theta feedback comes up from below
    _box(ax, (4.75, 3.5), 2.2, 1.0, "PID$_x$\n" + gx, fc="#e3f1e3")
    _box(ax, (4.75, 1.9), 2.2, 1.0, "PID$_\\theta$\n" + gth, fc="#e3f1e3")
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
    ax.text(
        5.5,
        0.1,
        "errors = set point − measurement; derivative terms act on $\\dot e$ from measured "
        "velocities; $F = F_x + F_\\theta$",
        ha="center",
        fontsize=8,
        style="italic",
    )
    ax.set_title("Closed loop of the paper's Figure 11 (blocks as assembled with control.interconnect)")
    return fig


def _limits(values: np.ndarray, margin: float = 0.12, include_zero: bool = True) -> tuple[float, float]:
    v = np.asarray(values, dtype=float)
    lo, hi = float(v.min()), float(v.max())
    if include_zero:
        lo, hi = min(lo, 0.0), max(hi, 0.0)
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    return lo - margin * span, hi + margin * span


def _pole_text(z: complex) -> str:
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return f"{z.real:+.3g}"
    return f"{z.real:+.3g} ± {abs(z.imag):.3g}j"


def eigenvalue_plot(reports, *, unit_re: str = "1/s", unit_im: str = "rad/s") -> Figure:
    """Closed-loop eigenvalues of several gain sets in the complex plane, on linear axes.

    Left: every eigenvalue, with margins so that none sits on a spine; right: a zoom on the
    slowest physical eigenvalues (real parts within ten times the slowest one), which decide
    stability.  Each physical eigenvalue is written beside its marker, once (in the zoom if it
    is there).

    Parameters
    ----------
    reports : sequence of StabilityReport
        With ``physical`` and ``structural`` eigenvalues, ``gains_name``, ``max_real_part`` and ``stable``.
    unit_re, unit_im : str
        Units of the real and imaginary parts, for the axes.
    """
    fig = Figure(figsize=(11, 4.8), layout="constrained")
    full, zoom = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.25, 1.0]})
    allev = np.concatenate(
        [np.asarray(rep.physical) for rep in reports]
        + [np.asarray(rep.structural) for rep in reports if np.size(rep.structural)]
    )
    slow = max(abs(float(rep.max_real_part)) for rep in reports)
    # the zoom: the eigenvalues within ten times the slowest real part, and at least four times it
    res = np.abs(np.concatenate([np.asarray(rep.physical).real for rep in reports]))
    half = max(4.0 * slow, 1.15 * float(np.max(res[res <= 10.0 * slow], initial=0.0)), 0.05)
    near = [np.asarray(rep.physical)[np.abs(np.asarray(rep.physical).real) <= half] for rep in reports]
    handles = []
    for k, rep in enumerate(reports):
        ev = np.asarray(rep.physical)
        mk = "x" if k else "o"
        for ax, pts in ((full, ev), (zoom, near[k])):  # the zoom draws only what it is about
            (h,) = ax.plot(pts.real, pts.imag, mk, ms=8, mfc="none", mew=1.4, color=f"C{k}", ls="none")
            if np.size(rep.structural):
                ax.plot(
                    np.real(rep.structural), np.imag(rep.structural), "s", color=f"C{k}", ms=5, alpha=0.5, ls="none"
                )
        verdict = "stable" if rep.stable else "UNSTABLE"
        handles.append((h, f"{rep.gains_name}: max Re = {rep.max_real_part:+.3f} {unit_re} ({verdict})"))
        for z in ev:  # each value written once: in the zoom if it is there, else in the full view
            if z.imag < 0:
                continue
            ax = zoom if abs(z.real) <= half else full
            ax.annotate(
                _pole_text(complex(z)),
                (z.real, z.imag),
                textcoords="offset points",
                xytext=(6, 6 + 11 * k),
                fontsize=7,
                color=f"C{k}",
            )
    full.set_xlim(*_limits(allev.real, 0.15))
    full.set_ylim(*_limits(allev.imag, 0.18))
    zim = np.concatenate(near) if any(a.size for a in near) else np.zeros(1)
    right = float(np.max(zim.real, initial=0.0))
    zoom.set_xlim(-1.2 * half, max(0.3 * half, right + 0.6 * half))  # room for the value's text
    zoom.set_ylim(*_limits(np.concatenate([zim.imag, -zim.imag]), 0.18))
    for ax in (full, zoom):
        ax.axvline(0, color="k", lw=0.8)
        ax.axhline(0, color="k", lw=0.5)
        ax.axvspan(0, ax.get_xlim()[1], color="#b00020", alpha=0.06, lw=0)
        ax.set_xlabel(f"Re [{unit_re}]")
        ax.grid(True, alpha=0.3)
    full.set_ylabel(f"Im [{unit_im}]")
    full.set_title("all eigenvalues (right half-plane shaded)", fontsize=10)
    zoom.set_title(f"zoom on the slowest eigenvalues (|Re| ≤ {half:.3g} {unit_re})", fontsize=10)
    struct = Line2D([], [], marker="s", color="0.4", alpha=0.5, ls="none", ms=5)
    fig.legend(
        [h for h, _ in handles] + [struct],
        [t for _, t in handles] + ["structural zero eigenvalue (two integrators on one input), excluded"],
        loc="outside lower center",
        ncols=2,
        fontsize=8,
    )
    fig.suptitle("Closed-loop eigenvalues of the loop linearised about the hanging rest", fontsize=11)
    return fig
