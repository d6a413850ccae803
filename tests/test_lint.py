"""The tree passes ruff: ``ruff check`` and ``ruff format --check`` on src, tests, benchmarks and examples.

The rules are in pyproject.toml ([tool.ruff]).  Both tests skip when ruff is not installed
(it comes with the ``test`` extra: ``pip install -e '.[test]'``).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TARGETS = ["src", "tests", "benchmarks", "examples"]


def ruff_command() -> list[str]:
    """The ruff executable: the one beside this Python first, else the one on PATH; skip when there is none."""
    here = Path(sys.executable).with_name("ruff")
    if here.exists():
        return [str(here)]
    found = shutil.which("ruff")
    if found:
        return [found]
    pytest.skip("ruff is not installed (pip install 'ruff>=0.6', or the package's test extra)")


def run_ruff(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*ruff_command(), *args, *TARGETS], cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_ruff_check():
    proc = run_ruff("check", "--no-cache", "--output-format", "concise")
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_ruff_format():
    proc = run_ruff("format", "--check", "--no-cache")
    assert proc.returncode == 0, proc.stdout + proc.stderr
