"""Output folders: the commands' defaults do not nest, reproduce owns only its own folder, and an
``--out`` that cannot be made (a read-only parent, a dangling symbolic link, a file) is one line.

The reproduce runs here are real runs of the pipeline with one tiny stage in place of the paper's
(:data:`gantrylab.app.report.stages.STAGES`): the folder logic is the same, the cost a second.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from gantrylab.app import cli
from gantrylab.app.report import pipeline
from gantrylab.app.report.stages import Stage
from gantrylab.errors import OutputError
from gantrylab.io import write_text

ROOT = Path(__file__).resolve().parents[2]


def tiny_stage(ctx, deps):
    """A stage that writes one file into its sub-folder, as every stage does."""
    return {"files": [str(write_text(ctx.root / "tiny" / "tiny.txt", "tiny\n"))]}


TINY = (Stage("tiny", "tiny", tiny_stage),)


@pytest.fixture
def tiny_reproduce(monkeypatch):
    """``gantrylab reproduce`` runs the tiny stage instead of the paper's, in one process."""
    monkeypatch.setattr(pipeline, "STAGES", TINY)


def reproduce(capsys, *args: str) -> tuple[int, str]:
    """``gantrylab reproduce --workers 1 ARGS`` in this process: (exit code, stderr)."""
    code = cli.main(["reproduce", "--quiet", "--workers", "1", *args])
    return code, capsys.readouterr().err


def default_outs() -> dict[str, str]:
    """Every command's default ``--out``, by command, from the parser itself."""
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    outs = {}
    for name, p in sub.choices.items():
        default = next((a.default for a in p._actions if a.dest == "out"), None)
        if default:
            outs[name] = default
    return outs


def tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# ------------------------------------------------------------------ default folders
def test_default_output_folders_do_not_nest():
    outs = default_outs()
    assert outs["reproduce"] == "out/report"
    assert {"derive", "simulate", "modes", "reproduce", "sweep", "compare"} <= set(outs)
    for a, pa in outs.items():
        for b, pb in outs.items():
            if a != b:
                assert not Path(pb).is_relative_to(Path(pa)), f"{b}'s default {pb!r} is inside {a}'s {pa!r}"


def test_make_reproduce_writes_the_commands_default_folder():
    make = (ROOT / "Makefile").read_text(encoding="utf-8")
    out = re.search(r"^OUT\s*\?=\s*(\S+)\s*$", make, re.M)
    assert out and out[1] == default_outs()["reproduce"]
    assert "reproduce --out $(OUT)" in make


def test_make_reproduce_after_every_other_command_loses_nothing(tiny_reproduce, tmp_path, monkeypatch, capsys):
    """Every other command's default folder, written first, is intact after reproduce with its default."""
    monkeypatch.chdir(tmp_path)
    outs = default_outs()
    for name, out in outs.items():
        if name != "reproduce":
            write_text(Path(out) / f"{name}.csv", f"written by {name}\n")
    before = tree(tmp_path / "out")
    code, err = reproduce(capsys)
    assert code == 0, err
    after = tree(tmp_path / "out")
    assert {k: v for k, v in after.items() if k in before} == before
    assert (tmp_path / outs["reproduce"] / "report.html").is_file()
    # and again: the report's folder is reproduce's own, the others still intact
    code, err = reproduce(capsys)
    assert code == 0, err
    assert {k: v for k, v in tree(tmp_path / "out").items() if k in before} == before


# ------------------------------------------------------------------ reproduce owns only its folder
def test_reproduce_refuses_a_folder_another_command_wrote_into(tiny_reproduce, tmp_path, capsys):
    out = tmp_path / "report"
    assert reproduce(capsys, "--out", str(out))[0] == 0
    assert reproduce(capsys, "--out", str(out))[0] == 0  # its own folder: replaced
    # another command writes into it (as simulate --out REPORT/simulate would)
    write_text(out / "simulate" / "free.csv", "another command's run\n")
    write_text(out / "simulate" / "free.json", "{}\n")
    before = tree(out)
    code, err = reproduce(capsys, "--out", str(out))
    assert code == 2 and err.count("\n") == 1, err
    assert f"--out '{out}' holds 'simulate', which gantrylab reproduce did not write; refusing" in err
    assert tree(out) == before
    assert not list(tmp_path.glob(".report.*"))
    owned = json.loads((out / pipeline.MARKER).read_text())["entries"]  # what the marker lists
    assert "report.html" in owned and "tiny/tiny.txt" in owned and "simulate" not in owned


def test_reproduce_refuses_a_folder_it_did_not_write(tiny_reproduce, tmp_path, capsys):
    out = tmp_path / "mine"
    write_text(out / "notes.txt", "keep\n")
    code, err = reproduce(capsys, "--out", str(out))
    assert code == 2 and err.count("\n") == 1 and "was not written by gantrylab reproduce" in err, err
    assert (out / "notes.txt").read_text() == "keep\n"


def test_a_marker_without_its_list_owns_what_summary_lists(tiny_reproduce, tmp_path):
    """A report whose marker holds no list (an earlier version's) is known by its summary.json."""
    out = tmp_path / "report"
    write_text(out / "summary.json", json.dumps({"files": ["report.html", "free/free.csv"]}))
    write_text(out / "report.html", "old")
    write_text(out / "free" / "free.csv", "old")
    write_text(out / pipeline.MARKER, "written by gantrylab reproduce\n")
    assert pipeline.foreign_entries(out) == []
    write_text(out / "simulate" / "free.csv", "another command's")
    write_text(out / "notes.txt", "the user's")
    assert pipeline.foreign_entries(out) == ["notes.txt", "simulate"]


def test_a_marker_that_lists_nothing_is_refused(tiny_reproduce, tmp_path, capsys):
    out = tmp_path / "report"
    write_text(out / pipeline.MARKER, "x")
    write_text(out / "report.html", "is it reproduce's?")
    code, err = reproduce(capsys, "--out", str(out))
    assert code == 2 and err.count("\n") == 1 and "file does not say what gantrylab reproduce wrote" in err, err
    assert (out / "report.html").read_text() == "is it reproduce's?"


def test_a_file_written_during_the_run_stops_the_swap(tmp_path, monkeypatch):
    """Something another process writes into --out while reproduce runs is not deleted."""
    out = tmp_path / "report"

    def intruder(ctx, deps):
        write_text(out / "late.txt", "written meanwhile\n")
        return tiny_stage(ctx, deps)

    params = pipeline.CraneParams.preset("paper")
    pipeline.run_reproduce(params, out, quiet=True, workers=1, stages=TINY)  # the previous report
    with pytest.raises(OutputError, match=r"holds 'late.txt', which .* this run's report is in '.*report\.new'$"):
        pipeline.run_reproduce(params, out, quiet=True, workers=1, stages=(Stage("tiny", "tiny", intruder),))
    assert (out / "late.txt").read_text() == "written meanwhile\n"
    assert (tmp_path / "report.new" / "report.html").is_file()


# ------------------------------------------------------------------ --out that cannot be made
@pytest.fixture
def read_only(tmp_path):
    """A folder nobody may create anything in: mode 0555, or immutable (chattr +i) for root."""
    ro = tmp_path / "ro"
    ro.mkdir()
    if os.geteuid() != 0:
        ro.chmod(0o555)
        yield ro
        ro.chmod(0o755)
        return
    chattr = shutil.which("chattr")
    if chattr is None or subprocess.run([chattr, "+i", str(ro)], capture_output=True).returncode != 0:
        pytest.skip("running as root on a file system without chattr +i: no folder is read-only to root")
    try:
        yield ro
    finally:
        subprocess.run([chattr, "-i", str(ro)], check=True)


def test_reproduce_out_under_a_read_only_folder(tiny_reproduce, read_only, capsys):
    code, err = reproduce(capsys, "--out", str(read_only / "sub"))
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert f"cannot write in --out '{read_only / 'sub'}'" in err and f"'{read_only}' is not writable" in err


def test_another_command_out_under_a_read_only_folder(read_only, capsys):
    code = cli.main(["simulate", "free", "--t-end", "0.05", "--out", str(read_only / "sub")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert f"'{read_only}' is not writable" in err


@pytest.mark.parametrize(
    "argv", [["reproduce", "--workers", "1", "--quiet"], ["simulate", "free", "--t-end", "0.05"]], ids=lambda a: a[0]
)
def test_dangling_symlink_out_is_named_as_such(argv, tiny_reproduce, tmp_path, capsys):
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "gone")
    code = cli.main([*argv, "--out", str(link)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "is a dangling symbolic link" in err and f"to '{tmp_path / 'gone'}'" in err
    assert "File exists" not in err
    assert link.is_symlink() and not (tmp_path / "gone").exists()


def test_make_folder_names_what_is_in_the_way(tmp_path):
    from gantrylab.io import make_folder

    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match=r"^cannot write in --out '.*/file/sub': '.*/file' is a file, not a folder$"):
        make_folder(tmp_path / "file" / "sub")
    (tmp_path / "link").symlink_to("nowhere")
    with pytest.raises(OutputError, match=r"'.*/link' is a dangling symbolic link \(to 'nowhere'"):
        make_folder(tmp_path / "link" / "a" / "b", option=None)
    assert make_folder(tmp_path / "a" / "b").is_dir()


def test_check_folder_names_the_folder_once(tmp_path):
    from gantrylab.io import check_folder

    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match=r"^cannot write in --out '[^']*/file': it is a file, not a folder$"):
        check_folder(tmp_path / "file")


# ------------------------------------------------------------------ stale build folders
def dead_pid() -> int:
    """The pid of a process that has exited (and was reaped)."""
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def test_the_next_run_removes_a_killed_runs_partial_folder(tiny_reproduce, tmp_path, capsys):
    out = tmp_path / "report"
    stale = tmp_path / f".report.partial-{dead_pid()}"
    write_text(stale / "free" / "free.csv", "half a run\n")
    live = tmp_path / f".report.partial-{os.getppid()}"  # a live process's build: left alone
    write_text(live / "x.txt", "building\n")
    other = tmp_path / f".other.partial-{dead_pid()}"  # the build of another folder: not this run's business
    other.mkdir()
    assert reproduce(capsys, "--out", str(out))[0] == 0
    assert not stale.exists()
    assert (live / "x.txt").exists() and other.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([out.name, live.name, other.name])


def test_a_previous_report_moved_aside_by_a_killed_swap_is_put_back(tmp_path):
    from gantrylab.io import remove_stale_builds

    out = tmp_path / "report"
    old = tmp_path / f".report.old-{dead_pid()}"
    write_text(old / "report.html", "the previous report")
    assert remove_stale_builds(out) == []
    assert (out / "report.html").read_text() == "the previous report" and not old.exists()
    again = tmp_path / f".report.old-{dead_pid()}"
    write_text(again / "report.html", "older")
    assert remove_stale_builds(out) == [again]
    assert (out / "report.html").read_text() == "the previous report"
