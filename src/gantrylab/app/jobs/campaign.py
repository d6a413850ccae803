"""Outputs of a campaign: its runs, its statistics and its paired tests as CSV, JSON and Markdown.

:func:`run_campaign_job` runs :func:`gantrylab.studies.campaign.run.run_campaign`
and :func:`~gantrylab.studies.campaign.summary.summarize`, then writes, each
file atomically (:mod:`gantrylab.io`) and each with the metrics' version
(:data:`~gantrylab.studies.campaign.metrics.METRICS_VERSION`, a column of every
CSV, a field of the JSON, a line of the Markdown):

- ``campaign_runs.csv``: one row per controller and draw (the draw's values and seeds,
  every metric, passed, where it ran);
- ``campaign_summary.csv``: per controller and metric, the mean and the median with their
  intervals, the value on the nominal crane; the pass rate with its interval;
- ``campaign_pairs.csv``: per metric and pair of controllers, the Wilcoxon test of the paired
  differences; ``campaign_mcnemar.csv``: McNemar's test of pass/fail per pair;
- ``campaign.json``: the settings (crane, task, draws, realistic loop, metric definitions),
  the statistics and the tests, the wall times;
- ``campaign.md``: the table of medians and pass rates, and the conclusions.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from gantrylab.app.jobs.compare import markdown_table
from gantrylab.app.result import JobResult
from gantrylab.control.task import Task
from gantrylab.io import make_folder, write_json, write_table, write_text
from gantrylab.params import CraneParams
from gantrylab.studies.campaign.metrics import METRICS, METRICS_VERSION

__all__ = ["run_campaign_job", "write_campaign", "summary_table", "conclusions", "against_the_fastest"]

_LABEL_METRICS = ("move_time", "settling_time", "residual_sway_max", "residual_sway_rms", "peak_force", "peak_sway")


def _num(v):
    """A float for a CSV cell: None (an empty cell) when not finite."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _cell(v):
    return "inf" if isinstance(v, float) and math.isinf(v) else _num(v)


def summary_table(campaign, summary) -> tuple[list[str], list[list[str]]]:
    """Headers and rows of the Markdown table: per controller, the pass rate and each metric's median [interval]."""
    units = {m.name: m.unit for m in METRICS}
    headers = ["controller", "pass rate"] + [f"{m} [{units[m]}]" for m in _LABEL_METRICS]
    rows = []
    for c in campaign.controllers:
        r = campaign.runs[c]
        if not r.ok:
            rows.append([c, r.status] + ["-"] * len(_LABEL_METRICS))
            continue
        row = [c, summary.pass_rates[c].text(".3f")]
        for m in _LABEL_METRICS:
            iv = summary.intervals[c][m]["median"]
            never = int(np.isinf(r.metrics[m]).sum())
            row.append(iv.text(".4g") + (f" ({never} inf)" if never else ""))
        rows.append(row)
    return headers, rows


def conclusions(summary) -> list[str]:
    """One line per metric: the lowest median, and the controllers the tests cannot tell from it."""
    lines = []
    for m in METRICS:
        best = summary.best(m.name)
        if not best:
            continue
        iv = summary.intervals[best[0]][m.name]["median"]
        if not math.isfinite(iv.estimate):
            lines.append(f"{m.name}: every median is inf (no controller arrives in most draws)")
            continue
        others = best[1:]
        tail = (" (not told apart from " + ", ".join(others) + ")") if others else " (better than every other)"
        lines.append(f"{m.name}: lowest median {best[0]}, {iv.text('.4g')} {m.unit}{tail}")
    if summary.controllers:
        rates = {c: summary.pass_rates[c].estimate for c in summary.controllers}
        top = max(summary.controllers, key=lambda c: rates[c])
        same = [c for c in summary.controllers if c != top and not _mcnemar_better(summary, top, c)]
        tail = (" (not told apart from " + ", ".join(same) + ")") if same else " (better than every other)"
        lines.append(f"pass rate: highest {top}, {summary.pass_rates[top].text('.3f')}{tail}")
    return lines


def against_the_fastest(campaign, summary, fastest: str = "time-optimal") -> list[str]:
    """Each controller's move time as a multiple of the fastest move's planned end, with its residual sway.

    One line per controller that ran, when ``fastest`` ran: on the nominal crane its move time
    over the planned end of ``fastest`` (with the realistic loop, the time-optimal move through
    the drive) and its residual sway; over the draws the median of that ratio with its interval,
    the median residual sway with its interval and the largest residual sway of any draw.  Empty
    when ``fastest`` did not run or has no finite planned end.
    """
    if fastest not in summary.controllers:
        return []
    T = campaign.runs[fastest].planned_end
    if not (math.isfinite(T) and T > 0):
        return []

    def times(v: float) -> str:
        return f"{v / T:.4g}" if math.isfinite(v) else "inf"

    lines = []
    for c in summary.controllers:
        r = campaign.runs[c]
        mt = summary.intervals[c]["move_time"]["median"]
        sway = summary.intervals[c]["residual_sway_max"]["median"]
        values = r.metrics["residual_sway_max"]
        worst = float(np.max(values[np.isfinite(values)])) if np.isfinite(values).any() else math.nan
        lines.append(
            f"{c}: nominal move time {times(r.nominal['move_time'])} x the {fastest} move's {T:.4g} s, residual "
            f"sway {r.nominal['residual_sway_max']:.4g} deg; over the draws median {times(mt.estimate)} "
            f"[{times(mt.low)}, {times(mt.high)}] x, residual sway median {sway.text('.4g')} deg, at most "
            f"{worst:.4g} deg"
        )
    return lines


def _mcnemar_better(summary, a: str, b: str) -> bool:
    """Whether McNemar's test (Holm-adjusted) finds ``a`` passing more often than ``b``."""
    return any({t.a, t.b} == {a, b} and t.better == a for t in summary.mcnemar)


def write_campaign(campaign, summary, out) -> JobResult:
    """Write a campaign's files into ``out`` (module notes) and return the job's result.

    Parameters
    ----------
    campaign : Campaign
        From :func:`~gantrylab.studies.campaign.run.run_campaign`.
    summary : CampaignSummary
        Its :func:`~gantrylab.studies.campaign.summary.summarize`.
    out : str or Path
        The output folder (created if needed).

    Returns
    -------
    JobResult
        ``summary``: the record written as ``campaign.json`` plus ``files``; ``text``: the table
        and the conclusions; ``json``: the record without the per-pair tests.
    """
    out = make_folder(out)
    v = METRICS_VERSION
    files: list[Path] = []
    # the runs
    draw_cols = list(campaign.draws.names) + [f"{s}_seed" for s in campaign.draws.seeds]
    header = ["metrics_version", "controller", "draw"] + draw_cols + [m.column for m in METRICS]
    header += ["passed", "engine", "failed"]
    rows = []
    for row in campaign.rows():
        rows.append(
            [v, row["controller"], row["draw"]]
            + [row[k] for k in draw_cols]
            + [_cell(row[m.name]) for m in METRICS]
            + [row["passed"], row["engine"], row["failed"]]
        )
    files.append(write_table(out / "campaign_runs.csv", header, rows))
    # the intervals
    header = ["metrics_version", "controller", "metric", "unit", "n", "mean", "mean low", "mean high", "median",
              "median low", "median high", "nominal", "confidence"]  # fmt: skip
    rows = []
    for c in summary.controllers:
        for m in METRICS:
            mean, med = summary.intervals[c][m.name]["mean"], summary.intervals[c][m.name]["median"]
            rows.append([v, c, m.name, m.unit, mean.n, _num(mean.estimate), _num(mean.low), _num(mean.high),
                         _num(med.estimate), _num(med.low), _num(med.high), _cell(summary.nominal[c][m.name]),
                         mean.confidence])  # fmt: skip
        p = summary.pass_rates[c]
        rows.append([v, c, "pass_rate", "", p.n, _num(p.estimate), _num(p.low), _num(p.high), None, None, None,
                     float(summary.nominal[c]["passed"]), p.confidence])  # fmt: skip
    files.append(write_table(out / "campaign_summary.csv", header, rows))
    # the paired tests
    header = ["metrics_version", "metric", "a", "b", "pairs", "pairs differing", "median difference a-b",
              "mean difference a-b", "mean difference low", "mean difference high", "wilcoxon statistic", "p",
              "p holm", "better"]  # fmt: skip
    rows = []
    for m, tests in summary.paired.items():
        for t in tests:
            md = t.mean_difference
            rows.append([v, m, t.a, t.b, t.n, t.n_nonzero, _num(t.median_difference), _num(md.estimate),
                         _num(md.low), _num(md.high), _num(t.statistic), _num(t.p_value), _num(t.p_holm),
                         t.better or ""])  # fmt: skip
    files.append(write_table(out / "campaign_pairs.csv", header, rows))
    header = ["metrics_version", "a", "b", "draws", "a only passed", "b only passed", "both passed",
              "neither passed", "p", "p holm", "better"]  # fmt: skip
    rows = [[v, t.a, t.b, t.n, t.a_only, t.b_only, t.both, t.neither, _num(t.p_value), _num(t.p_holm),
             t.better or ""] for t in summary.mcnemar]  # fmt: skip
    files.append(write_table(out / "campaign_mcnemar.csv", header, rows))
    # the record
    lines = conclusions(summary) + against_the_fastest(campaign, summary)
    record = {
        "metrics_version": v,
        "settings": campaign.settings,
        "controllers": {
            c: {
                "status": r.status,
                "note": r.note,
                "planned_end_s": _num(r.planned_end),
                "t_end_s": _num(r.t_end),
                "engine_share": float(r.engine.mean()) if r.ok and r.engine.size else 0.0,
                "failed": int(r.failed.sum()) if r.ok else 0,
                "design_seconds": r.design_seconds,
                "run_seconds": r.run_seconds,
            }
            for c, r in campaign.runs.items()
        },
        "statistics": summary.as_dict(),
        "conclusions": lines,
        "seconds": campaign.seconds,
    }
    headers, table = summary_table(campaign, summary)
    loop = "the realistic loop (drive, sampling, sensors, wind)" if campaign.realistic else "the ideal loop"
    t = campaign.task
    used = [u.name for u in campaign.draws.uncertainties if u.fields or campaign.realistic is not None]
    level = summary.intervals[summary.controllers[0]]["move_time"]["median"].confidence if summary.controllers else 0.95
    md = [
        f"# Campaign: {campaign.crane or 'the crane'}, {campaign.draws.n} paired draws (seed {campaign.draws.seed})\n",
        f"Metrics {v}. Task: {t.describe()}. Every controller designed once on the nominal crane and run on the "
        f"same {campaign.draws.n} drawn plants ({', '.join(used)}), in {loop}. Medians with {level:.0%} bootstrap "
        "intervals; pass rate with its exact interval.\n",
        markdown_table(headers, table) + "\n",
        "## Conclusions (Holm-adjusted paired tests at 5 %)\n",
    ] + [f"- {line}" for line in lines]
    files.append(write_text(out / "campaign.md", "\n".join(md) + "\n"))
    record["files"] = [str(f) for f in files] + [str(out / "campaign.json")]
    files.append(write_json(out / "campaign.json", record))
    printed = {k: record[k] for k in ("metrics_version", "controllers", "conclusions", "seconds")}
    printed["statistics"] = {k: record["statistics"][k] for k in ("intervals", "pass_rates", "failed")}
    took = campaign.seconds["total"] + campaign.seconds.get("statistics", 0.0)
    text = [f"Campaign ({v}): {campaign.draws.n} paired draws x {len(summary.controllers)} controllers in "
            f"{took:.1f} s", _plain(headers, table), "", "Conclusions:"]  # fmt: skip
    text += [f"  - {x}" for x in lines] + ["", "Wrote: " + ", ".join(record["files"])]
    return JobResult(record, "\n".join(text), json=printed)


def _plain(headers, rows) -> str:
    cols = list(zip(*([headers] + [[str(c) for c in r] for r in rows])))
    widths = [max(len(c) for c in col) for col in cols]
    return "\n".join("  " + "  ".join(str(c).ljust(w) for c, w in zip(r, widths)) for r in [headers] + rows)


def run_campaign_job(
    params: CraneParams,
    out,
    task: Task,
    *,
    controllers=None,
    draws: int = 1000,
    seed: int = 0,
    realistic: bool = False,
    crane: str = "",
    workers: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> JobResult:
    """Run a campaign, summarise it and write its files (module notes).

    Parameters
    ----------
    params : CraneParams
        The nominal crane.
    out : str or Path
        The output folder.
    task : Task
        The move.
    controllers, draws, seed, realistic, crane, workers, progress
        As :func:`~gantrylab.studies.campaign.run.run_campaign`.

    Returns
    -------
    JobResult
        As :func:`write_campaign`; ``summary["seconds"]`` also has ``statistics`` and ``output``.
    """
    from gantrylab.studies.campaign.run import run_campaign
    from gantrylab.studies.campaign.summary import summarize

    campaign = run_campaign(
        params, task, controllers, draws=draws, seed=seed, realistic=realistic, crane=crane, workers=workers,
        progress=progress,
    )  # fmt: skip
    t0 = time.perf_counter()
    if progress is not None:
        progress("statistics")
    summary = summarize(campaign, workers=workers)
    campaign.seconds["statistics"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    result = write_campaign(campaign, summary, out)
    result.summary["seconds"]["output"] = time.perf_counter() - t1
    return result
