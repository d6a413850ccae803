"""The command line: commands write what they promise; user mistakes are one line, exit 2."""

import json
import subprocess
import sys

import numpy as np
import pytest

from gantrylab.app.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_derive_text_and_json(capsys, tmp_path):
    code, out, err = run(capsys, "derive", "--out", str(tmp_path))
    assert code == 0 and err == ""
    assert "0.00384426*theta_ddot" in out and "agrees if truncated" in out
    code, out, _ = run(capsys, "derive", "--json", "--config", "forced", "--out", str(tmp_path))
    data = json.loads(out)
    assert data["model"] == "crane[friction+force]"
    assert data["paper_numeric_mismatches"] == 0
    assert {"A", "B", "C", "J"} <= set(data["coefficients"])
    for f in data["files"]:
        assert (tmp_path / f.split("/")[-1]).exists()


def test_derive_latex(capsys, tmp_path):
    code, out, _ = run(capsys, "derive", "--latex", "--out", str(tmp_path))
    assert code == 0 and r"\begin{equation}" in out and r"\ddot{\theta}" in out


def test_energy(capsys, tmp_path):
    code, out, _ = run(capsys, "energy", "--json", "--out", str(tmp_path))
    data = json.loads(out)
    assert code == 0
    assert data["initial_condition"]["x_m"] == pytest.approx(0.0624726948, abs=1e-10)
    assert data["paper_x0_match"] == "truncated"
    for stem in ("energy_surface", "energy_contours"):
        for ext in ("png", "svg"):
            assert (tmp_path / f"{stem}.{ext}").stat().st_size > 1000


def test_simulate_free(capsys, tmp_path):
    code, out, _ = run(capsys, "simulate", "free", "--json", "--out", str(tmp_path))
    data = json.loads(out)
    assert code == 0
    assert data["relative_energy_drift"] < 1e-8
    assert data["initial_state"] == {"theta": 0.0, "theta_dot": 0.0, "x": 0.0624, "x_dot": 0.0}
    csv = tmp_path / "free.csv"
    lines = csv.read_text().splitlines()
    assert lines[0] == "t [s],theta [rad],theta_dot [rad/s],x [m],x_dot [m/s],energy [J]"
    d = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert d.shape == (1001, 6) and np.allclose(np.diff(d[:, 0]), 0.01)
    assert d[-1, 1] == pytest.approx(data["final_state"]["theta"], abs=0)
    for stem in ("free_theta", "free_x"):
        assert (tmp_path / f"{stem}.png").exists() and (tmp_path / f"{stem}.svg").exists()
    assert json.loads((tmp_path / "free.json").read_text())["relative_energy_drift"] == data["relative_energy_drift"]


def test_simulate_on_level_and_overrides(capsys, tmp_path):
    code, out, _ = run(capsys, "simulate", "free", "--on-level", "0", "--t-end", "1", "--dt", "0.1",
                       "--set", "l=0.3", "--set", "K=50", "--json", "--out", str(tmp_path))
    data = json.loads(out)
    assert code == 0
    assert data["initial_state"]["x"] == pytest.approx(np.sqrt(2 * 9.81 * 0.3 * (0.088338025 + 0.022245336 / 2) / 50))


def test_params_file(capsys, tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('preset = "paper"\nl = 0.25\n')
    code, out, _ = run(capsys, "derive", "--params", str(f), "--json", "--out", str(tmp_path))
    assert code == 0 and json.loads(out)["coefficients"]["C"]["value"] == pytest.approx(0.65865312)


@pytest.mark.parametrize("argv,fragment", [
    (["derive", "--set", "M=-1"], "M (cart mass [kg]) = -1.0 is out of range; allowed: a finite number > 0"),
    (["derive", "--set", "r=0.3"], "r (sphere radius [m]) = 0.3 is out of range; allowed: 0 <= r < l = 0.2"),
    (["derive", "--set", "K=nan"], "K (spring stiffness [N/m]) = nan is not finite"),
    (["derive", "--set", "mass=1"], "unknown parameter 'mass'"),
    (["derive", "--set", "l"], "is not of the form name=value"),
    (["energy", "--level", "-1"], "level = -1.0 J is below"),
    (["energy", "--levels", "a,b"], "--levels 'a,b' is invalid"),
    (["simulate", "free", "--x0", "0.1", "--on-level", "0"], "give either --x0 or --on-level"),
    (["derive", "--preset", "nope"], "unknown preset 'nope'"),
])
def test_user_errors_one_line_exit_2(capsys, tmp_path, argv, fragment):
    code, out, err = run(capsys, *argv, "--out", str(tmp_path))
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("gantrylab: error: ")
    assert fragment in err


def test_malformed_and_missing_toml(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("l = = 0.2\n")
    for path, fragment in [(bad, "is not valid TOML"), (tmp_path / "none.toml", "does not exist")]:
        code, out, err = run(capsys, "derive", "--params", str(path), "--out", str(tmp_path))
        assert code == 2 and err.count("\n") == 1 and fragment in err


@pytest.mark.parametrize("argv", [
    ["derive", "--bogus"], ["simulate", "wobble"], ["nosuchcommand"], ["simulate", "free", "--dt", "-1"],
    ["simulate", "free", "--method", "Euler"],
])
def test_bad_options_one_line_exit_2(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    _, err = capsys.readouterr()
    assert exc.value.code == 2
    assert err.count("\n") == 1 and "error:" in err


def test_console_script_no_traceback(tmp_path):
    """The installed entry point, in a real process: one line, exit 2, no traceback."""
    proc = subprocess.run([sys.executable, "-m", "gantrylab.app.cli", "derive", "--set", "m1=-2",
                           "--out", str(tmp_path)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1
