"""``gantrylab compare``: anti-sway controllers on the standard moves, against the time-optimal limit.

Which designs a crane gets in the standard scenarios (``--designs``):

- the paper's crane (``--preset paper`` or ``light``, the default, or a
  parameter file holding one of them): the paper's constants (2 N, 2 mm and 0.1°, the
  ``tuned`` gains, one set of LQR weights), as ``gantrylab reproduce`` runs
  them; ``--designs scaled`` gives it designs from its own scales;
- ``--preset industrial`` and the laboratory members ``ip02-pendulum`` and
  ``inteco-3dcrane`` (as their paper-equivalent cranes,
  :func:`~gantrylab.studies.scaled.paper_equivalent`): designs from the crane's
  own scales (:func:`~gantrylab.studies.compare.scaled_run.compare_cranes`);
  a parameter file of another crane of the paper's type, by the file's name;
  ``--designs paper`` is refused on them (the paper's constants are sized for
  the paper's crane);
- a member with no paper equivalent (``two-load``) is refused, in one line
  that says what to use instead.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gantrylab import _checks
from gantrylab.app.commands.base import Command
from gantrylab.app.commands.compare_campaign import add_campaign_arguments, run_campaign_command
from gantrylab.app.jobs.compare import run_compare
from gantrylab.app.options import ModeOptions, add_common, forced_crane_params, parse_numbers
from gantrylab.app.result import JobResult
from gantrylab.errors import OptionError, ParameterError
from gantrylab.params import CraneParams
from gantrylab.sim.progress import Progress
from gantrylab.studies.compare.controllers import DEFAULT_CONTROLLERS, REGISTRY, resolve_controllers
from gantrylab.studies.compare.run import CRANE_CHOICES
from gantrylab.studies.compare.scenarios import DISTANCES, FORCE_LIMIT, LIGHT_B1, check_distances, check_force_limit

__all__ = ["HELP", "COMMAND", "MODES", "add_arguments", "run_command", "parse_distances", "scenario_crane"]

HELP = "compare anti-sway controllers on the standard moves, nominal and perturbed, against the time-optimal limit"

_SCENARIOS, _CAMPAIGN = "(the standard scenarios)", "--draws N (a campaign)"
#: The options of each mode (an option of the other mode, given, is refused).
MODES = ModeOptions(
    "compare",
    {
        _SCENARIOS: ("--distances", "--controllers", "--force-limit", "--crane", "--light-b1", "--t-end", "--dt",
                     "--no-own-optimum", "--no-figures", "--workers", "--designs", "--realistic"),
        _CAMPAIGN: ("--draws", "--seed", "--realistic", "--distances", "--controllers", "--force-limit", "--workers"),
    },
    defaults={},
)  # fmt: skip
_SCENARIO_DEFAULTS = {"distances": ",".join(f"{d:g}" for d in DISTANCES), "controllers": ",".join(DEFAULT_CONTROLLERS),
                      "force_limit": FORCE_LIMIT, "crane": "both", "light_b1": LIGHT_B1, "t_end": 10.0, "dt": 1e-3,
                      "no_own_optimum": False, "no_figures": False}  # fmt: skip
#: The scenario options whose defaults come from the crane with scaled designs (None: the crane's).
_SCALED_FROM_CRANE = ("distances", "force_limit", "t_end", "dt")
#: The cranes of the paper (the presets ``paper`` and ``light``): the paper's designs by default.
PAPER_PRESETS = ("paper", "light")
#: The laboratory members of the family the scenarios run, as their paper-equivalent cranes.
MEMBER_PRESETS = ("ip02-pendulum", "inteco-3dcrane")


def parse_distances(text: str) -> tuple[float, ...]:
    """``"0.2,0.5,1"`` -> ``(0.2, 0.5, 1.0)``.

    Raises
    ------
    OptionError
        Unless comma-separated finite numbers > 0 [m].
    """
    return check_distances(parse_numbers("--distances", text, "m", positive_only=True))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``gantrylab compare`` to a (sub)parser.

    The crane and output options (``--params``, ``--preset``, ``--set``, ``--out``, ``--json``),
    then ``--designs paper|scaled``, ``--distances`` (m, comma-separated), ``--controllers``
    (comma-separated registry names or ``all``), ``--force-limit`` (N), ``--crane paper|light|both``,
    ``--light-b1``, ``--t-end``, ``--dt``, ``--no-own-optimum``, ``--no-figures``, ``--workers``;
    the campaign's ``--draws``, ``--seed``, and ``--realistic`` (both modes;
    :mod:`~gantrylab.app.commands.compare_campaign`).  :data:`MODES` says which options each mode
    takes; ``--crane`` and ``--light-b1`` apply to the paper's crane only, ``--dt`` not with
    ``--realistic``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The parser of the ``compare`` command.
    """
    add_common(parser, "out/compare")
    g = parser.add_argument_group("comparison")
    g.add_argument(
        "--designs",
        default=None,
        choices=("paper", "scaled"),
        help="paper: the constants sized for the paper's 0.66 kg crane (2 N, 2 mm / 0.1 deg bands, the tuned "
        "gains, one set of LQR weights), the default for the paper and light presets and a parameter file; "
        "scaled: every design, limit and band from the crane's own scales (task_for, scaled_design), the "
        "default for --preset industrial, ip02-pendulum and inteco-3dcrane",
    )
    g.add_argument(
        "--distances",
        default=None,
        help="comma-separated move distances [m] (default 0.2,0.5,1; with --designs scaled the same on a crane "
        "whose equivalent pendulum length is within 10x the paper's 0.193 m, else those times that ratio, to 2 "
        "digits: 12,31,62 on the industrial preset's 12 m rope)",
    )
    g.add_argument(
        "--controllers",
        default=None,
        help="comma-separated controllers, or 'all'; known: "
        + ", ".join(REGISTRY)
        + " (default: all but the open-loop shapers)",
    )
    g.add_argument(
        "--force-limit",
        default=None,
        type=float,
        help="|F| limit [N] (default 2; with --designs scaled the crane's (M+m1+m2) g / 20)",
    )
    g.add_argument(
        "--crane",
        default=None,
        choices=tuple(CRANE_CHOICES),
        help="paper: Table 1 with b1 = 0.1 (overdamped sway); light: frictionless pivot (sway rings); both "
        "(default); for the paper's crane only (the paper and light presets, a parameter file)",
    )
    g.add_argument(
        "--light-b1",
        default=None,
        type=float,
        help=f"pivot friction of the light crane [N m s/rad] (default {LIGHT_B1:g}, the 'light' preset's)",
    )
    g.add_argument(
        "--t-end",
        default=None,
        type=float,
        help="length of each run [s] (default 10; with --designs scaled twice the latest planned end plus four "
        "sway periods)",
    )
    g.add_argument(
        "--dt",
        default=None,
        type=float,
        help="sampling of the metrics [s] (default 0.001; with --designs scaled a 500th of the sway period; "
        "not with --realistic, sampled at its control period)",
    )
    g.add_argument(
        "--no-own-optimum",
        action="store_true",
        default=None,
        help="do not solve the time-optimal move of each perturbed plant (ratios to the nominal one only)",
    )
    g.add_argument("--no-figures", action="store_true", default=None, help="write the tables only")
    g.add_argument(
        "--workers",
        default=None,
        type=int,
        help="processes for the time-optimal moves not kept on disk yet, the runs of --realistic and the figures "
        "(default: the CPUs available; 1: all in this process)",
    )
    add_campaign_arguments(parser)
    for action in parser._actions:  # --realistic serves both modes: its help says what each does
        if action.dest == "realistic":
            action.help = (
                "run every closed loop through the realistic loop: sampled at 10 ms behind a lagging, slew-limited "
                "drive, with quantised and noisy sensors; in a campaign also the drawn gusty wind, in the "
                "standard scenarios no wind (slower: not on the compiled engine)"
            )
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = MODES.help()


def run_command(args: argparse.Namespace, params: CraneParams | None = None) -> JobResult:
    """Run ``gantrylab compare`` from parsed arguments.

    Parameters
    ----------
    args : argparse.Namespace
        From a parser set up with :func:`add_arguments`.
    params : CraneParams, optional
        The crane (default: the one ``--params``, ``--preset`` and ``--set`` name).

    Returns
    -------
    JobResult
        As :func:`~gantrylab.app.jobs.compare.run_compare`.

    Raises
    ------
    OptionError
        On a bad option (names it and its allowed range), or an option of the other mode.
    """
    if args.draws is not None:
        MODES.check(args, _CAMPAIGN)
        return run_campaign_command(args, params)
    MODES.check(args, _SCENARIOS)
    if args.realistic and args.dt is not None:
        raise OptionError(
            f"--dt {args.dt:g} does not apply with --realistic: its runs are sampled at the loop's control "
            "period; allowed: --dt without --realistic"
        )
    if params is None:
        params, name = scenario_crane(args)
    else:
        name = None
    designs = args.designs or ("paper" if name is None else "scaled")
    if designs == "paper" and name is not None:
        raise OptionError(
            f"--designs paper does not apply to compare --preset {name}: the paper's constants (2 N, 2 mm and "
            "0.1 deg, the tuned gains) are sized for the paper's crane; allowed: --designs scaled"
        )
    if name is not None:  # a crane of its own: --crane and --light-b1 are the paper's crane's
        for opt in ("--crane", "--light-b1"):
            if getattr(args, opt[2:].replace("-", "_")) is not None:
                raise OptionError(
                    f"{opt} does not apply to compare --preset {name}: it chooses a variant of the paper's crane "
                    "(--preset paper or light, or a parameter file of it)"
                )
    for k, v in _SCENARIO_DEFAULTS.items():
        if getattr(args, k) is None and not (designs == "scaled" and k in _SCALED_FROM_CRANE):
            if not (k == "dt" and args.realistic):
                setattr(args, k, v)
    distances = None if args.distances is None else parse_distances(args.distances)
    controllers = resolve_controllers(args.controllers)
    force_limit = None if args.force_limit is None else check_force_limit(args.force_limit)
    if args.light_b1 is not None:
        _checks.nonnegative("--light-b1", args.light_b1, unit="N m s/rad")
    workers = _checks.integer("--workers", args.workers, 1, none=True, allowed="an integer >= 1")
    out = Path(args.out or "out/compare")
    return run_compare(
        params,
        out,
        distances=distances,
        controllers=controllers,
        force_limit=force_limit,
        cranes=args.crane if name is None else {name: params},
        light_b1=LIGHT_B1 if args.light_b1 is None else args.light_b1,
        dt=args.dt,
        t_end=args.t_end,
        own_optimum=not args.no_own_optimum,
        figures=not args.no_figures,
        progress=Progress("compare"),
        workers=workers,
        designs=designs,
        realistic=bool(args.realistic),
    )


def scenario_crane(args: argparse.Namespace) -> tuple[CraneParams, str | None]:
    """The crane of the standard scenarios and its name (None: the paper's crane, compared as ``--crane`` says).

    The paper's crane is the ``paper`` and ``light`` presets (the default) and a
    parameter file of it; another preset of its type (``industrial``) is run as
    itself, and a laboratory member of the family (``ip02-pendulum``,
    ``inteco-3dcrane``, or a description file of a single pendulum on a fixed
    rope) as its paper-equivalent crane
    (:func:`~gantrylab.studies.scaled.paper_equivalent`).

    Raises
    ------
    GantrylabError
        One line: the crane options' own errors, a spring given, a member with no
        paper-equivalent crane (which says what to use instead).
    """
    from gantrylab.app.options import crane_from, crane_label
    from gantrylab.studies.scaled import paper_equivalent

    crane = crane_from(args)
    if isinstance(crane, CraneParams):
        params = forced_crane_params(args, "compare")
        if args.params is not None:
            paper = {CraneParams.preset(n).replace(K=0.0) for n in PAPER_PRESETS}
            return (params, None) if params.replace(K=0.0) in paper else (params, _file_name(args.params))
        if (args.preset or "paper") in PAPER_PRESETS:
            return params, None
        return params, args.preset
    label = crane_label(args, crane)
    if args.params is not None:
        label = _file_name(crane.name or args.params)
    try:
        params = paper_equivalent(crane)
    except ParameterError as exc:
        reason = str(exc).removeprefix(f"{crane.name or 'the crane'}: ")
        raise OptionError(
            f"compare: {label!r} cannot be compared in the standard scenarios ({reason}: the comparison's "
            f"designs are built on the paper's cart, rod and sphere); allowed: the presets "
            f"{', '.join(_scenario_presets())} or a file of one of "
            f"those kinds; for {label} use gantrylab modes, stability or simulate open-loop, and from Python "
            "gantrylab.control.shaping.multi_mode_shaper and gantrylab.control.member_lqr.member_lqr"
        ) from None
    return params, label


def _file_name(text) -> str:
    """A crane's name from its file or description: the stem, with only letters, digits, '.', '_' and '-'."""
    import re

    stem = Path(str(text)).stem if ("/" in str(text) or str(text).endswith(".toml")) else str(text)
    return re.sub(r"[^\w.-]+", "-", stem).strip("-") or "crane"


def _scenario_presets() -> tuple[str, ...]:
    from gantrylab.params import PRESETS

    return (*PRESETS, *MEMBER_PRESETS)


COMMAND = Command("compare", HELP, add_arguments, run_command)
