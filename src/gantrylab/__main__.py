"""``python -m gantrylab``: the ``gantrylab`` command line."""

from gantrylab.app.cli import exit_with, main

if __name__ == "__main__":
    exit_with(main())
