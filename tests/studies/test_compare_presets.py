"""compare's standard scenarios on any crane: the designs scaled to it, the paper's designs, the realistic loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gantrylab import CraneParams
from gantrylab.control.task import Task, task_for
from gantrylab.errors import OptionError
from gantrylab.model.numeric import crane_model
from gantrylab.studies.compare.controllers import REGISTRY, DesignCache
from gantrylab.studies.compare.run import compare
from gantrylab.studies.compare.scaled_run import compare_cranes, default_distances, perturbed_plant
from gantrylab.studies.compare.scenarios import DISTANCES
from gantrylab.studies.scaled import paper_equivalent, run_nominal

IP02 = paper_equivalent("ip02-pendulum")
#: The ip02's move (on its rail), as the CLI's tests run it too (one time-optimal move for both).
D = 0.4
NAMES = ("zvd+lqr", "lqr")


def test_the_default_distances_are_the_papers_scaled_to_a_crane_of_another_size():
    assert default_distances(CraneParams.preset("industrial")) == (12.0, 31.0, 62.0)
    for crane in (CraneParams.preset("paper"), CraneParams.preset("light"), IP02, paper_equivalent("inteco-3dcrane")):
        assert default_distances(crane) == DISTANCES
    paper = CraneParams.preset("paper")
    twenty = paper.replace(l=20 * paper.l, r=20 * paper.r)  # every length x20: the equivalent pendulum too
    assert default_distances(twenty) == (4.0, 10.0, 20.0)


def test_the_scaled_rope_perturbation_keeps_the_loads_proportions():
    short = perturbed_plant(IP02, "l", 0.8)
    assert (short.l, short.r) == (IP02.l * 0.8, IP02.r * 0.8)
    assert perturbed_plant(CraneParams.preset("paper"), "l", 0.8, "paper").r == CraneParams.preset("paper").r
    with pytest.raises(OptionError, match=r"^perturbation l x0.8 gives an invalid crane: "):
        perturbed_plant(IP02, "l", 0.8, "paper")  # the rod's equivalent sphere (r = 0.29 m) on a 0.26 m rope


def test_the_scaled_scenarios_run_each_design_as_it_runs_alone_against_its_task():
    comp = compare_cranes({"ip02-pendulum": IP02}, distances=(D,), controllers=NAMES, own_optimum=False, workers=1)
    task = task_for(IP02, D)
    entry = comp.options["tasks"][f"ip02-pendulum/d={D:g}"]
    assert entry["task"] == task.as_dict() and comp.options["designs"] == "scaled"
    alone = {r.controller: r for r in run_nominal(IP02, task, NAMES)}
    assert entry["t_end_s"] == alone["lqr"].metrics["t_end_s"]
    for name in NAMES:
        r = comp.get("ip02-pendulum", D, "nominal", name)
        assert r.status == "ok" and r.metrics["arrived"], (name, r.note)
        for k in ("move_time_s", "residual_sway_deg", "peak_force_N"):
            assert r.metrics[k] == alone[name].metrics[k], (name, k)
        row = r.row()
        assert (row["force_limit_N"], row["x_band_m"]) == (task.force_limit, task.x_band)
        assert row["theta_band_deg"] == math.degrees(task.theta_band)
    perturbed = [r for r in comp.runs if not r.scenario.is_nominal]
    assert len(perturbed) == 4 * len(NAMES) and all(r.status == "ok" for r in perturbed)
    assert comp.get("ip02-pendulum", D, "l x0.8", "lqr").scenario.plant.r == IP02.r * 0.8
    robust = comp.conclusions["fast_and_robust"]
    assert {f["sway_band_deg"] for f in robust} == {math.degrees(task.theta_band)}


def test_the_papers_designs_run_by_the_scaled_path_as_the_papers_comparison_runs_them():
    light = CraneParams.preset("light")
    kw = {"distances": (0.5,), "controllers": ("zvd+lqr",), "perturbations": (("l", 1.2),), "own_optimum": False}
    ours = compare_cranes({"light": light}, designs="paper", workers=1, **kw)
    theirs = compare(CraneParams.preset("paper"), cranes=("light",), workers=1, **kw)
    for variant in ("nominal", "l x1.2"):
        a, b = (c.get("light", 0.5, variant, "zvd+lqr") for c in (ours, theirs))
        assert a.status == b.status == "ok"
        for k in ("move_time_s", "residual_sway_deg", "max_sway_deg", "peak_force_N", "ratio_nominal"):
            assert a.metrics[k] == b.metrics[k], (variant, k)


def test_the_realistic_loop_runs_each_design_as_a_campaigns_nominal_run():
    """Behind the drive, through the sensors of seed 0, no wind: the run a test's own loop gives, bit for bit."""
    from gantrylab.sim.loop import Sampled, run_loop
    from gantrylab.studies.campaign.realistic import realistic_loop

    light = CraneParams.preset("light")
    comp = compare(CraneParams.preset("paper"), cranes=("light",), distances=(0.5,), controllers=("zvd+lqr",),
                   perturbations=(), realistic=True, workers=1)  # fmt: skip
    r = comp.get("light", 0.5, "nominal", "zvd+lqr")
    assert r.status == "ok" and r.note.startswith("realistic loop: sampled every 10 ms behind the drive")
    model = crane_model(light, "forced")
    loop = realistic_loop(light, Task(distance=0.5, x_band=2e-3, theta_band=math.radians(0.1), force_limit=2.0))
    assert comp.options["tasks"]["light/d=0.5"]["realistic_loop"] == loop.describe()
    design = REGISTRY["zvd+lqr"].build(model, 0.5, 2.0, DesignCache())
    res = run_loop(model, Sampled(design.controller, loop.Ts, substeps=4), (0.0, 10.0), drive=loop.drive,
                   sensors=loop.sensors(0), substeps=loop.substeps)  # fmt: skip
    for k in ("t", "x", "theta", "F"):
        assert np.array_equal(r.trace[k], res.t if k == "t" else res[k]), k
    assert np.max(np.abs(r.trace["F"])) <= 2.0
    with pytest.raises(OptionError, match=r"^dt = 0.001 does not apply with the realistic loop"):
        compare(CraneParams.preset("paper"), cranes=("light",), realistic=True, dt=1e-3)


def test_bad_options_are_refused_in_one_line_naming_them():
    cases = [
        ({"designs": "tuned"}, r"^designs = 'tuned' is unknown; allowed: paper, scaled$"),
        ({"force_limit": -1.0}, r"^force_limit = -1.0 is invalid; allowed: a finite number > 0 \[N\]$"),
        ({"realistic": "yes"}, r"^realistic = 'yes' is invalid; allowed: True or False$"),
        ({"distances": ()}, r"^distances is empty"),
    ]
    for kw, message in cases:
        with pytest.raises(OptionError, match=message):
            compare_cranes({"ip02-pendulum": IP02}, **kw)
    with pytest.raises(OptionError, match=r"^cranes\['x'\] must be a CraneParams, got str$"):
        compare_cranes({"x": "industrial"})
    with pytest.raises(
        OptionError,
        match=r"^dt = 0.05 s is too coarse for the ip02-pendulum crane \(sway period 1.168 s\); "
        r"allowed: 0 < dt <= 0.02336 s",
    ):
        compare_cranes({"ip02-pendulum": IP02}, distances=(D,), controllers=("zvd+lqr",), dt=0.05, own_optimum=False,
                       perturbations=())  # fmt: skip
