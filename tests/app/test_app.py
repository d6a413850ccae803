"""gantrylab app: the page in a real Chromium against the CLI's numbers, the server's routes, the command.

One server (in this process, on 127.0.0.1) and one browser serve the module.  The browser is Debian's
chromium driven by Playwright (``executable_path``: no browser download).
"""

from __future__ import annotations

import csv
import http.client
import json
import math
import os
import re
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import threading
import urllib.request
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from gantrylab.app.cli import main
from gantrylab.app.web import setup as S
from gantrylab.app.web.server import is_loopback, make_server

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
try:
    from playwright import sync_api as playwright
except ImportError:  # the server's and the command's tests still run
    playwright = None
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None or playwright is None,
    reason="needs chromium (apt-get install -y chromium) and playwright (the test extra: pip install -e '.[test]')",
)
SHOTS = Path(os.environ.get("GANTRYLAB_APP_SHOTS", "")) if os.environ.get("GANTRYLAB_APP_SHOTS") else None
DEG = 180.0 / math.pi


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = make_server("127.0.0.1", 0, out=tmp_path_factory.mktemp("app-out") / "saved")
    thread = threading.Thread(target=srv.serve_forever, daemon=True)
    thread.start()
    S.run({})  # the compiled kernel loaded, the model built: the browser sees a warm server
    yield srv
    srv.shutdown()
    srv.server_close()


@pytest.fixture(scope="module")
def browser():
    with playwright.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"])
        yield b
        b.close()


class Page:
    """A page of the app in a fresh context, with every request and console message it makes recorded."""

    def __init__(self, browser, url: str):
        self.ctx = browser.new_context(viewport={"width": 1400, "height": 1000})
        self.page = self.ctx.new_page()
        self.requests: list[str] = []
        self.console: list[str] = []
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.on("console", lambda m: self.console.append(f"{m.type}: {m.text}"))
        self.page.on("pageerror", lambda e: self.console.append(f"pageerror: {e}"))
        self.page.goto(url)
        self.settle()

    def settle(self) -> None:
        self.page.wait_for_function(
            "() => window.gantrylab.ready && window.gantrylab.runs > 0 && !window.gantrylab.busy"
        )

    def state(self, what: str):
        return self.page.evaluate(f"() => window.gantrylab.{what}")

    def set_field(self, name: str, text: str) -> None:
        runs = self.state("runs")
        if self.page.evaluate(f"() => document.getElementById('f-{name}').tagName") == "SELECT":
            self.page.select_option(f"#f-{name}", text)  # fires its change event
        else:
            self.page.fill(f"#f-{name}", text)
            self.page.dispatch_event(f"#f-{name}", "change")
        self.page.wait_for_function(f"() => window.gantrylab.runs > {runs} && !window.gantrylab.busy")

    def slide(self, name: str, value: float) -> None:
        runs = self.state("runs")
        self.page.fill(f"#s-{name}", repr(value))  # sets the range input and fires its input event
        self.page.wait_for_function(f"() => window.gantrylab.runs > {runs} && !window.gantrylab.busy")

    def metrics(self) -> dict[str, float]:
        cells = self.page.eval_on_selector_all(
            "#metrics tr[data-metric]", "rows => rows.map(r => [r.dataset.metric, r.cells[1].dataset.value])"
        )
        return {k: json.loads(v) for k, v in cells}

    def shot(self, path: Path) -> Path:
        self.page.screenshot(path=str(path), full_page=True)
        if SHOTS is not None:
            SHOTS.mkdir(parents=True, exist_ok=True)
            shutil.copy(path, SHOTS / path.name)
        return path

    def close(self) -> None:
        self.ctx.close()


def _cli_run(tmp_path: Path, gains: dict[str, float], capsys) -> tuple[dict, dict[str, list[float]]]:
    """``gantrylab simulate closed-loop --engine fast`` with these gains (a gains file): its JSON and CSV."""
    toml = tmp_path / "gains.toml"
    toml.write_text(
        "[x]\n"
        + "".join(f"{g} = {gains[f'{g}_x']!r}\n" for g in ("kp", "ki", "kd"))
        + "[theta]\n"
        + "".join(f"{g} = {gains[f'{g}_theta']!r}\n" for g in ("kp", "ki", "kd"))
    )
    out = tmp_path / "cli"
    capsys.readouterr()
    code = main(
        [
            "simulate",
            "closed-loop",
            "--engine",
            "fast",
            "--gains",
            str(toml),
            "--t-end",
            "20",
            "--out",
            str(out),
            "--json",
        ]
    )
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    with open(out / "closed_loop.csv") as f:
        rows = list(csv.reader(f))
    names = [h.split(" [")[0] for h in rows[0]]
    cols = {n: [float(r[i]) for r in rows[1:]] for i, n in enumerate(names)}
    return summary, cols


def _close(a, b, tol=1e-9) -> bool:
    return len(a) == len(b) and all(abs(x - y) <= tol * max(1.0, abs(y)) for x, y in zip(a, b))


@needs_chromium
def test_gain_change_matches_the_cli_offline_and_redraws_fast(server, browser, tmp_path, capsys):
    page = Page(browser, server.url)
    try:
        first = page.state("plotted['plot-x'].series.x")
        page.state("latencies.splice(0)")
        page.state("answerMs.splice(0)")
        start = float(page.page.input_value("#f-kp_x"))
        for k in range(1, 10):  # slider moves of kp_x within its range [0, 2 kp_x], each redrawn before the next
            page.slide("kp_x", start * (1 + 0.1 * k))
        latencies, answers = page.state("latencies"), page.state("answerMs")
        assert len(latencies) == 9
        median = statistics.median(latencies)
        with capsys.disabled():
            print(
                f"\nslider move to redrawn result, 20 s loop: median {median:.0f} ms, max {max(latencies):.0f} ms; "
                f"of it the request: median {statistics.median(answers):.0f} ms"
            )
        record = {"median_ms": median, "all_ms": latencies, "request_ms": answers}
        (tmp_path / "latency.json").write_text(json.dumps(record))
        assert median < 1000, latencies  # the figure (150 ms) is reported, not asserted on a loaded CI
        gains = {n: float(page.page.input_value(f"#f-{n}")) for n in S.GAIN_FIELDS}
        assert gains["kp_x"] == float(page.page.input_value("#s-kp_x"))
        assert abs(gains["kp_x"] - 1.9 * start) < 0.01 * start  # the last move, not clipped by the slider
        plotted = page.state("plotted")
        assert plotted["plot-x"]["series"]["x"] != first  # the plot changed
        summary, cols = _cli_run(tmp_path, gains, capsys)
        t = plotted["plot-x"]["t"]
        assert _close(t, cols["t"])
        assert _close(plotted["plot-x"]["series"]["x"], cols["x"])
        assert _close(plotted["plot-x"]["series"]["x*"], cols["x_ref"])
        assert _close(plotted["plot-theta"]["series"]["θ"], [v * DEG for v in cols["theta"]])
        assert _close(plotted["plot-F"]["series"]["F"], cols["F"])
        shown = page.metrics()
        cli = {**summary["metrics"], "max_real_part": summary["max_real_part"]}
        for key, value in shown.items():
            if value is None:
                assert cli[key] is None, key
            else:
                assert abs(value - cli[key]) <= 1e-9 * max(1.0, abs(cli[key])), (key, value, cli[key])
        assert len(shown) >= 10
        page.page.click("#play")  # the animation runs; nothing it does asks the network
        page.page.wait_for_timeout(300)
        page.shot(tmp_path / "app-closed-loop.png")
        assert any(u.endswith("/assets/app.js") for u in page.requests)  # the recorder sees the page's requests
        assert [u for u in page.requests if not u.startswith(server.url)] == []  # none leaves 127.0.0.1
        assert page.console == []
    finally:
        page.close()


@needs_chromium
def test_bad_value_shows_the_cli_message_and_keeps_the_result(server, browser, tmp_path, capsys):
    page = Page(browser, server.url)
    try:
        before = page.state("plotted")
        metrics = page.metrics()
        page.set_field("l", "-1")
        capsys.readouterr()
        assert main(["simulate", "closed-loop", "--engine", "fast", "--set", "l=-1", "--out", str(tmp_path)]) == 2
        cli_line = capsys.readouterr().err.strip()
        assert cli_line.startswith("gantrylab: error: ")
        shown = page.page.text_content("#err-l")
        assert shown == cli_line.removeprefix("gantrylab: error: ")
        assert "l (pendulum length" in shown and "-1" in shown and "[0.001, 1000]" in shown
        assert page.page.get_attribute("#row-l", "class") == "field invalid"
        assert page.state("plotted") == before and page.metrics() == metrics  # the last good result stays
        assert "refused" in page.page.text_content("#status")
        page.shot(tmp_path / "app-refused.png")
        page.set_field("limit", "abc")  # a parser-level refusal, named at its field too
        assert "argument --limit: 'abc'" in page.page.text_content("#err-limit")
        page.set_field("l", "0.3")
        page.set_field("limit", "")
        assert page.page.text_content("#err-l") == "" and page.state("plotted") != before
    finally:
        page.close()


@needs_chromium
def test_permalink_restores_the_setup(server, browser, tmp_path):
    page = Page(browser, server.url)
    try:
        page.set_field("compare", "tuned")
        page.set_field("kd_theta", "0.75")
        page.set_field("distance", "0.3")
        link = page.page.get_attribute("#permalink", "href")
        setup = page.state("setup")
        plotted = page.state("plotted")
        page.shot(tmp_path / "app-compare.png")
    finally:
        page.close()
    again = Page(browser, server.url.rstrip("/") + link)
    try:
        assert again.state("setup") == setup
        assert again.page.input_value("#f-kd_theta") == "0.75" and again.page.input_value("#f-compare") == "tuned"
        assert again.state("plotted") == plotted
        assert again.page.locator("#metrics th").count() == 3  # metric, A, B
        assert "&d_a=pid&" in again.page.get_attribute("#permalink", "href")  # the other pages' fields too
        again.page.goto(server.url.rstrip("/") + link.replace("d_distance=0.5", "d_distance=0.3") + "#about")
        again.settle()
        assert again.page.input_value("#d-f-distance") == "0.3"
        again.shot(tmp_path / "app-about.png")
        assert [u for u in again.requests if not u.startswith(server.url)] == []
    finally:
        again.close()


def _post(url: str, setup: dict, route: str = "api/run") -> tuple[int, dict]:
    req = urllib.request.Request(url + route, json.dumps(setup).encode(), {"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def _query(href: str) -> dict[str, str]:
    import urllib.parse

    return dict(urllib.parse.parse_qsl(urllib.parse.urlsplit(href).query, keep_blank_values=True))


def _rss_kib() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024


def test_ten_users_get_their_own_results_and_memory_stays_bounded(server):
    setups = [{"kp_x": repr(0.01 + 0.05 * k), "duration": "2.0", "t_end": "5.0"} for k in range(10)]
    expected = [S.run(s)["runs"][0]["metrics"] for s in setups]
    with ThreadPoolExecutor(10) as pool:
        answers = list(pool.map(lambda s: _post(server.url, s), setups))
    for k, (status, answer) in enumerate(answers):
        assert status == 200
        assert answer["setup"]["kp_x"] == setups[k % 10]["kp_x"]
        assert answer["runs"][0]["metrics"] == json.loads(json.dumps(expected[k % 10]))
    base = _rss_kib()
    for k in range(20):
        assert _post(server.url, {**setups[k % 10], "ki_x": repr(1.0 + k / 100)})[0] == 200
    grown = _rss_kib() - base
    assert grown < 20_000, f"the server grew by {grown} KiB over 20 runs"


def _raw_get(server, path: str) -> tuple[int, bytes]:
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
    conn.putrequest("GET", path, skip_host=False, skip_accept_encoding=True)
    conn.endheaders()
    r = conn.getresponse()
    body = r.read()
    conn.close()
    return r.status, body


def test_server_serves_only_its_assets(server):
    for path in (
        "/../pyproject.toml",
        "/assets/../server.py",
        "/assets/%2e%2e/server.py",
        "/assets/..%2fsetup.py",
        "//etc/passwd",
        "/assets//etc/passwd",
        "/assets/",
        "/assets/__init__.py",
        "/../../../../etc/passwd",
    ):
        status, body = _raw_get(server, path)
        assert status == 404, path
        assert b"import" not in body and b"root:" not in body
    assert _raw_get(server, "/assets/app.js")[0] == 200
    status, body = _raw_get(server, "/api/run.csv?kp_x=0.02&duration=2.0&t_end=5.0")
    assert status == 200 and body.startswith(b"t [s],theta [rad]")
    status, body = _raw_get(server, "/api/figure.svg?duration=2.0&t_end=5.0")
    assert status == 200 and b"<svg" in body[:400]
    status, body = _post(server.url, {"nonsense": "1"})
    assert status == 200 and body["ok"] is False and "unknown field 'nonsense'" in body["errors"][""]
    assert server.server_address[0] == "127.0.0.1"
    status, saved = _post(server.url, {"duration": "2.0", "t_end": "5.0"}, route="api/save")
    out = Path(server.out)
    assert status == 200 and saved["ok"] and (out / "closed_loop.csv").exists() and (out / "closed_loop_x.png").exists()
    assert json.loads((out / "setup.json").read_text())["t_end"] == "5.0"
    with open(out / "closed_loop.csv") as f:  # what gantrylab simulate closed-loop writes
        assert next(csv.reader(f))[:3] == ["t [s]", "theta [rad]", "theta_dot [rad/s]"]


def test_loopback_and_a_warning_for_any_other_host(monkeypatch, capsys):
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.2")
    from gantrylab.app.web import server as srv_module

    class Fake:
        url = "http://0.0.0.0:1/"

        def serve_forever(self):
            raise KeyboardInterrupt

        def server_close(self):
            self.closed = True

    fake = Fake()
    monkeypatch.setattr(srv_module, "make_server", lambda host, port, verbose, out: fake)
    assert main(["app", "--host", "0.0.0.0", "--port", "0", "--no-browser"]) == 130
    err = capsys.readouterr().err
    assert "warning: serving on 0.0.0.0, not 127.0.0.1" in err and fake.closed
    assert err.strip().splitlines()[-1] == "gantrylab app: interrupted; the server is stopped"
    with pytest.raises(SystemExit) as stop:
        main(["app", "--port", "70000"])
    assert stop.value.code == 2
    assert "argument --port: '70000' is invalid; allowed: an integer in [0, 65535]" in capsys.readouterr().err


def _gantrylab(*args: str) -> subprocess.Popen:
    src = Path(__file__).resolve().parents[2] / "src"
    env = {**os.environ, "PYTHONPATH": f"{src}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.Popen(
        [sys.executable, "-m", "gantrylab", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )


def test_app_command_serves_until_ctrl_c_and_refuses_a_busy_port():
    proc = _gantrylab("app", "--port", "0", "--no-browser")
    try:
        line = proc.stdout.readline()
        url = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert url, line
        with urllib.request.urlopen(url.group(0), timeout=30) as r:
            assert r.status == 200 and b"gantrylab" in r.read()
        port = int(url.group(1))
        busy = _gantrylab("app", "--port", str(port), "--no-browser")
        out, err = busy.communicate(timeout=60)
        assert busy.returncode == 2
        assert err.strip() == (
            f"gantrylab: error: --port {port}: 127.0.0.1:{port} is already in use; allowed: a free port "
            "(--port 0 takes any)"
        )
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130
    assert err.strip() == "gantrylab app: interrupted; the server is stopped"
    with pytest.raises(ProcessLookupError):
        os.kill(proc.pid, 0)
    with socket.socket() as s:  # the port is free again for a new server
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", port))


@needs_chromium
def test_controllers_page_runs_two_designs_of_the_registry(server, browser, tmp_path):
    from gantrylab.app.web import designs

    page = Page(browser, server.url + "#designs")
    try:
        page.page.wait_for_function("() => window.gantrylab.designs.runs > 0 && !window.gantrylab.designs.busy")
        expected = designs.run({})
        assert [r["status"] for r in expected["runs"]] == ["ok", "ok"]
        cells = page.page.eval_on_selector_all(
            "#d-metrics tr[data-metric]",
            "rows => rows.map(r => [r.dataset.metric, r.cells[1].dataset.value, r.cells[2].dataset.value])",
        )
        assert len(cells) >= 8
        for key, a, b in cells:
            assert json.loads(a) == expected["runs"][0]["metrics"][key], key
            assert json.loads(b) == expected["runs"][1]["metrics"][key], key
        page.page.fill("#d-f-force_limit", "-2")
        page.page.dispatch_event("#d-f-force_limit", "change")
        page.page.wait_for_function("() => window.gantrylab.designs.runs > 1 && !window.gantrylab.designs.busy")
        assert page.page.text_content("#d-err-force_limit") == (
            "argument --force-limit: '-2' is invalid; allowed: a finite number in (0, 1e12]"
        )
        page.page.fill("#d-f-force_limit", "2.0")
        page.page.fill("#d-f-R", "0")
        page.page.dispatch_event("#d-f-R", "change")
        page.page.wait_for_function("() => window.gantrylab.designs.runs > 2 && !window.gantrylab.designs.busy")
        assert page.page.text_content("#d-err-R") == "R = '0' is out of range; allowed: a finite number > 0"
        page.page.fill("#d-f-R", "1.0")
        page.page.fill("#d-f-q_x", "1e6")
        page.page.dispatch_event("#d-f-q_x", "change")
        page.page.wait_for_function("() => window.gantrylab.designs.runs > 3 && !window.gantrylab.designs.busy")
        shown = dict(
            page.page.eval_on_selector_all(
                "#d-metrics tr[data-metric]", "rows => rows.map(r => [r.dataset.metric, r.cells[2].dataset.value])"
            )
        )
        from gantrylab.params import preset
        from gantrylab.studies.compare.controllers import LQR_Q, LQR_R
        from gantrylab.studies.compare.run import compare

        weights = ((LQR_Q[0], LQR_Q[1], 1e6, LQR_Q[3]), LQR_R)
        lib = compare(
            preset("paper"), distances=(0.5,), controllers=["lqr"], force_limit=2.0, cranes=("paper",),
            perturbations=(), dt=1e-3, t_end=10.0, own_optimum=False, workers=1, lqr_weights=weights,
        ).runs[0].metrics  # fmt: skip
        for key, value in shown.items():
            assert json.loads(value) == lib[key], key
        assert lib["max_sway_deg"] != expected["runs"][1]["metrics"]["max_sway_deg"]  # the weight changed the design
        page.shot(tmp_path / "app-controllers.png")
        assert page.console == []
    finally:
        page.close()


@needs_chromium
def test_free_response_page_releases_on_the_clicked_contour(server, browser, tmp_path, capsys):
    page = Page(browser, server.url + "#free")
    try:
        page.page.wait_for_function("() => window.gantrylab.free.runs > 0 && !window.gantrylab.free.busy")
        page.page.fill("#f-f-t_end", "2.0")
        page.page.dispatch_event("#f-f-t_end", "change")
        page.page.wait_for_function("() => window.gantrylab.free.runs > 1 && !window.gantrylab.free.busy")
        box = page.page.locator("#f-svg").bounding_box()
        runs = page.state("free.runs")
        page.page.mouse.click(box["x"] + 0.62 * box["width"], box["y"] + 0.3 * box["height"])
        page.page.wait_for_function(f"() => window.gantrylab.free.runs > {runs} && !window.gantrylab.free.busy")
        theta0, level = page.page.input_value("#f-f-theta0"), page.page.input_value("#f-f-level")
        assert float(theta0) > 0.5 and page.page.text_content("#f-general-error") == ""  # right of theta = 0
        answer = page.state("free.answer")
        assert answer["setup"]["t_end"] == "2.0" and answer["trusted"]
        capsys.readouterr()
        argv = ["simulate", "free", "--on-level", level, "--theta0", theta0, "--t-end", "2.0"]
        assert main([*argv, "--out", str(tmp_path / "cli"), "--json"]) == 0
        cli = json.loads(capsys.readouterr().out)
        assert answer["x0"] == cli["initial_state"]["x"]
        assert answer["signals"]["theta"][-1] == cli["final_state"]["theta"]
        assert answer["signals"]["x"][-1] == cli["final_state"]["x"]
        assert answer["drift"] == cli["relative_energy_drift"]
        lines = page.page.locator("#f-svg path[data-level]").count()
        assert lines >= 7
        page.shot(tmp_path / "app-free-response.png")
        assert page.console == []
    finally:
        page.close()


def _engine_member_run(setup: dict):
    """The member's LQR on the engine for a set-up, by the library's own calls (not the app's)."""
    import numpy as np

    from gantrylab.app.options import member_overrides
    from gantrylab.control.member_lqr import member_lqr
    from gantrylab.control.path import TanhPath
    from gantrylab.fast.loops import member_feedback_loop, member_feedback_rows
    from gantrylab.model.family.numeric import member_model
    from gantrylab.model.family.presets import member_preset

    crane = setup["crane"]
    desc = member_overrides(member_preset(crane), [f"l={setup['l']}"], crane)
    model = member_model(desc)
    path = TanhPath(float(setup["distance"]), float(setup["duration"]), float(setup["alpha"]))
    design = member_lqr(model, path.d)
    loop = member_feedback_loop(desc, axis="x")
    P, G = member_feedback_rows(loop, desc, design.K, path, u0=design.u_eq, z_ref={"l": float(desc.values["l"])})
    span = (0.0, float(setup["t_end"]))
    res = loop.run(P, G, design.z_eq, span, dt=0.02, rtol=1e-9, atol=1e-11, trajectories=True)
    cols = {c: res.trajectories[0][:, loop.column(c)] for c in loop.columns}
    return res.t, cols, np.asarray(design.eigenvalues)


@needs_chromium
def test_family_page_runs_the_3d_crane_live_and_refuses_a_bad_value(server, browser, tmp_path, capsys):
    from gantrylab.app.web import member

    member.run({"crane": "inteco-3dcrane"})  # its loop loaded and the model built: a warm server
    page = Page(browser, server.url + "?m_crane=inteco-3dcrane#member")
    done = "() => window.gantrylab.member.runs > {} && !window.gantrylab.member.busy"
    try:
        page.page.wait_for_function(done.format(0))
        assert page.page.is_visible("#m-persp") and page.page.is_visible("#m-top")  # the 3-D crane's views
        page.state("member.latencies.splice(0)")
        page.state("member.answerMs.splice(0)")
        for k in range(1, 8):  # rope-length slider moves, each redrawn before the next
            runs = page.state("member.runs")
            page.page.fill("#m-s-l", repr(0.5 * (1 - 0.03 * k)))
            page.page.wait_for_function(done.format(runs))
        latencies, answers = page.state("member.latencies"), page.state("member.answerMs")
        median = statistics.median(latencies)
        with capsys.disabled():
            print(
                f"\nslider move to redrawn result, 3-D crane, 20 s: median {median:.0f} ms, max {max(latencies):.0f} "
                f"ms; of it the request: median {statistics.median(answers):.0f} ms"
            )
        assert len(latencies) == 7 and median < 2000, latencies  # the 300 ms is reported, not asserted
        setup = page.state("member.answer.setup")
        assert setup["l"] == page.page.input_value("#m-f-l") and abs(float(setup["l"]) - 0.395) < 0.005
        href = page.page.get_attribute("#m-dl-csv", "href")  # the download is of the run shown
        assert href.startswith("/api/member/run.csv?") and _query(href) == setup
        t, cols, eig = _engine_member_run(setup)
        plotted = page.state("member.plotted")
        assert _close(plotted["travel"]["t"], t.tolist())
        for name in ("x", "y", "l"):
            assert _close(plotted["travel"]["series"][name], cols[name].tolist()), name
        for name in ("alpha", "beta"):
            assert _close(plotted["sway"]["series"][name], [v * DEG for v in cols[name]]), name
        for name in ("F_x", "F_y", "F_h"):
            assert _close(plotted["u"]["series"][name], cols[name].tolist()), name
        shown = page.page.eval_on_selector_all(
            "#m-metrics tr[data-metric]", "rows => rows.map(r => [r.dataset.metric, r.cells[1].dataset.value])"
        )
        shown = {k: json.loads(v) for k, v in shown}
        assert abs(shown["max_real_part"] - float(eig.real.max())) <= 1e-9
        assert abs(shown["final_position_error_m"] - (cols["x"][-1] - float(setup["distance"]))) <= 1e-9
        assert abs(shown["max_abs_F_x"] - float(abs(cols["F_x"]).max())) <= 1e-9 * max(1.0, shown["max_abs_F_x"])
        page.page.click("#m-play")
        page.page.wait_for_timeout(400)
        page.shot(tmp_path / "app-family-3d.png")
        before = page.state("member.plotted")
        runs = page.state("member.runs")
        page.page.fill("#m-f-m_p", "0")
        page.page.dispatch_event("#m-f-m_p", "change")
        page.page.wait_for_function(done.format(runs))
        capsys.readouterr()
        argv = ["simulate", "open-loop", "--preset", "inteco-3dcrane", "--set", "m_p=0", "--out", str(tmp_path)]
        assert main(argv) == 2
        cli_line = capsys.readouterr().err.strip().removeprefix("gantrylab: error: ")
        assert page.page.text_content("#m-err-m_p") == cli_line and "payload.mass = 0.0" in cli_line
        assert page.state("member.plotted") == before  # the last good result stays
        link = page.page.get_attribute("#m-permalink", "href")
        assert "m_crane=inteco-3dcrane" in link and f"m_l={setup['l']}" in link
        assert "m_m_p=1.0&" in link  # the last accepted set-up
        assert [u for u in page.requests if not u.startswith(server.url)] == [] and page.console == []
    finally:
        page.close()
    again = Page(browser, server.url.rstrip("/") + link.split("#")[0].replace("m_m_p=1.0&", "m_m_p=1.5&") + "#member")
    try:
        again.page.wait_for_function(done.format(0))
        assert again.state("member.answer.setup") == {**setup, "m_p": "1.5"}
        again.page.goto(server.url + "?m_crane=two-load#member")
        again.page.wait_for_function(done.format(0))
        assert not again.page.is_visible("#m-persp")  # a planar member: the side view only
        assert again.state("member.answer.coordinates") == ["x", "theta1", "theta2"]
        again.shot(tmp_path / "app-family-two-load.png")
    finally:
        again.close()


def test_open_in_report_writes_the_report_of_the_pages_setup(server, monkeypatch):
    from gantrylab.app.report import pipeline
    from gantrylab.app.result import JobResult

    calls, release = [], threading.Event()

    def fake_reproduce(params, out, *, progress, workers, stages, **kwargs):
        calls.append((params, Path(out), kwargs))
        progress("[ 1/1] a stage: done in 0.0 s")
        release.wait(30)
        Path(out).mkdir(parents=True, exist_ok=True)
        (Path(out) / "report.html").write_text("<html></html>")
        return JobResult({"exit_code": 0}, "")

    monkeypatch.setattr(pipeline, "run_reproduce", fake_reproduce)
    status, answer = _post(
        server.url, {"page": "loop", "setup": {"crane": "light", "l": "0.3", "kd_x": "0.5"}}, "api/report"
    )
    assert status == 200 and answer["ok"] and answer["state"] == "running"
    status, busy = _post(server.url, {"page": "loop", "setup": {}}, "api/report")
    assert busy["ok"] is False and "a report is being written into" in busy["errors"][""]
    release.set()
    for _ in range(300):
        with urllib.request.urlopen(server.url + "api/report", timeout=10) as r:
            st = json.loads(r.read())
        if st["state"] != "running":
            break
        threading.Event().wait(0.05)
    folder = Path(server.out) / "report"
    assert st["state"] == "done" and st["report"] == str(folder / "report.html") and (folder / "report.html").exists()
    assert st["lines"] == ["[ 1/1] a stage: done in 0.0 s"]
    params, out, kwargs = calls[0]
    prep = S.prepare({"crane": "light", "l": "0.3", "kd_x": "0.5"})
    assert out == folder and params == prep.params and params.l == 0.3
    assert kwargs["tuned_gains"] == prep.gains and kwargs["tuned_gains"].x.kd == 0.5  # the user's gains
    status, member_answer = _post(
        server.url, {"page": "member", "setup": {"crane": "two-load", "m_p": "50"}}, "api/report"
    )
    assert member_answer["ok"]
    for _ in range(300):
        if len(calls) == 2 and server.report.status()["state"] == "done":
            break
        threading.Event().wait(0.05)
    assert calls[1][2]["member"].values["m_p"] == 50.0 and calls[1][2]["member_label"] == "two-load"
    status, bad = _post(server.url, {"page": "member", "setup": {"crane": "two-load", "m_p": "-5"}}, "api/report")
    assert bad["ok"] is False and "payload.mass = -5.0 is out of range" in bad["errors"]["m_p"]


def test_family_members_users_get_their_own_answers(server):
    from gantrylab.app.web import member

    setups = [{"crane": "ip02-pendulum", "l": repr(0.25 + 0.02 * k), "t_end": "14.0"} for k in range(4)]
    expected = [json.loads(json.dumps(member.run(s))) for s in setups]
    with ThreadPoolExecutor(4) as pool:
        answers = list(pool.map(lambda s: _post(server.url, s, "api/member"), setups))
    for (status, got), want in zip(answers, expected):
        assert status == 200 and got.pop("ok") and got == want
    assert len({json.dumps(a[1]["metrics"]) for a in answers}) == 4  # four set-ups, four results


def test_family_downloads_are_the_runs_csv_and_its_figure(server):
    import io
    import urllib.parse

    import numpy as np

    from gantrylab.app.web import member
    from gantrylab.model.family.presets import member_preset

    setup = {"crane": "ip02-pendulum", "l": "0.3", "t_end": "14.0"}
    want = member.run(setup)  # the member's run, as the page gets it
    q = urllib.parse.urlencode(setup)
    status, body = _raw_get(server, "/api/member/run.csv?" + q)
    assert status == 200
    units = member_preset("ip02-pendulum").units()
    names = ["x", "theta", "F_x", "x_ref", "sway"]  # every signal the page plots
    header, *rows = list(csv.reader(io.StringIO(body.decode())))
    shown_units = [units["x"], units["theta"], units["F_x"], "m", "rad"]
    assert header == ["t [s]"] + [f"{n} [{u}]" for n, u in zip(names, shown_units)]
    data = np.array(rows, dtype=float)
    assert np.allclose(data[:, 0], want["t"], rtol=0, atol=1e-12)
    for k, n in enumerate(names, start=1):
        assert np.allclose(data[:, k], want["signals"][n], rtol=0, atol=1e-12), n
    status, png = _raw_get(server, "/api/member/figure.png?" + q)
    assert status == 200 and png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 1000
    status, svg = _raw_get(server, "/api/member/figure.svg?" + q)
    assert status == 200 and len(svg) > 1000
    from xml.etree import ElementTree

    assert ElementTree.fromstring(svg).tag == "{http://www.w3.org/2000/svg}svg"
    status, bad = _raw_get(server, "/api/member/run.csv?" + urllib.parse.urlencode({**setup, "l": "-1"}))
    assert status == 422 and "l" in json.loads(bad)["errors"]


@needs_chromium
def test_modes_page_shows_the_modes_and_a_release_that_stays_on_its_mode(server, browser, tmp_path):
    from gantrylab.model.modes import normal_modes
    from gantrylab.params import preset

    page = Page(browser, server.url + "#modes")
    done = "() => window.gantrylab.modes.runs > {} && !window.gantrylab.modes.busy"
    try:
        page.page.wait_for_function(done.format(0))
        shown = page.page.eval_on_selector_all(
            "#o-table tr[data-metric=omega_rad_s] td[data-value]", "cells => cells.map(c => c.dataset.value)"
        )
        assert [json.loads(v) for v in shown] == normal_modes(preset("paper")).omega.tolist()
        xi = page.state("modes.answer.signals")
        assert max(map(abs, xi["xi2"])) < 1e-3 * max(map(abs, xi["xi1"]))  # released on mode 1, it stays there
        before = page.state("plotted['o-plot-xi']")
        page.page.fill("#o-f-amplitude", "2")
        page.page.dispatch_event("#o-f-amplitude", "change")
        page.page.wait_for_function(done.format(1))
        assert page.page.text_content("#o-err-amplitude") == (
            "amplitude = '2' is invalid; allowed: a finite number in (-1.5, 1.5) [rad]"
        )
        assert page.state("plotted['o-plot-xi']") == before
        page.shot(tmp_path / "app-modes.png")
        assert page.console == []
    finally:
        page.close()


def _library_realistic_run(setup: dict):
    """The paper's loop through the library's run_loop, assembled here from the set-up's texts."""
    from gantrylab.control.law import TwoLoopPID, gains_preset
    from gantrylab.control.path import TanhPath
    from gantrylab.control.task import task_for
    from gantrylab.model.numeric import crane_model
    from gantrylab.params import preset
    from gantrylab.sim.drives import ForceActuator
    from gantrylab.sim.loop import run_loop
    from gantrylab.sim.sensors import Difference, Sensor, Sensors
    from gantrylab.studies.campaign.realistic import realistic_loop

    params = preset("paper")
    model = crane_model(params, "forced")
    drive = ForceActuator(time_constant=float(setup["lag"]), slew_rate=float(setup["slew"]))
    loop = realistic_loop(params, task_for(params, 0.5), Ts=0.01, drive=drive)
    delay = int(setup["latency"])
    sensors = Sensors(
        {
            "x": Sensor(counts=float(setup["x_counts"]), delay=delay),
            "x_dot": Difference("x"),
            "theta": Sensor(
                counts=float(setup["theta_counts"]), noise=float(setup["theta_noise"]), rounding="round", delay=delay
            ),
            "theta_dot": Difference("theta"),
        },
        seed=int(setup["sensor_seed"]),
    )
    wind = loop.wind(float(setup["wind_sway"]) / loop.theta_band, float(setup["gusts"]), int(setup["wind_seed"]), 20.0)
    ctl = TwoLoopPID(model, gains_preset("paper").replace(Ts=0.01), TanhPath(d=0.5, T=10.0, alpha=1.5))
    return run_loop(model, ctl, (0.0, 20.0), drive=drive, sensors=sensors, disturbances=[wind], substeps=loop.substeps)


@needs_chromium
def test_realistic_loop_switches_equal_run_loop_and_off_restores_the_ideal_loop(server, browser, tmp_path):
    page = Page(browser, server.url)
    try:
        ideal = page.state("plotted")
        ideal_metrics = page.metrics()
        page.set_field("lag", "-1")  # refused at its field with the library's line, the result kept
        assert page.page.text_content("#err-lag") == "lag = '-1' is invalid; allowed: a finite number >= 0 [s]"
        assert page.state("plotted") == ideal
        page.set_field("lag", "0.03")
        for name, value in (("drive", "actuator"), ("sensors", "encoders"), ("latency", "1"), ("wind", "on")):
            page.set_field(name, value)
        page.set_field("gusts", "0.3")
        setup = page.state("setup")
        link = page.page.get_attribute("#permalink", "href")
        assert "drive=actuator&" in link and "wind=on&" in link and "latency=1&" in link
        plotted = page.state("plotted")
        page.shot(tmp_path / "app-realistic.png")
        res = _library_realistic_run(setup)
        assert _close(plotted["plot-x"]["t"], list(res.t))
        assert _close(plotted["plot-x"]["series"]["x"], list(res["x"]))
        assert _close(plotted["plot-theta"]["series"]["θ"], [v * DEG for v in res["theta"]])
        assert _close(plotted["plot-F"]["series"]["F"], list(res["F"]))
        assert not _close(plotted["plot-F"]["series"]["F"], ideal["plot-F"]["series"]["F"], 1e-3)
        for name, value in (("drive", "ideal"), ("sensors", "perfect"), ("wind", "off")):
            page.set_field(name, value)
        assert page.state("plotted") == ideal and page.metrics() == ideal_metrics
        assert page.console == []
    finally:
        page.close()


def _raw(server, method: str, path: str, body: bytes = b"", headers: dict | None = None) -> tuple[int, dict]:
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=30)
    conn.request(method, path, body=body or None, headers=headers or {})
    r = conn.getresponse()
    answer = json.loads(r.read())
    conn.close()
    return r.status, answer


def test_server_answers_only_its_own_page_and_refuses_bad_requests_in_one_line(server):
    json_ct = {"Content-Type": "application/json"}
    own = {**json_ct, "Origin": f"http://127.0.0.1:{server.port}", "Sec-Fetch-Site": "same-origin"}
    status, answer = _raw(server, "POST", "/api/run", b'{"nonsense": "1"}', own)  # the page's own request
    assert status == 200 and "unknown field 'nonsense'" in answer["errors"][""], answer
    refused = {  # another web page in the user's browser, or a DNS-rebound name: no run, no save, no report
        ("POST", "/api/save", (("Origin", "http://evil.example"),)): (403, "Origin 'http://evil.example'"),
        ("POST", "/api/report", (("Content-Type", "text/plain"),)): (415, "Content-Type 'text/plain'"),
        ("GET", "/api/run.csv", (("Sec-Fetch-Site", "cross-site"),)): (403, "from another site (cross-site)"),
        ("GET", "/api/fields", (("Host", "evil.example:80"),)): (403, "Host 'evil.example:80' is not this machine"),
    }
    out = Path(server.out)
    before = (server.report.status(), sorted(out.rglob("*")) if out.exists() else [])
    for (method, route, extra), (code, text) in refused.items():
        status, answer = _raw(server, method, route, b"{}" if method == "POST" else b"", {**own, **dict(extra)})
        assert status == code and text in answer["error"] and not answer["ok"], (route, answer)
    assert (server.report.status(), sorted(out.rglob("*")) if out.exists() else []) == before  # nothing started
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=30)
    conn.request("GET", "/?kp_x=0.5", headers={"Sec-Fetch-Site": "cross-site"})  # a permalink opened from a mail
    r = conn.getresponse()
    assert r.status == 200 and b"gantrylab" in r.read()
    conn.close()
    for body, text in ((b"[" * 50_000, "not JSON"), (b"{", "not JSON"), (b"[1]", "a JSON object")):
        status, answer = _raw(server, "POST", "/api/run", body, json_ct)
        assert status == 400 and text in answer["error"], answer
    status, answer = _raw(server, "GET", "/api/run.csv?" + "&".join(f"f{k}=1" for k in range(101)))
    assert status == 400 and "more than 100 fields" in answer["error"]


def test_every_page_refuses_a_run_longer_than_the_app_sends_in_one_line():
    from gantrylab.app.web import designs, free, member, modes

    pages = (
        (S.prepare, {"t_end": "1e6"}, "t_end", 0.01),
        (S.prepare, {"duration": "1e5", "t_end": ""}, "duration", 0.01),  # no t_end: it ends at T + 10 s
        (member.run, {"t_end": "1e5"}, "t_end", member.DT),
        (designs.run, {"t_end": "1e4"}, "t_end", designs.DT),
        (free.run, {"t_end": "1e5"}, "t_end", 0.01),
        (modes.run, {"t_end": "1e5"}, "t_end", 0.01),
    )
    for run, setup, field, dt in pages:
        with pytest.raises(S.SetupError) as refused:
            run(setup)
        assert list(refused.value.errors) == [field], (run, refused.value.errors)
        text = refused.value.errors[field]
        assert f"allowed: at most {S.MAX_SAMPLES} in the app ({S.MAX_SAMPLES * dt:g} s" in text, text
    assert S.prepare({"t_end": repr(S.MAX_SAMPLES * 0.01)}).t_end == S.MAX_SAMPLES * 0.01  # the bound itself runs


def test_a_report_that_breaks_is_failed_and_the_next_one_starts(tmp_path, monkeypatch):
    from gantrylab.app.report import pipeline
    from gantrylab.app.web.report import ReportJob

    def broken(*args, **kwargs):
        raise RuntimeError("a bug in a stage")

    monkeypatch.setattr(pipeline, "run_reproduce", broken)
    monkeypatch.setattr(threading, "excepthook", lambda args: None)  # the thread's traceback is expected
    job = ReportJob(tmp_path)
    for _ in range(2):  # the second start is not refused as "a report is being written"
        assert job.start("member", {"crane": "two-load"})["state"] in ("running", "failed")
        for _ in range(500):
            if job.status()["state"] != "running":
                break
            threading.Event().wait(0.01)
        assert job.status()["state"] == "failed" and job.status()["error"] == "RuntimeError: a bug in a stage"
