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

__all__ = ["run_derive", "run_energy", "run_simulate_free", "run_reproduce"]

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
    """Everything built so far: derivation, energy levels, free response."""
    import sys

    stages = [
        ("derive", lambda: run_derive(params, "free", out / "derive")),
        ("derive (forced)", lambda: run_derive(params, "forced", out / "derive_forced")),
        ("energy", lambda: run_energy(params, out / "energy")),
        ("free response", lambda: run_simulate_free(params, out / "free")),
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
        summary["stages"][name] = s
        texts.append(f"== {name} ({s['seconds']:.1f} s)\n{txt}")
    summary["seconds"] = time.perf_counter() - t_all
    files = [f for s in summary["stages"].values() for f in s.get("files", [])]
    summary["files"] = files
    write_json(out / "summary.json", {k: v for k, v in summary.items()})
    texts.append(f"Done in {summary['seconds']:.1f} s; {len(files) + 1} files under {out}/")
    return summary, "\n\n".join(texts)
