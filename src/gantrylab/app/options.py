"""Options shared by the commands: argparse types, option groups, the crane from the options."""

from __future__ import annotations

import argparse
import math

from gantrylab import _checks
from gantrylab.errors import OptionError
from gantrylab.params import CraneParams, apply_overrides, load_params, preset

__all__ = [
    "Parser",
    "finite",
    "positive",
    "integer_at_least",
    "add_common",
    "add_integration",
    "add_closed_loop",
    "crane_params",
    "gains_from",
    "tanh_path_from",
    "parse_numbers",
]


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are a single line and exit code 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def finite(text: str) -> float:
    """argparse type: a finite number."""
    return _checks.number_text(None, text, error=argparse.ArgumentTypeError)


def positive(text: str) -> float:
    """argparse type: a finite number > 0."""
    return _checks.number_text(None, text, 0.0, error=argparse.ArgumentTypeError)


def integer_at_least(low: int):
    """argparse type: an integer >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < low:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer >= {low}")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


def add_common(p: argparse.ArgumentParser, out_default: str, crane: bool = True) -> None:
    """``--params``, ``--preset``, ``--set`` (when ``crane``), ``--out`` and ``--json``."""
    g = p.add_argument_group("parameters and output")
    if crane:
        g.add_argument("--params", metavar="FILE", help="TOML parameter file (default: the 'paper' preset)")
        g.add_argument("--preset", default=None, help="named parameter preset (default: paper)")
        g.add_argument(
            "--set",
            dest="overrides",
            action="append",
            default=[],
            metavar="NAME=VALUE",
            help="override one parameter, SI units (repeatable), e.g. --set l=0.3",
        )
    shown = out_default or "beside the input"
    g.add_argument("--out", metavar="DIR", default=out_default, help=f"output folder (default: {shown})")
    g.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")


def add_integration(p: argparse.ArgumentParser) -> None:
    """End time, output period, integrator, tolerances and the initial state."""
    g = p.add_argument_group("integration")
    g.add_argument("--t-end", type=positive, default=None, help="end time [s] (default 10; closed loop: T + 10)")
    g.add_argument("--dt", type=positive, default=0.01, help="output sampling period [s] (default 0.01)")
    g.add_argument(
        "--method",
        default="DOP853",
        choices=("DOP853", "RK45", "RK23", "Radau", "BDF", "LSODA"),
        help="integrator (default DOP853)",
    )
    g.add_argument("--rtol", type=positive, default=1e-10, help="relative tolerance (default 1e-10)")
    g.add_argument("--atol", type=positive, default=1e-12, help="absolute tolerance (default 1e-12)")
    g.add_argument("--x0", type=finite, default=None, help="initial cart position [m] (default: the paper's 0.0624)")
    g.add_argument("--theta0", type=finite, default=0.0, help="initial angle [rad] (default 0)")
    g.add_argument(
        "--on-level",
        type=finite,
        default=None,
        metavar="E",
        help="take x0 on the potential level E [J] at --theta0 (instead of --x0)",
    )


def add_closed_loop(p: argparse.ArgumentParser, path: bool = True) -> None:
    """The gains, the sampling period, the force limit and (when ``path``) the tanh path."""
    g = p.add_argument_group("closed loop")
    g.add_argument(
        "--gains",
        default="paper",
        metavar="paper|tuned|FILE",
        help="gain preset or TOML file (default paper: Tables 3 and 4)",
    )
    g.add_argument("--Ts", type=positive, default=None, help="sampling period [s] (default: continuous)")
    g.add_argument("--limit", type=positive, default=None, help="force limit |F| [N] (default: the gains')")
    if path:
        g.add_argument("--distance", type=positive, default=0.5, help="path distance d [m] (default 0.5)")
        g.add_argument("--duration", type=positive, default=10.0, help="path time scale T [s] (default 10)")
        g.add_argument("--alpha", type=positive, default=1.5, help="path steepness alpha [1/s] (default 1.5)")


def crane_params(args: argparse.Namespace) -> CraneParams:
    """The crane the options name: ``--params FILE`` or ``--preset NAME`` (default paper), then ``--set``."""
    if args.params and args.preset:
        raise OptionError("give either --params FILE or --preset NAME, not both")
    base = load_params(args.params) if args.params else preset(args.preset or "paper")
    return apply_overrides(base, args.overrides)


def gains_from(args: argparse.Namespace):
    """The two-PID gains the options name (``--gains``, with ``--Ts`` and ``--limit`` applied)."""
    from gantrylab.control.law import resolve_gains

    g = resolve_gains(args.gains)
    if args.Ts is not None:
        g = g.replace(Ts=args.Ts)
    if args.limit is not None:
        g = g.replace(limit=args.limit)
    return g


def tanh_path_from(args: argparse.Namespace):
    """The tanh path of ``--distance``, ``--duration`` and ``--alpha``."""
    from gantrylab.control.path import TanhPath

    return TanhPath(d=args.distance, T=args.duration, alpha=args.alpha)


def parse_numbers(option: str, text: str, unit: str, positive_only: bool = False) -> tuple[float, ...]:
    """A comma-separated list of finite numbers (``"0,0.1,0.2"``), for an option named ``option``.

    Raises
    ------
    OptionError
        Unless the text is a non-empty list of finite numbers (> 0 with ``positive_only``).
    """
    kind = "numbers > 0" if positive_only else "numbers"
    try:
        values = tuple(float(v) for v in str(text).split(",") if v.strip())
    except ValueError:
        raise OptionError(f"{option} {text!r} is invalid; allowed: comma-separated {kind} [{unit}]") from None
    if not values or not all(math.isfinite(v) and (v > 0 or not positive_only) for v in values):
        raise OptionError(f"{option} {text!r} is invalid; allowed: comma-separated finite {kind} [{unit}]")
    return values
