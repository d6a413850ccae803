"""Campaigns: common random numbers, runs that match an independent simulation, the command and its files."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from gantrylab import CraneParams
from gantrylab.app.cli import main
from gantrylab.control.task import task_for
from gantrylab.studies.campaign import METRICS, METRICS_VERSION, draw, run_campaign
from gantrylab.studies.campaign.run import PLANT_FIELDS
from gantrylab.studies.campaign.summary import summarize

LIGHT = CraneParams.preset("light")
TASK = task_for(LIGHT, 0.5, force_limit=2.0)
PAIR = ("zvd+lqr", "lqr")


@pytest.fixture(scope="module")
def campaign():
    return run_campaign(LIGHT, TASK, PAIR, draws=12, seed=5, workers=1)


def _alone(name, plant, r, settings):
    """One engine run of ``name`` (designed on the nominal crane) on ``plant``, outside the campaign."""
    from gantrylab.fast.loops import design_loop
    from gantrylab.model.numeric import crane_model
    from gantrylab.studies.campaign.run import _engine_rows, _engine_runs, _Job
    from gantrylab.studies.scaled import ScaledCache, scaled_design

    nominal = LIGHT.replace(K=0.0)
    ctl = scaled_design(name, crane_model(nominal, "forced"), TASK, ScaledCache(TASK)).controller
    job = _Job(name, ctl, [plant], r.planned_end, r.t_end, settings["tail_s"], settings["dt_s"], TASK, None, draw(1, 0))
    loop = design_loop()
    m, ok = _engine_runs(job, loop, _engine_rows(loop, ctl, nominal, [plant], TASK.force_limit))
    assert ok.all()
    return {k: v[0] for k, v in m.items()}


def test_every_controller_runs_on_its_draw_s_crane(campaign):
    """Common random numbers: run i of every controller is a stand-alone run on draw i's crane."""
    d = campaign.draws
    nominal = LIGHT.replace(K=0.0)
    expected = np.array([[getattr(d.plant(nominal, i), f) for f in PLANT_FIELDS] for i in range(d.n)])
    assert np.unique(expected[:, PLANT_FIELDS.index("l")]).size == d.n  # the draws differ
    for name in PAIR:
        r = campaign.runs[name]
        assert r.ok and r.engine.all() and not r.failed.any()
        assert np.array_equal(r.plants, expected)
        for i in (3, 8):
            alone = _alone(name, d.plant(nominal, i), r, campaign.settings)
            for m in METRICS:  # the same code on one plant: equal but for the order of sums
                assert r.metrics[m.name][i] == pytest.approx(alone[m.name], rel=1e-12, abs=1e-15), (name, i, m.name)
            assert r.metrics["passed"][i] == alone["passed"], (name, i)


def test_a_controller_s_runs_do_not_depend_on_the_others(campaign):
    alone = run_campaign(LIGHT, TASK, ["lqr"], draws=12, seed=5, workers=1)
    for m in [*(x.name for x in METRICS), "passed"]:
        assert np.array_equal(alone.runs["lqr"].metrics[m], campaign.runs["lqr"].metrics[m])


def test_the_engine_s_runs_match_simulate_on_the_same_draws(campaign):
    """The first two draws through gantrylab.simulate (a campaign of 2 draws is the first 2 of 12)."""
    sim = run_campaign(LIGHT, TASK, ["zvd+lqr"], draws=2, seed=5, engine=False, workers=1)
    r, e = sim.runs["zvd+lqr"], campaign.runs["zvd+lqr"]
    assert not r.engine.any() and np.array_equal(r.plants, e.plants[:2])
    for m in METRICS:
        assert r.metrics[m.name] == pytest.approx(e.metrics[m.name][:2], rel=1e-7, abs=1e-9), m.name
    assert np.array_equal(r.metrics["passed"], e.metrics["passed"][:2])


def test_the_realistic_loop_gives_every_controller_the_draw_s_wind_and_noise():
    d = draw(1, seed=3)
    both = run_campaign(LIGHT, TASK, ["zvd+lqr", "flatness"], draws=d, realistic=True, workers=1)
    seeds = np.column_stack([d.seeds["wind"], d.seeds["sensors"]])
    for r in both.runs.values():
        assert r.ok and not r.engine.any() and np.array_equal(r.seeds, seeds)
        assert np.all(np.isfinite(r.metrics["peak_force"])) and np.all(r.metrics["peak_force"] <= 2.0 + 1e-12)
    again = run_campaign(LIGHT, TASK, ["flatness"], draws=d, realistic=True, workers=1)
    for m in ("residual_sway_max", "peak_sway", "final_position_error"):
        assert np.array_equal(again.runs["flatness"].metrics[m], both.runs["flatness"].metrics[m])
    assert both.settings["realistic"]["Ts_s"] == 0.01


def test_a_design_that_does_not_exist_is_reported_and_the_others_run():
    paper = CraneParams.preset("paper")
    c = run_campaign(paper, task_for(paper, 0.5, force_limit=2.0), ["zv+lqr", "lqr"], draws=3, seed=1, workers=1)
    assert c.runs["zv+lqr"].status == "n/a" and "overdamped" in c.runs["zv+lqr"].note
    assert c.ran == ("lqr",) and c.runs["lqr"].metrics["passed"].all()


def test_the_summary_carries_the_version_and_tests_every_pair(campaign):
    s = summarize(campaign, n_resamples=200)
    assert s.metrics_version == METRICS_VERSION == campaign.metrics_version
    assert set(s.paired) == {m.name for m in METRICS}
    assert all(len(tests) == 1 for tests in s.paired.values()) and len(s.mcnemar) == 1
    rms = s.pair("residual_sway_rms", "lqr", "zvd+lqr")  # the lqr tracks a sway reference that keeps swinging
    assert rms.better == "zvd+lqr" and rms.n == 12
    iv = s.intervals["zvd+lqr"]["move_time"]["median"]
    assert iv.low <= iv.estimate <= iv.high and iv.n == 12


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_compare_draws_writes_versioned_tables(capsys, tmp_path):
    code = main(["compare", "--draws", "6", "--seed", "2", "--preset", "light", "--force-limit", "2",
                 "--controllers", "zvd+lqr,lqr", "--out", str(tmp_path), "--json"])  # fmt: skip
    out, err = capsys.readouterr()
    assert code == 0, err
    printed = json.loads(out)
    assert printed["metrics_version"] == METRICS_VERSION
    runs = _rows(tmp_path / "campaign_runs.csv")
    assert len(runs) == 12 and {r["controller"] for r in runs} == {"zvd+lqr", "lqr"}
    assert "residual_sway_rms [deg]" in runs[0] and "settling_time [s]" in runs[0]
    for name in ("campaign_runs", "campaign_summary", "campaign_pairs", "campaign_mcnemar"):
        rows = _rows(tmp_path / f"{name}.csv")
        assert rows and all(r["metrics_version"] == METRICS_VERSION for r in rows), name
    record = json.loads((tmp_path / "campaign.json").read_text())
    assert record["metrics_version"] == METRICS_VERSION
    assert record["settings"]["metrics"]["version"] == METRICS_VERSION
    assert record["settings"]["draws"]["seed"] == 2 and record["settings"]["task"]["force_limit"] == 2.0
    assert METRICS_VERSION in (tmp_path / "campaign.md").read_text()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--draws", "0"], "--draws: '0' is invalid; allowed: an integer >= 1 and <= 1000000"),
        (["--draws", "5", "--seed", "x"], "--seed: 'x' is invalid; allowed: an integer >= 0 and <= 9223372036854775"),
        (["--draws", "5", "--crane", "light"], "--crane does not apply to compare --draws N (a campaign)"),
        (["--draws", "5", "--designs", "scaled"], "--designs does not apply to compare --draws N (a campaign)"),
        (["--draws", "5", "--distances", "0.2,0.5"], "--distances 0.2,0.5 gives 2 distances; allowed: one distance"),
        (["--draws", "5", "--force-limit", "-2"], "--force-limit -2.0 is invalid; allowed: a finite number > 0 [N]"),
        (["--draws", "5", "--preset", "two-load"], "two-load"),
    ],
)
def test_bad_campaign_options_are_one_line(capsys, tmp_path, argv, message):
    try:
        code = main(["compare", *argv, "--out", str(tmp_path)])
    except SystemExit as exc:  # argparse's own refusal
        code = exc.code
    _, err = capsys.readouterr()
    assert code == 2
    assert err.count("\n") == 1 and message in err, err


def test_move_times_are_given_against_the_fastest_move():
    from gantrylab.app.jobs.campaign import against_the_fastest

    c = run_campaign(LIGHT, TASK, ["time-optimal", "lqr"], draws=4, seed=3, workers=1)
    s = summarize(c, n_resamples=200)
    T = c.runs["time-optimal"].planned_end
    lines = against_the_fastest(c, s)
    assert len(lines) == 2 and lines[1].startswith("lqr: ")
    lqr = c.runs["lqr"]
    nominal = lqr.nominal["move_time"] / T
    assert f"nominal move time {nominal:.4g} x the time-optimal move's {T:.4g} s" in lines[1]
    assert f"at most {np.max(lqr.metrics['residual_sway_max']):.4g} deg" in lines[1]
    assert nominal > 1.0  # the tracking loop is slower than the fastest move
    assert against_the_fastest(c, s, fastest="zvd+lqr") == []
