"""gantrylab reproduce: the pipeline, the report's numbers, atomic output, the browser, animations."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from gantrylab.model.modes import normal_modes
from gantrylab.params import preset

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-logging=stderr",
    "--v=0",
]


@pytest.fixture(scope="module")
def full(reproduce_paper):
    """One full reproduce at the paper's parameters, shared by the tests of this module (a shared run of the
    session: tests/shared_runs.py)."""
    return reproduce_paper


@pytest.fixture(scope="module")
def short_rope(reproduce_short_rope):
    """``reproduce --set l=0.3`` with the stages whose numbers depend on the rope length (a shared run)."""
    return reproduce_short_rope


def test_reproduce_completes_with_every_stage(full):
    _, out, summary, text, lines = full
    assert summary["exit_code"] == 0, summary["failed"]
    assert all(s["ok"] for s in summary["stages"].values())
    assert (out / "report.html").exists() and (out / "report.md").exists()
    assert json.loads((out / "summary.json").read_text())["exit_code"] == 0
    assert any(line.startswith("[19/19]") for line in lines)  # staged progress lines
    assert "Wrote" in text and "report.html" in text
    for f in summary["files"]:  # the listing is what is on disk
        assert (out / f).exists(), f
    pngs = [f for f in summary["files"] if f.endswith(".png") and "_frame_" not in f]
    assert pngs and all(f[:-4] + ".svg" in summary["files"] for f in pngs)  # every figure PNG and SVG
    assert (out / "animation" / "free.gif").exists() and (out / "animation" / "closed_loop.gif").exists()


def _csv_of(out: Path, figure: str) -> Path | None:
    """The CSV beside a figure: ``stem.csv``, or the run's CSV for a figure of one of its signals
    (``free_theta.png`` beside ``free.csv``, ``open-loop_overlay.png`` beside ``open-loop.csv``)."""
    stem = figure[:-4]
    for cand in (stem, stem.rsplit("_", 1)[0]):
        if (out / f"{cand}.csv").exists():
            return out / f"{cand}.csv"
    return None


def test_every_figure_has_its_data_beside_it(full):
    _, out, summary, _, _ = full
    pngs = [f for f in summary["files"] if f.endswith(".png") and "_frame_" not in f]
    assert len(pngs) >= 30
    missing = [f for f in pngs if _csv_of(out, f) is None]
    assert missing == []
    headers = {
        "energy/energy_surface.csv": "theta [rad],x [m],U [J]",
        "energy/energy_contours.csv": "theta [rad],x [m],U [J]",
        "modes/modal_decomposition.csv": "run,t [s],theta [rad],x [m],xi1 [kg^1/2 m],xi2 [kg^1/2 m]",
        "stability_paper/eigenvalues.csv": "kind,re [1/s],im [rad/s]",
        "stability_tuned/long_run.csv": (out / "closed_loop_tuned" / "closed_loop.csv").read_text().splitlines()[0],
        "compare/overlay_light_d0.5.csv": "controller,t [s],x [m],theta [rad],F [N]",
    }
    for rel, header in headers.items():
        assert (out / rel).read_text().splitlines()[0] == header, rel
        assert rel in summary["files"]
    # the energy grid is the surface's: every point, U from the model
    d = np.loadtxt(out / "energy" / "energy_surface.csv", delimiter=",", skiprows=1)
    e = summary["stages"]["energy"]["grid"]
    assert d.shape == (e["theta_rad"][2] * e["x_m"][2], 3)
    assert d[:, 2].min() == pytest.approx(summary["stages"]["energy"]["U_min_J"], rel=1e-15)


def test_numbers_follow_the_parameters(short_rope):
    """--set l=0.3: the report's frequencies are those of l = 0.3, not the paper's l = 0.2."""
    params, out, summary, _, _ = short_rope
    w_short = normal_modes(params).omega
    w_paper = normal_modes(preset("paper")).omega
    got = np.array(summary["findings"]["modes"]["omega_rad_s"])
    np.testing.assert_allclose(got, w_short, rtol=1e-12)
    rel = np.abs(got - w_paper) / w_paper
    assert rel[0] > 0.15 and rel[1] > 0.005  # pendulum mode -17 %, spring mode -1.3 %
    page = (out / "report.html").read_text()
    md = (out / "report.md").read_text()
    for w in w_short:
        assert f"{w:.5f}" in page and f"{w:.5f}" in md
    # outside the audit (which is always at Table 1, by design) the paper's values are gone
    head, _, rest = page.partition('<h2 id="audit">')
    _, _, tail = rest.partition("<h2")
    for w in w_paper:
        assert f"{w:.5f}" not in head + tail
    # Table 1 shows the change; the derived x(0) on the level 0 follows sqrt(2 g l B / K)
    assert "CHANGED" in page
    p = params
    x0 = np.sqrt(2 * p.g * p.l * (p.m1 + p.m2 / 2) / p.K)
    assert summary["findings"]["initial_condition"]["x0_m"] == pytest.approx(x0, rel=1e-12)
    assert f"{x0:.6f}" in page


def test_summary_states_the_paper_gains_plainly(full):
    _, out, summary, _, _ = full
    pg = summary["findings"]["paper_gains"]
    st = summary["stages"]["stability (paper gains)"]
    assert pg["max_real_part_1_s"] == st["max_real_part"]
    page = (out / "report.html").read_text()
    if not pg["stable"]:
        assert "UNSTABLE" in page and f"{pg['max_real_part_1_s']:+.3f} 1/s" in page
    assert summary["findings"]["tuned_gains"]["stable"]


def test_beyond_the_paper_section_is_computed_in_the_run(full):
    """Section 8: the comparison's table, figures and conclusions come from the stage's own summary."""
    _, out, summary, _, _ = full
    bp = summary["stages"]["beyond the paper"]
    page = (out / "report.html").read_text()
    md = (out / "report.md").read_text()
    assert 'id="beyond"' in page and "## 8. Beyond the paper" in md
    for line in bp["conclusions"]["lines"]:
        assert line in md
    rows = [r for r in bp["rows"] if r["status"] == "ok" and r["plant"] == "nominal"]
    assert rows and {r["crane"] for r in rows} == {"paper", "light"}
    for key, opt in bp["optima"].items():
        if key.endswith("/nominal"):
            assert f"T* = {opt['nominal_s']:.3f} s" in md
    for r in rows:
        if r["move_time_s"] is not None:
            assert f"{r['move_time_s']:.3f}" in md
    for f in bp["files"]:
        assert (out / f).exists(), f
    assert "Controllers compared, light crane, 0.5 m" in page and "Robustness, paper crane, 0.5 m" in page
    assert summary["findings"]["beyond_the_paper"]["fastest_nominal"]


def test_html_is_self_contained(full):
    _, out, _, _, _ = full
    page = (out / "report.html").read_text()
    assert "<script" not in page
    assert not re.search(r'(src|href)="(https?:)?//', page)
    assert "Content-Security-Policy" in page
    assert page.count('src="data:image/png;base64,') >= 25
    assert 'src="data:image/svg+xml;base64,' in page and 'src="data:image/gif;base64,' in page


def _chromium(tmp_path: Path, page: Path, *extra: str) -> tuple[str, list[str]]:
    """Load a page; return chromium's stderr and the URLs the page (not the browser) requested."""
    profile = tmp_path / f"profile-{page.stem}"
    netlog = tmp_path / f"net-{page.stem}.json"
    proc = subprocess.run(
        [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", f"--log-net-log={netlog}", *extra, page.resolve().as_uri()],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    log = json.loads(netlog.read_text())
    start = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    urls = [
        e["params"]["url"]
        for e in log["events"]
        if e["type"] == start
        and "url" in e.get("params", {})
        and e.get("params", {}).get("initiator") != "not an origin"
    ]  # browser-internal requests have none
    return proc.stderr, urls


def _console(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if ":CONSOLE" in line]


@pytest.mark.skipif(
    CHROMIUM is None,
    reason="chromium is not installed: apt-get install -y chromium "
    "(Debian/Ubuntu), then rerun to check the report in a browser",
)
def test_report_in_headless_chromium(full, tmp_path):
    _, out, _, _, _ = full
    # the checks catch a bad page: a console error and a network request
    bad = tmp_path / "bad.html"
    bad.write_text(
        '<!DOCTYPE html><html><body><script>console.error("boom")</script>'
        '<img src="http://example.invalid/x.png"></body></html>'
    )
    err, urls = _chromium(tmp_path, bad, "--dump-dom")
    assert any("boom" in line for line in _console(err))
    assert "http://example.invalid/x.png" in urls
    # the report: no console message, no request other than the file itself
    shot = tmp_path / "top.png"
    err, urls = _chromium(tmp_path, out / "report.html", f"--screenshot={shot}", "--window-size=1280,1600")
    assert _console(err) == []
    assert [u for u in urls if not u.startswith(("file:", "data:"))] == []
    assert shot.exists() and shot.stat().st_size > 10_000


def test_failed_stage_leaves_the_previous_report(tmp_path):
    from gantrylab.app.report.pipeline import MARKER, run_reproduce
    from gantrylab.app.report.stages import STAGES, Stage

    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER).write_text('{"written_by": "gantrylab reproduce", "entries": ["report.html"]}')
    (out / "report.html").write_text("previous")

    def broken(ctx, deps):
        raise ValueError("the model exploded")

    stages = (
        next(s for s in STAGES if s.name == "open loop"),
        Stage("broken", "broken", broken),
        Stage("after broken", "x", broken, after=("broken",)),
    )
    summary, text = run_reproduce(preset("paper"), out, quiet=True, stages=stages, workers=1)
    assert summary["exit_code"] == 1
    assert summary["failed"]["broken"] == "ValueError: the model exploded"
    assert "skipped" in summary["failed"]["after broken"]
    assert "broken: ValueError: the model exploded" in text
    assert (out / "report.html").read_text() == "previous"
    assert (tmp_path / "out.failed" / "open_loop" / "open_loop.csv").exists()
    assert not list(tmp_path.glob(".out.partial-*"))


def test_refuses_to_replace_a_foreign_folder(tmp_path):
    from gantrylab.app.report.pipeline import run_reproduce
    from gantrylab.errors import OutputError

    (tmp_path / "mine.txt").write_text("keep")
    with pytest.raises(OutputError, match="not written by gantrylab reproduce"):
        run_reproduce(preset("paper"), tmp_path, quiet=True)
    assert (tmp_path / "mine.txt").read_text() == "keep"
