"""Hypothesis strategies of the fuzz suite (``tests/app/test_fuzz.py``): command lines and files.

A :class:`Case` is one fuzzed invocation: the argument list of ``gantrylab``, the files it names
(written into a fresh folder before the call), and the fields it fuzzed, which the one-line error
of an exit 2 must name.  :func:`command_cases` builds the strategy of a command from its
sub-parser (:func:`options_of`), so a new command or option is fuzzed without an edit here: an
option's kind comes from its name (``--out``, ``--params``, ``--gains``, ``--set``, ...) or, for any
other option, from what its argparse ``type`` accepts.

Every folder a case runs in holds the same furniture (:data:`FURNITURE`): a non-empty folder, a
file, a dangling symlink, a symlink loop, a read-only folder, an empty and a non-UTF-8 TOML file, a
folder named like a TOML file.  Paths the strategies give name these, or files of the case.

Cost.  Each command gets the options of a cheap run (:data:`CHEAP`: ``--t-end 0.05``, small paths,
``--scheduler sync``, ``--workers 1``) unless the case fuzzes that option, and the cases that could
start processes or a network wait (``reproduce`` on 2 to 4 workers, ``sweep`` on a local cluster or
a real-looking address) get a *poison*: one more input the edge must reject before any work (an
``--out`` folder that holds another program's file, or an invalid ``--set``), given after the
fuzzed ones so that those are validated first.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import re
import string
from dataclasses import dataclass, field
from typing import Any

from hypothesis import strategies as st

from gantrylab.studies.sweep.spec import _TOP_KEYS

__all__ = [
    "BigInt",
    "Case",
    "Option",
    "CHEAP",
    "FURNITURE",
    "FOREIGN_OUT",
    "READONLY_OUT",
    "SYS_OUT",
    "command_cases",
    "command_names",
    "options_of",
    "param_docs",
    "gains_docs",
    "sweep_docs",
    "toml_file",
    "toml_text",
    "top_level_cases",
]

# ------------------------------------------------------------------ the folder every case runs in
#: A folder that holds another program's file (an ``--out`` every command must refuse or write into
#: without deleting it).
FOREIGN_OUT = "adir"
#: Inside a read-only folder (read-only for a user that is not root: the fuzz also gives SYS_OUT).
READONLY_OUT = "ro/sub"
#: A folder no one can create, root included (sysfs refuses new entries).
SYS_OUT = "/sys/gantrylab-fuzz/sub"

#: name -> ("dir", None) | ("file", bytes) | ("link", target) | ("ro-dir", None): made in every case's folder.
FURNITURE: dict[str, tuple[str, Any]] = {
    "adir": ("dir", None),
    "adir/keep.txt": ("file", b"written by another program\n"),
    "afile": ("file", b"not a folder, not TOML\n"),
    "dangling": ("link", "nowhere"),
    "loop": ("link", "loop"),
    "ro": ("ro-dir", None),
    "empty.toml": ("file", b""),
    "latin1.toml": ("file", 'title = "caf\xe9"\n'.encode("latin-1")),
    "dir.toml": ("dir", None),
}

#: Paths a file option may name besides the case's own files.
SPECIAL_INPUTS = (
    "missing.toml",
    "missing",
    "adir",
    "dir.toml",
    "afile",
    "empty.toml",
    "latin1.toml",
    "dangling",
    "loop",
    "/dev/null",
    "ro",
    "",
    "-",
    "ünïcødé.toml",
    "x" * 300 + ".toml",
)

#: Output folders: new, nested, existing, not a folder, dangling, a loop, read-only, unwritable, odd names.
OUT_PATHS = (
    "o",
    "o/sub/deep",
    "o/",
    ".",
    FOREIGN_OUT,
    "afile",
    "afile/sub",
    "dangling",
    "dangling/sub",
    "loop",
    "loop/sub",
    READONLY_OUT,
    "ro",
    SYS_OUT,
    "/dev/null",
    "/dev/null/sub",
    "dir.toml",
    "",
    " ",
    "-",
    "--json",
    "x" * 300,
    "a\nb",
    "ünïcødé",
    "\udcff",
)

# ------------------------------------------------------------------ numbers and words as typed
#: Numbers as a user or an attacker types them: zero and its signs, the ends of double precision,
#: NaN and infinities, integers of 400 and of more than 4,300 digits, digits float() takes (Arabic,
#: full-width), and what is no number at all.
NUMBER_TEXTS = (
    "0",
    "-0",
    "-0.0",
    "+0",
    "1",
    "-1",
    "0.5",
    "2",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "1e309",
    "-1e309",
    "1e-308",
    "5e-324",
    "1e-400",
    "1e4",
    "1e7",
    "1e15",
    "nan",
    "NaN",
    "-nan",
    "inf",
    "-inf",
    "Infinity",
    "9" * 400,
    "-" + "9" * 400,
    "1" * 4301,
    "1e99999",
    "0x10",
    "1_000",
    "1,5",
    "\uff11",
    "\u0661\u0662",
    "\u0663.\u0665",
    " 1",
    "",
    " ",
    "e",
    "1e",
    ".",
    "-",
    "--",
    "1/2",
    "True",
    "1j",
)

#: Integers as typed.
INTEGER_TEXTS = (
    "0",
    "1",
    "2",
    "3",
    "4",
    "5",
    "-1",
    "1000000",
    "9" * 400,
    "1" * 4301,
    "1.5",
    "1e3",
    "2.0",
    "",
    "x",
    "\u0663",
    "0x2",
    "+2",
    " 2",
)

#: Text: odd characters (control, combining, right-to-left, a byte that is not UTF-8 as argv holds it).
_ALPHABET = st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00") | st.sampled_from(
    ("\udcff", "\u202e", "\u0301", "\n", "\t", "=", ",", "-", "/", "'", '"')
)
texts = st.text(_ALPHABET, max_size=24)


# Each strategy below is built once (functools.cache) and drawn from again: a strategy built anew for
# every draw is validated anew, which cost the fuzz tests more CPU than the cases themselves.  The
# draws are the same: a strategy's values depend on its definition and the data, not on its identity.
@functools.cache
def numbers() -> st.SearchStrategy[str]:
    """A number as text: extreme, odd or not a number."""
    return st.one_of(
        st.sampled_from(NUMBER_TEXTS),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.integers(-(10**30), 10**30).map(str),
        texts,
    )


@functools.cache
def integers() -> st.SearchStrategy[str]:
    """An integer as text: extreme, odd or not an integer."""
    return st.one_of(st.sampled_from(INTEGER_TEXTS), st.integers(-(10**6), 10**6).map(str), texts)


# ------------------------------------------------------------------ TOML
@dataclass(frozen=True)
class BigInt:
    """An integer written by its digits (Python refuses ``str()`` of more than 4,300)."""

    digits: str


#: Values that type-confuse or overflow a key of a file.
TOML_EXTREMES = (
    BigInt("9" * 400),
    BigInt("-" + "9" * 400),
    BigInt("1" * 4301),
    1e308,
    -1e308,
    5e-324,
    0.0,
    -0.0,
    math.nan,
    math.inf,
    -math.inf,
    0,
    -1,
    10**30,
    "",
    "paper",
    True,
)


@functools.cache
def toml_values(depth: int = 1) -> st.SearchStrategy[Any]:
    """A TOML value of any type: numbers, extremes, strings, booleans, arrays, tables."""
    scalars = st.one_of(
        st.sampled_from(TOML_EXTREMES),
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(-(10**20), 10**20),
        st.text(max_size=12),
        st.booleans(),
        st.dates(),
    )
    if depth <= 0:
        return scalars
    return st.one_of(
        scalars,
        st.lists(scalars, max_size=4),
        st.dictionaries(st.text(min_size=1, max_size=6), scalars, max_size=3),
    )


_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def _toml_value(v: Any) -> str:
    if isinstance(v, BigInt):
        return v.digits
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(map(_toml_value, v)) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return v.isoformat()  # a date


def toml_text(doc: dict) -> str:
    """A document as TOML: the scalars first, then one ``[table]`` per table of tables' values."""
    head = [f"{_key(k)} = {_toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    tables = []
    for k, v in doc.items():
        if isinstance(v, dict):
            tables.append(f"[{_key(k)}]")
            tables += [f"{_key(s)} = {_toml_value(x)}" for s, x in v.items()]
    return "\n".join(head + tables) + "\n"


def keys_of(doc: Any, prefix: str = "") -> set[str]:
    """Every key of a document, bare and dotted (``x``, ``kp``, ``x.kp``)."""
    out: set[str] = set()
    if isinstance(doc, dict):
        for k, v in doc.items():
            k = str(k)
            out |= {k, prefix + k}
            out |= keys_of(v, prefix + k + ".")
    return out


@st.composite
def _mutated(draw, base: dict, tables: dict[str, tuple[str, ...]], max_changes: int = 3) -> dict:
    """``base`` (a valid document) with up to ``max_changes`` changes: a key set to any value,
    removed, or an unknown one added, in a table of ``tables`` (``""``: the top level)."""
    doc = json.loads(json.dumps(base))  # a deep copy (the bases hold plain values)
    for _ in range(draw(st.integers(0, max_changes))):
        where = draw(st.sampled_from(sorted(tables)))
        table = doc if where == "" else doc.setdefault(where, {})
        if not isinstance(table, dict):
            continue
        op = draw(st.sampled_from(("set", "set", "set", "del", "unknown", "table")))
        key = draw(st.sampled_from(tables[where] or ("x",)))
        if op == "set":
            table[key] = draw(toml_values())
        elif op == "del":
            table.pop(key, None)
        elif op == "unknown":
            table[draw(st.sampled_from(("bogus", "L", "Kp", "kp ", "", "ü")) | st.text(min_size=1, max_size=5))] = draw(
                toml_values(0)
            )
        elif where == "":
            doc[key] = draw(toml_values(0))  # a table replaced by a scalar, or a scalar by a table
    return doc


PARAM_NAMES = ("M", "m1", "m2", "l", "r", "g", "K", "b1", "b2")
_PAPER = {"M": 0.548069759, "m1": 0.088338025, "m2": 0.022245336, "l": 0.2, "r": 0.02, "g": 9.81, "K": 100.0}
_PAPER |= {"b1": 0.1, "b2": 0.5}


@functools.cache
def param_docs() -> st.SearchStrategy[dict]:
    """A parameter file: a preset and overrides, all nine fields, or a ``[crane]`` table; mutated."""
    keys = (*PARAM_NAMES, "preset", "crane")
    return st.one_of(
        _mutated({"preset": "paper", "l": 0.3}, {"": keys}),
        _mutated(dict(_PAPER), {"": keys}),
        _mutated({"crane": {"preset": "paper", "K": 50.0}}, {"": ("crane", "preset", "l"), "crane": keys}),
        st.just({}),
    )


_PID = ("kp", "ki", "kd", "Tf", "K", "Ti", "Td", "form", "anti_windup", "Tt")


@functools.cache
def gains_docs() -> st.SearchStrategy[dict]:
    """A gains file: ``[x]``, ``[theta]`` (parallel or ideal form) and ``[loop]``; mutated."""
    parallel = {
        "x": {"kp": 2.0, "ki": 0.1, "kd": 1.0},
        "theta": {"kp": -5.0, "ki": 0.0, "kd": -0.5},
        "loop": {"limit": 2.0},
    }
    ideal = {"x": {"K": 2.0, "Ti": 10.0, "Td": 0.5}, "theta": {"kp": -5.0, "ki": 0.0, "kd": -0.5}}
    tables = {"": ("x", "theta", "loop", "info", "bogus"), "x": _PID, "theta": _PID, "loop": ("limit", "Ts", "dt")}
    return st.one_of(_mutated(parallel, tables), _mutated(ideal, tables), st.just({}))


_FIELDS = ("l", "m1", "M", "b1", "b2", "K", "r", "limit", "x.kp", "theta.kd", "path.T", "path.d", "z0.theta")
_TOP = _TOP_KEYS  # every key a sweep file may have


@st.composite
def _distribution(draw) -> Any:
    kind = draw(st.sampled_from(("uniform", "loguniform", "normal", "grid", "list", "bogus")))
    if kind == "list":
        return draw(st.lists(toml_values(0), min_size=0, max_size=3))
    table: dict[str, Any] = {"dist": kind}
    for key in draw(
        st.sets(st.sampled_from(("low", "high", "scale", "std", "rel_std", "mean", "values", "num", "log")))
    ):
        if key in ("scale", "values"):
            table[key] = draw(st.lists(toml_values(0), max_size=3))
        else:
            table[key] = draw(toml_values(0))
    return table


@st.composite
def _sweep_docs(draw) -> dict:
    """A sweep file: the cheapest valid sweep (one run, a 0.1 s move), mutated, with fuzzed [vary]."""
    base = {"sway_bound_deg": 1.0, "t_end": 3.2, "chunk_size": 4, "path": {"T": 0.1}, "vary": {"l": [0.2]}}
    doc = draw(
        _mutated(
            base,
            {
                "": _TOP,
                "path": ("d", "T", "alpha", "x"),
                "crane": (*PARAM_NAMES, "preset"),
                "z0": ("theta", "x", "theta_dot", "bogus"),
                "gains": ("x", "theta", "loop"),
            },
        )
    )
    if draw(st.booleans()):
        vary = draw(st.dictionaries(st.sampled_from(_FIELDS) | st.text(max_size=6), _distribution(), max_size=3))
        doc["vary"] = vary
        if any(isinstance(d, dict) and d.get("dist") not in ("grid", None) for d in vary.values()):
            if draw(st.booleans()):
                doc["runs"], doc["seed"] = draw(st.sampled_from((1, 2, 3))), 1
    return doc


@functools.cache
def sweep_docs() -> st.SearchStrategy[dict]:
    """A sweep file: the cheapest valid sweep (one run, a 0.1 s move), mutated, with fuzzed [vary]."""
    return _sweep_docs()


def _raw(text: str, how: str) -> bytes:
    data = text.encode("utf-8", "surrogatepass")
    if how == "truncate":
        return data[: len(data) // 2]
    if how == "bom":
        return b"\xef\xbb\xbf" + data
    if how == "bad-utf8":
        return data + b"\xff\xfe"
    if how == "repeat":
        return data + data  # every key twice
    return data


@functools.cache
def toml_file(docs: st.SearchStrategy[dict]) -> st.SearchStrategy[tuple[bytes, set[str]]]:
    """A TOML file from ``docs``, mostly as written, sometimes truncated, with a BOM, with bytes that
    are not UTF-8 or with every key twice: ``(content, keys)``."""
    how = st.sampled_from(("as is",) * 8 + ("truncate", "bom", "bad-utf8", "repeat"))
    return st.tuples(docs, how).map(lambda d: (_raw(toml_text(d[0]), d[1]), keys_of(d[0])))


@st.composite
def _csv_files(draw) -> tuple[bytes, set[str]]:
    """A run CSV for ``animate``: headers right and wrong, a few rows of odd numbers."""
    header = draw(
        st.sampled_from(
            (
                "t [s],theta [rad],x [m]",
                "t [s],theta [rad],x [m],x_ref [m]",
                "t [s],theta [rad],theta_dot [rad/s],x [m],x_dot [m/s],energy [J]",
                "t,theta,x",
                "theta [rad],x [m]",
                "",
            )
        )
    )
    ncol = max(1, header.count(",") + 1)
    good = st.sampled_from(("0", "0.01", "0.02", "0.05", "0.1"))
    cell = st.one_of(good, good, st.sampled_from(NUMBER_TEXTS))
    rows = draw(st.lists(st.lists(cell, min_size=ncol, max_size=ncol), max_size=5))
    text = "\n".join([header, *(",".join(r) for r in rows)]) + "\n"
    return text.encode("utf-8", "surrogatepass"), {"t", "theta", "x", "x_ref"}


@functools.cache
def csv_files() -> st.SearchStrategy[tuple[bytes, set[str]]]:
    """A run CSV for ``animate``: headers right and wrong, a few rows of odd numbers."""
    return _csv_files()


# ------------------------------------------------------------------ options of a command
@dataclass(frozen=True)
class Option:
    """One argument of a command, as the fuzz sees it."""

    flag: str | None  # "--dt"; None for a positional
    dest: str
    kind: str  # flag, number, integer, choice, text, out, params, gains, spec, csv, set, preset, scheduler, list
    choices: tuple = ()
    required: bool = False
    metavar: str | None = None

    @property
    def names(self) -> set[str]:
        """How a message may name it: the flag, the flag without dashes, the destination, the metavar."""
        names = {self.dest, self.dest.replace("_", "-")}
        if self.flag:
            names |= {self.flag, self.flag.lstrip("-"), self.flag.lstrip("-").replace("-", "_")}
        if self.metavar:
            names.add(self.metavar)
        if self.kind == "set":
            names.add("override")  # what its messages call an item
        return names


_ROLE = {"out": "out", "params": "params", "gains": "gains", "config": "spec", "csv": "csv", "overrides": "set"}
_ROLE |= {"preset": "preset", "scheduler": "scheduler", "levels": "list", "distances": "list"}
_ROLE |= {"controllers": "controllers", "security": "params"}
_ROLE |= {"z0": "set", "inputs": "set"}  # NAME=VALUE items, as --set
_ROLE |= {"logs": "csv", "validate": "csv", "map": "set", "counts": "set", "noise": "set", "rounding": "set"}
_ROLE |= {"free": "names", "measure": "names"}  # gantrylab fit: lists of parameter or channel names
_ROLE |= {"host": "host"}  # gantrylab app's address (fuzzed as text; its cases never run, see _add_poison)


def _kind(action: argparse.Action) -> str:
    if action.nargs == 0:
        return "flag"
    if action.choices:
        return "choice"
    if action.dest in _ROLE:
        return _ROLE[action.dest]
    if action.type is None:
        return "text"
    for text, kind in (("0.5", "number"), ("2", "integer")):
        try:
            action.type(text)
        except Exception:  # noqa: BLE001 - any refusal says what the type is not
            continue
        return kind
    return "text"


def options_of(parser: argparse.ArgumentParser) -> list[Option]:
    """The arguments of a (sub)parser, but ``--help``, each with the kind of value it takes."""
    out = []
    for a in parser._actions:
        if isinstance(a, argparse._HelpAction | argparse._VersionAction):
            continue
        flag = max(a.option_strings, key=len) if a.option_strings else None
        required = a.required if flag else a.nargs not in ("?", "*")
        metavar = a.metavar if isinstance(a.metavar, str) else None
        out.append(Option(flag, a.dest, _kind(a), tuple(a.choices or ()), required, metavar))
    return out


def subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The sub-parser of each command."""
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


@functools.lru_cache
def _command_options(name: str) -> tuple[Option, ...]:
    from gantrylab.app.cli import build_parser

    return tuple(options_of(subparsers(build_parser())[name]))


def command_names() -> list[str]:
    """The commands of ``gantrylab``, from its parser."""
    from gantrylab.app.cli import build_parser

    return list(subparsers(build_parser()))


# ------------------------------------------------------------------ the cheap run of each command
#: Options that keep a run short, by command, and by its first positional where that picks a mode
#: (``"simulate/closed-loop"``); an option the case fuzzes is not added, nor one the command lacks.
CHEAP: dict[str, tuple[str, ...]] = {
    "simulate/free": ("--t-end", "0.05"),
    "simulate/open-loop": ("--t-end", "0.05", "--force-duration", "0.02"),
    "simulate/closed-loop": ("--t-end", "3.2", "--duration", "0.1"),
    "stability": ("--long-run", "13.1"),
    "tune": ("--maxiter", "1"),
    "modes": ("--no-check",),
    "crosscheck": ("--t-end", "0.01"),
    "compare": ("--distances", "0.1", "--controllers", "pid", "--crane", "paper", "--no-own-optimum", "--no-figures"),
    "compare/": ("--t-end", "4"),  # pid at 0.1 m: its residual window opens at T + 3 s = 3.85 s
    "reproduce": ("--workers", "1", "--quiet"),
    "sweep": ("--scheduler", "sync", "--no-figures", "--quiet"),
    "animate": ("--fps", "2", "--t-max", "0.1"),
}

#: Scheduler addresses that fail at once, and those that start processes or wait on the network.
SCHEDULERS_QUICK = ("sync", "bogus", "", "tcp://", "tls://", "SYNC", "sync ", "ucx://", "tcp://[::1", "\u00fc")
SCHEDULERS_SLOW = ("local", "tcp://127.0.0.1:1", "tls://127.0.0.1:1", "inproc://x")


@dataclass
class Case:
    """One fuzzed invocation of ``gantrylab``."""

    argv: list[str]
    files: dict[str, bytes] = field(default_factory=dict)
    fields: set[str] = field(default_factory=set)  # what an error line may name
    poisoned: bool = False  # an input was added that the edge must reject

    def __repr__(self) -> str:  # what hypothesis prints of a failing case
        files = {k: (v[:120] + b"..." if len(v) > 120 else v) for k, v in self.files.items()}
        return f"Case(argv={self.argv!r}, files={files!r})"


#: The keys a file of each kind may hold: a message may name one the file lacks.
SCHEMA = {
    "params": (*PARAM_NAMES, "preset", "crane"),
    "gains": (*_PID, "x", "theta", "loop", "info", "limit", "Ts"),
    "spec": (
        *_TOP,
        *_FIELDS,
        *PARAM_NAMES,
        *_PID,
        "d",
        "T",
        "alpha",
        "dist",
        "low",
        "high",
        "scale",
        "std",
        "rel_std",
        "mean",
        "values",
        "num",
        "log",
        "x",
        "theta",
        "loop",
        "limit",
        "Ts",
    ),
    "csv": ("t", "theta", "x", "x_ref"),
}


def _file_value(draw, case: Case, kind: str, option: Option) -> str:
    """A path for a file option: a file of the case (of the option's kind), or a special path."""
    case.fields |= set(SCHEMA[kind])
    if draw(st.integers(0, 4)) == 0:
        path = draw(st.sampled_from(SPECIAL_INPUTS))
        case.fields.add(path)
        return path
    docs = {"params": param_docs, "gains": gains_docs, "spec": sweep_docs}
    content, keys = draw(csv_files()) if kind == "csv" else draw(toml_file(docs[kind]()))
    name = f"in/{option.dest}{len(case.files)}.{'csv' if kind == 'csv' else 'toml'}"
    case.files[name] = content
    case.fields |= keys | {name, name.split("/")[-1]}
    return name


_SET_NAMES = st.sampled_from((*PARAM_NAMES, "L", "mass", "", " l", "preset", "M\u0301")) | texts
_SET_FORMS = st.sampled_from(("{n}={v}",) * 6 + ("{n}", "={v}", "{n}=={v}", "{n} = {v}"))


def _set_item(draw) -> str:
    name = draw(_SET_NAMES)
    value = draw(numbers())
    form = draw(_SET_FORMS)
    return form.format(n=name, v=value)


@functools.cache
def _choices(choices: tuple) -> st.SearchStrategy[str]:
    return st.sampled_from(tuple(map(str, choices))) | texts


_OUT_VALUES = st.sampled_from(OUT_PATHS) | texts.filter(lambda s: s and "/" not in s and s not in (".", ".."))
_GAINS_NAMES = st.sampled_from(("paper", "tuned", "PAPER", "", "none", "missing.toml")) | texts
_PRESET_NAMES = st.sampled_from(("paper", "light", "Paper", "", "nope", "../paper")) | texts
_LIST_NUMBER = st.sampled_from(NUMBER_TEXTS[:24]) | st.floats(allow_nan=True, allow_infinity=True).map(repr)
#: Lists of names (parameters, channels): known ones, unknown ones, repeated and empty items.
_NAMES = st.lists(
    st.sampled_from(("M", "l", "b1", "b2", "m1", "tau", "offset.x", "x", "theta", "F", "bogus", "", " M")), max_size=4
).map(",".join) | st.sampled_from(("", ",", "M," * 300))
_LISTS = st.lists(_LIST_NUMBER, max_size=4).map(",".join) | st.sampled_from((",", ",,", "0," * 300, "1" * 4301))


@functools.cache
def _schedulers() -> st.SearchStrategy[str]:
    return st.sampled_from(SCHEDULERS_QUICK + SCHEDULERS_SLOW) | texts.filter(lambda s: ":" not in s and s != "local")


@functools.cache
def _controllers() -> st.SearchStrategy[str]:
    from gantrylab.studies.compare.controllers import REGISTRY

    names = st.sampled_from((*REGISTRY, "all", "PID", "", "bogus", "+", "pid+pid"))
    return st.lists(names, min_size=1, max_size=3).map(",".join)


def _value(draw, case: Case, option: Option) -> str | None:
    """The text for one option (None for a flag)."""
    k = option.kind
    if k == "flag":
        return None
    if k == "number":
        return draw(numbers())
    if k == "integer":
        return draw(integers())
    if k == "choice":
        return draw(_choices(tuple(option.choices)))
    if k == "out":
        value = draw(_OUT_VALUES)
        case.fields.add(value)  # a message names a folder by its path
        return value
    if k in ("params", "spec", "csv"):
        return _file_value(draw, case, k, option)
    if k == "gains":
        if draw(st.booleans()):
            return draw(_GAINS_NAMES)
        return _file_value(draw, case, k, option)
    if k == "set":
        item = _set_item(draw)
        case.fields |= {item, item.partition("=")[0].strip()}
        return item
    if k == "preset":
        return draw(_PRESET_NAMES)
    if k == "scheduler":
        return draw(_schedulers())
    if k == "list":
        return draw(_LISTS)
    if k == "names":
        value = draw(_NAMES)
        case.fields |= {n.strip() for n in value.split(",")} - {""}  # "parameter 'bogus' is unknown"
        return value
    if k == "controllers":
        return draw(_controllers())
    return draw(texts)


def _tokens(draw, case: Case, option: Option) -> list[str]:
    value = _value(draw, case, option)
    case.fields |= option.names
    if option.flag is None:
        return [value]
    if value is None:
        return [option.flag]
    if draw(st.integers(0, 5)) == 0:
        return [f"{option.flag}={value}"]
    return [option.flag, value]


#: Options no command has (argparse abbreviations and misspellings included).
UNKNOWN = ("--bogus", "--t_end", "--T-END", "-x", "--", "---", "--json=1", "--out=", "--se", "--t", "--no", "-")


@st.composite
def command_cases(draw, name: str, max_options: int = 4) -> Case:
    """A fuzzed invocation of the command ``name``: its positionals, up to ``max_options`` of its
    options (some repeated, some unknown), the options of a cheap run, and a poison where the case
    could start processes or wait on the network."""
    opts = _command_options(name)
    case = Case([name])
    positionals = [o for o in opts if o.flag is None]
    optionals = [o for o in opts if o.flag is not None]
    mode = ""
    for o in positionals:
        case.fields |= o.names  # "the following arguments are required: run" names a missing one
    for o in optionals:
        if o.required:  # "the following arguments are required: --free" names a required option
            case.fields |= o.names
        if draw(st.integers(0, 9)) == 0:
            continue  # missing
        tokens = _tokens(draw, case, o)
        mode = mode or tokens[0]
        case.argv += tokens
    if positionals and draw(st.integers(0, 14)) == 0:
        case.argv.append(draw(st.sampled_from(("extra", "free", "-1"))))  # one positional too many
        case.fields.add(case.argv[-1])
    chosen = draw(st.lists(st.sampled_from(optionals), max_size=max_options)) if optionals else []
    dests = {o.dest for o in opts}
    for o in chosen:  # a repeated option is a repeated draw
        case.argv += _tokens(draw, case, o)
        if o.kind in ("list", "controllers") and o.dest.endswith("s") and o.dest[:-1] not in dests:
            case.fields.add(o.dest[:-1])  # "controller 'x' is unknown" names --controllers
    if draw(st.integers(0, 9)) == 0:
        token = draw(st.sampled_from(UNKNOWN))
        case.argv.append(token)
        flag = token.split("=")[0]
        case.fields |= {flag} | {o.flag for o in optionals if o.flag.startswith(flag)}  # argparse expands abbreviations
    fuzzed = {o.flag for o in chosen}
    _add_cheap(case, name, mode, {o.flag for o in optionals}, fuzzed)
    _add_poison(draw, case, name, opts, fuzzed)
    return case


def _add_cheap(case: Case, name: str, mode: str, flags: set[str], fuzzed: set[str]) -> None:
    added: set[str] = set()
    for key in dict.fromkeys((name, f"{name}/{mode}", f"{name}/")):
        cheap = CHEAP.get(key, ())
        i = 0
        while i < len(cheap):
            flag = cheap[i]
            takes_value = i + 1 < len(cheap) and not cheap[i + 1].startswith("--")
            if flag in flags and flag not in fuzzed and flag not in added:
                case.argv += cheap[i : i + 1 + takes_value]
                added.add(flag)
            i += 1 + takes_value


def _option_value(argv: list[str], flag: str) -> str | None:
    value = None
    for i, tok in enumerate(argv):
        if tok == flag and i + 1 < len(argv):
            value = argv[i + 1]
        elif tok.startswith(flag + "="):
            value = tok[len(flag) + 1 :]
    return value


def _add_poison(draw, case: Case, name: str, opts: list[Option], fuzzed: set[str]) -> None:
    """Reject before the work a case that could start processes (reproduce on 2+ workers, a local
    cluster) or wait on the network (a real-looking scheduler address)."""
    flags = {o.flag for o in opts}
    risky = False
    if name == "app":  # it serves until Ctrl-C and opens a browser: refused before it starts, always
        case.poisoned = True
        case.argv.append("--poison-unknown-option")
        case.fields.add("--poison-unknown-option")
        return
    if name == "reproduce":
        try:
            workers = int(_option_value(case.argv, "--workers") or "2")
        except ValueError:
            workers = None  # argparse refuses it
        risky = workers in (2, 3, 4)
    if name == "sweep":
        scheduler = _option_value(case.argv, "--scheduler")
        risky = scheduler is None or scheduler in SCHEDULERS_SLOW or scheduler.strip().lower() == "local"
    if not risky:
        return
    case.poisoned = True
    if "--out" in flags and "--out" not in fuzzed:
        case.argv += ["--out", FOREIGN_OUT]
        case.fields |= {"--out", FOREIGN_OUT}
    elif "--set" in flags:
        case.argv += ["--set", "M=-1"]
        case.fields |= {"--set", "M"}
    else:
        case.argv.append("--poison-unknown-option")
        case.fields.add("--poison-unknown-option")


@st.composite
def top_level_cases(draw) -> Case:
    """``gantrylab`` without a command, with an unknown one, or with top-level options."""
    argv = draw(
        st.lists(
            st.sampled_from(("--bogus", "nocommand", "--json", "--version", "-h", "SIMULATE", "")) | texts, max_size=2
        )
    )
    return Case(argv, fields={*argv, "COMMAND", "command"})


#: Letters that appear in a field name, for the test of a name inside a message.
WORD = string.ascii_letters + string.digits + "_"
