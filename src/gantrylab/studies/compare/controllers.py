r"""The registry of compared controllers: each designed on the nominal crane for a distance and a force limit.

Every builder takes the nominal forced crane, the distance ``d`` [m] and the
force limit ``force_limit`` [N] and returns a :class:`Design`: a
:class:`~gantrylab.control.base.Controller` and its planned end of the move.
The comparison runs every controller through
:class:`~gantrylab.studies.compare.designs.Saturated`, so each sees the same limit
(:attr:`Design.saturates_itself` says whether it limits itself anyway).

=================  ==========================================================================
name               design
=================  ==========================================================================
``pid``            the paper's two-PID structure with the ``tuned`` gains on the tanh path;
                   the path as steep as 90 % of the limit allows on the nominal model
``lqr``            LQR state feedback (:class:`~gantrylab.control.lqr.LQRTracker`) on the same path
``unshaped+lqr``   rigid-body bang-bang force at 90 % of the limit as feed-forward, LQR around
                   the nominal motion (:class:`~gantrylab.studies.compare.designs.FeedforwardLQR`)
``zv+lqr`` ...     the same bang-bang force convolved with a ZV, ZVD, EI or 2EI shaper designed
                   on the sway mode of the linearised nominal crane (frequency and damping from
                   its eigenvalues), LQR around the nominal motion
``to+lqr``         the time-optimal profile at 90 % of the limit as feed-forward, LQR around it
``time-optimal``   the time-optimal rest-to-rest force profile at the full limit, open loop
``flatness``       flatness feed-forward with feedback (:mod:`gantrylab.control.flatness`)
``mpc``            model-predictive control (:mod:`gantrylab.control.mpc`), straight to rest at d
``mpc+flat``       the same MPC tracking the shortest flat rest-to-rest trajectory
``unshaped`` ...   (not in the default set) the bang-bang or shaped force alone, open loop
=================  ==========================================================================

The 10 % kept by the feed-forward designs is room for their feedback.  The LQR
weights are one set for every LQR-based design (:data:`LQR_Q`, :data:`LQR_R`).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cache

import numpy as np

from gantrylab import _checks
from gantrylab.control import flatness, mpc
from gantrylab.control.base import Controller
from gantrylab.control.optimal import TimeOptimalMove, time_optimal_move
from gantrylab.errors import GantrylabError, OptionError
from gantrylab.model.numeric import NumericModel
from gantrylab.studies.compare.designs import (
    FeedforwardLQR,
    rigid_bang_bang,
    rigid_body,
    shaped_force,
    sway_mode,
    tanh_path_for_limit,
)
from gantrylab.studies.compare.store import DesignStore, code_files
from gantrylab.studies.compare.workers import available_workers, fork_pool, stop_pool

__all__ = [
    "Design",
    "ControllerSpec",
    "NotApplicable",
    "REGISTRY",
    "DEFAULT_CONTROLLERS",
    "LQR_Q",
    "LQR_R",
    "HEADROOM",
    "DesignCache",
    "resolve_controllers",
]

#: LQR state weight diag(theta, theta_dot, x, x_dot) and input weight of every LQR-based design.
LQR_Q = (1e4, 1.0, 1e5, 100.0)
#: LQR input weight of every LQR-based design (see :data:`LQR_Q`).
LQR_R = 1.0
#: Fraction of the force limit a feed-forward (or the tanh path) may use; the rest is for feedback.
HEADROOM = 0.9


class NotApplicable(GantrylabError):
    """The design does not exist for this crane (e.g. a shaper for an overdamped sway)."""


@dataclass
class Design:
    """A controller designed for one move.

    Attributes
    ----------
    controller : Controller
        The controller (its output is clipped at the limit by the comparison).
    planned_end : float or None
        When its design says the move is over [s] (None: unknown; the comparison then
        takes its move time on the nominal plant).
    saturates_itself : bool
        Whether the controller keeps ``|F|`` within the limit by itself.
    path : TanhPath or None
        The reference path, if it follows one (for the tracking metrics of
        :func:`~gantrylab.sim.metrics.run_metrics`).
    info : dict
        Design data for the record (JSON-ready).
    """

    controller: Controller
    planned_end: float | None
    saturates_itself: bool
    path: object = None
    info: dict = field(default_factory=dict)


class DesignCache:
    """Memoises the expensive designs of one comparison run (time-optimal moves, LQR gains, paths).

    The time-optimal moves, their verification, the tanh paths, the flatness
    durations and the two-PID stability verdicts are also kept on disk between
    runs (:mod:`~gantrylab.studies.compare.store`); the moves missing there can
    be solved beforehand in worker processes (:meth:`start_time_optimal`).

    Parameters
    ----------
    store : DesignStore, optional
        Where the designs are kept between runs (default: the user's cache
        folder, :func:`~gantrylab.studies.compare.store.design_folder`).
    lqr_weights : (Q, R), optional
        The weights of every LQR-based design: ``Q`` the diagonal (theta, theta_dot,
        x, x_dot), ``R`` the input weight (default :data:`LQR_Q`, :data:`LQR_R`).
    """

    def __init__(self, store: DesignStore | None = None, lqr_weights: tuple | None = None) -> None:
        Q, R = (LQR_Q, LQR_R) if lqr_weights is None else lqr_weights
        self.lqr_Q = tuple(_checks.nonnegative(f"Q[{i}]", q) for i, q in enumerate(Q))
        self.lqr_R = _checks.positive("R", R)
        if len(self.lqr_Q) != 4:
            raise OptionError(f"Q has {len(self.lqr_Q)} entries; allowed: 4 (theta, theta_dot, x, x_dot)")
        self._store: dict = {}
        self.hits = 0
        self.misses = 0
        self.disk = DesignStore() if store is None else store
        self._solving: dict = {}  # key -> Future of a move's record, from start_time_optimal
        self._loaded: dict = {}  # key -> a move read from disk by start_time_optimal
        self._pool = None

    def get(self, key, make: Callable):
        """The value stored under ``key``, made by ``make()`` the first time."""
        if key in self._store:
            self.hits += 1
            return self._store[key]
        self.misses += 1
        self._store[key] = value = make()
        return value

    # the shared designs ---------------------------------------------------------------------------
    def time_optimal(self, model, d: float, force: float):
        """:func:`~gantrylab.control.optimal.time_optimal_move` of ``model``, verified (cached).

        ``model`` is the forced crane, or a callable that makes it (called only
        if the move or its verification is not kept on disk) with its
        :class:`~gantrylab.params.CraneParams` as ``model.params``.
        """
        d, force = float(d), float(force)
        return self.get(("to", model.params, d, force), lambda: self._verified(model, d, force))

    def move(self, model, d: float, force: float):
        """The time-optimal move (not verified): from disk, from a worker, or solved here (``model`` as above)."""
        key = (model.params, float(d), float(force))
        if key in self._loaded:
            return self._loaded.pop(key)
        future = self._solving.pop(key, None)

        def make():
            if future is not None:
                from concurrent.futures.process import BrokenProcessPool

                try:
                    return future.result()
                except BrokenProcessPool:  # the worker died (killed, out of memory): solved here instead
                    pass
            return _solve_record(*key, _made(model))

        return self.disk.get(
            "time_optimal", _move_inputs(*key), TIME_OPTIMAL_FILES, make, _decode_move, versions=_casadi_version()
        )

    def _verified(self, model, d: float, force: float):
        from gantrylab.studies.compare.engine import verify_move

        mv = self.move(model, d, force)
        inputs = {**_move_inputs(model.params, d, force), "move": _digest(_move_record(mv)), "check": VERIFY_OPTIONS}
        check = self.disk.get(
            "time_optimal_check",
            inputs,
            CHECK_FILES,
            lambda: verify_move(_made(model), mv, **VERIFY_OPTIONS),
            _decode_check,
        )
        return replace(mv, verification=check)

    def start_time_optimal(self, jobs, workers: int | None = None) -> int:
        """Start solving, in worker processes, the time-optimal moves of ``jobs`` not kept on disk.

        Parameters
        ----------
        jobs : iterable of (CraneParams, float, float)
            Crane, distance [m] and force [N] of each move, in the order they will be asked for.
        workers : int, optional
            Processes at most (default: the CPUs this process may use); fewer than
            two moves to solve, or one worker, solve nothing beforehand (each move is
            then solved when asked for).

        Returns
        -------
        int
            The number of moves being solved in workers.
        """
        todo = []
        for params, d, force in jobs:
            key = (params, float(d), float(force))
            if key in todo or key in self._solving or key in self._loaded or ("to", *key) in self._store:
                continue
            mv = self.disk.load("time_optimal", _move_inputs(*key), TIME_OPTIMAL_FILES, _decode_move, _casadi_version())
            if mv is not None:
                self._loaded[key] = mv
            else:
                todo.append(key)
        self._pool = fork_pool(min(len(todo), available_workers(workers)))
        if self._pool is None:
            return 0
        for key in todo:
            self._solving[key] = self._pool.submit(_solve_in_worker, *key)
        return len(todo)

    def close(self, stop: bool = False) -> None:
        """Shut the worker processes down (``stop``: now, dropping the moves not solved yet)."""
        pool, self._pool = self._pool, None
        self._solving.clear()
        stop_pool(pool, now=stop)

    def lqr(self, model: NumericModel):
        """:func:`~gantrylab.control.lqr.lqr_gain` with the cache's weights (cached)."""
        from gantrylab.control.lqr import lqr_gain

        key = ("lqr", model.params, self.lqr_Q, self.lqr_R)
        return self.get(key, lambda: lqr_gain(model, Q=list(self.lqr_Q), R=self.lqr_R))

    def path(self, model: NumericModel, d: float, force_limit: float):
        """The tanh path needing at most ``HEADROOM * force_limit`` on the nominal model (cached)."""
        peak = HEADROOM * float(force_limit)
        inputs = {"params": model.params.as_dict(), "d": float(d), "peak_force": peak}

        def make():
            p = tanh_path_for_limit(model, float(d), peak)
            return {"d": p.d, "T": p.T, "alpha": p.alpha}

        return self.get(
            ("path", model.params, float(d), float(force_limit)),
            lambda: self.disk.get("tanh_path", inputs, PATH_FILES, make, _decode_path),
        )

    def stability(self, model: NumericModel, gains, make: Callable):
        """The verdict of the two-PID loop's stability analysis (``make()`` computes the report, on a miss).

        Returns
        -------
        SimpleNamespace
            ``stable``, ``max_real_part`` [1/s], ``slowest_frequency`` [rad/s].
        """
        inputs = {"params": model.params.as_dict(), "gains": repr(gains)}

        def verdict():
            rep = make()
            return {
                "stable": bool(rep.stable),
                "max_real_part": float(rep.max_real_part),
                "slowest_frequency": float(rep.slowest_frequency),
            }

        return self.get(
            ("pid-stability", model.params, repr(gains)),
            lambda: self.disk.get("pid_stability", inputs, STABILITY_FILES, verdict, _decode_verdict),
        )

    def flatness_duration(self, model: NumericModel, d: float, force_limit: float, make: Callable) -> float:
        """The duration of the flatness move (``make()`` computes it, on a miss; cached on disk)."""
        inputs = {"params": model.params.as_dict(), "d": float(d), "force_limit": float(force_limit)}
        return self.disk.get("flatness_duration", inputs, FLATNESS_FILES, make, _decode_positive)


# ------------------------------------------------------------------ what the stored designs depend on
#: The time-optimal moves' options (those of :func:`~gantrylab.control.optimal.time_optimal_move`).
TIME_OPTIMAL_OPTIONS = {"rail": (-0.1, None), "N": 80, "substeps": 4}
#: The options of the moves' verification on the engine (:func:`~gantrylab.studies.compare.engine.verify_move`).
VERIFY_OPTIONS = {"tail": 5.0, "rtol": 1e-12, "atol": 1e-14}
#: Source files the time-optimal moves depend on (the model and the solver).
TIME_OPTIMAL_FILES = code_files(("model",), ("control/optimal.py",))
#: Source files their verification depends on (the model, the engine, the simulation it falls back on).
CHECK_FILES = code_files(("model", "control", "fast", "sim"), ("studies/compare/engine.py",))
#: Source files the tanh paths depend on (their force demand integrates the sway on the engine).
PATH_FILES = code_files(("model", "control", "fast"), ("studies/compare/designs.py",))
#: Source files the flatness durations depend on.
FLATNESS_FILES = code_files(("model", "control"))
#: Source files the two-PID loop's stability verdicts depend on.
STABILITY_FILES = code_files(("model", "control"), ("studies/stability.py",))


@cache
def _casadi_version() -> tuple[str, ...]:
    import casadi

    return (f"casadi {casadi.__version__}",)


def _made(model) -> NumericModel:
    """The model itself, or the one a :class:`LazyModel` makes."""
    return model() if isinstance(model, LazyModel) else model


class LazyModel:
    """A forced crane model made on first call: ``LazyModel(params, make)()`` is ``make(params)``, once.

    Stands for a plant whose model is needed only when one of its designs is
    not kept on disk, or when its run is simulated.
    """

    def __init__(self, params, make: Callable) -> None:
        self.params = params
        self._make = make
        self._model = None

    def __call__(self) -> NumericModel:
        if self._model is None:
            self._model = self._make(self.params)
        return self._model


def _move_inputs(params, d: float, force: float) -> dict:
    return {"params": params.as_dict(), "config": "forced", "d": d, "force_limit": force, **TIME_OPTIMAL_OPTIONS}


def _solve_record(params, d: float, force: float, model: NumericModel | None = None) -> dict:
    """The time-optimal move of the forced crane ``params`` as a JSON-ready record (also run in workers)."""
    from gantrylab.model.numeric import crane_model

    model = crane_model(params, "forced") if model is None else model
    return _move_record(time_optimal_move(model, d, force_limit=force, **TIME_OPTIMAL_OPTIONS))


def _solve_in_worker(params, d: float, force: float) -> dict:
    return _solve_record(params, d, force)


def _move_record(mv) -> dict:
    return {
        "d": mv.d,
        "T": mv.T,
        "h": mv.h,
        "force": np.asarray(mv.force, dtype=float).tolist(),
        "states": np.asarray(mv.states, dtype=float).tolist(),
        "solver": dict(mv.solver),
    }


def _digest(value) -> str:
    return hashlib.sha256(json.dumps(value, sort_keys=True).encode()).hexdigest()


def _finite(*values) -> None:
    for v in values:
        if not np.all(np.isfinite(v)):
            raise ValueError("a stored design holds a number that is not finite")


def _decode_move(v: dict, n: int | None = None):
    n = TIME_OPTIMAL_OPTIONS["N"] if n is None else n
    force = np.array(v["force"], dtype=float)
    states = np.array(v["states"], dtype=float)
    T, h, d = float(v["T"]), float(v["h"]), float(v["d"])
    if force.shape != (n,) or states.shape != (4, n + 1) or not T > 0 or not h > 0:
        raise ValueError("a stored time-optimal move has the wrong shape")
    _finite(force, states, T, h, d)
    solver = {"status": str(v["solver"]["status"]), "iterations": int(v["solver"]["iterations"])}
    return TimeOptimalMove(d=d, T=T, force=force, h=h, states=states, solver=solver)


def _decode_check(v: dict) -> dict:
    keys = ("position_error_at_T_m", "max_position_error_after_T_m", "residual_sway_deg", "max_force_N")
    out = {k: float(v[k]) for k in keys}
    _finite(*out.values())
    return out


def _decode_path(v: dict):
    from gantrylab.control.path import TanhPath

    return TanhPath(d=float(v["d"]), T=float(v["T"]), alpha=float(v["alpha"]))


def _decode_verdict(v: dict):
    from types import SimpleNamespace

    if not isinstance(v["stable"], bool):
        raise ValueError("a stored stability verdict is not a flag")
    out = SimpleNamespace(
        stable=v["stable"], max_real_part=float(v["max_real_part"]), slowest_frequency=float(v["slowest_frequency"])
    )
    _finite(out.max_real_part, out.slowest_frequency)
    return out


def _decode_positive(v) -> float:
    v = float(v)
    if not (math.isfinite(v) and v > 0):
        raise ValueError("a stored duration is not a positive number")
    return v


def _path_end(path, band=2e-3) -> float:
    """When the tanh path enters ``d ± band`` for good: d/2 (1 - tanh(alpha (t - T/2))) = band."""
    return float(path.T / 2 + np.arctanh(1 - 2 * band / path.d) / path.alpha)


def _pid(model, d, force_limit, cache):
    from gantrylab.control.law import TwoLoopPID, gains_preset
    from gantrylab.studies.stability import stability

    gains = gains_preset("tuned").replace(limit=force_limit)
    rep = cache.stability(model, gains, lambda: stability(model, gains))
    if not rep.stable:
        raise NotApplicable(
            f"the 'tuned' gains (tuned on the paper's crane) do not stabilise this crane: "
            f"linearised loop max Re = {rep.max_real_part:+.3f} 1/s at "
            f"{rep.slowest_frequency:.2f} rad/s (re-tune them for it with gantrylab tune)"
        )
    path = cache.path(model, d, force_limit)
    return Design(
        TwoLoopPID(model, gains, path),
        _path_end(path),
        True,
        path,
        {"path": path.describe(), "gains": "tuned", "path_peak_force_N": HEADROOM * force_limit},
    )


def _lqr(model, d, force_limit, cache):
    from gantrylab.control.lqr import LQRTracker

    path = cache.path(model, d, force_limit)
    des = cache.lqr(model)
    return Design(
        LQRTracker(model, des, path, limit=force_limit),
        _path_end(path),
        True,
        path,
        {"path": path.describe(), "K": des.K[0].tolist(), "Q_diag": list(LQR_Q), "R": LQR_R},
    )


def _shaped(kind: str | None, feedback: bool):
    def build(model, d, force_limit, cache):
        from gantrylab.control.shaping import design_shaper

        shaper = None
        info: dict = {"base": f"rigid-body bang-bang at {HEADROOM:g} x {force_limit:g} N"}
        if kind is not None:
            mode = sway_mode(model)
            if mode is None:
                from gantrylab.model.linearize import linearize

                ev = np.linalg.eigvals(np.asarray(linearize(model).A))
                raise NotApplicable(
                    "no oscillatory sway mode to shape: the forced crane's poles are real ("
                    + ", ".join(f"{e.real:.3g}" for e in sorted(ev, key=lambda e: e.real))
                    + " 1/s), the sway is overdamped"
                )
            shaper = design_shaper(kind, *mode)
            info.update(
                {
                    "shaper": kind,
                    "omega_rad_s": mode[0],
                    "zeta": mode[1],
                    "impulse_times_s": shaper.times.tolist(),
                    "amplitudes": shaper.amplitudes.tolist(),
                }
            )
        force = shaped_force(rigid_bang_bang(rigid_body(model), d, HEADROOM * force_limit), shaper)
        K = cache.lqr(model).K[0] if feedback else None
        if feedback:
            info["K"] = K.tolist()
        return Design(FeedforwardLQR(model, force, K, d), float(force.switch_times[-1]), not feedback, None, info)

    return build


def _to_lqr(model, d, force_limit, cache):
    mv = cache.time_optimal(model, d, HEADROOM * force_limit)
    K = cache.lqr(model).K[0]
    return Design(
        FeedforwardLQR(model, mv.controller(), K, d),
        mv.T,
        False,
        None,
        {"feed_forward": f"time-optimal at {HEADROOM:g} x {force_limit:g} N", "T_ff_s": mv.T, "K": K.tolist()},
    )


def _time_optimal(model, d, force_limit, cache):
    mv = cache.time_optimal(model, d, force_limit)
    return Design(
        mv.controller(),
        mv.T,
        False,
        None,
        {
            "T_s": mv.T,
            "solver": mv.solver,
            "verification": mv.verification,
            "max_profile_force_N": float(np.max(np.abs(mv.force))),
        },
    )


def _flatness(model, d, force_limit, cache):
    """The flatness move with feedback; its duration (a search) kept on disk, the controller made from it."""
    made = []

    def duration():
        made.append(flatness.make_controller(model, d, force_limit=force_limit))
        return made[0].move_time

    T = cache.flatness_duration(model, d, force_limit, duration)
    ctl = made[0] if made else flatness.make_controller(model, d, force_limit=force_limit, duration=T)
    return _design(ctl, force_limit, {"module": "gantrylab.control.flatness"})


def _design(ctl, force_limit: float, info: dict) -> Design:
    planned = getattr(ctl, "move_time", None)
    limit = getattr(ctl, "limit", None) or getattr(ctl, "force_limit", None)
    if planned is not None:
        info["move_time_s"] = float(planned)
    return Design(
        ctl,
        None if planned is None else float(planned),
        limit is not None and float(limit) <= force_limit,
        None,
        info,
    )


def _external(module: str, make: Callable, **options):
    """A builder from a control module's ``make_controller(model, d, force_limit=..., **options)``."""

    def build(model, d, force_limit, cache):
        ctl = make(model, d, force_limit=force_limit, **options)
        info = {"module": f"gantrylab.control.{module}", **{k: str(v) for k, v in options.items()}}
        return _design(ctl, force_limit, info)

    return build


@dataclass(frozen=True)
class ControllerSpec:
    """One entry of the registry: name, label for tables and figures, builder and whether it is default.

    ``optima``: the force levels, as fractions of the limit, of the nominal crane's
    time-optimal moves the builder asks the :class:`DesignCache` for (so that they
    can be solved beforehand, side by side).
    """

    name: str
    label: str
    build: Callable
    default: bool = True
    family: str = ""
    optima: tuple[float, ...] = ()


#: Every compared controller by name: its :class:`ControllerSpec`.
#:
#: :meta hide-value:
REGISTRY: dict[str, ControllerSpec] = {
    s.name: s
    for s in (
        ControllerSpec("pid", "two-PID (tuned), tanh path", _pid, family="path"),
        ControllerSpec("lqr", "LQR, tanh path", _lqr, family="path"),
        ControllerSpec("unshaped+lqr", "bang-bang + LQR", _shaped(None, True), family="shaped"),
        ControllerSpec("zv+lqr", "ZV + LQR", _shaped("ZV", True), family="shaped"),
        ControllerSpec("zvd+lqr", "ZVD + LQR", _shaped("ZVD", True), family="shaped"),
        ControllerSpec("ei+lqr", "EI + LQR", _shaped("EI", True), family="shaped"),
        ControllerSpec("2ei+lqr", "2EI + LQR", _shaped("2EI", True), family="shaped"),
        ControllerSpec("to+lqr", "time-optimal (90 %) + LQR", _to_lqr, family="feed-forward", optima=(HEADROOM,)),
        ControllerSpec("flatness", "flatness + feedback", _flatness, family="external"),
        ControllerSpec("mpc", "MPC", _external("mpc", mpc.make_controller), family="external"),
        ControllerSpec(
            "mpc+flat",
            "MPC tracking the flat trajectory",
            _external("mpc", mpc.make_controller, reference="flatness"),
            family="external",
        ),
        ControllerSpec("time-optimal", "time-optimal (open loop)", _time_optimal, family="optimal", optima=(1.0,)),
        ControllerSpec("unshaped", "bang-bang (open loop)", _shaped(None, False), default=False, family="open loop"),
        ControllerSpec("zv", "ZV (open loop)", _shaped("ZV", False), default=False, family="open loop"),
        ControllerSpec("zvd", "ZVD (open loop)", _shaped("ZVD", False), default=False, family="open loop"),
        ControllerSpec("ei", "EI (open loop)", _shaped("EI", False), default=False, family="open loop"),
        ControllerSpec("2ei", "2EI (open loop)", _shaped("2EI", False), default=False, family="open loop"),
    )
}

#: The controllers compared by default (in table order).
DEFAULT_CONTROLLERS = tuple(n for n, s in REGISTRY.items() if s.default)


def resolve_controllers(names=None) -> tuple[str, ...]:
    """Validate controller names (default :data:`DEFAULT_CONTROLLERS`); ``"all"`` means every entry.

    Raises
    ------
    OptionError
        On an unknown name (lists the allowed ones) or an empty list.
    """
    if names is None:
        return DEFAULT_CONTROLLERS
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    names = list(names)
    if names == ["all"]:
        return tuple(REGISTRY)
    if not names:
        raise OptionError(f"controllers is empty; allowed: {', '.join(REGISTRY)} (or all)")
    for n in names:
        _checks.choice("controller", n, REGISTRY, allowed=f"{', '.join(REGISTRY)} (or all)")
    return tuple(dict.fromkeys(names))
