"""Agreement of the exported FMUs with gantrylab's own simulation, and what export and runs cost.

For the paper's crane (forced) and the 3-D crane ``inteco-3dcrane``: the FMU is
exported (``gantrylab.interop.fmu``), then run by FMPy as model exchange (CVode,
relative tolerance 1e-12) and as co-simulation (its RK4, internal step 1e-4 s),
with piecewise-constant inputs and the initial state of the reference.  Printed:
the largest state error against gantrylab at its default tolerances
(rtol 1e-10, the figure the tests hold to 1e-8) and against a reference at
rtol 1e-13 (the FMU's own error), with the CPU time of each run and of the export
(the C code and the compiler, the symbolic model already derived).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

from gantrylab.interop.fmu import export_fmu, fmu_model
from gantrylab.model.family.numeric import member_model
from gantrylab.model.family.presets import member_preset
from gantrylab.model.numeric import crane_model
from gantrylab.params import CraneParams
from gantrylab.sim.member import Profile, simulate_member
from gantrylab.sim.simulate import simulate

DT = 0.01


def signal(profiles, names, t_end):
    rows = []
    for t in sorted({0.0, t_end, *(t for p in profiles.values() for t in p.times)}):
        before = [profiles[n].at(np.nextafter(t, -np.inf)) if t > 0 else profiles[n].at(t) for n in names]
        after = [profiles[n].at(t) for n in names]
        if before != after:
            rows.append((t, *before))
        rows.append((t, *after))
    return np.array(rows, dtype=[("time", float)] + [(n, float) for n in names])


def paper_case():
    params = CraneParams.preset("paper")
    model = crane_model(params, "forced")
    z0 = model.state(theta=0.3, x=0.1)
    force = Profile((0.0, 1.0), (0.5, -0.3))

    def reference(rtol):
        u = lambda t, z: force.at(t)  # noqa: E731
        return simulate(model, (0.0, 3.0), z0, controller=u, breakpoints=[1.0], dt=DT, rtol=rtol, atol=rtol / 100)

    return "paper (forced)", params, model, z0, {"F": force}, 3.0, reference


def crane3d_case():
    desc = member_preset("inteco-3dcrane")
    model = member_model(desc)
    z0 = model.state(alpha=0.1, beta=-0.05)
    w = desc.values["m_p"] * desc.values["g"]
    profiles = {
        "F_x": Profile((0.0, 1.0), (2.0, 0.0)),
        "F_y": Profile.constant(-1.0),
        "F_h": Profile((0.0, 0.5), (1.07 * w, 0.92 * w)),
    }

    def reference(rtol):
        return simulate_member(model, 2.0, z0, profiles, dt=DT, rtol=rtol, atol=rtol / 100)

    return "inteco-3dcrane", desc, model, z0, profiles, 2.0, reference


def main():
    print(f"{'crane':16s} {'mode':14s} {'vs default [-]':>15s} {'vs 1e-13 [-]':>13s} {'run CPU [s]':>12s}")
    with tempfile.TemporaryDirectory() as tmp:
        for label, crane, model, z0, profiles, t_end, reference in (paper_case(), crane3d_case()):
            t0 = os.times()
            path = export_fmu(fmu_model(crane), Path(tmp) / "m.fmu").path
            t1 = os.times()
            export_cpu = sum(b - a for a, b in zip(t0[:4], t1[:4]))  # this process and the compiler
            refs = {rtol: reference(rtol) for rtol in (1e-10, 1e-13)}
            sig = signal(profiles, model.input_names, t_end)
            for kind in ("ModelExchange", "CoSimulation"):
                t0 = time.process_time()
                res = simulate_fmu(
                    str(path),
                    fmi_type=kind,
                    stop_time=t_end,
                    output_interval=DT,
                    relative_tolerance=1e-12,
                    input=sig,
                    start_values=dict(zip(model.state_names, z0)),
                    output=list(model.state_names),
                )
                cpu = time.process_time() - t0
                ref = refs[1e-10]
                res = res[np.searchsorted(res["time"], ref.t + 1e-9, side="right") - 1]
                errs = [max(np.max(np.abs(res[n] - r[n])) for n in model.state_names) for r in refs.values()]
                print(f"{label:16s} {kind:14s} {errs[0]:15.2e} {errs[1]:13.2e} {cpu:12.2f}")
            note = "(C code and compiler; the derivation is cached)"
            print(f"{label:16s} {'export':14s} {'':15s} {'':13s} {export_cpu:12.2f}  {note}")


if __name__ == "__main__":
    main()
