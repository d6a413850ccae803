"""Coverage of the fit's standard errors: seeded trials on every preset (gantrylab.studies.identification.coverage).

For each preset, ``N`` trials (default 200, ``COVERAGE_TRIALS``): three experiments synthesised from
the known crane, read through encoders and angle sensors (noise and quantisation), the preset's
four free parameters fitted from a start 10 % off.  Printed per preset and parameter: the share of
trials whose estimate lies within 3 standard errors of the truth (with its exact binomial 95 %
interval), the mean of z = (estimate - truth)/SE, the standard deviation of z, and the ratio of the
mean standard error to the estimates' scatter (their standard deviation over the trials).

The trials run on ``COVERAGE_WORKERS`` worker processes (default 2; the machine is shared).
``COVERAGE_PRESETS`` (comma-separated) picks presets; ``COVERAGE_BUDGET`` (seconds of wall per
preset) stops submitting trials of a preset after that long, and the trials that ran are reported.
``COVERAGE_ENCODER_NOISE`` gives the encoders a noise of that many counts (default 0: none).
The figures are written to ``COVERAGE_OUT`` (default ``out/identification-coverage.json``) after
each preset.
"""

from __future__ import annotations

import json
import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from gantrylab._procs import worker_init
from gantrylab.io import write_json
from gantrylab.studies.identification.coverage import FREE, coverage_case, run_trial, summarise

N = int(os.environ.get("COVERAGE_TRIALS", "200"))
WORKERS = int(os.environ.get("COVERAGE_WORKERS", "2"))
PRESETS = [p for p in os.environ.get("COVERAGE_PRESETS", ",".join(FREE)).split(",") if p]
BUDGET = float(os.environ.get("COVERAGE_BUDGET", "inf"))
OUT = Path(os.environ.get("COVERAGE_OUT", "out/identification-coverage.json"))
ENCODER_NOISE = float(os.environ.get("COVERAGE_ENCODER_NOISE", "0"))

_CASES: dict = {}


def _trial(preset: str, seed: int) -> dict:
    if preset not in _CASES:
        _CASES[preset] = coverage_case(preset, encoder_noise=ENCODER_NOISE)
    t0 = time.process_time()
    out = run_trial(_CASES[preset], seed)
    out["cpu"] = time.process_time() - t0
    return {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in out.items()}


def _run_preset(pool, preset: str) -> dict:
    start = time.time()
    pending, trials, seed = set(), [], 0
    while seed < N or pending:
        while seed < N and len(pending) < 2 * WORKERS and time.time() - start < BUDGET:
            pending.add(pool.submit(_trial, preset, seed))
            seed += 1
        if not pending:
            break
        done, pending = wait(pending, return_when=FIRST_COMPLETED)
        trials += [f.result() for f in done]
        if time.time() - start >= BUDGET:
            seed = N
    case = coverage_case(preset, encoder_noise=ENCODER_NOISE) if preset not in _CASES else _CASES[preset]
    _CASES[preset] = case
    out = summarise(case.free, case.truth, trials)
    out["wall"] = time.time() - start
    out["cpu_per_trial"] = sum(t["cpu"] for t in trials) / max(1, len(trials))
    out["design"] = {
        "samples": int(case.t.size),
        "rate": float(1 / (case.t[1] - case.t[0])),
        "experiments": len(case.inputs),
        "frequencies": case.frequencies.tolist(),
        "sensors": {c: {"counts": s.counts, "noise": s.noise, "rounding": s.rounding} for c, s in case.sensors.items()},
    }
    return out


def main() -> None:
    results = json.loads(OUT.read_text()) if OUT.exists() else {}
    with ProcessPoolExecutor(WORKERS, initializer=worker_init, initargs=(os.getpid(),)) as pool:
        for preset in PRESETS:
            res = _run_preset(pool, preset)
            results[preset] = res
            OUT.parent.mkdir(parents=True, exist_ok=True)
            write_json(OUT, results)
            d = res["design"]
            print(
                f"{preset}: {res['trials']} trials ({res['converged']} converged), {d['samples']} samples "
                f"at {d['rate']:g} Hz x 3, {res['cpu_per_trial']:.2f} s CPU a trial, {res['wall']:.0f} s wall"
            )
            j = res["joint"]
            print(f"  every parameter within 3 SE: {j['estimate']:.3f} [{j['low']:.3f}, {j['high']:.3f}]")
            for name, r in res["parameters"].items():
                w = r["within"]
                print(
                    f"  {name:>5}: within 3 SE {w['estimate']:.3f} [{w['low']:.3f}, {w['high']:.3f}]  "
                    f"mean z {r['mean_z']:+.2f}  sd z {r['z_std']:.2f}  SE/scatter {r['se_over_scatter']:.3f}"
                )


if __name__ == "__main__":
    main()
