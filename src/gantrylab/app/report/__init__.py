"""The report of ``gantrylab reproduce``: the pipeline, the HTML and Markdown documents, the equations.

With :mod:`gantrylab.plotting`, the only package that imports matplotlib.
Importing :mod:`gantrylab.app.report` itself imports neither matplotlib nor the
heavy stages; :func:`run_reproduce` does, when it runs.
"""

from __future__ import annotations

__all__ = ["run_reproduce", "animate_csv"]


def run_reproduce(*args, **kwargs):
    """See :func:`gantrylab.app.report.pipeline.run_reproduce`."""
    from gantrylab.app.report.pipeline import run_reproduce as _run

    return _run(*args, **kwargs)


def animate_csv(*args, **kwargs):
    """See :func:`gantrylab.plotting.animation.animate_csv`."""
    from gantrylab.plotting.animation import animate_csv as _animate

    return _animate(*args, **kwargs)
