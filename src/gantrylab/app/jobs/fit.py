"""The fit job: identify a crane from logs, validate it, write the estimates, a parameter file and a report."""

from __future__ import annotations

import html

import numpy as np

from gantrylab.app.result import JobResult
from gantrylab.io import make_folder, write_csv, write_json, write_text
from gantrylab.studies.identification.fit import fit
from gantrylab.studies.identification.metrics import channel_metrics, residual_spectrum, sway_mode

__all__ = ["run_fit"]


def _validation(res, experiments, sway: str | None) -> list[dict]:
    out = []
    for i, ex in enumerate(experiments):
        pred = res.predicted[i]
        row = {"experiment": ex.name, "channels": {}}
        for j, c in enumerate(ex.channels):
            row["channels"][c] = channel_metrics(ex.y[:, j], pred[:, j])
        if sway in ex.channels:
            j = ex.channels.index(sway)
            wd, zd = sway_mode(ex.y[:, j], ex.period)
            wm, zm = sway_mode(pred[:, j], ex.period)
            row["sway"] = {"channel": sway, "data": {"omega": wd, "zeta": zd}, "model": {"omega": wm, "zeta": zm}}
        out.append(row)
    return out


def run_fit(plant, experiments, free, out, *, tau=None, segment=10, delay=0, held_out=(), label="") -> JobResult:
    """Fit ``free`` on ``experiments``, validate on ``held_out``, and write every output into ``out``.

    Writes ``fit.json`` (estimates, standard errors, correlations, metrics), ``residuals-N.csv``,
    ``fitted.toml`` (a parameter file ``--params`` reads), ``fit.png``/``fit.svg`` and ``report.html``.
    """
    from gantrylab.plotting import save_figure
    from gantrylab.plotting.identification import fit_figure

    res = fit(plant, experiments, free, tau=tau, segment=segment, delay=delay)
    folder = make_folder(out)
    sway = next((c for c in experiments[0].channels if c.startswith(("theta", "alpha"))), None)
    metrics = _validation(res, experiments, sway)
    held = []
    if held_out:
        # held-out logs: the fitted crane, only their initial states estimated
        fixed = {n: v for n, v in zip(res.names, res.estimates) if n in plant.param_names}
        check = fit(plant, list(held_out), (), start=fixed, tau=res.tau, segment=segment, delay=delay)
        held = _validation(check, list(held_out), sway)
    files = []
    runs, spectra = [], []
    for i, ex in enumerate(experiments):
        e = ex.y - res.predicted[i]
        header = ["t [s]"] + [f"{c} residual [{plant.units.get(c, '')}]" for c in ex.channels]
        files.append(write_csv(folder / f"residuals-{i + 1}.csv", header, [ex.t, *e.T]))
        runs.append((ex.name, ex.t, ex.y, res.predicted[i]))
        f, _ = residual_spectrum(e[:, 0], ex.period)
        pxx = np.column_stack([residual_spectrum(e[:, j], ex.period)[1] for j in range(e.shape[1])])
        spectra.append((ex.name, f, pxx))
    changes = res.crane_changes()
    note = f"fitted by gantrylab fit from {', '.join(ex.name for ex in experiments)}; free: {', '.join(free)}"
    files.append(write_text(folder / "fitted.toml", plant.parameter_file(changes, note)))
    fig = fit_figure(runs, experiments[0].channels, plant.units, spectra)
    files += save_figure(fig, folder / "fit")
    summary = {
        "crane": label or plant.name,
        "free": list(res.names),
        "estimates": res.table(),
        "correlation": res.correlation.tolist(),
        "residual_variance": res.residual_variance,
        "sigma": res.sigma,
        "iterations": res.iterations,
        "converged": res.converged,
        "message": res.message,
        "fit": metrics,
        "held_out": held,
    }
    files.append(folder / "fit.json")
    files.append(folder / "report.html")
    summary["files"] = [str(p) for p in files]
    write_json(folder / "fit.json", summary)
    write_text(folder / "report.html", _page(summary))
    lines = [f"fit of {summary['crane']}: {res.message} after {res.iterations} iterations"]
    for row in res.table():
        lines.append(f"  {row['name']:>12} = {row['estimate']:.6g} ± {row['standard_error']:.2g} {row['unit']}")
    for row in metrics + held:
        fits = ", ".join(f"{c} {m['fit_percent']:.1f} %" for c, m in row["channels"].items())
        lines.append(f"  {row['experiment']}: fit {fits}")
    lines.append(f"written to {str(folder)!r}: fitted.toml, fit.json, report.html")
    return JobResult(summary, "\n".join(lines))


def _page(summary: dict) -> str:
    esc = html.escape
    rows = "".join(
        f"<tr><td>{esc(r['name'])}</td><td>{r['start']:.6g}</td><td>{r['estimate']:.6g}</td>"
        f"<td>{r['standard_error']:.2g}</td><td>{esc(r['unit'])}</td></tr>"
        for r in summary["estimates"]
    )
    names = summary["free"]
    corr = "".join(
        "<tr><td>" + esc(n) + "</td>" + "".join(f"<td>{v:+.2f}</td>" for v in row) + "</tr>"
        for n, row in zip(names, summary["correlation"])
    )
    val = ""
    for title, block in (("fitted experiments", summary["fit"]), ("held-out experiments", summary["held_out"])):
        for r in block:
            cells = "".join(
                f"<tr><td>{esc(r['experiment'])}</td><td>{esc(c)}</td><td>{m['nrmse']:.4f}</td>"
                f"<td>{m['fit_percent']:.1f}</td><td>{m['max_error']:.3g}</td></tr>"
                for c, m in r["channels"].items()
            )
            val += f"<h3>{esc(title)}</h3><table><tr><th>experiment</th><th>channel</th><th>NRMSE</th>"
            val += f"<th>fit %</th><th>max error</th></tr>{cells}</table>"
            if "sway" in r:
                s = r["sway"]
                val += (
                    f"<p>sway ({esc(s['channel'])}): data ω = {s['data']['omega']:.4g} rad/s, "
                    f"ζ = {s['data']['zeta']:.3g}; model ω = {s['model']['omega']:.4g} rad/s, "
                    f"ζ = {s['model']['zeta']:.3g}</p>"
                )
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>gantrylab fit</title>"
        "<style>body{font-family:sans-serif;max-width:70em;margin:auto}td,th{padding:2px 8px}</style></head><body>"
        f"<h1>Fit of {esc(summary['crane'])}</h1><p>{esc(summary['message'])} after "
        f"{summary['iterations']} iterations; residual variance {summary['residual_variance']:.3g}</p>"
        "<table><tr><th>parameter</th><th>start</th><th>estimate</th><th>standard error</th><th>unit</th></tr>"
        f"{rows}</table><h2>Correlation</h2><table>{corr}</table><h2>Validation</h2>{val}"
        "<h2>Measured against simulated, and the residual spectrum</h2><img src='fit.svg' style='width:100%'>"
        "</body></html>"
    )
