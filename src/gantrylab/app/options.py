"""Options shared by the commands: argparse types, option groups, the crane from the options."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from gantrylab import _checks
from gantrylab.errors import GantrylabError, OptionError, ParameterError
from gantrylab.params import (
    DISTANCE,
    DURATION,
    PRESETS,
    STATE_BOUNDS,
    CraneParams,
    apply_overrides,
    load_params,
    preset,
)

__all__ = [
    "Parser",
    "ModeOptions",
    "OPTION_DEFAULTS",
    "option_dest",
    "option_value",
    "finite",
    "positive",
    "angle",
    "position",
    "duration",
    "distance",
    "integer_at_least",
    "folder",
    "add_crane_options",
    "add_common",
    "add_integration",
    "add_closed_loop",
    "crane_params",
    "crane_from",
    "crane_kind",
    "crane_label",
    "member_overrides",
    "paper_only",
    "paper_base",
    "parse_assignments",
    "MEMBER_COMMANDS",
    "given_fields",
    "forced_crane_params",
    "gains_from",
    "tanh_path_from",
    "parse_numbers",
]


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are a single line and exit code 2.

    Options are taken only as spelt in full: a prefix (``--T`` for ``--Ts``) is an unknown
    option, never silently another one.  An option given ``--`` as its value
    (``--t-end=--``) has that value checked by its type like any other, and refused;
    argparse would take it for its separator and give the option an empty list.
    """

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def _get_values(self, action, arg_strings):  # argparse internals (Python < 3.12 strips a value "--")
        if action.option_strings and action.nargs is None and arg_strings == ["--"]:
            value = self._get_value(action, "--")
            self._check_value(action, value)
            return value
        return super()._get_values(action, arg_strings)

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def finite(text: str) -> float:
    """argparse type: a finite number within ``gantrylab._checks.MAGNITUDE`` (1e12)."""
    return _checks.USER_NUMBER.check_text(None, text, error=argparse.ArgumentTypeError)


def positive(text: str) -> float:
    """argparse type: a finite number > 0, at most ``gantrylab._checks.MAGNITUDE`` (1e12)."""
    return _checks.USER_POSITIVE.check_text(None, text, error=argparse.ArgumentTypeError)


def angle(text: str) -> float:
    """argparse type: an initial angle [rad] (:data:`gantrylab.params.STATE_BOUNDS`)."""
    return STATE_BOUNDS["theta"].check_text(None, text, error=argparse.ArgumentTypeError)


def position(text: str) -> float:
    """argparse type: an initial cart position [m] (:data:`gantrylab.params.STATE_BOUNDS`)."""
    return STATE_BOUNDS["x"].check_text(None, text, error=argparse.ArgumentTypeError)


def duration(text: str) -> float:
    """argparse type: a length of time [s] (:data:`gantrylab.params.DURATION`)."""
    return DURATION.check_text(None, text, error=argparse.ArgumentTypeError)


def distance(text: str) -> float:
    """argparse type: a distance to travel [m] (:data:`gantrylab.params.DISTANCE`)."""
    return DISTANCE.check_text(None, text, error=argparse.ArgumentTypeError)


def folder(text: str) -> str:
    """argparse type: an output folder; an empty path (which would be the current folder) is refused."""
    if text == "":
        raise argparse.ArgumentTypeError("'' is an empty path; allowed: a folder (use . for the current one)")
    return text


def integer_at_least(low: int):
    """argparse type: an integer >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text) if len(text) <= _checks.MAX_TEXT else None
        except ValueError:
            value = None
        if value is None or value < low:
            raise argparse.ArgumentTypeError(f"{_checks.show(text)} is not an integer >= {low}")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


#: The value an option takes when the user does not give it.  These options default to ``None`` in
#: argparse, so that a value the user gave can be told from no value (see :class:`ModeOptions`).
OPTION_DEFAULTS: dict[str, Any] = {
    "--dt": 0.01,
    "--method": "DOP853",
    "--rtol": 1e-10,
    "--atol": 1e-12,
    "--theta0": 0.0,
    "--gains": "paper",
    "--distance": 0.5,
    "--duration": 10.0,
    "--alpha": 1.5,
}


def option_dest(option: str) -> str:
    """The attribute argparse stores an option in: ``--force-duration`` -> ``force_duration``."""
    return option.lstrip("-").replace("-", "_")


def option_value(args: argparse.Namespace, option: str) -> Any:
    """The option's value: what the user gave, else its :data:`OPTION_DEFAULTS` entry (else None)."""
    v = getattr(args, option_dest(option), None)
    return OPTION_DEFAULTS.get(option) if v is None else v


@dataclass(frozen=True)
class ModeOptions:
    """Which options each mode of a command uses; any other of them, given, is an error.

    An option the chosen mode does not use is never ignored: :meth:`check`
    refuses it with one line naming the option, the mode and the modes that
    use it.  The options listed default to ``None`` in argparse, so that a
    value the user typed (even the default value) is told from none.

    Parameters
    ----------
    command : str
        The command, as messages name it (``"simulate"``).
    uses : mapping of str to tuple of str
        Mode (as messages name it, e.g. ``"closed-loop --engine fast"``) to the
        options it uses (as typed, ``"--x0"``).  Options of no mode's list are
        not checked (``--out``, ``--json``, the crane options).
    defaults : mapping of str to object, optional
        Values of options the user did not give, put into the namespace by
        :meth:`check` (default: :data:`OPTION_DEFAULTS`).

    Examples
    --------
    >>> table = ModeOptions("simulate", {"free": ("--x0",), "open-loop": ("--force",)})
    >>> table.check(argparse.Namespace(x0=None, force=0.2), "free")
    Traceback (most recent call last):
    ...
    gantrylab.errors.OptionError: --force does not apply to simulate free; it applies to: simulate open-loop
    """

    command: str
    uses: Mapping[str, tuple[str, ...]]
    defaults: Mapping[str, Any] | None = None

    @property
    def options(self) -> tuple[str, ...]:
        """Every option some mode uses, in the order of first use."""
        seen: dict[str, None] = {}
        for opts in self.uses.values():
            seen.update(dict.fromkeys(opts))
        return tuple(seen)

    def check(self, args: argparse.Namespace, mode: str) -> None:
        """Refuse the options given that ``mode`` does not use; then fill in the defaults of the others.

        Raises
        ------
        OptionError
            ``--force does not apply to simulate free; it applies to: simulate open-loop`` (and
            the other options given that ``mode`` does not use, named after it).
        """
        used = self.uses[mode]
        given = [o for o in self.options if getattr(args, option_dest(o), None) is not None and o not in used]
        if given:
            opt = given[0]
            users = [m for m, o in self.uses.items() if opt in o]
            raise OptionError(
                f"{opt} does not apply to {self.command} {mode}; it applies to: "
                + ", ".join(f"{self.command} {m}" for m in users)
                + (f" (nor do {', '.join(given[1:])})" if len(given) > 1 else "")
            )
        defaults = OPTION_DEFAULTS if self.defaults is None else self.defaults
        for opt in self.options:
            if getattr(args, option_dest(opt), None) is None and opt in defaults:
                setattr(args, option_dest(opt), defaults[opt])

    def help(self) -> str:
        """The rule in words, for the command's ``--help`` epilog (plain text that is also valid reST)."""
        import textwrap

        lines = [
            f"Options by {self.command} mode: an option of this list that the mode does not",
            "use is refused (exit 2), never ignored.",
            "",
        ]
        for m, opts in self.uses.items():
            lines.append(f"  {m}")
            body = " ".join(opts) if opts else "(none of them)"
            lines += ["      " + w for w in textwrap.wrap(body, 72, break_on_hyphens=False, break_long_words=False)]
        return "\n".join(lines)


def add_crane_options(g, params_help: str, preset_help: str, set_help: str) -> None:
    """``--params FILE``, ``--preset NAME`` and the repeatable ``--set NAME=VALUE`` on ``g``, with their help."""
    g.add_argument("--params", metavar="FILE", default=None, help=params_help)
    g.add_argument("--preset", default=None, help=preset_help)
    g.add_argument("--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE", help=set_help)


def _preset_names() -> tuple[str, ...]:
    from gantrylab.model.family.presets import preset_names

    return preset_names()


def add_common(p: argparse.ArgumentParser, out_default: str, crane: bool = True) -> None:
    """``--params``, ``--preset``, ``--set`` (when ``crane``), ``--out`` and ``--json``."""
    g = p.add_argument_group("parameters and output")
    if crane:
        add_crane_options(
            g,
            "TOML parameter file of the paper's crane, or a crane-family description (a [crane] table "
            "with a type: planar, overhead or paper) (default: the 'paper' preset)",
            "named preset: " + ", ".join(_preset_names()) + " (default: paper; gantrylab presets lists them)",
            "override one parameter, SI units (repeatable), e.g. --set l=0.3; on a member of the family a "
            "field of its description or its symbol, e.g. --set payload.mass=2 or --set m_p=2",
        )
    shown = out_default or "beside the input"
    g.add_argument(
        "--out",
        metavar="DIR",
        type=folder if out_default else None,  # without a default folder, '' is the default: beside the input
        default=out_default,
        help=f"output folder (default: {shown})",
    )
    g.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")


def add_integration(p: argparse.ArgumentParser) -> None:
    """End time, output period, integrator, tolerances and the initial state."""
    g = p.add_argument_group("integration")
    g.add_argument("--t-end", type=duration, default=None, help="end time [s] (default 10; closed loop: T + 10)")
    g.add_argument("--dt", type=positive, default=None, help="output sampling period [s] (default 0.01)")
    g.add_argument(
        "--method",
        default=None,
        choices=("DOP853", "RK45", "RK23", "Radau", "BDF", "LSODA"),
        help="integrator (default DOP853)",
    )
    g.add_argument("--rtol", type=positive, default=None, help="relative tolerance (default 1e-10)")
    g.add_argument("--atol", type=positive, default=None, help="absolute tolerance (default 1e-12)")
    g.add_argument(
        "--x0",
        type=position,
        default=None,
        help="initial cart position [m], |x0| <= 1000 (default: free, the paper's 0.0624; otherwise 0)",
    )
    g.add_argument("--theta0", type=angle, default=None, help="initial angle [rad], |theta0| <= 2 pi (default 0)")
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
        default=None,
        metavar="paper|tuned|FILE",
        help="gain preset or TOML file (default paper: Tables 3 and 4)",
    )
    g.add_argument("--Ts", type=positive, default=None, help="sampling period [s] (default: continuous)")
    g.add_argument("--limit", type=positive, default=None, help="force limit |F| [N] (default: the gains')")
    if path:
        g.add_argument("--distance", type=distance, default=None, help="path distance d [m] (default 0.5)")
        g.add_argument("--duration", type=duration, default=None, help="path time scale T [s] (default 10)")
        g.add_argument("--alpha", type=positive, default=None, help="path steepness alpha [1/s] (default 1.5)")


#: The commands (and runs) that work on a member of the crane family; the others take the paper's crane only.
MEMBER_COMMANDS = (
    "derive",
    "simulate free|open-loop",
    "modes",
    "stability",
    "energy",
    "crosscheck",
    "animate",
    "reproduce",
    "fmu",
)


def _is_description(data: Mapping) -> bool:
    """A family description: a ``[crane]`` table with a ``type`` (an old parameter file has no such key)."""
    crane = data.get("crane")
    return isinstance(crane, Mapping) and "type" in crane


def crane_kind(args: argparse.Namespace) -> str:
    """``"member"`` if the options name a member of the family (a planar or overhead crane), else ``"paper"``.

    Never raises: options that cannot be read count as the paper's crane, whose
    reading (:func:`crane_params`) then names the mistake as it always has.
    """
    params, name = getattr(args, "params", None), getattr(args, "preset", None)
    if params and name:
        return "paper"
    if params:
        try:
            data = _checks.toml_file(params, "parameter")
        except GantrylabError:
            return "paper"
        return "member" if _is_description(data) and data["crane"]["type"] in ("planar", "overhead") else "paper"
    if name and name not in PRESETS:
        from gantrylab.model.family.presets import preset_names

        return "member" if name in preset_names() else "paper"
    return "paper"


def crane_label(args: argparse.Namespace, desc) -> str:
    """The name messages give the crane of the options: its ``crane.name``, else the file or preset named."""
    return desc.name or getattr(args, "preset", None) or str(getattr(args, "params", None) or desc.type)


def _check_crane_options(args: argparse.Namespace) -> None:
    if args.params == "":  # Path("") is the current folder
        raise OptionError("--params '' is an empty path; allowed: a TOML parameter file")
    if args.params is not None and args.preset:
        raise OptionError("give either --params FILE or --preset NAME, not both")


def crane_from(args: argparse.Namespace):
    """The crane the options name: the paper's as :class:`CraneParams`, a member as its description.

    ``--params FILE`` is either a parameter file of the paper's crane (top-level
    keys or a ``[crane]`` table of them, as always) or a family description (a
    ``[crane]`` table with a ``type``: ``planar``, ``overhead`` or ``paper``);
    ``--preset NAME`` is any name of :func:`gantrylab.model.family.presets.preset_names`
    (default ``paper``).  ``--set NAME=VALUE`` applies to either
    (:func:`gantrylab.params.apply_overrides` on the paper's crane,
    :func:`member_overrides` on a member).

    Returns
    -------
    CraneParams or CraneDescription
        ``CraneParams`` for the paper's crane (the presets ``paper`` and
        ``light``, an old parameter file, a description of type ``paper``);
        a ``planar`` or ``overhead`` description otherwise.

    Raises
    ------
    GantrylabError
        One line naming the option or the field (exit 2).
    """
    from gantrylab.model.family.description import parse_description
    from gantrylab.model.family.presets import member_preset, preset_names

    _check_crane_options(args)
    if args.params is not None:
        data = _checks.toml_file(args.params, "parameter")
        if not _is_description(data):
            return apply_overrides(load_params(args.params), args.overrides)
        try:
            desc = parse_description(data)
        except ParameterError as exc:
            raise ParameterError(f"crane description {str(args.params)!r}: {exc}") from None
        if desc.type == "paper":
            return apply_overrides(CraneParams.from_mapping(desc.paper), args.overrides)
        return member_overrides(desc, args.overrides, crane_label(args, desc))
    name = args.preset or "paper"
    if name in PRESETS:
        return apply_overrides(preset(name), args.overrides)
    if name not in preset_names():
        raise ParameterError(f"unknown preset {name!r}; known: {', '.join(preset_names())}")
    return member_overrides(member_preset(name), args.overrides, name)


def paper_only(command: str | None, desc, label: str) -> OptionError:
    """The one-line refusal of a command that works on the paper's crane only, given a member."""
    article = "an" if desc.type[0] in "aeiou" else "a"
    return OptionError(
        f"{command or 'this command'} works on the paper's crane only; {label!r} is {article} {desc.type} crane "
        f"(members are supported by: {', '.join(MEMBER_COMMANDS)})"
    )


def crane_params(args: argparse.Namespace, command: str | None = None) -> CraneParams:
    """The paper's crane the options name: ``--params FILE`` or ``--preset NAME`` (default paper), then ``--set``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.
    command : str, optional
        The command, as the refusal of a member names it (default: ``args.command``).

    Raises
    ------
    OptionError
        If the options name a member of the family (:func:`paper_only`), or both
        ``--params`` and ``--preset``; the reading's errors as :func:`crane_from`.
    """
    crane = crane_from(args)
    if not isinstance(crane, CraneParams):
        raise paper_only(command or getattr(args, "command", None), crane, crane_label(args, crane))
    return crane


def paper_base(args: argparse.Namespace, command: str | None = None) -> CraneParams | None:
    """The paper's crane of ``--params`` or ``--preset`` without ``--set`` (None if neither is given).

    For a command that applies ``--set`` itself (``sweep``); a member of the
    family is refused as :func:`crane_params` refuses it.
    """
    _check_crane_options(args)
    if args.params is None and not args.preset:
        return None
    bare = argparse.Namespace(**{**vars(args), "overrides": []})
    return crane_params(bare, command)


def parse_assignments(option: str, items, what: str = "NAME=VALUE", example: str = "") -> dict[str, str]:
    """``NAME=VALUE`` items of a repeated option as ``{name: value text}`` (a name given twice is refused).

    Raises
    ------
    OptionError
        One line naming the option and the item.
    """
    out: dict[str, str] = {}
    for item in items or ():
        name, sep, value = str(item).partition("=")
        name = name.strip()
        if not sep or not name or not value.strip():
            eg = f" (e.g. {option} {example})" if example else ""
            raise OptionError(f"{option} {_checks.show(str(item))} is not of the form {what}{eg}")
        if name in out:
            raise OptionError(f"{option} {name} is given twice; give each name once")
        out[name] = value.strip()
    return out


def _member_fields(desc) -> tuple[dict[str, tuple[str, str, int | None]], dict[str, str]]:
    """The fields ``--set`` may change on ``desc``: ``{path: (table, key, index)}``, and ``{symbol: path}``."""
    from gantrylab.model.family.description import PARAMETER_INFO

    fields: dict[str, tuple[str, str, int | None]] = {}
    symbols: dict[str, str] = {}
    for sym in PARAMETER_INFO:
        if sym not in desc.values:
            continue
        path = PARAMETER_INFO[sym][0]
        sect, _, key = path.partition(".")
        index = None
        if key.endswith("]"):
            key, _, i = key[:-1].partition("[")
            index = int(i)
        fields[path] = (sect, key, index)
        symbols[sym] = path
    if desc.rope_range is not None:
        fields["rope.min"] = ("rope", "min", None)
        fields["rope.max"] = ("rope", "max", None)
    return fields, symbols


def member_overrides(desc, overrides, label: str):
    """``desc`` with ``--set NAME=VALUE`` items applied, checked as the description's file would be.

    ``NAME`` is a field path of the description (``payload.mass``,
    ``rope.length``, ``payload.inertia[0]``, ``rope.min`` with a moving hoist)
    or, as an alias, its parameter symbol (``m_p``, ``l``; see
    :data:`gantrylab.model.family.description.PARAMETER_INFO`).

    Raises
    ------
    ParameterError
        One line: a malformed item, a name the member does not have (the
        allowed ones listed), a value that is not a number or out of its range.
    """
    from gantrylab.model.family.description import parse_description

    items = list(overrides or ())
    if not items:
        return desc
    fields, symbols = _member_fields(desc)
    table = desc.as_table()
    for item in items:
        name, sep, text = str(item).partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError(
                f"--set {_checks.show(str(item))} is not of the form NAME=VALUE (e.g. --set payload.mass=2)"
            )
        path = symbols.get(name, name)
        if path not in fields:
            raise ParameterError(
                f"--set {_checks.show(name)} is not a parameter of {label!r}; allowed: {', '.join(fields)} "
                f"(or the symbols {', '.join(symbols)})"
            )
        try:
            value: Any = _checks.parse_float(text.strip())
        except ValueError:
            value = text.strip()
        sect, key, index = fields[path]
        if index is None:
            table[sect][key] = value
        else:
            seq = list(table[sect][key])
            seq[index] = value
            table[sect][key] = seq
    try:
        return parse_description(table)
    except ParameterError as exc:
        raise ParameterError(f"--set on {label!r}: {exc}") from None


def given_fields(args: argparse.Namespace) -> dict[str, str]:
    """The crane parameters the user named, each with where: ``--set K=5``, ``parameter file 'p.toml'``.

    A field a ``--params`` file inherits from its ``preset`` is not named; one it gives is (a
    file without a preset gives all nine).  A later ``--set`` of the same field wins.
    """
    given: dict[str, str] = {}
    if args.params is not None:
        from gantrylab.params import FIELDS

        data = _checks.toml_file(args.params, "parameter")
        table = data["crane"] if isinstance(data.get("crane"), dict) else data
        given.update({k: f"parameter file {str(args.params)!r}" for k in table if k in FIELDS})
    for item in args.overrides:
        from gantrylab.params import parse_override

        given[parse_override(item)[0]] = f"--set {item}"
    return given


def forced_crane_params(args: argparse.Namespace, what: str) -> CraneParams:
    """:func:`crane_params` for a command that runs the forced crane (Section 5), which has no spring.

    A spring the user gave (``--set K=...`` or ``K`` in the ``--params`` file, other than 0) is
    refused rather than ignored; the presets' own ``K`` (the paper's 100 N/m) is not the user's.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed crane options.
    what : str
        The command and mode, for the message (``"simulate open-loop"``).

    Raises
    ------
    OptionError
        ``--set K=5 does not apply to simulate open-loop: ...`` (one line).
    """
    params = crane_params(args, what)
    how = given_fields(args).get("K")
    if how is not None and params.K != 0:
        fix = "drop it or give K = 0 there" if how.startswith("parameter file") else "drop it"
        shown = how if how.startswith("--set") else f"K = {params.K:g} in {how}"
        raise OptionError(
            f"{shown} does not apply to {what}: the forced crane of Section 5 has no spring, "
            f"so K does not enter it ({fix}; the free crane of simulate free and modes has one)"
        )
    return params


def gains_from(args: argparse.Namespace):
    """The two-PID gains the options name (``--gains``, with ``--Ts`` and ``--limit`` applied)."""
    from gantrylab.control.law import resolve_gains

    if option_value(args, "--gains") == "":
        raise OptionError("--gains '' is an empty path; allowed: paper, tuned or a TOML gains file")
    g = resolve_gains(option_value(args, "--gains"))
    if args.Ts is not None:
        g = g.replace(Ts=args.Ts)
    if args.limit is not None:
        g = g.replace(limit=args.limit)
    return g


def tanh_path_from(args: argparse.Namespace):
    """The tanh path of ``--distance``, ``--duration`` and ``--alpha``."""
    from gantrylab.control.path import TanhPath

    return TanhPath(
        d=option_value(args, "--distance"), T=option_value(args, "--duration"), alpha=option_value(args, "--alpha")
    )


def parse_numbers(option: str, text: str, unit: str, positive_only: bool = False) -> tuple[float, ...]:
    """A comma-separated list of finite numbers (``"0,0.1,0.2"``), for an option named ``option``.

    Each number is parsed as :func:`gantrylab._checks.parse_float` does (at most 64 characters) and
    lies within :data:`gantrylab._checks.MAGNITUDE`.

    Raises
    ------
    OptionError
        Unless the text is a non-empty list of such numbers (> 0 with ``positive_only``).
    """
    kind = "numbers > 0" if positive_only else "numbers"
    shown = _checks.show(str(text))
    try:
        values = tuple(_checks.parse_float(v.strip()) for v in str(text).split(",") if v.strip())
    except ValueError:
        raise OptionError(f"{option} {shown} is invalid; allowed: comma-separated {kind} [{unit}]") from None
    if not values or not all(abs(v) <= _checks.MAGNITUDE and (v > 0 or not positive_only) for v in values):
        raise OptionError(f"{option} {shown} is invalid; allowed: comma-separated finite {kind} within 1e12 [{unit}]")
    return values
