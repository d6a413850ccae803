"""Command-line interface: argument parsing and printing only.

Every command takes ``--params FILE``, ``--set NAME=VALUE`` (repeatable),
``--out DIR`` and ``--json``.  A user mistake prints one line and exits with
code 2; a check that ran and failed exits with 1; success is 0.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Sequence

from gantrylab import _checks
from gantrylab._version import __version__
from gantrylab.errors import GantrylabError, OptionError
from gantrylab.params import CraneParams, apply_overrides, load_params, preset

__all__ = ["main", "build_parser"]


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are a single line and exit code 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def _finite(text: str) -> float:
    return _checks.number_text(None, text, error=argparse.ArgumentTypeError)


def _positive(text: str) -> float:
    return _checks.number_text(None, text, 0.0, error=argparse.ArgumentTypeError)


def _common(p: argparse.ArgumentParser, out_default: str) -> None:
    g = p.add_argument_group("parameters and output")
    g.add_argument("--params", metavar="FILE", help="TOML parameter file (default: the 'paper' preset)")
    g.add_argument("--preset", default=None, help="named parameter preset (default: paper)")
    g.add_argument("--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE",
                   help="override one parameter, SI units (repeatable), e.g. --set l=0.3")
    g.add_argument("--out", metavar="DIR", default=out_default, help=f"output folder (default: {out_default})")
    g.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")


def _sim_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("integration")
    g.add_argument("--t-end", type=_positive, default=None,
                   help="end time [s] (default 10; closed loop: T + 10)")
    g.add_argument("--dt", type=_positive, default=0.01, help="output sampling period [s] (default 0.01)")
    g.add_argument("--method", default="DOP853",
                   choices=("DOP853", "RK45", "RK23", "Radau", "BDF", "LSODA"),
                   help="integrator (default DOP853)")
    g.add_argument("--rtol", type=_positive, default=1e-10, help="relative tolerance (default 1e-10)")
    g.add_argument("--atol", type=_positive, default=1e-12, help="absolute tolerance (default 1e-12)")
    g.add_argument("--x0", type=_finite, default=None,
                   help="initial cart position [m] (default: the paper's 0.0624)")
    g.add_argument("--theta0", type=_finite, default=0.0, help="initial angle [rad] (default 0)")
    g.add_argument("--on-level", type=_finite, default=None, metavar="E",
                   help="take x0 on the potential level E [J] at --theta0 (instead of --x0)")


def _control_options(p: argparse.ArgumentParser, path: bool = True) -> None:
    g = p.add_argument_group("closed loop")
    g.add_argument("--gains", default="paper", metavar="paper|tuned|FILE",
                   help="gain preset or TOML file (default paper: Tables 3 and 4)")
    g.add_argument("--Ts", type=_positive, default=None, help="sampling period [s] (default: continuous)")
    g.add_argument("--limit", type=_positive, default=None, help="force limit |F| [N] (default: the gains')")
    if path:
        g.add_argument("--distance", type=_positive, default=0.5, help="path distance d [m] (default 0.5)")
        g.add_argument("--duration", type=_positive, default=10.0, help="path time scale T [s] (default 10)")
        g.add_argument("--alpha", type=_positive, default=1.5, help="path steepness alpha [1/s] (default 1.5)")


def _gains(args):
    from gantrylab.control.law import resolve_gains

    g = resolve_gains(args.gains)
    if args.Ts is not None:
        g = g.replace(Ts=args.Ts)
    if args.limit is not None:
        g = g.replace(limit=args.limit)
    return g


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``gantrylab`` command."""
    parser = _Parser(prog="gantrylab",
                     description="Dynamics and anti-sway control of a gantry crane "
                                 "(the paper of Ospina-Henao & Lopez-Suspes, and beyond).")
    parser.add_argument("--version", action="version", version=f"gantrylab {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("derive", help="print the equations of motion and the numeric coefficients")
    p.add_argument("--config", default="free", choices=("free", "forced", "full"),
                   help="free: spring, no friction (Section 3); forced: no spring, friction, "
                        "force F (Section 5); full: all terms (default free)")
    p.add_argument("--latex", action="store_true", help="print LaTeX instead of text")
    _common(p, "out/derive")

    p = sub.add_parser("energy", help="potential-energy surface, contours and the initial condition")
    p.add_argument("--levels", default="0,0.1,0.2",
                   help="comma-separated contour levels [J] (default 0,0.1,0.2 as the paper)")
    p.add_argument("--level", type=_finite, default=0.0, help="level of the initial condition [J] (default 0)")
    p.add_argument("--theta", type=_finite, default=0.0, help="angle of the initial condition [rad] (default 0)")
    _common(p, "out/energy")

    p = sub.add_parser("simulate", help="simulate a response: free, open-loop or closed-loop")
    p.add_argument("run", choices=("free", "open-loop", "closed-loop"),
                   help="free: the conservative crane of Section 3; open-loop: F = 0.1 N for 2 s (Figs. 9, 10); "
                        "closed-loop: the paper's two PID loops along the tanh path (Figs. 12, 13)")
    _sim_options(p)
    g = p.add_argument_group("open loop")
    g.add_argument("--force", type=_finite, default=0.1, help="open-loop force [N] (default 0.1)")
    g.add_argument("--force-duration", type=_positive, default=2.0, help="how long it is held [s] (default 2)")
    g = p.add_argument_group("closed loop")
    g.add_argument("--engine", choices=("scipy", "fast"), default="scipy",
                   help="scipy: gantrylab.simulate; fast: the compiled kernel (gantrylab.fast; first use compiles "
                        "for about a minute, later runs load the cache) (default scipy)")
    _control_options(p)
    _common(p, "out/simulate")

    p = sub.add_parser("stability", help="closed-loop eigenvalues, structure, margins, long-run evidence")
    _control_options(p, path=False)
    p.add_argument("--long-run", type=_positive, default=120.0, help="length of the evidence run [s] (default 120)")
    _common(p, "out/stability")

    p = sub.add_parser("tune", help="optimise the two-PID gains against the paper's objective")
    p.add_argument("--maxiter", type=int, default=150, help="Nelder-Mead iterations (default 150)")
    p.add_argument("--force-limit", type=_positive, default=2.0, help="|F| limit [N] (default 2)")
    p.add_argument("--install", action="store_true",
                   help="also make the result the package's 'tuned' preset")
    _common(p, "out/tune")

    p = sub.add_parser("modes", help="natural frequencies, normal modes, figures, nonlinear check")
    p.add_argument("--no-check", action="store_true", help="skip the nonlinear small-amplitude check")
    _common(p, "out/modes")

    p = sub.add_parser("audit", help="the paper's printed formulas against the derivation")
    p.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    _common(p, "out/audit")

    p = sub.add_parser("crosscheck", help="the crane in MuJoCo against gantrylab: free, open-loop, closed-loop")
    p.add_argument("run", nargs="?", default="all", choices=("free", "open-loop", "closed-loop", "all"),
                   help="which run (default all)")
    p.add_argument("--tolerance", type=_finite, default=1e-6,
                   help="required max|dtheta| [rad] and max|dx| [m] at the MuJoCo step (default 1e-6)")
    p.add_argument("--timestep", type=_finite, default=1e-3,
                   help="MuJoCo RK4 step h [s]; also run at h/2 (default 1e-3; must divide 2 s and t-end)")
    p.add_argument("--t-end", type=_finite, default=10.0, help="duration of each run [s] (default 10)")
    _control_options(p)
    _common(p, "out/crosscheck")

    p = sub.add_parser("reproduce", help="the whole paper: every stage, report.html + report.md, summary.json")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--workers", type=int, default=2, choices=(1, 2, 3, 4),
                   help="processes for the independent stages (default 2)")
    _common(p, "out")

    from gantrylab.studies.compare import cli as compare_cli

    p = sub.add_parser("compare", help=compare_cli.HELP)
    _common(p, "out/compare")
    compare_cli.add_arguments(p)

    from gantrylab.studies.sweep import cli as sweep_cli

    p = sub.add_parser("sweep", help="Monte-Carlo and grid sweeps of the closed loop from a TOML file "
                                     "(Dask chunks, Parquet, --resume, summary and figures)")
    sweep_cli.add_arguments(p)

    p = sub.add_parser("animate", help="animate a run CSV (t [s], theta [rad], x [m], optional x_ref [m]): "
                                       "GIF, and MP4 where ffmpeg exists")
    p.add_argument("csv", help="a run a command wrote, e.g. out/free/free.csv")
    p.add_argument("--fps", type=_positive, default=10.0, help="frames per second (default 10)")
    p.add_argument("--speed", type=_positive, default=1.0, help="simulated seconds per second (default 1)")
    p.add_argument("--t-max", type=_positive, default=None, help="animate only up to this time [s]")
    _common(p, "")
    return parser


def _params(args) -> CraneParams:
    if args.params and args.preset:
        raise OptionError("give either --params FILE or --preset NAME, not both")
    base = load_params(args.params) if args.params else preset(args.preset or "paper")
    return apply_overrides(base, args.overrides)


def _emit(args, summary: dict, text: str) -> None:
    if args.json:
        print(json.dumps(summary.get("json", summary), indent=2))
    else:
        print(text)


def _parse_levels(text: str) -> tuple[float, ...]:
    try:
        levels = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise OptionError(f"--levels {text!r} is invalid; allowed: comma-separated numbers [J]") from None
    if not levels or not all(math.isfinite(v) for v in levels):
        raise OptionError(f"--levels {text!r} is invalid; allowed: comma-separated finite numbers [J]")
    return tuple(sorted(set(levels)))


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        from gantrylab.app.jobs import paper as commands

        if args.command == "sweep":  # the TOML file holds the crane: no --params or --set
            from gantrylab.app.commands.sweep import run_command as run_sweep_command

            try:
                summary, text = run_sweep_command(args)
            except KeyboardInterrupt:
                print(f"gantrylab sweep: interrupted; the finished chunks are kept in {args.out!r}: continue with "
                      "--resume", file=sys.stderr)
                return 130
            _emit(args, summary, text)
            return 0
        params = _params(args)
        out = Path(args.out)
        if args.command == "derive":
            summary, text = commands.run_derive(params, args.config, out, latex=args.latex)
        elif args.command == "energy":
            summary, text = commands.run_energy(params, out, _parse_levels(args.levels),
                                                args.level, args.theta)
        elif args.command == "simulate" and args.run == "free":
            summary, text = commands.run_simulate_free(
                params, out, t_end=args.t_end or 10.0, dt=args.dt, method=args.method, rtol=args.rtol,
                atol=args.atol, x0=args.x0, theta0=args.theta0, on_level=args.on_level)
        elif args.command == "simulate" and args.run == "open-loop":
            summary, text = commands.run_open_loop(params, out, force=args.force, duration=args.force_duration,
                                                   t_end=args.t_end or 10.0, dt=args.dt)
        elif args.command == "simulate":
            from gantrylab.control.path import TanhPath

            path = TanhPath(d=args.distance, T=args.duration, alpha=args.alpha)
            summary, text = commands.run_closed_loop(params, out, _gains(args), path, t_end=args.t_end,
                                                     dt=args.dt, engine=args.engine)
        elif args.command == "stability":
            summary, text = commands.run_stability(params, out, _gains(args), long_run=args.long_run)
        elif args.command == "tune":
            summary, text = commands.run_tune(params, out, maxiter=args.maxiter, force_limit=args.force_limit,
                                              install=args.install, progress=not args.json)
        elif args.command == "modes":
            summary, text = commands.run_modes(params, out, check=not args.no_check)
        elif args.command == "audit":
            summary, text = commands.run_audit(params, out, markdown=args.markdown)
        elif args.command == "crosscheck":
            from gantrylab.control.law import TwoLoopPID
            from gantrylab.control.path import TanhPath
            from gantrylab.app.jobs.crosscheck import run_crosscheck
            from gantrylab.model.numeric import crane_model

            controller = TwoLoopPID(crane_model(params, "forced"), _gains(args),
                                    TanhPath(d=args.distance, T=args.duration, alpha=args.alpha))
            summary, text = run_crosscheck(params, out, run=args.run, tolerance=args.tolerance,
                                           timestep=args.timestep, controller=controller, t_end=args.t_end)
        elif args.command == "compare":
            from gantrylab.app.commands.compare import run_command as run_compare_command

            summary, text = run_compare_command(args, params)
        elif args.command == "reproduce":
            from gantrylab.app.report.pipeline import run_reproduce

            summary, text = run_reproduce(params, out, quiet=args.quiet or args.json, workers=args.workers)
        elif args.command == "animate":
            from gantrylab.plotting.animation import animate_csv

            files = animate_csv(args.csv, params, out=args.out or None, fps=args.fps, speed=args.speed,
                                t_max=args.t_max)
            summary = {"files": [str(f) for f in files]}
            text = "Wrote: " + ", ".join(summary["files"])
        else:  # pragma: no cover - argparse restricts the choices
            raise OptionError(f"unknown command {args.command!r}")
    except GantrylabError as exc:
        print(f"gantrylab: error: {exc}", file=sys.stderr)
        return 2
    _emit(args, summary, text)
    return int(summary.get("exit_code", 0))


def entry_point() -> None:  # pragma: no cover - console script
    """Console-script entry: ``sys.exit(main())``."""
    sys.exit(main())


if __name__ == "__main__":  # pragma: no cover
    entry_point()
