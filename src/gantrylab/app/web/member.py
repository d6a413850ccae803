"""The page *Family*: a member of the crane family on a tanh move, its LQR on the compiled engine.

A set-up names a member preset (``gantrylab presets``: ``inteco-3dcrane``,
``ip02-pendulum``, ``two-load``), its parameters (the symbols of
:data:`gantrylab.model.family.description.PARAMETER_INFO` the member has,
applied as ``--set SYMBOL=VALUE`` by :func:`gantrylab.app.options.member_overrides`,
so a bad value is refused with the CLI's own line), the LQR's bands and the
move (distance, move time, steepness, end time: the CLI's argparse types).

:func:`run` designs :func:`gantrylab.control.member_lqr.member_lqr` (Bryson's
weights from the member's own scales; the bands replace the default ones) and
runs the member's state-feedback loop on the compiled engine
(:func:`gantrylab.fast.loops.member_feedback_loop`): the travel axis x follows
the tanh path, every other coordinate is held at the rest.  The answer holds
every coordinate and input against time, the points of the crane's bodies
from the member's geometry (:func:`gantrylab.model.family.build.geometry`,
compiled once per structure with the values as arguments), the metrics of
:func:`gantrylab.sim.metrics.run_metrics` on x, the sway from the vertical and
F_x, and the LQR's closed-loop eigenvalues.

The page's downloads are the run's plotted signals as the CSV
:meth:`gantrylab.sim.result.SimResult.to_csv` writes (:func:`csv_bytes`) and
its figure (:func:`figure`, matplotlib, saved as PNG or SVG by the server).
"""

from __future__ import annotations

import argparse
import threading
from collections.abc import Mapping
from functools import cache
from typing import Any

import numpy as np

from gantrylab import _checks
from gantrylab.app.web.setup import SetupError, check_samples
from gantrylab.errors import GantrylabError

__all__ = ["MEMBERS", "crane_of", "csv_bytes", "defaults", "fields", "figure", "run"]

#: Output period of a run [s] (within the CLI's ``--dt`` range, at most 0.05 s, as the metrics need).
DT = 0.02
#: The animation's points are every ``STRIDE``-th sample.
STRIDE = 2
#: The engine's tolerances (the project's loosest default, ``rtol <= 1e-9``).
RTOL, ATOL = 1e-9, 1e-11
#: The fields of the controller and the task: name -> (label, unit, CLI option or '' for an LQR band).
TASK_FIELDS: dict[str, tuple[str, str, str]] = {
    "x_band": ("LQR position band Δx (empty: d/250)", "m", ""),
    "theta_band": ("LQR sway band Δθ (empty: Δx/(2 ℓe))", "rad", ""),
    "distance": ("distance d", "m", "--distance"),
    "duration": ("move time T", "s", "--duration"),
    "alpha": ("path steepness alpha", "1/s", "--alpha"),
    "t_end": ("end time", "s", "--t-end"),
}
_LOCK = threading.Lock()


def members() -> tuple[str, ...]:
    """The family's presets (not the paper's crane)."""
    from gantrylab.model.family.presets import preset_names
    from gantrylab.params import PRESETS

    return tuple(n for n in preset_names() if n not in PRESETS)


#: The member presets the page offers.
MEMBERS: tuple[str, ...] = members()


def _desc(crane: str):
    from gantrylab.model.family.presets import member_preset

    if crane not in MEMBERS:
        raise SetupError({"crane": f"crane preset {crane!r} is unknown; allowed: {', '.join(MEMBERS)}"})
    return member_preset(crane)


def _text(v: float) -> str:
    return repr(float(v))


def fields(crane: str) -> dict:
    """The page's fields for a member: its parameters (symbol, meaning, unit), the LQR's bands, the task.

    Returns
    -------
    dict
        ``crane``, ``type``, ``coordinates``, ``sway``, ``inputs``, ``fields`` (each ``name``,
        ``label``, ``unit``, ``group``: ``crane`` or ``task``) and ``defaults`` (texts).
    """
    from gantrylab.model.family.description import PARAMETER_INFO

    desc = _desc(crane)
    out = [
        {"name": s, "label": f"{s}: {PARAMETER_INFO[s][1]}", "unit": PARAMETER_INFO[s][2][0], "group": "crane"}
        for s in PARAMETER_INFO
        if s in desc.values
    ]
    out += [{"name": k, "label": lab, "unit": u, "group": "task"} for k, (lab, u, _) in TASK_FIELDS.items()]
    return {
        "crane": crane,
        "type": desc.type,
        "coordinates": list(desc.coordinates),
        "sway": list(desc.sway_names),
        "inputs": list(desc.inputs),
        "fields": out,
        "defaults": defaults(crane),
    }


@cache
def _sway_period(crane: str) -> float:
    """The preset's lowest sway period [s] (:func:`gantrylab.control.member_lqr.member_scales`)."""
    from gantrylab.app.options import OPTION_DEFAULTS
    from gantrylab.control.member_lqr import member_scales

    return 2 * np.pi / member_scales(_desc(crane), OPTION_DEFAULTS["--distance"]).sway_frequency


def defaults(crane: str = "inteco-3dcrane") -> dict[str, str]:
    """The set-up of a new page: the preset's values, the default bands, the CLI's default move.

    The run ends 10 s after the move, or three of the preset's sway periods if that is longer.
    """
    from gantrylab.app.options import OPTION_DEFAULTS

    desc = _desc(crane)
    tail = max(10.0, float(np.ceil(3 * _sway_period(crane))))
    return {
        "crane": crane,
        **{s: _text(v) for s, v in desc.values.items()},
        "x_band": "",
        "theta_band": "",
        "distance": _text(OPTION_DEFAULTS["--distance"]),
        "duration": _text(OPTION_DEFAULTS["--duration"]),
        "alpha": _text(OPTION_DEFAULTS["--alpha"]),
        "t_end": _text(OPTION_DEFAULTS["--duration"] + tail),
    }


def _crane(crane: str, s: Mapping[str, str]):
    """The member with the set-up's changed values, each checked alone as ``--set`` checks it."""
    from gantrylab.app.options import member_overrides

    desc = _desc(crane)
    base = {k: _text(v) for k, v in desc.values.items()}
    changed = [f"{k}={s[k]}" for k in desc.values if s[k] != base[k]]
    try:
        return member_overrides(desc, changed, crane)
    except GantrylabError as whole:
        errors = {}
        for item in changed:
            try:
                member_overrides(desc, [item], crane)
            except GantrylabError as one:
                errors[item.partition("=")[0]] = str(one)
        raise SetupError(errors or {"": str(whole)}) from None


def _completed(setup: Mapping[str, Any]) -> tuple[str, dict[str, str]]:
    """The set-up's crane and its fields completed with the preset's defaults (an unknown field refused)."""
    crane = str(setup.get("crane", "") or MEMBERS[0]).strip()
    base = defaults(crane if crane in MEMBERS else MEMBERS[0])
    unknown = sorted(set(setup) - set(base))
    if unknown:
        raise SetupError({"": f"unknown field {unknown[0]!r}; known: {', '.join(base)}"})
    return crane, {**base, **{k: str(v).strip() for k, v in setup.items()}}


def crane_of(setup: Mapping[str, Any]):
    """The member a set-up names, with its values (checked as :func:`run` checks them), and its preset's name."""
    crane, s = _completed(setup)
    return _crane(crane, s), crane


def _number(name: str, text: str, check) -> float:
    """A task field by the CLI's argparse type, refused with the line argparse prints after 'error:'."""
    try:
        return check(text)
    except argparse.ArgumentTypeError as exc:
        raise SetupError({name: f"argument {TASK_FIELDS[name][2]}: {exc}"}) from None


@cache
def _points(skeleton) -> Any:
    """``points(q, p)``: the rope's top, its end and the payload's centre [m] of a member's structure."""
    import sympy as sp
    from sympy.physics.vector import dynamicsymbols

    from gantrylab.model.codegen import generate_function
    from gantrylab.model.family.build import SYMBOLS, geometry

    geo = geometry(skeleton)
    q = [sp.Symbol(n, real=True) for n in skeleton.coordinates]
    p = [SYMBOLS[k] for k in _point_values(skeleton)]
    expr = sp.Matrix.hstack(geo.top, geo.hook, geo.payload).xreplace(
        {dynamicsymbols(n): s for n, s in zip(skeleton.coordinates, q)}
    )
    return generate_function(
        "member_points",
        [("q", q, "the member's coordinates [m, rad]"), ("p", p, "its values (_point_values' order)")],
        expr,
        "The rope's top, the rope's end and the payload's centre in the inertial frame.",
        "shape (3, 3, ...): the three points (columns) [m]",
    )


@cache
def _loop(skeleton):
    """The member's state-feedback loop on x, compiled (or loaded) once per structure."""
    from gantrylab.fast.loops import member_feedback_loop

    return member_feedback_loop(skeleton, axis="x")


def _point_values(desc) -> tuple[str, ...]:
    """The values the points take: the description's, but a hoisted rope's length (a coordinate)."""
    return tuple(k for k in desc.values if k not in desc.coordinates)


def _sway(desc, z: Mapping[str, np.ndarray]) -> np.ndarray:
    """The largest angle from the vertical of the rope and the rigging at each sample [rad]."""
    from gantrylab.app.jobs.family import _sway_by_rope

    return np.max(np.vstack(list(_sway_by_rope(desc, z).values())), axis=0)


class _Run:
    """A run's samples by name, as :func:`gantrylab.sim.metrics.run_metrics` reads them."""

    def __init__(self, t: np.ndarray, signals: dict[str, np.ndarray]):
        self.t, self._s = t, signals

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._s)

    def __getitem__(self, name: str) -> np.ndarray:
        return self._s[name]


def run(setup: Mapping[str, Any], *, keep_result: bool = False) -> dict:
    """Design the member's LQR for the set-up's move and run it on the compiled engine; JSON-ready.

    Parameters
    ----------
    setup : mapping
        The page's fields (texts); a missing one takes the preset's default.
    keep_result : bool
        Also return the run as a :class:`gantrylab.sim.result.SimResult` under ``_res`` (not JSON;
        its signals are the coordinates, their speeds, the inputs, ``x_ref`` and ``sway``, SI units)
        and the plotted signals' names under ``_plotted``.

    Returns
    -------
    dict
        ``setup`` (completed), ``type``, ``coordinates``, ``sway``, ``inputs``, ``path`` (``d``,
        ``T``, ``alpha``), ``t`` [s], ``signals`` (every coordinate, input and ``x_ref``, SI; ``sway``:
        the largest rope angle from the vertical [rad]), ``points`` (``t`` and the ``top``, ``hook``
        and ``payload`` positions, each ``[x, y, z]`` lists, every :data:`STRIDE`-th sample; the
        vertical is y for a planar member, z for an overhead one), ``metrics``, ``eigenvalues``
        (of the linearised closed loop [1/s]), ``stable``, ``max_real_part``, ``design`` (the
        scales and the Riccati residual).

    Raises
    ------
    SetupError
        A field refused, with the CLI's (or the design's) one-line message.
    """
    from gantrylab.app.options import distance, duration, positive
    from gantrylab.control.member_lqr import member_lqr
    from gantrylab.control.path import TanhPath
    from gantrylab.fast.loops import member_feedback_rows
    from gantrylab.io import finite_json
    from gantrylab.model.family.numeric import member_model
    from gantrylab.sim.metrics import run_metrics

    crane, s = _completed(setup)
    errors: dict[str, str] = {}
    desc = None
    try:
        desc = _crane(crane, s)
    except SetupError as exc:
        errors.update(exc.errors)
    task = {}
    for name, check in (("distance", distance), ("duration", duration), ("alpha", positive), ("t_end", duration)):
        try:
            task[name] = _number(name, s[name], check)
        except SetupError as exc:
            errors.update(exc.errors)
    bands: dict[str, Any] = {}
    for name in ("x_band", "theta_band"):
        try:  # checked by the design, with its own range
            bands[name] = None if s[name] == "" else _checks.parse_float(s[name])
        except ValueError:
            bands[name] = s[name]
    if errors:
        raise SetupError(errors)
    check_samples("t_end", task["t_end"], DT)
    path = TanhPath(task["distance"], task["duration"], task["alpha"])
    if task["t_end"] < path.T + 3.0:
        raise SetupError(
            {
                "t_end": f"t_end: the run ends at {task['t_end']:g} s, before T + 3 s = {path.T + 3.0:g} s; "
                "run longer to measure the residual sway"
            }  # fmt: skip
        )
    model = member_model(desc)
    try:
        design = member_lqr(model, path.d, **bands)
    except GantrylabError as exc:
        text = str(exc)
        raise SetupError({next((k for k in bands if text.startswith(k)), ""): text}) from None
    loop = _loop(desc.skeleton())
    names = model.state_names
    z_ref = {"l": float(design.z_eq[names.index("l")])} if "l" in names else None
    P, G = member_feedback_rows(loop, desc, design.K, path, u0=design.u_eq, z_ref=z_ref)
    with _LOCK:  # the engine's run of one row is short; one at a time keeps the threads of numba to one run
        res = loop.run(
            P, G, design.z_eq, (0.0, task["t_end"]), dt=DT, rtol=RTOL, atol=ATOL, trajectories=True, threads=1
        )
    if int(res.status[0, 0]) != 1:
        raise SetupError({"": f"the compiled engine could not finish the run (status {int(res.status[0, 0])})"})
    tr = res.trajectories[0]
    t = np.asarray(res.t, dtype=float)
    signals = {c: tr[:, loop.column(c)] for c in loop.columns}
    signals["sway"] = _sway(desc, signals)
    view = _Run(t, {"x": signals["x"], "x_dot": signals["x_dot"], "theta": signals["sway"], "F": signals["F_x"]})
    metrics = run_metrics(view, path)
    for u in model.input_names:
        metrics[f"max_abs_{u}"] = float(np.max(np.abs(signals[u] - (design.u_eq[model.input_names.index(u)]))))
    sent = (*desc.coordinates, *model.input_names, "x_ref", "sway")
    kept = _result(desc, t, signals, sent) if keep_result else None
    q = np.vstack([signals[c][::STRIDE] for c in desc.coordinates])
    pts = np.asarray(_points(desc.skeleton())(q, np.array([desc.values[k] for k in _point_values(desc)])), dtype=float)
    eig = np.asarray(design.eigenvalues, dtype=complex)
    out = {
        "setup": s,
        "type": desc.type,
        "coordinates": list(desc.coordinates),
        "sway": list(desc.sway_names),
        "inputs": list(model.input_names),
        "u_eq": design.u_eq.tolist(),
        "path": {"d": path.d, "T": path.T, "alpha": path.alpha},
        "t": t.tolist(),
        "signals": {k: np.asarray(signals[k], dtype=float).tolist() for k in sent},
        "points": {
            "t": t[::STRIDE].tolist(),
            **{name: pts[:, k].T.tolist() for k, name in enumerate(("top", "hook", "payload"))},
        },
        "metrics": finite_json(metrics),
        "eigenvalues": {"re": eig.real.tolist(), "im": eig.imag.tolist()},
        "stable": bool(np.all(eig.real < 0)),
        "max_real_part": float(eig.real.max()),
        "design": finite_json(
            {"riccati_residual": design.riccati_residual, "scales": design.scales.as_dict(), "K": design.K.tolist()}
        ),
    }
    if kept is not None:
        out["_res"], out["_plotted"] = kept, sent
    return out


def _result(desc, t: np.ndarray, signals: Mapping[str, np.ndarray], plotted) -> Any:
    """The run as a :class:`~gantrylab.sim.result.SimResult`: the states, inputs and plotted signals."""
    from gantrylab.sim.result import SimResult

    units = {**desc.units(), "x_ref": "m", "sway": "rad"}
    names = (*desc.state_names(), *(n for n in plotted if n not in desc.state_names()))
    return SimResult(
        t=t,
        signals={n: np.asarray(signals[n], dtype=float) for n in names},
        units={n: units[n] for n in names},
        state_names=desc.state_names(),
        success=True,
        message="the compiled engine finished the run",
    )


def csv_bytes(out: Mapping[str, Any]) -> bytes:
    """The plotted signals of ``run(setup, keep_result=True)`` as the CSV ``SimResult.to_csv`` writes."""
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory(prefix="gantrylab-app-") as tmp:
        return out["_res"].to_csv(Path(tmp) / "member.csv", out["_plotted"]).read_bytes()


def figure(out: Mapping[str, Any]):
    """The figure of ``run(setup, keep_result=True)``: the travel against its path, the sway, the inputs.

    The travel axis x is drawn with its reference ``x_ref`` and its tracking error, every other travel
    coordinate and sway angle alone, then the rope's angle from the vertical and each input; the
    angles in degrees.  Not thread-safe (matplotlib): the caller holds the server's figure lock.
    """
    from gantrylab.app.jobs.family import _SYMBOLS
    from gantrylab.plotting.control import tracking_plot

    res, m = out["_res"], out["metrics"]
    travel = [c for c in out["coordinates"] if c not in out["sway"]]
    pairs = [(c, "x_ref" if c == "x" else None) for c in travel] + [(c, None) for c in out["sway"]]
    sway = m.get("max_sway_deg")
    note = f"{out['setup']['crane']}: d = {out['path']['d']:g} m, T = {out['path']['T']:g} s" + (
        f", max rope sway {sway:.3g}°" if isinstance(sway, float) else ""
    )
    return tracking_plot(
        res,
        pairs,
        "Family: the member's LQR on the tanh move",
        note,
        errors=[("x", "x_ref")],
        signals=["sway", *out["inputs"]],
        labels={**_SYMBOLS, "sway": "rope from vertical", "x_ref": r"$x^*$"},
        units={c: "deg" for c in (*out["sway"], "sway")},
        error_units={"x": "mm"},
    )
