"""The page *Free response* (the paper's Section 3): the energy contours and a release picked on them.

:func:`contours` gives the potential energy's contour lines of the free crane
(the paper's Fig. 4: the levels 0, 0.1 and 0.2 J and a few more).  :func:`run`
releases the crane from rest on a level at an angle, as ``gantrylab simulate
free --on-level E --theta0 THETA`` does: the same parser, options and run
(:func:`gantrylab.simulate` of the conservative crane, its energy drift and the
energy check of :func:`gantrylab.sim.verify.check_energy`), without writing files.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from gantrylab.app.web.setup import CRANE_PRESETS, SetupError, _field_of, _parser, _Refused, check_samples
from gantrylab.errors import GantrylabError

__all__ = ["FIELDS", "LEVELS", "contours", "defaults", "run"]

#: The contour levels drawn [J]: the paper's Fig. 4 (0, 0.1, 0.2) and more, below and above.
LEVELS = (-0.15, -0.1, -0.05, 0.0, 0.1, 0.2, 0.4)
#: The fields: name -> (label, unit, option of ``gantrylab simulate free``).
FIELDS = {
    "crane": ("crane preset", "", "--preset"),
    "level": ("energy level E", "J", "--on-level"),
    "theta0": ("release angle", "rad", "--theta0"),
    "t_end": ("end time", "s", "--t-end"),
}


def defaults() -> dict[str, str]:
    """The paper's release: the level 0 J at theta = 0, 10 s (its Figs. 5 and 6)."""
    return {"crane": "paper", "level": "0.0", "theta0": "0.0", "t_end": "10.0"}


def contours(crane: str) -> dict:
    """The potential energy's contour lines of a preset's free crane, JSON-ready.

    Returns
    -------
    dict
        ``levels`` [J], ``lines`` (per level, a list of polylines ``[[theta, x], ...]``, rad and m),
        ``theta`` and ``x``: the grid's ranges, ``minimum``: the least U on the grid [J].

    Raises
    ------
    SetupError
        On an unknown preset.
    """
    import contourpy

    from gantrylab.model.energy import potential_surface
    from gantrylab.model.numeric import crane_model
    from gantrylab.params import preset

    if crane not in CRANE_PRESETS:
        raise SetupError({"crane": f"crane preset {crane!r} is unknown; allowed: {', '.join(CRANE_PRESETS)}"})
    surf = potential_surface(crane_model(preset(crane), "free"), levels=LEVELS)
    gen = contourpy.contour_generator(surf.theta, surf.x, surf.U)
    lines = [[np.asarray(p).tolist() for p in gen.lines(level)] for level in LEVELS]
    return {
        "levels": list(LEVELS),
        "lines": lines,
        "theta": [float(surf.theta[0]), float(surf.theta[-1])],
        "x": [float(surf.x[0]), float(surf.x[-1])],
        "minimum": float(surf.minimum),
    }


def run(setup: Mapping[str, Any]) -> dict:
    """Release the crane from rest on a level at an angle (``gantrylab simulate free --on-level``).

    Returns
    -------
    dict
        ``setup``, ``x0`` [m] (on the level at the angle), ``t`` [s], ``signals`` (theta, x, energy: SI),
        ``drift`` (``max |E(t) - E(0)|`` over the energy scale), ``trusted`` and the check's ``bound``.

    Raises
    ------
    SetupError
        A field the CLI refuses, with its one-line message.
    """
    from gantrylab.app.commands.paper import SIMULATE_OPTIONS
    from gantrylab.app.options import crane_params
    from gantrylab.model.energy import level_x
    from gantrylab.model.numeric import crane_model
    from gantrylab.sim import simulate
    from gantrylab.sim.verify import check_energy

    unknown = sorted(set(setup) - set(FIELDS))
    if unknown:
        raise SetupError({"": f"unknown field {unknown[0]!r}; known: {', '.join(FIELDS)}"})
    s = {**defaults(), **{k: str(v).strip() for k, v in setup.items()}}
    if s["crane"] not in CRANE_PRESETS:
        raise SetupError({"crane": f"crane preset {s['crane']!r} is unknown; allowed: {', '.join(CRANE_PRESETS)}"})
    argv = ["simulate", "free", "--preset", s["crane"]]
    argv += [x for k in ("level", "theta0", "t_end") for x in (FIELDS[k][2], s[k])]
    field_of = {opt: name for name, (_, _, opt) in FIELDS.items()}
    try:
        args = _parser().parse_args(argv)
        SIMULATE_OPTIONS.check(args, "free")
        params = crane_params(args)
        model = crane_model(params, "free")
        x0 = level_x(model, args.on_level, args.theta0)
        z0 = model.state(theta=args.theta0, x=x0)
        check_samples("t_end", args.t_end, 0.01)
        res = simulate(model, (0.0, args.t_end), z0, dt=0.01, rtol=1e-10, atol=1e-12)
    except SetupError:
        raise
    except (_Refused, GantrylabError) as exc:
        text = str(exc)
        name = next((n for opt, n in field_of.items() if opt in text), "") or _field_of(text)
        raise SetupError({name if name in FIELDS else "": text}) from None
    trust = check_energy(res, params.energy_scale, 1e-10, 1e-12)
    return {
        "setup": s,
        "x0": float(x0),
        "t": res.t.tolist(),
        "signals": {n: np.asarray(res[n], dtype=float).tolist() for n in ("theta", "x", "energy")},
        "drift": float(res.energy_drift(params.energy_scale)),
        "trusted": bool(trust.ok),
        "bound": float(trust.bound),
    }
