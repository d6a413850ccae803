"""Figures of a sweep: histograms of the key metrics, and each metric against each varied field.

Like :mod:`gantrylab.plotting`, every function draws on a new
:class:`matplotlib.figure.Figure` (no pyplot, no global state) and returns it;
:func:`save_sweep_figures` writes them atomically.  Imported only when figures
are made (``import gantrylab.studies.sweep`` does not import matplotlib).
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from gantrylab.io import write_bytes

__all__ = ["histogram_figure", "scatter_figure", "save_sweep_figures", "MAX_SCATTER_POINTS"]

#: Largest number of points drawn in one scatter panel (an even subsample beyond it).
MAX_SCATTER_POINTS = 20_000

_LABEL = {
    "residual_sway_deg": ("Residual sway", "max |θ| after T + delay [deg]"),
    "max_sway_deg": ("Maximum sway", "max |θ| [deg]"),
    "overshoot_percent": ("Overshoot", "overshoot of the cart [% of d]"),
    "settling_time_s": ("Settling time", "settling time (±band of d) [s]"),
    "max_force_N": ("Maximum force", "max |F| [N]"),
}
_IN, _OUT, _BOUND = "#1f77b4", "#d62728", "#d62728"


def _panels(n: int, height: float, ncol: int = 3):
    """A figure with ``n`` panels in rows of ``ncol`` (the unused cells hidden) and its axes, flat."""
    nrow = math.ceil(n / ncol)
    fig = Figure(figsize=(4.3 * ncol, height * nrow), layout="constrained")
    axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes


def _metric_label(m: str, units: dict) -> str:
    return _LABEL.get(m, (m, f"{m} [{units.get(m, '')}]"))[1]


def _field_label(name: str, fields: dict) -> str:
    desc, unit = fields[name]
    return f"{name}: {desc} [{unit}]"


def _valid(df, m):
    ok = df["status"].to_numpy() == 1
    v = df[m].to_numpy()[ok]
    return v[~np.isnan(v)]


def histogram_figure(df, summary: dict, metrics, units: dict, title: str = "") -> Figure:
    """Histograms of the key metrics, the sway bound marked, and the residual sway's empirical CDF.

    Parameters
    ----------
    df : pandas.DataFrame
        The rows of the sweep.
    summary : dict
        From :func:`gantrylab.studies.sweep.summarize` (for the bound and the counts).
    metrics : sequence of str
        Metric columns, one panel each.
    units : dict
        Units of the metrics.
    title : str
        Figure title.
    """
    bound = summary["sway_bound_deg"]
    panels = list(metrics) + ["ecdf"]
    fig, axes = _panels(len(panels), 3.3)
    for ax, m in zip(axes, panels):
        if m == "ecdf":
            v = np.sort(_valid(df, "residual_sway_deg"))
            n_all = len(df)
            if v.size:
                ax.step(v, np.arange(1, v.size + 1) / n_all, where="post", color=_IN, lw=1.4)
                ax.set_xscale("log" if v.min() > 0 and v.max() / v.min() > 100 else "linear")
            ax.axvline(bound, color=_BOUND, ls="--", lw=1.2, label=f"bound {bound:g}°")
            w = summary["within_sway_bound"]
            ax.axhline(w["fraction"], color="0.4", ls=":", lw=1.0, label=f"{100 * w['fraction']:.1f} % of runs within")
            ax.set_ylim(0, 1.02)
            ax.set_xlabel(_metric_label("residual_sway_deg", units))
            ax.set_ylabel("fraction of runs ≤ value")
            ax.set_title("Residual sway: cumulative distribution")
            ax.legend(loc="lower right", fontsize=8)
            ax.grid(True, alpha=0.3)
            continue
        v = _valid(df, m)
        fin = v[np.isfinite(v)]
        name = _LABEL.get(m, (m, ""))[0]
        unit = units.get(m, "")
        log = _wide(fin)
        if fin.size:
            lo, hi = float(fin.min()), float(fin.max())
            if hi - lo <= 1e-12 * max(1.0, abs(hi)):
                pad = 0.05 * abs(hi) if hi != 0 else 1e-9
                lo, hi = lo - pad, hi + pad
            nb = min(60, max(10, int(np.sqrt(fin.size))))
            bins = np.geomspace(lo, hi, nb + 1) if log else np.linspace(lo, hi, nb + 1)
            ax.hist(fin, bins=bins, color=_IN, alpha=0.8, edgecolor="white", linewidth=0.3)
            if log:
                ax.set_xscale("log")
        else:
            ax.text(0.5, 0.5, "no finite values", ha="center", va="center", transform=ax.transAxes)
        notes = []
        if v.size - fin.size:
            notes.append(f"{v.size - fin.size} runs not finite (never settled), not shown")
        n_failed = int((df["status"].to_numpy() != 1).sum())
        if n_failed:
            notes.append(f"{n_failed} failed runs not shown")
        if m == "residual_sway_deg":
            note = _bound_line(ax, bound, fin, log, vertical=True)
            if note:
                notes.append(note)
        if notes:
            ax.text(
                0.98,
                0.80 if ax.get_legend() else 0.97,
                "\n".join(notes),
                ha="right",
                va="top",
                transform=ax.transAxes,
                fontsize=7.5,
                color="0.3",
            )
        s = summary["metrics"][m]
        ax.set_title(f"{name}: median {_fmt(s['q50'])} {unit}, 95 % of runs ≤ {_fmt(s['q95'])} {unit}", fontsize=9.5)
        ax.set_xlabel(_metric_label(m, units))
        ax.set_ylabel("runs")
        ax.grid(True, alpha=0.3)
    w = summary["within_sway_bound"]
    fig.suptitle(
        (title + "\n" if title else "")
        + f"{summary['runs']} runs: {100 * w['fraction']:.1f} % with residual sway ≤ {bound:g}°, "
        f"{summary['failed']} failed"
    )
    return fig


def _fmt(x) -> str:
    return "inf" if x is None else f"{x:.3g}"


def _wide(v) -> bool:
    """Positive values spanning more than two decades: draw them on a log axis."""
    v = v[np.isfinite(v)]
    return bool(v.size > 1 and v.min() > 0 and v.max() / v.min() > 100)


def _bound_line(ax, bound, values, log, vertical):
    """Draw the sway bound when the axis can show it with the data readable; else return a note."""
    v = values[np.isfinite(values)]
    near = True
    if v.size and not log:
        lo, hi = float(v.min()), float(v.max())
        span = max(hi - lo, 1e-12)
        near = lo - 2 * span <= bound <= hi + 2 * span
    if near:
        (ax.axvline if vertical else ax.axhline)(bound, color=_BOUND, ls="--", lw=1.2, label=f"bound {bound:g}°")
        if vertical:
            ax.legend(loc="upper right", fontsize=8)
        return ""
    where = "below" if v.size and v.max() <= bound else ("above" if v.size and v.min() > bound else "around")
    return f"bound {bound:g}° off the axis: all runs {where} it"


def _subsample(n: int) -> np.ndarray:
    if n <= MAX_SCATTER_POINTS:
        return np.arange(n)
    return np.linspace(0, n - 1, MAX_SCATTER_POINTS).round().astype(int)


def scatter_figure(
    df, summary: dict, field: str, metrics, units: dict, *, kind: str, label: str, title: str = "", groups=None
) -> Figure:
    """Each metric against one varied field, with the median of the metric along the field.

    Points are coloured by group (the grid points of the *other* grid fields,
    when there are a few) or else by whether the run's residual sway is within
    the bound; runs outside the bound are crosses.  A line shows the median in
    bins of the field (per value for a grid field), per group; the
    residual-sway panel shows the bound.

    Parameters
    ----------
    df : pandas.DataFrame
        The rows.
    summary : dict
        From :func:`gantrylab.studies.sweep.summarize`.
    field : str
        The varied field (a column).
    metrics : sequence of str
        One panel each.
    units : dict
        Units of the metrics.
    kind : str
        The field's distribution (``"grid"``, ``"loguniform"``, ...).
    label : str
        The field's axis label, with its unit.
    title : str
        Figure title.
    groups : (ndarray of int, list of str), optional
        Group of every run and the groups' labels.
    """
    bound = summary["sway_bound_deg"]
    ok = df["status"].to_numpy() == 1
    n = len(df)
    show = np.zeros(n, bool)
    show[_subsample(n)] = True
    x_all = df[field].to_numpy()
    inside = ok & (df["residual_sway_deg"].to_numpy() <= bound)
    if groups is None:
        codes, glabels = np.zeros(n, int), [None]
    else:
        codes, glabels = groups
    fig, axes = _panels(len(metrics), 3.2)
    log_x = kind == "loguniform" or (kind == "grid" and x_all.min() > 0 and x_all.max() / x_all.min() > 50)
    xlim = _limits(x_all, log_x)
    legend = {}
    for ax, m in zip(axes, metrics):
        y_all = df[m].to_numpy()
        good = show & ok & np.isfinite(y_all)
        for g, glabel in enumerate(glabels):
            in_g = codes == g
            color = _IN if glabel is None else f"C{g % 10}"
            pin, pout = good & in_g & inside, good & in_g & ~inside
            if pin.any():
                h = ax.scatter(x_all[pin], y_all[pin], s=6, alpha=0.45, color=color, lw=0, rasterized=True)
                legend.setdefault(glabel or f"residual sway ≤ {bound:g}°", h)
            if pout.any():
                h = ax.scatter(
                    x_all[pout],
                    y_all[pout],
                    s=10,
                    alpha=0.6,
                    color=_OUT if glabel is None else color,
                    marker="x",
                    lw=0.8,
                    rasterized=True,
                )
                legend.setdefault(f"residual sway > {bound:g}°", h if glabel is None else _cross())
            xs, med = _binned_median(x_all[ok & in_g], y_all[ok & in_g], kind, log_x)
            if xs.size:
                ax.plot(
                    xs,
                    med,
                    color="k" if glabel is None else color,
                    lw=1.6,
                    path_effects=None if glabel is None else _outline(),
                )
        log_y = _wide(y_all[ok])
        if log_y:
            ax.set_yscale("log")
        notes = []
        if m == "residual_sway_deg":
            note = _bound_line(ax, bound, y_all[ok], log_y, vertical=False)
            if note:
                notes.append(note)
            else:
                legend.setdefault(f"bound {bound:g}°", ax.get_lines()[-1])
        n_inf = int((ok & ~np.isfinite(y_all)).sum())
        if n_inf:
            notes.append(f"{n_inf} runs not finite (never settled), not shown")
        if notes:
            ax.text(
                0.98, 0.97, "\n".join(notes), ha="right", va="top", transform=ax.transAxes, fontsize=7.5, color="0.3"
            )
        if log_x:
            ax.set_xscale("log")
        if xlim is not None:
            ax.set_xlim(*xlim)  # the same range on every panel, whatever the finite values of the metric
        ax.set_xlabel(label)
        ax.set_ylabel(_metric_label(m, units))
        ax.set_title(_LABEL.get(m, (m, ""))[0], fontsize=10)
        ax.grid(True, alpha=0.3)
    from matplotlib.lines import Line2D

    legend["median" if groups is None else "median of each group"] = Line2D([], [], color="k", lw=1.6)
    first = [k for k in legend if k in glabels] + [k for k in legend if k not in glabels]
    fig.legend(
        [legend[k] for k in first],
        first,
        loc="outside lower center",
        ncol=min(6, len(first)),
        fontsize=8,
        markerscale=2,
    )
    shown = f" ({int(show.sum())} of {n} runs drawn)" if show.sum() < n else ""
    fig.suptitle((title + "\n" if title else "") + f"Metrics against {field}{shown}")
    return fig


def _limits(x, log: bool):
    """Axis range of the field's values with a 3 % margin (in log space on a log axis)."""
    x = x[np.isfinite(x)]
    if not x.size:
        return None
    lo, hi = float(x.min()), float(x.max())
    if log:
        a, b = np.log10(lo), np.log10(hi)
        pad = 0.03 * (b - a) if b > a else 0.05
        return 10 ** (a - pad), 10 ** (b + pad)
    pad = 0.03 * (hi - lo) if hi > lo else 0.05 * max(abs(hi), 1e-12)
    return lo - pad, hi + pad


def _cross():
    from matplotlib.lines import Line2D

    return Line2D([], [], color="0.3", marker="x", lw=0, markersize=4)


def _outline():
    from matplotlib import patheffects

    return [patheffects.Stroke(linewidth=3.2, foreground="k"), patheffects.Normal()]


def _binned_median(x, y, kind, log_x):
    keep = ~np.isnan(y)
    x, y = x[keep], y[keep]
    if x.size == 0:
        return np.array([]), np.array([])
    values = np.unique(x)
    if kind == "grid" or values.size <= 12:
        med = np.array([np.quantile(y[x == v], 0.5, method="inverted_cdf") for v in values])
        return values, med
    nb = int(min(25, max(5, x.size // 40)))
    edges = np.quantile(x, np.linspace(0, 1, nb + 1))
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, nb - 1)
    xs, med = [], []
    for b in range(nb):
        sel = idx == b
        if sel.sum() >= 5:
            xs.append(np.sqrt(edges[b] * edges[b + 1]) if log_x else 0.5 * (edges[b] + edges[b + 1]))
            med.append(np.quantile(y[sel], 0.5, method="inverted_cdf"))
    return np.array(xs), np.array(med, dtype=float)


def _groups(df, spec, field: str, fields: dict, most: int = 8):
    """Runs grouped by the grid points of the grid fields other than ``field`` (None: none, or too many)."""
    others = [k for k in spec.grid_fields if k != field]
    if not others:
        return None
    keys = df[others].to_numpy()
    uniq, codes = np.unique(keys, axis=0, return_inverse=True)
    if len(uniq) > most:
        return None
    labels = [", ".join(f"{k} = {v:.4g} {fields[k][1]}" for k, v in zip(others, row)) for row in uniq]
    return codes.reshape(-1), labels


def _safe_name(field: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in field)


def save_sweep_figures(
    df, summary: dict, spec, out: Path, units: dict, metrics, *, fields: dict, formats=("png",), dpi: int = 130
) -> list[Path]:
    """Write ``hist.png`` and one ``scatter-FIELD.png`` per varied field; return the paths.

    Parameters
    ----------
    df : pandas.DataFrame
        Every run of the sweep.
    summary : dict
        The sweep's summary.
    spec : SweepSpec
        The sweep (its ``title``, ``vary`` and ``grid_fields``).
    out : Path
        The folder.
    units : dict
        Unit of every column.
    metrics : sequence of str
        One panel each.
    fields : dict
        ``name -> (description, unit)`` of every field that can vary.
    formats : sequence of str, default ("png",)
        Also ``"svg"`` (scatter points are rasterised); each format costs a draw
        (about a second per figure).
    """
    out = Path(out)
    figs = [(histogram_figure(df, summary, metrics, units, spec.title), out / "hist")]
    for name, dist in spec.vary.items():
        figs.append(
            (
                scatter_figure(
                    df,
                    summary,
                    name,
                    metrics,
                    units,
                    kind=dist.kind,
                    label=_field_label(name, fields),
                    title=spec.title,
                    groups=_groups(df, spec, name, fields),
                ),
                out / f"scatter-{_safe_name(name)}",
            )
        )
    paths = []
    for fig, stem in figs:
        for fmt in formats:
            buf = io.BytesIO()
            fig.savefig(
                buf, format=fmt, dpi=dpi, metadata={"Software": "gantrylab"} if fmt == "png" else {"Date": None}
            )
            paths.append(write_bytes(Path(f"{stem}.{fmt}"), buf.getvalue(), fsync=False))
    return paths
