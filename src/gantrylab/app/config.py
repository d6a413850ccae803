"""The user's configuration folder, where commands save what a user keeps (e.g. tuned gains)."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["config_dir"]


def config_dir() -> Path:
    """The user's gantrylab configuration folder.

    ``$GANTRYLAB_CONFIG_DIR`` if set, else ``$XDG_CONFIG_HOME/gantrylab``, else
    ``~/.config/gantrylab``.  Nothing is ever written into the installed package.
    """
    root = os.environ.get("GANTRYLAB_CONFIG_DIR")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(xdg) / "gantrylab"
