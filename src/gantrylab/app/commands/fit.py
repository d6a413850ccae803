"""``gantrylab fit``: estimate a crane's parameters from logged experiments."""

from __future__ import annotations

import argparse
import dataclasses

from gantrylab.app.commands.base import Command
from gantrylab.app.options import add_common, crane_from, crane_label, integer_at_least
from gantrylab.app.result import JobResult
from gantrylab.errors import OptionError

__all__ = ["COMMAND"]


def _options(p: argparse.ArgumentParser) -> None:
    p.add_argument("logs", nargs="+", metavar="LOG", help="logged experiments (CSV, or Parquet with pyarrow)")
    p.add_argument("--free", required=True, help="the parameters to estimate, e.g. M,l,b1,b2 (tau, offset.NAME too)")
    p.add_argument("--measure", default=None, help="the measured channels (default: the coordinates in the log)")
    p.add_argument("--map", default=None, metavar="COL=NAME,...", help="rename the log's columns to the model's")
    p.add_argument(
        "--lag", type=float, default=None, metavar="SECONDS", help="a drive lag: the logged input is its command"
    )
    p.add_argument("--delay", type=integer_at_least(0), default=0, help="the input's delay in samples (default 0)")
    p.add_argument("--segment", type=integer_at_least(1), default=10, help="samples per shooting segment (default 10)")
    p.add_argument("--validate", action="append", default=[], metavar="LOG", help="a held-out log (repeatable)")
    s = p.add_argument_group("sensors (their error weighs each channel; unnamed channels: from the residuals)")
    s.add_argument("--counts", default=None, metavar="CH=COUNTS,...", help="quantisation: counts per unit, x=1e4")
    s.add_argument("--noise", default=None, metavar="CH=STD,...", help="noise standard deviation, theta=1e-3")
    s.add_argument(
        "--rounding", default=None, metavar="CH=floor|round,...", help="quantiser (default floor: an encoder)"
    )
    add_common(p, "out/fit")


def _run(args) -> JobResult:
    from gantrylab.app.jobs.fit import run_fit
    from gantrylab.studies.identification.logs import parse_mapping, parse_sensors, read_log
    from gantrylab.studies.identification.plant import plant_for

    crane = crane_from(args)
    plant = plant_for(crane)
    mapping = parse_mapping(args.map)
    if args.measure:
        channels = tuple(c.strip() for c in args.measure.split(",") if c.strip())
    else:
        import csv

        with open(args.logs[0], newline="", encoding="utf-8") as fh:
            head = next(csv.reader(fh), [])
        names = {mapping.get(h.split("[")[0].strip(), h.split("[")[0].strip()) for h in head}
        channels = tuple(c for c in plant.coordinates if c in names)
        if not channels:
            raise OptionError(f"log {args.logs[0]!r} has no column of a coordinate ({', '.join(plant.coordinates)})")
    free = tuple(s.strip() for s in args.free.split(",") if s.strip())
    sensors = parse_sensors(args.counts, args.noise, args.rounding, channels)

    def read(f):
        return dataclasses.replace(read_log(f, plant.input_names, channels, plant.units, mapping), sensors=sensors)

    logs = [read(f) for f in args.logs]
    held = [read(f) for f in args.validate]
    return run_fit(
        plant,
        logs,
        free,
        args.out,
        tau=args.lag,
        segment=args.segment,
        delay=args.delay,
        held_out=held,
        label=crane_label(args, crane) if not hasattr(crane, "as_dict") else (args.preset or "paper"),
    )


COMMAND = Command(
    "fit",
    "estimate crane parameters from logs: estimates with standard errors, fitted.toml, a report",
    _options,
    _run,
)
