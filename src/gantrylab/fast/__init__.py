"""A compiled batch core for the closed loop: many runs of the two-PID law per second.

The kernels are generated from the symbolic model (:mod:`gantrylab.fast.codegen`),
compiled by numba and cached on disk (:mod:`gantrylab.fast.cache`), and driven by
:func:`simulate_batch`.  numba is needed only here: ``import gantrylab`` does not import it.

>>> from gantrylab import CraneParams
>>> from gantrylab.control.path import TanhPath
>>> from gantrylab.fast import simulate_batch
>>> res = simulate_batch(CraneParams.preset("paper"), "paper", TanhPath(), (0.0, 10.0), n=1)  # doctest: +SKIP
"""

from gantrylab.fast.batch import BATCH_FIELDS, BatchResult, simulate_batch, simulate_one, warm_up
from gantrylab.fast.cache import cache_dir, load_kernels
from gantrylab.fast.codegen import METRIC_NAMES, SIGNAL_NAMES, STATE_NAMES

__all__ = [
    "simulate_batch",
    "simulate_one",
    "BatchResult",
    "BATCH_FIELDS",
    "warm_up",
    "cache_dir",
    "load_kernels",
    "METRIC_NAMES",
    "SIGNAL_NAMES",
    "STATE_NAMES",
]
