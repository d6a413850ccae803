"""The cost of a fit: four parameters of the paper's crane on one 60 s log at 100 Hz.

The log: a multisine force (0.1 to 3 Hz, 12 lines, scaled to a largest sway of 0.1 rad) on the
paper's crane, read by an encoder on ``x`` and an angle sensor on ``theta`` as in
:mod:`gantrylab.studies.identification.coverage`; ``M, l, b1, b2`` fitted from a start 10 % off.
Printed: wall and CPU time of the imports, of the first use (the derivation of the equations and
the generation of their Jacobians, parameter Jacobians included), of the synthesis of the log and
of the fit itself, and the total, with the load average (the machine is shared).
"""

from __future__ import annotations

import os
import time

T0 = (time.perf_counter(), time.process_time())


def lap(label: str, since: tuple[float, float]) -> tuple[float, float]:
    now = (time.perf_counter(), time.process_time())
    print(f"{label:>38}: wall {now[0] - since[0]:6.2f} s, CPU {now[1] - since[1]:6.2f} s")
    return now


import numpy as np  # noqa: E402

from gantrylab.studies.identification import coverage  # noqa: E402
from gantrylab.studies.identification.design import multisine  # noqa: E402
from gantrylab.studies.identification.fit import fit  # noqa: E402
from gantrylab.studies.identification.plant import plant_for  # noqa: E402
from gantrylab.studies.identification.synth import synthesise, true_response  # noqa: E402

FREE = ("M", "l", "b1", "b2")
RATE, DURATION = 100.0, 60.0


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    t = lap("imports", T0)
    plant = plant_for("paper")
    z = np.zeros((4, 2))
    plant.derivatives(z, np.zeros((1, 2)), plant.values, np.arange(len(FREE)))
    t = lap("first use (derivation, Jacobians)", t)
    tt, u = multisine(DURATION, RATE, (0.1, 3.0), 1.0, lines=12)
    u = u[:, None]
    peak = np.max(np.abs(true_response(plant, {}, [u], [np.zeros(4)], 1 / RATE, substeps=1)[0][:, 0]))
    u = u * coverage.SWAY / peak
    truth = true_response(plant, {}, [u], [np.zeros(4)], 1 / RATE, substeps=4)
    from gantrylab.sim.sensors import Sensor

    span = {c: float(np.ptp(truth[0][:, plant.state_names.index(c)])) for c in ("theta", "x")}
    sensors = {
        "theta": Sensor(counts=1 / (coverage.RESOLUTION * span["theta"]), noise=coverage.RESOLUTION * span["theta"],
                        rounding="round"),
        "x": Sensor(counts=1 / (coverage.RESOLUTION * span["x"])),
    }  # fmt: skip
    exps = synthesise(plant, truth, [u], tt, ("theta", "x"), sensors, seed=1)
    t = lap(f"synthesis ({tt.size} samples)", t)
    start = {n: 1.1 * plant.values[plant.param_names.index(n)] for n in FREE}
    res = fit(plant, exps, FREE, start=start)
    t = lap(f"fit ({res.iterations} iterations, {res.message})", t)
    lap("total", T0)
    for row in res.table():
        print(f"  {row['name']:>3} = {row['estimate']:.6g} ± {row['standard_error']:.2g} {row['unit']}")


if __name__ == "__main__":
    main()
