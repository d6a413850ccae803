"""``gantrylab fit`` refuses a malformed log with one line and exit 2."""

from __future__ import annotations

import numpy as np

from gantrylab.app.cli import main
from gantrylab.io import write_csv


def test_fit_refuses_a_log_without_a_column(tmp_path, capsys):
    t = np.arange(20) * 0.01
    path = write_csv(tmp_path / "log.csv", ["t [s]", "F [N]", "theta [rad]"], [t, 0 * t, 0 * t])
    code = main(
        ["fit", str(path), "--preset", "paper", "--free", "l", "--measure", "theta,x", "--out", str(tmp_path / "o")]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "column 'x' is missing" in err[0]
