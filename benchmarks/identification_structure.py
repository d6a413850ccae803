"""How a wrong model structure shows in a fit: the figures and the table of docs/user-guide/identification.rst.

The paper's crane (preset ``paper``) logged as in :mod:`gantrylab.studies.identification.coverage`
(three experiments, encoders and an angle sensor, seed 1): the first two are fitted, the third is
held out.  Three fits:

- ``right``: ``M, l, b1, b2`` free;
- ``no-friction``: friction left out (``b1 = b2 = 0`` fixed), ``M, l`` free;
- ``rope-off``: the rope 20 % long (``l = 0.24`` m fixed), ``M, b1, b2`` free.

Each runs through the fit job (:func:`gantrylab.app.jobs.fit.run_fit`), whose figure (measured
against simulated, and the residual spectrum) is copied to ``docs/_static/fit_<name>.png``;
printed is the table of validation metrics: the residual variance (1 for a right model, the error
in units of the sensors' error variance), the fit percentage of each channel on the fitted and on
the held-out experiment, and the residual spectrum's largest value over its median on the first
experiment (near 1 to 3 for a white residual).  ``STRUCTURE_OUT`` (default ``out/identification-structure``) holds the
job's outputs.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

from gantrylab.app.jobs.fit import run_fit
from gantrylab.params import CraneParams
from gantrylab.studies.identification.coverage import coverage_case
from gantrylab.studies.identification.metrics import residual_spectrum
from gantrylab.studies.identification.plant import plant_for
from gantrylab.studies.identification.synth import synthesise

OUT = Path(os.environ.get("STRUCTURE_OUT", "out/identification-structure"))
DOCS = Path(__file__).resolve().parent.parent / "docs" / "_static"
PAPER = CraneParams.preset("paper")
CASES = {
    "right": (PAPER, ("M", "l", "b1", "b2")),
    "no-friction": (PAPER.replace(b1=0.0, b2=0.0), ("M", "l")),
    "rope-off": (PAPER.replace(l=1.2 * PAPER.l), ("M", "b1", "b2")),
}


def main() -> None:
    case = coverage_case("paper")
    exps = synthesise(case.plant, case.states, case.inputs, case.t, case.channels, case.sensors, 1, grid=True)
    print(
        "| model | s^2 | fit % theta, x (fitted 1) | fit % theta, x (held out) | PSD peak/median theta, x | estimates |"
    )
    for name, (crane, free) in CASES.items():
        plant = plant_for(crane)
        res = run_fit(plant, exps[:2], free, OUT / name, held_out=[exps[2]], label=f"paper, {name}")
        s = res.summary
        fitted = s["fit"][0]["channels"]
        held = s["held_out"][0]["channels"]
        est = ", ".join(f"{r['name']} = {r['estimate']:.4g} ± {r['standard_error']:.1g}" for r in s["estimates"])
        e = np.loadtxt(OUT / name / "residuals-1.csv", delimiter=",", skiprows=1)[:, 1:]
        peak = [
            float(np.max(p) / np.median(p)) for p in (residual_spectrum(e[:, j], exps[0].period)[1] for j in (0, 1))
        ]
        print(
            f"| {name} | {s['residual_variance']:.3g} | {fitted['theta']['fit_percent']:.2f}, "
            f"{fitted['x']['fit_percent']:.2f} | {held['theta']['fit_percent']:.2f}, {held['x']['fit_percent']:.2f} "
            f"| {peak[0]:.3g}, {peak[1]:.3g} | {est} |"
        )
        shutil.copyfile(OUT / name / "fit.png", DOCS / f"fit_{name.replace('-', '_')}.png")


if __name__ == "__main__":
    main()
