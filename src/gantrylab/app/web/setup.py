"""A set-up of the browser app: its fields, their check by the CLI's own code, and its run.

A set-up is a flat mapping of field names to the texts the user typed (the
whole state of a page; the permalink is its URL query).  :func:`to_argv`
turns it into the arguments of ``gantrylab simulate closed-loop --engine
fast``; :func:`prepare` parses them with the CLI's parser and builds the
crane, the gains and the path with the CLI's option functions, so that a bad
value is refused with the CLI's own one-line message.  :func:`run` then runs
what :func:`gantrylab.app.jobs.paper.run_closed_loop` runs (the compiled
engine's closed loop, :func:`gantrylab.sim.metrics.run_metrics`,
:func:`gantrylab.studies.stability.stability`), without writing files.

The user's six gains have no CLI option (the CLI takes a gains file): a
changed gain replaces that gain of the preset (``--gains``), with the
checks of :func:`gantrylab.control.law.gains_from_mapping`.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from gantrylab import _checks
from gantrylab.errors import GantrylabError, OptionError

__all__ = [
    "FIELDS",
    "Field",
    "Prepared",
    "SetupError",
    "check_samples",
    "defaults",
    "normalise",
    "prepare",
    "run",
    "save_run",
    "to_argv",
]

#: The presets of the paper's crane the app offers (``--preset``).
CRANE_PRESETS = ("paper", "light", "industrial")
#: The gain presets (``--gains``).
GAIN_PRESETS = ("paper", "tuned", "robust")
#: The crane parameters a closed loop uses (the forced crane of Section 5 has no spring K).
CRANE_FIELDS = ("M", "m1", "m2", "l", "r", "g", "b1", "b2")
#: The six gains: field name -> (loop, gain).
GAIN_FIELDS = {
    "kp_x": ("x", "kp"),
    "ki_x": ("x", "ki"),
    "kd_x": ("x", "kd"),
    "kp_theta": ("theta", "kp"),
    "ki_theta": ("theta", "ki"),
    "kd_theta": ("theta", "kd"),
}
#: Output sampling period of every run [s] (the CLI's default).
DT = 0.01
#: The most samples a run of a page may have (its end time over its output period): what a page
#: draws and sends as JSON at once; a longer run is the CLI's (``gantrylab simulate``).
MAX_SAMPLES = 200_000
#: The signals a run sends to the page, in SI units.
SIGNALS = ("x", "x_ref", "x_dot", "theta", "theta_ref", "theta_dot", "F")


@dataclass(frozen=True)
class Field:
    """One field of the page.

    Attributes
    ----------
    name : str
        The key in a set-up and in the permalink's query.
    label : str
        What the page shows beside it.
    unit : str
        Its unit ('' for none).
    group : str
        The panel it sits in: ``crane``, ``controller``, ``task``.
    option : str
        The CLI option it becomes (``--set`` for a crane parameter; '' for a gain).
    choices : tuple of str
        The allowed values of a choice field; empty for a number.
    """

    name: str
    label: str
    unit: str
    group: str
    option: str
    choices: tuple[str, ...] = ()


def _fields() -> dict[str, Field]:
    from gantrylab.params import FIELDS as PARAMS

    out = [Field("crane", "crane preset", "", "crane", "--preset", CRANE_PRESETS)]
    out += [Field(n, PARAMS[n].description, PARAMS[n].unit, "crane", "--set") for n in CRANE_FIELDS]
    out.append(Field("gains", "gain preset", "", "controller", "--gains", GAIN_PRESETS))
    units = {
        "x": {"kp": "N/m", "ki": "N/(m s)", "kd": "N s/m"},
        "theta": {"kp": "N/rad", "ki": "N/(rad s)", "kd": "N s/rad"},
    }
    for name, (loop, gain) in GAIN_FIELDS.items():
        out.append(Field(name, f"{gain} of PID_{loop}", units[loop][gain], "controller", ""))
    out += [
        Field("limit", "force limit |F| (empty: the gains')", "N", "controller", "--limit"),
        Field("Ts", "sampling period (empty: continuous)", "s", "controller", "--Ts"),
        Field("compare", "second controller: gain preset (empty: none)", "", "controller", "", ("",) + GAIN_PRESETS),
        Field("distance", "distance d", "m", "task", "--distance"),
        Field("duration", "move time T", "s", "task", "--duration"),
        Field("alpha", "path steepness alpha", "1/s", "task", "--alpha"),
        Field("t_end", "end time", "s", "task", "--t-end"),
        Field("x0", "initial cart position", "m", "task", "--x0"),
        Field("theta0", "initial angle", "rad", "task", "--theta0"),
    ]
    from gantrylab.app.web.realistic import field_rows

    out += [Field(n, label, unit, "realistic", "", choices) for n, label, unit, choices in field_rows()]
    return {f.name: f for f in out}


#: Every field of a set-up, by name, in the order the page shows them.
FIELDS: dict[str, Field] = _fields()


def check_samples(field: str, t_end: float, dt: float) -> None:
    """Refuse (:class:`SetupError` on ``field``) a run of ``t_end`` [s] sampled every ``dt`` [s]
    with more than :data:`MAX_SAMPLES` samples."""
    if t_end / dt > MAX_SAMPLES:
        raise SetupError(
            {
                field: f"t_end = {t_end:g} s at {dt:g} s is {t_end / dt:.3g} samples; allowed: at most "
                f"{MAX_SAMPLES} in the app ({MAX_SAMPLES * dt:g} s; longer runs: gantrylab simulate)"
            }
        )


def _text(v: float) -> str:
    """A number as a field shows it: the shortest text that reads back as the same float."""
    return repr(float(v))


def gain_texts(gains_name: str) -> dict[str, str]:
    """The six gain fields of a gain preset, as texts."""
    from gantrylab.control.law import gains_preset

    g = gains_preset(gains_name)
    return {name: _text(getattr(getattr(g, loop), gain)) for name, (loop, gain) in GAIN_FIELDS.items()}


def crane_texts(crane: str) -> dict[str, str]:
    """The crane fields of a preset of the paper's crane, as texts."""
    from gantrylab.params import preset

    p = preset(crane)
    return {n: _text(getattr(p, n)) for n in CRANE_FIELDS}


def defaults(crane: str = "paper", gains: str = "paper") -> dict[str, str]:
    """The set-up of a new page: the preset's crane, the gain preset, the CLI's default task, 20 s."""
    from gantrylab.app.options import OPTION_DEFAULTS
    from gantrylab.app.web import realistic

    return {
        "crane": crane,
        **crane_texts(crane),
        "gains": gains,
        **gain_texts(gains),
        "limit": "",
        "Ts": "",
        "compare": "",
        "distance": _text(OPTION_DEFAULTS["--distance"]),
        "duration": _text(OPTION_DEFAULTS["--duration"]),
        "alpha": _text(OPTION_DEFAULTS["--alpha"]),
        "t_end": _text(OPTION_DEFAULTS["--duration"] + 10.0),
        "x0": "0.0",
        "theta0": _text(OPTION_DEFAULTS["--theta0"]),
        **realistic.defaults(crane),
    }


class SetupError(OptionError):
    """A set-up the CLI refuses: ``errors`` maps each refused field to its one-line message.

    A field ``""`` holds a message that names no single field.
    """

    def __init__(self, errors: Mapping[str, str]):
        self.errors = dict(errors)
        super().__init__("; ".join(f"{k or 'set-up'}: {v}" for k, v in self.errors.items()))


def normalise(setup: Mapping[str, Any]) -> dict[str, str]:
    """``setup`` completed with the defaults of its presets; every value a string, stripped.

    A missing field takes the default of the set-up's crane and gain presets; an unknown key is
    refused (:class:`SetupError`, one line naming it and the known ones).
    """
    unknown = sorted(set(setup) - set(FIELDS))
    if unknown:
        raise SetupError({"": f"unknown field {unknown[0]!r}; known: {', '.join(FIELDS)}"})
    texts = {k: str(v).strip() for k, v in setup.items()}
    crane = texts.get("crane") or "paper"
    gains = texts.get("gains") or "paper"
    base = defaults(crane if crane in CRANE_PRESETS else "paper", gains if gains in GAIN_PRESETS else "paper")
    base.update({"crane": crane, "gains": gains})
    base.update(texts)
    return base


def to_argv(setup: Mapping[str, str]) -> list[str]:
    """The ``gantrylab`` arguments of a normalised set-up (the user's gains aside: see :func:`prepare`).

    A crane field equal to its preset's value gives no ``--set`` (the CLI refuses a spring the
    user gives, not the preset's own); an empty ``limit`` or ``Ts`` gives no option.
    """
    argv = ["simulate", "closed-loop", "--engine", "fast", "--preset", setup["crane"], "--gains", setup["gains"]]
    try:
        preset_texts = crane_texts(setup["crane"])
    except GantrylabError:
        preset_texts = {}
    for n in CRANE_FIELDS:
        if setup[n] != preset_texts.get(n):
            argv += ["--set", f"{n}={setup[n]}"]
    for name in ("limit", "Ts", "distance", "duration", "alpha", "t_end", "x0", "theta0"):
        if setup[name] != "":
            argv += [FIELDS[name].option, setup[name]]
    return argv


class _Refused(Exception):
    """The CLI parser's refusal, with the message it would print after ``gantrylab simulate: error:``."""


_PARSER: argparse.ArgumentParser | None = None
_PARSER_LOCK = threading.Lock()


def _parser() -> argparse.ArgumentParser:
    """The CLI's parser, built once, whose ``simulate`` sub-parser raises :class:`_Refused` instead of exiting."""
    global _PARSER
    with _PARSER_LOCK:
        if _PARSER is None:
            from gantrylab.app.cli import build_parser

            parser = build_parser()
            sub = next(a for a in parser._subparsers._group_actions if isinstance(a, argparse._SubParsersAction))
            simulate = sub.choices["simulate"]

            class Refusing(type(simulate)):
                def error(self, message):  # noqa: D401 - argparse API
                    raise _Refused(message)

            simulate.__class__ = Refusing
            _PARSER = parser
    return _PARSER


@dataclass(frozen=True)
class Prepared:
    """A set-up the CLI accepts: the crane, the gains, the path and the run's span and start."""

    setup: dict[str, str]
    params: Any
    gains: Any
    path: Any
    t_end: float | None
    x0: float
    theta0: float
    compare: Any = None
    realistic: Any = None


_FIELD_OF_OPTION = {f.option: f.name for f in FIELDS.values() if f.option not in ("", "--set")}


def _field_of(message: str) -> str:
    """The field a CLI message is about ('' when it names none)."""
    m = re.match(r"argument (--[\w-]+)", message)
    if m and m.group(1) in _FIELD_OF_OPTION:
        return _FIELD_OF_OPTION[m.group(1)]
    m = re.match(r"(?:--set )?(\w+)[ =(:]", message)
    if m and m.group(1) in FIELDS:
        return m.group(1)
    for option, name in _FIELD_OF_OPTION.items():
        if re.search(rf"(^|\s){re.escape(option)}(\s|=|$)", message):
            return name
    return ""


def _prepare_cli(setup: dict[str, str]):
    """The CLI's steps of ``gantrylab simulate closed-loop``; a refusal raises (message, field)."""
    from gantrylab.app.commands.paper import SIMULATE_OPTIONS
    from gantrylab.app.options import forced_crane_params, gains_from, tanh_path_from

    try:
        args = _parser().parse_args(to_argv(setup))
        SIMULATE_OPTIONS.check(args, "closed-loop --engine fast")
        params = forced_crane_params(args, "simulate closed-loop")
        gains = gains_from(args)
        path = tanh_path_from(args)
    except _Refused as exc:
        raise SetupError({_field_of(str(exc)): str(exc)}) from None
    except GantrylabError as exc:
        raise SetupError({_field_of(str(exc)): str(exc)}) from None
    return args, params, gains, path


def _user_gains(gains, setup: dict[str, str]):
    """``gains`` with the set-up's gain fields that differ from its preset; a bad one raises SetupError."""
    from gantrylab.control.law import gains_from_mapping

    preset = gain_texts(setup["gains"])
    changed = {n: setup[n] for n in GAIN_FIELDS if setup[n] != preset[n]}
    if not changed:
        return gains
    errors = {}
    tables: dict[str, dict] = {"x": {}, "theta": {}}
    for name, text in changed.items():
        loop, gain = GAIN_FIELDS[name]
        try:
            value: Any = _checks.parse_float(text)
        except ValueError:
            value = text  # refused below with the gains' own message
        one = {lp: _pid_table(getattr(gains, lp), {gain: value} if lp == loop else {}) for lp in ("x", "theta")}
        try:
            gains_from_mapping(one, "custom", where=f"gain {name}")
        except GantrylabError as exc:
            errors[name] = str(exc)
        else:
            tables[loop][gain] = value
    if errors:
        raise SetupError(errors)
    x = dataclasses.replace(gains.x, **tables["x"])
    theta = dataclasses.replace(gains.theta, **tables["theta"])
    return gains.replace(x=x, theta=theta, name=f"{gains.name}, edited")


def _pid_table(pid, changes: dict) -> dict:
    """A PID as a gains table (parallel form), with ``changes``."""
    table = {"kp": pid.kp, "ki": pid.ki, "kd": pid.kd}
    if pid.Tf is not None:
        table["Tf"] = pid.Tf
    table.update(changes)
    return table


def prepare(setup: Mapping[str, Any]) -> Prepared:
    """Check a set-up with the CLI's code; the crane, gains and path it gives.

    Raises
    ------
    SetupError
        With every refused field and the CLI's one-line message for it: the
        whole set-up is parsed as the CLI parses it; when refused, each field is
        checked alone against the defaults, so that every bad field is named.
    """
    s = normalise(setup)
    for name in ("crane", "gains", "compare"):
        choices = FIELDS[name].choices
        if s[name] not in choices:
            shown = ", ".join(c or "''" for c in choices)
            raise SetupError({name: f"{FIELDS[name].label} {s[name]!r} is unknown; allowed: {shown}"})
    try:
        args, params, gains, path = _prepare_cli(s)
    except SetupError as whole:
        errors = {}
        base = defaults(s["crane"], s["gains"])
        for name in FIELDS:
            if s[name] == base[name] or name in GAIN_FIELDS or FIELDS[name].group == "realistic":
                continue
            try:
                _prepare_cli({**base, name: s[name]})
            except SetupError as one:
                errors.update({k or name: v for k, v in one.errors.items()})
        raise SetupError(errors or whole.errors) from None
    from gantrylab.app.web.realistic import parse

    real = parse(s)
    gains = _user_gains(gains, s)
    compare = None
    if s["compare"]:
        from gantrylab.control.law import gains_preset

        compare = gains_preset(s["compare"])
        if args.Ts is not None:
            compare = compare.replace(Ts=args.Ts)
        if args.limit is not None:
            compare = compare.replace(limit=args.limit)
    if args.t_end is None:
        check_samples("duration", path.T + 10.0, DT)
    else:
        check_samples("t_end", args.t_end, DT)
    x0 = args.x0 if args.x0 is not None else 0.0
    theta0 = args.theta0 if args.theta0 is not None else 0.0
    return Prepared(s, params, gains, path, args.t_end, x0, theta0, compare, real if real.on else None)


def _one_run(prep: Prepared, gains) -> dict:
    """One closed loop of the set-up with ``gains``: signals, metrics, eigenvalues (JSON-ready)."""
    from gantrylab.app.jobs.paper import closed_loop_run
    from gantrylab.io import finite_json
    from gantrylab.sim.metrics import run_metrics
    from gantrylab.studies.stability import stability

    if prep.realistic is None:
        model, res = closed_loop_run(
            prep.params, gains, prep.path, prep.t_end, DT, engine="fast", x0=prep.x0, theta0=prep.theta0
        )
    else:
        from gantrylab.app.web import realistic
        from gantrylab.model.numeric import crane_model

        t_end = prep.path.T + 10.0 if prep.t_end is None else prep.t_end
        model, res = crane_model(prep.params, "forced"), realistic.run(prep, gains, prep.realistic, t_end)
    metrics = run_metrics(res, prep.path)
    st = stability(model, gains)
    eig = np.asarray(st.physical, dtype=complex)
    notes = list(st.notes)
    if prep.realistic is not None:
        notes.append("the eigenvalues are the ideal loop's: the drive, the sensors and the wind are not in them")
    return {
        "gains": finite_json(gains.as_dict()),
        "describe": gains.describe(),
        "t": res.t.tolist(),
        "signals": {n: np.asarray(res[n], dtype=float).tolist() for n in SIGNALS},
        "metrics": finite_json(metrics),
        "stable": bool(st.stable),
        "max_real_part": float(st.max_real_part),
        "eigenvalues": {"re": eig.real.tolist(), "im": eig.imag.tolist()},
        "notes": notes,
        "_res": res,
    }


def run(setup: Mapping[str, Any], *, keep_result: bool = False) -> dict:
    """Run a set-up: the closed loop (and the compared one), as the page draws them.

    Parameters
    ----------
    setup : mapping
        Field name -> text (a missing field takes its default, see :func:`normalise`).
    keep_result : bool
        Keep the :class:`~gantrylab.sim.SimResult` of each run under ``"_res"`` (not JSON).

    Returns
    -------
    dict
        ``setup`` (normalised), ``runs`` (one or two: ``t`` [s], ``signals`` (SI), ``metrics`` as
        ``gantrylab simulate closed-loop --json`` prints them, ``eigenvalues`` of the linearised loop's
        physical modes [1/s], ``stable``), and the crane's parameters.

    Raises
    ------
    SetupError
        If the CLI refuses the set-up (see :func:`prepare`).
    SimulationError
        If the engine cannot finish the run.
    """
    from gantrylab.errors import SimulationError

    prep = prepare(setup)
    try:
        runs = [_one_run(prep, prep.gains)]
        if prep.compare is not None:
            runs.append(_one_run(prep, prep.compare))
    except SimulationError:
        raise
    except GantrylabError as exc:  # refused by the run itself (e.g. a run too short for its metrics)
        raise SetupError({_field_of(str(exc)): str(exc)}) from None
    if not keep_result:
        for r in runs:
            r.pop("_res")
    return {
        "setup": prep.setup,
        "params": dataclasses.asdict(prep.params),
        "path": {"d": prep.path.d, "T": prep.path.T, "alpha": prep.path.alpha},
        "runs": runs,
    }


def save_run(setup: Mapping[str, Any], out) -> dict:
    """Write what ``gantrylab simulate closed-loop --engine fast --out OUT`` writes for the set-up.

    The run's CSV (and its crane sidecar), its two figures and its JSON summary, by
    :func:`gantrylab.app.jobs.paper.run_closed_loop`, into ``out`` (files of an earlier save
    are replaced); the set-up beside them as ``setup.json``.

    Returns
    -------
    dict
        ``files``: the paths written; ``setup``: the normalised set-up.

    Raises
    ------
    SetupError
        As :func:`prepare`.
    """
    from pathlib import Path

    from gantrylab.app.jobs.paper import run_closed_loop
    from gantrylab.io import write_json

    prep = prepare(setup)
    if prep.realistic is not None:
        raise SetupError(
            {"": "save writes what gantrylab simulate closed-loop writes, the ideal loop; allowed: drive ideal, "
             "sensors perfect, wind off (the CSV link downloads the realistic run)"}
        )  # fmt: skip
    out = Path(out)
    try:
        result = run_closed_loop(
            prep.params, out, prep.gains, prep.path, prep.t_end, DT, engine="fast", x0=prep.x0, theta0=prep.theta0
        )
    except GantrylabError as exc:
        from gantrylab.errors import SimulationError

        if isinstance(exc, SimulationError):
            raise
        raise SetupError({_field_of(str(exc)): str(exc)}) from None
    files = [*result.summary["files"], str(write_json(out / "setup.json", prep.setup))]
    return {"files": files, "setup": prep.setup}
