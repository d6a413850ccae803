"""The designs that know the realistic loop: planned through the drive, filtered for the sensors."""

import math

import numpy as np
import pytest

from gantrylab import CraneParams
from gantrylab.control.task import task_for
from gantrylab.errors import OptionError
from gantrylab.model.numeric import crane_model
from gantrylab.sim.drives import ForceActuator, SpeedDrive
from gantrylab.sim.loop import run_loop
from gantrylab.sim.metrics import arrival_time
from gantrylab.studies.campaign.realistic import realistic_loop
from gantrylab.studies.campaign.run import campaign_controllers, run_campaign
from gantrylab.studies.compare.store import DesignStore
from gantrylab.studies.loop_designs import PLAN_SWAY_BANDS, loop_design

#: A coarser period than the campaign's 10 ms keeps the planned moves' solves short.
TS = 0.02


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return DesignStore(tmp_path_factory.mktemp("designs"))


@pytest.fixture(scope="module")
def setup(store):
    p = CraneParams.preset("light")
    task = task_for(p, 0.5)
    model = crane_model(p, "forced")
    loop = realistic_loop(p, task, Ts=TS)
    fastest = loop_design("time-optimal", model, task, loop, store)
    design = loop_design("plan+lqg", model, task, loop, store)
    return p, task, model, loop, fastest, design


def _run(setup, plant, *, drive=None, sensors_seed=1, wind=None):
    p, task, model, loop, _, design = setup
    span = (0.0, TS * math.ceil((design.planned_end + 6.0) / TS))
    dist = [loop.wind(*wind, 3, span[1])] if wind else []
    return run_loop(
        crane_model(plant, "forced"), design.controller, span, drive=loop.drive if drive is None else drive,
        sensors=loop.sensors(sensors_seed), disturbances=dist, substeps=loop.substeps,
    )  # fmt: skip


def test_the_command_keeps_the_drive_off_its_slew_limit(setup):
    """The same run with the slew limit removed is the same run: the limit never acted."""
    p, task, model, loop, _, design = setup
    plant = p.replace(l=1.2 * p.l, m1=1.5 * p.m1, b2=2.0 * p.b2)  # heavier, more friction: the feedback works
    free = ForceActuator(time_constant=loop.drive.time_constant, limit=loop.drive.limit)
    a = _run(setup, plant, wind=(0.25, 0.3))
    b = _run(setup, plant, drive=free, wind=(0.25, 0.3))
    for k in ("x", "theta", "F"):
        np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-12)
    # at every sample the command is within tau r of the drive's output: the lag's rate, largest at
    # the sample, stays within the slew limit over the whole period
    band = loop.drive.time_constant * loop.drive.slew_rate
    gap = np.abs(a["F_cmd"] - a["F"])
    assert gap.max() <= band * (1 + 1e-9)
    assert np.count_nonzero(gap > 0.999 * band) >= 5  # the band acts
    assert np.abs(a["F"]).max() <= task.force_limit * (1 + 1e-12)


def test_the_loop_design_arrives_near_the_fastest_move_and_bounds_the_residual(setup):
    """Nominal: within 1.5x the time-optimal move through the drive, residual < 0.1 deg; perturbed < 0.5 deg."""
    p, task, model, loop, fastest, design = setup
    assert design.planned_end <= 1.5 * fastest.planned_end
    res = _run(setup, p)
    arrived = arrival_time(res.t, res["x"], res["theta"], task.distance, task.x_band, task.theta_band)
    assert arrived <= 1.5 * fastest.planned_end
    after = res.t >= design.planned_end
    assert np.degrees(np.abs(res["theta"][after])).max() < 0.1
    assert np.degrees(np.abs(res["theta"])).max() <= math.degrees(PLAN_SWAY_BANDS * task.theta_band) * 1.1
    for rope, payload, wind in ((0.8, 0.5, -0.25), (1.2, 0.5, 0.25), (0.8, 1.5, 0.25), (1.2, 1.5, -0.25)):
        res = _run(setup, p.replace(l=rope * p.l, m1=payload * p.m1), wind=(wind, 0.3))
        assert np.degrees(np.abs(res["theta"][res.t >= design.planned_end])).max() < 0.5


def test_the_open_loop_fastest_move_is_its_plan(setup):
    """With a perfect loop the time-optimal commands bring the nominal crane to rest at the target."""
    p, task, model, loop, fastest, _ = setup
    span = (0.0, TS * math.ceil((fastest.planned_end + 2.0) / TS))
    res = run_loop(model, fastest.controller, span, drive=loop.drive, substeps=loop.substeps)
    after = res.t >= fastest.planned_end
    assert np.abs(res["x"][after] - task.distance).max() < 0.1 * task.x_band
    assert np.degrees(np.abs(res["theta"][after])).max() < 0.01
    assert np.abs(res["F"]).max() <= task.force_limit * (1 + 1e-9)


def test_plan_lqg_is_a_controller_of_the_loop_only():
    p = CraneParams.preset("light")
    task = task_for(p, 0.5)
    c = run_campaign(p, task, ["plan+lqg"], draws=2, engine=False, workers=1)
    assert c.runs["plan+lqg"].status == "n/a"
    assert "realistic loop" in c.runs["plan+lqg"].note
    assert campaign_controllers(None, True)[-1] == "plan+lqg"
    assert "plan+lqg" not in campaign_controllers(None, False)
    with pytest.raises(OptionError, match="controller = 'plan-lqg'.*plan\\+lqg"):
        campaign_controllers("plan-lqg")
    model = crane_model(p, "forced")
    loop = realistic_loop(p, task, drive=SpeedDrive(mass=1.0, bandwidth=20.0, force_limit=task.force_limit))
    with pytest.raises(OptionError, match="drive = .*allowed: a ForceActuator with a lag and a slew limit"):
        loop_design("plan+lqg", model, task, loop)


def test_plan_lqg_refuses_bad_input_in_one_line(setup, store):
    from gantrylab.control.plan_lqg import plan_lqg

    p, task, model, loop, _, design = setup
    ctl = design.controller
    plan = type("Plan", (), {})()
    good = dict(measurement_noise=(1e-4, 1e-4), force_noise=0.01)
    from gantrylab.studies import loop_designs as L
    from gantrylab.studies.loop_designs import drive_move

    mv = drive_move(model, task, loop.drive, TS, force_share=L.PLAN_FORCE_SHARE, slew_share=L.PLAN_SLEW_SHARE,
                    sway_limit=L.PLAN_SWAY_BANDS * task.theta_band, store=store)  # fmt: skip
    assert mv.T == design.planned_end  # the design's own plan, read from the store
    Q = np.ones(5)
    cases = [
        (dict(plan=plan), r"plan = .*allowed: a DriveMove"),
        (dict(Q="abc"), r"Q = .* is invalid; allowed: 5 finite weights >= 0"),
        (dict(measurement_noise=0.1), r"measurement_noise = 0.1; allowed: \(angle, position\) std > 0"),
        (dict(force_noise=0.0), r"force_noise = 0.0"),
        (dict(drive=object()), r"drive = .*allowed: a drive's linear model"),
    ]
    for change, message in cases:
        kw = {"plan": mv, "drive": loop.drive, "Q": Q, **good, **change}
        with pytest.raises(OptionError, match=message) as info:
            plan_lqg(model, kw.pop("plan"), kw.pop("drive"), kw.pop("Q"), 1.0, **kw)
        assert "\n" not in str(info.value)
    assert ctl.K.shape == (5,) and np.all(np.abs(np.linalg.eigvals(ctl.Ad - np.outer(ctl.Bd, ctl.K))) < 1)
