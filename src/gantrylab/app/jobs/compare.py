"""Outputs of the comparison: the table (Markdown, CSV, JSON) and the figures.

Nothing here computes a result: it formats a
:class:`~gantrylab.studies.compare.run.Comparison`.  The figures are drawn by
:mod:`gantrylab.plotting.compare`, each laid out once and written as PNG and
SVG (:func:`save_once`), side by side in forked worker processes; every file
is written atomically.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gantrylab.app.result import JobResult
from gantrylab.errors import OptionError
from gantrylab.io import atomic_path, table_text, write_json, write_table, write_text
from gantrylab.params import CraneParams
from gantrylab.sim.progress import Progress
from gantrylab.studies.compare.controllers import REGISTRY
from gantrylab.studies.compare.run import CRANE_CHOICES, compare
from gantrylab.studies.compare.scaled_run import SWAY_ROBUST_FACTOR
from gantrylab.studies.compare.scenarios import CRANES, LIGHT_B1, PERTURBATIONS

__all__ = [
    "run_compare",
    "CSV_COLUMNS",
    "write_outputs",
    "nominal_table",
    "robustness_table",
    "markdown_table",
    "write_traces_csv",
    "write_robustness_csv",
]

#: CSV columns: (row key, header with unit).
#:
#: :meta hide-value:
CSV_COLUMNS = [
    ("crane", "crane"),
    ("distance_m", "distance [m]"),
    ("plant", "plant"),
    ("parameter", "parameter"),
    ("factor", "factor"),
    ("controller", "controller"),
    ("label", "label"),
    ("status", "status"),
    ("move_time_s", "move time [s]"),
    ("arrived", "arrived"),
    ("optimum_nominal_s", "T* nominal [s]"),
    ("optimum_own_s", "T* own plant [s]"),
    ("ratio_nominal", "move time / T* nominal"),
    ("ratio_own", "move time / T* own plant"),
    ("residual_sway_deg", "residual sway [deg]"),
    ("residual_from_s", "residual measured from [s]"),
    ("max_sway_deg", "max sway [deg]"),
    ("peak_force_N", "peak |F| [N]"),
    ("raw_peak_force_N", "raw peak |F| before clipping [N]"),
    ("time_at_limit_s", "time at the force limit [s]"),
    ("control_energy_N2s", "control energy int F^2 dt [N^2 s]"),
    ("mechanical_work_J", "mechanical work int |F v| dt [J]"),
    ("overshoot_m", "overshoot [m]"),
    ("goes_back_m", "goes back [m]"),
    ("final_position_error_m", "final position error [m]"),
    ("rms_tracking_error_m", "RMS tracking error [m]"),
    ("max_tracking_error_m", "max tracking error [m]"),
    ("reference_residual_sway_deg", "sway reference after the planned end [deg]"),
    ("note", "note"),
    ("seconds", "run wall time [s]"),
]


def _f(v, fmt=".3f", none="-"):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return none
    return format(v, fmt)


def _move(v):
    return "not arrived" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.3f}"


# ------------------------------------------------------------------------------------------ tables
def nominal_table(comp, crane: str, d: float) -> tuple[list[str], list[list]]:
    """Headers and rows of the nominal-plant table of one crane and distance."""
    headers = [
        "controller",
        "move time [s]",
        "/ T*",
        "residual sway [°]",
        "max sway [°]",
        "peak |F| [N]",
        "∫F² dt [N²s]",
        "note",
    ]
    rows = []
    for name in comp.options["controllers"]:
        r = comp.get(crane, d, "nominal", name)
        if r is None:
            continue
        if r.status != "ok":
            rows.append([_label(comp, name), r.status, "-", "-", "-", "-", "-", r.note])
            continue
        m = r.metrics
        rows.append(
            [
                _label(comp, name),
                _move(m["move_time_s"]),
                _f(m["ratio_nominal"], ".2f"),
                _f(m["residual_sway_deg"], ".3g"),
                _f(m["max_sway_deg"], ".3g"),
                _f(m["peak_force_N"], ".3f"),
                _f(m["control_energy_N2s"], ".3g"),
                r.note,
            ]
        )
    return headers, rows


def _label(comp, name: str) -> str:
    """The controller's label: the comparison's own (scaled designs), else the registry's."""
    return comp.options.get("labels", {}).get(name) or REGISTRY[name].label


def _variants(comp):
    return [f"{p} x{f:g}" for p, f in comp.options["perturbations"]]


def robustness_table(comp, crane: str, d: float) -> tuple[list[str], list[list]]:
    """Headers and rows: residual sway and move time / own T* on each perturbed plant."""
    vs = _variants(comp)
    headers = ["controller"] + [f"{v}: residual [°]" for v in vs] + [f"{v}: / T*own" for v in vs]
    rows = []
    for name in comp.options["controllers"]:
        runs = [comp.get(crane, d, v, name) for v in vs]
        if not any(r is not None and r.status == "ok" for r in runs):
            continue
        res = [_f(r.metrics["residual_sway_deg"], ".3g") if r and r.status == "ok" else "-" for r in runs]
        rat = []
        for r in runs:
            if not (r and r.status == "ok"):
                rat.append("-")
            else:
                v = r.metrics["ratio_own"] if r.metrics["ratio_own"] is not None else r.metrics["ratio_nominal"]
                rat.append("not arrived" if not math.isfinite(v) else f"{v:.2f}")
        rows.append([_label(comp, name)] + res + rat)
    return headers, rows


def markdown_table(headers, rows) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |" for r in rows]
    return "\n".join(lines)


#: The columns a comparison of designs scaled to each crane adds: the task of the row (before the note).
#:
#: :meta hide-value:
TASK_COLUMNS = [
    ("force_limit_N", "force limit [N]"),
    ("x_band_m", "position band [m]"),
    ("theta_band_deg", "sway band [deg]"),
]


def _columns(comp) -> list[tuple[str, str]]:
    if not _by_task(comp):
        return CSV_COLUMNS
    at = [k for k, _ in CSV_COLUMNS].index("note")
    return CSV_COLUMNS[:at] + TASK_COLUMNS + CSV_COLUMNS[at:]


def _csv_text(rows: list[dict], columns=CSV_COLUMNS) -> str:
    return table_text([h for _, h in columns], [[r.get(k) for k, _ in columns] for r in rows])


def _by_task(comp) -> bool:
    """Whether the comparison has a task per crane and distance.

    That of :func:`~gantrylab.studies.compare.scaled_run.compare_cranes`.
    """
    return "tasks" in comp.options


def _crane_name(comp, crane: str) -> str:
    return comp.options["crane_labels"][crane] if _by_task(comp) else CRANES[crane]


def _pairs(comp) -> list[tuple[str, float]]:
    """Every (crane, distance) of the comparison, in order."""
    if _by_task(comp):
        out = []
        for key in comp.options["tasks"]:
            crane, _, d = key.partition("/d=")
            out.append((crane, next(x for x in comp.options["distances_m"] if f"{x:g}" == d)))
        return out
    return [(c, d) for c in comp.options["cranes"] for d in comp.options["distances_m"]]


class _CraneView:
    """A comparison seen for one crane and distance: its task's limit, bands and run length as the options."""

    def __init__(self, comp, crane: str, d: float) -> None:
        entry = comp.options["tasks"][f"{crane}/d={d:g}"]
        self._comp = comp
        self.runs, self.optima = comp.runs, comp.optima
        self.options = {
            **comp.options,
            "force_limit_N": entry["task"]["force_limit"],
            "t_end_s": entry["t_end_s"],
            "dt_s": entry["dt_s"],
            "x_band_m": entry["task"]["x_band"],
            "theta_band_deg": math.degrees(entry["task"]["theta_band"]),
        }

    def get(self, crane: str, d: float, variant: str, controller: str):
        return self._comp.get(crane, d, variant, controller)


# ------------------------------------------------------------------------------------------ figures
def write_traces_csv(path: Path, comp, crane: str, d: float) -> Path:
    """The signals of the overlay figure as CSV: every nominal run of one crane and distance, one row per sample.

    Columns ``controller, t [s], x [m], theta [rad], F [N]``; each controller on its own time grid
    (a sampled controller's trace is on its sampling grid), over the whole run.

    Parameters
    ----------
    path : Path
        Target file (beside the figure, same stem).
    comp : Comparison
        With the traces of the nominal runs.
    crane : str
        The crane's key.
    d : float
        Distance [m].
    """
    header = ["controller", "t [s]", "x [m]", "theta [rad]", "F [N]"]
    parts = [table_text(header, [])]
    for name in comp.options["controllers"]:
        r = comp.get(crane, d, "nominal", name)
        if r is None or r.status != "ok" or r.trace is None:
            continue
        tr = r.trace
        cell = table_text([name], []).rstrip("\n")  # the name as the CSV writer quotes it (if it must)
        columns = [np.asarray(tr[k], dtype=float).tolist() for k in ("t", "x", "theta", "F")]
        parts.append("".join(f"{cell},{t!r},{x!r},{th!r},{f!r}\n" for t, x, th, f in zip(*columns)))
    return write_text(path, "".join(parts))


def write_robustness_csv(path: Path, comp, crane: str, d: float) -> Path:
    """The points of the robustness figure as CSV: residual sway and move time / T* per controller and plant.

    Columns ``controller, parameter, factor, residual sway [deg], move time / T*, T* of``; the
    residual sway is the metric itself (the figure floors it at 1e-6° for its log axis), the ratio
    is empty where the move did not arrive.

    Parameters
    ----------
    path : Path
        Target file (beside the figure, same stem).
    comp : Comparison
        The comparison.
    crane : str
        The crane's key.
    d : float
        Distance [m].
    """
    rows = []
    params = list(dict.fromkeys(p for p, _ in comp.options["perturbations"]))
    for name in comp.options["controllers"]:
        nom = comp.get(crane, d, "nominal", name)
        if nom is None or nom.status != "ok":
            continue
        for par in params:
            for f in sorted({1.0} | {f for p, f in comp.options["perturbations"] if p == par}):
                r = comp.get(crane, d, "nominal" if f == 1.0 else f"{par} x{f:g}", name)
                if r is None or r.status != "ok":
                    rows.append([name, par, f, None, None, None])
                    continue
                own = r.metrics["ratio_own"] is not None
                v = r.metrics["ratio_own"] if own else r.metrics["ratio_nominal"]
                rows.append(
                    [
                        name,
                        par,
                        f,
                        r.metrics["residual_sway_deg"],
                        v if math.isfinite(v) else None,
                        "own plant" if own else "nominal plant",
                    ]
                )
    return write_table(
        path, ["controller", "parameter", "factor", "residual sway [deg]", "move time / T*", "T* of"], rows
    )


#: Resolution of the PNG figures [dots per inch] (that of :func:`gantrylab.plotting.save_figure`).
DPI = 150


def save_once(fig, stem, dpi: int = DPI) -> list[Path]:
    """``stem.png`` and ``stem.svg`` of a figure, as :func:`gantrylab.plotting.save_figure` writes them, laid out once.

    The figure's layout and its tight bounding box (padded by
    ``savefig.pad_inches``) are computed one time, at the PNG's resolution, and
    both formats are printed from them: ``savefig(bbox_inches="tight")`` would lay
    out and measure the figure again for each format.  Once laid out, each
    axis keeps the ticks and labels it has then, so that
    measuring and printing do not place and format them again.  Written
    atomically.
    """
    from matplotlib import rcParams
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig.set_dpi(dpi)
    renderer = FigureCanvasAgg(fig).get_renderer()  # the PNG's renderer, kept by the canvas
    engine = fig.get_layout_engine()
    if engine is not None:
        engine.execute(fig)
    _freeze_ticks(fig)
    box = fig.get_tightbbox(renderer).padded(rcParams["savefig.pad_inches"])
    fig.set_layout_engine(None)  # laid out: printing it lays it out no more
    paths = []
    for fmt in ("png", "svg"):
        path = Path(f"{stem}.{fmt}")
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=fmt, dpi=dpi, bbox_inches=box)
        paths.append(path)
    return paths


def _freeze_ticks(fig) -> None:
    """Fix every axis's tick positions and labels to those of the figure as laid out (the same ticks, drawn).

    An axis whose labels share an offset (``1e-3`` above the axis, say) keeps its
    formatter, which draws that offset.
    """
    from matplotlib.ticker import FixedFormatter, FixedLocator, ScalarFormatter

    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if isinstance(axis.get_major_formatter(), ScalarFormatter) and axis.get_major_formatter().get_offset():
                continue
            for which, locs, formatter in (
                ("major", axis.get_majorticklocs(), axis.get_major_formatter()),
                ("minor", axis.get_minorticklocs(), axis.get_minor_formatter()),
            ):
                labels = formatter.format_ticks(locs)
                getattr(axis, f"set_{which}_locator")(FixedLocator(locs))
                getattr(axis, f"set_{which}_formatter")(FixedFormatter(labels))


def draw_figure(comp, kind: str, crane: str, d: float, stem: Path) -> list[Path]:
    """One figure of the comparison (``kind`` ``"overlay"`` or ``"robustness"``) and its data: PNG, SVG and CSV."""
    from gantrylab.plotting.compare import overlay_plot, robustness_plot

    names = {"labels": {k: _label(comp, k) for k in REGISTRY}, "crane_label": _crane_name(comp, crane)}
    plot, data = (overlay_plot, write_traces_csv) if kind == "overlay" else (robustness_plot, write_robustness_csv)
    shown = comp
    if _by_task(comp):  # the crane's and distance's own task
        shown = _CraneView(comp, crane, d)
        if kind == "overlay":
            band = float(f"{shown.options['theta_band_deg']:.3g}")  # as the title shows it
            names.update(x_band=shown.options["x_band_m"], theta_band_deg=band)
        else:
            band = shown.options["theta_band_deg"]
            names.update(sway_thresholds=(band, SWAY_ROBUST_FACTOR * band))
    files = save_once(plot(shown, crane, d, **names), stem)
    files.append(data(Path(f"{stem}.csv"), comp, crane, d))
    return files


_WORKER: dict = {}  # the comparison, in a worker process that draws figures


def _keep(comp) -> None:
    _WORKER["comp"] = comp


def _draw_in_worker(task) -> list[Path]:
    return draw_figure(_WORKER["comp"], *task)


def _draw_figures(comp, tasks: list, workers: int | None) -> list[list[Path]]:
    """The files of every figure of ``tasks`` (``(kind, crane, d, stem)``), in their order."""
    from concurrent.futures.process import BrokenProcessPool

    import gantrylab.plotting.compare  # noqa: F401  (imported once here, not in every worker)
    from gantrylab.studies.compare.workers import available_workers, fork_pool, stop_pool

    pool = fork_pool(min(len(tasks), available_workers(workers)), _keep, (comp,))
    if pool is None:
        return [draw_figure(comp, *task) for task in tasks]
    try:
        futures = [pool.submit(_draw_in_worker, task) for task in tasks]
        out = []
        for task, future in zip(tasks, futures):
            try:
                out.append(future.result())
            except BrokenProcessPool:  # a worker died: this one here instead
                out.append(draw_figure(comp, *task))
    except BaseException:
        stop_pool(pool, now=True)
        raise
    stop_pool(pool)
    return out


def _conclusion_text(comp) -> list[str]:
    return list(comp.conclusions.get("lines", []))


def write_outputs(comp, out: Path, figures: bool = True, workers: int | None = None) -> JobResult:
    """Write ``compare.md``, ``compare.csv``, ``compare.json`` and (optionally) the figures into ``out``.

    The figures (each with the CSV of its data) are drawn side by side in
    ``workers`` forked processes (default: the CPUs this process may use; 1: all
    in this process).

    Returns
    -------
    JobResult
        The JSON-ready summary (also written as ``compare.json``), the terminal text, and as
        ``json`` the shorter record ``--json`` prints.
    """
    out = Path(out)
    rows = comp.rows()
    files: list[Path] = []
    figs: dict[str, list[str]] = {"overlay": [], "robustness": []}
    tasks = []
    if figures:
        for crane, d in _pairs(comp):
            if any(r.trace is not None and r.scenario.crane == crane and r.scenario.distance == d for r in comp.runs):
                tasks.append(("overlay", crane, d, out / f"overlay_{crane}_d{d:g}"))
            tasks.append(("robustness", crane, d, out / f"robustness_{crane}_d{d:g}"))
    for (kind, _, _, stem), written in zip(tasks, _draw_figures(comp, tasks, workers)):
        files += written
        figs[kind].append(f"{stem}")
    md = (
        _intro_by_task(comp)
        if _by_task(comp)
        else [
            "# Controller comparison (gantrylab compare)\n",
            f"Moves of {', '.join(f'{d:g}' for d in comp.options['distances_m'])} m from rest to rest, |F| ≤ "
            f"{comp.options['force_limit_N']:g} N; every controller designed on the nominal crane and run unchanged on "
            "the nominal and the perturbed plants ("
            + ", ".join(_variants(comp))
            + "). Move time: inside x = d ± 2 mm with |θ| < 0.1° to the end of the "
            f"{comp.options['t_end_s']:g} s run (sampled every {comp.options['dt_s'] * 1e3:g} ms). "
            "Residual sway: max |θ| "
            "after the controller's planned end of the move. T*: the time-optimal move (CasADi/IPOPT) of the same "
            "distance and force limit; '/ T*' on the nominal plant, '/ T*own' relative to the perturbed plant's own "
            f"optimum. Computed in {comp.seconds:.0f} s.\n",
            "## Conclusions (computed in this run)\n",
        ]
        + [f"- {line}" for line in _conclusion_text(comp)]
    )
    text = []
    pairs = _pairs(comp)
    for crane in dict.fromkeys(c for c, _ in pairs):
        md.append(f"\n## The {_crane_name(comp, crane)}\n")
        for d in [x for c, x in pairs if c == crane]:
            t_opt = comp.optima[f"{crane}/d={d:g}/nominal"]["nominal_s"]
            h, r = nominal_table(comp, crane, d)
            md.append(f"### {d:g} m, nominal plant (T* = {t_opt:.3f} s)\n\n{markdown_table(h, r)}\n")
            text.append(f"\n{crane} crane, {d:g} m, nominal plant (T* = {t_opt:.3f} s):\n" + _plain(h, r))
            h, r = robustness_table(comp, crane, d)
            if r:
                md.append(f"### {d:g} m, perturbed plants\n\n{markdown_table(h, r)}\n")
    rel = lambda p: str(Path(p).name)  # noqa: E731
    for kind, stems in figs.items():
        for s in stems:
            md.append(f"![{kind} {rel(s)}]({rel(s)}.png)\n")
    summary = _json_ready(
        {
            "options": comp.options,
            "rows": rows,
            "conclusions": comp.conclusions,
            "optima": comp.optima,
            "designs": comp.designs,
            "seconds": comp.seconds,
            "cache": comp.cache,
            "figures": {k: [rel(s) for s in v] for k, v in figs.items()},
        }
    )
    files.append(write_text(out / "compare.md", "\n".join(md) + "\n"))
    files.append(write_text(out / "compare.csv", _csv_text(rows, _columns(comp))))
    files.append(write_json(out / "compare.json", summary))
    summary["files"] = [str(f) for f in files]
    printed = {k: summary[k] for k in ("options", "rows", "conclusions", "optima", "seconds")}
    lines = ["Controller comparison: " + f"{len(rows)} runs in {comp.seconds:.1f} s"] + text
    lines += ["", "Conclusions:"] + [f"  - {x}" for x in _conclusion_text(comp)]
    lines += ["", "Wrote: " + ", ".join(summary["files"])]
    return JobResult(summary, "\n".join(lines), json=printed)


def _intro_by_task(comp) -> list[str]:
    """The head of ``compare.md`` of a comparison with a task per crane and distance: what ran, each task."""
    o = comp.options
    scaled = o["designs"] == "scaled"
    how = (
        "Designs scaled to each crane: every controller designed on the nominal crane for the task of each "
        "distance (gantrylab.control.task.task_for: the force limit (M + m1 + m2) g / 20 unless given, the "
        "position band d / 250, the sway band from the equivalent pendulum length; "
        "gantrylab.studies.scaled.scaled_design: Bryson's weights, the tanh path within the task's limits, the "
        "shapers on the crane's own sway mode)"
        if scaled
        else "The paper's designs (the registry's constants sized for the paper's crane)"
    )
    rope = "rope length l (and the load's radius with it)" if scaled else "rope length l"
    loop = (
        " Every closed loop ran through the realistic loop: sampled at the control period behind a lagging, "
        "slew-limited force drive, the position and sway read by quantised sensors (the sway with noise, seed 0), "
        "the speeds differenced, no wind; the metrics are on its samples and the designs do not know the drive."
        if o["realistic"]
        else ""
    )
    md = [
        "# Controller comparison (gantrylab compare)\n",
        f"{how}, run unchanged on the nominal and the perturbed plants ("
        + ", ".join(_variants(comp))
        + f"; the {rope} and the sphere mass m1 scaled). Move time: inside x = d ± the task's position band "
        "with |θ| below its sway band to the end of the run. Residual sway: max |θ| after the controller's "
        "planned end of the move. T*: the time-optimal move (CasADi/IPOPT) of the task on the ideal actuator; "
        "'/ T*' on the nominal plant, '/ T*own' relative to the perturbed plant's own optimum."
        + loop
        + f" Computed in {comp.seconds:.0f} s.\n",
        "## Tasks\n",
        markdown_table(
            [
                "crane",
                "distance [m]",
                "force limit [N]",
                "position band [mm]",
                "sway band [°]",
                "run [s]",
                "sampled every [ms]",
                "sway period [s]",
            ],
            [
                [
                    crane,
                    f"{d:g}",
                    f"{e['task']['force_limit']:.4g}",
                    f"{e['task']['x_band'] * 1e3:.4g}",
                    f"{math.degrees(e['task']['theta_band']):.3g}",
                    f"{e['t_end_s']:.4g}",
                    f"{e['dt_s'] * 1e3:.3g}",
                    f"{e['sway_period_s']:.4g}",
                ]
                for (crane, d), e in zip(_pairs(comp), o["tasks"].values())
            ],
        )  # fmt: skip
        + "\n",
        "## Conclusions (computed in this run)\n",
    ] + [f"- {line}" for line in _conclusion_text(comp)]
    return md


def _json_ready(obj):
    """Non-finite floats (a move that never arrived: inf) as None, tuples and arrays as lists: strict JSON."""
    if isinstance(obj, dict):
        return {k: _json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _json_ready(obj.tolist())
    if isinstance(obj, (np.floating, float)) and not isinstance(obj, bool):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def _plain(headers, rows) -> str:
    cols = list(zip(*([headers] + [[str(c) for c in r] for r in rows])))
    widths = [min(max(len(c) for c in col), 48) for col in cols]
    out = []
    for r in [headers] + rows:
        out.append("  " + "  ".join(str(c)[:48].ljust(w) for c, w in zip(r, widths)))
    return "\n".join(out)


def run_compare(
    params: CraneParams,
    out,
    *,
    distances=None,
    controllers=None,
    force_limit: float | None = None,
    cranes=("paper", "light"),
    light_b1: float = LIGHT_B1,
    perturbations=PERTURBATIONS,
    dt: float | None = None,
    t_end: float | None = None,
    own_optimum: bool = True,
    figures: bool = True,
    progress: Callable[[str], None] | None = None,
    workers: int | None = None,
    designs: str = "paper",
    realistic: bool = False,
) -> JobResult:
    """Run the comparison and write ``compare.md``, ``compare.csv``, ``compare.json`` and the figures.

    Parameters
    ----------
    params : CraneParams
        The paper's crane (or another).
    out : str or Path
        Output folder.
    distances, controllers, force_limit, cranes, light_b1, perturbations, dt, t_end, own_optimum, designs, realistic
        As :func:`compare` (None: the designs' defaults); ``cranes`` may also be ``"paper"``,
        ``"light"`` or ``"both"``, or a mapping of names to cranes.
    figures : bool
        Draw the overlaid x, θ, F figures (nominal plants) and the robustness charts.
    progress : callable or Progress, optional
        Receives progress lines, or (a :class:`~gantrylab.sim.progress.Progress`)
        follows the closed loops as :func:`compare` says, then names the writing
        of the files.
    workers : int, optional
        Processes for the time-optimal moves not kept on disk yet and for the
        figures (default: the CPUs this process may use; 1: everything in this
        process).

    Returns
    -------
    JobResult
        ``summary``: ``rows`` (the table), ``conclusions``, ``options``, ``optima``, ``designs``,
        ``seconds`` (computation), ``files``; ``text``: the table of the nominal plants, the
        conclusions and the files; ``json``: what ``--json`` prints.

    Examples
    --------
    >>> from gantrylab import CraneParams
    >>> summary, text = run_compare(CraneParams.preset("paper"), "out/compare",
    ...                             distances=(0.5,), controllers=["time-optimal", "zvd+lqr"])  # doctest: +SKIP
    """
    if isinstance(cranes, str):
        if cranes not in CRANE_CHOICES:
            raise OptionError(f"crane = {cranes!r} is unknown; allowed: {', '.join(CRANE_CHOICES)}")
        cranes = CRANE_CHOICES[cranes]
    with progress if isinstance(progress, Progress) else contextlib.nullcontext():
        comp = compare(
            params,
            distances=distances,
            controllers=controllers,
            force_limit=force_limit,
            cranes=cranes,
            light_b1=light_b1,
            perturbations=perturbations,
            dt=dt,
            t_end=t_end,
            own_optimum=own_optimum,
            progress=progress,
            workers=workers,
            designs=designs,
            realistic=realistic,
        )
    if isinstance(progress, Progress) and progress.visible:
        progress.write(f"{progress.label}: writing the tables" + (" and figures" if figures else ""))
    t0 = time.perf_counter()
    result = write_outputs(comp, Path(out), figures=figures, workers=workers)
    result.summary["output_seconds"] = time.perf_counter() - t0
    return result
