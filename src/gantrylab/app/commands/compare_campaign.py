"""``gantrylab compare --draws N``: a paired Monte-Carlo campaign instead of the standard scenarios.

The options of the mode (:func:`add_campaign_arguments`): ``--draws N`` (the
paired draws, 1 to 1,000,000), ``--seed S`` (0 to 2**63 - 1, default 0),
``--realistic`` (the realistic loop: drive, sampling, sensors, wind); with
them ``--distances`` (one distance, default 0.5 m), ``--controllers``
(default: :data:`~gantrylab.studies.campaign.run.CAMPAIGN_CONTROLLERS`),
``--force-limit`` (default: the task's, :func:`~gantrylab.control.task.task_for`),
``--workers`` and the crane options: ``--preset`` may also name a laboratory
member of the family (``ip02-pendulum``, ``inteco-3dcrane``), run as its
paper-equivalent crane (:func:`~gantrylab.studies.scaled.paper_equivalent`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gantrylab import _checks
from gantrylab.app.result import JobResult
from gantrylab.errors import OptionError
from gantrylab.params import CraneParams

__all__ = ["add_campaign_arguments", "run_campaign_command", "campaign_crane", "parse_count", "count_type"]


def parse_count(option: str | None, text, low: int, high: int) -> int:
    """An integer option typed as text (or given as an int), ``low .. high``.

    Raises
    ------
    OptionError
        ``--draws 'ten' is invalid; allowed: an integer >= 1 and <= 1000000``.
    """
    value = text
    if isinstance(text, str):
        try:
            value = int(text.strip()) if len(text) <= _checks.MAX_TEXT else text
        except ValueError:
            value = text
    return _checks.integer(option, value, low, high)


def count_type(low: int, high: int):
    """argparse type: an integer ``low .. high`` (:func:`parse_count`'s rule, refused as argparse refuses)."""

    def parse(text: str) -> int:
        try:
            return parse_count(None, text, low, high)
        except OptionError:
            raise argparse.ArgumentTypeError(
                f"{_checks.show(text)} is invalid; allowed: an integer >= {low} and <= {high}"
            ) from None

    parse.__name__ = f"integer {low}..{high}"
    return parse


def add_campaign_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--draws``, ``--seed`` and ``--realistic`` to the parser of ``gantrylab compare``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The parser of the ``compare`` command.
    """
    from gantrylab.studies.campaign.draws import MAX_DRAWS, MAX_SEED

    g = parser.add_argument_group("campaign (paired Monte-Carlo draws)")
    g.add_argument(
        "--draws",
        default=None,
        type=count_type(1, MAX_DRAWS),
        metavar="N",
        help=f"run a paired campaign of N drawn plants (1..{MAX_DRAWS}) instead of the standard scenarios: "
        "rope x U(0.8, 1.2), payload x U(0.5, 1.5), frictions x logU(0.5, 2), and wind with --realistic; "
        "one distance (--distances, default 0.5 m), force limit default: the crane's (M+m1+m2) g / 20",
    )
    g.add_argument(
        "--seed", default=None, type=count_type(0, MAX_SEED), metavar="S", help="seed of the draws (default 0)"
    )
    g.add_argument(
        "--realistic",
        action="store_true",
        default=None,
        help="run every controller through the realistic loop: sampled at 10 ms behind a lagging, slew-limited "
        "drive, with quantised and noisy sensors and gusty wind (slower: not on the compiled engine)",
    )


def campaign_crane(args: argparse.Namespace) -> tuple[CraneParams, str]:
    """The crane of a campaign and its name: the paper's crane the options name, or a lab member's equivalent.

    Raises
    ------
    GantrylabError
        One line: the crane options' own errors, a spring given, a member with no
        paper-equivalent crane.
    """
    from gantrylab.app.options import crane_from, forced_crane_params
    from gantrylab.studies.scaled import paper_equivalent

    crane = crane_from(args)
    name = args.preset or (Path(args.params).stem if args.params else "paper")
    if isinstance(crane, CraneParams):
        return forced_crane_params(args, "compare --draws"), name
    return paper_equivalent(crane), name


def run_campaign_command(args: argparse.Namespace, params: CraneParams | None = None) -> JobResult:
    """Run ``gantrylab compare --draws N`` from parsed arguments (the options of the module notes).

    Parameters
    ----------
    args : argparse.Namespace
        From the parser of ``compare``.
    params : CraneParams, optional
        The crane (default: the one the crane options name).

    Raises
    ------
    OptionError
        On a bad option (names it and its allowed range).
    """
    from gantrylab.app.jobs.campaign import run_campaign_job
    from gantrylab.app.options import parse_numbers
    from gantrylab.control.task import task_for
    from gantrylab.sim.progress import say
    from gantrylab.studies.campaign.draws import MAX_DRAWS, MAX_SEED
    from gantrylab.studies.campaign.run import campaign_controllers

    draws = parse_count("--draws", args.draws, 1, MAX_DRAWS)
    seed = 0 if args.seed is None else parse_count("--seed", args.seed, 0, MAX_SEED)
    distances = (0.5,) if args.distances is None else parse_numbers("--distances", args.distances, "m", True)
    if len(distances) != 1:
        raise OptionError(
            f"--distances {args.distances} gives {len(distances)} distances; allowed: one distance with --draws"
        )
    controllers = campaign_controllers(args.controllers, bool(args.realistic))
    force = None if args.force_limit is None else _checks.positive("--force-limit", args.force_limit, unit="N")
    workers = _checks.integer("--workers", args.workers, 1, none=True, allowed="an integer >= 1")
    if params is None:
        params, name = campaign_crane(args)
    else:
        name = args.preset or "the crane"
    task = task_for(params, distances[0], force_limit=force)
    out = Path(args.out or "out/compare")
    return run_campaign_job(
        params, out, task, controllers=controllers, draws=draws, seed=seed, realistic=bool(args.realistic),
        crane=name, workers=workers, progress=lambda line: say(f"compare: {line}"),
    )  # fmt: skip
