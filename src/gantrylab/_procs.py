"""Child processes that die with their parent, and the stop of a pool of them.

Every process gantrylab starts goes through here, so that none outlives the
process that started it, also when that one is killed with ``SIGKILL`` (which
runs no clean-up code in the parent):

- a Python worker (a :mod:`concurrent.futures` or :mod:`multiprocessing`
  pool) calls :func:`worker_init` first (the pool's ``initializer``): on Linux
  it asks the kernel for ``SIGKILL`` when the parent exits
  (``prctl(PR_SET_PDEATHSIG)``, through :mod:`ctypes`), elsewhere a daemon
  thread polls the parent's pid; it also ignores ``SIGINT``, so that Ctrl-C
  reaches the parent alone, which then stops the workers
  (:func:`stop_processes`);
- an external program (:func:`subprocess.run`) gets :func:`popen_options`:
  the same parent-death signal, set between ``fork`` and ``exec`` (Linux; other
  systems rely on the program ending when its input pipe closes).

A parent that has died already when the child asks for the signal is caught by
comparing the parent's pid after the request: the child exits at once.

A C extension that catches Ctrl-C itself (CasADi's solvers turn it into a
failed solve) runs inside :func:`ctrl_c_seen`, which tells the caller that the
failure was the user's Ctrl-C, to be raised again as ``KeyboardInterrupt``.
"""

from __future__ import annotations

import contextlib
import functools
import os
import signal
import sys
import threading
import time
from collections.abc import Iterable, Iterator
from typing import Any

__all__ = ["worker_init", "popen_options", "pid_alive", "stop_processes", "ctrl_c_seen", "POLL_S"]

#: Period [s] at which a worker without ``prctl`` checks that its parent is alive.
POLL_S = 0.2
_PR_SET_PDEATHSIG = 1


@functools.cache
def _load_prctl():
    """libc's ``prctl`` (Linux), or ``None``; loaded once, in the process that asks first."""
    if not sys.platform.startswith("linux"):
        return None
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        fn = libc.prctl
    except (OSError, AttributeError):  # pragma: no cover - a libc without prctl
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong]
    fn.restype = ctypes.c_int
    return fn


def _parent_death_signal(parent: int) -> bool:
    """Ask for ``SIGKILL`` when the parent exits; exit now if it has exited already. False without prctl."""
    prctl = _load_prctl()
    if prctl is None or prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) != 0:
        return False
    if os.getppid() != parent:  # the parent died before the request: the kernel will not send it
        os._exit(1)
    return True


def _watch_parent(parent: int, period: float) -> None:
    while True:
        if os.getppid() != parent:
            os._exit(1)
        time.sleep(period)


def worker_init(parent: int, *, poll: bool | None = None) -> None:
    """Make this worker process die with ``parent`` and leave Ctrl-C to it (a pool's ``initializer``).

    Parameters
    ----------
    parent : int
        The pid of the process that starts the pool (``os.getpid()`` there,
        passed as the pool's ``initargs``).
    poll : bool, optional
        Watch the parent with a thread that polls its pid every :data:`POLL_S`
        seconds (default: only where ``prctl`` is unavailable).

    Notes
    -----
    If the parent has exited before this runs, the worker exits at once
    (exit code 1).  With ``prctl`` the kernel kills the worker when the
    *thread* that started it exits: start pools from a thread that outlives
    them (the main thread, or the one that also shuts the pool down).
    """
    with contextlib.suppress(ValueError):  # not the main thread of the worker: keep the default
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    armed = _parent_death_signal(parent)
    if poll or (poll is None and not armed):
        if os.getppid() != parent:
            os._exit(1)
        watch = threading.Thread(target=_watch_parent, args=(parent, POLL_S), name="gantrylab-parent", daemon=True)
        watch.start()


def _exec_child(prctl, parent: int) -> None:  # pragma: no cover - runs in the child, between fork and exec
    if prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0 and os.getppid() != parent:
        os._exit(1)


def popen_options() -> dict[str, Any]:
    """Keyword arguments for :mod:`subprocess` that make the program die with this process.

    On Linux, ``preexec_fn`` sets the parent-death signal (``SIGKILL``) in the
    child before ``exec``; elsewhere an empty dict (the caller feeds the
    program through a pipe, whose end at our exit ends it).
    """
    prctl = _load_prctl()  # loaded here: the child only calls it (no import between fork and exec)
    if prctl is None:
        return {}
    parent = os.getpid()
    return {"preexec_fn": functools.partial(_exec_child, prctl, parent)}


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (a zombie counts as dead; another user's process as alive)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:  # pragma: no cover
        return False
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            stat = fh.read()
        return stat[stat.rindex(")") + 2 :].split()[0] not in ("Z", "X")
    except (OSError, ValueError, IndexError):  # no /proc: os.kill said it exists
        return True


def stop_processes(procs: Iterable, timeout: float = 1.0) -> None:
    """Stop processes now: ``terminate`` (SIGTERM), then ``kill`` those still alive after ``timeout`` s.

    Parameters
    ----------
    procs : iterable of multiprocessing.Process
        The processes (those that have exited already are skipped).
    timeout : float, default 1.0
        Seconds the processes get, together, to exit after SIGTERM.
    """
    procs = [p for p in procs if p.is_alive()]
    for p in procs:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            p.terminate()
    deadline = time.monotonic() + timeout
    for p in procs:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            p.join(max(0.0, deadline - time.monotonic()))
    for p in procs:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            if p.is_alive():
                p.kill()
                p.join(1.0)


@contextlib.contextmanager
def ctrl_c_seen() -> Iterator[list[int]]:
    """Record a Ctrl-C (``SIGINT``) during the block; yields the list the signals are appended to.

    The signal still raises ``KeyboardInterrupt`` wherever Python code runs
    (also inside a C extension that calls back into Python); the list tells
    the caller that an extension which swallowed it was stopped by the user.
    Outside the main thread, or where ``SIGINT`` is ignored (a worker), the
    block runs unchanged and the list stays empty.
    """
    seen: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield seen
        return
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.SIG_IGN or previous is None:
        yield seen
        return

    def handler(signum, frame):
        seen.append(signum)
        if callable(previous):
            previous(signum, frame)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)
    try:
        yield seen
    finally:
        signal.signal(signal.SIGINT, previous)
