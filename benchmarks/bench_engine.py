"""The general compiled engine (gantrylab.fast.engine) against scipy and the special kernel, in one table.

Every error is the largest difference in any plant state over the 10 ms output grid against DOP853
at rtol 1e-12, atol 1e-14 (solve_ivp on the same right-hand side, or gantrylab.simulate for a
limited force).  Every speed is a ratio to a plain ``solve_ivp`` (DOP853, Python right-hand side,
the same law) run in this process at the tolerance that gives the same error: on a ladder of
tolerances (rtol in quarter decades from 1e-3, atol = rtol x 1e-1 ... 1e-4) the pair with the
fewest right-hand-side evaluations whose error is at most the fast method's (the notes under the
table also give the ratios to scipy at its cheapest pair with error <= 1e-7).

Rows:

1. The paper's loop (forced crane, two-PID law with its sway reference, no force limit, tanh path
   d = 0.5 m, T = 10 s, 0-10 s), the paper's and the tuned gains: a batch of random parameter sets
   (M, m1, l, b1, b2 each x U(0.8, 1.25), as bench_fast) on 2 threads at rtol 5e-6, atol 2e-10,
   path metrics included, on the engine (``two_pid_loop(limited=False)``) and on the special
   kernel (``simulate_batch``); scipy: bench_fast's lean right-hand side on the nominal crane.  The
   batch error is the largest over a sample of its runs, each against its own reference.
2. LQR on the 3-D crane (preset inteco-3dcrane, x moved along the tanh path, K from the
   linearisation at the hanging rest and the continuous Riccati equation): a batch of random
   parameter sets (M_b, M_t, m_p, b_x, b_t, b_l each x U(0.8, 1.25); the hoist's feed-forward is
   each run's suspended weight) at the cheapest ladder tolerance whose error on a sample of the
   batch is <= 1e-7; scipy: ``MemberModel.rhs`` with the same law in Python (numpy, math.tanh).
3. A force limit at 50 % of the unsaturated peak force of the paper loop (clamping anti-windup),
   one nominal run: the error of the engine and of the special kernel at the batch's tolerances
   and at rtol 3e-7, atol 3e-11 (reference: gantrylab.simulate with the limited TwoLoopPID).
4. Start of a fresh process from an empty kernel cache (cold: import gantrylab, generate and
   compile the loop, first result of one run) and with the cache filled (warm), for the paper's
   two-PID loop and for the 3-D crane's LQR loop (K passed in as numbers); the time after the
   import is in brackets.

Times are the best of several repeats (the machine is shared: the batches and the scipy runs
alternate in rounds, so a slow spell hits all of them, and a run shorter than 0.5 s is repeated
within its round up to 8 times); a cold start is measured once.  The
in-process rows use the user's kernel cache (a first run compiles there once).

Environment: ``BENCH_ENGINE_N`` (batch of row 1, default 20000), ``BENCH_ENGINE_LQR_N`` (row 2,
default 4000), ``BENCH_ENGINE_REPEATS`` (rounds, default 2), ``BENCH_ENGINE_SAMPLE`` (runs whose
error is measured, default 6), ``BENCH_ENGINE_COLD=0`` skips row 4.  The default run takes about
2 minutes on the 2-core machine with its cores free, 3 with both busy.
"""

from __future__ import annotations

import functools
import gc
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).parent))
from bench_fast import lean_rhs  # noqa: E402  (the scipy baseline of the paper loop)

from gantrylab import CraneParams, crane_model, simulate  # noqa: E402
from gantrylab.control.law import TwoLoopPID, gains_preset  # noqa: E402
from gantrylab.control.path import TanhPath  # noqa: E402
from gantrylab.fast import simulate_batch  # noqa: E402
from gantrylab.fast.loops import (  # noqa: E402
    PATH_METRICS,
    member_feedback_loop,
    member_feedback_rows,
    two_pid_loop,
    two_pid_rows,
)
from gantrylab.model.family.linear import equilibrium, linearize  # noqa: E402
from gantrylab.model.family.numeric import member_model  # noqa: E402
from gantrylab.model.family.presets import member_preset  # noqa: E402

T_END = 10.0
GRID = np.linspace(0.0, T_END, 1001)
PAPER_STATES = ("theta", "theta_dot", "x", "x_dot")
BATCH_TOL = (5e-6, 2e-10)
TIGHT_TOL = (3e-7, 3e-11)
REF_TOL = (1e-12, 1e-14)
LQR_TARGET = 1e-7
LADDER_RATIOS = (1e-1, 1e-2, 1e-3, 1e-4)
PRESET_3D = "inteco-3dcrane"
VARY_3D = ("M_b", "M_t", "m_p", "b_x", "b_t", "b_l")

N = int(os.environ.get("BENCH_ENGINE_N", "20000"))
N_LQR = int(os.environ.get("BENCH_ENGINE_LQR_N", "4000"))
REPEATS = int(os.environ.get("BENCH_ENGINE_REPEATS", "2"))
SAMPLE = int(os.environ.get("BENCH_ENGINE_SAMPLE", "6"))


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def cheapest(trial, target, start=1e-3, floor=1e-11):
    """The ladder pair ``(cost, rtol, atol, error)`` with the least cost whose error is <= target.

    ``trial(rtol, atol) -> (cost, error)``.  For each atol/rtol ratio the rtol goes down by decades
    until the error is met, then up again in quarter decades while it stays met; a ratio is given up
    once it costs more than the best pair found.
    """
    seen = {}

    def run(rt, ratio):
        if (rt, ratio) not in seen:
            seen[rt, ratio] = trial(rt, rt * ratio)
        return seen[rt, ratio]

    best = None
    for ratio in LADDER_RATIOS:
        k, ok = 0, None
        while start * 10.0**-k >= floor:
            cost, err = run(start * 10.0**-k, ratio)
            if best is not None and cost >= best[0]:
                break
            if err <= target:
                ok = k
                break
            k += 1
        if ok is None:
            continue
        q = 4 * ok  # quarter decades below start
        while q > 0 and run(start * 10.0 ** (-(q - 1) / 4), ratio)[1] <= target:
            q -= 1
        rt = start * 10.0 ** (-q / 4)
        cost, err = run(rt, ratio)
        if best is None or cost < best[0]:
            best = (cost, rt, rt * ratio, err)
    if best is None:
        raise RuntimeError(f"no ladder tolerance reaches error {target:.1e}")
    return best


def rounds(fns, short=0.5, most=8):
    """The best time of each callable over REPEATS rounds, the callables alternating within a round.

    In each round a callable is repeated while its repeats there take less than ``short`` seconds
    together (at most ``most`` times), so that a short run is the best of many.
    """
    best = dict.fromkeys(fns, np.inf)
    for _ in range(REPEATS):
        for name, fn in fns.items():
            spent = 0.0
            for _ in range(most):
                t, _ = timed(fn)
                best[name], spent = min(best[name], t), spent + t
                if spent >= short:
                    break
    return best


def max_err(Z, R):
    return float(np.max(np.abs(np.asarray(Z) - np.asarray(R))))


# ------------------------------------------------------------------ row 1: the paper loop
def paper_rows(params, path, table, notes):
    loop = two_pid_loop("forced", ("clamp", "clamp"), limited=False)
    cols = [loop.column(c) for c in PAPER_STATES]
    rng = np.random.default_rng(0)  # bench_fast's parameter sets
    vary = {k: params.as_dict()[k] * rng.uniform(0.8, 1.25, N) for k in ("M", "m1", "l", "b1", "b2")}
    idx = np.sort(rng.choice(N, min(SAMPLE, N), replace=False))
    rt, at = BATCH_TOL
    for gname in ("paper", "tuned"):
        gains = gains_preset(gname).replace(limit=None)
        P, G = two_pid_rows(loop, params, gains, path, limit=math.inf)
        Pn = np.tile(P, (N, 1))
        for k, v in vary.items():
            Pn[:, loop.param_names.index(k)] = v

        def engine(rows=Pn, traj=False, G=G):
            return loop.run(
                rows,
                G,
                [0, 0, 0, 0],
                (0.0, T_END),
                rtol=rt,
                atol=at,
                metrics=PATH_METRICS,
                threads=2,
                trajectories=traj,
            )

        def kernel(v=vary, traj=False, gains=gains):
            return simulate_batch(
                params, gains, path, (0.0, T_END), vary=v, rtol=rt, atol=at, threads=2, trajectories=traj
            )

        # accuracy: a sample of the batch's runs (alone they have the same bits as in the batch)
        sub = {k: v[idx] for k, v in vary.items()}
        E = engine(Pn[idx], True).trajectories[:, :, cols]
        O = kernel(sub, True).trajectories[:, :4].transpose(0, 2, 1)
        refs = []
        for i in idx:
            p = params.replace(**{k: float(v[i]) for k, v in vary.items()})
            s = solve_ivp(
                lean_rhs(p, gains, path),
                (0.0, T_END),
                np.zeros(8),
                "DOP853",
                t_eval=GRID,
                rtol=REF_TOL[0],
                atol=REF_TOL[1],
            )
            refs.append(s.y[:4].T)
        R = np.array(refs)
        e_eng, e_old = max_err(E, R), max_err(O, R)
        notes.append(
            f"paper loop, {gname} gains: engine against the special kernel at the same tolerances, "
            f"largest difference over the sample {max_err(E, O):.1e}"
        )

        # scipy at the same error, on the nominal crane
        rhs = lean_rhs(params, gains, path)
        ref = solve_ivp(rhs, (0.0, T_END), np.zeros(8), "DOP853", t_eval=GRID, rtol=REF_TOL[0], atol=REF_TOL[1])

        def scipy_run(r, a, rhs=rhs):
            return solve_ivp(rhs, (0.0, T_END), np.zeros(8), "DOP853", t_eval=GRID, rtol=r, atol=a)

        def trial(r, a, ref=ref):
            s = scipy_run(r, a)
            return s.nfev, max_err(s.y[:4], ref.y[:4])

        trial = functools.cache(trial)  # the searches share their runs
        picks = {"engine": cheapest(trial, e_eng), "kernel": cheapest(trial, e_old), "1e-7": cheapest(trial, 1e-7)}

        engine(Pn[:64])
        kernel({k: v[:64] for k, v in vary.items()})
        fns = {"engine": engine, "kernel": kernel}
        fns.update({f"scipy {pk[1:3]}": (lambda pk=pk: scipy_run(*pk[1:3])) for pk in picks.values()})
        best = rounds(fns)
        t_py = {k: best[f"scipy {pk[1:3]}"] for k, pk in picks.items()}
        case = f"1. paper loop, {gname} gains"
        pe = picks["engine"]
        table.append((case, "scipy, lean Python rhs", pe[1:3], t_py["engine"], 1, None, pe[3]))
        table.append((case, f"engine, batch of {N}", BATCH_TOL, best["engine"], N, t_py["engine"], e_eng))
        table.append((case, f"special kernel, batch of {N}", BATCH_TOL, best["kernel"], N, t_py["kernel"], e_old))
        po, p7 = picks["kernel"], picks["1e-7"]
        if po[1:3] != pe[1:3]:
            notes.append(
                f"paper loop, {gname} gains: the special kernel's ratio is to scipy at its error, rtol {po[1]:.3g}, "
                f"atol {po[2]:.3g} (error {po[3]:.1e}, {t_py['kernel']:.4g} s)"
            )
        notes.append(
            f"paper loop, {gname} gains: against scipy at error <= 1e-7 (rtol {p7[1]:.3g}, atol {p7[2]:.3g}, "
            f"error {p7[3]:.1e}, {t_py['1e-7']:.4g} s): engine {t_py['1e-7'] * N / best['engine']:,.0f}x, "
            f"special kernel {t_py['1e-7'] * N / best['kernel']:,.0f}x"
        )


# ------------------------------------------------------------------ row 2: LQR on the 3-D crane
def lqr_design(desc):
    m = member_model(desc)
    z_eq, u_eq = equilibrium(m)
    A, B = linearize(m, z_eq, u_eq)
    Q = np.diag([1e3, 1e3, 1e3, 1e2, 1e2, 1, 1, 1, 1, 1])
    K = B.T @ sla.solve_continuous_are(A, B, Q, np.eye(B.shape[1]))
    return m, z_eq, u_eq, K


def python_law(z_eq, u_eq, K, path):
    d, T, al = path.d, path.T, path.alpha
    x0 = z_eq[0]

    def law(t, z):
        th = math.tanh(al * (t - T / 2))
        zr = z_eq.copy()
        zr[0] = x0 + d / 2 * th + d / 2
        zr[5] = d * al / 2 * (1 - th * th)
        return u_eq - K @ (z - zr)

    return law


def lqr_rows(path, table, notes):
    rng = np.random.default_rng(1)
    desc = member_preset(PRESET_3D)
    m, z_eq, u_eq, K = lqr_design(desc)
    loop = member_feedback_loop(desc, axis="x")
    nz = len(z_eq)
    P, G = member_feedback_rows(loop, desc, K, path, u0=u_eq, z_ref={"l": z_eq[2]})
    vals = {k: desc.values[k] * rng.uniform(0.8, 1.25, N_LQR) for k in VARY_3D}
    Pn = np.tile(P, (N_LQR, 1))
    for k, v in vals.items():
        Pn[:, loop.param_names.index(k)] = v
    Gn = np.tile(G, (N_LQR, 1))
    weight = (vals["m_p"] + desc.values.get("m_h", 0.0)) * desc.values["g"]  # the equilibrium's hoist force
    Gn[:, loop.gain_names.index("u0.F_h")] = weight
    idx = np.sort(rng.choice(N_LQR, min(SAMPLE, N_LQR), replace=False))
    refs = []
    for i in idx:
        mi = member_model(desc.replace(**{k: float(v[i]) for k, v in vals.items()}))
        zi, ui = equilibrium(mi)
        law = python_law(zi, ui, K, path)
        s = solve_ivp(
            lambda t, z, mi=mi, law=law: mi.rhs(t, z, law(t, z)),
            (0.0, T_END),
            z_eq,
            "DOP853",
            t_eval=GRID,
            rtol=REF_TOL[0],
            atol=REF_TOL[1],
        )
        refs.append(s.y.T)
    R = np.array(refs)

    def engine(rt, at, rows=slice(None), traj=False):
        return loop.run(Pn[rows], Gn[rows], z_eq, (0.0, T_END), rtol=rt, atol=at, threads=2, trajectories=traj)

    def trial_engine(rt, at):
        r = engine(rt, at, idx, True)
        return int(r.status[:, 3].sum()), max_err(r.trajectories[:, :, :nz], R)

    pick = cheapest(trial_engine, LQR_TARGET)
    e_eng = pick[3]

    law = python_law(z_eq, u_eq, K, path)

    def rhs(t, z):
        return m.rhs(t, z, law(t, z))

    ref = solve_ivp(rhs, (0.0, T_END), z_eq, "DOP853", t_eval=GRID, rtol=REF_TOL[0], atol=REF_TOL[1])

    def scipy_run(r, a):
        return solve_ivp(rhs, (0.0, T_END), z_eq, "DOP853", t_eval=GRID, rtol=r, atol=a)

    def trial_scipy(r, a):
        s = scipy_run(r, a)
        return s.nfev, max_err(s.y, ref.y)

    trial_scipy = functools.cache(trial_scipy)
    spick, s7 = cheapest(trial_scipy, e_eng), cheapest(trial_scipy, LQR_TARGET)
    engine(pick[1], pick[2], slice(0, 64))
    best = rounds(
        {
            "engine": lambda: engine(pick[1], pick[2]),
            "scipy": lambda: scipy_run(*spick[1:3]),
            "scipy 1e-7": lambda: scipy_run(*s7[1:3]),
        }
    )
    case = "2. LQR, 3-D crane"
    table.append((case, "scipy, MemberModel.rhs + law", spick[1:3], best["scipy"], 1, None, spick[3]))
    table.append((case, f"engine, batch of {N_LQR}", pick[1:3], best["engine"], N_LQR, best["scipy"], e_eng))
    notes.append(
        f"LQR, 3-D crane: the engine's tolerance is the cheapest on the ladder with error <= {LQR_TARGET:g} "
        f"on the sample; against scipy at error <= {LQR_TARGET:g} (rtol {s7[1]:.3g}, atol {s7[2]:.3g}, "
        f"error {s7[3]:.1e}, {best['scipy 1e-7']:.4g} s): {best['scipy 1e-7'] * N_LQR / best['engine']:,.0f}x"
    )


# ------------------------------------------------------------------ row 3: a force limit
def limit_rows(params, path, table):
    loop = two_pid_loop("forced", ("clamp", "clamp"), limited=True)
    cols = [loop.column(c) for c in PAPER_STATES]
    model = crane_model(params, "forced")

    def reference(g):
        r = simulate(
            model, (0.0, T_END), model.state(), controller=TwoLoopPID(model, g, path), rtol=REF_TOL[0], atol=REF_TOL[1]
        )
        return r, np.column_stack([r[c] for c in PAPER_STATES])

    for gname in ("paper", "tuned"):
        free = gains_preset(gname).replace(limit=None)
        fr, _ = reference(free)
        limited = free.replace(limit=0.5 * float(np.max(np.abs(fr["F"]))))
        _, R = reference(limited)
        P, G = two_pid_rows(loop, params, limited, path)
        case = f"3. limit 50 % of peak, {gname}"
        for rt, at in (BATCH_TOL, TIGHT_TOL):
            e = loop.run(P, G, [0, 0, 0, 0], (0.0, T_END), rtol=rt, atol=at, trajectories=True)
            o = simulate_batch(params, limited, path, (0.0, T_END), n=1, rtol=rt, atol=at, trajectories=True)
            sw = int(e.status[0, 4])
            table.append(
                (
                    case,
                    f"engine, one run ({sw} switches)",
                    (rt, at),
                    None,
                    None,
                    None,
                    max_err(e.trajectories[0][:, cols], R),
                )
            )
            table.append(
                (case, "special kernel, one run", (rt, at), None, None, None, max_err(o.trajectories[0][:4].T, R))
            )


# ------------------------------------------------------------------ row 4: cold and warm start
_START = """
import json, math, sys, time
t0 = time.perf_counter()
import gantrylab
from gantrylab.control.path import TanhPath
t1 = time.perf_counter()
spec = json.loads(sys.argv[1])
if spec["loop"] == "paper":
    from gantrylab import CraneParams
    from gantrylab.control.law import gains_preset
    from gantrylab.fast.loops import two_pid_loop, two_pid_rows
    loop = two_pid_loop("forced", ("clamp", "clamp"), limited=False)
    P, G = two_pid_rows(loop, CraneParams.preset("paper"), gains_preset("paper"), TanhPath(), limit=math.inf)
    y0 = [0.0, 0.0, 0.0, 0.0]
else:
    from gantrylab.fast.loops import member_feedback_loop, member_feedback_rows
    from gantrylab.model.family.presets import member_preset
    desc = member_preset(spec["preset"])
    loop = member_feedback_loop(desc, axis="x")
    P, G = member_feedback_rows(loop, desc, spec["K"], TanhPath(), u0=spec["u0"], z_ref={"l": spec["z0"][2]})
    y0 = spec["z0"]
r = loop.run(P, G, y0, (0.0, 10.0), rtol=1e-6, atol=1e-10, trajectories=True)
assert r.status[0, 0] == 1
t2 = time.perf_counter()
print(t2 - t0, t2 - t1)
"""


def start_time(name, spec, cache):
    """(seconds from the import to the first result, seconds after the import) of a fresh process."""
    env = dict(os.environ, GANTRYLAB_CACHE_DIR=cache)
    r = subprocess.run([sys.executable, "-c", _START, json.dumps(spec)], env=env, capture_output=True, text=True)
    if r.returncode:
        raise RuntimeError(f"start of the {name} failed:\n{r.stderr}")
    return tuple(float(v) for v in r.stdout.split())


def start_rows(table):
    desc = member_preset(PRESET_3D)
    _, z_eq, u_eq, K = lqr_design(desc)
    specs = {
        "paper two-PID loop": {"loop": "paper"},
        "3-D crane LQR loop": {
            "loop": "member",
            "preset": PRESET_3D,
            "K": K.tolist(),
            "u0": u_eq.tolist(),
            "z0": z_eq.tolist(),
        },
    }
    for name, spec in specs.items():
        with tempfile.TemporaryDirectory() as tmp:
            cold = start_time(name, spec, tmp)
            warm = min((start_time(name, spec, tmp) for _ in range(REPEATS)), key=lambda v: v[0])
        table.append(("4. start of a process", f"{name}, cold", None, cold, None, None, None))
        table.append(("4. start of a process", f"{name}, warm", None, warm, None, None, None))


def show(table, notes):
    head = ("case", "method", "rtol, atol", "time [s]", "runs/s", "vs scipy", "max error")
    cells = []
    for case, method, tol, t, k, t_py, err in table:
        tol_s = f"{tol[0]:.3g}, {tol[1]:.3g}" if tol else ""
        if isinstance(t, tuple):
            t_s = f"{t[0]:.2f} ({t[1]:.2f})"
        else:
            t_s = "" if t is None else f"{t:.4g}"
        rate = "" if k is None else f"{k / t:,.0f}" if k > 1 else f"{1 / t:.3g}"
        ratio = "" if t_py is None else f"{t_py * k / t:,.0f}x"
        cells.append((case, method, tol_s, t_s, rate, ratio, "" if err is None else f"{err:.1e}"))
    w = [max(len(r[i]) for r in cells + [head]) for i in range(len(head))]
    right = (False, False, False, True, True, True, True)
    print("| " + " | ".join(h.ljust(w[i]) for i, h in enumerate(head)) + " |")
    print("|" + "|".join("-" * (w[i] + 1) + (":" if right[i] else "-") for i in range(len(head))) + "|")
    for r in cells:
        print("| " + " | ".join(c.rjust(w[i]) if right[i] else c.ljust(w[i]) for i, c in enumerate(r)) + " |")
    for n in notes:
        print(f"- {n}")


def main():
    params = CraneParams.preset("paper")
    path = TanhPath()
    load = os.getloadavg()[0]
    table, notes = [], []
    spent = {}
    gc.collect()
    gc.freeze()  # keep the symbolic models out of the collector's passes during the timed runs
    spent["1"], _ = timed(lambda: paper_rows(params, path, table, notes))
    spent["2"], _ = timed(lambda: lqr_rows(path, table, notes))
    spent["3"], _ = timed(lambda: limit_rows(params, path, table))
    if os.environ.get("BENCH_ENGINE_COLD", "1") != "0":
        spent["4"], _ = timed(lambda: start_rows(table))
    print(
        f"closed loops 0-{T_END:g} s on the tanh path; best of {REPEATS} rounds (a shared machine: load average "
        f"{load:.1f} at the start); "
        f"errors against DOP853 rtol 1e-12; the sample: {SAMPLE} runs of each batch"
    )
    show(table, notes)
    print("(benchmark time by row: " + ", ".join(f"{k}: {v:.0f} s" for k, v in spent.items()) + ")")


if __name__ == "__main__":
    main()
