"""The page *Modes* (the paper's Section 4): the free crane's normal modes, and a release on one of them.

:func:`run` gives what ``gantrylab modes`` prints for a preset of the paper's
crane (:func:`gantrylab.model.modes.normal_modes`: the frequencies, periods
and mode shapes of the small oscillations about the rest) and releases the
free crane from rest on one mode's shape (:func:`gantrylab.model.modes.mode_initial_state`)
with :func:`gantrylab.simulate`; the answer holds theta and x and the modal
coordinates :math:`\\xi = A^T \\mathbf{T} \\eta` (:func:`gantrylab.model.modes.normal_coordinates`)
against time: at a small amplitude the other mode's coordinate stays near zero.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any

import numpy as np

from gantrylab import _checks
from gantrylab.app.web.setup import CRANE_PRESETS, SetupError, check_samples

__all__ = ["FIELDS", "defaults", "run"]

#: The fields: name -> (label, unit, choices or None).
FIELDS: dict[str, tuple[str, str, tuple[str, ...] | None]] = {
    "crane": ("crane preset", "", CRANE_PRESETS),
    "mode": ("released on mode", "", ("1", "2")),
    "amplitude": ("its angle amplitude", "rad", None),
    "t_end": ("end time", "s", None),
}


def defaults() -> dict[str, str]:
    """The paper's crane released on its first mode at 0.05 rad, 10 s."""
    return {"crane": "paper", "mode": "1", "amplitude": "0.05", "t_end": "10.0"}


def run(setup: Mapping[str, Any]) -> dict:
    """The preset's normal modes and a release on one of them; JSON-ready.

    Returns
    -------
    dict
        ``setup``, ``modes`` (:meth:`gantrylab.model.modes.Modes.as_dict`), ``t`` [s], ``signals``
        (``theta`` [rad], ``x`` [m], ``xi1`` and ``xi2`` [kg^1/2 m]).

    Raises
    ------
    SetupError
        A field refused (one line naming it, its value and the allowed range or names).
    """
    from gantrylab.app.options import duration
    from gantrylab.io import finite_json
    from gantrylab.model.modes import mode_initial_state, normal_coordinates, normal_modes
    from gantrylab.model.numeric import crane_model
    from gantrylab.params import preset
    from gantrylab.sim import simulate

    unknown = sorted(set(setup) - set(FIELDS))
    if unknown:
        raise SetupError({"": f"unknown field {unknown[0]!r}; known: {', '.join(FIELDS)}"})
    s = {**defaults(), **{k: str(v).strip() for k, v in setup.items()}}
    errors = {}
    amplitude = t_end = None
    for name in ("crane", "mode"):
        if s[name] not in FIELDS[name][2]:
            errors[name] = f"{FIELDS[name][0]} {s[name]!r} is unknown; allowed: {', '.join(FIELDS[name][2])}"
    try:
        amplitude = _checks.number_text("amplitude", s["amplitude"], -1.5, 1.5, unit="rad")
    except ValueError as exc:
        errors["amplitude"] = str(exc)
    try:
        t_end = duration(s["t_end"])
    except argparse.ArgumentTypeError as exc:
        errors["t_end"] = f"argument --t-end: {exc}"
    if amplitude == 0.0:
        errors["amplitude"] = "amplitude = 0.0 is invalid; allowed: a finite number in [-1.5, 1.5] [rad], not 0"
    if errors:
        raise SetupError(errors)
    check_samples("t_end", t_end, 0.01)
    params = preset(s["crane"])
    modes = normal_modes(params)
    model = crane_model(params, "free")
    z0 = mode_initial_state(model, modes, int(s["mode"]) - 1, amplitude)
    res = simulate(model, (0.0, t_end), z0, dt=0.01)
    xi = normal_coordinates(modes, np.vstack([res["theta"], res["x"]]))
    return {
        "setup": s,
        "modes": finite_json(modes.as_dict()),
        "t": res.t.tolist(),
        "signals": {
            "theta": res["theta"].tolist(),
            "x": res["x"].tolist(),
            "xi1": xi[0].tolist(),
            "xi2": xi[1].tolist(),
        },
    }
