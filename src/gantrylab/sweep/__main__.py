"""``python -m gantrylab.sweep``: the deprecated spelling of ``gantrylab sweep`` (it says so on stderr)."""

import sys

from gantrylab.app.cli import exit_with
from gantrylab.app.commands.sweep import main

if __name__ == "__main__":
    print("gantrylab: note: 'python -m gantrylab.sweep' is deprecated; use 'gantrylab sweep'", file=sys.stderr)
    exit_with(main())
