"""``gantrylab fmu``: write a crane as an FMI 2.0 FMU (model exchange and co-simulation)."""

from __future__ import annotations

import argparse
from pathlib import Path

from gantrylab import _checks
from gantrylab.app.commands.base import Command
from gantrylab.app.options import add_common, crane_from, crane_label
from gantrylab.app.result import JobResult
from gantrylab.errors import OptionError

__all__ = ["COMMAND"]


def _cs_step(text: str) -> float:
    """argparse type: the co-simulation's internal step [s], in (0, 1]."""
    return _checks.number_text(None, text, 0.0, 1.0, high_open=False, unit="s", error=argparse.ArgumentTypeError)


def _options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--config",
        default=None,
        choices=("forced", "full", "free"),
        help="the paper's crane: forced: friction and the force F on the cart, no spring (Section 5); full: "
        "the same with the spring; free: spring, no friction, no input (default forced). A member of the "
        "family is exported with its friction and every input",
    )
    p.add_argument(
        "--cs-step",
        type=_cs_step,
        default=None,
        metavar="H",
        help="largest internal step of the co-simulation's RK4 [s], at most 1 (default 1e-4)",
    )
    add_common(p, "out/fmu")
    p.epilog = (
        "Writes OUT/gantrylab_NAME.fmu: modelDescription.xml, the C sources (generated from the symbolic "
        "model, and the FMI functions) and the binary compiled with the machine's C compiler ($CC, else cc, "
        "gcc or clang). The FMI 2.0 headers come from FMPy (pip install 'gantrylab[fmu]'). The parameters "
        "are the FMU's parameters, their start values the crane's; the states are outputs, with the energy."
    )


def _name(args, crane) -> str:
    if args.params is not None:
        return getattr(crane, "name", "") or Path(args.params).stem
    return args.preset or "paper"


def _refuse_unused(args, fm) -> None:
    """Refuse a ``--set`` on a parameter of the paper's crane that does not enter the exported configuration."""
    from gantrylab.params import parse_override

    used = [v.name for v in fm.parameters]
    for item in args.overrides:
        name = parse_override(item)[0]
        if name not in used:
            config = args.config or "forced"
            raise OptionError(
                f"--set {item} does not apply: {name} does not enter the {config!r} configuration's equations "
                f"(its parameters: {', '.join(used)}; drop it, or choose another --config)"
            )


def _run(args) -> JobResult:
    from gantrylab.interop.fmu.build import CS_STEP, export_fmu
    from gantrylab.interop.fmu.spec import fmu_model
    from gantrylab.io import make_folder
    from gantrylab.params import CraneParams

    crane = crane_from(args)
    member = not isinstance(crane, CraneParams)
    if member and args.config is not None:
        raise OptionError(
            f"--config applies to the paper's crane; {crane_label(args, crane)!r} is a member of the family, "
            "exported with its friction and every input (drop --config)"
        )
    fm = fmu_model(crane, args.config or "forced", name=_name(args, crane))
    if not member:
        _refuse_unused(args, fm)
    out = make_folder(args.out)
    build = export_fmu(fm, out / f"{fm.identifier}.fmu", cs_step=CS_STEP if args.cs_step is None else args.cs_step)
    summary = {
        **build.as_dict(),
        "states": [v.name for v in fm.states],
        "inputs": [v.name for v in fm.inputs],
        "parameters": {v.name: v.start for v in fm.parameters},
        "outputs": [v.name for v in (*fm.states, *fm.outputs)],
        "files": [str(build.path)],
    }
    text = (
        f"FMU {fm.identifier} (FMI 2.0, model exchange and co-simulation): states {', '.join(summary['states'])}; "
        f"inputs {', '.join(summary['inputs']) or 'none'}; parameters {', '.join(summary['parameters'])}\n"
        f"Wrote: {build.path}"
    )
    return JobResult(summary, text)


COMMAND = Command(
    "fmu",
    "write the crane as an FMI 2.0 FMU (model exchange and co-simulation), C code generated from the "
    "symbolic model and compiled here",
    _options,
    _run,
)
