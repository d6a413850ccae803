"""Figures of the controller comparison (:mod:`gantrylab.studies.compare`): x, theta and F overlaid, robustness.

Drawn on :class:`matplotlib.figure.Figure` objects (no pyplot) from a computed
:class:`~gantrylab.studies.compare.run.Comparison`; nothing is computed here.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["overlay_plot", "robustness_plot"]

_STYLE = {  # colour, line style per controller (stable across figures)
    "pid": ("#8c564b", "-"), "lqr": ("#e377c2", "-"), "unshaped+lqr": ("#7f7f7f", "-"),
    "zv+lqr": ("#1f77b4", "-"), "zvd+lqr": ("#2ca02c", "-"), "ei+lqr": ("#ff7f0e", "-"),
    "2ei+lqr": ("#9467bd", "-"), "to+lqr": ("#17becf", "--"), "time-optimal": ("#000000", "-"),
    "flatness": ("#bcbd22", "-."), "mpc": ("#d62728", "-."), "mpc+flat": ("#d62728", ":"),
    "unshaped": ("#7f7f7f", ":"), "zv": ("#1f77b4", ":"), "zvd": ("#2ca02c", ":"), "ei": ("#ff7f0e", ":"),
    "2ei": ("#9467bd", ":"),
}


def _style(name):
    return _STYLE.get(name, ("#333333", "-"))



def overlay_plot(comp, crane: str, d: float, *, labels: dict[str, str], crane_label: str):
    """x(t), θ(t) and F(t) of every controller on the nominal plant of one crane and distance.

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
    """
    from matplotlib.figure import Figure

    runs = [comp.get(crane, d, "nominal", n) for n in comp.options["controllers"]]
    runs = [r for r in runs if r is not None and r.status == "ok" and r.trace is not None]
    t_opt = comp.optima[f"{crane}/d={d:g}/nominal"]["nominal_s"]
    finite = [r.metrics["move_time_s"] for r in runs if math.isfinite(r.metrics["move_time_s"])]
    t_max = min(comp.options["t_end_s"], max([3.0 * t_opt] + [1.15 * v for v in finite]))
    fig = Figure(figsize=(10.5, 8.2), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    for r in runs:
        c, ls = _style(r.controller)
        tr = r.trace
        sel = tr["t"] <= t_max
        lw = 2.0 if r.controller == "time-optimal" else 1.3
        mt = r.metrics["move_time_s"]
        lab = f"{labels[r.controller]}: " + (f"{mt:.3f} s" if math.isfinite(mt) else "not arrived")
        axes[0].plot(tr["t"][sel], tr["x"][sel], color=c, ls=ls, lw=lw, label=lab)
        axes[1].plot(tr["t"][sel], np.degrees(tr["theta"][sel]), color=c, ls=ls, lw=lw)
        axes[2].plot(tr["t"][sel], tr["F"][sel], color=c, ls=ls, lw=lw)
    axes[0].axhspan(d - 2e-3, d + 2e-3, color="0.85", zorder=0)
    axes[0].axhline(d, color="0.3", lw=0.7, ls=":")
    axes[0].set_ylabel("cart position x [m]")
    axes[1].axhline(0.0, color="k", lw=0.5)
    axes[1].set_ylabel(r"sway $\theta$ [°]")
    fl = comp.options["force_limit_N"]
    for y in (fl, -fl):
        axes[2].axhline(y, color="#b00020", lw=0.8, ls="--")
    axes[2].set_ylabel(f"force F [N]\n(dashed: ±{fl:g} N limit)")
    axes[2].set_xlabel("t [s]")
    axes[2].set_xlim(0.0, t_max)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.legend(loc="outside lower center", ncols=3, fontsize=8, title="controller: move time", title_fontsize=8)
    fig.suptitle(f"{d:g} m move, {crane_label}, nominal plant; time-optimal T* = {t_opt:.3f} s\n"
                 "grey band: x = d ± 2 mm (move time: inside it with |θ| < 0.1° to the end of the run)", fontsize=10)
    return fig


def robustness_plot(comp, crane: str, d: float, *, labels: dict[str, str], crane_label: str):
    """Residual sway and move time / T* against the l and m1 factors, one line per controller.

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
    """
    from matplotlib.figure import Figure

    params = list(dict.fromkeys(p for p, _ in comp.options["perturbations"]))
    fig = Figure(figsize=(1.5 + 4.8 * len(params), 8.0), layout="constrained")
    axes = fig.subplots(2, len(params), squeeze=False, sharey="row")
    missing = set()
    names = [n for n in comp.options["controllers"]
             if (r := comp.get(crane, d, "nominal", n)) is not None and r.status == "ok"]
    for j, par in enumerate(params):
        facs = sorted({1.0} | {f for p, f in comp.options["perturbations"] if p == par})
        for name in names:
            c, ls = _style(name)
            res, rat = [], []
            for f in facs:
                r = comp.get(crane, d, "nominal" if f == 1.0 else f"{par} x{f:g}", name)
                ok = r is not None and r.status == "ok"
                res.append(max(r.metrics["residual_sway_deg"], 1e-6) if ok else np.nan)
                v = (r.metrics["ratio_own"] if r.metrics["ratio_own"] is not None else r.metrics["ratio_nominal"]) \
                    if ok else np.nan
                if ok and not math.isfinite(v):
                    missing.add(labels[name])
                    v = np.nan
                rat.append(v)
            lab = labels[name] if j == 0 else None
            axes[0, j].plot(facs, res, color=c, ls=ls, marker="o", ms=4, lw=1.3, label=lab)
            axes[1, j].plot(facs, rat, color=c, ls=ls, marker="o", ms=4, lw=1.3)
        unit = {"l": "rope length l", "m1": "sphere mass m1"}.get(par, par)
        axes[0, j].set_title(f"{unit} × factor (designed on factor 1)", fontsize=10)
        axes[1, j].set_xlabel(f"{unit}: actual / design value")
        for ax in axes[:, j]:
            ax.set_xticks(facs)
            ax.grid(True, alpha=0.3, which="both")
            ax.axvline(1.0, color="0.6", lw=0.8)
    axes[0, 0].set_yscale("log")
    axes[0, 0].set_ylabel("residual sway [°] (log)")
    for ax in axes[0]:
        ax.axhline(0.1, color="#b00020", lw=0.8, ls="--")
        ax.axhline(0.5, color="#b00020", lw=0.8, ls=":")
    axes[0, -1].text(0.99, 0.02, "dashed 0.1°, dotted 0.5°", transform=axes[0, -1].transAxes, ha="right",
                     va="bottom", fontsize=8, color="#b00020")
    own = comp.options.get("own_optimum", True)
    axes[1, 0].set_ylabel("move time / T* of " + ("that plant" if own else "the nominal plant"))
    for ax in axes[1]:
        ax.axhline(1.3, color="#b00020", lw=0.8, ls="--")
    axes[1, -1].text(0.99, 0.98, "dashed: 1.3", transform=axes[1, -1].transAxes, ha="right", va="top", fontsize=8,
                     color="#b00020")
    fig.legend(loc="outside lower center", ncols=3 if len(params) == 1 else 4, fontsize=8, title="controller",
               title_fontsize=8)
    import textwrap

    note = (f"not arrived within {comp.options['t_end_s']:g} s (no point): " + ", ".join(sorted(missing))) \
        if missing else ""
    title = (f"Robustness, {d:g} m move, {crane_label}\n"
             "top: residual sway after the planned end of the move (log; 1e-6° floor); bottom: move time / T*")
    if note:
        title += "\n" + "\n".join(textwrap.wrap(note, 60 + 50 * (len(params) - 1)))
    fig.suptitle(title, fontsize=10)
    return fig


# ------------------------------------------------------------------------------------------ writing
