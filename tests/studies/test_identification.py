"""Output-error identification: parameter Jacobians, a seeded synthetic fit, the log reader's refusals."""

from __future__ import annotations

import numpy as np
import pytest

from gantrylab.errors import ConfigFileError
from gantrylab.io import write_csv
from gantrylab.sim.sensors import Sensor
from gantrylab.studies.identification.design import multisine
from gantrylab.studies.identification.fit import fit
from gantrylab.studies.identification.logs import read_log
from gantrylab.studies.identification.metrics import channel_metrics, sway_mode
from gantrylab.studies.identification.plant import plant_for
from gantrylab.studies.identification.synth import synthesise, true_response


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


def test_fit_recovers_a_known_crane_within_its_standard_errors(paper):
    rate, T = 50.0, 6.0
    inputs = [np.reshape(multisine(T, rate, band, 1.0, lines=8)[1], (-1, 1)) for band in ((0.3, 3.0), (0.2, 2.0))]
    t = np.arange(inputs[0].shape[0]) / rate
    truth = true_response(paper, {}, inputs, [np.zeros(4)] * 2, 1 / rate, substeps=2)
    sensors = {"x": Sensor(noise=2e-4, counts=1e4, rounding="round"), "theta": Sensor(noise=2e-3, counts=2e3)}
    exps = synthesise(paper, truth, inputs, t, ("theta", "x"), sensors, seed=7)
    res = fit(paper, exps, ("l", "b2"), start={"l": 0.22, "b2": 0.6})
    assert res.converged
    z = (res.estimates - np.array([0.2, 0.5])) / res.standard_errors
    assert np.all(np.abs(z) < 4), z
    # the weights are the sensors' error variance (noise and quantisation): the residual variance near 1
    assert 0.8 < res.residual_variance < 1.25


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
