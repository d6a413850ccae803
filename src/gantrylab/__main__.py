"""``python -m gantrylab``: the ``gantrylab`` command line."""

import sys

from gantrylab.app.cli import main

if __name__ == "__main__":
    sys.exit(main())
