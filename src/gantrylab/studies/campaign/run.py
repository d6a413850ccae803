r"""A paired Monte-Carlo campaign: every controller designed once, run on every drawn plant.

:func:`run_campaign` designs each controller once, on the nominal crane, for
the task (:func:`gantrylab.studies.scaled.scaled_design`), then runs it,
unchanged, on each plant of one set of draws (:mod:`~gantrylab.studies.campaign.draws`: the same plants,
wind and sensor noise for every controller), and on the nominal crane, and
measures every run (:mod:`~gantrylab.studies.campaign.metrics`).  A run starts at rest at :math:`x = 0`
and lasts from 0 to the controller's planned end plus the metrics' horizon.

Where each run goes:

- the realistic loop off: on the compiled engine
  (:func:`gantrylab.fast.loops.design_loop`, DOP853 at :data:`RTOL`, the force
  clipped at the task's limit as a located event) for every design whose law
  runs there (:func:`gantrylab.studies.compare.engine.design_rows`: the two-PID
  law, the LQR tracker, the force profiles with or without LQR, the flatness
  move), in batches of :data:`BATCH` draws; the others (the MPC designs, a
  sampled controller) and an engine run that does not succeed go through
  :func:`gantrylab.simulate`, their force clipped as the comparison clips it;
- the realistic loop on (:mod:`~gantrylab.studies.campaign.realistic`): every run through
  :func:`gantrylab.sim.loop.run_loop` at the control period, behind the drive,
  with the sensors and the wind of its draw.  The designs of
  :data:`~gantrylab.studies.loop_designs.LOOP_DESIGNS` then know the loop
  (:func:`~gantrylab.studies.loop_designs.loop_design`): ``time-optimal`` is the
  fastest move through the drive and ``plan+lqg`` (in the defaults,
  :data:`REALISTIC_CONTROLLERS`) follows a move planned through it with a Kalman
  filter and an LQR; the other designs are those for the ideal actuator, run
  behind the drive unchanged.  Without the loop ``plan+lqg`` does not apply.

The runs outside the engine are independent: they are spread over ``workers``
forked processes (:func:`gantrylab.studies.compare.workers.fork_pool`).  A run
that fails (the integration diverges) has an infinite move and settling time,
NaN for the other metrics and does not pass; it is counted in ``failed``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from gantrylab import _checks
from gantrylab.control.task import Task
from gantrylab.errors import GantrylabError, OptionError
from gantrylab.params import FIELDS, CraneParams
from gantrylab.studies.campaign import metrics as _metrics
from gantrylab.studies.campaign.draws import Draws, draw
from gantrylab.studies.campaign.realistic import RealisticLoop, realistic_loop

__all__ = [
    "Campaign",
    "ControllerRuns",
    "run_campaign",
    "CAMPAIGN_CONTROLLERS",
    "REALISTIC_CONTROLLERS",
    "campaign_controllers",
    "RTOL",
    "ATOL",
    "BATCH",
]

#: The controllers a campaign runs by default: the comparison's default ones that the compiled engine runs.
CAMPAIGN_CONTROLLERS = (
    "pid",
    "lqr",
    "unshaped+lqr",
    "zv+lqr",
    "zvd+lqr",
    "ei+lqr",
    "2ei+lqr",
    "to+lqr",
    "flatness",
    "time-optimal",
)
#: The controllers a campaign with the realistic loop runs by default: those above and the design that knows the loop.
REALISTIC_CONTROLLERS = (*CAMPAIGN_CONTROLLERS, "plan+lqg")
#: The engine's tolerances in a campaign: errors in theta below 1e-8 rad on the comparison's designs (far below the
#: metrics' resolution), a third of the cost of 1e-12.
RTOL, ATOL = 1e-10, 1e-9
#: Draws the engine runs at a time (their trajectories are held until measured).
BATCH = 128
#: The crane's fields a run's plant is recorded by (:attr:`ControllerRuns.plants`).
PLANT_FIELDS = tuple(FIELDS)


@dataclass
class ControllerRuns:
    """One controller's runs of a campaign.

    Attributes
    ----------
    name : str
        The registry name.
    status : str
        ``"ok"``, ``"n/a"`` (the design does not exist for this crane) or ``"failed"`` (its design failed).
    note : str
        Why, when not ok.
    planned_end : float
        Its planned end of the move [s] (designed on the nominal crane).
    t_end : float
        The runs' end [s].
    metrics : dict of str to ndarray
        Each metric of :data:`~gantrylab.studies.campaign.metrics.METRICS` and ``passed``, one
        value per draw.
    nominal : dict
        The same metrics of the run on the nominal crane.
    engine : ndarray of bool
        Per draw: run on the compiled engine.
    failed : ndarray of bool
        Per draw: the run failed.
    plants : ndarray, shape (n, len(PLANT_FIELDS))
        The crane each run was given (the common random numbers, as used).
    seeds : ndarray or None
        The realistic loop's ``(wind, sensors)`` seeds each run was given, shape (n, 2).
    design_seconds, run_seconds : float
        Wall time of the design and of the runs [s] (the runs outside the engine: summed over the
        worker processes that ran them).
    info : dict
        The design's record.
    """

    name: str
    status: str
    note: str = ""
    planned_end: float = math.nan
    t_end: float = math.nan
    metrics: dict = field(default_factory=dict)
    nominal: dict = field(default_factory=dict)
    engine: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    failed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    plants: np.ndarray = field(default_factory=lambda: np.zeros((0, len(PLANT_FIELDS))))
    seeds: np.ndarray | None = None
    design_seconds: float = 0.0
    run_seconds: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Whether it was designed and run."""
        return self.status == "ok"


@dataclass
class Campaign:
    """The result of :func:`run_campaign`.

    Attributes
    ----------
    crane : str
        The crane's name.
    params : CraneParams
        The nominal crane.
    task : Task
        The move.
    draws : Draws
        The plants (and winds, and noise seeds) every controller ran on.
    realistic : RealisticLoop or None
        The realistic loop, if on.
    runs : dict of str to ControllerRuns
        By controller, in the order asked.
    settings : dict
        The horizon, tail window, sampling, tolerances and the metrics' definitions (with
        :data:`~gantrylab.studies.campaign.metrics.METRICS_VERSION`).
    seconds : dict
        Wall times [s]: ``design``, ``runs``, ``total``.
    """

    crane: str
    params: CraneParams
    task: Task
    draws: Draws
    realistic: RealisticLoop | None
    runs: dict
    settings: dict
    seconds: dict

    @property
    def controllers(self) -> tuple[str, ...]:
        """Every controller asked for, in order."""
        return tuple(self.runs)

    @property
    def ran(self) -> tuple[str, ...]:
        """The controllers that were designed and run."""
        return tuple(n for n, r in self.runs.items() if r.ok)

    @property
    def metrics_version(self) -> str:
        """:data:`~gantrylab.studies.campaign.metrics.METRICS_VERSION`."""
        return self.settings["metrics"]["version"]

    def rows(self) -> list[dict]:
        """One flat row per run (controller and draw): the draw's values, the metrics, where it ran."""
        out = []
        for name, r in self.runs.items():
            if not r.ok:
                continue
            for i in range(self.draws.n):
                row = {"metrics_version": self.metrics_version, "controller": name, **self.draws.row(i)}
                for m in _metrics.METRICS:
                    row[m.name] = float(r.metrics[m.name][i])
                row["passed"] = bool(r.metrics["passed"][i])
                row["engine"] = bool(r.engine[i])
                row["failed"] = bool(r.failed[i])
                out.append(row)
        return out


def campaign_controllers(names=None, realistic: bool = False) -> tuple[str, ...]:
    """Validate a campaign's controller names: the comparison's registry and the loop's designs.

    Parameters
    ----------
    names : str or sequence of str, optional
        Comma-separated or listed names, or ``"all"`` (every name of the registry, and with the
        realistic loop those of the loop's designs) (default: :data:`CAMPAIGN_CONTROLLERS`, with
        the realistic loop :data:`REALISTIC_CONTROLLERS`).
    realistic : bool
        Whether the realistic loop is on (its defaults).

    Raises
    ------
    OptionError
        On an unknown name (lists the allowed ones), a name given twice or an empty list.
    """
    from gantrylab.studies.compare.controllers import REGISTRY
    from gantrylab.studies.loop_designs import LOOP_DESIGNS

    known = tuple(dict.fromkeys((*REGISTRY, *LOOP_DESIGNS)))
    allowed = f"{', '.join(known)} (or all, alone)"
    if names is None:
        return REALISTIC_CONTROLLERS if realistic else CAMPAIGN_CONTROLLERS
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    try:
        names = list(names)
    except TypeError:
        raise OptionError(f"controllers = {_checks.show(names)} is invalid; allowed: names of {allowed}") from None
    if names == ["all"]:
        return known if realistic else tuple(REGISTRY)
    if not names:
        raise OptionError(f"controllers: none given; allowed: one or more of {allowed}")
    for n in names:
        _checks.choice("controller", n, known, allowed=allowed)
    if len(set(names)) != len(names):
        raise OptionError(f"controllers {', '.join(names)}: a name is given twice; allowed: each once")
    return tuple(names)


# ------------------------------------------------------------------------------------------------ runs
def _nan_metrics(n: int) -> dict:
    out = {m.name: np.full(n, math.nan) for m in _metrics.METRICS}
    out["move_time"][:] = math.inf
    out["settling_time"][:] = math.inf
    out["passed"] = np.zeros(n, dtype=bool)
    return out


@dataclass
class _Job:
    """What a run needs: the design, the plants, the windows (the worker processes read it)."""

    name: str
    controller: object
    plants: list
    planned_end: float
    t_end: float
    tail: float
    dt: float
    task: Task
    realistic: RealisticLoop | None
    draws: Draws


def _measure(job: _Job, t, x, theta, F) -> dict:
    return _metrics.measure(
        t, x, theta, F, job.task.distance, job.task.x_band, job.task.theta_band, job.planned_end, job.tail
    )


def _simulated(job: _Job, i: int) -> dict | None:
    """Run ``i`` (``len(plants) - 1``: the nominal crane) outside the engine; its metrics, None if it failed."""
    from gantrylab.model.numeric import crane_model

    plant = job.plants[i]
    model = crane_model(plant, "forced")
    try:
        if job.realistic is not None:
            res = _realistic_run(job, model, i)
        else:
            res = _simulate_run(job, model)
        m = _measure(job, res.t, res["x"], res["theta"], res["F"])
    except (GantrylabError, FloatingPointError):  # the run failed (diverged, left the model's range)
        return None
    if not all(np.all(np.isfinite(v)) for k, v in m.items() if k not in ("move_time", "settling_time")):
        return None
    return {k: v[0] for k, v in m.items()}


def _simulate_run(job: _Job, model):
    from gantrylab.sim import simulate
    from gantrylab.studies.compare.designs import Saturated

    ctl = Saturated(job.controller, job.task.force_limit)
    dt, extra, span = job.dt, {}, job.t_end
    if ctl.Ts is not None:  # outputs at its samples, RK4 steps of about dt in between
        dt = float(ctl.Ts) * max(1, round(job.dt / float(ctl.Ts)))
        extra = {"substeps": max(1, int(round(float(ctl.Ts) / job.dt)))}
        span = dt * math.ceil(job.t_end / dt - 1e-9)
    return simulate(model, (0.0, span), np.zeros(4), controller=ctl, dt=dt, **extra)


def _realistic_run(job: _Job, model, i: int):
    from gantrylab.sim.loop import Sampled, run_loop

    loop = job.realistic
    ctl = job.controller
    Ts = loop.Ts if ctl.Ts is None else float(ctl.Ts)
    if ctl.Ts is None:
        ctl = Sampled(ctl, Ts, substeps=4)
    span = Ts * math.ceil(job.t_end / Ts - 1e-9)
    k = i if i < job.draws.n else None  # the last run is the nominal crane's: no wind, sensors of seed 0
    sensors = loop.sensors(job.draws.seeds["sensors"][k] if k is not None else 0)
    dist = []
    if k is not None and "wind_deflection" in job.draws.values:
        wind = loop.wind(
            job.draws.value("wind_deflection", k),
            job.draws.value("gust_intensity", k, 0.0),
            job.draws.seeds["wind"][k],
            span,
        )
        dist = [wind] if wind is not None else []
    return run_loop(model, ctl, (0.0, span), drive=loop.drive, sensors=sensors, disturbances=dist,
                    substeps=loop.substeps)  # fmt: skip


_WORKER: dict = {}


def _keep(jobs) -> None:
    _WORKER["jobs"] = jobs


def _run_piece(piece) -> tuple[list, float]:
    """The metrics of a piece's runs, and the wall time they took [s]."""
    name, idx = piece
    job = _WORKER["jobs"][name]
    t0 = time.perf_counter()
    return [_simulated(job, i) for i in idx], time.perf_counter() - t0


def _run_outside(jobs: dict, pieces: list, workers: int | None) -> list:
    """The metrics of every ``(name, indices)`` piece outside the engine, in forked workers where possible."""
    from concurrent.futures.process import BrokenProcessPool

    from gantrylab.studies.compare.workers import available_workers, fork_pool, stop_pool

    _keep(jobs)
    pool = fork_pool(min(len(pieces), available_workers(workers)), _keep, (jobs,)) if pieces else None
    if pool is None:
        return [_run_piece(p) for p in pieces]
    try:
        futures = [pool.submit(_run_piece, p) for p in pieces]
        out = []
        for p, f in zip(pieces, futures):
            try:
                out.append(f.result())
            except BrokenProcessPool:  # a worker died: this piece here instead
                out.append(_run_piece(p))
    except BaseException:
        stop_pool(pool, now=True)
        raise
    stop_pool(pool)
    return out


def _engine_runs(job: _Job, loop, rows) -> tuple[dict, np.ndarray]:
    """The engine's runs of every plant of ``job`` (the last the nominal one), in batches; failed ones flagged.

    ``rows`` is one run's ``(P, G, tables)`` shared by every plant but for the plant's
    parameters, or a list of each plant's.
    """
    from gantrylab.fast.loops import stack_rows

    n = len(job.plants)
    shared = not isinstance(rows, list)
    if shared:
        _, G, TAB = stack_rows(loop, [rows])
        PM = np.array([[float(getattr(p, k)) for k in loop.param_names] for p in job.plants])
    out = _nan_metrics(n)
    ok = np.zeros(n, dtype=bool)
    cols = [loop.column(c) for c in ("x", "theta", "F")]
    for a in range(0, n, BATCH):
        b = min(n, a + BATCH)
        if shared:
            P = PM[a:b]
        else:
            P, G, TAB = stack_rows(loop, rows[a:b])
        res = loop.run(
            P, G, np.zeros(loop.plant_states), (0.0, job.t_end), dt=job.dt, rtol=RTOL, atol=ATOL,
            trajectories=True, tables=TAB, chunk=16,
        )  # fmt: skip
        good = res.status[:, 0] == 1
        Y = res.trajectories
        m = _measure(job, res.t, Y[:, :, cols[0]], Y[:, :, cols[1]], Y[:, :, cols[2]])
        for k, v in m.items():
            out[k][a:b] = np.where(good, v, out[k][a:b])
        ok[a:b] = good
    return out, ok


def _same_rows(r1, r2) -> bool:
    """Whether two runs' rows differ in the plant's parameters ``P`` only."""
    if not np.array_equal(r1[1], r2[1]) or r1[2].keys() != r2[2].keys():
        return False
    for k in r1[2]:
        (t1, v1), (t2, v2) = r1[2][k], r2[2][k]
        if not (np.array_equal(t1, t2) and np.array_equal(v1, v2)):
            return False
    return True


def _engine_rows(loop, controller, params, plants, F):
    """The engine's rows of a design on every plant: one run's, shared, or a list; None if it does not run there.

    A design whose rows on a drawn plant differ from its nominal ones in the
    plant's parameters only shares the nominal rows (the common case: the law
    and its internal model are the nominal design's).
    """
    from gantrylab.studies.compare.engine import design_rows

    rows0 = design_rows(loop, controller, params, F)
    if rows0 is None:
        return None
    probe = design_rows(loop, controller, plants[0], F)
    if probe is not None and _same_rows(probe, rows0):
        return rows0
    rows = [design_rows(loop, controller, p, F) for p in plants]
    return None if any(r is None for r in rows) else rows


def run_campaign(
    params: CraneParams,
    task: Task,
    controllers=None,
    *,
    draws: int | Draws = 1000,
    seed: int = 0,
    realistic: bool | RealisticLoop = False,
    crane: str = "",
    engine: bool = True,
    workers: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> Campaign:
    """Design every controller on the nominal crane and run it on the same drawn plants (module notes).

    Parameters
    ----------
    params : CraneParams
        The nominal crane (run as the forced crane: its spring ``K`` is not used).
    task : Task
        The move, with a force limit.
    controllers : sequence of str, optional
        Registry names and those of :data:`~gantrylab.studies.loop_designs.LOOP_DESIGNS` (default
        :data:`CAMPAIGN_CONTROLLERS`, with the realistic loop :data:`REALISTIC_CONTROLLERS`).
    draws : int or Draws
        The number of draws (drawn from ``seed`` with the default uncertainties), or the draws.
    seed : int
        The seed of the draws (when ``draws`` is a number).
    realistic : bool or RealisticLoop
        Run every controller through the realistic loop (True: :func:`realistic_loop` of the
        crane and task).
    crane : str
        The crane's name, for the record.
    engine : bool
        Run on the compiled engine where the design runs there (False: every run outside it).
    workers : int, optional
        Processes for the runs outside the engine (default: the CPUs available; 1: in this one).
    progress : callable, optional
        Receives a line of text at each stage.

    Returns
    -------
    Campaign

    Raises
    ------
    OptionError
        On an unknown controller, a task without a force limit, a bad number of draws or seed.
    ParameterError
        If a drawn crane is invalid (names the draw).

    Examples
    --------
    >>> from gantrylab import CraneParams
    >>> from gantrylab.control.task import task_for
    >>> p = CraneParams.preset("light")
    >>> c = run_campaign(p, task_for(p, 0.5, force_limit=2.0), ["zvd+lqr", "lqr"], draws=20)  # doctest: +SKIP
    >>> c.runs["zvd+lqr"].metrics["residual_sway_max"].shape  # doctest: +SKIP
    (20,)
    """
    from gantrylab.control import scaling
    from gantrylab.model.numeric import crane_model
    from gantrylab.studies.compare.controllers import REGISTRY, NotApplicable
    from gantrylab.studies.loop_designs import LOOP_DESIGNS, loop_design
    from gantrylab.studies.scaled import ScaledCache, scaled_design

    t_start = time.perf_counter()
    names = campaign_controllers(controllers, realistic is not False)
    if not isinstance(task, Task):
        raise OptionError(f"task must be a gantrylab.control.task.Task, got {type(task).__name__}")
    if task.force_limit is None:
        raise OptionError("task.force_limit = None; allowed: a force limit > 0 [N] (the designs act through a force)")
    if not isinstance(params, CraneParams):
        raise OptionError(f"params must be a CraneParams, got {type(params).__name__}")
    params = params.replace(K=0.0)  # the forced crane: no spring
    d = draws if isinstance(draws, Draws) else draw(draws, seed)
    if isinstance(realistic, RealisticLoop):
        loop_r = realistic
    elif realistic is True:
        loop_r = realistic_loop(params, task)
    elif realistic is False:
        loop_r = None
    else:
        raise OptionError(f"realistic = {_checks.show(realistic)} is invalid; allowed: True, False or a RealisticLoop")
    say = progress
    plants = d.plants(params) + [params]  # the last run: the nominal crane
    recorded = np.array([[float(getattr(p, k)) for k in PLANT_FIELDS] for p in plants[:-1]])

    model = crane_model(params, "forced")
    period = 2 * math.pi / scaling.sway_frequency(model)
    horizon = _metrics.HORIZON_PERIODS * period
    tail = _metrics.TAIL_PERIODS * period
    dt = period / _metrics.SAMPLES_PER_PERIOD

    cache = ScaledCache(task)
    runs: dict[str, ControllerRuns] = {}
    jobs: dict[str, _Job] = {}
    for n in names:
        if say is not None:
            say(f"designing {n}")
        t0 = time.perf_counter()
        try:
            if loop_r is not None and n in LOOP_DESIGNS:
                design = loop_design(n, model, task, loop_r)
            elif n not in REGISTRY:
                raise NotApplicable(f"{n}: needs the realistic loop (a drive to plan through); run with it on")
            else:
                design = scaled_design(n, model, task, cache)
        except NotApplicable as exc:
            runs[n] = ControllerRuns(n, "n/a", str(exc), design_seconds=time.perf_counter() - t0)
            continue
        except GantrylabError as exc:
            runs[n] = ControllerRuns(n, "failed", f"design failed: {exc}", design_seconds=time.perf_counter() - t0)
            continue
        planned = design.planned_end
        if planned is None or not math.isfinite(planned):
            planned = _own_end(design, params, task, period)
        t_end = planned + horizon
        runs[n] = ControllerRuns(
            n, "ok", planned_end=float(planned), t_end=float(t_end), design_seconds=time.perf_counter() - t0,
            info=design.info,
        )  # fmt: skip
        jobs[n] = _Job(n, design.controller, plants, float(planned), float(t_end), tail, dt, task, loop_r, d)
    t_designed = time.perf_counter()

    # the engine's runs, then the rest (in forked workers)
    N = len(plants)
    results = {n: (_nan_metrics(N), np.zeros(N, dtype=bool), np.zeros(N, dtype=bool)) for n in jobs}
    pending: dict[str, np.ndarray] = {}
    loop = None
    seconds: dict[str, float] = dict.fromkeys(jobs, 0.0)
    for n, job in jobs.items():
        rows0 = None
        if engine and loop_r is None:
            from gantrylab.fast.loops import design_loop

            loop = design_loop() if loop is None else loop
            rows0 = _engine_rows(loop, job.controller, params, plants, task.force_limit)
        if rows0 is None:
            pending[n] = np.arange(N)
            continue
        t0 = time.perf_counter()
        m, ok = _engine_runs(job, loop, rows0)
        results[n] = (m, ok.copy(), np.zeros(N, dtype=bool))
        if not ok.all():
            pending[n] = np.flatnonzero(~ok)
        seconds[n] += time.perf_counter() - t0
        if say is not None:
            say(f"{n}: {int(ok.sum())} runs on the engine in {seconds[n]:.1f} s")
    pieces = []
    for n, idx in pending.items():
        step = max(1, math.ceil(idx.size / (4 * max(1, _workers(workers)))))
        pieces += [(n, idx[a : a + step]) for a in range(0, idx.size, step)]
    if pieces and say is not None:
        where = "the realistic loop" if loop_r is not None else "simulate"
        say(f"{sum(p[1].size for p in pieces)} runs through {where}")
    done = _run_outside(jobs, pieces, workers)
    for (n, idx), (values, took) in zip(pieces, done):
        m, _, failed = results[n]
        for i, v in zip(idx, values):
            if v is None:
                failed[i] = True
                continue
            for k, x in v.items():
                m[k][i] = x
        seconds[n] += took
    for n, (m, on_engine, failed) in results.items():
        r = runs[n]
        r.metrics = {k: v[:-1].copy() for k, v in m.items()}
        r.nominal = {k: (bool(v[-1]) if k == "passed" else float(v[-1])) for k, v in m.items()}
        r.engine = on_engine[:-1].copy()
        r.failed = failed[:-1].copy()
        r.plants = recorded.copy()
        if loop_r is not None:
            r.seeds = np.column_stack([d.seeds["wind"], d.seeds["sensors"]])
        r.run_seconds = seconds[n]
    t_done = time.perf_counter()
    settings = {
        "metrics": _metrics.definitions(),
        "sway_period_s": period,
        "horizon_s": horizon,
        "tail_s": tail,
        "dt_s": dt,
        "engine_rtol": RTOL,
        "engine_atol": ATOL,
        "realistic": None if loop_r is None else loop_r.describe(),
        "task": task.as_dict(),
        "crane": crane,
        "params": params.as_dict(),
        "draws": d.as_dict(),
    }
    secs = {"design": t_designed - t_start, "runs": t_done - t_designed, "total": t_done - t_start}
    return Campaign(crane, params, task, d, loop_r, runs, settings, secs)


def _workers(workers: int | None) -> int:
    from gantrylab.studies.compare.workers import available_workers

    return available_workers(workers)


def _own_end(design, params: CraneParams, task: Task, period: float) -> float:
    """A design without a planned end: when it arrives on the nominal crane (else the run's half)."""
    from gantrylab.model.numeric import crane_model
    from gantrylab.sim.metrics import arrival_time
    from gantrylab.studies.scaled import run_length

    model = crane_model(params, "forced")
    t_end, dt = run_length(model, task, [design])
    job = _Job("", design.controller, [params], t_end / 2, t_end, period, dt, task, None, draw(1, 0))
    try:
        res = _simulate_run(job, model)
    except GantrylabError:
        return t_end / 2
    own = arrival_time(res.t, res["x"], res["theta"], task.distance, task.x_band, task.theta_band)
    return own if math.isfinite(own) else t_end / 2
