"""Output-error identification: parameter Jacobians, a seeded synthetic fit, the log reader's refusals."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from gantrylab.errors import ConfigFileError
from gantrylab.io import write_csv
from gantrylab.studies.identification.coverage import coverage_case, run_trial, summarise
from gantrylab.studies.identification.logs import read_log
from gantrylab.studies.identification.metrics import channel_metrics, sway_mode
from gantrylab.studies.identification.plant import plant_for


@pytest.fixture(scope="module")
def paper():
    return plant_for("paper")


def test_parameter_jacobian_matches_central_differences(paper):
    rng = np.random.default_rng(0)
    z, u = rng.normal(size=(4, 3)) * 0.3, rng.normal(size=(1, 3))
    p = paper.values.copy()
    free = np.arange(p.size)
    _, _, _, dp = paper.derivatives(z, u, p, free)
    for j in free:
        hp = 1e-6 * max(abs(p[j]), 1e-3)
        a, b = p.copy(), p.copy()
        a[j] += hp
        b[j] -= hp
        fd = (paper.derivatives(z, u, a, free, jacobians=False) - paper.derivatives(z, u, b, free, jacobians=False)) / (
            2 * hp
        )
        assert np.max(np.abs(fd - dp[:, j])) < 1e-6 * (1 + np.max(np.abs(dp[:, j])))


def test_standard_errors_cover_the_truth_over_seeded_trials(paper):
    # 12 trials of three short logs of the sway's parameters (the angle sensor's noise dithers its
    # quantiser): the estimates within 3 standard errors of the truth (a correct SE misses with
    # probability 0.27 % a parameter: 11 of 12 joint hits fail with probability 0.2 %), and the
    # standard errors match the trials' scatter (the ratio within its chi-square 99.9 % range)
    n = 12
    case = coverage_case(paper, ("l", "b1"), periods=2.0)
    trials = [run_trial(case, seed) for seed in range(n)]
    assert all(t["converged"] for t in trials)
    out = summarise(case.free, case.truth, trials)
    assert out["joint"]["estimate"] >= (n - 1) / n, out["joint"]
    lo, hi = np.sqrt((n - 1) / chi2.ppf([0.9995, 0.0005], n - 1))
    for name, row in out["parameters"].items():
        assert lo < row["se_over_scatter"] < hi, (name, row, lo, hi)
    # the weights are the sensors' error variance (noise and quantisation): the residual variance near 1
    assert all(0.8 < t["residual_variance"] < 1.25 for t in trials)


def _log(path, header, columns):
    write_csv(path, header, columns)
    return path


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ("missing", "column 'x' is missing"),
        ("unit", "column 'x [mm]' has unit 'mm'"),
        ("time", "row 5, column 't'"),
        ("nan", "row 4 (line of the file), column 'theta'"),
    ],
)
def test_malformed_logs_are_refused_naming_column_and_row(tmp_path, paper, change, words):
    t = np.arange(10) * 0.01
    cols = {"t [s]": t, "F [N]": np.zeros(10), "theta [rad]": np.zeros(10), "x [m]": np.zeros(10)}
    if change == "missing":
        del cols["x [m]"]
    if change == "unit":
        cols["x [mm]"] = cols.pop("x [m]")
    if change == "time":
        t[3] = t[2]
    if change == "nan":
        cols["theta [rad]"][2] = np.nan
    path = _log(tmp_path / "log.csv", list(cols), list(cols.values()))
    with pytest.raises(ConfigFileError, match=words.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        read_log(path, paper.input_names, ("theta", "x"), paper.units)


def test_metrics_of_a_known_error_and_a_known_mode():
    h = 0.01
    t = np.arange(3000) * h
    y = np.exp(-0.05 * 3.0 * t) * np.cos(3.0 * np.sqrt(1 - 0.05**2) * t)
    c = y - np.mean(y)  # zero mean: an error of 10 % of the signal is an NRMSE of 0.1
    m = channel_metrics(c, 0.9 * c)
    assert m["fit_percent"] == pytest.approx(90.0, abs=1e-9)
    w, zeta = sway_mode(y, h)
    assert w == pytest.approx(3.0, rel=1e-6) and zeta == pytest.approx(0.05, rel=1e-5)
