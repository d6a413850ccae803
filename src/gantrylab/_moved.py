"""Deprecated import paths: the warning their alias modules give.

An alias module keeps an old import path working after its content moved.  It
holds nothing but a docstring, a call of :func:`warn_moved` and imports from
the new home, and no module of gantrylab imports it (the layer test checks both).
"""

from __future__ import annotations

import warnings

__all__ = ["warn_moved"]


def warn_moved(old: str, new: str) -> None:
    """Warn (``DeprecationWarning``, at the importer's line) that ``old`` is now ``new``.

    Parameters
    ----------
    old : str
        The deprecated module path, e.g. ``"gantrylab.analysis"``.
    new : str
        Where its names live now.
    """
    warnings.warn(f"{old} is deprecated: import from {new} instead", DeprecationWarning, stacklevel=3)
