"""``gantrylab fit``: a malformed log is refused; its sensors' options weigh the channels; its
``fitted.toml`` is a parameter file another command reads (the paper's crane and a member)."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest

from gantrylab.app.cli import main
from gantrylab.io import write_csv
from gantrylab.sim.sensors import Sensor
from gantrylab.studies.identification.design import multisine
from gantrylab.studies.identification.plant import plant_for
from gantrylab.studies.identification.synth import synthesise, true_response


def test_fit_refuses_a_log_without_a_column(tmp_path, capsys):
    t = np.arange(20) * 0.01
    path = write_csv(tmp_path / "log.csv", ["t [s]", "F [N]", "theta [rad]"], [t, 0 * t, 0 * t])
    code = main(
        ["fit", str(path), "--preset", "paper", "--free", "l", "--measure", "theta,x", "--out", str(tmp_path / "o")]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "column 'x' is missing" in err[0]


def test_fit_refuses_a_sensor_of_a_channel_not_measured(tmp_path, capsys):
    t = np.arange(20) * 0.01
    path = write_csv(tmp_path / "log.csv", ["t [s]", "F [N]", "theta [rad]", "x [m]"], [t, 0 * t, 0 * t, 0 * t])
    code = main(["fit", str(path), "--free", "l", "--counts", "y=100", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "--counts channel 'y' is not measured; allowed: theta, x" in err[0]


SENSORS = {"x": Sensor(counts=2e4), "theta": Sensor(counts=5e3, noise=2e-4, rounding="round")}
OPTIONS = ["--counts", "x=2e4,theta=5e3", "--noise", "theta=2e-4", "--rounding", "theta=round"]


def _logs(tmp_path, preset, changes, amplitude):
    """Two short logs of ``preset`` with ``changes``, read through SENSORS, written as CSV."""
    plant = plant_for(preset)
    rate = 50.0
    inputs = [amplitude * multisine(4.0, rate, band, 1.0, lines=8)[1][:, None] for band in ((0.3, 3.0), (0.2, 2.0))]
    truth = true_response(plant, changes, inputs, [np.zeros(2 * plant.n)] * 2, 1 / rate, substeps=2)
    t = np.arange(inputs[0].shape[0]) / rate
    exps = synthesise(plant, truth, inputs, t, ("theta", "x"), SENSORS, seed=3)
    paths = []
    for i, ex in enumerate(exps):
        header = ["t [s]", f"{plant.input_names[0]} [N]", "theta [rad]", "x [m]"]
        paths.append(str(write_csv(tmp_path / f"run-{i + 1}.csv", header, [ex.t, ex.u[:, 0], *ex.y.T])))
    return paths


@pytest.mark.parametrize(
    ("preset", "name", "truth", "amplitude"),
    [("paper", "l", 0.22, 1.0), ("ip02-pendulum", "b_t", 5.0, 2.0)],
)
def test_fitted_parameter_file_is_read_by_simulate(tmp_path, capsys, preset, name, truth, amplitude):
    logs = _logs(tmp_path, preset, {name: truth}, amplitude)
    out = tmp_path / "fit"
    assert main(["fit", *logs, "--preset", preset, "--free", name, *OPTIONS, "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    row = summary["estimates"][0]
    assert abs(row["estimate"] - truth) < 4 * row["standard_error"]
    # the options are the channels' weights: noise and quantisation of theta, the encoder's step on x
    assert summary["sigma"]["theta"] == pytest.approx(math.sqrt(2e-4**2 + (1 / 5e3) ** 2 / 12), rel=1e-12)
    assert summary["sigma"]["x"] == pytest.approx((1 / 2e4) / math.sqrt(12), rel=1e-12)
    fitted = out / "fitted.toml"
    data = tomllib.loads(fitted.read_text())
    value = data[name] if preset == "paper" else _member_value(data, name)
    assert value == pytest.approx(row["estimate"], rel=1e-12)
    # the paper's forced crane (no spring: the file leaves K to its preset); a member's free response
    run = ["open-loop", "--force-duration", "0.2"] if preset == "paper" else ["free"]
    assert main(["simulate", *run, "--params", str(fitted), "--t-end", "0.5", "--out", str(tmp_path / "sim")]) == 0


def _member_value(data: dict, name: str) -> float:
    from gantrylab.model.family.description import parse_description

    return parse_description(data).values[name]
