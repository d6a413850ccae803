"""``python -m gantrylab.sweep CONFIG.toml --out DIR [--resume] [--scheduler ADDRESS|local|sync]``."""

import sys

from gantrylab.app.commands.sweep import main

if __name__ == "__main__":
    sys.exit(main())
