"""``gantrylab compare`` on any preset: which designs each crane gets, its outputs, and the options refused."""

from __future__ import annotations

import csv
import json
import math

import pytest

from gantrylab.app.cli import main
from gantrylab.app.commands import compare as command
from gantrylab.control.task import task_for
from gantrylab.params import preset
from gantrylab.studies.scaled import paper_equivalent


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_line(capsys, *argv):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and err.count("\n") == 1, (code, out, err)
    return err.strip().removeprefix("gantrylab: error: ")


@pytest.fixture
def asked(monkeypatch):
    """What the command asks ``run_compare`` for (nothing is run)."""
    calls = []

    def fake(params, out, **kw):
        calls.append((params, kw))
        from gantrylab.app.result import JobResult

        return JobResult({}, "")

    monkeypatch.setattr(command, "run_compare", fake)
    return calls


def test_the_papers_crane_keeps_the_papers_constants_and_scaled_designs_are_one_option_away(capsys, asked, tmp_path):
    assert run(capsys, "compare", "--out", tmp_path)[0] == 0
    assert (
        run(capsys, "compare", "--preset", "light", "--crane", "light", "--designs", "scaled", "--out", tmp_path)[0]
        == 0
    )
    (p0, paper), (p1, scaled) = asked
    assert p0 == preset("paper") and p1 == preset("light")
    assert paper["designs"] == "paper" and paper["realistic"] is False and paper["cranes"] == "both"
    assert (paper["distances"], paper["force_limit"], paper["t_end"], paper["dt"]) == ((0.2, 0.5, 1.0), 2.0, 10.0, 1e-3)
    assert scaled["designs"] == "scaled" and scaled["cranes"] == "light"
    assert (scaled["distances"], scaled["force_limit"], scaled["t_end"], scaled["dt"]) == (None,) * 4


def test_industrial_and_the_lab_members_get_designs_scaled_to_them(capsys, asked, tmp_path):
    for name in ("industrial", "ip02-pendulum", "inteco-3dcrane"):
        assert run(capsys, "compare", "--preset", name, "--realistic", "--out", tmp_path)[0] == 0
    (pi, ind), (pp, ip02), (pc, inteco) = asked
    assert pi == preset("industrial") and pp == paper_equivalent("ip02-pendulum")
    assert pc == paper_equivalent("inteco-3dcrane")
    for kw, name in ((ind, "industrial"), (ip02, "ip02-pendulum"), (inteco, "inteco-3dcrane")):
        assert kw["designs"] == "scaled" and kw["realistic"] is True and list(kw["cranes"]) == [name]
    message = one_line(capsys, "compare", "--preset", "industrial", "--designs", "paper", "--out", tmp_path)
    assert message.startswith("--designs paper does not apply to compare --preset industrial")
    assert message.endswith("allowed: --designs scaled")


def test_a_parameter_file_is_the_papers_crane_only_when_it_holds_it(capsys, asked, tmp_path):
    for name, values in (("mine", preset("light")), ("big crane", preset("industrial"))):
        f = tmp_path / f"{name}.toml"
        f.write_text("".join(f"{k} = {v!r}\n" for k, v in values.replace(K=0.0).as_dict().items()))
        assert run(capsys, "compare", "--params", f, "--out", tmp_path)[0] == 0, capsys.readouterr()
    (p0, light), (p1, big) = asked
    assert p0 == preset("light").replace(K=0.0) and light["designs"] == "paper"
    assert p1 == preset("industrial").replace(K=0.0) and big["designs"] == "scaled"
    assert list(big["cranes"]) == ["big-crane"]


def test_the_industrial_crane_is_compared_against_its_own_task(capsys, tmp_path):
    code, out, err = run(capsys, "compare", "--preset", "industrial", "--distances", "12", "--controllers", "zvd+lqr",
                         "--no-own-optimum", "--no-figures", "--workers", "1", "--out", tmp_path)  # fmt: skip
    assert code == 0, err
    task = task_for(preset("industrial"), 12.0)
    data = json.loads((tmp_path / "compare.json").read_text())
    assert data["options"]["designs"] == "scaled" and data["options"]["cranes"] == ["industrial"]
    assert data["options"]["tasks"]["industrial/d=12"]["task"] == task.as_dict()
    rows = list(csv.DictReader((tmp_path / "compare.csv").open()))
    assert len(rows) == 5 and {r["plant"] for r in rows} == {"nominal", "l x0.8", "l x1.2", "m1 x0.5", "m1 x1.5"}
    nominal = next(r for r in rows if r["plant"] == "nominal")
    assert float(nominal["force limit [N]"]) == task.force_limit
    assert float(nominal["position band [m]"]) == task.x_band
    assert float(nominal["sway band [deg]"]) == math.degrees(task.theta_band)
    assert nominal["arrived"] == "true" and float(nominal["peak |F| [N]"]) <= task.force_limit
    assert "industrial crane, 12 m, nominal plant (T* = " in out
    md = (tmp_path / "compare.md").read_text()
    band = f"{task.x_band * 1e3:.4g} | {math.degrees(task.theta_band):.3g}"
    assert f"| industrial | 12 | {task.force_limit:.4g} | {band} |" in md


def test_a_lab_member_runs_as_its_paper_equivalent_crane(capsys, tmp_path):
    code, _, err = run(capsys, "compare", "--preset", "ip02-pendulum", "--distances", "0.4", "--controllers",
                       "zvd+lqr", "--no-own-optimum", "--workers", "1", "--out", tmp_path)  # fmt: skip
    assert code == 0, err
    data = json.loads((tmp_path / "compare.json").read_text())
    assert (
        data["options"]["tasks"]["ip02-pendulum/d=0.4"]["task"]
        == task_for(paper_equivalent("ip02-pendulum"), 0.4).as_dict()
    )
    assert data["figures"] == {
        "overlay": ["overlay_ip02-pendulum_d0.4"],
        "robustness": ["robustness_ip02-pendulum_d0.4"],
    }
    for stem in ("overlay_ip02-pendulum_d0.4", "robustness_ip02-pendulum_d0.4"):
        assert (tmp_path / f"{stem}.png").stat().st_size > 0 and (tmp_path / f"{stem}.csv").exists()


def test_a_crane_with_no_paper_equivalent_is_refused_with_what_to_use_instead(capsys, tmp_path):
    err = one_line(capsys, "compare", "--preset", "two-load", "--out", tmp_path / "out")
    assert err.startswith("compare: 'two-load' cannot be compared in the standard scenarios (a hook or a double "
                          "pendulum has no rod-and-sphere equivalent")  # fmt: skip
    assert "allowed: the presets paper, light, industrial, ip02-pendulum, inteco-3dcrane" in err
    assert "for two-load use gantrylab modes, stability or simulate open-loop" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--preset", "industrial", "--crane", "light"],
         "--crane does not apply to compare --preset industrial: it chooses a variant of the paper's crane"),
        (["--preset", "ip02-pendulum", "--light-b1", "0"],
         "--light-b1 does not apply to compare --preset ip02-pendulum: it chooses a variant of the paper's crane"),
        (["--realistic", "--dt", "0.001"],
         "--dt 0.001 does not apply with --realistic: its runs are sampled at the loop's control period"),
        (["--draws", "5", "--designs", "scaled"],
         "--designs does not apply to compare --draws N (a campaign); it applies to: compare (the standard "
         "scenarios)"),
    ],
)  # fmt: skip
def test_an_option_a_crane_or_mode_does_not_use_is_refused(capsys, tmp_path, argv, message):
    assert one_line(capsys, "compare", *argv, "--out", tmp_path).startswith(message)


def test_bad_designs_are_refused_naming_the_choices(capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["compare", "--designs", "tuned", "--out", str(tmp_path)])
    out, err = capsys.readouterr()
    assert exc.value.code == 2 and out == "" and err.count("\n") == 1
    assert "argument --designs: invalid choice: 'tuned' (choose from 'paper', 'scaled')" in err


def test_the_help_says_which_designs_each_crane_gets(capsys):
    with pytest.raises(SystemExit):
        main(["compare", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--designs {paper,scaled}" in text
    assert "the default for --preset industrial, ip02-pendulum and inteco-3dcrane" in text
    assert "12,31,62 on the industrial preset's 12 m rope" in text
    assert "in the standard scenarios no wind" in text
