"""The stages of ``gantrylab reproduce``: each one job of :mod:`gantrylab.app.jobs.paper` (or a figure).

Every stage is a top-level function ``stage(ctx, deps) -> dict`` so that it can
run in a worker process: ``ctx`` is a :class:`StageContext` (parameters, the
folder being built, the gains), ``deps`` the summaries of the stages it
depends on.  A stage writes only inside its own sub-folder and returns a
JSON-ready summary with the list of its files.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gantrylab.params import PRESETS, CraneParams

__all__ = ["StageContext", "Stage", "STAGES"]


@dataclass(frozen=True)
class StageContext:
    """What every stage gets.

    Parameters
    ----------
    params : CraneParams
        The crane.
    root : Path
        The folder being built (a temporary folder beside the output).
    gains : dict
        ``"paper"`` and ``"tuned"``: a :class:`~gantrylab.control.law.TwoLoopGains`,
        or the message of the error that prevented loading it.
    """

    params: CraneParams
    root: Path
    gains: dict = field(default_factory=dict)

    def gain(self, name: str):
        """The gains ``name``; raises ``RuntimeError`` with the loading error if they are missing."""
        g = self.gains.get(name)
        if isinstance(g, str) or g is None:
            raise RuntimeError(f"gains '{name}' unavailable: {g or 'not given'}")
        return g


@dataclass(frozen=True)
class Stage:
    """One stage: its name, sub-folder, function, dependencies and a cost estimate [s] for scheduling."""

    name: str
    folder: str
    fn: Callable[[StageContext, dict], dict]
    after: tuple[str, ...] = ()
    cost: float = 1.0


# --------------------------------------------------------------------------- the jobs
def derivation(ctx: StageContext, deps: dict) -> dict:
    """Section 2: energies, Lagrangian, Euler-Lagrange equations; numeric terms vs eqs. (19)-(20)."""
    from gantrylab.app.jobs.paper import run_derive

    return run_derive(ctx.params, "free", ctx.root / "derivation").summary


def derivation_forced(ctx: StageContext, deps: dict) -> dict:
    """Section 5: the equations with friction and force (eqs. 45-47)."""
    from gantrylab.app.jobs.paper import run_derive

    return run_derive(ctx.params, "forced", ctx.root / "derivation_forced").summary


def equations(ctx: StageContext, deps: dict) -> dict:
    """Typeset the derived equations as SVG images (matplotlib mathtext, offline)."""
    from gantrylab.app.report.maths import render_equations

    free = deps["derivation"]["latex"]
    forced = deps["derivation (forced)"]["latex"]
    eqs = {f"free_{k}": v for k, v in free.items()}
    eqs.update({f"forced_{k}": v for k, v in forced.items() if k in ("EL_theta", "EL_x", "M", "f")})
    files, shown = render_equations(eqs, ctx.root / "equations")
    return {"images": shown, "files": [str(p) for p in files]}


def energy(ctx: StageContext, deps: dict) -> dict:
    """Section 3: potential-energy surface and contours (Figs. 3, 4), x(0) on the level 0."""
    from gantrylab.app.jobs.paper import run_energy

    return run_energy(ctx.params, ctx.root / "energy").summary


def free_response(ctx: StageContext, deps: dict) -> dict:
    """Section 3: the free response from Table 2 (Figs. 5, 6)."""
    from gantrylab.app.jobs.paper import run_simulate_free

    return run_simulate_free(ctx.params, ctx.root / "free").summary


def modes(ctx: StageContext, deps: dict) -> dict:
    """Section 4: natural frequencies, mode shapes, normal coordinates, nonlinear check."""
    from gantrylab.app.jobs.paper import run_modes

    return run_modes(ctx.params, ctx.root / "modes").summary


def audit(ctx: StageContext, deps: dict) -> dict:
    """Every printed formula of the paper against the derivation."""
    from gantrylab.app.jobs.paper import run_audit

    return run_audit(ctx.params, ctx.root / "audit").summary


def open_loop(ctx: StageContext, deps: dict) -> dict:
    """Section 5: F = 0.1 N for 2 s (Figs. 9, 10)."""
    from gantrylab.app.jobs.paper import run_open_loop

    return run_open_loop(ctx.params, ctx.root / "open_loop").summary


def _closed(ctx: StageContext, name: str) -> dict:
    from gantrylab.app.jobs.paper import run_closed_loop
    from gantrylab.control.path import TanhPath

    return run_closed_loop(ctx.params, ctx.root / f"closed_loop_{name}", ctx.gain(name), TanhPath()).summary


def closed_loop_paper(ctx: StageContext, deps: dict) -> dict:
    """Section 5: the two-PID loop with the paper's gains (Tables 3, 4; Figs. 12, 13)."""
    return _closed(ctx, "paper")


def closed_loop_tuned(ctx: StageContext, deps: dict) -> dict:
    """Section 5: the same loop with the tuned gains."""
    return _closed(ctx, "tuned")


def _stability(ctx: StageContext, name: str) -> dict:
    from gantrylab.app.jobs.paper import run_stability

    return run_stability(ctx.params, ctx.root / f"stability_{name}", ctx.gain(name)).summary


def stability_paper(ctx: StageContext, deps: dict) -> dict:
    """Closed-loop eigenvalues with the paper's gains, measured growth, long run, block diagram (Fig. 11)."""
    return _stability(ctx, "paper")


def stability_tuned(ctx: StageContext, deps: dict) -> dict:
    """Closed-loop eigenvalues with the tuned gains, measured decay, long run."""
    return _stability(ctx, "tuned")


def _crosscheck(ctx: StageContext, run: str, controller=None) -> dict:
    from gantrylab.app.jobs.crosscheck import run_crosscheck

    return run_crosscheck(ctx.params, ctx.root / "crosscheck" / run, run=run, controller=controller).summary


def crosscheck_free(ctx: StageContext, deps: dict) -> dict:
    """MuJoCo against our equations, free response (our counterpart of the paper's Fig. 7)."""
    return _crosscheck(ctx, "free")


def crosscheck_open_loop(ctx: StageContext, deps: dict) -> dict:
    """MuJoCo against our equations, open-loop force (friction and force)."""
    return _crosscheck(ctx, "open-loop")


def crosscheck_closed_loop(ctx: StageContext, deps: dict) -> dict:
    """MuJoCo against our equations in closed loop: the paper's two-PID law (Tables 3-4) on the default path.

    MuJoCo evaluates the law in every RK4 stage through its control callback
    (10 s: growing, but still small, since the paper's gains are unstable).
    """
    from gantrylab.control.law import TwoLoopPID, gains_preset
    from gantrylab.control.path import TanhPath
    from gantrylab.model.numeric import crane_model

    ctl = TwoLoopPID(crane_model(ctx.params, "forced"), gains_preset("paper"), TanhPath())
    return _crosscheck(ctx, "closed-loop", controller=ctl)


def figures(ctx: StageContext, deps: dict) -> dict:
    """Schematic (Figs. 1, 8) with the parameters it is drawn from, the reference path (eq. 50), tables 1-4 as CSV."""
    from gantrylab.app.jobs.paper import PAPER_X0
    from gantrylab.control.path import TanhPath
    from gantrylab.io import write_csv, write_table
    from gantrylab.model import paper
    from gantrylab.params import FIELDS
    from gantrylab.plotting import save_figure
    from gantrylab.plotting.schematic import crane_schematic_plot

    out = ctx.root / "figures"
    p = ctx.params
    files = save_figure(crane_schematic_plot(p), out / "schematic")
    files.append(
        write_table(
            out / "schematic.csv",
            ["name", "description", "unit", "value"],
            [[k, FIELDS[k].description, FIELDS[k].unit, getattr(p, k)] for k in FIELDS],
        )
    )
    # the reference path and its derivatives
    path = TanhPath()
    t = np.linspace(0.0, path.T + 10.0, 2001)
    d = path.derivatives(t)
    files += save_figure(_path_plot(t, d, path), out / "reference_path")
    files.append(
        write_csv(
            out / "reference_path.csv",
            ["t [s]", "x_ref [m]", "x_ref_dot [m/s]", "x_ref_ddot [m/s^2]"],
            [t, d[0], d[1], d[2]],
        )
    )
    # tables
    table_paper = PRESETS["paper"]
    rows1 = [[k, FIELDS[k].description, FIELDS[k].unit, table_paper.get(k), getattr(p, k)] for k in FIELDS]
    files.append(
        write_table(
            out / "table1_parameters.csv",
            ["name", "description", "unit", "paper (Table 1 / paper preset)", "this run"],
            rows1,
        )
    )
    files.append(
        write_table(
            out / "table2_initial_conditions.csv",
            ["state", "unit", "paper (Table 2)", "this run"],
            [
                ["x(0)", "m", paper.INITIAL_X, PAPER_X0],
                ["x_dot(0)", "m/s", 0, 0.0],
                ["theta(0)", "rad", 0, 0.0],
                ["theta_dot(0)", "rad/s", 0, 0.0],
            ],
        )
    )
    rows = []
    for loop, table in (("theta", "Table 3"), ("x", "Table 4")):
        for term in ("kp", "ki", "kd"):
            tuned = ctx.gains.get("tuned")
            tv = getattr(getattr(tuned, loop), term) if not isinstance(tuned, (str, type(None))) else ""
            rows.append([loop, term, table, paper.GAINS[loop][term], tv])
    files.append(write_table(out / "table3_4_gains.csv", ["loop", "term", "paper table", "paper", "tuned"], rows))
    return {
        "path": path.describe(),
        "path_max_speed_m_s": float(np.max(d[1])),
        "path_max_acceleration_m_s2": float(np.max(np.abs(d[2]))),
        "files": [str(f) for f in files],
    }


def _path_plot(t, d, path):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 6.0), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    labels = [r"$x^*$ [m]", r"$\dot x^*$ [m/s]", r"$\ddot x^*$ [m/s$^2$]"]
    for ax, y, lab in zip(axes, d[:3], labels):
        ax.plot(t, y, color="#2ca02c", lw=1.5)
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
        ax.axhline(0.0, color="k", lw=0.5)
    axes[0].axhline(path.d, color="0.4", lw=0.8, ls=":", label=f"d = {path.d:g} m")
    axes[0].axvline(path.T / 2, color="0.4", lw=0.8, ls="--", label=f"T/2 = {path.T / 2:g} s")
    axes[0].legend(loc="lower right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(t[0], t[-1])
    fig.suptitle(
        r"Reference path $x^*(t) = \frac{d}{2}\tanh(\alpha(t - T/2)) + \frac{d}{2}$ (paper eq. 50)"
        f"\n{path.describe()}",
        fontsize=10,
    )
    return fig


def animation_free(ctx: StageContext, deps: dict) -> dict:
    """The crane moving: the free response (first 5 s, half speed)."""
    from gantrylab.plotting.animation import animate, animation_frames, read_run_csv

    out = ctx.root / "animation"
    motion = read_run_csv(ctx.root / "free" / "free.csv")
    files = animate(
        ctx.params,
        motion,
        out / "free",
        t_max=5.0,
        speed=0.5,
        fps=20.0,
        title="Free response from Table 2 (spring, no friction)",
    )
    files += animation_frames(
        ctx.params,
        motion,
        [0.0, 0.25, 2.5],
        out / "free_frame",
        title="Free response from Table 2 (spring, no friction)",
    )
    return {"files": [str(f) for f in files], "t_max_s": 5.0, "speed": 0.5, "fps": 20.0}


def animation_closed_loop(ctx: StageContext, deps: dict) -> dict:
    """The crane moving: the two-PID loop with the tuned gains along the reference path."""
    from gantrylab.plotting.animation import animate, animation_frames, read_run_csv

    out = ctx.root / "animation"
    motion = read_run_csv(ctx.root / "closed_loop_tuned" / "closed_loop.csv")
    title = "Closed loop, tuned gains: the cart follows x* (green)"
    files = animate(ctx.params, motion, out / "closed_loop", speed=1.0, fps=10.0, title=title)
    files += animation_frames(
        ctx.params, motion, [0.0, 5.0, 6.0, float(motion.t[-1])], out / "closed_loop_frame", title=title
    )
    return {"files": [str(f) for f in files], "speed": 1.0, "fps": 10.0}


#: What the report's comparison runs: a subset of ``gantrylab compare`` (which runs 0.2, 0.5, 1.0 m,
#: the rope and the sphere-mass perturbations, and each perturbed plant's own optimum).
COMPARE_SUBSET = {"distances": (0.5,), "perturbations": (("l", 0.8), ("l", 1.2)), "own_optimum": False}


def beyond_the_paper(ctx: StageContext, deps: dict) -> dict:
    """Beyond the paper: every controller on the 0.5 m move, both cranes, nominal and rope +-20 %."""
    from gantrylab.app.jobs.compare import run_compare

    summary = run_compare(ctx.params, ctx.root / "compare", **COMPARE_SUBSET).summary
    summary["subset"] = {
        k: (list(map(list, v)) if k == "perturbations" else (list(v) if isinstance(v, tuple) else v))
        for k, v in COMPARE_SUBSET.items()
    }
    return summary


#: The pipeline, in the paper's order.  ``cost`` is a rough time [s] used to start long stages first.
STAGES: tuple[Stage, ...] = (
    Stage("derivation", "derivation", derivation, cost=3.3),
    Stage("derivation (forced)", "derivation_forced", derivation_forced, cost=2.4),
    Stage("equations", "equations", equations, after=("derivation", "derivation (forced)"), cost=2.0),
    Stage("energy", "energy", energy, cost=2.6),
    Stage("free response", "free", free_response, cost=1.3),
    Stage("cross-check free", "crosscheck/free", crosscheck_free, cost=4.0),
    Stage("modes", "modes", modes, cost=7.6),
    Stage("audit", "audit", audit, cost=8.8),
    Stage("figures and tables", "figures", figures, cost=1.5),
    Stage("open loop", "open_loop", open_loop, cost=0.7),
    Stage("cross-check open loop", "crosscheck/open-loop", crosscheck_open_loop, cost=3.0),
    Stage("closed loop (paper gains)", "closed_loop_paper", closed_loop_paper, cost=3.0),
    Stage("closed loop (tuned gains)", "closed_loop_tuned", closed_loop_tuned, cost=3.0),
    Stage("stability (paper gains)", "stability_paper", stability_paper, cost=6.6),
    Stage("stability (tuned gains)", "stability_tuned", stability_tuned, cost=6.6),
    Stage("cross-check closed loop", "crosscheck/closed-loop", crosscheck_closed_loop, cost=9.0),
    Stage("animation (free)", "animation", animation_free, after=("free response",), cost=2.5),
    Stage(
        "animation (closed loop)", "animation", animation_closed_loop, after=("closed loop (tuned gains)",), cost=3.0
    ),
    Stage("beyond the paper", "compare", beyond_the_paper, cost=40.0),
)


def finite(v) -> float | None:
    """``v`` as a float, or None if it is not finite (JSON has no inf/NaN)."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None
