"""Every example runs headless and prints what it promises."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).parent.parent / "examples").glob("*.py"))
#: Examples that train a policy: run as a smoke (a few training steps), only with the rl extra installed.
TRAINING = {"rl_train.py": ["--timesteps", "64", "--baselines", ""]}


def test_there_are_examples():
    assert len(EXAMPLES) >= 3


#: The examples that run the compiled engine (gantrylab.fast).
FAST = [p for p in EXAMPLES if "gantrylab.fast" in p.read_text()]


def _runs(path, tmp_path, extra=()):
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run(
        [sys.executable, str(path), str(tmp_path), *extra],
        capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip()


@pytest.mark.parametrize(
    "path", [p for p in EXAMPLES if p not in FAST and p.name not in TRAINING], ids=lambda p: p.name
)
def test_example_runs(path, tmp_path):
    _runs(path, tmp_path)


@pytest.mark.parametrize("path", FAST, ids=lambda p: p.name)
def test_example_with_the_compiled_engine_runs(path, tmp_path, fast_kernels):
    """As test_example_runs, once the session compiled the kernels (not in the example's process)."""
    _runs(path, tmp_path)


@pytest.mark.parametrize("path", [p for p in EXAMPLES if p.name in TRAINING], ids=lambda p: p.name)
def test_training_example_runs_a_smoke(path, tmp_path):
    """A training example with a few steps (the full training is run by hand): skipped without the rl extra."""
    pytest.importorskip("stable_baselines3")
    _runs(path, tmp_path, TRAINING[path.name])
