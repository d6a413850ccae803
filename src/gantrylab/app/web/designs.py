"""The page *Controllers*: two designs of the comparison's registry on one move, side by side.

A set-up names the crane (``paper`` or ``light``, as ``gantrylab compare
--cranes``), two controllers of :data:`gantrylab.studies.compare.controllers.REGISTRY`
(the second may be none), the distance, the force limit and the run's length.
:func:`run` runs them with :func:`gantrylab.studies.compare.run.compare` on
the nominal crane only (no perturbed plants), which designs each controller
for the move and runs it on the compiled engine where the engine runs that law
(else with :func:`gantrylab.simulate`), with the comparison's metrics of a move
(:func:`gantrylab.sim.metrics.move_metrics`).
"""

from __future__ import annotations

import argparse
import threading
from collections.abc import Mapping
from typing import Any

import numpy as np

from gantrylab.app.web.setup import SetupError, check_samples
from gantrylab.errors import GantrylabError

__all__ = ["FIELDS", "defaults", "run"]

#: The cranes of the comparison.
CRANES = ("paper", "light")
#: The plotted signals are every ``STRIDE``-th sample of the comparison's 1 ms grid.
STRIDE = 10
#: The comparison's grid [s] (``gantrylab compare``'s default ``--dt``).
DT = 1e-3


def _controllers() -> tuple[str, ...]:
    from gantrylab.studies.compare.controllers import REGISTRY

    return tuple(REGISTRY)


def _labels() -> dict[str, str]:
    from gantrylab.studies.compare.controllers import REGISTRY

    return {n: s.label for n, s in REGISTRY.items()}


#: The fields: name -> (label, unit, CLI option of ``gantrylab compare``, choices or None).
FIELDS: dict[str, tuple[str, str, str, tuple[str, ...] | None]] = {
    "crane": ("crane", "", "--cranes", CRANES),
    "a": ("controller A", "", "--controllers", None),
    "b": ("controller B (none: A alone)", "", "--controllers", None),
    "distance": ("distance d", "m", "--distances", None),
    "force_limit": ("force limit |F|", "N", "--force-limit", None),
    "t_end": ("length of each run", "s", "--t-end", None),
    "q_theta": ("LQR weight Q on theta", "1/rad²", "", None),
    "q_theta_dot": ("LQR weight Q on theta'", "s²/rad²", "", None),
    "q_x": ("LQR weight Q on x", "1/m²", "", None),
    "q_x_dot": ("LQR weight Q on x'", "s²/m²", "", None),
    "R": ("LQR weight R on F", "1/N²", "", None),
}
#: The LQR weight fields, in the order of Q's diagonal, then R.
WEIGHTS = ("q_theta", "q_theta_dot", "q_x", "q_x_dot", "R")


def defaults() -> dict[str, str]:
    """The set-up of a new page: the two-PID law against LQR, 0.5 m, 2 N, 10 s, the comparison's LQR weights."""
    from gantrylab.studies.compare.controllers import LQR_Q, LQR_R

    weights = dict(zip(WEIGHTS, (*LQR_Q, LQR_R), strict=True))
    base = {"crane": "paper", "a": "pid", "b": "lqr", "distance": "0.5", "force_limit": "2.0", "t_end": "10.0"}
    return {**base, **{k: repr(float(v)) for k, v in weights.items()}}


def _weights(s: Mapping[str, str]) -> tuple[tuple[float, ...], float]:
    """The LQR weights of a set-up: Q's diagonal >= 0, R > 0; each refused field with its line."""
    from gantrylab import _checks

    errors, values = {}, []
    for k in WEIGHTS:
        try:
            low_open = k == "R"
            values.append(_checks.number_text(k, s[k], 0.0, low_open=low_open, words=_checks.RANGE))
        except GantrylabError as exc:
            errors[k] = str(exc)
    if errors:
        raise SetupError(errors)
    return tuple(values[:4]), values[4]


def fields_json() -> list[dict]:
    """The fields for the page, with the registry's controllers and their labels."""
    names = _controllers()
    choices = {"a": names, "b": ("", *names)}
    return [
        {"name": k, "label": lab, "unit": unit, "option": opt, "choices": list(ch or choices.get(k, ()))}
        for k, (lab, unit, opt, ch) in FIELDS.items()
    ] + [{"name": "_labels", "labels": _labels()}]


def _number(name: str, text: str, check) -> float:
    """A field's number by the CLI's argparse type; refused with the line argparse prints after 'error:'."""
    try:
        return check(text)
    except argparse.ArgumentTypeError as exc:
        raise SetupError({name: f"argument {FIELDS[name][2]}: {exc}"}) from None


_LOCK = threading.Lock()


def run(setup: Mapping[str, Any]) -> dict:
    """Design and run the set-up's controllers on its move (nominal crane); JSON-ready.

    Returns
    -------
    dict
        ``setup``, ``params``, ``path`` (``d``), ``runs``: per controller its ``label``,
        ``status`` (``ok``, or why not), ``note``, ``t`` and ``signals`` (x, theta, F, x_dot;
        every :data:`STRIDE`-th sample), ``metrics`` (:func:`gantrylab.sim.metrics.move_metrics`
        and the comparison's additions).

    Raises
    ------
    SetupError
        A field refused (one line naming it, its value and the allowed range or names).
    """
    from gantrylab.app.options import distance, duration, positive
    from gantrylab.io import finite_json
    from gantrylab.params import preset
    from gantrylab.studies.compare.run import compare

    unknown = sorted(set(setup) - set(FIELDS))
    if unknown:
        raise SetupError({"": f"unknown field {unknown[0]!r}; known: {', '.join(FIELDS)}"})
    s = {**defaults(), **{k: str(v).strip() for k, v in setup.items()}}
    names = _controllers()
    if s["crane"] not in CRANES:
        raise SetupError({"crane": f"crane {s['crane']!r} is unknown; allowed: {', '.join(CRANES)}"})
    for k in ("a", "b"):
        if s[k] not in names and not (k == "b" and s[k] == ""):
            raise SetupError({k: f"controller {s[k]!r} is unknown; allowed: {', '.join(names)}"})
    d = _number("distance", s["distance"], distance)
    fl = _number("force_limit", s["force_limit"], positive)
    t_end = _number("t_end", s["t_end"], duration)
    check_samples("t_end", t_end, DT)
    weights = _weights(s)
    chosen = [s["a"]] + ([s["b"]] if s["b"] and s["b"] != s["a"] else [])
    params = preset(s["crane"])
    try:
        with _LOCK:  # one comparison at a time: its design cache and its worker pool are shared
            comp = compare(
                preset("paper"),
                distances=(d,),
                controllers=chosen,
                force_limit=fl,
                cranes=(s["crane"],),
                perturbations=(),
                dt=DT,
                t_end=t_end,
                own_optimum=False,
                traces=lambda sc: True,
                workers=1,
                lqr_weights=weights,
            )
    except GantrylabError as exc:
        text = str(exc)
        field = next(
            (k for k, key in (("t_end", "t_end"), ("force_limit", "force"), ("distance", "distance")) if key in text),
            "",
        )
        raise SetupError({field: text}) from None
    labels = _labels()
    runs = []
    for r in comp.runs:
        entry = {
            "name": r.controller,
            "label": labels[r.controller],
            "status": r.status,
            "note": r.note,
            "metrics": finite_json(r.metrics),
        }
        if r.trace is not None:
            tr = r.trace
            entry["t"] = np.asarray(tr["t"])[::STRIDE].tolist()
            entry["signals"] = {k: np.asarray(tr[k])[::STRIDE].tolist() for k in ("x", "theta", "F")}
        runs.append(entry)
    runs.sort(key=lambda e: chosen.index(e["name"]))
    return {
        "setup": s,
        "params": {"l": params.l, "r": params.r},
        "path": {"d": d},
        "runs": runs,
    }
