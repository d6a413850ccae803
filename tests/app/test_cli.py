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
    code, out, _ = run(
        capsys,
        "simulate",
        "free",
        "--on-level",
        "0",
        "--t-end",
        "1",
        "--dt",
        "0.1",
        "--set",
        "l=0.3",
        "--set",
        "K=50",
        "--json",
        "--out",
        str(tmp_path),
    )
    data = json.loads(out)
    assert code == 0
    assert data["initial_state"]["x"] == pytest.approx(np.sqrt(2 * 9.81 * 0.3 * (0.088338025 + 0.022245336 / 2) / 50))


def test_params_file(capsys, tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('preset = "paper"\nl = 0.25\n')
    code, out, _ = run(capsys, "derive", "--params", str(f), "--json", "--out", str(tmp_path))
    assert code == 0 and json.loads(out)["coefficients"]["C"]["value"] == pytest.approx(0.65865312)


@pytest.mark.parametrize(
    "argv,fragment",
    [
        (
            ["derive", "--set", "M=-1"],
            "M (cart mass [kg]) = -1.0 is out of range; allowed: a finite number in [1e-6, 1e8]",
        ),
        (["derive", "--set", "r=0.3"], "r (sphere radius [m]) = 0.3 is out of range; allowed: 0 <= r < l = 0.2"),
        (["derive", "--set", "K=nan"], "K (spring stiffness [N/m]) = nan is not finite"),
        (["derive", "--set", "mass=1"], "unknown parameter 'mass'"),
        (["derive", "--set", "l"], "is not of the form name=value"),
        (["energy", "--level", "-1"], "level = -1.0 J is below"),
        (["energy", "--levels", "a,b"], "--levels 'a,b' is invalid"),
        (["simulate", "free", "--x0", "0.1", "--on-level", "0"], "give either --x0 or --on-level"),
        (["derive", "--preset", "nope"], "unknown preset 'nope'"),
    ],
)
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


@pytest.mark.parametrize(
    "argv",
    [
        ["derive", "--bogus"],
        ["simulate", "wobble"],
        ["nosuchcommand"],
        ["simulate", "free", "--dt", "-1"],
        ["simulate", "free", "--method", "Euler"],
    ],
)
def test_bad_options_one_line_exit_2(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    _, err = capsys.readouterr()
    assert exc.value.code == 2
    assert err.count("\n") == 1 and "error:" in err


def test_console_script_no_traceback(tmp_path):
    """The installed entry point, in a real process: one line, exit 2, no traceback."""
    proc = subprocess.run(
        [sys.executable, "-m", "gantrylab.app.cli", "derive", "--set", "m1=-2", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1


def one_line_exit_2(capsys, argv, fragment):
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1 and fragment in err, (code, err)


def test_cli_extreme_parameters(capsys, tmp_path):
    assert main(["derive", "--set", "K=1e9", "--out", str(tmp_path)]) == 0  # the stiffest spring allowed
    capsys.readouterr()
    one_line_exit_2(capsys, ["derive", "--set", "K=1e30", "--out", str(tmp_path)], "is out of range")
    big = tmp_path / "big.toml"
    big.write_text('preset = "paper"\nl = ' + "9" * 401 + "\n")
    one_line_exit_2(capsys, ["derive", "--params", str(big), "--out", str(tmp_path)], "is not finite")
    one_line_exit_2(capsys, ["derive", "--set", "l=1_0", "--out", str(tmp_path)], "is not a number")


def test_cli_unwritable_out(capsys, tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    one_line_exit_2(capsys, ["derive", "--out", str(f)], "cannot write")
    (tmp_path / "o2" / "derivation.txt").mkdir(parents=True)
    one_line_exit_2(capsys, ["derive", "--out", str(tmp_path / "o2")], "cannot write")


def test_cli_levels(capsys, tmp_path):
    assert main(["energy", "--levels", "0,0,0.1", "--json", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    one_line_exit_2(capsys, ["energy", "--levels", "-5", "--out", str(tmp_path)], "outside the surface")


def test_sample_cap(capsys, tmp_path):
    one_line_exit_2(
        capsys, ["simulate", "free", "--t-end", "1e6", "--dt", "1e-3", "--out", str(tmp_path)], "output samples"
    )
    one_line_exit_2(
        capsys, ["simulate", "free", "--dt", "1e-9", "--t-end", "1", "--out", str(tmp_path)], "output samples"
    )


def test_cli_audit_json(capsys, tmp_path):
    from gantrylab.app.cli import main

    assert main(["audit", "--json", "--out", str(tmp_path)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert isinstance(data, list) and len(data) > 40
    assert (tmp_path / "audit.md").exists() and (tmp_path / "audit.txt").exists()
    assert main(["audit", "--markdown", "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().out.startswith("| item |")


def test_cli_modes_json(capsys, tmp_path):
    from gantrylab.app.cli import main

    assert main(["modes", "--json", "--out", str(tmp_path)]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("omega_rad_s", "frequency_hz", "mode_shapes", "modal_matrix"):
        assert key in data
    assert data["AtTA_minus_I_max"] < 1e-12
    assert all(run["relative_error"] < 1e-5 for run in data["nonlinear_check"]["runs"])
    for stem in ("mode_shapes", "modal_decomposition"):
        assert (tmp_path / f"{stem}.png").exists() and (tmp_path / f"{stem}.svg").exists()
