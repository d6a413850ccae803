r"""The comparison: every controller on every scenario, and the conclusions.

:func:`compare` computes (no files, no figures); the job
:func:`gantrylab.app.jobs.compare.run_compare` writes ``compare.md``,
``compare.csv``, ``compare.json`` and the figures.

Each controller is designed once per crane and distance on the nominal crane
(:mod:`gantrylab.studies.compare.controllers`) and run, unchanged and clipped at the
force limit, on the nominal and on every perturbed plant, from rest at x = 0,
for ``t_end`` seconds, sampled every ``dt``.  The closed loops run after the
designs, together, on the compiled engine (:mod:`.engine`: DOP853 at
:data:`ENGINE_RTOL`, the limit located as an event); a design the engine does
not run (MPC) goes through :func:`~gantrylab.sim.simulate`.

Time-optimal reference.  :math:`T^*_{nom}` is the time-optimal move of the
nominal crane (the design model); :math:`T^*_{own}` is the time-optimal move of
the plant actually run (the perturbed one's own optimum: the true physical
limit of that plant).  Both are computed by
:func:`~gantrylab.control.optimal.time_optimal_move` (those not kept on disk
from an earlier run, :mod:`~gantrylab.studies.compare.store`, side by side in worker processes);
``ratio_own`` = move time / :math:`T^*_{own}`, ``ratio_nominal`` = move time /
:math:`T^*_{nom}`.  With ``own_optimum=False`` only :math:`T^*_{nom}` is
computed (cheaper).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from gantrylab import _checks
from gantrylab.errors import GantrylabError, OptionError
from gantrylab.model.numeric import crane_model
from gantrylab.params import CraneParams
from gantrylab.sim import simulate
from gantrylab.sim.metrics import THETA_BAND, X_BAND, arrival_time, move_metrics
from gantrylab.sim.progress import Progress
from gantrylab.studies.compare.controllers import REGISTRY, DesignCache, LazyModel, NotApplicable, resolve_controllers
from gantrylab.studies.compare.designs import Saturated
from gantrylab.studies.compare.scenarios import (
    DISTANCES,
    FORCE_LIMIT,
    LIGHT_B1,
    PERTURBATIONS,
    Scenario,
    check_force_limit,
    crane_params,
    standard_scenarios,
)

__all__ = ["Run", "Comparison", "compare", "conclusions", "CRANE_CHOICES"]

#: Controller evaluations allowed per run (about 20 times what a 10 s run normally needs).
MAX_EVALUATIONS = 500_000
#: The values of the ``crane`` option.
CRANE_CHOICES = {"paper": ("paper",), "light": ("light",), "both": ("paper", "light")}


@dataclass
class Run:
    """One controller on one scenario.

    Attributes
    ----------
    scenario : Scenario
    controller : str
        Registry name.
    status : str
        ``"ok"``, ``"n/a"`` (the design does not exist for this crane) or ``"failed"``.
    note : str
        Why, when not ok; what was clipped, when ok.
    metrics : dict
        See :func:`~gantrylab.sim.metrics.move_metrics`, plus the ratios and, for path
        followers, the tracking metrics of :func:`~gantrylab.sim.metrics.run_metrics`.
    trace : dict or None
        ``t, x, theta, F`` arrays (kept for the figures' scenarios only).
    seconds : float
        Wall time of the run and its measuring [s].
    extra : dict
        More columns of its row (the scaled designs' task: bands and force limit).
    """

    scenario: Scenario
    controller: str
    status: str
    note: str = ""
    metrics: dict = field(default_factory=dict)
    trace: dict | None = None
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)

    def row(self) -> dict:
        """A flat, JSON-ready row of the table (inf and NaN as None)."""
        s = self.scenario
        m = self.metrics
        out = {
            "crane": s.crane,
            "distance_m": s.distance,
            "plant": s.variant,
            "parameter": s.parameter,
            "factor": s.factor,
            "controller": self.controller,
            "label": REGISTRY[self.controller].label,
            "status": self.status,
            "note": self.note,
            "seconds": self.seconds,
        }
        for k in ROW_METRICS:
            v = m.get(k)
            if isinstance(v, bool):
                out[k] = v
            elif isinstance(v, (int, float)):
                out[k] = float(v) if math.isfinite(v) else None
            else:
                out[k] = v
        out.update(self.extra)
        return out


#: Metric columns of a row (in the CSV's order) and their units.
ROW_METRICS = {
    "move_time_s": "s",
    "arrived": "",
    "optimum_nominal_s": "s",
    "optimum_own_s": "s",
    "ratio_nominal": "",
    "ratio_own": "",
    "residual_sway_deg": "deg",
    "residual_from_s": "s",
    "max_sway_deg": "deg",
    "peak_force_N": "N",
    "raw_peak_force_N": "N",
    "time_at_limit_s": "s",
    "control_energy_N2s": "N^2 s",
    "mechanical_work_J": "J",
    "overshoot_m": "m",
    "goes_back_m": "m",
    "final_position_error_m": "m",
    "rms_tracking_error_m": "m",
    "max_tracking_error_m": "m",
    "reference_residual_sway_deg": "deg",
}


@dataclass
class Comparison:
    """The computed comparison: runs, designs, the optima, conclusions, timing."""

    runs: list[Run]
    options: dict
    optima: dict
    designs: dict
    conclusions: dict
    seconds: float
    cache: dict

    def rows(self) -> list[dict]:
        """Every run as a flat row."""
        return [r.row() for r in self.runs]

    def get(self, crane: str, d: float, variant: str, controller: str) -> Run | None:
        """The run of a controller on a scenario, or None."""
        for r in self.runs:
            s = r.scenario
            if s.crane == crane and s.distance == d and s.variant == variant and r.controller == controller:
                return r
        return None


def compare(
    params: CraneParams,
    *,
    distances=None,
    controllers=None,
    force_limit: float | None = None,
    cranes=("paper", "light"),
    light_b1: float = LIGHT_B1,
    perturbations=PERTURBATIONS,
    dt: float | None = None,
    t_end: float | None = None,
    own_optimum: bool = True,
    traces: Callable[[Scenario], bool] | None = None,
    progress: Callable[[str], None] | None = None,
    workers: int | None = None,
    designs: str = "paper",
    realistic: bool = False,
    lqr_weights: tuple | None = None,
) -> Comparison:
    """Run the comparison (computation only).

    With ``designs="paper"`` and the realistic loop off (the defaults), the
    registry's designs with the constants sized for the paper's crane run on the
    compiled engine (module notes).  ``designs="scaled"`` or ``realistic=True``
    run :func:`gantrylab.studies.compare.scaled_run.compare_cranes` on the same
    cranes instead (designs from each crane's own scales; the realistic loop).

    Parameters
    ----------
    params : CraneParams
        The paper's crane (or another); the ``light`` crane is it with b1 = ``light_b1``.
    distances : sequence of float, optional
        Move distances [m], > 0 (default 0.2, 0.5, 1 m; scaled designs: from the crane's size,
        :func:`~gantrylab.studies.compare.scaled_run.default_distances`).
    controllers : sequence of str or str, optional
        Registry names (default :data:`~gantrylab.studies.compare.controllers.DEFAULT_CONTROLLERS`).
    force_limit : float, optional
        ``|F|`` limit [N], > 0 (default 2 N; scaled designs: the task's,
        :func:`~gantrylab.control.task.task_for`).
    cranes : sequence of str, or mapping of str to CraneParams
        ``"paper"`` and/or ``"light"``; or a mapping of names to cranes (then ``params`` is not
        used, and the comparison is that of
        :func:`~gantrylab.studies.compare.scaled_run.compare_cranes`).
    light_b1 : float
        Pivot friction of the light crane [N m s/rad].
    perturbations : sequence of (str, float)
        Plant perturbations (default l x0.8, x1.2, m1 x0.5, x1.5).
    dt : float, optional
        Sampling period of the metrics [s] (default 1 ms; scaled designs: a 500th of the sway
        period; not with the realistic loop, which samples at its control period).
    t_end : float, optional
        Length of each run [s] (default 10; scaled designs:
        :func:`~gantrylab.studies.scaled.run_length`).
    own_optimum : bool
        Also solve the time-optimal move of each perturbed plant.
    traces : callable, optional
        ``traces(scenario) -> bool``: keep the signals of that scenario's runs (default: the
        nominal ones).
    progress : callable or Progress, optional
        A callable receives one line per scenario.  A
        :class:`~gantrylab.sim.progress.Progress` is shown at once and counts the
        closed loops (every controller on every scenario) with the scenario at
        hand and the time left.
    workers : int, optional
        Processes that solve the time-optimal moves not kept on disk yet, side by
        side (default: the CPUs this process may use; 1: each in this process).
    designs : {"paper", "scaled"}
        The paper's constants, or designs scaled to each crane (see above).
    realistic : bool
        Run every closed loop through the realistic loop (drive, sampling, sensors).
    lqr_weights : (Q, R), optional
        The weights of every LQR-based design with the paper's designs: ``Q`` the diagonal
        (theta, theta_dot, x, x_dot), each >= 0, ``R`` > 0 (default :data:`LQR_Q`, :data:`LQR_R`).

    Returns
    -------
    Comparison

    Raises
    ------
    OptionError
        On an unknown controller, a distance or force limit <= 0, a bad dt or t_end,
        ``workers`` < 1.

    Notes
    -----
    The time-optimal moves, their verification, the tanh paths, the flatness
    durations and the two-PID stability verdicts are kept on disk between runs
    (:mod:`gantrylab.studies.compare.store`): a run with the same inputs and the
    same code reads them, to the last bit.
    """
    _checks.choice("designs", designs, ("paper", "scaled"))
    if designs != "paper" or realistic is not False or isinstance(cranes, Mapping):
        from gantrylab.studies.compare.scaled_run import compare_cranes

        if not isinstance(cranes, Mapping):
            cranes = {c: crane_params(params, c, light_b1) for c in _crane_keys(cranes)}
        return compare_cranes(
            cranes, designs=designs, distances=distances, controllers=controllers, force_limit=force_limit,
            perturbations=perturbations, dt=dt, t_end=t_end, own_optimum=own_optimum, realistic=realistic,
            traces=traces, progress=progress, workers=workers, light_b1=light_b1,
        )  # fmt: skip
    distances = DISTANCES if distances is None else distances
    force_limit = FORCE_LIMIT if force_limit is None else force_limit
    dt = 1e-3 if dt is None else dt
    t_end = 10.0 if t_end is None else t_end
    t_all = time.perf_counter()
    names = resolve_controllers(controllers)
    fl = check_force_limit(force_limit)
    dt = _checks.number("dt", dt, 0.0, 0.01, high_open=False, allowed="0 < dt <= 0.01 s (the metrics need a fine grid)")
    t_end = _checks.positive("t_end", t_end, unit="s")
    followers = [n for n in names if REGISTRY[n].family == "path"]
    if followers and t_end <= PATH_RESIDUAL_DELAY:  # a path's residual sway window opens after T + the delay
        raise OptionError(
            f"t_end = {t_end:g} s is too short for {followers[0]} (its residual sway is measured from the path's "
            f"T + {PATH_RESIDUAL_DELAY:g} s); allowed: t_end > {PATH_RESIDUAL_DELAY:g} s"
        )
    _checks.integer("workers", workers, 1, none=True)
    scenarios = standard_scenarios(
        params, distances, cranes=cranes, force_limit=fl, perturbations=perturbations, light_b1=light_b1
    )
    meter = progress if isinstance(progress, Progress) else None
    say = (lambda line: None) if (progress is None or meter is not None) else progress
    if meter is not None:  # shown at once: the first time-optimal move alone takes seconds
        meter.start(len(scenarios) * len(names), "closed loops")
        meter.headline = lambda seconds, fraction: (
            f"{meter.label}: {len(names)} controller(s) on {len(scenarios)} scenario(s), "
            f"{len(scenarios) * len(names)} closed loops"
        )
        meter.reveal()
    keep = traces or (lambda s: s.is_nominal)
    cache = DesignCache(lqr_weights=lqr_weights)
    models: dict = {}

    def model(p):
        if p not in models:
            models[p] = crane_model(p, "forced")
        return models[p]

    runs: list = []  # a Run, or the pending closed loop of one (run after the designs)
    designs: dict = {}
    optima: dict = {}
    done = 0
    plants: dict = {}  # the perturbed plants' models, made only if needed (a design not on disk, a simulated run)
    jobs = []  # the time-optimal moves, in the order they are asked for
    for sc in scenarios:
        jobs.append((sc.nominal, sc.distance, fl))
        jobs += [(sc.nominal, sc.distance, frac * fl) for name in names for frac in REGISTRY[name].optima]
        if own_optimum or sc.is_nominal:
            jobs.append((sc.plant, sc.distance, fl))
    try:
        solving = cache.start_time_optimal(jobs, workers)
        if meter is not None and solving:
            meter.update(done, f"{solving} time-optimal moves in worker processes")
        for sc in scenarios:
            if meter is not None:
                meter.update(done, f"{sc.key}: time-optimal moves")
            nom = model(sc.nominal)
            plant = nom if sc.plant == sc.nominal else plants.setdefault(sc.plant, LazyModel(sc.plant, model))
            t_opt_nom = cache.time_optimal(nom, sc.distance, fl).T
            t_opt_own = cache.time_optimal(plant, sc.distance, fl).T if (own_optimum or sc.is_nominal) else None
            optima[sc.key] = {"nominal_s": t_opt_nom, "own_s": t_opt_own}
            say(
                f"compare: {sc.key}: T*_nominal = {t_opt_nom:.3f} s"
                + (f", T*_own = {t_opt_own:.3f} s" if t_opt_own is not None else "")
            )
            for name in names:
                if meter is not None:
                    meter.update(done, f"{sc.key}: {name}")
                dkey = (sc.crane, sc.distance, name)
                if dkey not in designs:
                    t0 = time.perf_counter()
                    try:
                        designs[dkey] = REGISTRY[name].build(nom, sc.distance, fl, cache)
                    except NotApplicable as exc:
                        designs[dkey] = ("n/a", str(exc))
                    except GantrylabError as exc:
                        designs[dkey] = ("failed", f"design failed: {exc}")
                    if not isinstance(designs[dkey], tuple):
                        designs[dkey].info["design_seconds"] = time.perf_counter() - t0
                design = designs[dkey]
                if isinstance(design, tuple):
                    runs.append(Run(sc, name, design[0], design[1]))
                    done += 1
                    continue
                _check_length(name, design, t_end)
                runs.append(_Pending(sc, name, design, plant, t_opt_nom, t_opt_own, keep(sc)))
    except BaseException:
        cache.close(stop=True)
        raise
    cache.close()
    runs = _run_pending(runs, fl, dt, t_end, meter, done)
    if meter is not None:
        meter.update(len(runs), "")
        meter.close()
    comp = Comparison(
        runs=runs,
        options={
            "distances_m": list(dict.fromkeys(s.distance for s in scenarios)),
            "controllers": list(names),
            "force_limit_N": fl,
            "cranes": list(dict.fromkeys(s.crane for s in scenarios)),
            "light_b1": light_b1,
            "perturbations": [list(p) for p in perturbations],
            "dt_s": dt,
            "t_end_s": t_end,
            "own_optimum": own_optimum,
            "x_band_m": X_BAND,
            "theta_band_deg": math.degrees(THETA_BAND),
        },
        optima=optima,
        designs={
            f"{k[0]}/d={k[1]:g}/{k[2]}": (v.info if not isinstance(v, tuple) else {"status": v[0], "note": v[1]})
            for k, v in designs.items()
        },
        conclusions={},
        seconds=0.0,
        cache={
            "hits": cache.hits,
            "misses": cache.misses,
            "disk_hits": cache.disk.hits,
            "disk_stored": cache.disk.stored,
        },
    )
    comp.conclusions = conclusions(comp)
    comp.seconds = time.perf_counter() - t_all
    return comp


@dataclass
class _Pending:
    """A closed loop to run: the scenario, the controller's name and design, the plant's model (or a
    :class:`~gantrylab.studies.compare.controllers.LazyModel`) and the optima."""

    scenario: Scenario
    name: str
    design: object
    plant: object
    t_opt_nom: float
    t_opt_own: float | None
    keep: bool


#: Tolerances of the compiled engine's runs: tighter than simulate's defaults, at next to no cost.
ENGINE_RTOL, ENGINE_ATOL = 1e-12, 1e-14
#: Closed loops the engine runs at a time (their grid trajectories are held until measured).
ENGINE_BATCH = 32
#: The tracking metrics' delay [s]: a path-following run's residual sway is measured from the path's T + it.
PATH_RESIDUAL_DELAY = 3.0


def _check_length(name: str, design, t_end: float) -> None:
    planned = design.planned_end
    if planned is not None and planned >= t_end / 2:
        raise OptionError(
            f"t_end = {t_end:g} s is too short for {name} (planned end {planned:.3g} s); "
            f"allowed: t_end >= {2 * planned:.3g} s"
        )
    tail = None if design.path is None else design.path.T + PATH_RESIDUAL_DELAY
    if tail is not None and t_end <= tail:
        raise OptionError(
            f"t_end = {t_end:g} s is too short for {name} (its residual sway is measured from "
            f"T + {PATH_RESIDUAL_DELAY:g} s = {tail:.3g} s); allowed: t_end > {tail:.3g} s"
        )


def _run_pending(runs: list, fl: float, dt: float, t_end: float, meter, done: int) -> list[Run]:
    """Every pending closed loop run and measured, in order: on the compiled engine where the design runs there.

    A design the engine does not run (a sampled controller, MPC), and an engine run
    that does not succeed, go through :func:`~gantrylab.sim.simulate`.  The runs are
    measured in the order of the scenarios, so that a perturbed plant's run finds the
    move time of its nominal run.
    """
    from gantrylab.studies.compare.engine import engine_rows, run_batch

    pending = [(k, r) for k, r in enumerate(runs) if isinstance(r, _Pending)]
    if not pending:
        return runs
    loop, rows = engine_rows([r for _, r in pending], fl)
    nominal_move: dict = {}
    out = list(runs)
    for a in range(0, len(pending), ENGINE_BATCH):
        part = pending[a : a + ENGINE_BATCH]
        part_rows = rows[a : a + ENGINE_BATCH]
        if meter is not None:
            meter.update(done, f"{part[0][1].scenario.key}: {len(part)} closed loops")
        t0 = time.perf_counter()
        traces = run_batch(loop, part_rows, dt, t_end, ENGINE_RTOL, ENGINE_ATOL)
        share = (time.perf_counter() - t0) / max(1, sum(tr is not None for tr in traces))
        for (k, job), tr in zip(part, traces):
            if meter is not None:
                meter.update(done, f"{job.scenario.key}: {job.name}")
            out[k] = _one_run(job, fl, dt, t_end, nominal_move, tr, share)
            done += 1
    if meter is not None:
        meter.update(done, "")
    return out


def _one_run(job: _Pending, fl: float, dt: float, t_end: float, nominal_move: dict, trace, share: float) -> Run:
    """One closed loop measured: from the engine's ``trace`` (a run of :func:`run_batch`), else simulated."""
    from gantrylab.sim.metrics import run_metrics

    sc, name, design = job.scenario, job.name, job.design
    t0 = time.perf_counter()
    ctl = Saturated(design.controller, fl, max_evaluations=MAX_EVALUATIONS)
    planned = design.planned_end
    dkey = (sc.crane, sc.distance, name)
    if trace is not None:
        res, raw_force = trace
    else:
        sim_dt, extra = dt, {}
        if ctl.Ts is not None:  # a sampled controller: outputs at its samples, RK4 steps of about dt in between
            sim_dt = float(ctl.Ts) * max(1, round(dt / float(ctl.Ts)))
            extra = {"substeps": max(1, int(round(float(ctl.Ts) / dt)))}
        try:
            plant = job.plant() if isinstance(job.plant, LazyModel) else job.plant
            res = simulate(plant, (0.0, t_end), np.zeros(4), controller=ctl, dt=sim_dt, **extra)
            ctl.max_evaluations = None  # the raw-output check below evaluates it again
        except GantrylabError as exc:
            return Run(sc, name, "failed", f"simulation failed: {exc}", seconds=time.perf_counter() - t0)

        def raw_force():
            S = np.array([res[n] for n in ctl.state_names]) if ctl.state_names else np.zeros((0, res.t.size))
            Z = np.array([res[n] for n in res.state_names])
            return max(abs(ctl.raw_output(res.t[j], Z[:, j], S[:, j])) for j in range(res.t.size))

        share = 0.0
    if planned is None:
        # no planned end declared: when the controller arrives on the design (nominal) plant; T* if it does not
        own = arrival_time(res.t, res["x"], res["theta"], sc.distance) if sc.is_nominal else nominal_move.get(dkey)
        planned = own if (own is not None and math.isfinite(own)) else job.t_opt_nom
    m = move_metrics(res.t, res["x"], res["theta"], res["F"], res["x_dot"], sc.distance, planned, force_limit=fl)
    if sc.is_nominal:
        nominal_move[dkey] = m.get("move_time_s")
    m["optimum_nominal_s"] = job.t_opt_nom
    m["optimum_own_s"] = job.t_opt_own
    m["ratio_nominal"] = m["move_time_s"] / job.t_opt_nom
    m["ratio_own"] = m["move_time_s"] / job.t_opt_own if job.t_opt_own else None
    note = f"sampled every {ctl.Ts * 1e3:g} ms: metrics on its samples" if ctl.Ts is not None else ""
    if m["peak_force_N"] >= fl * (1 - 1e-9) and not design.saturates_itself:  # only the wrapper can clip
        raw = raw_force()
        m["raw_peak_force_N"] = raw
        if raw > fl * (1 + 1e-12):
            note += "; " if note else ""
            note += f"clipped at ±{fl:g} N by the comparison (raw peak {raw:.10g} N)"
    else:
        m["raw_peak_force_N"] = m["peak_force_N"]
    if design.path is not None:
        rm = run_metrics(res, design.path, residual_delay=PATH_RESIDUAL_DELAY)
        m["rms_tracking_error_m"] = rm["rms_tracking_error_m"]
        m["max_tracking_error_m"] = rm["max_tracking_error_m"]
        if "theta_ref" in res.names:  # the sway reference the loop follows (the paper's: pendulum driven by x*'')
            ref = np.degrees(np.max(np.abs(res["theta_ref"][res.t >= planned])))
            m["reference_residual_sway_deg"] = float(ref)
            if ref >= 0.1:
                note += ("; " if note else "") + (
                    f"its sway reference itself still swings {ref:.3g}° after the "
                    "planned end (the pendulum driven by the path, with this crane's "
                    "damping)"
                )
    kept = None
    if job.keep:
        kept = {"t": res.t, "x": res["x"], "theta": res["theta"], "F": res["F"]}
    return Run(sc, name, "ok", note, m, kept, seconds=share + time.perf_counter() - t0)


def _crane_keys(cranes) -> tuple[str, ...]:
    """``cranes`` as a tuple of crane names (a name of :data:`CRANE_CHOICES`, or a sequence of ``paper``/``light``)."""
    if isinstance(cranes, str):
        _checks.choice("crane", cranes, CRANE_CHOICES)
        return CRANE_CHOICES[cranes]
    keys = tuple(cranes)
    if not keys:
        raise OptionError("cranes is empty; allowed: paper, light")
    return keys


# ----------------------------------------------------------------------------------------- conclusions
def _val(r: Run | None, key: str):
    if r is None or r.status != "ok":
        return None
    v = r.metrics.get(key)
    return v


def conclusions(comp: Comparison) -> dict:
    """The ordering claims, computed from the runs: each with its numbers and a verdict.

    Returns
    -------
    dict
        ``fastest_nominal`` (per crane and distance: the fastest controller, whether it is the
        time-optimal move), ``zvd_vs_zv_rope`` (per distance and rope factor on the light crane:
        both residuals, holds), ``shaped_vs_unshaped`` (light crane, nominal plants: each shaper's
        residual as a fraction of the unshaped one), ``fast_and_robust`` (per crane and distance:
        the controllers within 1.3 x T* with residual < 0.1° on the nominal plant and < 0.5° on
        both rope scenarios), ``lines`` (sentences for the report).
    """
    opts = comp.options
    lines: list[str] = []
    out: dict = {"lines": lines}
    ok = [r for r in comp.runs if r.status == "ok"]
    # 1. fastest on the nominal scenarios
    fast = []
    for crane in opts["cranes"]:
        for d in opts["distances_m"]:
            cand = [r for r in ok if r.scenario.crane == crane and r.scenario.distance == d and r.scenario.is_nominal]
            if not cand:
                continue
            to = next((r for r in cand if r.controller == "time-optimal"), None)
            if to is None:  # the claim is about the time-optimal move: not run, nothing to say
                continue
            best = min(cand, key=lambda r: r.metrics["move_time_s"])
            second = sorted((r for r in cand if r.controller != "time-optimal"), key=lambda r: r.metrics["move_time_s"])
            item = {
                "crane": crane,
                "distance_m": d,
                "fastest": best.controller,
                "move_time_s": best.metrics["move_time_s"],
                "time_optimal_move_time_s": to.metrics["move_time_s"],
                "optimum_s": best.metrics["optimum_nominal_s"],
                "runner_up": second[0].controller if second else None,
                "runner_up_move_time_s": second[0].metrics["move_time_s"] if second else None,
                "holds": all(to.metrics["move_time_s"] <= r.metrics["move_time_s"] for r in cand),
            }
            fast.append(item)
    out["fastest_nominal"] = fast
    if fast:
        held = [f for f in fast if f["holds"]]
        lines.append(
            f"The time-optimal move is the fastest on {len(held)} of {len(fast)} nominal scenarios ("
            + "; ".join(
                f"{f['crane']} {f['distance_m']:g} m: {f['time_optimal_move_time_s']:.3f} s, next "
                f"{f['runner_up']} {f['runner_up_move_time_s']:.3f} s"
                for f in fast
                if f["runner_up"]
            )
            + ")."
        )
    # 2. ZVD vs ZV under rope-length error (light crane)
    zz = []
    for d in opts["distances_m"]:
        for fac in sorted({f for p, f in opts["perturbations"] if p == "l"}):
            variant = f"l x{fac:g}"
            zv, zvd = (_val(comp.get("light", d, variant, c), "residual_sway_deg") for c in ("zv+lqr", "zvd+lqr"))
            if zv is not None and zvd is not None:
                zz.append(
                    {
                        "distance_m": d,
                        "plant": variant,
                        "zv_residual_deg": zv,
                        "zvd_residual_deg": zvd,
                        "holds": zvd < zv,
                    }
                )
    out["zvd_vs_zv_rope"] = zz
    if zz:
        lines.append(
            "ZVD is more robust than ZV to rope-length error on the lightly damped crane in "
            f"{sum(z['holds'] for z in zz)} "
            f"of {len(zz)} cases (residual sway ZVD vs ZV: "
            + "; ".join(
                f"{z['distance_m']:g} m {z['plant']}: {z['zvd_residual_deg']:.3g}° vs {z['zv_residual_deg']:.3g}°"
                for z in zz
            )
            + ")."
        )
    # 3. shaped vs unshaped (light crane, nominal)
    su = []
    for d in opts["distances_m"]:
        un = _val(comp.get("light", d, "nominal", "unshaped+lqr"), "residual_sway_deg")
        if not un:
            continue
        for c in ("zv+lqr", "zvd+lqr", "ei+lqr", "2ei+lqr"):
            v = _val(comp.get("light", d, "nominal", c), "residual_sway_deg")
            if v is not None:
                su.append(
                    {
                        "distance_m": d,
                        "controller": c,
                        "residual_deg": v,
                        "unshaped_residual_deg": un,
                        "fraction": v / un,
                        "below_1_percent": v / un < 0.01,
                    }
                )
    out["shaped_vs_unshaped"] = su
    if su:
        per_d = []
        for d in dict.fromkeys(x["distance_m"] for x in su):
            items = [x for x in su if x["distance_m"] == d]
            per_d.append(
                f"{d:g} m (unshaped {items[0]['unshaped_residual_deg']:.3g}°): "
                + ", ".join(f"{x['controller']} {x['fraction'] * 100:.2g} %" for x in items)
            )
        below = [f"{x['controller']} at {x['distance_m']:g} m" for x in su if not x["below_1_percent"]]
        lines.append(
            "On the lightly damped crane (nominal plant) the shaped moves leave, of the unshaped move's "
            "residual sway: "
            + "; ".join(per_d)
            + ". "
            + ("All are below 1 %." if not below else "Not below 1 %: " + ", ".join(below) + ".")
            + " EI is designed to tolerate 5 % at the design frequency."
        )
    # 4. fast and robust
    fr = []
    rope = [f"l x{f:g}" for p, f in opts["perturbations"] if p == "l"]
    for crane in opts["cranes"]:
        for d in opts["distances_m"]:
            for name in opts["controllers"]:
                r = comp.get(crane, d, "nominal", name)
                if r is None or r.status != "ok":
                    continue
                ratio = r.metrics["ratio_nominal"]
                res0 = r.metrics["residual_sway_deg"]
                worst = [_val(comp.get(crane, d, v, name), "residual_sway_deg") for v in rope]
                worst_v = max((w for w in worst if w is not None), default=None)
                fr.append(
                    {
                        "crane": crane,
                        "distance_m": d,
                        "controller": name,
                        "ratio": ratio,
                        "residual_nominal_deg": res0,
                        "worst_rope_residual_deg": worst_v,
                        "fast": ratio <= 1.3,
                        "clean": res0 < 0.1,
                        "robust": worst_v is not None and None not in worst and worst_v < 0.5,
                        "holds": ratio <= 1.3
                        and res0 < 0.1
                        and worst_v is not None
                        and None not in worst
                        and worst_v < 0.5,
                    }
                )
    out["fast_and_robust"] = fr
    if not rope:
        lines.append("The rope-length scenarios were not run: no claim on speed with robustness.")
    else:
        for crane in opts["cranes"]:
            for d in opts["distances_m"]:
                items = [f for f in fr if f["crane"] == crane and f["distance_m"] == d]
                if not items:
                    continue
                good = [f["controller"] for f in items if f["holds"]]
                near = sorted(
                    (f for f in items if f["fast"] and f["clean"]),
                    key=lambda f: (
                        f["worst_rope_residual_deg"] if f["worst_rope_residual_deg"] is not None else math.inf
                    ),
                )
                s = f"{crane} crane, {d:g} m: " + (
                    f"{', '.join(good)} reach(es) the move within 1.3 x T* with residual "
                    f"sway < 0.1° and stay below 0.5° with the rope ±20 %"
                    if good
                    else "no controller is within 1.3 x T* with residual sway < 0.1° and below 0.5° with the rope ±20 %"
                )
                if near and not good:
                    n = near[0]
                    s += (
                        f"; the closest, {n['controller']}, is at {n['ratio']:.2f} x T* with "
                        f"{n['residual_nominal_deg']:.2g}° "
                        f"nominal but {n['worst_rope_residual_deg']:.2g}° with the rope off"
                    )
                lines.append(s + ".")
    # 5. the paper's crane hides sway
    hid = []
    for d in opts["distances_m"]:
        a = _val(comp.get("paper", d, "nominal", "unshaped+lqr"), "residual_sway_deg")
        b = _val(comp.get("light", d, "nominal", "unshaped+lqr"), "residual_sway_deg")
        if a is not None and b is not None:
            hid.append({"distance_m": d, "paper_deg": a, "light_deg": b})
    out["paper_hides_sway"] = hid
    if hid:
        lines.append(
            "The paper's pivot friction hides the sway: the unshaped bang-bang move leaves "
            + "; ".join(
                f"{h['paper_deg']:.3g}° on the paper's crane vs {h['light_deg']:.3g}° with b1 = "
                f"{opts['light_b1']:g} ({h['distance_m']:g} m)"
                for h in hid
            )
            + "; on the paper's crane the sway is overdamped, there is no mode to shape, and the orderings "
            "of shapers are meaningful only on the lightly damped crane."
        )
    return out
