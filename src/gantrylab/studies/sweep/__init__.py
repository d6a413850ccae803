"""Monte-Carlo and grid sweeps of the closed loop, in chunks through Dask, resumable.

A TOML file (:func:`load_spec`) names the base crane, gains and path, and in
``[vary]`` a distribution or a grid for any field of
:data:`gantrylab.fast.BATCH_FIELDS`.  :func:`run_sweep` draws the whole
design from the seed, runs it in chunks (:func:`gantrylab.fast.simulate_batch`
in Dask workers, or in process), writes one Parquet file per chunk and a
manifest atomically, resumes an interrupted sweep without recomputing a
finished chunk, and summarises every run (``summary.json``, ``.md``, ``.csv``,
figures).

>>> from gantrylab.studies.sweep import load_spec, run_sweep
>>> spec = load_spec("examples/sweep_example.toml")            # doctest: +SKIP
>>> res = run_sweep(spec, "out/sweep", scheduler="sync")      # doctest: +SKIP
>>> res.data[["l", "residual_sway_deg"]].describe()            # doctest: +SKIP

Importing this package imports neither Dask, numba nor matplotlib.
"""

from gantrylab.studies.sweep.execute import SweepResult, run_sweep
from gantrylab.studies.sweep.spec import (
    Design,
    Grid,
    LogUniform,
    Normal,
    SweepSpec,
    Uniform,
    draw_design,
    load_spec,
    spec_from_mapping,
)
from gantrylab.studies.sweep.store import read_manifest, read_rows
from gantrylab.studies.sweep.summary import KEY_METRICS, summarize

__all__ = [
    "load_spec",
    "spec_from_mapping",
    "SweepSpec",
    "draw_design",
    "Design",
    "Uniform",
    "LogUniform",
    "Normal",
    "Grid",
    "run_sweep",
    "SweepResult",
    "summarize",
    "KEY_METRICS",
    "read_manifest",
    "read_rows",
]
