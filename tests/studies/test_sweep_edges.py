"""Sweeps at their edges: a bad scheduler address refused at once, TLS and the security file, the security
note in --help, plain numbers in messages, the base crane from --params, --preset and --set."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gantrylab.app.commands.sweep import main as sweep_main
from gantrylab.errors import ConfigFileError, OptionError
from gantrylab.studies.sweep import execute as sweep_execute
from gantrylab.studies.sweep import load_spec, read_manifest, spec_from_mapping

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "sweep_example.toml"

#: A tiny sweep: 2 runs of the tuned gains on a 2 s move, the rope length drawn at +-10 %.
TINY = """title = "edges"
runs = 2
seed = 3
chunk_size = 2
t_end = 6.0
sway_bound_deg = 0.1
gains = "tuned"
[path]
T = 2.0
alpha = 3.0
[vary]
l = { dist = "uniform", scale = [0.9, 1.1] }
"""


def one_line(err: str, *parts: str) -> None:
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for part in parts:
        assert part in err, err


@pytest.fixture
def no_dask_client(monkeypatch):
    """Fail the test if a Dask client is made."""
    import distributed

    def refuse(*args, **kwargs):
        raise AssertionError(f"a Dask Client was made for {args!r}")

    monkeypatch.setattr(distributed, "Client", refuse)


# ------------------------------------------------------------------ the scheduler's address
@pytest.mark.parametrize("address", ["bogus", "tcp://host", "tcp://host:0", "tcp://:8786", "ucx://host:8786", "[::1]"])
def test_a_malformed_scheduler_address_is_refused_before_anything(address, tmp_path, capsys, no_dask_client):
    """`sweep --scheduler bogus` printed the right line, then waited 20 s for a Dask Client.__del__ traceback."""
    out = tmp_path / "out"
    assert sweep_main([str(EXAMPLE), "--scheduler", address, "--out", str(out)]) == 2
    one_line(capsys.readouterr().err, f"--scheduler {address!r} is invalid", "tls://HOST:PORT", "tcp://HOST:PORT")
    assert not out.exists()  # nothing started, nothing written


def test_a_bogus_scheduler_exits_at_once_without_a_traceback(tmp_path):
    """As a user sees it: after the error line the process ends at once, with no traceback at exit."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    argv = [sys.executable, "-m", "gantrylab", "sweep", str(EXAMPLE), "--scheduler", "bogus", "--out", str(tmp_path)]
    with subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env) as proc:
        line = proc.stderr.readline()
        t_line = time.perf_counter()
        rest = proc.stderr.read()
        code = proc.wait(timeout=120)
        after = time.perf_counter() - t_line
    assert code == 2, line + rest
    one_line(line + rest, "gantrylab: error: --scheduler 'bogus' is invalid")
    assert after < 5.0  # it waited 20 s on a Dask client, then printed its traceback


@pytest.mark.parametrize(
    "address, parsed",
    [
        ("tcp://10.0.0.5:8786", ("tcp", "10.0.0.5", 8786)),
        ("TLS://sched.example.org:8786", ("tls", "sched.example.org", 8786)),
        ("sched:8786", ("tcp", "sched", 8786)),
        ("tls://[::1]:8786", ("tls", "::1", 8786)),
    ],
)
def test_good_addresses_are_read(address, parsed):
    assert sweep_execute.scheduler_address(address) == parsed


# ------------------------------------------------------------------ TLS
def _security(tmp_path: Path, **keys) -> Path:
    for name in ("ca.pem", "client.pem", "client-key.pem"):
        (tmp_path / name).write_text("-----BEGIN CERTIFICATE-----\n")
    f = tmp_path / "security.toml"
    f.write_text("".join(f"{k} = {json.dumps(v)}\n" for k, v in keys.items()))
    return f


def test_tls_takes_a_security_file_and_tcp_refuses_one(tmp_path, capsys, no_dask_client):
    sec = _security(tmp_path, ca_file="ca.pem", cert_file="client.pem", key_file="client-key.pem")
    out = str(tmp_path / "o")
    cases = [
        (["--scheduler", "tls://127.0.0.1:8786"], "needs --security FILE"),
        (["--scheduler", "tcp://127.0.0.1:8786", "--security", str(sec)], "--security needs a tls:// address"),
        (["--security", str(sec)], "--security applies to a remote scheduler"),
        (["--scheduler", "sync", "--security", str(sec)], "not to --scheduler sync"),
    ]
    for extra, part in cases:
        assert sweep_main([str(EXAMPLE), "--out", out, *extra]) == 2
        one_line(capsys.readouterr().err, part)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "keys, part",
    [
        ({"cert_file": "client.pem"}, "ca_file is missing"),
        ({"ca_file": "ca.pem", "cert_file": "none.pem"}, "cert_file = 'none.pem'"),
        ({"ca_file": "ca.pem", "cert_file": "client.pem", "password": "x"}, "unknown key 'password'"),
        ({"ca_file": 5, "cert_file": "client.pem"}, "ca_file = 5 is invalid"),
    ],
)
def test_a_bad_security_file_is_one_line(tmp_path, keys, part):
    with pytest.raises(ConfigFileError, match="security file") as info:
        sweep_execute.load_security(_security(tmp_path, **keys))
    assert part in str(info.value) and "\n" not in str(info.value)


def test_the_security_file_reaches_dask(tmp_path, monkeypatch):
    """A tls:// scheduler is connected with distributed.security.Security from the file, encryption required."""
    import distributed

    sec = _security(tmp_path, ca_file="ca.pem", cert_file="client.pem", key_file="client-key.pem")
    seen = {}

    def client(address, **kwargs):
        seen.update(address=address, **kwargs)
        raise OSError("connection refused")

    monkeypatch.setattr(distributed, "Client", client)
    spec = spec_from_mapping({**_tiny_mapping()})
    with pytest.raises(OptionError, match=r"--scheduler 'tls://127.0.0.1:8786': cannot connect \(OSError"):
        sweep_execute.run_sweep(
            spec, tmp_path / "o", scheduler="tls://127.0.0.1:8786", security=sec, progress=False, figures=None
        )
    s = seen["security"]
    assert seen["address"] == "tls://127.0.0.1:8786" and s.require_encryption is True
    assert (s.tls_ca_file, s.tls_client_cert, s.tls_client_key) == tuple(
        str((tmp_path / n).resolve()) for n in ("ca.pem", "client.pem", "client-key.pem")
    )


def test_help_says_what_a_remote_scheduler_means(capsys):
    with pytest.raises(SystemExit):
        sweep_main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    parts = (
        "pickles",
        "run code",
        "tcp:// address is neither encrypted nor authenticated",
        "tls://HOST:PORT",
        "--security FILE",
        "distributed.security.Security",
    )
    for part in parts:
        assert part in text, part


# ------------------------------------------------------------------ messages
def _tiny_mapping() -> dict:
    import tomllib

    return tomllib.loads(TINY)


@pytest.mark.parametrize(
    "vary, shown",
    [
        ({"m1": {"dist": "normal", "mean": 0.1, "std": 0.05, "low": 0.0}}, r"bound 0\.0 is out of range of m1"),
        ({"r": {"dist": "uniform", "low": 0.01, "high": 0.5}}, r"has r = 0\.\d+ >= l = 0\.2; allowed: r < l"),
    ],
    ids=["bound", "drawn"],
)
def test_messages_show_plain_numbers(vary, shown):
    """Sweep messages printed np.float64(...)."""
    from gantrylab.studies.sweep import draw_design

    with pytest.raises(ConfigFileError) as info:
        draw_design(spec_from_mapping({**_tiny_mapping(), "runs": 8, "vary": vary}))
    msg = str(info.value)
    assert "np.float64" not in msg and re.search(shown, msg), msg


# ------------------------------------------------------------------ the base crane
def test_load_spec_takes_a_base_crane_and_overrides(tmp_path):
    from gantrylab.params import preset

    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    plain = load_spec(cfg)
    short = load_spec(cfg, overrides=["l=0.3"])
    assert plain.params.l == 0.2 and short.params.l == 0.3
    assert (short.vary["l"].low, short.vary["l"].high) == pytest.approx((0.27, 0.33))  # the ranges follow it
    assert short.spec_hash != plain.spec_hash  # so --resume tells the two apart
    light = load_spec(cfg, crane=preset("light"), overrides=["m1=0.05"], crane_source="--preset light --set m1=0.05")
    assert light.params == preset("light").replace(m1=0.05) and light.crane_source.startswith("--preset light")


def test_sweep_takes_params_and_set(fast_kernels, tmp_path, capsys):
    """`sweep` refused --params and --set, though the README says every command takes them."""
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "out"
    argv = [str(cfg), "--scheduler", "sync", "--no-figures", "--out", str(out)]
    assert sweep_main([*argv, "--set", "l=0.3", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["runs"] == 2
    spec = read_manifest(out)["spec"]
    assert spec["crane"]["l"] == 0.3 and spec["vary"]["l"]["low"] == pytest.approx(0.27)
    # another base crane is another sweep: resume refuses it
    assert sweep_main([*argv, "--set", "l=0.35", "--resume"]) == 2
    one_line(capsys.readouterr().err, "changed: crane.l")
    params = tmp_path / "crane.toml"
    params.write_text('preset = "paper"\nl = 0.3\n')
    assert sweep_main([*argv, "--params", str(params), "--resume"]) == 0  # the same crane, from a file
    assert "base crane: --params " in capsys.readouterr().out
    assert sweep_main([*argv, "--params", str(params), "--preset", "light"]) == 2
    one_line(capsys.readouterr().err, "give either --params FILE or --preset NAME")
    assert sweep_main([*argv, "--set", "q=1"]) == 2
    one_line(capsys.readouterr().err, "unknown parameter 'q'")
