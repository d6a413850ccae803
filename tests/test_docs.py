"""The documentation builds without a warning, and its examples run.

The HTML build runs with warnings as errors (``-W --keep-going``) into a
temporary folder; the doctest builder then runs the pages' ``.. doctest::``
examples from the same parsed pages.  The ``>>>`` examples of the docstrings
need their module's namespace, so they run here with :mod:`doctest`, for
every module the API pages document.
"""

from __future__ import annotations

import doctest
import importlib
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx", reason="the docs extra is not installed (pip install -e '.[docs]')")

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
SRC = ROOT / "src"


def _sphinx(builder: str, out: Path, doctrees: Path) -> subprocess.CompletedProcess:
    env = dict(
        os.environ,
        MPLBACKEND="Agg",
        PYTHONPATH=os.pathsep.join([str(SRC)] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])),
    )
    cmd = [
        sys.executable,
        "-m",
        "sphinx",
        "-b",
        builder,
        "-W",
        "--keep-going",
        "-q",
        "-d",
        str(doctrees),
        str(DOCS),
        str(out),
    ]
    return subprocess.run(cmd, check=False, capture_output=True, text=True, env=env, cwd=ROOT, timeout=900)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("docs")
    html = _sphinx("html", tmp / "html", tmp / "doctrees")
    return tmp, html


def test_html_builds_without_warnings(built):
    tmp, proc = built
    assert proc.returncode == 0, f"sphinx html failed or warned:\n{proc.stderr}\n{proc.stdout}"
    assert proc.stderr.strip() == "", proc.stderr
    for page in (
        "index",
        "getting-started",
        "cli",
        "api/index",
        "api/sim",
        "performance",
        "development",
        "changelog",
        "user-guide/findings",
    ):
        assert (tmp / "html" / f"{page}.html").is_file(), page


def test_cli_page_lists_every_command(built):
    tmp, proc = built
    assert proc.returncode == 0, proc.stderr
    from gantrylab.app.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    text = (tmp / "html" / "cli.html").read_text(encoding="utf-8")
    headings = set(re.findall(r"<h3>([^<]+)<", text))
    assert set(sub.choices) <= headings, sorted(set(sub.choices) - headings)


def test_api_pages_document_every_public_name(built):
    """Every name in the ``__all__`` of a module the API pages show has an entry.

    A re-exported name counts as documented where the object is defined (the
    package pages show their docstring and link to the defining modules).
    """
    tmp, proc = built
    assert proc.returncode == 0, proc.stderr
    from sphinx.util.inventory import InventoryFile

    with open(tmp / "html" / "objects.inv", "rb") as f:
        inv = InventoryFile.load(f, "", lambda base, uri: uri)
    documented = {name for kind, entries in inv.items() if kind.startswith("py:") for name in entries}
    by_last: dict[str, list[str]] = {}
    for name in documented:
        by_last.setdefault(name.rpartition(".")[2], []).append(name)
    missing = []
    for mod in _documented_modules():
        module = importlib.import_module(mod)
        for name in module.__all__:
            if name == "__version__" or f"{mod}.{name}" in documented:
                continue
            obj = getattr(module, name)
            if not any(_resolve(full) is obj for full in by_last.get(name, [])):
                missing.append(f"{mod}.{name}")
    assert not missing, f"public names without an entry in the API reference: {missing}"


def _resolve(full: str):
    modname, _, attr = full.rpartition(".")
    try:
        return getattr(importlib.import_module(modname), attr)
    except (ImportError, AttributeError):
        return None


def test_pages_examples_run(built):
    tmp, proc = built
    assert proc.returncode == 0, proc.stderr
    dt = _sphinx("doctest", tmp / "doctest", tmp / "doctrees")
    report = (
        (tmp / "doctest" / "output.txt").read_text(encoding="utf-8")
        if (tmp / "doctest" / "output.txt").exists()
        else ""
    )
    assert dt.returncode == 0, f"{dt.stderr}\n{report}"
    ran = sum(int(n) for n in re.findall(r"^\s+(\d+) tests$", report, flags=re.MULTILINE))
    assert ran >= 20, report
    assert "getting-started" in report


def _documented_modules() -> list[str]:
    mods = []
    for page in sorted((DOCS / "api").glob("*.rst")):
        mods += re.findall(r"^\.\. automodule:: (\S+)", page.read_text(encoding="utf-8"), flags=re.MULTILINE)
    return mods


@pytest.mark.parametrize("mod", _documented_modules())
def test_docstring_examples_run(mod, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    module = importlib.import_module(mod)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    out = []
    for test in finder.find(module, mod, globs=dict(vars(module))):
        runner.run(test, out=out.append)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, "".join(out)
