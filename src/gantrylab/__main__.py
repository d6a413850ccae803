"""``python -m gantrylab``: the ``gantrylab`` command line."""

import os
import sys


def entry_point() -> None:
    """Run the command line; Ctrl-C while it starts also ends with one line and exit code 130."""
    try:
        from gantrylab.app.cli import exit_with, main
    except KeyboardInterrupt:
        print("gantrylab: interrupted while starting; nothing was written", file=sys.stderr, flush=True)
        os._exit(130)
    exit_with(main())


if __name__ == "__main__":
    entry_point()
