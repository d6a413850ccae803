"""``gantrylab reproduce``: the whole paper, regenerated and checked, as one report.

The stages (:data:`gantrylab.app.report.stages.STAGES`) run on up to ``workers``
processes, longest first as soon as their inputs exist, into a temporary
folder beside the output; the report (``report.html``, ``report.md``) and
``summary.json`` are written last, and only then is the folder swapped into
place.  A failed run leaves the previous output as it was and keeps what it
made in ``<out>.failed`` for inspection.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import shutil
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from gantrylab.app.report.stages import STAGES, Stage, StageContext
from gantrylab.app.result import JobResult
from gantrylab.errors import OutputError
from gantrylab.io import write_json, write_text
from gantrylab.params import CraneParams

__all__ = ["run_reproduce", "MARKER"]

#: File that marks a folder as written by ``gantrylab reproduce`` (only such folders are replaced).
MARKER = ".gantrylab-reproduce"


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _run_stage(stage: Stage, ctx: StageContext, deps: dict) -> dict:
    """Run one stage; never raises: failures come back as ``{"ok": False, "error": ...}``."""
    t0 = time.perf_counter()
    try:
        summary = stage.fn(ctx, deps)
        summary["ok"] = True
    except Exception as exc:  # a stage's failure is reported by name, the others go on
        summary = {"ok": False, "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(limit=6)}
    summary["seconds"] = time.perf_counter() - t0
    summary["pid"] = os.getpid()
    return summary


def _resolve_gains(tuned) -> dict:
    from gantrylab.control.law import gains_preset, load_gains

    out: dict[str, Any] = {"paper": gains_preset("paper")}
    try:
        if tuned is None:
            out["tuned"] = gains_preset("tuned")
        elif isinstance(tuned, (str, Path)):
            out["tuned"] = load_gains(tuned).replace(name="tuned")
        else:
            out["tuned"] = tuned
    except Exception as exc:  # reported by the stages that need the gains
        out["tuned"] = f"{type(exc).__name__}: {exc}"
    return out


def _check_target(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {str(out)!r} is a file; give a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).exists():
        raise OutputError(
            f"--out {str(out)!r} exists and was not written by gantrylab reproduce "
            f"(no {MARKER} file); refusing to replace it: choose another folder"
        )


def _swap(build: Path, out: Path) -> None:
    """Put ``build`` in place of ``out`` (the old folder is removed only after the rename)."""
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        os.replace(out, old)
    try:
        os.replace(build, out)
    except OSError:
        if old is not None:
            os.replace(old, out)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _schedule(
    stages: tuple[Stage, ...], ctx: StageContext, workers: int, report: Callable[[str, dict, int, int], None]
) -> dict[str, dict]:
    """Run the stages (dependencies first, longest first) on ``workers`` processes."""
    done: dict[str, dict] = {}
    pending = list(stages)
    n = len(stages)

    def ready() -> list[Stage]:
        out = [s for s in pending if all(d in done for d in s.after)]
        return sorted(out, key=lambda s: -s.cost)

    def skip_failed_deps() -> None:
        for s in list(pending):
            bad = [d for d in s.after if d in done and not done[d]["ok"]]
            if bad:
                pending.remove(s)
                done[s.name] = {"ok": False, "error": f"skipped: stage {bad[0]!r} failed", "seconds": 0.0}
                report(s.name, done[s.name], len(done), n)

    if workers <= 1:
        while pending:
            skip_failed_deps()
            if not pending:
                break
            s = ready()[0]
            pending.remove(s)
            done[s.name] = _run_stage(s, ctx, {d: done[d] for d in s.after})
            report(s.name, done[s.name], len(done), n)
        return done
    methods = multiprocessing.get_all_start_methods()
    mp = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp) as pool:
        running: dict[cf.Future, Stage] = {}
        while pending or running:
            skip_failed_deps()
            for s in ready():
                if len(running) >= workers:
                    break
                pending.remove(s)
                running[pool.submit(_run_stage, s, ctx, {d: done[d] for d in s.after})] = s
            if not running:
                break
            finished, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                s = running.pop(fut)
                try:
                    done[s.name] = fut.result()
                except Exception as exc:  # the worker process died
                    done[s.name] = {"ok": False, "error": f"worker failed: {type(exc).__name__}: {exc}", "seconds": 0.0}
                report(s.name, done[s.name], len(done), n)
    return done


def _relative(obj, build: Path):
    """Paths under ``build`` written by the jobs, made relative to the report folder."""
    prefix = str(build) + os.sep
    if isinstance(obj, str) and obj.startswith(prefix):
        return obj[len(prefix) :]
    if isinstance(obj, list):
        return [_relative(v, build) for v in obj]
    if isinstance(obj, dict):
        return {k: _relative(v, build) for k, v in obj.items()}
    return obj


def run_reproduce(
    params: CraneParams,
    out: str | Path,
    *,
    quiet: bool = False,
    progress: Callable[[str], None] | None = None,
    workers: int = 2,
    tuned_gains=None,
    stages: tuple[Stage, ...] | None = None,
) -> JobResult:
    """Regenerate the paper: every stage, then ``report.html``, ``report.md`` and ``summary.json``.

    Parameters
    ----------
    params : CraneParams
        The crane (the paper's Table 1 is ``CraneParams.preset("paper")``).
    out : str or Path
        Output folder.  It is replaced only after a successful run, and only if
        it is empty or was written by this function (it holds :data:`MARKER`).
    quiet : bool, default False
        No progress lines.
    progress : callable, optional
        Receives each progress line (default: printed on stderr).
    workers : int, default 2
        Processes for the independent stages (1: everything in this process).
    tuned_gains : TwoLoopGains or str or Path, optional
        The "tuned" gains (default: the package's ``tuned`` preset).
    stages : tuple of Stage, optional
        The stages to run (default :data:`~gantrylab.app.report.stages.STAGES`; for tests).

    Returns
    -------
    JobResult
        ``summary`` (written as ``summary.json``): ``exit_code`` (0, or 1 if a
        stage failed or a check failed), ``findings`` (the main numbers),
        ``stages`` (per stage: ``ok``, ``seconds``, its summary or ``error``),
        ``files``, ``seconds``, ``out``; ``text``: the final summary for the
        terminal; ``exit_code``; ``json``: the shorter record ``--json`` prints.

    Raises
    ------
    OutputError
        If ``out`` is a file, or a non-empty folder not written by reproduce.

    Examples
    --------
    >>> from gantrylab import CraneParams
    >>> summary, text = run_reproduce(CraneParams.preset("paper"), "out")   # doctest: +SKIP
    >>> summary["findings"]["modes"]["omega_rad_s"]                          # doctest: +SKIP
    [6.884735953812407, 13.882035011861904]
    """
    from gantrylab.app.report.document import build_report, findings

    say = (lambda line: None) if quiet else (progress or _stderr)
    out = Path(out)
    _check_target(out)
    stages = STAGES if stages is None else stages
    t_all = time.perf_counter()
    out.parent.mkdir(parents=True, exist_ok=True)
    build = out.with_name(f".{out.name}.partial-{os.getpid()}")
    if build.exists():
        shutil.rmtree(build)
    build.mkdir()
    ctx = StageContext(params=params, root=build, gains=_resolve_gains(tuned_gains))
    say(f"reproduce: {len(stages)} stages on {max(1, workers)} process(es), building {build.name}/ beside {out}/")

    def report(name, s, k, n):
        if s["ok"]:
            say(f"[{k:2d}/{n}] {name}: done in {s['seconds']:.1f} s")
        else:
            say(f"[{k:2d}/{n}] {name}: FAILED ({s['seconds']:.1f} s): {s['error']}")

    try:
        results = _schedule(stages, ctx, workers, report)
        stage_seconds = time.perf_counter() - t_all
        results = {s.name: _relative(results[s.name], build) for s in stages}
        failed = {k: v["error"] for k, v in results.items() if not v["ok"]}
        checks = {
            k: "a check failed (exit code 1)" for k, v in results.items() if v.get("ok") and v.get("exit_code", 0) != 0
        }
        say("[report] writing report.html and report.md")
        t_rep = time.perf_counter()
        summary: dict[str, Any] = {
            "out": str(out),
            "params": params.as_dict(),
            "workers": workers,
            "stages": results,
            "failed": failed,
            "checks_failed": checks,
            "findings": findings(results, params, ctx.gains),
        }
        summary["stage_seconds"] = stage_seconds
        files = build_report(summary, build)
        summary["report_seconds"] = time.perf_counter() - t_rep
        summary["seconds"] = time.perf_counter() - t_all
        summary["exit_code"] = 1 if (failed or checks) else 0
        write_text(build / MARKER, "written by gantrylab reproduce\n")
        all_files = sorted(
            {f for s in results.values() for f in s.get("files", [])}
            | {str(Path(f).relative_to(build)) for f in files}
            | {"summary.json"}
        )
        summary["files"] = all_files
        write_json(build / "summary.json", summary)
    except BaseException:
        shutil.rmtree(build, ignore_errors=True)
        raise
    if summary["exit_code"] == 0:
        _swap(build, out)
        where = out
    else:
        failed_dir = out.with_name(f"{out.name}.failed")
        if failed_dir.exists():
            shutil.rmtree(failed_dir)
        os.replace(build, failed_dir)
        where = failed_dir
    summary["written_to"] = str(where)
    printed = {
        "exit_code": summary["exit_code"],
        "out": str(where),
        "seconds": summary["seconds"],
        "findings": {k: v for k, v in summary["findings"].items() if k != "lines"},
        "stage_seconds": {k: v["seconds"] for k, v in summary["stages"].items()},
        "failed": summary["failed"],
        "checks_failed": summary["checks_failed"],
        "files": len(summary["files"]),
    }
    return JobResult(summary, _text(summary, where), exit_code=summary["exit_code"], json=printed)


def _text(summary: dict, where: Path) -> str:
    f = summary["findings"]
    lines = ["Main findings:"] + [f"  - {line}" for line in f.get("lines", [])]
    lines.append("")
    lines.append("Stages (wall time):")
    for name, s in summary["stages"].items():
        state = "ok" if s["ok"] else f"FAILED: {s['error']}"
        lines.append(f"  {name:<28} {s['seconds']:6.1f} s  {state}")
    n_files = len(summary["files"])
    counts: dict[str, int] = {}
    for p in summary["files"]:
        ext = Path(p).suffix.lstrip(".") or "other"
        counts[ext] = counts.get(ext, 0) + 1
    lines.append("")
    lines.append(
        f"Wrote {n_files} files under {where}/: " + ", ".join(f"{v} {k.upper()}" for k, v in sorted(counts.items()))
    )
    lines.append(
        f"  report: {where / 'report.html'} (self-contained) and {where / 'report.md'}; "
        f"numbers: {where / 'summary.json'}"
    )
    lines.append(
        f"Done in {summary['seconds']:.1f} s (stages {summary['stage_seconds']:.1f} s on "
        f"{summary['workers']} process(es), report {summary['report_seconds']:.1f} s)"
    )
    if summary["failed"]:
        lines.append("FAILED stages: " + "; ".join(f"{k}: {v}" for k, v in summary["failed"].items()))
    if summary["checks_failed"]:
        lines.append("Checks that failed: " + ", ".join(summary["checks_failed"]))
    if summary["exit_code"]:
        lines.append(f"The previous report (if any) is left intact; this run's output is in {where}/ (exit code 1)")
    return "\n".join(lines)
