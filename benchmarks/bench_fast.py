"""The compiled batch core against scipy and python-control, measured in one run.

Problem: the paper's closed loop (forced crane, two-PID law with its sway reference, tanh path
d = 0.5 m, T = 10 s), 0-10 s.  Accuracy of every method: the largest difference in any plant
state over the 10 ms output grid against DOP853 at rtol 1e-12 (gantrylab.simulate).

Rows: solve_ivp (DOP853) with a lean Python right-hand side (sympy.lambdify of the derived M and f,
a 2x2 solve, the law in plain floats), gantrylab.simulate (the project's scipy path),
python-control's nlsys + input_output_response with the same right-hand side, MuJoCo stepping the
same crane (the MJCF of gantrylab.studies.crosscheck) with the same controller in its control callback
(RK4, fixed step), and the kernel: a single run (``simulate_batch(n=1)``, end to end, Python
overhead included) and a batch of random parameter sets on both cores, metrics included.  Every
single run uses rtol 3e-7, atol 3e-11 (solve_ivp's error <= 1e-8 there; on this loop the absolute
tolerance decides the step count more than the relative one; the kernel, whose grid values come
from a Hermite interpolant through its step points instead of DOP853's dense output, is more accurate
at the same tolerances), the batch rtol 5e-6, atol 2e-10 (error <= 1e-7: on 30 random parameter
sets the largest in any of the 8 states was 4.6e-8, where rtol 1e-5 let 2 runs in 30 exceed 1e-7); the
batch error is the largest over a sample of 12 of its runs, each against its own rtol 1e-12 reference.  Cold start: a
fresh process with an empty kernel cache (derive, generate, compile); warm start: a fresh process
with the cache filled.  Times are the best of several repeats; on a shared machine they are noisy
(the single-run baseline and kernel alternate in rounds, so a slow spell hits both).

Environment: ``BENCH_FAST_N`` (batch size, default 20000), ``BENCH_FAST_COLD=0`` skips the cold
start, ``BENCH_FAST_GAINS`` (``paper`` or ``tuned``).
"""

from __future__ import annotations

import gc
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from gantrylab import CraneParams, crane_model, simulate
from gantrylab.control.law import TwoLoopPID, gains_preset
from gantrylab.control.path import TanhPath
from gantrylab.fast import STATE_NAMES, simulate_batch
from gantrylab.model.crane import SYMBOLS, crane_system

T_END = 10.0
GRID = np.linspace(0.0, T_END, 1001)


def best_of(fn, n=5):
    best, out = np.inf, None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def lean_rhs(params, gains, path):
    """A Python right-hand side as a careful user writes it (from the derived equations)."""
    s = crane_system(spring=False, friction=True, force=True)
    ps = s.plain_symbols
    from gantrylab.model.crane import F

    vals = {SYMBOLS[k]: v for k, v in params.as_dict().items()}
    args = [ps["q"][0], ps["qd"][0], ps["qd"][1], F]
    Mm = s.to_plain(s.mass_matrix).xreplace(vals)
    fv = s.to_plain(s.forcing).xreplace(vals)
    Mf = sp.lambdify(args, [Mm[0, 0], Mm[0, 1], Mm[1, 1]], "math")
    ff = sp.lambdify(args, [fv[0], fv[1]], "math")
    kpx, kix, kdx = gains.x.kp, gains.x.ki, gains.x.kd
    kpt, kit, kdt = gains.theta.kp, gains.theta.ki, gains.theta.kd
    d, T, al = path.d, path.T, path.alpha
    tanh = np.tanh

    def rhs(t, y):
        th, thd, x, xd, thr, thrd, xi, thi = y
        th_ = tanh(al * (t - T / 2))
        xr = d / 2 * th_ + d / 2
        vr = d * al / 2 * (1 - th_ * th_)
        ar = -d * al * al * th_ * (1 - th_ * th_)
        ex, eth = xr - x, thr - th
        Fo = kpx * ex + kix * xi + kdx * (vr - xd) + kpt * eth + kit * thi + kdt * (thrd - thd)
        m00, m01, m11 = Mf(th, thd, xd, Fo)
        f0, f1 = ff(th, thd, xd, Fo)
        det = m00 * m11 - m01 * m01
        thdd = (f0 * m11 - m01 * f1) / det
        xdd = (m00 * f1 - m01 * f0) / det
        r00, r01, _ = Mf(thr, thrd, vr, 0.0)
        g0, _ = ff(thr, thrd, vr, 0.0)
        return [thd, thdd, xd, xdd, thrd, (g0 - r01 * ar) / r00, ex, eth]

    return rhs


def err_of(Z, ref):
    return float(np.abs(np.asarray(Z)[:, :4] - ref[:, :4]).max())


def start_times():
    """(cold, warm) seconds of a fresh process: import + first single run, empty and filled cache."""
    code = (
        "import time; t0 = time.perf_counter(); "
        "from gantrylab import CraneParams; from gantrylab.control.path import TanhPath; "
        "from gantrylab.fast import simulate_batch; "
        "t1 = time.perf_counter(); "
        "simulate_batch(CraneParams.preset('paper'), 'paper', TanhPath(), (0.0, 10.0), n=1); "
        "simulate_batch(CraneParams.preset('paper'), 'paper', TanhPath(), (0.0, 10.0), n=16); "
        "print(time.perf_counter() - t0, time.perf_counter() - t1)"
    )
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, GANTRYLAB_CACHE_DIR=tmp)
        out = []
        for _ in range(2):
            r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
            out.append(tuple(float(v) for v in r.stdout.strip().splitlines()[-1].split()))
    return out


def main():
    params = CraneParams.preset("paper")
    path = TanhPath()
    gname = os.environ.get("BENCH_FAST_GAINS", "paper")
    gains = gains_preset(gname)
    model = crane_model(params, "forced")
    ctl = TwoLoopPID(model, gains, path)
    ref = simulate(model, (0.0, T_END), model.state(), controller=ctl, rtol=1e-12, atol=1e-14)
    Zref = np.column_stack([ref[n] for n in STATE_NAMES])
    rows = []

    # ---- single run at error <= 1e-8: the same tolerances for every DOP853
    rtol, atol = 3e-7, 3e-11  # the loosest pair found with error <= 1e-8 on this loop (printed below)
    rhs = lean_rhs(params, gains, path)
    y0 = np.zeros(8)

    def baseline():
        return solve_ivp(rhs, (0.0, T_END), y0, method="DOP853", rtol=rtol, atol=atol, t_eval=GRID)

    def kernel_one():
        return simulate_batch(params, gains, path, (0.0, T_END), n=1, rtol=rtol, atol=atol, trajectories=True)

    # the single-run ratio: baseline and kernel alternate in rounds (a shared machine has slow spells
    # of a few seconds; the best of each over all rounds is compared).  The objects made so far (the
    # symbolic model: about 1e5 sympy objects) are frozen out of the garbage collector, whose passes
    # over them (a full one takes about 45 ms) otherwise fall in whichever timed run they start
    kernel_one()  # compile / load
    gc.collect()
    gc.freeze()
    t_py = t_k1 = np.inf
    for _ in range(5):
        t, sol = best_of(baseline, 1)
        t_py = min(t_py, t)
        t, rk = best_of(kernel_one, 20)
        t_k1 = min(t_k1, t)
    rows.append(("solve_ivp DOP853, Python rhs", t_py, err_of(sol.y.T, Zref), 1))
    t_sim, res = best_of(lambda: simulate(model, (0.0, T_END), model.state(), controller=ctl, rtol=rtol, atol=atol), 2)
    rows.append(
        ("gantrylab.simulate (scipy path)", t_sim, err_of(np.column_stack([res[n] for n in STATE_NAMES]), Zref), 1)
    )
    try:
        import control as ct

        sysn = ct.nlsys(
            lambda t, x, u, p: np.asarray(rhs(t, x)), None, inputs=0, outputs=8, states=8, name="crane_loop"
        )
        t_ct, r_ct = best_of(
            lambda: ct.input_output_response(
                sysn, GRID, 0, y0, solve_ivp_method="DOP853", solve_ivp_kwargs={"rtol": rtol, "atol": atol}
            ),
            2,
        )
        rows.append(("python-control nlsys + input_output_response", t_ct, err_of(r_ct.states.T, Zref), 1))
    except Exception as exc:  # pragma: no cover - optional
        print(f"(python-control row skipped: {type(exc).__name__}: {exc})")
    try:
        from gantrylab.studies.crosscheck.runs import mujoco_response, run_setup

        setup = run_setup("closed-loop", T_END, controller=ctl)
        for h in (1e-3, 2.5e-4):
            t_mj, tr = best_of(lambda h=h: mujoco_response(params, setup, h), 1)
            step = int(round(0.01 / h))
            rows.append(
                (f"MuJoCo RK4 h = {h * 1e3:g} ms, law in mjcb_control", t_mj, err_of(tr.z[:, ::step].T, Zref), 1)
            )
    except Exception as exc:  # pragma: no cover - optional
        print(f"(MuJoCo rows skipped: {type(exc).__name__}: {exc})")
    rows.append(("kernel, single run (1 lane)", t_k1, err_of(rk.trajectories[0].T, Zref), 1))

    # ---- batch throughput at error <= 1e-7, random parameter sets, both cores
    n = int(os.environ.get("BENCH_FAST_N", "20000"))
    rng = np.random.default_rng(0)
    vary = {k: params.as_dict()[k] * rng.uniform(0.8, 1.25, n) for k in ("M", "m1", "l", "b1", "b2")}
    brtol, batol = 5e-6, 2e-10  # error <= 1e-7 on 30 random runs (the sample's error is printed)
    simulate_batch(params, gains, path, (0.0, T_END), vary={k: v[:64] for k, v in vary.items()}, rtol=brtol, atol=batol)
    t_b, rb = best_of(lambda: simulate_batch(params, gains, path, (0.0, T_END), vary=vary, rtol=brtol, atol=batol), 5)
    # accuracy of the batch: a sample of its runs against their own DOP853 rtol 1e-12 references
    idx = rng.choice(n, 12, replace=False)
    sub = simulate_batch(
        params,
        gains,
        path,
        (0.0, T_END),
        vary={k: v[idx] for k, v in vary.items()},
        rtol=brtol,
        atol=batol,
        trajectories=True,
    )
    errs = []
    for j, i in enumerate(idx):
        p = params.replace(**{k: float(v[i]) for k, v in vary.items()})
        m = crane_model(p, "forced")
        r = simulate(m, (0.0, T_END), m.state(), controller=TwoLoopPID(m, gains, path), rtol=1e-12, atol=1e-14)
        errs.append(err_of(sub.trajectories[j].T, np.column_stack([r[s] for s in STATE_NAMES])))
    rows.append((f"kernel, batch of {n} ({rb.stats['threads']} threads)", t_b, max(errs), n))

    print(
        f"closed loop 0-{T_END:g} s, gains '{gname}'; single runs at rtol {rtol:g}, atol {atol:g}; "
        f"batch at rtol {brtol:g}, atol {batol:g}"
    )
    print(f"| {'run':56s} | {'time [s]':>10s} | {'runs/s':>10s} | {'vs Python rhs':>13s} | {'max error':>9s} |")
    print(f"|{'-' * 58}|{'-' * 12}:|{'-' * 12}:|{'-' * 15}:|{'-' * 11}:|")
    for name, t, e, k in rows:
        per_run = t / k
        print(f"| {name:56s} | {t:10.4g} | {k / t:10.4g} | {t_py / per_run:12.1f}x | {e:9.1e} |")
    if os.environ.get("BENCH_FAST_COLD", "1") != "0":
        (cold, cold_k), (warm, warm_k) = start_times()
        print(
            f"start of a fresh process (import + first runs, 1 and 16 lanes): cold {cold:.1f} s "
            f"(empty cache: derive, generate, compile; {cold_k:.1f} s after the import), warm {warm:.2f} s "
            f"(cached kernels; the kernels add {warm_k:.2f} s to the import)"
        )


if __name__ == "__main__":
    main()
