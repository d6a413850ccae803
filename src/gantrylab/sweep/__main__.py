"""``python -m gantrylab.sweep CONFIG.toml --out DIR [--resume] [--scheduler ADDRESS|local|sync]``."""

from gantrylab.app.cli import exit_with
from gantrylab.app.commands.sweep import main

if __name__ == "__main__":
    exit_with(main())
