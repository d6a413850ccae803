"""The app's HTTP server: the page, its assets and the runs, on 127.0.0.1 by default.

The server keeps no state of a user: every request carries the whole set-up
(the page's fields, as the permalink's query does), so that any number of
pages get their own results and the memory does not grow with the moves.
It serves only the files of :data:`ASSETS` (by exact name, never a path
from the request) and these routes:

``GET /``
    The page.
``GET /assets/NAME``
    One of :data:`ASSETS` (its JavaScript and CSS; the page loads nothing else).
``GET /api/fields``
    The fields, their units and the defaults of every preset (JSON).
``POST /api/run``
    A set-up (a JSON object of texts) -> its run (:func:`gantrylab.app.web.setup.run`) with
    ``ok`` true, or ``ok`` false and ``errors``: each refused field with the CLI's one-line message
    (a refusal is an answer of the app, status 200; a request that is no set-up at all is 400).
``GET /api/run.csv?QUERY``
    The run of the set-up in the query as the CSV ``gantrylab simulate closed-loop`` writes.
``GET /api/figure.png?QUERY``, ``GET /api/figure.svg?QUERY``
    Its figure of x, theta and the force.
``GET /api/designs/fields``, ``POST /api/designs``
    The page *Controllers*: its fields, and two designs of the comparison's registry run on
    one move (:func:`gantrylab.app.web.designs.run`).
``GET /api/free/contours?crane=NAME``, ``POST /api/free``
    The page *Free response*: the energy contours, and a release on a level
    (:func:`gantrylab.app.web.free.run`).
``GET /api/member/fields?crane=NAME``, ``POST /api/member``
    The page *Family*: a member's fields, and its LQR on a move (:func:`gantrylab.app.web.member.run`).
``GET /api/member/run.csv?QUERY``, ``GET /api/member/figure.png?QUERY``, ``GET /api/member/figure.svg?QUERY``
    That run's plotted signals as ``SimResult.to_csv`` writes them, and its figure.
``POST /api/modes``
    The page *Modes*: the normal modes of a preset and a release on one (:func:`gantrylab.app.web.modes.run`).
``POST /api/report``, ``GET /api/report``
    *Open in report*: ``{"page": "loop" or "member", "setup": {...}}`` starts ``gantrylab reproduce``
    for that set-up into ``OUT/report`` (:class:`gantrylab.app.web.report.ReportJob`); its status.
``POST /api/save``
    A set-up -> what ``gantrylab simulate closed-loop --out OUT`` writes for it
    (:func:`gantrylab.app.jobs.paper.run_closed_loop`), in the server's ``out`` folder; the files.

Only the page itself may use the routes (:meth:`_Handler._refusal`): on a loopback address the
``Host`` must name this machine (a DNS-rebound name is refused), an ``/api/`` request a browser
marks as coming from another site is refused, and a POST must be ``application/json`` from the
page's own origin, so that no other web page the user opens can start runs, reports or saves.
"""

from __future__ import annotations

import ipaddress
import json
import socket
import tempfile
import threading
import urllib.parse
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

from gantrylab.errors import GantrylabError, OptionError, SimulationError
from gantrylab.io import finite_json

__all__ = ["ASSETS", "AppServer", "is_loopback", "make_server"]

_HERE = Path(__file__).with_name("assets")
#: The files the server serves: name -> content type.  Nothing else on disk is reachable.
ASSETS: dict[str, str] = {
    "index.html": "text/html; charset=utf-8",
    "app.js": "text/javascript; charset=utf-8",
    "app.css": "text/css; charset=utf-8",
}
#: The page's Content-Security-Policy: every script, style, image and request from this server only.
CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; "
    "connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'"
)
#: The largest request body the server reads [bytes] (a set-up is a few hundred).
MAX_BODY = 64 * 1024
_FIGURE_LOCK = threading.Lock()
#: The routes that take a POST.
_POSTS = ("/api/run", "/api/save", "/api/designs", "/api/free", "/api/member", "/api/report", "/api/modes")


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only (127.0.0.0/8, ::1 or ``localhost``)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _read_assets() -> dict[str, bytes]:
    return {name: (_HERE / name).read_bytes() for name in ASSETS}


def _fields_json() -> dict:
    from gantrylab.app.web import setup as S
    from gantrylab.app.web.member import MEMBERS
    from gantrylab.app.web.realistic import NO_SLIDER

    return {
        "fields": [
            {
                "name": f.name,
                "label": f.label,
                "unit": f.unit,
                "group": f.group,
                "option": f.option,
                "choices": list(f.choices),
            }
            for f in S.FIELDS.values()
        ],
        "defaults": S.defaults(),
        "crane_presets": {c: S.crane_texts(c) for c in S.CRANE_PRESETS},
        "gain_presets": {g: S.gain_texts(g) for g in S.GAIN_PRESETS},
        "members": list(MEMBERS),
        "no_slider": list(NO_SLIDER),
    }


class _Handler(BaseHTTPRequestHandler):
    server: AppServer
    protocol_version = "HTTP/1.1"
    server_version = "gantrylab-app"
    sys_version = ""

    def log_message(self, format, *args):  # noqa: A002 - http.server API
        if self.server.verbose:
            super().log_message(format, *args)

    def _send(self, status: int, body: bytes, ctype: str, extra: dict[str, str] | None = None) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("Content-Security-Policy", CSP)
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, data) -> None:
        try:  # a run's answer is finite already (its metrics made so by the run)
            text = json.dumps(data, allow_nan=False, separators=(",", ":"))
        except ValueError:
            text = json.dumps(finite_json(data), allow_nan=False, separators=(",", ":"))
        body = text.encode()
        self._send(status, body, "application/json")

    def _not_found(self) -> None:
        self._json(HTTPStatus.NOT_FOUND, {"ok": False, "error": f"no such page {self.path!r}"})

    def _query_setup(self, query: str) -> dict[str, str] | None:
        """The query's fields; None (a 400 sent) for more than 100 of them."""
        try:
            return dict(urllib.parse.parse_qsl(query, keep_blank_values=True, max_num_fields=100))
        except ValueError:
            self._json(HTTPStatus.BAD_REQUEST, {"ok": False, "error": "the query has more than 100 fields"})
            return None

    def _refusal(self, route: str) -> tuple[int, str] | None:
        """Why a request does not come from the app's own page (status, message), or None."""
        host = self.headers.get("Host", "")  # a browser always sends it; a rebound name is the attacker's
        if host and self.server.loopback and not is_loopback(urllib.parse.urlsplit(f"//{host}").hostname or ""):
            return HTTPStatus.FORBIDDEN, f"Host {host[:80]!r} is not this machine; allowed: 127.0.0.1, localhost, [::1]"
        site = self.headers.get("Sec-Fetch-Site", "same-origin")
        if route.startswith("/api/") and site not in ("same-origin", "none"):
            return HTTPStatus.FORBIDDEN, f"a request from another site ({site}); allowed: the app's own page"
        if self.command == "POST":
            origin = self.headers.get("Origin")
            if origin is not None and urllib.parse.urlsplit(origin).netloc != host:
                return HTTPStatus.FORBIDDEN, f"Origin {origin[:80]!r} is not the app's page; allowed: {host!r}"
            ctype = self.headers.get("Content-Type", "").partition(";")[0].strip().lower()
            if ctype != "application/json":
                return HTTPStatus.UNSUPPORTED_MEDIA_TYPE, f"Content-Type {ctype!r}; allowed: application/json"
        return None

    def do_HEAD(self):  # noqa: N802 - http.server API
        self.do_GET()

    def do_GET(self):  # noqa: N802 - http.server API
        url = urllib.parse.urlsplit(self.path)
        route = url.path
        refused = self._refusal(route)
        if refused is not None:
            return self._json(refused[0], {"ok": False, "error": refused[1]})
        if route in ("/", "/index.html"):
            return self._send(HTTPStatus.OK, self.server.assets["index.html"], ASSETS["index.html"])
        if route.startswith("/assets/"):
            name = route[len("/assets/") :]
            if name in ASSETS:
                return self._send(HTTPStatus.OK, self.server.assets[name], ASSETS[name])
            return self._not_found()
        if route == "/api/fields":
            return self._json(HTTPStatus.OK, self.server.fields)
        if route == "/api/free/contours":
            from gantrylab.app.web import free
            from gantrylab.app.web.setup import SetupError

            crane = dict(urllib.parse.parse_qsl(url.query)).get("crane", "paper")
            try:
                return self._json(HTTPStatus.OK, {"ok": True, "defaults": free.defaults(), **free.contours(crane)})
            except SetupError as exc:
                return self._json(HTTPStatus.OK, {"ok": False, "errors": exc.errors})
        if route == "/api/member/fields":
            from gantrylab.app.web import member
            from gantrylab.app.web.setup import SetupError

            crane = dict(urllib.parse.parse_qsl(url.query)).get("crane", member.MEMBERS[0])
            try:
                return self._json(HTTPStatus.OK, {"ok": True, "members": list(member.MEMBERS), **member.fields(crane)})
            except SetupError as exc:
                return self._json(HTTPStatus.OK, {"ok": False, "errors": exc.errors})
        if route == "/api/designs/fields":
            from gantrylab.app.web import designs

            return self._json(HTTPStatus.OK, {"fields": designs.fields_json(), "defaults": designs.defaults()})
        if route in ("/api/run.csv", "/api/figure.png", "/api/figure.svg"):
            setup = self._query_setup(url.query)
            return None if setup is None else self._download(route, setup)
        if route in ("/api/member/run.csv", "/api/member/figure.png", "/api/member/figure.svg"):
            setup = self._query_setup(url.query)
            return None if setup is None else self._member_download(route, setup)
        if route == "/api/report":
            return self._json(HTTPStatus.OK, {"ok": True, **self.server.report.status()})
        if route == "/favicon.ico":
            return self._send(HTTPStatus.NO_CONTENT, b"", "image/x-icon")
        return self._not_found()

    def do_POST(self):  # noqa: N802 - http.server API
        route = urllib.parse.urlsplit(self.path).path
        if route not in _POSTS:
            return self._not_found()
        refused = self._refusal(route)
        if refused is not None:
            self.close_connection = True  # its body is not read
            return self._json(refused[0], {"ok": False, "error": refused[1]})
        try:
            length = int(self.headers.get("Content-Length", "0"))
        except ValueError:
            length = -1
        if not 0 <= length <= MAX_BODY:
            self.close_connection = True
            return self._json(
                HTTPStatus.REQUEST_ENTITY_TOO_LARGE,
                {"ok": False, "error": f"request body of {length} bytes; allowed: 0 to {MAX_BODY}"},
            )
        try:
            setup = json.loads(self.rfile.read(length) or b"{}")
        except (ValueError, RecursionError):  # RecursionError: arrays or objects nested too deep
            return self._json(HTTPStatus.BAD_REQUEST, {"ok": False, "error": "the request body is not JSON"})
        if not isinstance(setup, dict):
            return self._json(HTTPStatus.BAD_REQUEST, {"ok": False, "error": "the set-up must be a JSON object"})
        if route == "/api/designs":
            return self._json(*self._designs(setup))
        if route == "/api/free":
            return self._json(*self._free(setup))
        if route == "/api/member":
            return self._json(*self._member(setup))
        if route == "/api/report":
            return self._json(*self._report(setup))
        if route == "/api/modes":
            return self._json(*self._page("modes", setup))
        self._json(*self._run(setup, save=route == "/api/save"))

    def _free(self, setup: dict) -> tuple[int, dict]:
        from gantrylab.app.web import free
        from gantrylab.app.web.setup import SetupError

        try:
            return HTTPStatus.OK, {"ok": True, **free.run(setup)}
        except SetupError as exc:
            return HTTPStatus.OK, {"ok": False, "errors": exc.errors}
        except GantrylabError as exc:
            return HTTPStatus.OK, {"ok": False, "errors": {"": str(exc)}}

    def _page(self, name: str, setup: dict) -> tuple[int, dict]:
        from gantrylab.app.web import modes
        from gantrylab.app.web.setup import SetupError

        try:
            return HTTPStatus.OK, {"ok": True, **{"modes": modes}[name].run(setup)}
        except SetupError as exc:
            return HTTPStatus.OK, {"ok": False, "errors": exc.errors}
        except GantrylabError as exc:
            return HTTPStatus.OK, {"ok": False, "errors": {"": str(exc)}}

    def _report(self, body: dict) -> tuple[int, dict]:
        from gantrylab.app.web.setup import SetupError

        setup = body.get("setup", {})
        if not isinstance(setup, dict):
            return HTTPStatus.BAD_REQUEST, {"ok": False, "error": "the set-up must be a JSON object"}
        try:
            return HTTPStatus.OK, {"ok": True, **self.server.report.start(str(body.get("page", "")), setup)}
        except SetupError as exc:
            return HTTPStatus.OK, {"ok": False, "errors": exc.errors}
        except GantrylabError as exc:
            return HTTPStatus.OK, {"ok": False, "errors": {"": str(exc)}}

    def _member(self, setup: dict) -> tuple[int, dict]:
        from gantrylab.app.web import member
        from gantrylab.app.web.setup import SetupError

        try:
            return HTTPStatus.OK, {"ok": True, **member.run(setup)}
        except SetupError as exc:
            return HTTPStatus.OK, {"ok": False, "errors": exc.errors}
        except GantrylabError as exc:
            return HTTPStatus.OK, {"ok": False, "errors": {"": str(exc)}}

    def _member_download(self, route: str, setup: dict) -> None:
        import io

        from gantrylab.app.web import member

        try:
            out = member.run(setup, keep_result=True)
        except GantrylabError as exc:  # SetupError is one
            errors = getattr(exc, "errors", {"": str(exc)})
            return self._json(HTTPStatus.UNPROCESSABLE_ENTITY, {"ok": False, "errors": errors})
        fmt = route.rsplit(".", 1)[1]
        name = f"member_{out['setup']['crane']}.{fmt}"
        disposition = {"Content-Disposition": f'attachment; filename="{name}"'}
        if fmt == "csv":
            return self._send(HTTPStatus.OK, member.csv_bytes(out), "text/csv; charset=utf-8", disposition)
        buf = io.BytesIO()
        with _FIGURE_LOCK:  # matplotlib's text and font caches are not thread-safe
            member.figure(out).savefig(buf, format=fmt, dpi=120, bbox_inches="tight")
        self._send(HTTPStatus.OK, buf.getvalue(), "image/png" if fmt == "png" else "image/svg+xml", disposition)

    def _designs(self, setup: dict) -> tuple[int, dict]:
        from gantrylab.app.web import designs
        from gantrylab.app.web.setup import SetupError

        try:
            return HTTPStatus.OK, {"ok": True, **designs.run(setup)}
        except SetupError as exc:
            return HTTPStatus.OK, {"ok": False, "errors": exc.errors}
        except GantrylabError as exc:
            return HTTPStatus.OK, {"ok": False, "errors": {"": str(exc)}}

    def _run(self, setup: dict, save: bool = False) -> tuple[int, dict]:
        from gantrylab.app.web.setup import SetupError, run, save_run

        try:
            if save:
                with self.server.save_lock:
                    return HTTPStatus.OK, {"ok": True, **save_run(setup, Path(self.server.out))}
            return HTTPStatus.OK, {"ok": True, **run(setup)}
        except SetupError as exc:  # a refusal is the app's answer, not a failed request (no console error)
            return HTTPStatus.OK, {"ok": False, "errors": exc.errors}
        except SimulationError as exc:
            return HTTPStatus.OK, {"ok": False, "errors": {"": f"failed: {exc}"}}
        except GantrylabError as exc:
            return HTTPStatus.OK, {"ok": False, "errors": {"": str(exc)}}

    def _download(self, route: str, setup: dict) -> None:
        from gantrylab.app.jobs.paper import SWAY_UNITS, write_closed_loop_csv
        from gantrylab.app.web.setup import SetupError, run

        try:
            out = run(setup, keep_result=True)
        except (SetupError, GantrylabError) as exc:
            errors = getattr(exc, "errors", {"": str(exc)})
            return self._json(HTTPStatus.UNPROCESSABLE_ENTITY, {"ok": False, "errors": errors})
        res = out["runs"][0]["_res"]
        if route.endswith(".csv"):
            from gantrylab.params import CraneParams

            with tempfile.TemporaryDirectory(prefix="gantrylab-app-") as tmp:
                path = write_closed_loop_csv(res, Path(tmp) / "closed_loop.csv", CraneParams(**out["params"]))
                body = path.read_bytes()
            disposition = {"Content-Disposition": 'attachment; filename="closed_loop.csv"'}
            return self._send(HTTPStatus.OK, body, "text/csv; charset=utf-8", disposition)
        import io

        from gantrylab.plotting.control import tracking_plot

        fmt = route.rsplit(".", 1)[1]
        m = out["runs"][0]["metrics"]
        with _FIGURE_LOCK:  # matplotlib's text and font caches are not thread-safe
            fig = tracking_plot(
                res,
                [("x", "x_ref"), ("theta", "theta_ref")],
                "Closed loop: x and theta",
                f"{out['runs'][0]['describe']}\nmax sway {m['max_sway_deg']:.3g}°, max |F| {m['max_force_N']:.3g} N",
                errors=[("x", "x_ref")],
                signals=["F"],
                units=SWAY_UNITS,
                error_units={"x": "mm"},
            )
            buf = io.BytesIO()
            fig.savefig(buf, format=fmt, dpi=120, bbox_inches="tight")
        ctype = "image/png" if fmt == "png" else "image/svg+xml"
        disposition = {"Content-Disposition": f'attachment; filename="closed_loop.{fmt}"'}
        self._send(HTTPStatus.OK, buf.getvalue(), ctype, disposition)


class AppServer(ThreadingHTTPServer):
    """The app's server: one thread per connection, the assets read once, no state of a user.

    Parameters
    ----------
    host : str
        The address to bind (``127.0.0.1`` unless the user asks for another).
    port : int
        The port, 0 to 65535 (0: any free port; :attr:`port` says which).
    verbose : bool
        Log each request on stderr.
    out : str or Path
        The folder that ``POST /api/save`` writes into (and ``POST /api/report`` into its ``report``).
    report_stages : tuple of Stage, optional
        The paper's stages a report runs (default: all, as ``gantrylab reproduce``).

    Raises
    ------
    OptionError
        If the port is in use or the address cannot be bound (one line naming them).
    """

    daemon_threads = True
    allow_reuse_address = True  # a port left in TIME_WAIT by the last run is free; one listened on is not

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 0,
        verbose: bool = False,
        out: str | Path = "out/app",
        report_stages=None,
    ):
        from gantrylab.app.web.report import ReportJob

        self.verbose = verbose
        self.loopback = is_loopback(host)
        self.out = out
        self.report = ReportJob(out, stages=report_stages)
        self.save_lock = threading.Lock()
        self.assets = _read_assets()
        self.fields = _fields_json()
        if ":" in host:
            self.address_family = socket.AF_INET6
        try:
            super().__init__((host, port), _Handler)
        except OSError as exc:
            if exc.errno in (98, 48, 10048):  # EADDRINUSE (Linux, macOS, Windows)
                raise OptionError(
                    f"--port {port}: {host}:{port} is already in use; allowed: a free port (--port 0 takes any)"
                ) from None
            raise OptionError(f"--host {host} --port {port} cannot be bound: {exc.strerror or exc}") from None

    def handle_error(self, request, client_address) -> None:
        """Drop a connection the browser closed mid-answer silently; report any other error."""
        import sys

        if isinstance(sys.exc_info()[1], ConnectionError):
            return
        super().handle_error(request, client_address)

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return self.server_address[1]

    @property
    def url(self) -> str:
        """The page's address."""
        host = self.server_address[0]
        shown = f"[{host}]" if ":" in host else host
        return f"http://{shown}:{self.port}/"


def make_server(
    host: str = "127.0.0.1", port: int = 0, verbose: bool = False, out: str | Path = "out/app", report_stages=None
) -> AppServer:
    """A bound :class:`AppServer` (call ``serve_forever()``; ``shutdown()`` from another thread stops it)."""
    return AppServer(host, port, verbose, out, report_stages)
