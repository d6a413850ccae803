"""``gantrylab app``: the crane in the browser, served on this machine.

The server (:mod:`gantrylab.app.web.server`) binds 127.0.0.1 unless ``--host``
names another address, which is served only with a warning on stderr.  It
prints one line with the page's address, opens the browser unless
``--no-browser``, and runs until Ctrl-C, which closes it (exit code 130, as
every command stopped by Ctrl-C).  The page's *save* writes into ``--out``
what ``gantrylab simulate closed-loop`` writes for the page's set-up.
"""

from __future__ import annotations

import argparse
import sys

from gantrylab.app.commands.base import Command
from gantrylab.app.options import folder
from gantrylab.app.result import JobResult

__all__ = ["COMMAND"]


def _port(text: str) -> int:
    """argparse type: a TCP port, 0 to 65535 (0: any free port)."""
    try:
        value = int(text) if len(text) <= 8 else None
    except ValueError:
        value = None
    if value is None or not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{text[:20]!r} is invalid; allowed: an integer in [0, 65535] (0: any free)")
    return value


def _options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", type=_port, default=8765, help="the port, 0 to 65535 (default 8765; 0: any free one)")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="the address to serve on (default 127.0.0.1: this machine only); any other is served with a warning",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        type=folder,
        default="out/app",
        help="where the page's 'save' writes what gantrylab simulate closed-loop writes for its set-up "
        "(default out/app; nothing is written until then)",
    )
    p.add_argument("--no-browser", action="store_true", help="do not open the page in the browser")
    p.add_argument("--verbose", action="store_true", help="log every request on stderr")


def _run(args) -> JobResult:
    from gantrylab.app.web.server import is_loopback, make_server

    server = make_server(args.host, args.port, verbose=args.verbose, out=args.out)
    try:
        if not is_loopback(args.host):
            print(
                f"gantrylab app: warning: serving on {args.host}, not 127.0.0.1: anyone who can reach this "
                "machine on that address can use the app and its computing time",
                file=sys.stderr,
                flush=True,
            )
        print(f"gantrylab app: serving {server.url} (Ctrl-C stops it)", flush=True)
        if not args.no_browser:
            import webbrowser

            webbrowser.open(server.url)
        server.serve_forever()
    finally:
        server.server_close()
    return JobResult({"url": server.url}, "gantrylab app: stopped")


COMMAND = Command(
    "app",
    "the crane in the browser: a local web app, live simulation (127.0.0.1)",
    _options,
    _run,
    interrupted=lambda args: "gantrylab app: interrupted; the server is stopped",
)
