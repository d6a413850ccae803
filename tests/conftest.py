"""Session fixtures the tests share: the paper's crane and its models, and the expensive shared runs.

The shared runs (:mod:`shared_runs`: the compiled kernels of gantrylab.fast, a full reproduce at
the paper's parameters, whose comparison stage the tests of ``compare`` read, and the stages of a
reproduce at another rope length) start in processes of their own when the tests start, for the tests selected,
and the modules that wait for one run after the others, so that the runs compute while the
other tests do.
"""

import atexit
import contextlib
import os
import shutil
import sys
import tempfile

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


def _session_bytecode() -> None:
    """Where bytecode is not written (``PYTHONDONTWRITEBYTECODE``) and no pycache prefix is set, every
    Python process the session starts (test workers, shared runs, commands, examples, Sphinx) would
    compile each module it imports from source again: several seconds of CPU per process.  The session
    then writes the bytecode to a temporary folder of its own (``PYTHONPYCACHEPREFIX``, inherited by its
    processes, removed at the end), so each module compiles once per session and nothing is written
    beside the sources; the modules and what they compute are the same."""
    if not sys.flags.dont_write_bytecode or os.environ.get("PYTHONPYCACHEPREFIX"):
        return
    folder = tempfile.mkdtemp(prefix="gantrylab-tests-pycache-")
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
    os.environ["PYTHONPYCACHEPREFIX"] = folder
    sys.pycache_prefix, sys.dont_write_bytecode = folder, False


_session_bytecode()

from hypothesis import settings  # noqa: E402

import shared_runs  # noqa: E402  (tests/ is on the path: pyproject's pythonpath)

settings.register_profile("ci", derandomize=True, max_examples=200, deadline=None)
settings.load_profile("ci")


@pytest.fixture(scope="session")
def paper():
    from gantrylab import CraneParams

    return CraneParams.preset("paper")


@pytest.fixture(scope="session")
def free_model(paper):
    from gantrylab import crane_model

    return crane_model(paper, "free")


@pytest.fixture(scope="session")
def forced_model(paper):
    from gantrylab import crane_model

    return crane_model(paper, "forced")


# ------------------------------------------------------------------ the shared runs
def _runs_of(item) -> set[str]:
    """The shared runs a test waits for."""
    return {run for name in item.fixturenames for run in shared_runs.FIXTURES.get(name, ())}


def pytest_collection_modifyitems(session, config, items):
    """Run the modules with no test that waits for a shared run first, then the others, those that wait for
    the quicker runs (:data:`shared_runs.RUNS`) first; within a module the order stays."""
    rank = {name: k + 1 for k, name in enumerate(shared_runs.RUNS)}
    late: dict = {}
    for item in items:
        late[item.path] = max([late.get(item.path, 0), *(rank[r] for r in _runs_of(item))])
    items.sort(key=lambda item: late[item.path])  # stable


class SharedRuns:
    """The shared runs of this session, by name; a run the selection did not foresee starts when asked for.

    With pytest-xdist, the test processes share one folder per run: the first to ask starts the run's
    process (under a lock), the others wait for the value it writes, so each run is computed once.
    """

    def __init__(self, tmp_path_factory, worker: str | None):
        base = tmp_path_factory.getbasetemp()
        self._root = (base.parent if worker else base) / "shared_runs"
        self._root.mkdir(parents=True, exist_ok=True)
        self.jobs: dict[str, shared_runs.Job | shared_runs.Attached] = {}

    def start(self, name: str) -> None:
        if name in self.jobs:
            return
        import fcntl

        folder = self._root / name
        with open(self._root / f"{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if folder.exists():
                self.jobs[name] = shared_runs.Attached(name, folder)
            else:
                folder.mkdir()
                self.jobs[name] = shared_runs.Job(name, folder)

    def result(self, name: str):
        self.start(name)
        return self.jobs[name].result()

    def stop(self, wait: bool) -> None:
        """End the runs this process started; with ``wait``, let them finish first (another process may need them)."""
        for job in self.jobs.values():
            if wait and isinstance(job, shared_runs.Job):
                with contextlib.suppress(RuntimeError):
                    job.result()
            job.stop()


# ------------------------------------------------------------------ a hung test, and CPU accounting
#: Longest a test's call may take [s] (a setup that waits for a shared run is bounded by the run's
#: own timeout).  Beyond it the test process writes every thread's stack to the run's stderr and
#: exits, so that a hang costs one test, not the run (faulthandler's watchdog is a native thread:
#: no Python thread, and compare still forks its workers).
TEST_TIMEOUT = float(os.environ.get("GANTRYLAB_TEST_TIMEOUT", "900"))
#: ``GANTRYLAB_TEST_CPU=FILE``: each test's CPU seconds (setup, call and teardown; its own process
#: and the subprocesses it waited for) are appended to FILE as tab-separated lines
#: ``nodeid  cpu_s  wall_s``, to find the tests that weigh on the suite's time.
_CPU_LOG = os.environ.get("GANTRYLAB_TEST_CPU")


def _cpu() -> float:
    import resource

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _stderr_fd(config) -> int:
    """The stderr pytest kept before capturing (its faulthandler plugin's copy), else fd 2."""
    try:
        from _pytest.faulthandler import fault_handler_stderr_fd_key

        return config.stash[fault_handler_stderr_fd_key]
    except (ImportError, KeyError):
        return 2


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    import faulthandler

    faulthandler.dump_traceback_later(TEST_TIMEOUT, exit=True, file=_stderr_fd(item.config))
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()


if _CPU_LOG:

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(item, nextitem):
        import time

        c0, t0 = _cpu(), time.perf_counter()
        yield
        with open(_CPU_LOG, "a") as f:
            f.write(f"{item.nodeid}\t{_cpu() - c0:.3f}\t{time.perf_counter() - t0:.3f}\n")


_INTERRUPTED = []


def pytest_keyboard_interrupt(excinfo):
    """Ctrl-C: the shared runs are stopped at once, not waited for."""
    _INTERRUPTED.append(True)


@pytest.fixture(scope="session", autouse=True)
def _shared_runs(request, tmp_path_factory):
    """Start, before the first test, the shared runs the selected tests need."""
    runs = SharedRuns(tmp_path_factory, os.environ.get("PYTEST_XDIST_WORKER"))
    for name in sorted(set().union(*map(_runs_of, request.session.items))):
        runs.start(name)
    yield runs
    runs.stop(wait=bool(os.environ.get("PYTEST_XDIST_WORKER")) and not _INTERRUPTED)


@pytest.fixture(scope="session")
def fast_kernels(_shared_runs):
    """gantrylab.fast's kernels, compiled once for the session (one process per configuration).

    Every test that runs the compiled engine (itself or in a process it starts) asks for this
    fixture, so that no test and no second process compiles a kernel.  Returns the kernel modules
    by configuration, loaded from the kernel cache.
    """
    pytest.importorskip("numba")
    for name in shared_runs.FIXTURES["fast_kernels"]:
        _shared_runs.result(name)
    from gantrylab.fast import load_kernels

    return {config: load_kernels(config) for config in ("forced", "full")}


@pytest.fixture(scope="session")
def reproduce_paper(_shared_runs):
    """One full ``gantrylab reproduce`` at the paper's parameters: (params, out, summary, text, progress lines)."""
    return _shared_runs.result("reproduce_paper")


@pytest.fixture(scope="session")
def reproduce_short_rope(_shared_runs):
    """``gantrylab reproduce --set l=0.3`` with the stages whose numbers depend on the rope length."""
    return _shared_runs.result("reproduce_short_rope")


@pytest.fixture(scope="session")
def compare_run(_shared_runs):
    """The comparison of the paper's reproduce (its "beyond the paper" stage): every controller on the 0.5 m move,
    both cranes, nominal and rope +-20 %, written with figures: (out folder, summary)."""
    _, out, summary, _, _ = _shared_runs.result("reproduce_paper")
    return out / "compare", summary["stages"]["beyond the paper"]
