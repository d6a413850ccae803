"""The ``gantrylab`` command line: parse, dispatch to the command table, print.

Every command is an entry of :data:`gantrylab.app.commands.COMMANDS`; this
module holds no command logic.  A user mistake prints one line and exits with
code 2; a check that ran and failed exits with 1; success is 0; Ctrl-C during a
sweep exits with 130.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence

from gantrylab._version import __version__
from gantrylab.app.commands import COMMANDS
from gantrylab.app.options import Parser
from gantrylab.errors import GantrylabError

__all__ = ["main", "build_parser", "entry_point"]


def build_parser() -> Parser:
    """The argument parser of the ``gantrylab`` command (one sub-parser per command)."""
    parser = Parser(
        prog="gantrylab",
        description="Dynamics and anti-sway control of a gantry crane "
        "(the paper of Ospina-Henao & Lopez-Suspes, and beyond).",
    )
    parser.add_argument("--version", action="version", version=f"gantrylab {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for cmd in COMMANDS:
        cmd.add_arguments(sub.add_parser(cmd.name, help=cmd.help))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        names = ", ".join(c.name for c in COMMANDS)
        print(f"gantrylab: error: a COMMAND is required; allowed: {names}", file=sys.stderr)
        return 2
    cmd = next(c for c in COMMANDS if c.name == args.command)
    try:
        result = cmd.run(args)
    except GantrylabError as exc:
        print(f"gantrylab: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if cmd.interrupted is None:
            raise
        print(cmd.interrupted(args), file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(result.printed_json, indent=2))
    else:
        print(result.text)
    return result.exit_code


def entry_point() -> None:  # pragma: no cover - console script
    """Console-script entry: ``sys.exit(main())``."""
    sys.exit(main())


if __name__ == "__main__":  # pragma: no cover
    entry_point()
