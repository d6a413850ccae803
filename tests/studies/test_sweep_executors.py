"""How a sweep runs its chunks: the same bits on every executor, a bounded number in flight, a prompt
stop, a manifest written now and then, the rows never all in memory, the design held compactly.

The runs are short (tuned gains on a 2 s move, 6 s each), as in test_sweep.py.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import signal
import threading
import time

import numpy as np
import pytest

from gantrylab.studies.sweep import draw_design, read_manifest, read_rows, spec_from_mapping, summarize
from gantrylab.studies.sweep import execute as sweep_execute
from gantrylab.studies.sweep import store as sweep_store
from gantrylab.studies.sweep.store import chunk_path

#: 2 force limits x 48 draws = 96 runs in 20 chunks of 5 (more chunks than the executors keep in flight).
BASE = {
    "title": "executors",
    "runs": 48,
    "seed": 5,
    "chunk_size": 5,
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
    data.update(changes)
    return spec_from_mapping(data)


def bits(df) -> dict:
    return {c: (str(df[c].dtype), df[c].to_numpy().tobytes()) for c in df.columns}


def chunk_bytes(out) -> dict:
    return {p.name: p.read_bytes() for p in sorted((out / "chunks").glob("chunk-*.parquet"))}


def quiet(spec, out, **options):
    return sweep_execute.run_sweep(spec, out, progress=False, **options)


@pytest.fixture(scope="module")
def one_batch(fast_kernels):
    """The BASE design through one simulate_batch call: (spec, inputs and metrics)."""
    from gantrylab.fast import simulate_batch

    spec = spec_of()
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
    return spec, {**res.inputs, **res.metrics}


def test_every_executor_and_chunking_gives_the_rows_of_one_batch_bit_for_bit(one_batch, tmp_path):
    spec, ref = one_batch
    runs = {
        "sync-1": (spec, {"scheduler": "sync", "workers": 1}),
        "sync-2": (spec, {"scheduler": "sync", "workers": 2}),
        "local-2": (spec, {"workers": 2}),
        "sync-2-chunk-96": (spec_of(chunk_size=96), {"scheduler": "sync", "workers": 2}),  # one chunk, 2 kernel threads
        "local-3-chunk-7": (spec_of(chunk_size=7), {"workers": 3}),
    }
    frames = {}
    for name, (s, options) in runs.items():
        res = quiet(s, tmp_path / name, **options)
        assert res.chunks_computed == s.n_chunks and res.runs_computed == 96, name
        frames[name] = res.data
        for k, v in ref.items():
            assert res.data[k].to_numpy().tobytes() == v.tobytes(), (name, k)
    first = bits(frames["sync-1"])
    assert all(bits(df) == first for df in frames.values())
    # the same chunking gives the same files, byte for byte, whatever the executor
    assert chunk_bytes(tmp_path / "sync-1") == chunk_bytes(tmp_path / "sync-2") == chunk_bytes(tmp_path / "local-2")


@pytest.mark.parametrize("options, bound", [({"scheduler": "sync", "workers": 2}, 4), ({"workers": 2}, 4)])
def test_at_most_two_chunks_per_worker_thread_are_in_flight(fast_kernels, tmp_path, monkeypatch, options, bound):
    """A 1,000,000-run sweep submitted every chunk (with its rows) at once."""
    spec = spec_of()
    made, written, most = [0], [0], [0]
    chunks, write = sweep_execute._chunks, sweep_execute._Writer.__call__

    def counted_chunks(*args):
        for t in chunks(*args):
            made[0] += 1
            most[0] = max(most[0], made[0] - written[0])
            yield t

    def counted_write(self, result):
        written[0] += 1
        return write(self, result)

    monkeypatch.setattr(sweep_execute, "_chunks", counted_chunks)
    monkeypatch.setattr(sweep_execute._Writer, "__call__", counted_write)
    res = quiet(spec, tmp_path / "o", **options)
    assert made[0] == written[0] == spec.n_chunks == 20 and res.chunks_computed == 20
    assert most[0] == bound == sweep_execute.IN_FLIGHT_PER_THREAD * 2


_RELEASE = threading.Event()
_COMPUTE = sweep_execute.compute_chunk


def _slow_after_the_first(job, chunk, threads=1):
    """compute_chunk, with every chunk but the first held back up to 60 s (a module function: Dask pickles it)."""
    if chunk.index > 0:
        _RELEASE.wait(60)  # a long chunk (the kernel cannot be interrupted either)
    return _COMPUTE(job, chunk, threads)


def _close_left_clusters():
    from distributed.deploy.spec import SpecCluster

    for cluster in list(SpecCluster._instances):
        if getattr(cluster, "status", None) is not None and cluster.status.name == "running":
            cluster.close()


@pytest.mark.parametrize("options", [{"scheduler": "sync", "workers": 2}, {"workers": 2}], ids=["sync", "local"])
def test_ctrl_c_stops_without_waiting_for_the_running_chunks(fast_kernels, tmp_path, monkeypatch, options):
    """The local cluster's workers are threads: after Ctrl-C the sweep returns while their chunks still run."""
    spec = spec_of()
    out = tmp_path / "o"
    release = _RELEASE
    release.clear()
    monkeypatch.setattr(sweep_execute, "compute_chunk", _slow_after_the_first)
    armed = threading.Event()
    armed.set()
    sent = []

    def ctrl_c_after_the_first_chunk():
        while armed.is_set() and not chunk_path(out, 0).exists():
            time.sleep(0.01)
        time.sleep(0.1)
        if armed.is_set():
            sent.append(time.monotonic())
            os.kill(os.getpid(), signal.SIGINT)

    killer = threading.Thread(target=ctrl_c_after_the_first_chunk, daemon=True)
    try:
        killer.start()
        with pytest.raises(KeyboardInterrupt):
            quiet(spec, out, **options)
        armed.clear()
        # from the Ctrl-C: the first chunk may wait for its kernel's compilation in another process
        took = time.monotonic() - sent[0]
    finally:
        armed.clear()
        release.set()
        if "scheduler" not in options:
            _close_left_clusters()
    assert took < 30, took  # the running chunks would have taken 60 s
    # the finished chunk is written and listed: --resume continues from it
    man = read_manifest(out)
    assert man["chunks"][0]["status"] == "done" and not man["complete"]
    assert sorted(p.name for p in (out / "chunks").glob("*.parquet")) == ["chunk-00000.parquet"]


def test_the_manifest_is_written_now_and_then_and_lists_every_chunk_at_the_end(fast_kernels, tmp_path, monkeypatch):
    spec = spec_of()
    writes = []
    write_json = sweep_execute.write_json

    def counted(path, data, **kwargs):
        if path.name == sweep_store.MANIFEST:
            writes.append(sum(c["status"] == "done" for c in data["chunks"]))
        return write_json(path, data, **kwargs)

    monkeypatch.setattr(sweep_execute, "write_json", counted)
    monkeypatch.setattr(sweep_execute, "MANIFEST_PERIOD_S", 3600.0)
    quiet(spec, tmp_path / "slow", scheduler="sync", workers=1)
    # the new manifest, the chunks' records once after the last chunk, the finished sweep
    assert writes == [0, 20, 20]
    man = read_manifest(tmp_path / "slow")
    assert man["complete"] and all(c["status"] == "done" and c["sha256"] for c in man["chunks"])
    # without a period: after a chunk whenever the last write is ten of its durations old
    writes.clear()
    monkeypatch.setattr(sweep_execute, "MANIFEST_PERIOD_S", 0.0)
    quiet(spec, tmp_path / "often", scheduler="sync", workers=1)
    assert len(writes) > 3 and writes == sorted(writes) and writes[-2:] == [20, 20]


def test_a_sweep_reads_its_rows_a_few_columns_at_a_time(fast_kernels, tmp_path, monkeypatch):
    """The summary and the figures read the columns they need; every row only when asked (res.data)."""
    spec = spec_of()
    drawn = []

    def figures(df, summary, spec, out, units, metrics):
        drawn.append(list(df.columns))
        return []

    def refuse(*args, **kwargs):
        raise AssertionError("every row was read")

    monkeypatch.setattr(sweep_store, "read_rows", refuse)
    asked = []
    read = sweep_store.ChunkColumns.read

    def counted(self, names):
        asked.append(list(names))
        return read(self, names)

    monkeypatch.setattr(sweep_store.ChunkColumns, "read", counted)
    from gantrylab.studies.sweep import summary as sweep_summary

    monkeypatch.setattr(sweep_summary, "COLUMN_BYTES", 3 * 8 * spec.n_runs)  # three columns at a time
    res = quiet(spec, tmp_path / "o", scheduler="sync", figures=figures)
    assert drawn == [["status", *sweep_summary.KEY_METRICS, "l", "m1", "limit"]] and asked[-1] == drawn[0]
    assert max(map(len, asked[:-1])) == 3  # the summary's reads
    monkeypatch.undo()
    df = read_rows(tmp_path / "o", spec.n_chunks)
    assert bits(res.data) == bits(df)
    # the summary made a few columns at a time is the one of the whole table
    assert json.dumps(summarize(df, spec)) == json.dumps(res.summary)


def test_the_design_holds_the_draws_once_and_is_the_documented_layout(fast_kernels):
    spec = spec_from_mapping(
        {
            "runs": 6,
            "seed": 3,
            "t_end": 20.0,
            "sway_bound_deg": 0.1,
            "vary": {
                "limit": [1.0, 2.0],
                "l": {"dist": "uniform", "low": 0.15, "high": 0.25},
                "theta.kd": [-3.0, -2.5, -2.0],
            },
        }
    )
    d = draw_design(spec)
    assert {k: v.size for k, v in d.draws.items()} == {"l": 6} and {k: v.size for k, v in d.axes.items()} == {
        "limit": 2,
        "theta.kd": 3,
    }
    # the layout by hand: grid point outermost (limit slowest), the same 6 draws at every grid point
    limit, kd = np.meshgrid([1.0, 2.0], [-3.0, -2.5, -2.0], indexing="ij")
    cols = {"limit": np.repeat(limit.ravel(), 6), "l": np.tile(d.draws["l"], 6), "theta.kd": np.repeat(kd.ravel(), 6)}
    point, sample = np.arange(36) // 6, np.arange(36) % 6
    assert list(d.columns) == ["limit", "l", "theta.kd"]
    for k, v in cols.items():
        assert d.columns[k].tobytes() == v.tobytes(), k
        assert d.rows(7, 20)[k].tobytes() == v[7:20].tobytes(), k
    assert np.array_equal(d.grid_point, point) and np.array_equal(d.sample, sample)
    h = hashlib.sha256()
    for k in ("limit", "l", "theta.kd"):
        h.update(k.encode() + b"\0" + cols[k].astype("<f8").tobytes())
    h.update(point.astype("<i8").tobytes() + sample.astype("<i8").tobytes())
    assert d.sha256() == h.hexdigest()


@pytest.mark.parametrize(
    "threads, chunks, expect", [(2, 12, (2, 1)), (2, 1, (1, 2)), (4, 2, (2, 2)), (3, 2, (2, 1)), (1, 5, (1, 1))]
)
def test_a_chunk_per_thread_and_the_threads_left_over_in_the_kernels(threads, chunks, expect):
    assert sweep_execute._threads(threads, chunks) == expect


def test_a_sweep_whose_every_run_has_a_limit_does_not_warm_the_special_kernel(fast_kernels, monkeypatch):
    """Its runs are all on the general engine; a fresh cache compiled the special kernel too (about 20 s)."""
    import gantrylab.fast
    from gantrylab.fast import cache

    warmed = []
    monkeypatch.setattr(gantrylab.fast, "warm_up", lambda config="forced": warmed.append(config))
    monkeypatch.setattr(cache, "kernel_key", lambda config: "not-in-the-cache")  # as in an empty cache
    sweep_execute._warm_kernels(spec_of())  # limits 1.6 and 3.0 N
    sweep_execute._warm_kernels(spec_of(vary={"l": BASE["vary"]["l"]}))  # the tuned gains limit at 2 N
    assert warmed == []
    unlimited = spec_of(gains="paper", vary={"l": BASE["vary"]["l"]})
    assert unlimited.gains.limit is None
    sweep_execute._warm_kernels(unlimited)
    assert warmed == ["forced"]
