"""The crane family on the command line: presets, --preset/--params/--set on members, member jobs, refusals.

Runs are in-process (``gantrylab.app.cli.main``), short, and draw no figure
(the member figures are replaced by a recorder, except where a test says so).
The members used are the cheapest to generate: ``ip02-pendulum`` (x, theta)
and a planar crane with a hoist, described in a file (x, l, theta).
"""

from __future__ import annotations

import argparse
import json
import math
import tomllib

import numpy as np
import pytest

from gantrylab.app import options
from gantrylab.app.cli import build_parser, main
from gantrylab.app.commands import COMMANDS
from gantrylab.app.jobs import family
from gantrylab.io import read_sidecar
from gantrylab.model.family.description import parse_description
from gantrylab.model.family.presets import member_preset, preset_names, preset_table
from gantrylab.params import PRESETS, load_params, preset

HOIST_TOML = """\
[crane]
type = "planar"
moving = ["trolley", "hoist"]
g = 9.81
name = "lab-hoist"

[trolley]
mass = 1.0

[rope]
length = 0.5
min = 0.2
max = 1.0

[hoist]
input = "force"

[payload]
mass = 0.5
"""

MEMBERS_LINE = (
    "(members are supported by: derive, simulate free|open-loop, modes, stability, energy, crosscheck, animate, "
    "reproduce, fmu)"
)


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_line(capsys, argv, code_expected=2):
    code, out, err = run(capsys, *argv)
    assert code == code_expected, (code, out, err)
    assert out == "" and err.count("\n") == 1, err
    return err.strip()


def strict_json(text: str):
    def refuse(name):
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture
def no_figures(monkeypatch):
    """Replace the member run figures by a recorder (the figures are judged by eye, not here)."""
    drawn = []
    monkeypatch.setattr(family, "_figures", lambda desc, res, out, stem, *labels: drawn.append((stem, labels)) or [])
    return drawn


@pytest.fixture
def hoist_file(tmp_path):
    f = tmp_path / "hoist.toml"
    f.write_text(HOIST_TOML)
    return f


def _args(**kw) -> argparse.Namespace:
    return argparse.Namespace(**{"params": None, "preset": None, "overrides": [], **kw})


# ------------------------------------------------------------------ presets
def test_presets_lists_every_preset_text_and_json(capsys, tmp_path):
    code, out, err = run(capsys, "presets")
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert lines[0].split() == ["name", "type", "coordinates", "inputs", "source"]
    rows = preset_table()
    assert [r["name"] for r in rows] == list(preset_names())
    for r in rows:
        line = next(x for x in lines if x.startswith(r["name"] + " "))
        for key in ("type", "coordinates", "inputs", "source"):
            assert r[key] in line, (key, line)
    code, out, _ = run(capsys, "presets", "--json", "--out", tmp_path)
    assert code == 0 and strict_json(out) == rows
    assert strict_json((tmp_path / "presets.json").read_text()) == rows
    assert (tmp_path / "presets.csv").read_text().splitlines()[0] == "name,type,coordinates,inputs,description,source"


def test_every_command_help_says_which_cranes():
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)).choices
    for cmd in COMMANDS:
        text = " ".join(sub[cmd.name].format_help().split())
        assert "Cranes: " in text, cmd.name
    assert "Cranes: the paper's crane only" in " ".join(sub["tune"].format_help().split())
    assert "closed-loop: the paper's crane only" in " ".join(sub["simulate"].format_help().split())


# ------------------------------------------------------------------ the crane of the options
@pytest.mark.parametrize("name", preset_names())
def test_preset_accepts_every_name(name):
    crane = options.crane_from(_args(preset=name))
    if name in PRESETS:
        assert crane == preset(name) and options.crane_kind(_args(preset=name)) == "paper"
    else:
        assert crane == member_preset(name) and options.crane_kind(_args(preset=name)) == "member"


def test_unknown_preset_lists_them_all(capsys, tmp_path):
    err = one_line(capsys, ["derive", "--preset", "nope", "--out", tmp_path])
    assert err.endswith("unknown preset 'nope'; known: " + ", ".join(preset_names()))


def test_old_parameter_files_read_as_before(tmp_path):
    top = tmp_path / "top.toml"
    top.write_text('preset = "paper"\nl = 0.25\n')
    table = tmp_path / "table.toml"
    table.write_text('[crane]\npreset = "light"\nK = 50\n')
    for f in (top, table):
        args = _args(params=str(f), overrides=["K=60"])
        assert options.crane_kind(args) == "paper"
        assert options.crane_params(args) == load_params(f).replace(K=60.0)


def test_params_takes_a_family_description(tmp_path, hoist_file):
    desc = options.crane_from(_args(params=str(hoist_file)))
    assert desc == parse_description(tomllib.loads(HOIST_TOML))
    assert desc.coordinates == ("x", "l", "theta") and desc.inputs == ("F_x", "F_h")
    paper_desc = tmp_path / "paper.toml"
    body = "\n".join(f"{k} = {v!r}" for k, v in preset("paper").as_dict().items())
    paper_desc.write_text(f'[crane]\ntype = "paper"\n\n[parameters]\n{body}\n')
    assert options.crane_params(_args(params=str(paper_desc))) == preset("paper")
    bad = tmp_path / "bad.toml"
    bad.write_text(HOIST_TOML.replace("mass = 0.5", "mass = -1"))
    with pytest.raises(Exception, match=r"^crane description '.*bad.toml': payload.mass = -1 is out of range"):
        options.crane_from(_args(params=str(bad)))


def test_set_on_a_member_takes_field_paths_and_symbols(capsys, tmp_path):
    by_path = options.crane_from(_args(preset="ip02-pendulum", overrides=["payload.mass=2", "rope.length=0.8"]))
    by_symbol = options.crane_from(_args(preset="ip02-pendulum", overrides=["m_p=2", "l=0.8"]))
    assert by_path == by_symbol == member_preset("ip02-pendulum").replace(m_p=2.0, l=0.8)
    err = one_line(capsys, ["derive", "--preset", "ip02-pendulum", "--set", "mass=1", "--out", tmp_path])
    assert "--set 'mass' is not a parameter of 'ip02-pendulum'; allowed: crane.g, trolley.mass," in err
    assert "(or the symbols g, M_t, b_t, l, b_1, m_p, I_p, d_p)" in err
    err = one_line(capsys, ["derive", "--preset", "ip02-pendulum", "--set", "m_p=-2", "--out", tmp_path])
    assert "payload.mass = -2.0 is out of range; allowed: a finite number in [1e-06, 1e+08] [kg]" in err
    err = one_line(capsys, ["derive", "--preset", "inteco-3dcrane", "--set", "rope.min=0.6", "--out", tmp_path])
    assert "rope.length = 0.5 m is out of range; allowed: [rope.min, rope.max] = [0.6, 0.9] m" in err


@pytest.mark.parametrize(
    "argv, command",
    [
        (["tune"], "tune"),
        (["audit"], "audit"),
        (["sweep", "spec.toml"], "sweep"),
        (["simulate", "closed-loop"], "simulate closed-loop"),
    ],
)
def test_paper_only_commands_refuse_a_member(capsys, tmp_path, argv, command):
    err = one_line(capsys, [*argv, "--preset", "two-load", "--out", tmp_path / "out"])
    assert err == (
        f"gantrylab: error: {command} works on the paper's crane only; 'two-load' is a planar crane {MEMBERS_LINE}"
    )
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_a_member_file_is_named_by_its_path_when_it_has_no_name(capsys, tmp_path, hoist_file):
    hoist_file.write_text(HOIST_TOML.replace('name = "lab-hoist"\n', ""))
    err = one_line(capsys, ["audit", "--params", hoist_file, "--out", tmp_path])
    assert f"audit works on the paper's crane only; {str(hoist_file)!r} is a planar crane" in err


# ------------------------------------------------------------------ derive
def test_derive_a_member(capsys, tmp_path):
    code, out, err = run(capsys, "derive", "--preset", "ip02-pendulum", "--config", "full", "--out", tmp_path)
    assert code == 0 and err == ""
    assert "coordinates q = (x, theta); state z = (x, theta, x_dot, theta_dot); inputs u = (F_x)" in out
    for body in ("T_trolley = M_t*x_dot**2/2", "T_payload = ", "U_payload = -g*m_p*(d_p + l)*cos(theta)"):
        assert body in out
    assert "[x]  F_x - b_t*x_dot" in out and "[theta]  -b_1*theta_dot" in out
    row = next(line.split() for line in out.splitlines() if line.split()[:2] == ["m_p", "payload.mass"])
    assert row[2:4] == ["0.23", "kg"]
    data = strict_json((tmp_path / "derivation.json").read_text())
    assert data["coordinates"] == ["x", "theta"] and len(data["equations"]) == 2
    assert {r["symbol"]: r["unit"] for r in data["parameters"]}["I_p"] == "kg*m^2"
    code, tex, _ = run(capsys, "derive", "--preset", "ip02-pendulum", "--config", "full", "--latex", "--out", tmp_path)
    assert code == 0 and tex.count(r"\begin{equation}") == len(data["latex"])
    assert r"\begin{equation}" in tex and r"\ddot{\theta}" in tex and "% EL_theta" in tex


# ------------------------------------------------------------------ simulate
HEADER = "t [s],x [m],theta [rad],x_dot [m/s],theta_dot [rad/s],F_x [N],tension_rope [N],energy [J],input_work [J]"


def test_simulate_free_member_csv_sidecar_json(capsys, tmp_path, no_figures):
    code, out, err = run(
        capsys, "simulate", "free", "--preset", "ip02-pendulum", "--z0", "theta=0.2", "--t-end", "1", "--dt", "0.05",
        "--json", "--out", tmp_path,
    )  # fmt: skip
    assert code == 0 and err == ""
    data = strict_json(out)
    csv = tmp_path / "free.csv"
    assert csv.read_text().splitlines()[0] == HEADER
    d = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert d.shape == (21, 9) and d[0, 2] == 0.2 and np.all(d[:, 5] == 0.0)
    frictionless = member_preset("ip02-pendulum").replace(b_t=0.0, b_1=0.0)
    side = read_sidecar(csv, "params")
    assert side["crane_description"] == frictionless.as_table() and side["file"] == "free.csv"
    assert data["initial_state"] == {"x": 0.0, "theta": 0.2, "x_dot": 0.0, "theta_dot": 0.0}
    assert data["final_state"]["theta"] == d[-1, 2]
    assert data["max_sway_from_vertical_rad"]["rope"] == pytest.approx(np.max(np.abs(d[:, 2])), abs=0)
    assert data["min_tension_N"]["rope"] == np.min(d[:, 6])
    check = data["energy_check"]
    conserved = d[:, 7] - d[:, 8]
    scale = member_preset("ip02-pendulum").energy_scale()
    assert check["made"] and check["ok"] and check["bound"] == 1e-6
    assert check["relative_drift"] >= np.max(np.abs(conserved - conserved[0])) / scale  # the samples are a subset
    assert check["relative_drift"] <= check["bound"]
    assert [stem for stem, _ in no_figures] == ["free"]


def test_simulate_free_hoisted_member_holds_the_weight(capsys, tmp_path, hoist_file, no_figures):
    code, out, err = run(
        capsys, "simulate", "free", "--params", hoist_file, "--z0", "theta=0.05", "--t-end", "0.5", "--dt", "0.05",
        "--out", tmp_path,
    )  # fmt: skip
    weight = 0.5 * 9.81
    assert code == 0 and err == ""
    assert f"the hoist holds the suspended weight: F_h = {weight:.6g} N constant" in out
    lines = (tmp_path / "free.csv").read_text().splitlines()
    assert lines[0].split(",")[:3] == ["t [s]", "x [m]", "l [m]"] and "F_h [N]" in lines[0]
    d = np.loadtxt(tmp_path / "free.csv", delimiter=",", skiprows=1)
    col = lines[0].split(",").index("F_h [N]")
    assert np.all(d[:, col] == weight) and d[0, 2] == 0.5
    data = strict_json((tmp_path / "free.json").read_text())
    assert data["hoist_holds_weight"] and data["inputs"] == {"F_h": {"times_s": [0.0], "values": [weight]}}
    assert data["energy_check"]["ok"]


def test_simulate_open_loop_member_profiles(capsys, tmp_path, no_figures):
    argv = ["simulate", "open-loop", "--preset", "ip02-pendulum", "--input", "F_x=0:2,0.2:0"]
    code, out, err = run(capsys, *argv, "--t-end", "0.4", "--dt", "0.05", "--out", tmp_path)
    assert code == 0 and err == ""
    assert "inputs: F_x = 2 N from 0 s, 0 N from 0.2 s" in out and "energy check: not made" in out
    d = np.loadtxt(tmp_path / "open_loop.csv", delimiter=",", skiprows=1)
    assert np.array_equal(d[:, 5], np.where(d[:, 0] < 0.2 - 1e-12, 2.0, 0.0))
    assert d[-1, 1] > 0.0  # the push moved the trolley forward
    data = strict_json((tmp_path / "open_loop.json").read_text())
    assert data["inputs"]["F_x"] == {"times_s": [0.0, 0.2], "values": [2.0, 0.0]}
    assert data["friction"] and data["energy_check"]["made"] is False
    # without friction the open loop is checked: E - W is kept with the input's work counted
    code, out, _ = run(capsys, *argv, "--set", "b_t=0", "--set", "b_1=0", "--t-end", "0.4", "--out", tmp_path)
    data = strict_json((tmp_path / "open_loop.json").read_text())
    assert code == 0 and data["energy_check"]["made"] and data["energy_check"]["ok"]
    assert data["energy_check"]["relative_drift"] <= data["energy_check"]["bound"]


def test_simulate_member_not_trusted_is_exit_1(capsys, tmp_path, no_figures):
    code, out, err = run(
        capsys, "simulate", "free", "--preset", "ip02-pendulum", "--z0", "theta=1", "--method", "RK23",
        "--rtol", "1e-3", "--atol", "1e-3", "--t-end", "10", "--out", tmp_path,
    )  # fmt: skip
    assert code == 1 and "NOT TRUSTED" in out and err == ""
    check = strict_json((tmp_path / "free.json").read_text())["energy_check"]
    assert not check["ok"] and check["relative_drift"] > check["bound"] == 1e-3


@pytest.mark.parametrize(
    "inputs, fragment",
    [
        (["F_x=0", "F_h=0"], "gantrylab: failed: the rope is slack at t = 0 s"),
        (["F_x=0", "F_h=3"], "gantrylab: failed: the rope length reached rope.max = 1 m at t = "),
    ],
)
def test_simulate_member_slack_or_out_of_range_is_exit_1(capsys, tmp_path, hoist_file, no_figures, inputs, fragment):
    argv = ["simulate", "open-loop", "--params", hoist_file, "--t-end", "2", "--out", tmp_path]
    for item in inputs:
        argv += ["--input", item]
    err = one_line(capsys, argv, code_expected=1)
    assert err.startswith(fragment), err
    assert not (tmp_path / "open_loop.csv").exists()


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["simulate", "open-loop", "--preset", "ip02-pendulum", "--input", "F_q=1"],
            "--input F_q is not an input of 'ip02-pendulum'; allowed: F_x",
        ),
        (
            ["simulate", "open-loop", "--params", "HOIST", "--input", "F_x=1"],
            "simulate open-loop on 'lab-hoist' needs --input NAME=PROFILE for each of its inputs (F_x, F_h); "
            "missing: F_h (F_h=4.905 holds the suspended weight)",
        ),
        (
            ["simulate", "open-loop", "--preset", "ip02-pendulum", "--input", "F_x=0:2,1:x"],
            "--input F_x value 'x' is invalid",
        ),
        (
            ["simulate", "free", "--preset", "ip02-pendulum", "--z0", "phi=1"],
            "--z0 phi is not a state of 'ip02-pendulum'; allowed: x, theta, x_dot, theta_dot",
        ),
        (
            ["simulate", "free", "--params", "HOIST", "--z0", "l=2"],
            "--z0 l '2' is invalid; allowed: a finite number in [rope.min, rope.max] = [0.2, 1] [m]",
        ),
        (
            ["simulate", "free", "--preset", "ip02-pendulum", "--z0", "theta"],
            "--z0 'theta' is not of the form NAME=VALUE (e.g. --z0 theta=0.2)",
        ),
        (
            ["simulate", "free", "--preset", "ip02-pendulum", "--x0", "1"],
            "--x0 applies to the paper's crane; 'ip02-pendulum' is a member of the family: its initial state is "
            "--z0 NAME=VALUE (x, theta, x_dot, theta_dot)",
        ),
        (
            ["simulate", "open-loop", "--preset", "ip02-pendulum", "--force", "1"],
            "--force applies to the paper's crane; 'ip02-pendulum' is a member of the family: its inputs are "
            "--input NAME=PROFILE (F_x)",
        ),
        (
            ["simulate", "free", "--preset", "ip02-pendulum", "--input", "F_x=1"],
            "--input does not apply to simulate free; it applies to: simulate open-loop",
        ),
        (["simulate", "free", "--z0", "theta=1"], "--z0 applies to a member of the crane family"),
        (["simulate", "open-loop", "--input", "F=1"], "--input applies to a member of the crane family"),
        (
            ["energy", "--preset", "two-load"],
            "energy draws the potential over two coordinates; 'two-load' has x, theta1, theta2",
        ),
        (["energy", "--preset", "ip02-pendulum", "--theta", "0.1"], "--theta applies to the paper's crane"),
        (["stability", "--preset", "ip02-pendulum", "--gains", "paper"], "--gains applies to the paper's crane"),
        (["stability", "--preset", "ip02-pendulum", "--long-run", "30"], "--long-run applies to the paper's crane"),
        (["modes", "--preset", "ip02-pendulum", "--no-check"], "--no-check applies to the paper's crane"),
    ],
)
def test_member_mistakes_are_one_line_exit_2(capsys, tmp_path, hoist_file, argv, message):
    argv = [str(hoist_file) if a == "HOIST" else a for a in argv]
    err = one_line(capsys, [*argv, "--out", tmp_path / "out"])
    assert err.startswith("gantrylab: error: " + message), err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


# ------------------------------------------------------------------ energy
def test_energy_of_a_two_coordinate_member(capsys, tmp_path, monkeypatch):
    import gantrylab.plotting as plotting

    drawn = []
    monkeypatch.setattr(plotting, "save_figure", lambda fig, stem: drawn.append(stem.name) or [])
    code, out, err = run(capsys, "energy", "--preset", "ip02-pendulum", "--json", "--out", tmp_path)
    assert code == 0 and err == "" and drawn == ["energy_surface", "energy_contours"]
    data = strict_json(out)
    desc = member_preset("ip02-pendulum")
    v = desc.values
    c = v["m_p"] * v["g"] * (v["l"] + v["d_p"])  # U = -m_p g (l + d_p) cos(theta)
    expected = [-c * math.cos(math.radians(a)) for a in (30.0, 60.0, 90.0)]
    assert data["levels_J"] == pytest.approx(expected, rel=1e-14, abs=1e-15) and data["levels_J"][2] == 0.0
    assert data["depends_on_x"] is False
    g = np.loadtxt(tmp_path / "energy_contours.csv", delimiter=",", skiprows=1)
    assert np.allclose(g[:, 2], -c * np.cos(g[:, 0]), rtol=0, atol=1e-14 * c)
    code, out, _ = run(capsys, "energy", "--preset", "ip02-pendulum", "--levels=-0.5,0.5", "--json", "--out", tmp_path)
    assert code == 0 and strict_json(out)["levels_J"] == [-0.5, 0.5]
    err = one_line(capsys, ["energy", "--preset", "ip02-pendulum", "--levels", "5", "--out", tmp_path])
    assert f"--levels 5 J is outside the surface; allowed: between {-c:.6g} and {c:.6g} J" in err


def test_crosscheck_a_member_in_mujoco(tmp_path, capsys):
    from gantrylab.app.cli import main

    assert main(["crosscheck", "--preset", "ip02-pendulum", "--t-end", "1.5", "--out", str(tmp_path), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["passed"] and s["converges"] and s["ratio_resolved"]
    assert max(s["same_step_max"]) < 1e-12 and s["mujoco_error_max"][0] < 1e-6
    assert 12 < s["mujoco_ratio"] < 20
    assert (tmp_path / "crosscheck.csv").is_file() and (tmp_path / "crosscheck.json").is_file()


def test_crosscheck_of_a_member_has_one_run(tmp_path, capsys):
    from gantrylab.app.cli import main

    assert main(["crosscheck", "free", "--preset", "ip02-pendulum", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "crosscheck free is a run of the paper's crane" in err
