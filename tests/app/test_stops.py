"""Clean stops: workers die with the process that started them (also on SIGKILL), Ctrl-C stops any
command at once with one line and exit code 130, a killed run's temporary folder goes with the next run.

The tests that kill ``gantrylab reproduce`` run the real command in a process of its own (a new
session, so that every process it starts can be found in /proc by its session id) only until its
workers compute, then stop it.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import gantrylab
from gantrylab.app import cli
from gantrylab.app.report import pipeline
from gantrylab.app.report.stages import Stage
from gantrylab.io import write_text

SRC = str(Path(gantrylab.__file__).resolve().parents[1])
LINUX = sys.platform.startswith("linux")
needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")


# ------------------------------------------------------------------ processes, from /proc
def _stat(pid: int) -> list[str] | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rindex(")") + 2 :].split()  # from field 3 (state) on


def session(sid: int) -> list[int]:
    """The live processes (zombies excluded) of session ``sid``."""
    found = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            f = _stat(int(d))
            if f and int(f[3]) == sid and f[0] not in ("Z", "X"):
                found.append(int(d))
    return sorted(found)


def cpu_seconds(pid: int) -> float:
    f = _stat(pid)
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK") if f else 0.0


def wait_for(condition, timeout: float, period: float = 0.05) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(period)
    return condition()


def _default_sigint() -> None:  # pragma: no cover - runs in the child, between fork and exec
    # a suite started as a background job (``make test &``) ignores SIGINT, and a child inherits that
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def sigint_default():
    """The process takes Ctrl-C as Python does by default, however the suite was started."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


class Run:
    """``python -m gantrylab ARGS`` in a new session, its output in files (a pipe would be held open by
    an orphaned worker)."""

    def __init__(self, folder: Path, *args: str):
        self.err_path = folder / "stderr.txt"
        env = dict(os.environ, PYTHONPATH=SRC, MPLBACKEND="Agg")
        with open(folder / "stdout.txt", "wb") as out, open(self.err_path, "wb") as err:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "gantrylab", *args],
                env=env,
                stdout=out,
                stderr=err,
                start_new_session=True,
                preexec_fn=_default_sigint,
            )
        self.sid = self.proc.pid

    @property
    def err(self) -> str:
        return self.err_path.read_text()

    def workers_computing(self, n: int = 2, cpu: float = 0.2, timeout: float = 120.0) -> list[int]:
        """Wait until ``n`` workers (the command's own children; a stage may start processes of its own
        under them) exist and have computed ``cpu`` s each; return the workers."""

        def workers():
            return [p for p in session(self.sid) if p != self.sid and (_stat(p) or ["", "0"])[1] == str(self.sid)]

        def ready():
            found = workers()
            return len(found) >= n and all(cpu_seconds(p) >= cpu for p in found)

        assert wait_for(lambda: ready() or self.proc.poll() is not None, timeout), "no workers started"
        assert self.proc.poll() is None, self.err
        return workers()

    def close(self) -> None:
        with_pg = session(self.sid)
        if with_pg:
            os.killpg(self.sid, signal.SIGKILL)
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()


@pytest.fixture
def run(tmp_path):
    """Start a command (``run(*args)``); whatever it left running is killed after the test."""
    runs = []

    def start(*args: str) -> Run:
        runs.append(Run(tmp_path, *args))
        return runs[-1]

    yield start
    for r in runs:
        r.close()


def tiny_stage(ctx, deps):
    return {"files": [str(write_text(ctx.root / "tiny" / "tiny.txt", "tiny\n"))]}


def previous_report(out: Path) -> dict[str, bytes]:
    """A report made by reproduce (one tiny stage) in ``out``: its files and their bytes."""
    summary, _ = pipeline.run_reproduce(
        pipeline.CraneParams.preset("paper"), out, quiet=True, workers=1, stages=(Stage("tiny", "tiny", tiny_stage),)
    )
    assert summary["exit_code"] == 0
    return tree(out)


def tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# ------------------------------------------------------------------ SIGKILL of reproduce
@needs_proc
def test_sigkill_of_reproduce_leaves_no_process_and_the_previous_report(run, tmp_path):
    out = tmp_path / "report"
    before = previous_report(out)
    r = run("reproduce", "--out", str(out))
    workers = r.workers_computing()
    assert len(workers) == 2
    os.kill(r.proc.pid, signal.SIGKILL)  # the parent only
    r.proc.wait()
    t0 = time.monotonic()
    gone = wait_for(lambda: not session(r.sid), 3.0)
    assert gone, f"alive {time.monotonic() - t0:.1f} s after SIGKILL: {session(r.sid)}"
    assert tree(out) == before
    partial = tmp_path / f".report.partial-{r.proc.pid}"
    assert partial.is_dir()  # what the killed run was building
    # the next run removes it
    previous_report(out)
    assert not partial.exists() and not list(tmp_path.glob(".report.*"))


# ------------------------------------------------------------------ Ctrl-C
@needs_proc
@pytest.mark.parametrize("to", ["parent", "group"])
def test_ctrl_c_stops_reproduce_and_its_workers_within_2_s(to, run, tmp_path):
    """SIGINT to the command alone, or to its whole process group as a terminal's Ctrl-C does."""
    out = tmp_path / "report"
    before = previous_report(out)
    r = run("reproduce", "--out", str(out))
    r.workers_computing()
    t0 = time.monotonic()
    if to == "parent":
        os.kill(r.proc.pid, signal.SIGINT)
    else:
        os.killpg(r.sid, signal.SIGINT)
    r.proc.wait(timeout=30)
    seconds = time.monotonic() - t0
    assert r.proc.returncode == 130, r.err
    assert seconds < 2.0, f"{seconds:.2f} s to stop"
    assert session(r.sid) == []  # the workers stopped with it
    lines = r.err.splitlines()
    assert lines[-1] == f"gantrylab reproduce: interrupted; nothing was replaced, {str(out)!r} is as it was"
    assert all(line.startswith(("reproduce: ", "[")) for line in lines[:-1]), lines  # progress lines before it
    assert tree(out) == before
    assert not list(tmp_path.glob(".report.*"))


@needs_proc
def test_ctrl_c_stops_reproduce_in_one_process_within_2_s(run, tmp_path):
    """With --workers 1 the stages run in the command's own process: Ctrl-C stops the stage there."""
    out = tmp_path / "report"
    r = run("reproduce", "--workers", "1", "--out", str(out))
    assert wait_for(lambda: r.err.startswith("reproduce: ") or r.proc.poll() is not None, 120.0)
    cpu = cpu_seconds(r.proc.pid)
    assert wait_for(lambda: cpu_seconds(r.proc.pid) >= cpu + 0.5 or r.proc.poll() is not None, 60.0)  # in a stage
    t0 = time.monotonic()
    os.kill(r.proc.pid, signal.SIGINT)
    r.proc.wait(timeout=30)
    assert time.monotonic() - t0 < 2.0
    assert r.proc.returncode == 130, r.err
    assert r.err.splitlines()[-1].startswith("gantrylab reproduce: interrupted; nothing was replaced")
    assert "Traceback" not in r.err
    assert not out.exists() and list(tmp_path.glob(".report.*")) == []


@needs_proc
def test_ctrl_c_while_the_command_starts_is_one_line(run, tmp_path):
    r = run("derive", "--out", str(tmp_path / "derive"))
    assert wait_for(lambda: cpu_seconds(r.proc.pid) >= 0.3 or r.proc.poll() is not None, 60.0)
    os.kill(r.proc.pid, signal.SIGINT)
    r.proc.wait(timeout=30)
    assert r.proc.returncode == 130, r.err
    assert r.err.count("\n") == 1 and "interrupted" in r.err, r.err


def _argv(name: str) -> list[str]:
    positional = {
        "simulate": ["free"],
        "sweep": ["spec.toml"],
        "animate": ["run.csv"],
        "fit": ["log.csv", "--free", "M"],
    }
    return [name, *positional.get(name, [])]


@pytest.mark.parametrize("name", [c.name for c in cli.COMMANDS])
def test_ctrl_c_of_every_command_is_one_line_and_exit_130(name, monkeypatch, capsys, tmp_path):
    def stopped(args):
        raise KeyboardInterrupt

    commands = tuple(dataclasses.replace(c, run=stopped) if c.name == name else c for c in cli.COMMANDS)
    monkeypatch.setattr(cli, "COMMANDS", commands)
    try:
        code = cli.main([*_argv(name), "--out", str(tmp_path / "out")])
    except KeyboardInterrupt:  # (pytest would take it as the user's and stop the session)
        pytest.fail("KeyboardInterrupt came out of the command line")
    out, err = capsys.readouterr()
    assert code == 130 and out == ""
    assert err.count("\n") == 1 and err.startswith(f"gantrylab {name}: interrupted"), err


def test_ctrl_c_in_a_casadi_solve_is_a_keyboard_interrupt(forced_model, monkeypatch, capsys, sigint_default):
    """CasADi turns Ctrl-C into a failed solve (and a warning line): it must stop the command instead."""
    casadi = pytest.importorskip("casadi")
    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals reach the main thread only")
    from gantrylab.control.optimal import time_optimal_move

    solve = casadi.Opti.solve

    def ctrl_c_at_the_first_iteration(self):
        self.callback(lambda i: os.kill(os.getpid(), signal.SIGINT))
        return solve(self)

    monkeypatch.setattr(casadi.Opti, "solve", ctrl_c_at_the_first_iteration)
    with pytest.raises(KeyboardInterrupt):
        time_optimal_move(forced_model, 0.2, N=10, substeps=1)
    assert capsys.readouterr().err == ""


# ------------------------------------------------------------------ the mechanism
#: A thread forks a program with popen_options and ends; the program's exit status, once it died.
_THREAD_PARENT = """
import signal, subprocess, sys, threading, time
from gantrylab._procs import popen_options
started = []
t = threading.Thread(target=lambda: started.append(subprocess.Popen(["sleep", "60"], **popen_options())))
t.start()
t.join()
proc = started[0]
deadline = time.monotonic() + 3.0
while proc.poll() is None and time.monotonic() < deadline:
    time.sleep(0.02)
print(proc.returncode)
"""


@pytest.mark.skipif(not LINUX, reason="the parent-death signal is Linux's")
def test_a_program_dies_with_the_thread_that_started_it():
    """popen_options: the kernel kills the program when the thread that forked it ends (as when the
    process is killed); a thread stands in for a killed parent.  It runs in a fresh interpreter: a
    fork from a thread takes logging's lock (an at-fork handler), which the Ctrl-C tests above may
    have left held by the main thread (an interrupt between its acquire and its try)."""
    proc = subprocess.run([sys.executable, "-c", _THREAD_PARENT], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() != "None", "the program outlived its parent thread"
    assert int(proc.stdout) == -signal.SIGKILL


def _orphaned_worker(pipe, poll_only: bool):
    """In a child: start a worker with worker_init, send its pid, then wait to be killed."""
    import multiprocessing

    from gantrylab import _procs

    if poll_only:
        _procs._load_prctl = lambda: None
    ctx = multiprocessing.get_context("fork")
    w = ctx.Process(target=_sleep_in_worker, args=(os.getpid(), poll_only))
    w.start()
    pipe.send(w.pid)
    time.sleep(60)


def _sleep_in_worker(parent: int, poll_only: bool):
    from gantrylab import _procs

    if poll_only:
        _procs._load_prctl = lambda: None
    _procs.worker_init(parent)
    time.sleep(60)


@needs_proc
@pytest.mark.parametrize("poll_only", [False, True], ids=["prctl", "polling"])
def test_a_worker_dies_with_its_killed_parent(poll_only):
    import multiprocessing

    from gantrylab._procs import POLL_S, pid_alive

    if not poll_only and not LINUX:
        pytest.skip("prctl is Linux's")
    ctx = multiprocessing.get_context("fork")
    ours, theirs = ctx.Pipe()
    parent = ctx.Process(target=_orphaned_worker, args=(theirs, poll_only))
    parent.start()
    try:
        assert ours.poll(30), "no worker started"
        worker = ours.recv()
        time.sleep(0.2)  # the worker has run worker_init
        assert pid_alive(worker)
        os.kill(parent.pid, signal.SIGKILL)
        parent.join()
        assert wait_for(lambda: not pid_alive(worker), 1.0 + 5 * POLL_S), "the worker outlived its parent"
    finally:
        parent.kill()
        parent.join()


def test_a_worker_whose_parent_is_gone_already_exits_at_once():
    import multiprocessing

    from gantrylab._procs import worker_init

    ctx = multiprocessing.get_context("fork")
    proc = subprocess.Popen(["true"])
    proc.wait()  # a pid nobody has
    w = ctx.Process(target=worker_init, args=(proc.pid,))
    w.start()
    w.join(10)
    assert w.exitcode == 1


def test_a_local_dask_cluster_is_closed_after_an_error_but_not_after_ctrl_c():
    """The sweep's local cluster runs its chunks on threads of this process: a graceful close after
    Ctrl-C would wait for them (tests/studies/test_sweep_executors.py stops a real one)."""
    from gantrylab.studies.sweep.execute import _close_local_cluster

    closed = []
    cluster = type("Cluster", (), {"close": lambda self: closed.append(True)})()
    _close_local_cluster(cluster, None)
    _close_local_cluster(cluster, ValueError)
    assert closed == [True, True]
    _close_local_cluster(cluster, KeyboardInterrupt)
    assert closed == [True, True]
