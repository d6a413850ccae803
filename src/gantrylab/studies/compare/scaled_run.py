r"""The standard scenarios on any crane: tasks and designs from the crane's own scales, the realistic loop on or off.

:func:`compare_cranes` runs the comparison's scenarios (each distance, the
nominal plant and the rope and payload perturbations, each plant's own
time-optimal move) on one or more cranes, each a
:class:`~gantrylab.params.CraneParams` under a name.  Two kinds of design:

- ``designs="scaled"``: every controller designed from the crane's own scales.
  The task of each distance is :func:`gantrylab.control.task.task_for` (force
  limit :math:`(M + m_1 + m_2)\,g/20` unless one is given, position band
  :math:`d/250`, sway band from the equivalent pendulum length); each
  controller is :func:`gantrylab.studies.scaled.scaled_design` (Bryson's
  weights, the tanh path within the task's limits, the shapers on the crane's
  own sway mode, the time-optimal move of the task).  The runs last
  :func:`gantrylab.studies.scaled.run_length` (twice the latest planned end
  plus four sway periods) sampled at a 500th of the sway period, unless
  ``t_end`` and ``dt`` are given; the moves are measured against the task's
  bands.
- ``designs="paper"``: the registry's designs with the constants sized for the
  paper's crane (:mod:`gantrylab.studies.compare.controllers`: the LQR weights,
  2 N, the ``tuned`` gains), measured against 2 mm and 0.1°, over 10 s sampled
  every 1 ms: the designs of :func:`gantrylab.studies.compare.run.compare`.
  :func:`~gantrylab.studies.compare.run.compare` runs them itself with the
  realistic loop off; here they run through the realistic loop.

The perturbed plants are those of
:func:`~gantrylab.studies.compare.scenarios.standard_scenarios`, but for the
scaled designs the rope's factor scales the load's radius ``r`` with it (as a
campaign's draws do, :data:`gantrylab.studies.campaign.draws.PLANT_UNCERTAINTIES`):
the load keeps its proportions, so that a rigid pendulum's equivalent sphere
stays on its shortened rope.

**The realistic loop** (``realistic=True``): every run goes through
:func:`gantrylab.sim.loop.run_loop` as a campaign's run on its nominal crane does
(:func:`gantrylab.studies.campaign.run._realistic_run`): sampled at the control
period behind a lagging, slew-limited drive, through quantised and noisy
sensors (the noise of seed 0, the same for every controller and plant), with
no wind (the scenarios perturb the rope and the payload only; a campaign draws
the wind).  The loop is sized from the nominal crane and the task
(:func:`gantrylab.studies.campaign.realistic.realistic_loop`) and the metrics are
measured on its samples.  The designs do not know the drive.  The reference
:math:`T^*` stays the ideal actuator's time-optimal move.

A move *arrives* as in the paper's comparison (inside the bands from some
sample to the end of the run) and, here, at least one sway period before the
run ends: a run that enters the bands in its last sway period has not shown
that it stays there, and its move time is infinite (its note says so).

The default distances (:func:`default_distances`) are the paper's 0.2, 0.5 and
1 m for a crane of the laboratory's size, else those scaled by the ratio of the
crane's equivalent pendulum length to the paper crane's.

The scaled time-optimal moves (IPOPT solves) are kept on disk as
the paper's are (:mod:`~gantrylab.studies.compare.store`, kind
``scaled_time_optimal``) and those not kept yet are solved side by side in
worker processes; the realistic runs are spread over worker processes too.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from gantrylab import _checks
from gantrylab.control.task import Task, equivalent_length, task_for
from gantrylab.errors import GantrylabError, OptionError, ParameterError
from gantrylab.model.numeric import crane_model
from gantrylab.params import CraneParams, preset
from gantrylab.sim.metrics import THETA_BAND, X_BAND, arrival_time, move_metrics
from gantrylab.sim.progress import Progress
from gantrylab.studies.compare.controllers import (
    REGISTRY,
    DesignCache,
    NotApplicable,
    _casadi_version,
    _decode_move,
    _move_record,
    resolve_controllers,
)
from gantrylab.studies.compare.scenarios import DISTANCES, FORCE_LIMIT, PERTURBATIONS, Scenario, check_distances
from gantrylab.studies.compare.store import code_files
from gantrylab.studies.compare.workers import available_workers, fork_pool, stop_pool

__all__ = [
    "compare_cranes",
    "default_distances",
    "perturbed_plant",
    "scaled_conclusions",
    "crane_label",
    "DESIGNS",
    "LAB_SCALE",
    "PAPER_LENGTH",
    "SWAY_ROBUST_FACTOR",
    "SCALED_TIME_OPTIMAL_FILES",
    "SCALED_LABELS",
]

#: The kinds of design: ``"paper"`` (the registry's constants sized for the paper's crane) or ``"scaled"``.
DESIGNS = ("paper", "scaled")
#: The paper crane's equivalent pendulum length [m] (:func:`~gantrylab.control.task.equivalent_length`).
PAPER_LENGTH = equivalent_length(preset("paper"))
#: A crane whose equivalent pendulum length is within this factor of the paper's takes the paper's distances.
LAB_SCALE = 10.0
#: The residual sway a fast-and-robust controller may keep on the rope scenarios, in sway bands
#: (the paper's 0.5° against its 0.1° band).
SWAY_ROBUST_FACTOR = 5.0
#: Move time / T* within which a controller counts as fast (the paper's comparison's 1.3).
FAST_RATIO = 1.3
#: The labels of the scaled designs that differ from the registry's (its ``pid`` has the ``tuned`` gains).
SCALED_LABELS = {"pid": "two-PID (Bryson LQI gains), tanh path"}
#: Samples of one run of the paper's comparison (10 s every 1 ms): a batch of engine runs holds at most
#: :data:`~gantrylab.studies.compare.run.ENGINE_BATCH` times as many.
PAPER_SAMPLES = 10_001
#: The options of the scaled time-optimal moves (those of :func:`gantrylab.control.scaling.time_optimal`).
SCALED_TIME_OPTIMAL_OPTIONS = {"N": 80, "substeps": 4}
#: Source files the scaled time-optimal moves depend on (the model, the task, the solver and its scaling).
SCALED_TIME_OPTIMAL_FILES = code_files(("model",), ("control/optimal.py", "control/scaling.py", "control/task.py"))


def default_distances(params: CraneParams) -> tuple[float, ...]:
    r"""The scenarios' distances on a crane [m]: the paper's, scaled to a crane of another size.

    With :math:`s = \ell_e/\ell_{e,paper}` the ratio of the crane's equivalent
    pendulum length (:func:`~gantrylab.control.task.equivalent_length`) to the
    paper crane's (0.193 m): the paper's 0.2, 0.5 and 1 m when
    :math:`1/10 \le s \le 10` (a crane of the laboratory's size), else those times
    :math:`s`, to two significant digits (the industrial preset's 12 m rope:
    12, 31 and 62 m).

    Examples
    --------
    >>> default_distances(preset("industrial"))
    (12.0, 31.0, 62.0)
    >>> default_distances(preset("light"))
    (0.2, 0.5, 1.0)
    """
    s = equivalent_length(params) / PAPER_LENGTH
    if 1.0 / LAB_SCALE <= s <= LAB_SCALE:
        return DISTANCES
    return tuple(float(f"{d * s:.2g}") for d in DISTANCES)


def perturbed_plant(params: CraneParams, name: str, factor: float, designs: str = "scaled") -> CraneParams:
    """The plant of a perturbation: ``params`` with ``name`` scaled by ``factor`` (module notes).

    For the scaled designs the rope's factor (``"l"``) scales the load's radius
    ``r`` too; for the paper's designs ``l`` alone is scaled, as in
    :func:`~gantrylab.studies.compare.scenarios.standard_scenarios`.

    Raises
    ------
    OptionError
        If the perturbed crane is invalid (names the perturbation).
    """
    from gantrylab import _checks
    from gantrylab.params import FIELDS

    _checks.choice("perturbation", name, tuple(FIELDS))
    changes = {name: getattr(params, name) * factor}
    if name == "l" and designs == "scaled":
        changes["r"] = params.r * factor
    try:
        return params.replace(**changes)
    except ParameterError as exc:
        raise OptionError(f"perturbation {name} x{factor:g} gives an invalid crane: {exc}") from None


def crane_label(name: str, params: CraneParams) -> str:
    """The crane's name in tables and figures: its key and its size."""
    load = params.m1 + params.m2
    return f"{name} crane (cart {params.M:.4g} kg, load {load:.4g} kg, rope {params.l:.4g} m, b1 = {params.b1:g})"


# ------------------------------------------------------------------------------ the scaled time-optimal moves
def _to_inputs(params: CraneParams, task: Task) -> dict:
    return {"params": params.as_dict(), "config": "forced", "task": task.as_dict(), **SCALED_TIME_OPTIMAL_OPTIONS}


def _solve_scaled(params: CraneParams, task: Task) -> dict:
    """The scaled time-optimal move of a crane and task as a JSON-ready record (also run in workers)."""
    from gantrylab.control import scaling

    return _move_record(scaling.time_optimal(crane_model(params, "forced"), task, **SCALED_TIME_OPTIMAL_OPTIONS))


def _decode_scaled(v: dict):
    return _decode_move(v, SCALED_TIME_OPTIMAL_OPTIONS["N"])


def _scaled_cache_class():
    from gantrylab.studies.scaled import ScaledCache

    class StoredScaledCache(ScaledCache):
        """A :class:`~gantrylab.studies.scaled.ScaledCache` whose time-optimal moves are kept on disk.

        The moves are those of :func:`gantrylab.control.scaling.time_optimal`, verified
        on the engine as :class:`~gantrylab.studies.scaled.ScaledCache` verifies them;
        the ones missing on disk may be solved beforehand in workers (``solving``:
        a dict of futures shared by the caches of one comparison).
        """

        def __init__(self, task: Task, solving: dict) -> None:
            super().__init__(task)
            self.solving = solving

        def time_optimal(self, model, d: float, force: float):
            task = self.task.replace(distance=float(d), force_limit=float(force))
            return self.get(("stored-scaled-to", model.params, task), lambda: self._verified_move(model, task))

        def move(self, params: CraneParams, task: Task, model=None):
            """The move (not verified): from disk, from a worker, or solved here."""
            future = self.solving.pop((params, task), None)

            def make():
                if future is not None:
                    from concurrent.futures.process import BrokenProcessPool

                    try:
                        return future.result()
                    except BrokenProcessPool:  # the worker died: solved here instead
                        pass
                return _solve_scaled(params, task)

            return self.disk.get("scaled_time_optimal", _to_inputs(params, task), SCALED_TIME_OPTIMAL_FILES, make,
                                 _decode_scaled, versions=_casadi_version())  # fmt: skip

        def _verified_move(self, model, task: Task):
            from dataclasses import replace

            from gantrylab.studies.compare.engine import verify_move

            mv = self.move(model.params, task)
            return replace(mv, verification=verify_move(model, mv))

    return StoredScaledCache


# ------------------------------------------------------------------------------------------------ setups
@dataclass
class _Setup:
    """One crane and distance: its task, design cache, designs and the length of its runs."""

    crane: str
    distance: float
    params: CraneParams
    task: Task
    cache: object
    model: object
    loop: object = None  # the realistic loop, if on
    t_end: float = math.nan
    dt: float = math.nan
    period: float = math.nan

    @property
    def key(self) -> str:
        return f"{self.crane}/d={self.distance:g}"


@dataclass
class _Job:
    """A closed loop to run: the scenario, the controller's name and design, the setup, the optima."""

    scenario: Scenario
    name: str
    design: object
    setup: _Setup
    t_opt_nom: float
    t_opt_own: float | None
    keep: bool


def _paper_task(d: float, force_limit: float) -> Task:
    """The task the paper's designs are measured against: 2 mm, 0.1°, the force limit."""
    return Task(distance=d, x_band=X_BAND, theta_band=THETA_BAND, force_limit=force_limit)


def compare_cranes(
    cranes: Mapping[str, CraneParams],
    *,
    designs: str = "scaled",
    distances=None,
    controllers=None,
    force_limit: float | None = None,
    perturbations=PERTURBATIONS,
    dt: float | None = None,
    t_end: float | None = None,
    own_optimum: bool = True,
    realistic: bool = False,
    traces: Callable[[Scenario], bool] | None = None,
    progress: Callable[[str], None] | None = None,
    workers: int | None = None,
    light_b1: float | None = None,
):
    """The standard scenarios on each crane, designs scaled to it or the paper's, the realistic loop on or off.

    Parameters
    ----------
    cranes : mapping of str to CraneParams
        The cranes by name (run as the forced crane: the spring ``K`` is not used).
    designs : {"scaled", "paper"}
        The designs (module notes).
    distances : sequence of float, optional
        Move distances [m], > 0 (default: :func:`default_distances` of each crane for the
        scaled designs, the paper's 0.2, 0.5, 1 m for the paper's).
    controllers : sequence of str or str, optional
        Registry names (default :data:`~gantrylab.studies.compare.controllers.DEFAULT_CONTROLLERS`).
    force_limit : float, optional
        ``|F|`` limit [N], > 0 (default: the task's, :math:`(M + m_1 + m_2)\\,g/20`, for the
        scaled designs; 2 N for the paper's).
    perturbations : sequence of (str, float)
        Plant perturbations (default l x0.8, x1.2, m1 x0.5, x1.5; :func:`perturbed_plant`).
    dt, t_end : float, optional
        Sampling of the metrics and length of each run [s] (default: the scaled designs'
        :func:`~gantrylab.studies.scaled.run_length` of each crane and distance; the paper's
        1 ms and 10 s).  With the realistic loop the runs are sampled at its period and ``dt``
        must not be given.
    own_optimum : bool
        Also solve the time-optimal move of each perturbed plant.
    realistic : bool
        Run every closed loop through the realistic loop (module notes).
    traces : callable, optional
        ``traces(scenario) -> bool``: keep that scenario's signals (default: the nominal ones).
    progress : callable or Progress, optional
        As :func:`~gantrylab.studies.compare.run.compare`.
    workers : int, optional
        Processes for the time-optimal moves not kept on disk and for the realistic runs
        (default: the CPUs available; 1: all in this process).
    light_b1 : float, optional
        Recorded in the options (the pivot friction of a crane named ``light``).

    Returns
    -------
    Comparison
        Its ``options`` hold, beside those of :func:`~gantrylab.studies.compare.run.compare`,
        ``designs``, ``realistic``, ``crane_labels`` and ``tasks`` (per crane and distance:
        the task, the runs' length and sampling, the sway period and the realistic loop's
        settings); ``force_limit_N`` is by crane.  Every row has the task's bands and limit.

    Raises
    ------
    OptionError
        On a bad option (named, with its allowed range), a perturbation that makes a crane
        invalid, or a run too short for a design.
    """
    from gantrylab.studies.compare.run import Comparison

    t_all = time.perf_counter()
    designs = _checks.choice("designs", designs, DESIGNS)
    if not isinstance(cranes, Mapping) or not cranes:
        raise OptionError("cranes must be a non-empty mapping of names to CraneParams")
    for name, p in cranes.items():
        if not isinstance(p, CraneParams):
            raise OptionError(f"cranes[{name!r}] must be a CraneParams, got {type(p).__name__}")
    names = resolve_controllers(controllers)
    if not isinstance(realistic, bool):
        raise OptionError(f"realistic = {_checks.show(realistic)} is invalid; allowed: True or False")
    if realistic and dt is not None:
        raise OptionError(
            f"dt = {_checks.show(dt)} does not apply with the realistic loop (its runs are sampled at the control "
            "period); allowed: None"
        )
    fl = None if force_limit is None else _checks.positive("force_limit", force_limit, unit="N")
    if dt is not None:
        dt = _checks.number("dt", dt, 0.0, None, allowed="a finite number > 0 [s] (at most a 50th of the sway period)")
    t_end = None if t_end is None else _checks.positive("t_end", t_end, unit="s")
    _checks.integer("workers", workers, 1, none=True)
    ds_given = None if distances is None else check_distances(distances)
    perturbations = [(str(p), float(f)) for p, f in perturbations]
    meter = progress if isinstance(progress, Progress) else None
    say = (lambda line: None) if (progress is None or meter is not None) else progress
    keep = traces or (lambda s: s.is_nominal)
    solving: dict = {}
    paper_cache = DesignCache() if designs == "paper" else None
    StoredScaledCache = _scaled_cache_class() if designs == "scaled" else None

    # the setups and scenarios
    setups: list[_Setup] = []
    scenarios: list[tuple[Scenario, _Setup]] = []
    for crane, params in cranes.items():
        params = params.replace(K=0.0) if designs == "scaled" else params
        model = crane_model(params, "forced")
        if ds_given is not None:
            ds = ds_given
        else:
            ds = default_distances(params) if designs == "scaled" else DISTANCES
        for d in ds:
            if designs == "scaled":
                task = task_for(params, d, force_limit=fl)
                cache = StoredScaledCache(task, solving)
            else:
                task = _paper_task(d, FORCE_LIMIT if fl is None else fl)
                cache = paper_cache
            st = _Setup(crane, d, params, task, cache, model)
            st.period = 2 * math.pi / _sway_frequency(model)
            if dt is not None and dt > st.period / 50:
                raise OptionError(
                    f"dt = {dt:g} s is too coarse for the {crane} crane (sway period {st.period:.4g} s); "
                    f"allowed: 0 < dt <= {st.period / 50:.4g} s (a 50th of the sway period)"
                )
            setups.append(st)
            scenarios.append((Scenario(crane, d, params, params, None, 1.0, task.force_limit), st))
            for par, fac in perturbations:
                plant = perturbed_plant(params, par, fac, designs)
                scenarios.append((Scenario(crane, d, params, plant, par, fac, task.force_limit), st))
    if realistic:
        from gantrylab.studies.campaign.realistic import realistic_loop

        for st in setups:
            st.loop = realistic_loop(st.params, st.task)
    if meter is not None:
        meter.start(len(scenarios) * len(names), "closed loops")
        meter.headline = lambda seconds, fraction: (
            f"{meter.label}: {len(names)} controller(s) on {len(scenarios)} scenario(s), "
            f"{len(scenarios) * len(names)} closed loops" + (" through the realistic loop" if realistic else "")
        )
        meter.reveal()

    # the time-optimal moves, solved beforehand where they are not on disk
    jobs = []
    for sc, st in scenarios:
        if sc.is_nominal:
            jobs.append((sc.plant, st.task))
            jobs += [(sc.plant, st.task.replace(force_limit=frac * st.task.force_limit))
                     for n in names for frac in REGISTRY[n].optima if frac != 1.0]  # fmt: skip
        elif own_optimum:
            jobs.append((sc.plant, st.task))
    pool = None
    try:
        if designs == "paper":
            paper_cache.start_time_optimal([(p, t.distance, t.force_limit) for p, t in jobs], workers)
        else:
            pool = _start_scaled(jobs, solving, setups[0].cache, workers)
        runs, designed, optima = _design_all(scenarios, setups, names, designs, own_optimum, t_end, dt, keep,
                                             meter, say)  # fmt: skip
    except BaseException:
        if paper_cache is not None:
            paper_cache.close(stop=True)
        stop_pool(pool, now=True)
        raise
    if paper_cache is not None:
        paper_cache.close()
    stop_pool(pool)
    solving.clear()
    runs = _run_all(runs, realistic, workers, meter)
    if meter is not None:
        meter.update(len(runs), "")
        meter.close()
    disk_hits = sum(st.cache.disk.hits for st in _unique_caches(setups))
    disk_stored = sum(st.cache.disk.stored for st in _unique_caches(setups))
    hits = sum(st.cache.hits for st in _unique_caches(setups))
    misses = sum(st.cache.misses for st in _unique_caches(setups))
    comp = Comparison(
        runs=runs,
        options={
            "designs": designs,
            "realistic": realistic,
            "distances_m": list(dict.fromkeys(st.distance for st in setups)),
            "controllers": list(names),
            "force_limit_N": {st.crane: st.task.force_limit for st in setups},
            "cranes": list(cranes),
            "crane_labels": {c: crane_label(c, p) for c, p in cranes.items()},
            "labels": {n: (SCALED_LABELS.get(n) if designs == "scaled" else None) or REGISTRY[n].label for n in names},
            "light_b1": light_b1 if "light" in cranes else None,
            "perturbations": [list(p) for p in perturbations],
            "dt_s": dt,
            "t_end_s": t_end,
            "own_optimum": own_optimum,
            "tasks": {
                st.key: {
                    "task": st.task.as_dict(),
                    "t_end_s": st.t_end,
                    "dt_s": st.dt,
                    "sway_period_s": st.period,
                    "realistic_loop": None if st.loop is None else st.loop.describe(),
                }
                for st in setups
            },
        },
        optima=optima,
        designs={
            f"{k[0]}/d={k[1]:g}/{k[2]}": (v.info if not isinstance(v, tuple) else {"status": v[0], "note": v[1]})
            for k, v in designed.items()
        },
        conclusions={},
        seconds=0.0,
        cache={"hits": hits, "misses": misses, "disk_hits": disk_hits, "disk_stored": disk_stored},
    )
    comp.conclusions = scaled_conclusions(comp)
    comp.seconds = time.perf_counter() - t_all
    return comp


def _scaled_base():
    from gantrylab.studies.scaled import ScaledCache

    return ScaledCache


def _unique_caches(setups):
    seen, out = set(), []
    for st in setups:
        if id(st.cache) not in seen:
            seen.add(id(st.cache))
            out.append(st)
    return out


def _sway_frequency(model) -> float:
    from gantrylab.control import scaling

    return scaling.sway_frequency(model)


def _start_scaled(jobs, solving: dict, cache, workers: int | None):
    """Start solving, in worker processes, the scaled time-optimal moves of ``jobs`` not kept on disk."""
    todo = []
    for params, task in jobs:
        key = (params, task)
        if key in todo or key in solving:
            continue
        stored = cache.disk.load("scaled_time_optimal", _to_inputs(params, task), SCALED_TIME_OPTIMAL_FILES,
                                 _decode_scaled, _casadi_version())  # fmt: skip
        if stored is None:
            todo.append(key)
    pool = fork_pool(min(len(todo), available_workers(workers)))
    if pool is None:
        return None
    for params, task in todo:
        solving[(params, task)] = pool.submit(_solve_scaled, params, task)
    return pool


def _design_all(scenarios, setups, names, designs, own_optimum, t_end, dt, keep, meter, say):
    """Every design of every setup, the optima, and the closed loops to run (or the runs that are not)."""
    from gantrylab.studies.compare.run import Run
    from gantrylab.studies.scaled import run_length, scaled_design

    designed: dict = {}
    optima: dict = {}
    runs: list = []
    lengths: dict = {}
    done = 0
    for sc, st in scenarios:
        if meter is not None:
            meter.update(done, f"{sc.key}: time-optimal moves")
        nom = st.model
        t_opt_nom = st.cache.time_optimal(nom, st.distance, st.task.force_limit).T
        t_opt_own = None
        if sc.is_nominal:
            t_opt_own = t_opt_nom
        elif own_optimum:
            t_opt_own = st.cache.time_optimal(crane_model(sc.plant, "forced"), st.distance, st.task.force_limit).T
        optima[sc.key] = {"nominal_s": t_opt_nom, "own_s": t_opt_own}
        say(
            f"compare: {sc.key}: T*_nominal = {t_opt_nom:.3f} s"
            + (f", T*_own = {t_opt_own:.3f} s" if t_opt_own is not None else "")
        )
        if id(st) not in lengths:  # the setup's designs, then its runs' length
            for name in names:
                dkey = (st.crane, st.distance, name)
                t0 = time.perf_counter()
                try:
                    if designs == "scaled":
                        designed[dkey] = scaled_design(name, nom, st.task, st.cache)
                    else:
                        designed[dkey] = REGISTRY[name].build(nom, st.distance, st.task.force_limit, st.cache)
                except NotApplicable as exc:
                    designed[dkey] = ("n/a", str(exc))
                except GantrylabError as exc:
                    designed[dkey] = ("failed", f"design failed: {exc}")
                if not isinstance(designed[dkey], tuple):
                    designed[dkey].info["design_seconds"] = time.perf_counter() - t0
            ok = [designed[(st.crane, st.distance, n)] for n in names]
            ok = [d for d in ok if not isinstance(d, tuple)]
            if designs == "scaled":
                auto_end, auto_dt = run_length(nom, st.task, ok) if ok else (10 * st.period, st.period / 500)
            else:
                auto_end, auto_dt = 10.0, 1e-3
            st.t_end = auto_end if t_end is None else t_end
            st.dt = (st.loop.Ts if st.loop is not None else auto_dt) if dt is None else dt
            for name in names:
                d = designed[(st.crane, st.distance, name)]
                if not isinstance(d, tuple):
                    _check_length(name, d, st.t_end)
            lengths[id(st)] = True
        for name in names:
            if meter is not None:
                meter.update(done, f"{sc.key}: {name}")
            design = designed[(st.crane, st.distance, name)]
            if isinstance(design, tuple):
                runs.append(Run(sc, name, design[0], design[1], extra=_extra(st, name)))
                done += 1
                continue
            runs.append(_Job(sc, name, design, st, t_opt_nom, t_opt_own, keep(sc)))
    return runs, designed, optima


def _check_length(name: str, design, t_end: float) -> None:
    planned = design.planned_end
    if planned is not None and planned >= t_end / 2:
        raise OptionError(
            f"t_end = {t_end:g} s is too short for {name} (planned end {planned:.3g} s); "
            f"allowed: t_end >= {2 * planned:.3g} s"
        )


# ------------------------------------------------------------------------------------------------- runs
def _run_all(runs: list, realistic: bool, workers: int | None, meter) -> list:
    """Every pending closed loop run and measured, in order (a perturbed plant's run after its nominal one)."""
    pending = [(k, r) for k, r in enumerate(runs) if isinstance(r, _Job)]
    traces: dict = {}
    if realistic:
        traces = _realistic_traces([job for _, job in pending], workers, meter)
    else:
        traces = _engine_traces([job for _, job in pending], meter)
    out = list(runs)
    nominal_move: dict = {}
    done = len(runs) - len(pending)
    for i, (k, job) in enumerate(pending):
        if meter is not None:
            meter.update(done, f"{job.scenario.key}: {job.name}")
        out[k] = _measure(job, traces.get(i), nominal_move, realistic)
        done += 1
    return out


def _engine_traces(jobs: list, meter) -> dict:
    """The engine's runs of the jobs that run there, setup by setup: index -> (SimResult, raw peak, seconds)."""
    from gantrylab.studies.compare.engine import design_rows, run_batch
    from gantrylab.studies.compare.run import ENGINE_ATOL, ENGINE_BATCH, ENGINE_RTOL

    out: dict = {}
    loop = None
    by_setup: dict = {}
    for i, job in enumerate(jobs):
        by_setup.setdefault(id(job.setup), []).append(i)
    for idx in by_setup.values():
        st = jobs[idx[0]].setup
        if loop is None:
            from gantrylab.fast.loops import design_loop

            loop = design_loop()
        rows = [design_rows(loop, jobs[i].design.controller, jobs[i].scenario.plant, st.task.force_limit) for i in idx]
        samples = st.t_end / st.dt + 1  # a batch holds at most as many samples as one of the paper's comparison
        batch = max(1, min(ENGINE_BATCH, int(ENGINE_BATCH * PAPER_SAMPLES / samples)))
        for a in range(0, len(idx), batch):
            part, part_rows = idx[a : a + batch], rows[a : a + batch]
            if all(r is None for r in part_rows):
                continue
            t0 = time.perf_counter()
            got = run_batch(loop, part_rows, st.dt, st.t_end, ENGINE_RTOL, ENGINE_ATOL)
            share = (time.perf_counter() - t0) / max(1, sum(g is not None for g in got))
            for i, g in zip(part, got):
                if g is not None:
                    out[i] = (g[0], g[1], share)
    return out


_WORKER: dict = {}


def _keep_jobs(jobs) -> None:
    _WORKER["jobs"] = jobs


def _realistic_one(i: int):
    """Job ``i`` through the realistic loop: ``(t, x, theta, F, x_dot)``, its wall time, or the error's text."""
    from gantrylab.studies.campaign.draws import draw
    from gantrylab.studies.campaign.run import _Job as CampaignJob
    from gantrylab.studies.campaign.run import _realistic_run

    job = _WORKER["jobs"][i]
    st = job.setup
    t0 = time.perf_counter()
    nominal_draw = draw(1, 0)  # the campaign's nominal run: run index n (= 1) takes no wind and sensors of seed 0
    cjob = CampaignJob(job.name, job.design.controller, [job.scenario.plant], math.nan, st.t_end, 0.0, st.dt,
                       st.task, st.loop, nominal_draw)  # fmt: skip
    try:
        res = _realistic_run(cjob, crane_model(job.scenario.plant, "forced"), nominal_draw.n)
    except (GantrylabError, FloatingPointError) as exc:
        return f"realistic loop failed: {exc}", time.perf_counter() - t0
    signals = tuple(np.asarray(res[k], dtype=float) for k in ("x", "theta", "F", "x_dot"))
    return (np.asarray(res.t, dtype=float), *signals), time.perf_counter() - t0


def _realistic_traces(jobs: list, workers: int | None, meter) -> dict:
    """Every job through the realistic loop, in forked workers where possible: index -> signals or error text."""
    from concurrent.futures.process import BrokenProcessPool

    _keep_jobs(jobs)
    idx = list(range(len(jobs)))
    pool = fork_pool(min(len(idx), available_workers(workers)), _keep_jobs, (jobs,)) if idx else None
    out: dict = {}
    if pool is None:
        for i in idx:
            if meter is not None:
                meter.update(i, f"{jobs[i].scenario.key}: {jobs[i].name} (realistic loop)")
            out[i] = _realistic_one(i)
        return out
    try:
        futures = {i: pool.submit(_realistic_one, i) for i in idx}
        for i in idx:
            try:
                out[i] = futures[i].result()
            except BrokenProcessPool:  # a worker died: this one here instead
                out[i] = _realistic_one(i)
            if meter is not None:
                meter.update(i + 1, f"{jobs[i].scenario.key}: {jobs[i].name} (realistic loop)")
    except BaseException:
        stop_pool(pool, now=True)
        raise
    stop_pool(pool)
    return out


def _simulated(job: _Job):
    """The run outside the engine (:func:`gantrylab.simulate`), its force clipped as the comparison clips it."""
    from gantrylab.sim import simulate
    from gantrylab.studies.compare.designs import Saturated
    from gantrylab.studies.compare.run import MAX_EVALUATIONS

    st = job.setup
    F = st.task.force_limit
    ctl = Saturated(job.design.controller, F, max_evaluations=MAX_EVALUATIONS)
    sim_dt, extra, span = st.dt, {}, st.t_end
    if ctl.Ts is not None:  # a sampled controller: outputs at its samples, RK4 steps of about dt in between
        sim_dt = float(ctl.Ts) * max(1, round(st.dt / float(ctl.Ts)))
        extra = {"substeps": max(1, int(round(float(ctl.Ts) / st.dt)))}
        span = sim_dt * math.ceil(st.t_end / sim_dt - 1e-9)
    res = simulate(crane_model(job.scenario.plant, "forced"), (0.0, span), np.zeros(4), controller=ctl, dt=sim_dt,
                   **extra)  # fmt: skip
    ctl.max_evaluations = None

    def raw_force():
        S = np.array([res[n] for n in ctl.state_names]) if ctl.state_names else np.zeros((0, res.t.size))
        Z = np.array([res[n] for n in res.state_names])
        return max(abs(ctl.raw_output(res.t[j], Z[:, j], S[:, j])) for j in range(res.t.size))

    return res, raw_force, ctl.Ts


def _measure(job: _Job, trace, nominal_move: dict, realistic: bool):
    """One closed loop measured against its task's bands (module notes)."""
    from gantrylab.sim.metrics import run_metrics
    from gantrylab.studies.compare.run import Run

    sc, name, design, st = job.scenario, job.name, job.design, job.setup
    task, F = st.task, st.task.force_limit
    t0 = time.perf_counter()
    share, Ts, note = 0.0, None, ""
    res = None
    if realistic:
        got, share = trace
        if isinstance(got, str):
            return Run(sc, name, "failed", got, seconds=share, extra=_extra(st, name))
        t, x, th, Fv, v = got
        raw_force = None
        Ts = st.loop.Ts if design.controller.Ts is None else float(design.controller.Ts)
        note = f"realistic loop: sampled every {Ts * 1e3:g} ms behind the drive; metrics on its samples"
    else:
        if trace is not None:
            res, raw_force, share = trace
        else:
            try:
                res, raw_force, Ts = _simulated(job)
            except GantrylabError as exc:
                return Run(sc, name, "failed", f"simulation failed: {exc}", seconds=time.perf_counter() - t0,
                           extra=_extra(st, name))  # fmt: skip
        t, x, th, Fv, v = res.t, res["x"], res["theta"], res["F"], res["x_dot"]
        if Ts is not None:
            note = f"sampled every {Ts * 1e3:g} ms: metrics on its samples"
    dkey = (st.crane, st.distance, name)
    planned = design.planned_end
    if planned is None:
        own = (
            arrival_time(t, x, th, st.distance, task.x_band, task.theta_band)
            if sc.is_nominal
            else nominal_move.get(dkey)
        )
        planned = own if (own is not None and math.isfinite(own)) else job.t_opt_nom
    try:
        m = move_metrics(t, x, th, Fv, v, st.distance, planned, force_limit=F, x_band=task.x_band,
                         theta_band=task.theta_band)  # fmt: skip
    except OptionError as exc:
        return Run(sc, name, "failed", f"not measured: {exc}", seconds=share, extra=_extra(st, name))
    last = float(t[-1])
    if math.isfinite(m["move_time_s"]) and m["move_time_s"] > last - st.period:  # in the bands at the end only
        note += ("; " if note else "") + (
            f"inside the bands only from {m['move_time_s']:.4g} s, less than a sway period before the run's end: "
            "not counted as arrived"
        )
        m["move_time_s"], m["arrived"] = math.inf, False
    if sc.is_nominal:
        nominal_move[dkey] = m.get("move_time_s")
    m["optimum_nominal_s"] = job.t_opt_nom
    m["optimum_own_s"] = job.t_opt_own
    m["ratio_nominal"] = m["move_time_s"] / job.t_opt_nom
    m["ratio_own"] = m["move_time_s"] / job.t_opt_own if job.t_opt_own else None
    if raw_force is not None and m["peak_force_N"] >= F * (1 - 1e-9) and not design.saturates_itself:
        raw = raw_force()
        m["raw_peak_force_N"] = raw
        if raw > F * (1 + 1e-12):
            note += ("; " if note else "") + f"clipped at ±{F:.4g} N by the comparison (raw peak {raw:.10g} N)"
    else:
        m["raw_peak_force_N"] = m["peak_force_N"]
    if design.path is not None and res is not None:
        rm = run_metrics(res, design.path, residual_delay=0.0)
        m["rms_tracking_error_m"] = rm["rms_tracking_error_m"]
        m["max_tracking_error_m"] = rm["max_tracking_error_m"]
        if "theta_ref" in res.names:
            ref = float(np.degrees(np.max(np.abs(res["theta_ref"][res.t >= planned]))))
            m["reference_residual_sway_deg"] = ref
            if ref >= math.degrees(task.theta_band):
                note += ("; " if note else "") + (
                    f"its sway reference itself still swings {ref:.3g}° after the planned end (the pendulum "
                    "driven by the path, with this crane's damping)"
                )
    kept = {"t": t, "x": x, "theta": th, "F": Fv} if job.keep else None
    return Run(sc, name, "ok", note, m, kept, seconds=share + time.perf_counter() - t0, extra=_extra(st, name))


def _extra(st: _Setup, name: str) -> dict:
    """The row's label and task columns."""
    label = SCALED_LABELS.get(name) if isinstance(st.cache, _scaled_base()) else None
    return {
        "label": label or REGISTRY[name].label,
        "x_band_m": st.task.x_band,
        "theta_band_deg": math.degrees(st.task.theta_band),
        "force_limit_N": st.task.force_limit,
    }


# ----------------------------------------------------------------------------------------- conclusions
def _val(r, key: str):
    if r is None or r.status != "ok":
        return None
    return r.metrics.get(key)


def _move(v: float) -> str:
    return f"{v:.4g} s" if math.isfinite(v) else "not arrived"


def _band_deg(comp, crane: str, d: float) -> float:
    return math.degrees(comp.options["tasks"][f"{crane}/d={d:g}"]["task"]["theta_band"])


def scaled_conclusions(comp) -> dict:
    """The ordering claims of :func:`~gantrylab.studies.compare.run.conclusions`, each against its crane's task.

    Returns
    -------
    dict
        ``fastest_nominal`` (per crane and distance: the fastest controller and whether it
        is the time-optimal move), ``zvd_vs_zv_rope`` (per crane with a sway mode, distance and
        rope factor: both residuals, holds), ``shaped_vs_unshaped`` (per crane with a sway mode,
        nominal plants: each shaper's residual as a fraction of the unshaped one),
        ``fast_and_robust`` (per crane and distance: the controllers within 1.3 x T* with a
        residual sway below the task's sway band on the nominal plant and below
        :data:`SWAY_ROBUST_FACTOR` bands on both rope scenarios), ``lines`` (sentences).
    """
    opts = comp.options
    lines: list[str] = []
    out: dict = {"lines": lines}
    ok = [r for r in comp.runs if r.status == "ok"]
    pairs = [tuple(k.split("/d=")) for k in opts["tasks"]]
    pairs = [(c, float(d)) for c, d in pairs]
    fast = []
    for crane, d in pairs:
        cand = [r for r in ok if r.scenario.crane == crane and r.scenario.distance == d and r.scenario.is_nominal]
        to = next((r for r in cand if r.controller == "time-optimal"), None)
        if to is None or not any(math.isfinite(r.metrics["move_time_s"]) for r in cand):
            if to is not None:
                lines.append(f"No controller arrived on {crane} {d:g} m (nominal).")
            continue
        best = min(cand, key=lambda r: r.metrics["move_time_s"])
        second = sorted((r for r in cand if r.controller != "time-optimal"), key=lambda r: r.metrics["move_time_s"])
        fast.append(
            {
                "crane": crane,
                "distance_m": d,
                "fastest": best.controller,
                "move_time_s": best.metrics["move_time_s"],
                "time_optimal_move_time_s": to.metrics["move_time_s"],
                "optimum_s": best.metrics["optimum_nominal_s"],
                "runner_up": second[0].controller if second else None,
                "runner_up_move_time_s": second[0].metrics["move_time_s"] if second else None,
                "holds": math.isfinite(to.metrics["move_time_s"])
                and all(to.metrics["move_time_s"] <= r.metrics["move_time_s"] for r in cand),
            }
        )
    out["fastest_nominal"] = fast
    if fast:
        held = [f for f in fast if f["holds"]]
        lines.append(
            f"The time-optimal move is the fastest on {len(held)} of {len(fast)} nominal scenarios ("
            + "; ".join(
                f"{f['crane']} {f['distance_m']:g} m: {_move(f['time_optimal_move_time_s'])}, next "
                f"{f['runner_up']} {_move(f['runner_up_move_time_s'])}"
                for f in fast
                if f["runner_up"]
            )
            + ")."
        )
    ringing = [c for c in opts["cranes"] if _has_mode(comp, c)]
    zz = []
    for crane, d in pairs:
        if crane not in ringing:
            continue
        for fac in sorted({f for p, f in opts["perturbations"] if p == "l"}):
            variant = f"l x{fac:g}"
            zv, zvd = (_val(comp.get(crane, d, variant, c), "residual_sway_deg") for c in ("zv+lqr", "zvd+lqr"))
            if zv is not None and zvd is not None:
                zz.append({"crane": crane, "distance_m": d, "plant": variant, "zv_residual_deg": zv,
                           "zvd_residual_deg": zvd, "holds": zvd < zv})  # fmt: skip
    out["zvd_vs_zv_rope"] = zz
    if zz:
        lines.append(
            f"ZVD is more robust than ZV to rope-length error in {sum(z['holds'] for z in zz)} of {len(zz)} cases "
            "(residual sway ZVD vs ZV: "
            + "; ".join(
                f"{z['crane']} {z['distance_m']:g} m {z['plant']}: {z['zvd_residual_deg']:.3g}° vs "
                f"{z['zv_residual_deg']:.3g}°"
                for z in zz
            )
            + ")."
        )
    su = []
    for crane, d in pairs:
        if crane not in ringing:
            continue
        un = _val(comp.get(crane, d, "nominal", "unshaped+lqr"), "residual_sway_deg")
        if not un:
            continue
        for c in ("zv+lqr", "zvd+lqr", "ei+lqr", "2ei+lqr"):
            v = _val(comp.get(crane, d, "nominal", c), "residual_sway_deg")
            if v is not None:
                su.append({"crane": crane, "distance_m": d, "controller": c, "residual_deg": v,
                           "unshaped_residual_deg": un, "fraction": v / un,
                           "below_1_percent": v / un < 0.01})  # fmt: skip
    out["shaped_vs_unshaped"] = su
    if su:
        per = []
        for crane, d in dict.fromkeys((x["crane"], x["distance_m"]) for x in su):
            items = [x for x in su if x["crane"] == crane and x["distance_m"] == d]
            per.append(
                f"{crane} {d:g} m (unshaped {items[0]['unshaped_residual_deg']:.3g}°): "
                + ", ".join(f"{x['controller']} {x['fraction'] * 100:.2g} %" for x in items)
            )
        lines.append("On the nominal plants the shaped moves leave, of the unshaped move's residual sway: "
                     + "; ".join(per) + ".")  # fmt: skip
    fr = []
    rope = [f"l x{f:g}" for p, f in opts["perturbations"] if p == "l"]
    for crane, d in pairs:
        band = _band_deg(comp, crane, d)
        for name in opts["controllers"]:
            r = comp.get(crane, d, "nominal", name)
            if r is None or r.status != "ok":
                continue
            ratio, res0 = r.metrics["ratio_nominal"], r.metrics["residual_sway_deg"]
            worst = [_val(comp.get(crane, d, v, name), "residual_sway_deg") for v in rope]
            worst_v = max((w for w in worst if w is not None), default=None)
            robust = worst_v is not None and None not in worst and worst_v < SWAY_ROBUST_FACTOR * band
            fr.append({"crane": crane, "distance_m": d, "controller": name, "ratio": ratio,
                       "residual_nominal_deg": res0, "worst_rope_residual_deg": worst_v, "sway_band_deg": band,
                       "fast": ratio <= FAST_RATIO, "clean": res0 < band, "robust": robust,
                       "holds": ratio <= FAST_RATIO and res0 < band and robust})  # fmt: skip
    out["fast_and_robust"] = fr
    if not rope:
        lines.append("The rope-length scenarios were not run: no claim on speed with robustness.")
    else:
        for crane, d in pairs:
            items = [f for f in fr if f["crane"] == crane and f["distance_m"] == d]
            if not items:
                continue
            band = items[0]["sway_band_deg"]
            good = [f["controller"] for f in items if f["holds"]]
            what = (f"within {FAST_RATIO:g} x T* with residual sway < {band:.3g}° (the task's sway band) and "
                    f"below {SWAY_ROBUST_FACTOR * band:.3g}° with the rope ±20 %")  # fmt: skip
            s = f"{crane} crane, {d:g} m: " + (f"{', '.join(good)} reach(es) the move {what}" if good
                                               else f"no controller is {what}")  # fmt: skip
            near = sorted((f for f in items if f["fast"] and f["clean"]),
                          key=lambda f: f["worst_rope_residual_deg"] if f["worst_rope_residual_deg"] is not None
                          else math.inf)  # fmt: skip
            if near and not good:
                n = near[0]
                s += (f"; the closest, {n['controller']}, is at {n['ratio']:.2f} x T* with "
                      f"{n['residual_nominal_deg']:.2g}° nominal but {n['worst_rope_residual_deg']:.2g}° with the "
                      "rope off")  # fmt: skip
            lines.append(s + ".")
    return out


def _has_mode(comp, crane: str) -> bool:
    """Whether the crane's designs found a sway mode to shape (a shaper was designed on it)."""
    for key, info in comp.designs.items():
        if key.startswith(f"{crane}/d=") and isinstance(info, dict) and "omega_rad_s" in info:
            return True
    return False
