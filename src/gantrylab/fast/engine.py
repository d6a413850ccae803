"""The compiled engine: any crane of the family with any law in expression form, many runs at once.

:func:`compile_loop` gives the :class:`CompiledLoop` of a plant and a law: its
generated module (:mod:`gantrylab.fast.generate`) is written once to the
checked kernel cache (:mod:`gantrylab.fast.cache`) under a key of its plant,
its law's structure and every source file it depends on, and numba caches its
machine code beside it, so a later process neither derives nor compiles it
again (nor imports sympy).  :meth:`CompiledLoop.run` integrates a batch of runs
(a row of plant parameters, of gains and of initial plant state per run) on
the output grid, in threads that each take a share of the runs; every run is
integrated alone (:mod:`gantrylab.fast.dop853`), so its result does not depend
on the batch.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from gantrylab import _checks
from gantrylab.errors import OptionError
from gantrylab.sim.progress import say
from gantrylab.sim.simulate import MAX_SAMPLES

__all__ = ["compile_loop", "CompiledLoop", "EngineResult"]

_LOOPS: dict[str, CompiledLoop] = {}
_LOCK = threading.RLock()


@dataclass(frozen=True)
class EngineResult:
    """The runs of one :meth:`CompiledLoop.run`.

    Attributes
    ----------
    t : numpy.ndarray
        The output grid (every ``decimate``-th point in ``trajectories``).
    metrics : numpy.ndarray or None
        ``(n, 15)``: the path metrics (:data:`gantrylab.fast.metrics.METRIC_NAMES`), NaN for a failed run.
    trajectories : numpy.ndarray or None
        ``(n, len(t), len(columns))``: the states then the signals.
    columns : tuple of str
    status : numpy.ndarray
        ``(n, 5)`` int: status (1 success), accepted and rejected steps, right-hand-side evaluations, switches.
    """

    t: np.ndarray
    metrics: np.ndarray | None
    trajectories: np.ndarray | None
    columns: tuple
    status: np.ndarray


class CompiledLoop:
    """A plant and a law compiled together (see :func:`compile_loop`).

    Attributes
    ----------
    state_names, param_names, gain_names, signal_names : tuple of str
        The loop's state (the plant's coordinates, their rates, the law's
        states), the plant's parameters, the law's gains and its signals.
    table_gains : tuple of str
        The gains that name each run's row of the tables (:meth:`run`'s ``tables``).
    """

    def __init__(self, module, key: str):
        self.key = key
        self.state_names = module.STATE_NAMES
        self.param_names = module.PARAM_NAMES
        self.gain_names = module.GAIN_NAMES
        self.signal_names = module.SIGNAL_NAMES
        self.plant_states = module.PLANT_STATES
        self.columns = self.state_names + self.signal_names
        self._dims = (module.NY, module.NC, module.NSW, module.NSIG)
        #: The number of constants per lane (the length of one lane's part of ``prep``'s output).
        self.n_constants = module.NC
        self._rows_c = np.array(module.TABLE_ROWS or (-1,), dtype=np.int64)
        from gantrylab.fast.dop853 import FUNCTION_TYPES

        self._fns = tuple(
            _Address(getattr(module, k), FUNCTION_TYPES[k]) for k in ("prep", "init", "rhs", "switches", "signals")
        )
        self.table_gains = tuple(self.gain_names[i - len(self.param_names)] for i in module.TABLE_ROWS)
        from gantrylab.fast.stepper import RHS1_TYPE

        self._rhs1 = _Address(module.rhs1, RHS1_TYPE)

    def __repr__(self) -> str:
        return f"CompiledLoop({self.key}, states {self.state_names})"

    def function(self, name: str):
        """The loop's generated function ``name`` (``prep``, ``init``, ``rhs``, ``rhs1``, ``switches`` or ``signals``).

        It is the object the integrators take as a first-class function (of the type
        :data:`gantrylab.fast.dop853.FUNCTION_TYPES` names); its ``fn`` is the compiled function itself
        (under ``NUMBA_DISABLE_JIT=1``: the plain function, returned as it is).
        """
        names = ("prep", "init", "rhs", "switches", "signals")
        _checks.choice("function", name, (*names, "rhs1"))
        return self._rhs1 if name == "rhs1" else self._fns[names.index(name)]

    def column(self, name: str) -> int:
        """The index of a state or signal in the trajectories."""
        if name not in self.columns:
            raise OptionError(
                f"column {name!r}: not a state or signal of this loop; allowed: {', '.join(self.columns)}"
            )
        return self.columns.index(name)

    def run(
        self,
        P,
        G,
        Y0,
        t_span=(0.0, 10.0),
        *,
        dt: float = 0.01,
        rtol: float = 1e-8,
        atol: float = 1e-10,
        metrics: dict | None = None,
        trajectories: bool = False,
        decimate: int = 1,
        max_steps: int = 1_000_000,
        threads: int | None = None,
        chunk: int = 256,
        tables=None,
    ) -> EngineResult:
        """Integrate a batch of runs.

        Parameters
        ----------
        P, G, Y0 : array_like
            ``(n, len(param_names))`` plant parameters, ``(n, len(gain_names))``
            gains and ``(n, plant_states)`` initial plant states (one row each
            run; a single row is used for every run).
        t_span : (float, float)
            Start and end [s]; the grid is ``t0, t0 + dt, ...`` up to the end.
        dt : float
            Output period [s].
        rtol, atol : float
            DOP853 tolerances.
        metrics : dict, optional
            ``{"x": ..., "x_dot": ..., "theta": ..., "F": ..., "x_ref": ..., "d": ..., "T": ...,
            "delay": ..., "band": ...}``: column names of the path metrics' signals,
            gain names of the path's distance and time scale, and the residual delay
            and settling band; None: no metrics.
        trajectories : bool
            Return the grid trajectories (every ``decimate``-th point).
        max_steps : int
            Largest number of step attempts of a run.
        threads : int, optional
            Threads (default: numba's, at most ``NUMBA_NUM_THREADS``).
        chunk : int
            Runs a thread takes at a time.
        tables : numpy.ndarray, optional
            The tables of the batch, from :func:`gantrylab.fast.tables.table_array`;
            each run's gains :attr:`table_gains` hold its row numbers (default: one
            table without breakpoints, valued 0, row 0).
        """
        P = self._rows("P", P, len(self.param_names))
        G = self._rows("G", G, len(self.gain_names))
        Y0 = self._rows("Y0", Y0, self.plant_states)
        sizes = {a.shape[0] for a in (P, G, Y0)} - {1}
        if len(sizes) > 1:
            raise OptionError(f"P, G and Y0 have {P.shape[0]}, {G.shape[0]} and {Y0.shape[0]} rows; allowed: one "
                              "number of runs (or 1 row, used for every run)")  # fmt: skip
        n = sizes.pop() if sizes else 1
        P, G, Y0 = (np.array(np.broadcast_to(a, (n, a.shape[1])), dtype=np.float64, order="C") for a in (P, G, Y0))
        for name, a, names in (("P", P, self.param_names), ("Y0", Y0, self.state_names)):
            bad = np.argwhere(~np.isfinite(a))
            if bad.size:
                r, c = bad[0]
                raise OptionError(f"{name}[{r}, {c}] ({names[c]}) = {float(a[r, c])!r}; allowed: a finite number")
        bad = np.argwhere(np.isnan(G))
        if bad.size:
            r, c = bad[0]
            raise OptionError(f"G[{r}, {c}] ({self.gain_names[c]}) = nan; allowed: a number (inf for no limit)")
        t0, t1 = _checks.time_span(t_span)
        dt = _checks.positive("dt", dt)
        rtol = _checks.number("rtol", rtol, 0.0, 1.0, low_open=True)
        atol = _checks.positive("atol", atol)
        max_steps = _checks.integer("max_steps", max_steps, 1)
        dec = _checks.integer("decimate", decimate, 1)
        chunk = _checks.integer("chunk", chunk, 1)
        threads = _checks.integer("threads", threads, 1, none=True)
        TG = _checks.output_grid(t0, t1, dt, max_samples=MAX_SAMPLES)  # the output times of gantrylab.simulate
        MC = np.full(7, -1, dtype=np.int64)
        delay = band = 0.0
        if metrics is not None:
            if not isinstance(metrics, dict) or not {"x", "x_dot", "theta", "d", "T"} <= set(metrics):
                raise OptionError("metrics: a dict with the columns x, x_dot, theta (F, x_ref optional) and the "
                                  "gains d and T of the path")  # fmt: skip
            cols = [self.column(metrics[k]) if metrics.get(k) else -1 for k in ("x", "x_dot", "theta", "F", "x_ref")]
            if cols[4] < 0:
                raise OptionError("metrics: x_ref (the column of the reference) is needed")
            for k in ("d", "T"):
                if metrics[k] not in self.gain_names:
                    raise OptionError(
                        f"metrics {k} = {metrics[k]!r}: not a gain; allowed: {', '.join(self.gain_names)}"
                    )
            gi = [self.gain_names.index(metrics[k]) for k in ("d", "T")]
            base = len(self.param_names)
            MC[:] = cols + [base + gi[0], base + gi[1]]
            delay = _checks.nonnegative("delay", metrics.get("delay", 3.0))
            band = _checks.positive("band", metrics.get("band", 0.02))
        Mout = np.zeros((n, 15)) if metrics is not None else np.zeros((1, 15))
        ncol = len(self.columns)
        TR = np.zeros((n, (TG.shape[0] - 1) // dec + 1, ncol)) if trajectories else np.zeros((1, 1, 1))
        ST = np.zeros((n, 5), dtype=np.int64)
        TAB = self._tables(tables, G)
        q = integrator()
        args = (float(rtol), float(atol), int(max_steps), P, G, Y0)
        tail = (TAB, delay, band, MC, bool(trajectories), dec, Mout, TR, ST, *self._dims, self._rows_c, *self._fns)
        import numba

        nthreads = min(threads or numba.get_num_threads(), numba.config.NUMBA_NUM_THREADS)  # as simulate_batch
        if nthreads <= 1 or n <= chunk:
            q(TG, *args, 0, n, *tail)
        else:
            bounds = list(range(0, n, chunk)) + [n]
            with ThreadPoolExecutor(max_workers=nthreads) as pool:
                futures = [pool.submit(q, TG, *args, a, b, *tail) for a, b in zip(bounds[:-1], bounds[1:])]
                for f in futures:
                    f.result()
        return EngineResult(
            t=TG[::dec],
            metrics=Mout if metrics is not None else None,
            trajectories=TR if trajectories else None,
            columns=self.columns,
            status=ST,
        )

    def _tables(self, tables, G):
        """The table array, checked against the table gains' row numbers in ``G``."""
        from gantrylab.fast.tables import table_array

        TAB = table_array(()) if tables is None else np.ascontiguousarray(np.asarray(tables, dtype=float))
        if TAB.ndim != 2 or TAB.shape[0] < 1 or TAB.shape[1] < 2 or TAB.shape[1] % 2:
            raise OptionError(f"tables: shape {TAB.shape}; allowed: an array from gantrylab.fast.tables.table_array")
        width = (TAB.shape[1] - 2) // 2
        counts = TAB[:, 0]
        if not np.all((counts >= 0) & (counts <= width) & (counts == np.floor(counts))):
            raise OptionError("tables: a row's breakpoint count is not an integer in [0, its width]")
        for name in self.table_gains:
            rows = G[:, self.gain_names.index(name)]
            bad = ~((rows >= 0) & (rows < TAB.shape[0]) & (rows == np.floor(rows)))
            if np.any(bad):
                raise OptionError(
                    f"gain {name} = {float(rows[bad][0])!r}: not a row of the tables; allowed: 0 .. {TAB.shape[0] - 1}"
                )
        return TAB

    @staticmethod
    def _rows(name, a, width):
        a = np.asarray(a, dtype=float)
        if a.ndim == 1:
            a = a[None, :]
        if a.ndim != 2 or a.shape[1] != width:
            raise OptionError(f"{name}: shape {a.shape}; allowed: ({width},) or (n, {width})")
        return a


class _Address:
    """A compiled function passed to the integrator by its address, found once (in the thread that compiles).

    numba finds a dispatcher's address under LLVM's lock each time it is passed as a first-class
    function; threads that start the integrator at once would all take that lock.  This object
    gives numba the address it found once (numba's ``__wrapper_address__`` protocol) and its type.
    Under ``NUMBA_DISABLE_JIT`` it is the plain function itself.
    """

    def __new__(cls, fn, sig):
        from numba.core import config

        if config.DISABLE_JIT:
            return fn
        return super().__new__(cls)

    def __init__(self, fn, sig):
        from numba import types
        from numba.experimental.function_type import _get_wrapper_address

        self._numba_type_ = types.FunctionType(sig)
        self._address = _get_wrapper_address(fn, sig)
        self.fn = fn

    def __wrapper_address__(self):
        return self._address


def integrator():
    """The engine's integrator (:func:`gantrylab.fast.dop853.queue`), compiled once for every loop.

    Under ``NUMBA_DISABLE_JIT=1`` it is :func:`gantrylab.fast.dop853.queue` itself,
    run as Python (to measure the coverage of the engine's files).  Otherwise its
    module is loaded from the checked kernel cache (a copy of
    :mod:`gantrylab.fast.dop853`'s source, keyed by the engine's files), so that
    numba caches its machine code there; it is compiled for
    :data:`~gantrylab.fast.dop853.QUEUE_SIGNATURE`, which takes a loop's
    generated functions as first-class functions.
    """
    global _QUEUE
    with _LOCK:
        if _QUEUE is None:
            from pathlib import Path

            import numba

            from gantrylab.fast import dop853

            if numba.config.DISABLE_JIT:  # plain Python (coverage): the package's own module
                _QUEUE = dop853.queue
                return _QUEUE
            from gantrylab.fast.cache import load_module, source_key

            source = Path(dop853.__file__).read_bytes()
            # the integrator's own files (and the cache's sealing): a model or law edit does not recompile it
            own = [f"fast/{n}.py" for n in ("dop853", "metrics", "tables", "vmath", "cache")]
            stem = f"engine_{source_key('integrator', files=own)}"
            fresh = not _cached(stem)
            module = load_module(stem, lambda: source)
            q = module.queue
            if not q.signatures:
                if fresh:
                    say("compiling the general engine's integrator (once for every loop, about 20 s)...")
                q.compile(module.QUEUE_SIGNATURE)
            q.disable_compile()  # one signature for every loop: a mismatch is an error, not a new compile
            _QUEUE = q
        return _QUEUE


_QUEUE = None


def _cached(stem: str) -> bool:
    """Whether the kernel cache holds the generated module ``stem`` (its machine code may still be missing)."""
    from gantrylab.fast.cache import cache_dir

    return (cache_dir() / f"{stem}.py").exists()


def compile_loop(plant_key: str, law_key: str, build: Callable) -> CompiledLoop:
    """The compiled loop of a plant and a law, generated and compiled on first use.

    Parameters
    ----------
    plant_key, law_key : str
        Name the plant (its equations: the configuration or the description's
        structure) and the law's structure (:attr:`LawForm.key`); together with
        gantrylab's source files (:func:`gantrylab.fast.cache.source_key`) they
        key the cache.  ``build`` is not called when the key is cached, so a law
        whose expressions are not gantrylab's (a user's own) must change its key
        whenever its expressions change, or the old compiled loop runs.
    build : callable
        ``build() -> (system, law, title)``; called only when the generated module
        is not in the cache.
    """
    from gantrylab.fast.cache import load_module, source_key

    key = source_key(plant_key, law_key)
    with _LOCK:
        if key in _LOOPS:
            return _LOOPS[key]

        def generate() -> bytes:
            from gantrylab.fast.generate import loop_source

            system, law, title = build()
            if law.key != law_key:
                raise OptionError(f"law key {law_key!r} does not name the law built ({law.key!r})")
            return loop_source(system, law, title)[0].encode("utf-8")

        if not _cached(f"loop_{key}"):
            say(f"compiling the loop {plant_key.split('|')[0]} / {law_key} (first use, a few seconds)...")
        module = load_module(f"loop_{key}", generate)
        loop = CompiledLoop(module, f"{plant_key} / {law_key}")
        _LOOPS[key] = loop
        return loop
