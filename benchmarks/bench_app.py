"""The app's server under ten users: each gets its own answer; its memory over 500 slider moves.

The server of ``gantrylab app`` runs in this process on 127.0.0.1 (a free port).  Ten scripted
users post at once, each its own set-up: five the paper crane's closed loop (each its own kp_x),
five the 3-D crane of the page *Family* (each its own rope length).  Every answer is checked
against the same set-up run alone.  Then 500 slider moves (the ten users, 50 moves each, the
value changed at every move, as a slider sends them) go to the server, and its resident memory
(this process's RSS) is printed every 100 moves, with the median time of a move.

Environment: ``BENCH_APP_MOVES`` (default 500).
"""

from __future__ import annotations

import json
import os
import statistics
import threading
import time
import urllib.request
from concurrent.futures import ThreadPoolExecutor


def _rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _post(url: str, route: str, setup: dict) -> tuple[dict, float]:
    t0 = time.perf_counter()
    req = urllib.request.Request(url + route, json.dumps(setup).encode(), {"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=120) as r:
        return json.loads(r.read()), time.perf_counter() - t0


def _user(k: int, move: int) -> tuple[str, dict]:
    if k < 5:
        return "api/run", {"kp_x": repr(0.05 + 0.01 * k + 1e-4 * move)}
    return "api/member", {"crane": "inteco-3dcrane", "l": repr(0.35 + 0.02 * k + 1e-4 * move)}


def main() -> None:
    from gantrylab.app.web import member, setup
    from gantrylab.app.web.server import make_server

    moves = int(os.environ.get("BENCH_APP_MOVES", "500"))
    srv = make_server("127.0.0.1", 0, out="out/bench-app")
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    try:
        expected = []
        for k in range(10):
            route, s = _user(k, 0)
            expected.append(setup.run(s) if route == "api/run" else member.run(s))
        with ThreadPoolExecutor(10) as pool:
            answers = list(pool.map(lambda k: _post(srv.url, *_user(k, 0))[0], range(10)))
        for k, (got, want) in enumerate(zip(answers, expected)):
            same = json.loads(json.dumps(want)) == {key: v for key, v in got.items() if key != "ok"}
            print(f"user {k}: {'own, correct answer' if same and got['ok'] else 'WRONG ANSWER'}")
        base = _rss_mib()
        print(f"after the ten users: RSS {base:.1f} MiB")
        times: list[float] = []
        done = 0
        with ThreadPoolExecutor(10) as pool:
            while done < moves:
                batch = [(k, done // 10 + 1) for k in range(10)]
                for answer, seconds in pool.map(lambda km: _post(srv.url, *_user(*km)), batch):
                    assert answer["ok"], answer
                    times.append(seconds)
                done += len(batch)
                if done % 100 == 0:
                    print(f"{done} moves: RSS {_rss_mib():.1f} MiB (+{_rss_mib() - base:.1f}); "
                          f"median answer {statistics.median(times) * 1000:.0f} ms under 10 users")  # fmt: skip
    finally:
        srv.shutdown()
        srv.server_close()


if __name__ == "__main__":
    main()
