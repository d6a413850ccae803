"""The jobs behind the CLI commands: compose the public API and write files.

Each ``run_*`` function returns ``(summary, text)``: a JSON-ready dict and the
text printed to the terminal.  They are importable, so a notebook or the
report can run the same jobs.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from . import paper
from .analysis.energy import PAPER_LEVELS, level_x, level_x_expression, potential_surface
from .io import write_json, write_text
from .model.derivation import derive
from .model.numeric import crane_model
from .params import CraneParams
from .sim import simulate

__all__ = ["run_derive", "run_energy", "run_simulate_free", "run_modes", "run_audit", "run_reproduce",
           "modal_check"]

#: The paper's initial condition for the free response (Table 2): x(0) = 0.0624 m.
PAPER_X0 = float(paper.INITIAL_X)


def _rel(paths) -> list[str]:
    return [str(p) for p in paths]


def run_derive(params: CraneParams, config: str, out: Path, latex: bool = False):
    """Derive the equations; write ``derivation.txt``, ``.json`` and ``equations.tex``."""
    d = derive(params, config)
    text = d.text()
    tex = d.latex()
    tex_doc = "\n".join(f"% {k}\n\\begin{{equation}}\n{v}\n\\end{{equation}}" for k, v in tex.items())
    summary = d.as_dict()
    files = [write_text(out / "derivation.txt", text + "\n"),
             write_text(out / "equations.tex", tex_doc + "\n"),
             write_json(out / "derivation.json", summary)]
    summary["files"] = _rel(files)
    mismatches = [t for t in d.terms if t.paper is not None and t.match is None]
    summary["paper_numeric_mismatches"] = len(mismatches)
    return summary, (tex_doc if latex else text)


def run_energy(params: CraneParams, out: Path, levels=PAPER_LEVELS, level: float = 0.0,
               theta: float = 0.0):
    """Potential-energy surface and contours (paper Figs. 3, 4) and the initial condition."""
    from .plotting import energy_contour_plot, energy_surface_plot, save_figure

    model = crane_model(params, "free")
    surf = potential_surface(model, levels=levels)
    x_level = level_x(model, level, theta)
    root = level_x_expression()[1]
    files = []
    files += save_figure(energy_surface_plot(surf), out / "energy_surface")
    files += save_figure(energy_contour_plot(surf, mark=(theta, x_level),
                                             title="Potential-energy contours (paper Fig. 4)"),
                         out / "energy_contours")
    match = paper.printed_match(x_level, paper.INITIAL_X) if (level == 0.0 and theta == 0.0) else None
    summary = {
        "levels_J": list(levels),
        "grid": {"theta_rad": [float(surf.theta[0]), float(surf.theta[-1]), len(surf.theta)],
                 "x_m": [float(surf.x[0]), float(surf.x[-1]), len(surf.x)]},
        "U_min_J": surf.minimum,
        "initial_condition": {"level_J": level, "theta_rad": theta, "x_m": x_level,
                              "x_expression": f"x = {root}"},
        "paper_x0": paper.INITIAL_X,
        "paper_x0_match": match,
    }
    files.append(write_json(out / "energy.json", summary))
    summary["files"] = _rel(files)
    text = (f"Potential energy U(theta, x) on theta in [-pi, pi], x in [-0.1, 0.1] m; "
            f"minimum {surf.minimum:.6f} J\n"
            f"Initial condition on level {level:g} J at theta = {theta:g} rad: x = {x_level:.10f} m\n"
            f"  from {summary['initial_condition']['x_expression']}")
    if match is not None:
        text += (f"\n  the paper prints x = {paper.INITIAL_X}: "
                 + ("agrees (rounded)" if match == "rounded" else
                    "agrees if truncated (rounded it would be %.4f)" % x_level if match == "truncated"
                    else "DISAGREES"))
    text += "\nWrote: " + ", ".join(summary["files"])
    return summary, text


def run_simulate_free(params: CraneParams, out: Path, t_end: float = 10.0, dt: float = 0.01,
                      method: str = "DOP853", rtol: float = 1e-10, atol: float = 1e-12,
                      x0: float | None = None, theta0: float = 0.0, on_level: float | None = None):
    """Free response of the conservative crane (Section 3); paper Figs. 5 and 6."""
    from .errors import OptionError
    from .plotting import response_plot, save_figure

    model = crane_model(params, "free")
    if on_level is not None and x0 is not None:
        raise OptionError("give either --x0 or --on-level, not both")
    if on_level is not None:
        x0 = level_x(model, on_level, theta0)
    elif x0 is None:
        x0 = PAPER_X0
    z0 = model.state(theta=theta0, x=x0)
    t0 = time.perf_counter()
    res = simulate(model, (0.0, t_end), z0, method=method, rtol=rtol, atol=atol, dt=dt)
    elapsed = time.perf_counter() - t0
    drift = res.energy_drift(params.energy_scale)
    files = [res.to_csv(out / "free.csv")]
    files += save_figure(response_plot(res, "theta", title=r"Free response: $\theta(t)$ (paper Fig. 5)"),
                         out / "free_theta")
    files += save_figure(response_plot(res, "x", title=r"Free response: $x(t)$ (paper Fig. 6)"),
                         out / "free_x")
    summary = {
        "run": "free",
        "initial_state": dict(zip(model.state_names, z0.tolist())),
        "t_end_s": t_end,
        "dt_s": dt,
        "final_state": res.final_state,
        "energy_J": float(res["energy"][0]),
        "relative_energy_drift": drift,
        "energy_scale_J": params.energy_scale,
        "max_abs_theta_rad": float(np.max(np.abs(res["theta"]))),
        "max_abs_x_m": float(np.max(np.abs(res["x"]))),
        "solver": res.stats,
        "success": res.success,
        "message": res.message,
        "wall_time_s": elapsed,
    }
    files.append(write_json(out / "free.json", summary))
    summary["files"] = _rel(files)
    fs = res.final_state
    text = (f"Free response, {method}, rtol={rtol:g}, atol={atol:g}, 0-{t_end:g} s from "
            f"theta0={theta0:g} rad, x0={x0:.6g} m\n"
            f"  final state: theta={fs['theta']:.9f} rad, theta_dot={fs['theta_dot']:.9f} rad/s, "
            f"x={fs['x']:.9f} m, x_dot={fs['x_dot']:.9f} m/s\n"
            f"  max |E(t)-E(0)| / ((m1+m2) g l) = {drift:.3e}   ({res.stats['nfev']} rhs evaluations, "
            f"{elapsed:.2f} s)\n"
            "Wrote: " + ", ".join(summary["files"]))
    return summary, text


def run_reproduce(params: CraneParams, out: Path, progress: bool = True):
    """Everything built so far: derivation, energy levels, free response, modes, audit."""
    import sys

    stages = [
        ("derive", lambda: run_derive(params, "free", out / "derive")),
        ("derive (forced)", lambda: run_derive(params, "forced", out / "derive_forced")),
        ("energy", lambda: run_energy(params, out / "energy")),
        ("free response", lambda: run_simulate_free(params, out / "free")),
        ("modes", lambda: run_modes(params, out / "modes")),
        ("audit", lambda: run_audit(params, out / "audit")),
    ]
    summary: dict = {"stages": {}}
    texts = []
    t_all = time.perf_counter()
    for i, (name, job) in enumerate(stages, 1):
        if progress:
            print(f"[{i}/{len(stages)}] {name} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        s, txt = job()
        s["seconds"] = time.perf_counter() - t0
        s.pop("json", None)
        summary["stages"][name] = s
        texts.append(f"== {name} ({s['seconds']:.1f} s)\n{txt}")
    summary["seconds"] = time.perf_counter() - t_all
    files = [f for s in summary["stages"].values() for f in s.get("files", [])]
    summary["files"] = files
    write_json(out / "summary.json", {k: v for k, v in summary.items()})
    texts.append(f"Done in {summary['seconds']:.1f} s; {len(files) + 1} files under {out}/")
    return summary, "\n\n".join(texts)


def modal_check(params: CraneParams, theta_amplitude: float = 1e-3, t_end: float = 30.0,
                dt: float = 1e-3) -> dict:
    """Nonlinear check of the modes: start on each mode at a small amplitude and measure.

    Returns, per mode, the measured frequency, its relative error against the
    linear one, and the leakage into the other normal coordinate
    (max |xi_other| / max |xi_k|).
    """
    from .analysis.modes import measure_frequencies, mode_initial_state, normal_modes

    modes = normal_modes(params)
    model = crane_model(params, "free")
    out = []
    for k in range(2):
        z0 = mode_initial_state(model, modes, k, theta_amplitude)
        res = simulate(model, (0.0, t_end), z0, dt=dt, rtol=1e-12, atol=1e-15)
        m = measure_frequencies(modes, res)
        other = 1 - k
        out.append({
            "mode": k + 1,
            "theta_amplitude_rad": theta_amplitude,
            "omega_linear": float(modes.omega[k]),
            "omega_measured": m["omega_measured"][k],
            "relative_error": m["relative_error"][k],
            "crossings": m["crossings"][k],
            "leakage": m["xi_max"][other] / m["xi_max"][k],
        })
    return {"method": "normal coordinate of a run started on one mode at rest; period = slope of its "
                      "upward zero crossings (cubic-spline roots) against their index",
            "t_end_s": t_end, "dt_s": dt, "runs": out}


def run_modes(params: CraneParams, out: Path, check: bool = True):
    """Natural frequencies, modes, figures, and the nonlinear check."""
    from .analysis.modes import closed_form_omega, normal_modes
    from .plotting import save_figure
    from .plotting.modes import modal_decomposition_plot, mode_shapes_plot

    modes = normal_modes(params)
    model = crane_model(params, "free")
    closed = closed_form_omega(params)
    e1, e2 = modes.orthogonality_errors()
    summary = modes.as_dict()
    summary["closed_form_omega_rad_s"] = closed.tolist()
    summary["closed_form_vs_eigh_max_rel"] = float(np.max(np.abs(closed - modes.omega) / modes.omega))
    summary["AtTA_minus_I_max"] = e1
    summary["AtUA_minus_diag_max"] = e2
    files = save_figure(mode_shapes_plot(modes, params), out / "mode_shapes")
    small = simulate(model, (0.0, 10.0), model.state(x=1e-3), dt=0.002)
    large = simulate(model, (0.0, 10.0), model.state(x=PAPER_X0), dt=0.002)
    files += save_figure(modal_decomposition_plot(
        [("small amplitude: x(0) = 1 mm (linear regime)", small),
         (f"the paper's start: x(0) = {PAPER_X0} m (nonlinear)", large)], modes),
        out / "modal_decomposition")
    if check:
        summary["nonlinear_check"] = modal_check(params)
    files.append(write_json(out / "modes.json", summary))
    summary["files"] = _rel(files)
    lines = ["Natural frequencies (small oscillations about theta = 0, x = 0), lowest first:"]
    for k in range(2):
        lines.append(f"  mode {k + 1}: omega = {modes.omega[k]:.10f} rad/s, f = {modes.frequency_hz[k]:.8f} Hz, "
                     f"T = {modes.period_s[k]:.8f} s; shape (theta, x) = ({modes.A[0, k]:.6g}, {modes.A[1, k]:.6g})")
    lines.append(f"  closed forms vs generalised eigenproblem: max rel. difference "
                 f"{summary['closed_form_vs_eigh_max_rel']:.1e}")
    lines.append(f"  |A^T T A - I| = {e1:.1e}, |A^T U A - diag(w^2)| = {e2:.1e}")
    if check:
        for run in summary["nonlinear_check"]["runs"]:
            lines.append(f"  nonlinear run on mode {run['mode']} (theta0 = {run['theta_amplitude_rad']:g} rad): "
                         f"omega = {run['omega_measured']:.10f} rad/s, rel. error {run['relative_error']:.1e}, "
                         f"leakage into the other mode {run['leakage']:.1e}")
    lines.append("Wrote: " + ", ".join(summary["files"]))
    return summary, "\n".join(lines)


def run_audit(params: CraneParams, out: Path, markdown: bool = False):
    """Audit of the paper's printed formulas: audit.txt, audit.md, audit.json."""
    from .analysis.audit import audit

    report = audit(params)
    items = report.as_list()
    files = [write_text(out / "audit.txt", report.text() + "\n"),
             write_text(out / "audit.md", report.markdown() + "\n"),
             write_json(out / "audit.json", items)]
    summary = {"items": items, "counts": report.counts(), "files": _rel(files)}
    summary["json"] = items  # `gantrylab audit --json` prints the list of items
    text = report.markdown() if markdown else report.text()
    return summary, text + "\nWrote: " + ", ".join(summary["files"])
