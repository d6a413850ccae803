"""Figures of the controller comparison (:mod:`gantrylab.studies.compare`): x, theta and F overlaid, robustness.

Drawn on :class:`matplotlib.figure.Figure` objects (no pyplot) from a computed
:class:`~gantrylab.studies.compare.run.Comparison`; nothing is computed here.
"""

from __future__ import annotations

import math

import numpy as np

from gantrylab.plotting import LIMIT_STYLE

__all__ = ["COINCIDE", "coinciding", "overlay_plot", "robustness_plot"]

_STYLE = {  # colour, line style per controller (stable across figures)
    "pid": ("#8c564b", "-"),
    "lqr": ("#e377c2", "-"),
    "unshaped+lqr": ("#7f7f7f", "-"),
    "zv+lqr": ("#1f77b4", "-"),
    "zvd+lqr": ("#2ca02c", "-"),
    "ei+lqr": ("#ff7f0e", "-"),
    "2ei+lqr": ("#9467bd", "-"),
    "to+lqr": ("#17becf", "--"),
    "time-optimal": ("#000000", "-"),
    "flatness": ("#bcbd22", "-."),
    "mpc": ("#d62728", "-."),
    "mpc+flat": ("#d62728", ":"),
    "unshaped": ("#7f7f7f", ":"),
    "zv": ("#1f77b4", ":"),
    "zvd": ("#2ca02c", ":"),
    "ei": ("#ff7f0e", ":"),
    "2ei": ("#9467bd", ":"),
}


def _style(name):
    return _STYLE.get(name, ("#333333", "-"))


#: Markers that set apart a curve lying on another one (in the order the overlaps are found).
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "<", ">", "h", "p")

#: Two curves closer than this fraction of the panel's data range everywhere are drawn as coinciding.
COINCIDE = 0.015


def coinciding(
    curves: dict[str, tuple[np.ndarray, np.ndarray]], t_max: float, tol: float = COINCIDE, n: int = 2000
) -> list[tuple[str, str]]:
    """Pairs of curves that lie on each other over ``[0, t_max]``, by name, in the order given.

    Parameters
    ----------
    curves : dict
        ``name -> (t, y)``; the curves may have different time grids (they are compared at ``n``
        common times, linearly interpolated).
    t_max : float
        End of the drawn window [s].
    tol : float, default :data:`COINCIDE`
        Largest difference, as a fraction of the range of all curves, for two curves to coincide.
    n : int
        Number of comparison times.
    """
    tg = np.linspace(0.0, t_max, n)
    ys = {k: np.interp(tg, t, y) for k, (t, y) in curves.items()}
    if not ys:
        return []
    span = max(float(np.ptp(v)) for v in ys.values()) or 1.0
    names = list(ys)
    return [
        (a, b)
        for i, a in enumerate(names)
        for b in names[i + 1 :]
        if float(np.max(np.abs(ys[a] - ys[b]))) <= tol * span
    ]


def _threshold(ax, y, text=None):
    """A threshold line in the neutral :data:`LIMIT_STYLE`, labelled (if ``text``) beyond the right spine."""
    ax.axhline(y, **LIMIT_STYLE, zorder=1)
    if text:
        ax.annotate(
            text,
            (1.0, y),
            xycoords=("axes fraction", "data"),
            xytext=(3, 0),
            textcoords="offset points",
            ha="left",
            va="center",
            fontsize=7,
            color=LIMIT_STYLE["color"],
        )


def overlay_plot(
    comp,
    crane: str,
    d: float,
    *,
    labels: dict[str, str],
    crane_label: str,
    x_band: float | None = None,
    theta_band_deg: float | None = None,
):
    """x(t), x(t) − d near the target, θ(t) and F(t) of every controller on the nominal plant.

    Curves that lie on each other (closer than :data:`COINCIDE` of the panel's range over the
    drawn window) are both drawn, the later one with markers, and the legend says which coincide.

    Parameters
    ----------
    comp : Comparison
        With the traces of the nominal runs.
    crane : str
        The crane's key in the comparison.
    d : float
        Distance [m].
    labels : dict
        Legend label of every controller, by registry name.
    crane_label : str
        The crane's name in the title.
    x_band : float, optional
        Half-width of the arrival band [m] (default: the comparison's ``x_band_m``, else 2 mm).
    theta_band_deg : float, optional
        Sway bound of the arrival [°] (default: the comparison's ``theta_band_deg``, else 0.1°).
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    band = float(x_band if x_band is not None else comp.options.get("x_band_m", 2e-3))
    th_band = float(theta_band_deg if theta_band_deg is not None else comp.options.get("theta_band_deg", 0.1))
    runs = [comp.get(crane, d, "nominal", n) for n in comp.options["controllers"]]
    runs = [r for r in runs if r is not None and r.status == "ok" and r.trace is not None]
    t_opt = comp.optima[f"{crane}/d={d:g}/nominal"]["nominal_s"]
    finite = [r.metrics["move_time_s"] for r in runs if math.isfinite(r.metrics["move_time_s"])]
    t_max = min(comp.options["t_end_s"], max([3.0 * t_opt] + [1.15 * v for v in finite]))
    signals = (("x", 1.0), ("theta", 180.0 / math.pi), ("F", 1.0))
    panel_names = {"x": "x", "theta": "θ", "F": "F"}
    same: dict[str, list[tuple[str, str]]] = {}  # later controller -> [(signal, earlier controller)]
    for sig, k in signals:
        for a, b in coinciding({r.controller: (r.trace["t"], k * r.trace[sig]) for r in runs}, t_max):
            same.setdefault(b, []).append((sig, a))
    marker = {name: _MARKERS[i % len(_MARKERS)] for i, name in enumerate(same)}
    fig = Figure(figsize=(10.5, 10.0), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True, gridspec_kw={"height_ratios": [1.0, 0.8, 1.0, 1.0]})
    ax_x, ax_e, ax_th, ax_f = axes
    emm = 5.0 * band * 1e3
    handles, texts = [], []
    for r in runs:
        c, ls = _style(r.controller)
        tr = r.trace
        sel = tr["t"] <= t_max
        lw = 2.0 if r.controller == "time-optimal" else 1.3
        mk = {}
        if r.controller in marker:
            mk = {"marker": marker[r.controller], "ms": 4.5, "mfc": "none", "mew": 1.0, "markevery": 0.06}
        mt = r.metrics["move_time_s"]
        lab = f"{labels[r.controller]}: " + (f"{mt:.3f} s" if math.isfinite(mt) else "not arrived")
        if r.controller in same:
            by: dict[str, list[str]] = {}
            for sig, other in same[r.controller]:
                by.setdefault(labels[other], []).append(panel_names[sig])
            lab += "; " + "; ".join(f"{', '.join(v)} on {o}" for o, v in by.items())
        t = tr["t"][sel]
        (h,) = ax_x.plot(t, tr["x"][sel], color=c, ls=ls, lw=lw, **mk)
        ax_e.plot(t, (tr["x"][sel] - d) * 1e3, color=c, ls=ls, lw=lw, **mk)
        ax_th.plot(t, np.degrees(tr["theta"][sel]), color=c, ls=ls, lw=lw, **mk)
        ax_f.plot(t, tr["F"][sel], color=c, ls=ls, lw=lw, **mk)
        handles.append(h)
        texts.append(lab)
    for ax, lo, hi in ((ax_x, d - band, d + band), (ax_e, -band * 1e3, band * 1e3)):
        ax.axhspan(lo, hi, color="0.75", alpha=0.6, lw=0, zorder=0)
    ax_x.set_ylabel("cart position x [m]")
    ax_e.set_ylim(-emm, emm)
    ax_e.set_ylabel(f"x − d [mm]\n(zoom: ±{emm:g} mm)")
    ax_th.axhline(0.0, color="k", lw=0.5)
    ax_th.set_ylabel(r"sway $\theta$ [°]")
    fl = comp.options["force_limit_N"]
    _threshold(ax_f, fl, f"+{fl:g} N")
    _threshold(ax_f, -fl, f"−{fl:g} N")
    ax_f.set_ylabel("force F [N]")
    ax_f.set_xlabel("t [s]")
    ax_f.set_xlim(0.0, t_max)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    from matplotlib.patches import Patch

    handles += [Patch(fc="0.75", alpha=0.6, lw=0), Line2D([], [], **LIMIT_STYLE)]
    texts += [f"arrival band x = d ± {band * 1e3:g} mm", f"force limit ±{fl:g} N"]
    fig.legend(
        handles,
        texts,
        loc="outside lower center",
        ncols=2,
        fontsize=8,
        title="controller: move time (markers: a curve lying on another one)",
        title_fontsize=8,
    )
    fig.suptitle(
        f"{d:g} m move, {crane_label}, nominal plant; time-optimal T* = {t_opt:.3f} s\n"
        f"grey band: x = d ± {band * 1e3:g} mm (move time: inside it with |θ| < {th_band:g}° to the end "
        "of the run)",
        fontsize=10,
    )
    return fig


def robustness_plot(
    comp, crane: str, d: float, *, labels: dict[str, str], crane_label: str, sway_thresholds=(0.1, 0.5)
):
    """Residual sway and move time / T* against the l and m1 factors, one line per controller.

    Each controller has its own marker, so that points lying on each other stay apart; lines that
    coincide over all factors are named in the legend.

    Parameters
    ----------
    comp : Comparison
        The comparison.
    crane : str
        The crane's key in the comparison.
    d : float
        Distance [m].
    labels : dict
        Legend label of every controller, by registry name.
    crane_label : str
        The crane's name in the title.
    sway_thresholds : (float, float)
        The residual sways [°] drawn as thresholds (default 0.1° and 0.5°).
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    params = list(dict.fromkeys(p for p, _ in comp.options["perturbations"]))
    fig = Figure(figsize=(1.5 + 4.8 * len(params), 8.6), layout="constrained")
    axes = fig.subplots(2, len(params), squeeze=False, sharey="row")
    missing = set()
    names = [
        n
        for n in comp.options["controllers"]
        if (r := comp.get(crane, d, "nominal", n)) is not None and r.status == "ok"
    ]
    marker = {name: _MARKERS[i % len(_MARKERS)] for i, name in enumerate(names)}
    series = {}
    for j, par in enumerate(params):
        facs = sorted({1.0} | {f for p, f in comp.options["perturbations"] if p == par})
        for name in names:
            c, ls = _style(name)
            res, rat = [], []
            for f in facs:
                r = comp.get(crane, d, "nominal" if f == 1.0 else f"{par} x{f:g}", name)
                ok = r is not None and r.status == "ok"
                res.append(max(r.metrics["residual_sway_deg"], 1e-6) if ok else np.nan)
                v = (
                    (r.metrics["ratio_own"] if r.metrics["ratio_own"] is not None else r.metrics["ratio_nominal"])
                    if ok
                    else np.nan
                )
                if ok and not math.isfinite(v):
                    missing.add(labels[name])
                    v = np.nan
                rat.append(v)
            series.setdefault(name, []).append((np.log10(res), np.asarray(rat, dtype=float)))
            for row, y in ((0, res), (1, rat)):
                axes[row, j].plot(facs, y, color=c, ls=ls, marker=marker[name], ms=5, mfc="none", mew=1.1, lw=1.3)
        unit = {"l": "rope length l", "m1": "sphere mass m1"}.get(par, par)
        axes[0, j].set_title(f"{unit} × factor (designed on factor 1)", fontsize=10)
        axes[1, j].set_xlabel(f"{unit}: actual / design value")
        for ax in axes[:, j]:
            ax.set_xticks(facs)
            ax.grid(True, alpha=0.3, which="both")
            ax.axvline(1.0, color="0.6", lw=0.8)

    # lines lying on each other over every factor and both rows, within COINCIDE of each panel's range
    def span(j, row):
        v = np.concatenate([series[n][j][row] for n in names])
        v = v[np.isfinite(v)]
        return float(np.ptp(v)) if v.size and np.ptp(v) > 0 else 1.0

    spans = [[span(j, row) for row in (0, 1)] for j in range(len(params))]
    same: dict[str, dict[str, list[str]]] = {}  # later controller -> earlier one -> rows it lies on
    rows = ("residual sway", "move time")
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            for row in (0, 1):
                close, seen = True, False  # lines with no point at all do not lie on each other
                for j in range(len(params)):
                    u, v = series[a][j][row], series[b][j][row]
                    both = np.isfinite(u) & np.isfinite(v)
                    seen = seen or bool(both.any())
                    if np.any(np.isfinite(u) != np.isfinite(v)) or (
                        both.any() and np.max(np.abs(u[both] - v[both])) > COINCIDE * spans[j][row]
                    ):
                        close = False
                if close and seen:
                    same.setdefault(b, {}).setdefault(a, []).append(rows[row])
    axes[0, 0].set_yscale("log")
    axes[0, 0].set_ylabel("residual sway [°] (log)")
    for j, ax in enumerate(axes[0]):
        last = j == len(params) - 1
        for v in sway_thresholds:
            _threshold(ax, v, f"{v:.3g}°" if last else None)
    own = comp.options.get("own_optimum", True)
    axes[1, 0].set_ylabel("move time / T* of " + ("that plant" if own else "the nominal plant"))
    for j, ax in enumerate(axes[1]):
        _threshold(ax, 1.3, "1.3" if j == len(params) - 1 else None)
    handles = [
        Line2D([], [], color=_style(n)[0], ls=_style(n)[1], marker=marker[n], ms=5, mfc="none", mew=1.1, lw=1.3)
        for n in names
    ] + [Line2D([], [], **LIMIT_STYLE)]
    texts = [
        labels[n] + "".join(f"; {' and '.join(r)} on {labels[o]}" for o, r in same.get(n, {}).items()) for n in names
    ]
    texts.append(f"thresholds: residual sway {' and '.join(f'{v:.3g}°' for v in sway_thresholds)}, move time 1.3 T*")
    fig.legend(
        handles,
        texts,
        loc="outside lower center",
        ncols=3 if len(params) == 1 else 4,
        fontsize=8,
        title="controller",
        title_fontsize=8,
    )
    import textwrap

    note = (
        (f"not arrived within {comp.options['t_end_s']:g} s (no point): " + ", ".join(sorted(missing)))
        if missing
        else ""
    )
    title = (
        f"Robustness, {d:g} m move, {crane_label}\n"
        "top: residual sway after the planned end of the move (log; 1e-6° floor); bottom: move time / T*"
    )
    if note:
        title += "\n" + "\n".join(textwrap.wrap(note, 60 + 50 * (len(params) - 1)))
    fig.suptitle(title, fontsize=10)
    return fig
