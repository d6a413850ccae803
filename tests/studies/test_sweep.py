"""Monte-Carlo and grid sweeps (gantrylab.studies.sweep): design, validation, chunks, resume, summary, Dask.

The runs are short (tuned gains on a 2 s move, 6 s each) so that the file takes seconds once the
kernels are compiled (the session's shared run compiles them in a fresh cache: tests/shared_runs.py).
"""

from __future__ import annotations

import copy
import inspect
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from gantrylab.app.commands.sweep import main as sweep_main
from gantrylab.app.jobs.sweep import run_sweep
from gantrylab.errors import ConfigFileError, OptionError, OutputError
from gantrylab.studies.sweep import draw_design, load_spec, read_manifest, read_rows, spec_from_mapping, summarize
from gantrylab.studies.sweep import execute as sweep_execute
from gantrylab.studies.sweep.store import chunk_path
from gantrylab.studies.sweep.summary import metric_stats

ROOT = Path(__file__).resolve().parents[2]

#: A small sweep: 2 grid points (force limit) x 48 draws (l, m1) = 96 runs, 6 chunks of 16.
BASE = {
    "title": "test sweep",
    "runs": 48,
    "seed": 7,
    "chunk_size": 16,
    "t_end": 6.0,
    "sway_bound_deg": 0.005,
    "gains": "tuned",
    "path": {"T": 2.0, "alpha": 3.0},
    "vary": {
        "l": {"dist": "uniform", "scale": [0.8, 1.2]},
        "m1": {"dist": "normal", "rel_std": 0.15, "low": 0.05},
        "limit": [1.6, 3.0],
    },
}


def spec_of(**changes):
    data = copy.deepcopy(BASE)
    for k, v in changes.items():
        if v is None:
            data.pop(k, None)
        else:
            data[k] = v
    return spec_from_mapping(data)


def toml_text(data: dict) -> str:
    """A TOML file for a spec mapping (enough for the specs of these tests)."""

    def value(v):
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{json.dumps(k)} = {value(x)}" for k, x in v.items()) + " }"
        return repr(v)

    lines = [f"{k} = {value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{json.dumps(s)} = {value(x)}" for s, x in v.items()]
    return "\n".join(lines) + "\n"


def bits(df) -> dict:
    """Every column's raw bytes (bitwise comparison, NaN included)."""
    return {c: (str(df[c].dtype), df[c].to_numpy().tobytes()) for c in df.columns}


def chunk_files(out: Path) -> list[Path]:
    return sorted((out / "chunks").glob("chunk-*.parquet"))


def file_ids(paths) -> dict:
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns, p.stat().st_size) for p in paths}


@pytest.fixture(scope="session")
def warm(fast_kernels):
    """The compiled kernels, before a test or a process it starts runs them."""
    return fast_kernels


@pytest.fixture(scope="module")
def reference(warm, tmp_path_factory):
    """The BASE sweep run once, synchronously: (spec, out folder, rows)."""
    out = tmp_path_factory.mktemp("sweep") / "ref"
    spec = spec_of()
    res = run_sweep(spec, out, scheduler="sync", progress=False, figures=False)
    return spec, out, res.data


# --------------------------------------------------------------------------- design
def test_lhs_one_sample_per_stratum_in_every_dimension():
    spec = spec_of(
        runs=500,
        vary={
            "l": {"dist": "uniform", "low": 0.15, "high": 0.25},
            "b2": {"dist": "loguniform", "low": 0.1, "high": 10.0},
            "m1": {"dist": "normal", "mean": 0.09, "std": 0.01, "low": 0.06},
            "z0.x": {"dist": "normal", "mean": 0.0, "std": 0.01, "low": -1.0, "high": 1.0},
        },
    )
    d = draw_design(spec)
    cdfs = {
        "l": stats.uniform(0.15, 0.1).cdf(d.columns["l"]),
        "b2": stats.loguniform(0.1, 10.0).cdf(d.columns["b2"]),
        "m1": stats.truncnorm((0.06 - 0.09) / 0.01, np.inf, loc=0.09, scale=0.01).cdf(d.columns["m1"]),
        "z0.x": stats.norm(0.0, 0.01).cdf(d.columns["z0.x"]),
    }
    for name, u in cdfs.items():
        strata = np.floor(u * 500).astype(int)
        assert np.array_equal(np.sort(strata), np.arange(500)), name
    iid = draw_design(spec_of(runs=500, sampling="iid", vary={"l": {"dist": "uniform", "low": 0.15, "high": 0.25}}))
    strata = np.floor(stats.uniform(0.15, 0.1).cdf(iid.columns["l"]) * 500).astype(int)
    assert np.unique(strata).size < 500  # independent draws leave strata empty


def test_distributions_stay_in_range_and_have_the_right_moments():
    n = 200_000
    spec = spec_of(
        runs=n,
        chunk_size=1000,
        sampling="iid",
        vary={
            "l": {"dist": "uniform", "low": 0.15, "high": 0.25},
            "b2": {"dist": "loguniform", "low": 0.1, "high": 10.0},
            "z0.x": {"dist": "normal", "mean": 0.01, "std": 0.002, "low": -1.0, "high": 1.0},
            "m1": {"dist": "normal", "mean": 0.09, "std": 0.02, "low": 0.07, "high": 0.12},
        },
    )
    c = draw_design(spec).columns
    assert c["l"].min() >= 0.15 and c["l"].max() <= 0.25
    assert abs(c["l"].mean() - 0.2) < 5 * (0.1 / np.sqrt(12)) / np.sqrt(n)
    logb = np.log(c["b2"])
    assert c["b2"].min() >= 0.1 and c["b2"].max() <= 10.0
    assert abs(logb.mean() - 0.0) < 5 * (np.log(100) / np.sqrt(12)) / np.sqrt(n)
    x = c["z0.x"]
    assert abs(x.mean() - 0.01) < 5 * 0.002 / np.sqrt(n)
    assert abs(x.std(ddof=1) - 0.002) < 5 * 0.002 / np.sqrt(2 * n)
    assert abs(stats.skew(x)) < 5 * np.sqrt(6 / n)
    m = c["m1"]
    law = stats.truncnorm((0.07 - 0.09) / 0.02, (0.12 - 0.09) / 0.02, loc=0.09, scale=0.02)
    assert m.min() >= 0.07 and m.max() <= 0.12
    assert abs(m.mean() - law.mean()) < 5 * law.std() / np.sqrt(n)
    assert abs(m.std(ddof=1) - law.std()) < 0.01 * law.std()


def test_grid_is_the_cartesian_product_crossed_with_the_same_draws():
    spec = spec_of(
        runs=5,
        vary={
            "limit": {"dist": "grid", "low": 1.0, "high": 3.0, "num": 3},
            "l": {"dist": "uniform", "low": 0.15, "high": 0.25},
            "x.kp": {"dist": "grid", "values": [1000.0, 1500.0]},
        },
    )
    d = draw_design(spec)
    assert spec.n_grid == 6 and spec.n_runs == d.n == 30
    assert spec.grid_fields == ("limit", "x.kp") and spec.random_fields == ("l",)
    # the first grid field is the outermost, each grid point holds the 5 draws
    expect = [(a, b) for a in (1.0, 2.0, 3.0) for b in (1000.0, 1500.0) for _ in range(5)]
    assert list(zip(d.columns["limit"], d.columns["x.kp"])) == expect
    draws = d.columns["l"].reshape(6, 5)
    assert np.all(draws == draws[0]) and np.unique(draws[0]).size == 5
    assert np.array_equal(d.grid_point, np.repeat(np.arange(6), 5))
    assert np.array_equal(d.sample, np.tile(np.arange(5), 6))
    # a grid alone: the sweep is the grid (no runs, no seed); geomspace and relative forms
    g = spec_of(
        runs=None,
        seed=None,
        vary={
            "b2": {"dist": "grid", "low": 0.1, "high": 10.0, "num": 3, "log": True},
            "l": {"dist": "grid", "scale": [0.5, 1.0], "num": 2},
            "M": [0.5],
        },
    )
    dg = draw_design(g)
    assert g.n_runs == 6 and g.runs is None
    np.testing.assert_allclose(np.unique(dg.columns["b2"]), [0.1, 1.0, 10.0], rtol=1e-15)
    np.testing.assert_allclose(np.unique(dg.columns["l"]), [0.1, 0.2], rtol=1e-15)
    assert np.all(dg.columns["M"] == 0.5)


def test_design_is_deterministic_and_each_field_has_its_own_stream():
    a, b = draw_design(spec_of()), draw_design(spec_of())
    assert a.sha256() == b.sha256()
    assert all(np.array_equal(a.columns[k], b.columns[k]) for k in a.columns)
    other = draw_design(spec_of(seed=8))
    assert not np.array_equal(a.columns["l"], other.columns["l"])
    more = copy.deepcopy(BASE["vary"])
    more["b2"] = {"dist": "uniform", "scale": [0.5, 2.0]}
    c = draw_design(spec_of(vary=more))
    assert np.array_equal(c.columns["l"], a.columns["l"]) and np.array_equal(c.columns["m1"], a.columns["m1"])
    assert spec_of(chunk_size=5).spec_hash == spec_of().spec_hash  # chunking is not part of the rows' identity
    assert spec_of(sway_bound_deg=1.0).spec_hash == spec_of().spec_hash
    assert spec_of(seed=8).spec_hash != spec_of().spec_hash


def test_relative_ranges_follow_the_base_value_and_its_sign():
    spec = spec_of(
        vary={"theta.kd": {"dist": "uniform", "scale": [0.5, 1.5]}, "l": {"dist": "normal", "rel_std": 0.1, "low": 0.1}}
    )
    kd = spec.base_values()["theta.kd"]
    assert kd < 0
    assert (spec.vary["theta.kd"].low, spec.vary["theta.kd"].high) == (1.5 * kd, 0.5 * kd)
    assert spec.vary["l"].mean == 0.2 and spec.vary["l"].std == pytest.approx(0.02, rel=1e-15)


def test_the_example_config_is_valid():
    spec = load_spec(ROOT / "examples" / "sweep_example.toml")
    assert spec.n_runs == spec.n_grid * spec.runs and spec.n_chunks >= 2
    assert spec.grid_fields == ("limit",) and spec.gains_source == "tuned"
    draw_design(spec)


# --------------------------------------------------------------------------- validation
V = BASE["vary"]
BAD = [
    ({"runz": 5}, ConfigFileError, ["unknown key 'runz'", "allowed: title, runs"]),
    (
        {"vary": {**V, "l": {"dist": "gaussian"}}},
        ConfigFileError,
        ["vary.l.dist = 'gaussian' is unknown", "allowed: uniform, loguniform, normal, grid"],
    ),
    (
        {"vary": {"l": {"dist": "uniform", "low": 0.3, "high": 0.2}}},
        ConfigFileError,
        ["vary.l: low = 0.3 must be < high = 0.2"],
    ),
    (
        {"vary": {"l": {"dist": "uniform", "low": -0.1, "high": 0.2}}},
        ConfigFileError,
        ["vary.l:", "out of range of l (pendulum length", "allowed: a finite number in [0.001, 1000]"],
    ),
    ({"vary": {"l": {"dist": "uniform", "low": 0.1}}}, ConfigFileError, ["vary.l: missing high"]),
    (
        {"vary": {"l": {"dist": "uniform", "low": 0.1, "high": 0.2, "mean": 1}}},
        ConfigFileError,
        ["vary.l: unknown key 'mean'", "allowed: dist, low, high, scale"],
    ),
    (
        {"vary": {"m1": {"dist": "normal", "std": 0.01}}},
        ConfigFileError,
        ["vary.m1: an untruncated normal", "m1 (sphere (payload) mass [kg])", "add low"],
    ),
    (
        {"vary": {"m1": {"dist": "normal", "std": 0.01, "rel_std": 0.1, "low": 0.01}}},
        ConfigFileError,
        ["vary.m1: give exactly one of std"],
    ),
    (
        {"vary": {"b2": {"dist": "loguniform", "low": 0.0, "high": 1.0}}},
        ConfigFileError,
        ["vary.b2: loguniform needs 0 < low"],
    ),
    ({"vary": {"x.kpp": [1.0]}}, ConfigFileError, ["vary: unknown key 'x.kpp'", "allowed: M, m1"]),
    ({"vary": {"l": []}}, ConfigFileError, ["vary.l.values = []", "non-empty list"]),
    ({"vary": {"l": [0.2, 0.2]}}, ConfigFileError, ["vary.l.values", "repeats a value"]),
    ({"vary": {"l": 0.2}}, ConfigFileError, ["vary.l = 0.2 is invalid", "a list of grid values"]),
    ({"vary": {}}, ConfigFileError, ["vary is empty"]),
    ({"vary": None}, ConfigFileError, ["vary is missing"]),
    (
        {"vary": {"limit": {"dist": "uniform", "scale": [0.5, 2.0]}}, "gains": "paper"},
        ConfigFileError,
        ["vary.limit: scale needs a finite nonzero base value", "limit = inf", "give low and high"],
    ),
    ({"runs": None}, ConfigFileError, ["runs is missing", "allowed: an integer >= 1"]),
    ({"runs": 0}, ConfigFileError, ["runs = 0 is invalid; allowed: an integer >= 1"]),
    ({"runs": 2.5}, ConfigFileError, ["runs = 2.5 is invalid"]),
    ({"seed": None}, ConfigFileError, ["seed is missing", "an integer >= 0"]),
    ({"seed": -1}, ConfigFileError, ["seed = -1 is invalid; allowed: an integer >= 0"]),
    ({"vary": {"l": [0.15, 0.2]}}, ConfigFileError, ["runs = 48 is not allowed", "every field of [vary] is a grid"]),
    ({"sampling": "sobol"}, ConfigFileError, ["sampling = 'sobol' is unknown; allowed: lhs, iid"]),
    ({"t_end": 4.0}, ConfigFileError, ["t_end = 4 s is too short", "allowed: t_end > 5 s"]),
    ({"t_end": -1}, ConfigFileError, ["t_end = -1 is invalid; allowed: a finite number in (0, 1e6] [s] (11.6 days"]),
    ({"chunk_size": 0}, ConfigFileError, ["chunk_size = 0 is invalid; allowed: an integer >= 1"]),
    ({"chunk_size": 1, "runs": 6000}, ConfigFileError, ["chunk_size = 1 gives 12000 chunks", "at most 10000"]),
    ({"sway_bound_deg": None}, ConfigFileError, ["sway_bound_deg is missing", "[deg]"]),
    ({"sway_bound_deg": -0.5}, ConfigFileError, ["sway_bound_deg = -0.5 is invalid; allowed: a finite number > 0"]),
    ({"gains": "fancy"}, ConfigFileError, ["gains = 'fancy' is unknown; allowed: paper, tuned"]),
    ({"crane": {"preset": "nope"}}, ConfigFileError, ["crane.preset = 'nope' is unknown; allowed: paper"]),
    ({"crane": {"preset": "paper", "mass": 1.0}}, ConfigFileError, ["crane: unknown key 'mass'"]),
    ({"crane": {"preset": "paper", "l": -1.0}}, ConfigFileError, ["crane:", "l (pendulum length"]),
    ({"config": "half"}, ConfigFileError, ["config = 'half' is unknown; allowed: forced, full"]),
    ({"path": {"T": -1}}, ConfigFileError, ["path.T = -1 is invalid; allowed: a finite number in (0, 1e6] [s]"]),
    ({"path": {"speed": 1}}, ConfigFileError, ["path: unknown key 'speed'; allowed: d, T, alpha"]),
    ({"z0": {"y": 1}}, ConfigFileError, ["z0: unknown key 'y'; allowed: theta, theta_dot, x, x_dot"]),
]


@pytest.mark.parametrize("change, error, parts", BAD, ids=[", ".join(map(str, c)) for c, _, _ in BAD])
def test_bad_specs_name_the_key_and_the_allowed_values(change, error, parts):
    with pytest.raises(error) as exc:
        spec_of(**change)
    msg = str(exc.value)
    assert "\n" not in msg
    for p in parts:
        assert p in msg, (p, msg)


def test_an_invalid_combination_is_caught_when_the_design_is_drawn():
    spec = spec_of(
        vary={"r": {"dist": "uniform", "low": 0.01, "high": 0.19}, "l": {"dist": "uniform", "low": 0.15, "high": 0.25}}
    )
    with pytest.raises(ConfigFileError, match=r"vary: run \d+ has r = .* >= l = .*; allowed: r < l"):
        draw_design(spec)


def test_spec_files_errors(tmp_path):
    with pytest.raises(ConfigFileError, match="does not exist"):
        load_spec(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("runs = [1,\n")
    with pytest.raises(ConfigFileError, match="is not valid TOML"):
        load_spec(bad)
    bad.write_text(toml_text({**BASE, "sampling": "sobol"}))
    with pytest.raises(ConfigFileError, match=r"sweep file '.*bad.toml': sampling = 'sobol' is unknown"):
        load_spec(bad)
    # nested tables [vary.x] kp = ... are the dotted names; a gains file is relative to the spec
    (tmp_path / "g.toml").write_text(
        "[x]\nkp = 1500.0\nki = 300.0\nkd = 25.0\n[theta]\nkp = -5.0\nki = 0.0\nkd = -2.5\n[loop]\nlimit = 2.0\n"
    )
    good = tmp_path / "good.toml"
    good.write_text(
        toml_text({**{k: v for k, v in BASE.items() if k != "vary"}, "gains": "g.toml"})
        + '[vary.x]\nkp = { dist = "uniform", scale = [0.9, 1.1] }\n'
    )
    spec = load_spec(good)
    assert list(spec.vary) == ["x.kp"] and spec.vary["x.kp"].low == pytest.approx(1350.0)
    assert spec.gains.x.kp == 1500.0 and spec.gains.limit == 2.0
    # the crane from a parameter file, relative to the spec
    (tmp_path / "crane.toml").write_text('preset = "paper"\nl = 0.3\n')
    good.write_text(toml_text({**BASE, "crane": "crane.toml"}))
    assert load_spec(good).params.l == 0.3 and load_spec(good).vary["l"].high == pytest.approx(0.36)


# --------------------------------------------------------------------------- running
def test_rows_do_not_depend_on_chunking_and_equal_one_batch(reference, tmp_path):
    from gantrylab.fast import simulate_batch

    spec, out, df = reference
    assert len(df) == spec.n_runs == 96 and np.array_equal(df["run_index"], np.arange(96))
    assert (df["status"] == 1).all()
    # one simulate_batch call over the whole design gives the same rows, bit for bit
    d = draw_design(spec)
    res = simulate_batch(
        spec.params,
        spec.gains,
        spec.path,
        (0.0, spec.t_end),
        vary=d.columns,
        z0=spec.z0,
        config=spec.config,
        rtol=spec.rtol,
        atol=spec.atol,
        dt=spec.dt,
        on_failure="nan",
    )
    for k, v in {**res.inputs, **res.metrics}.items():
        assert df[k].to_numpy().tobytes() == v.tobytes(), k
    # another chunking (19: a last chunk of one run), and the in-process kernel on 2 threads
    res19 = run_sweep(
        spec_of(chunk_size=19), tmp_path / "c19", scheduler="sync", workers=2, progress=False, figures=False
    )
    assert res19.chunks_total == 6 and len(read_rows(tmp_path / "c19", 6)) == 96
    assert bits(res19.data) == bits(df)
    # the same chunking again: the same files, byte for byte
    again = run_sweep(spec, tmp_path / "again", scheduler="sync", progress=False, figures=False)
    assert bits(again.data) == bits(df)
    for a, b in zip(chunk_files(out), chunk_files(tmp_path / "again"), strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name
    man = read_manifest(out)
    assert man["complete"] and man["spec_hash"] == spec.spec_hash and man["n_chunks"] == 6
    assert [c["rows"] for c in man["chunks"]] == [16] * 6 and all(c["status"] == "done" for c in man["chunks"])
    assert man["versions"]["pyarrow"] and man["engine"]["kernel"].startswith("forced_")


def test_summary_matches_a_direct_numpy_computation(warm, tmp_path):
    # the paper's gains: many runs never settle (inf), a real test of the definitions
    spec = spec_of(
        gains="paper",
        runs=40,
        chunk_size=40,
        sway_bound_deg=0.66,
        vary={"l": {"dist": "uniform", "scale": [0.75, 1.25]}, "b2": {"dist": "uniform", "scale": [0.5, 2.0]}},
    )
    res = run_sweep(spec, tmp_path / "s", scheduler="sync", progress=False, figures=False)
    df = res.data.copy()
    # make a few runs "failed" to check how failures count
    failed = [3, 17, 29]
    from gantrylab.fast import METRIC_NAMES

    df.loc[failed, "status"] = 3
    df.loc[failed, list(METRIC_NAMES)] = np.nan
    s = summarize(df, spec)
    ok = df["status"].to_numpy() == 1
    assert s["runs"] == 40 and s["failed"] == 3 and s["failures_by_status"] == {"3 diverged (non-finite state)": 3}
    settle = df["settling_time_s"].to_numpy()[ok]
    assert np.isinf(settle).any() and np.isfinite(settle).any()
    for m in METRIC_NAMES:
        v = df[m].to_numpy()[ok]
        v = v[~np.isnan(v)]
        fin = v[np.isfinite(v)]
        got = s["metrics"][m]
        assert got["n"] == v.size and got["n_infinite"] == v.size - fin.size, m
        for key, ref in (("mean", np.mean(fin)), ("std", np.std(fin, ddof=1)), ("min", fin.min()), ("max", fin.max())):
            assert got[key] == ref, (m, key)
        for key, q in (("q05", 0.05), ("q50", 0.5), ("q95", 0.95)):
            ref = np.sort(v)[int(np.ceil(q * v.size)) - 1]  # inverted CDF, by hand
            assert got[key] == (ref if np.isfinite(ref) else None), (m, key)
    res_deg = df["residual_sway_deg"].to_numpy()
    k = int(np.sum(ok & (res_deg <= 0.66)))
    w = s["within_sway_bound"]
    assert 0 < k < 37 and w["count"] == k and w["fraction"] == k / 40
    lo, hi = stats.binomtest(k, 40).proportion_ci(method="wilson")
    assert w["ci95"] == [lo, hi]
    # the written summary is strict JSON (no NaN / Infinity) and agrees
    text = (tmp_path / "s" / "summary.json").read_text()
    written = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))
    assert written["metrics"]["max_sway_deg"]["q50"] == res.summary["metrics"]["max_sway_deg"]["q50"]
    assert "| `settling_time_s` | s | 40 |" in (tmp_path / "s" / "summary.md").read_text()
    csv_rows = (tmp_path / "s" / "summary.csv").read_text().splitlines()
    assert csv_rows[0].startswith("metric,unit,n,n_infinite,mean") and len(csv_rows) == 1 + len(METRIC_NAMES)
    assert metric_stats(np.array([np.nan, 1.0]), np.array([False, False]))["n"] == 0


def test_an_existing_sweep_or_foreign_folder_is_never_overwritten(reference, tmp_path):
    spec, out, _ = reference
    before = file_ids([*chunk_files(out), out / "manifest.json"])
    with pytest.raises(OutputError, match=r"already holds a sweep; continue it with --resume, or choose a new --out"):
        run_sweep(spec, out, scheduler="sync", progress=False, figures=False)
    assert file_ids([*chunk_files(out), out / "manifest.json"]) == before
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    for resume in (False, True):
        with pytest.raises(OutputError, match="is not empty and holds no sweep"):
            run_sweep(spec, foreign, scheduler="sync", resume=resume, progress=False, figures=False)
    assert sorted(p.name for p in foreign.iterdir()) == [".lock", "notes.txt"]
    from gantrylab.studies.sweep.store import sweep_lock

    with sweep_lock(tmp_path / "busy"):  # another process writing there
        with pytest.raises(OutputError, match="another process is writing the sweep folder"):
            run_sweep(spec, tmp_path / "busy", scheduler="sync", progress=False, figures=False)
    afile = tmp_path / "afile"
    afile.write_text("x")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        run_sweep(spec, afile, scheduler="sync", progress=False, figures=False)


def test_resume_refuses_a_changed_spec_and_allows_a_new_bound(reference, tmp_path):
    spec, ref_out, df = reference
    out = tmp_path / "copy"
    shutil.copytree(ref_out, out)
    before = file_ids([*chunk_files(out)])
    for change, parts in (
        ({"runs": 50}, ["changed: runs (48 -> 50)", "restore it, or use a new --out"]),
        ({"vary": {**V, "l": {"dist": "uniform", "scale": [0.7, 1.2]}}}, ["changed: vary.l"]),
        ({"seed": 8}, ["changed: seed (7 -> 8)"]),
        ({"gains": "paper"}, ["changed: gains.limit, gains.theta, gains.x"]),
        ({"chunk_size": 32}, ["chunk_size = 32 differs", "(chunk_size = 16)"]),
    ):
        with pytest.raises(ConfigFileError) as exc:
            run_sweep(spec_of(**change), out, scheduler="sync", resume=True, progress=False, figures=False)
        for p in parts:
            assert p in str(exc.value), (p, str(exc.value))
    res = run_sweep(spec_of(sway_bound_deg=1.0), out, scheduler="sync", resume=True, progress=False, figures=False)
    assert res.chunks_computed == 0 and res.chunks_reused == 6 and res.runs_computed == 0
    assert res.summary["sway_bound_deg"] == 1.0
    assert json.loads((out / "summary.json").read_text())["sway_bound_deg"] == 1.0
    assert bits(res.data) == bits(df)
    assert file_ids(chunk_files(out)) == before


def test_resume_rejects_a_damaged_chunk_recomputes_a_missing_one_adopts_an_unlisted_one(reference, tmp_path):
    spec, ref_out, df = reference
    out = tmp_path / "copy"
    shutil.copytree(ref_out, out)
    p2 = chunk_path(out, 2)
    good = p2.read_bytes()
    damaged = bytearray(good)
    damaged[len(damaged) // 2] ^= 0xFF
    p2.write_bytes(bytes(damaged))
    with pytest.raises(
        OutputError,
        match=r"chunk-00002.parquet' does not match its checksum .* delete it and run "
        r"again with --resume",
    ):
        run_sweep(spec, out, scheduler="sync", resume=True, progress=False, figures=False)
    p2.write_bytes(good)
    # chunk 4 deleted (recomputed), chunk 1 written but not yet listed (a kill between the two writes),
    # a temporary file of an interrupted write (removed, never taken as a chunk)
    chunk_path(out, 4).unlink()
    man = json.loads((out / "manifest.json").read_text())
    man["chunks"][1] = {k: v for k, v in man["chunks"][1].items() if k in ("index", "file", "start", "rows")}
    man["chunks"][1]["status"] = "pending"
    (out / "manifest.json").write_text(json.dumps(man))
    tmp = out / "chunks" / ".chunk-00005.parquet.k2j3h4.tmp"
    tmp.write_bytes(good[:100])
    kept = file_ids([chunk_path(out, k) for k in (0, 1, 2, 3, 5)])
    res = run_sweep(spec, out, scheduler="sync", resume=True, progress=False, figures=False)
    assert res.chunks_computed == 1 and res.chunks_reused == 5 and res.runs_computed == 16
    assert any("chunk 4 was finished but" in n for n in res.notes)
    assert any("adopted 1 complete chunk" in n for n in res.notes)
    assert any("removed 1 unfinished temporary" in n for n in res.notes)
    assert not tmp.exists()
    assert file_ids([chunk_path(out, k) for k in (0, 1, 2, 3, 5)]) == kept
    assert bits(res.data) == bits(df)
    man = read_manifest(out)
    assert all(c["status"] == "done" and c["sha256"] for c in man["chunks"])


def test_local_dask_cluster_gives_the_synchronous_rows(reference, tmp_path):
    spec, _, df = reference
    res = run_sweep(spec, tmp_path / "dask", workers=2, progress=False, figures=False)
    assert res.scheduler == "local cluster, 2 worker thread(s)" and res.chunks_computed == 6
    assert bits(res.data) == bits(df)


def test_an_existing_scheduler_by_address(reference, tmp_path, monkeypatch):
    from distributed import LocalCluster

    spec, _, df = reference
    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, protocol="tcp", dashboard_address=None, scheduler_port=0
    ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://")
        with pytest.raises(OptionError, match="--workers applies to the local cluster"):
            run_sweep(spec, tmp_path / "w", scheduler=address, workers=2, progress=False, figures=False)
        res = run_sweep(spec, tmp_path / "addr", scheduler=address, progress=False, figures=False)
    assert res.scheduler == f"scheduler {address}"
    assert bits(res.data) == bits(df)
    monkeypatch.setattr(sweep_execute, "CONNECT_TIMEOUT_S", 0.5)
    with pytest.raises(OptionError, match=r"--scheduler 'tcp://127.0.0.1:9': cannot connect"):
        run_sweep(spec, tmp_path / "none", scheduler="tcp://127.0.0.1:9", progress=False, figures=False)
    with pytest.raises(OptionError, match="--scheduler '' is invalid; allowed: local, sync"):
        run_sweep(spec, tmp_path / "none", scheduler="", progress=False, figures=False)


# --------------------------------------------------------------------------- the kill test
def test_a_killed_sweep_resumes_to_the_uninterrupted_result(warm, tmp_path):
    """SIGKILL a sweep of 120 chunks after a few are written; --resume gives the same files, row for row."""
    data = {**BASE, "runs": 300, "chunk_size": 5, "vary": {k: v for k, v in V.items()}}
    cfg = tmp_path / "kill.toml"
    cfg.write_text(toml_text(data))
    spec = load_spec(cfg)
    assert spec.n_chunks == 120
    ref = run_sweep(spec, tmp_path / "ref", scheduler="sync", progress=False, figures=False)

    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "gantrylab",
        "sweep",
        str(cfg),
        "--out",
        str(out),
        "--scheduler",
        "sync",
        "--no-figures",
        "--quiet",
    ]
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while len(chunk_files(out)) < 3:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no chunk written in time"
            time.sleep(0.002)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
    assert proc.returncode == -signal.SIGKILL

    # what the killed run left: complete chunks only (each equal to the uninterrupted one), a readable manifest
    left = chunk_files(out)
    assert 3 <= len(left) < 120, len(left)
    man = json.loads((out / "manifest.json").read_text())
    assert man["complete"] is False
    listed = [c["index"] for c in man["chunks"] if c["status"] == "done"]
    names = {p.name for p in left}
    assert all(f"chunk-{k:05d}.parquet" in names for k in listed)
    print(f"killed after {len(left)} chunk files ({len(listed)} listed in the manifest)")
    for p in left:
        assert p.read_bytes() == (tmp_path / "ref" / "chunks" / p.name).read_bytes(), p.name
    before = file_ids(left)

    done = subprocess.run(cmd + ["--resume", "--json"], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["chunks"] == {"total": 120, "computed": 120 - len(left), "reused": len(left)}
    assert file_ids(left) == before  # finished chunks were neither rewritten nor touched
    resumed = read_rows(out, 120)
    assert bits(resumed) == bits(ref.data)
    for a, b in zip(chunk_files(out), chunk_files(tmp_path / "ref"), strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name
    assert read_manifest(out)["complete"] is True
    assert not [p for p in (out / "chunks").iterdir() if p.name.startswith(".")]


# --------------------------------------------------------------------------- CLI, figures, imports
def test_cli_one_line_errors_and_json(warm, tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    cfg.write_text(toml_text({**BASE, "sampling": "sobol"}))
    assert sweep_main([str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("gantrylab: error: sweep file ")
    assert "sampling = 'sobol' is unknown; allowed: lhs, iid" in err and "Traceback" not in err
    with pytest.raises(SystemExit) as exc:
        sweep_main([str(cfg), "--workers", "0"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--workers: '0' is not an integer >= 1" in err

    data = {**BASE, "runs": 8, "chunk_size": 8, "vary": {"l": V["l"], "limit": V["limit"]}}
    cfg.write_text(toml_text(data))
    out = tmp_path / "fig"
    assert sweep_main([str(cfg), "--out", str(out), "--scheduler", "sync", "--json"]) == 0
    cap = capsys.readouterr()
    summary = json.loads(cap.out)
    assert cap.err == ""  # --json: no progress lines
    threads = math.prod(sweep_execute._threads(sweep_execute._cpu_count(), 2))  # by default a thread per core
    assert summary["runs"] == 16 and summary["chunks"]["computed"] == 2
    assert summary["scheduler"] == f"sync, {threads} thread(s)"
    for name in ("hist.png", "scatter-l.png", "scatter-limit.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (out / name).stat().st_size > 20_000
        assert str(out / name) in summary["files"]
    assert sweep_main([str(cfg), "--out", str(out), "--scheduler", "sync"]) == 2
    assert "continue it with --resume" in capsys.readouterr().err
    assert sweep_main([str(cfg), "--out", str(out), "--scheduler", "sync", "--resume", "--no-figures"]) == 0
    cap = capsys.readouterr()
    assert "(0 computed, 2 reused)" in cap.out and "residual sway within 0.005 deg" in cap.out


def test_progress_lines_on_stderr(warm, tmp_path, capsys):
    spec = spec_of(runs=8, chunk_size=4, vary={"l": V["l"]})
    run_sweep(spec, tmp_path / "p", scheduler="sync", resume=True, progress=True, figures=False)  # a new folder
    err = capsys.readouterr().err.splitlines()
    threads = math.prod(sweep_execute._threads(sweep_execute._cpu_count(), 2))
    assert err[0] == f"sweep: 2 of 2 chunks to compute (in this process, {threads} thread(s))"
    assert err[-1].startswith("sweep: 2/2 chunks, 8/8 runs, ") and err[-1].endswith(" runs/s")


def test_importing_the_package_is_light():
    code = (
        "import sys, gantrylab.studies.sweep; "
        "print(sorted(m for m in ('dask', 'distributed', 'numba', 'matplotlib', 'pyarrow') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def _documented(name, fn, doc):
    sig = inspect.signature(fn)
    for p in sig.parameters.values():
        if p.name in ("self", "cls") or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        assert f"{p.name} :" in doc or f"{p.name}," in doc or f", {p.name} :" in doc, (
            f"{name}: parameter {p.name!r} is not documented"
        )


def _sweep_api():
    import gantrylab.studies.sweep as sw

    for name in sw.__all__:
        obj = getattr(sw, name)
        if inspect.isfunction(obj):
            yield name, obj, inspect.getdoc(obj)
        elif inspect.isclass(obj):
            yield name, obj.__init__, inspect.getdoc(obj)
            for m, fn in inspect.getmembers(obj, inspect.isfunction):
                if not m.startswith("_") and fn.__qualname__.startswith(obj.__name__):
                    yield f"{name}.{m}", fn, inspect.getdoc(fn)


@pytest.mark.parametrize("name, fn, doc", list(_sweep_api()), ids=lambda v: v if isinstance(v, str) else "")
def test_public_api_is_documented(name, fn, doc):
    """As tests/test_api.py does for the top-level API: a docstring naming every parameter."""
    assert doc, f"{name} has no docstring"
    _documented(name, fn, doc)


def test_gantrylab_sweep_command(warm, tmp_path, capsys):
    """`gantrylab sweep` (the main CLI) runs a sweep, refuses to overwrite it, and resumes it.

    A sweep of two chunks: the command's dispatch and its refusal and resume do not depend on the size
    (the resume of the BASE sweep's chunks is tested on ``run_sweep`` above)."""
    from gantrylab.app.cli import main

    cfg = tmp_path / "s.toml"
    cfg.write_text(toml_text({**BASE, "runs": 8, "chunk_size": 8, "vary": {"l": V["l"], "limit": V["limit"]}}))
    out = tmp_path / "out"
    assert main(["sweep", str(cfg), "--out", str(out), "--scheduler", "sync", "--quiet", "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["chunks"] == {"total": 2, "computed": 2, "reused": 0} and (out / "manifest.json").exists()
    assert main(["sweep", str(cfg), "--out", str(out), "--scheduler", "sync", "--quiet"]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["sweep", str(cfg), "--out", str(out), "--scheduler", "sync", "--quiet", "--resume", "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["chunks"] == {"total": first["chunks"]["total"], "computed": 0, "reused": first["chunks"]["total"]}
    for key in ("runs", "succeeded", "metrics", "within_sway_bound", "spec_hash"):
        assert again[key] == first[key], key
