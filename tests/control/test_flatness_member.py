"""Flatness feed-forward for the point-mass members, verified on the nonlinear model; the others refused."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gantrylab.control.flatness_member import flat_refusal, member_flatness
from gantrylab.control.optimal_member import member_limits
from gantrylab.control.task import X_BAND_FRACTION, Task
from gantrylab.errors import OptionError
from gantrylab.model.family import parse_description
from gantrylab.model.family.linear import equilibrium
from gantrylab.model.family.numeric import member_model
from gantrylab.model.family.presets import member_preset
from gantrylab.sim.loop import run_loop
from gantrylab.sim.member import Profile, simulate_member

#: The most sway a move may leave after T [rad].
RESIDUAL = math.radians(0.05)
#: The sample period of the loop the feed-forward runs in [s].
TS = 0.01

DRUM = {
    "crane": {"type": "planar", "moving": ["trolley", "hoist"], "g": 9.81, "name": "drum-planar"},
    "trolley": {"mass": 2.0, "friction": 1.0},
    "rope": {"length": 0.8, "min": 0.3, "max": 1.2},
    "hoist": {"input": "torque", "drum_radius": 0.05, "drum_inertia": 2e-4, "friction": 2.0},
    "hook": {"mass": 0.1},
    "payload": {"type": "point", "mass": 1.0},
}


def _task(distance: float, **limits) -> Task:
    return Task(distance=distance, x_band=X_BAND_FRACTION * distance, theta_band=RESIDUAL, **limits)


@pytest.fixture(scope="module")
def moves():
    """inteco-3dcrane on both axes while lifting 0.5 m -> 0.3 m; a drum-hoisted planar crane lowering 0.8 -> 1.0 m."""
    inteco = member_model(member_preset("inteco-3dcrane"))
    task = _task(0.5, force_limit=20.0)
    drum = member_model(parse_description(DRUM))
    cases = {
        "inteco": (inteco, task, dict(target={"x": 0.4, "y": 0.3}, task=task, rope=0.3, limits={"F_h": (4.0, 16.0)})),
        "drum": (drum, _task(0.6, force_limit=member_limits(drum)["F_x"][1]), dict(target={"x": 0.6}, rope=1.0)),
    }
    return {k: (m, t, kw, member_flatness(m, **kw)) for k, (m, t, kw) in cases.items()}


def _after(run, ctl, model) -> tuple[dict, float]:
    after = run.t >= ctl.move_time
    miss = {c: float(np.max(np.abs(run[c][after] - v))) for c, v in ctl.target.items()}
    return miss, max(float(np.max(np.abs(run[a][after]))) for a in model.desc.sway_names)


@pytest.mark.parametrize("name", ["inteco", "drum"])
def test_the_feed_forward_is_the_nonlinear_models_own_motion(moves, name):
    """Continuous, on the model with friction: the state follows the reference to round-off, to rest at the target."""
    model, task, _, ctl = moves[name]
    assert ctl.sway_residual < 1e-12 * model.desc.suspended_mass() * model.desc.values["g"]
    T = ctl.move_time
    sol = solve_ivp(lambda t, z: model.rhs(t, z, ctl.output(t, z, ())), (0.0, T), model.state(),
                    method="DOP853", rtol=1e-9, atol=1e-11, dense_output=True)  # fmt: skip
    assert sol.success
    t = np.linspace(0.0, T, 801)
    z_ref, _ = ctl.reference(t)
    scale = np.maximum(np.max(np.abs(z_ref), axis=1, keepdims=True), 1e-3)
    assert np.max(np.abs(sol.sol(t) - z_ref) / scale) < 1e-7
    assert np.allclose(sol.y[:, -1], ctl.reference(T)[0], rtol=0.0, atol=1e-7)
    # the reference ends at rest at the target: the travel positions and the rope's length
    z_end = ctl.reference(T)[0]
    for c, v in ctl.target.items():
        assert z_end[model.state_names.index(c)] == pytest.approx(v, abs=1e-12)
    assert np.max(np.abs(z_end[model.n :])) < 1e-9


@pytest.mark.parametrize("name", ["inteco", "drum"])
def test_sampled_in_the_member_loop_it_arrives_within_the_band_without_sway(moves, name):
    """run_loop at 10 ms with the inputs held: arrival within the task's band, residual sway < 0.05 degrees."""
    model, task, options, ctl = moves[name]
    sampled = member_flatness(model, duration=ctl.move_time, Ts=TS, **options)
    n = math.ceil((ctl.move_time + 3.0) / TS)
    run = run_loop(model, sampled, (0.0, n * TS), inputs0=dict(zip(model.input_names, equilibrium(model)[1])))
    miss, residual = _after(run, ctl, model)
    assert max(miss.values()) <= task.x_band, miss
    assert residual < RESIDUAL


def test_its_schedule_runs_in_simulate_member(moves):
    model, task, _, ctl = moves["drum"]
    inputs = {k: Profile(*v) for k, v in ctl.schedule(TS).items()}
    run = simulate_member(model, ctl.move_time + 3.0, inputs=inputs, dt=0.01)
    miss, residual = _after(run, ctl, model)
    assert max(miss.values()) <= task.x_band, miss
    assert residual < RESIDUAL
    assert run["tension_rope"].min() > 0.0


@pytest.mark.parametrize("name", ["inteco", "drum"])
def test_the_duration_is_the_shortest_within_the_limits(moves, name):
    model, task, options, ctl = moves[name]
    assert 1.0 - 1e-5 <= ctl.peak <= 1.0
    shorter = member_flatness(model, duration=0.98 * ctl.move_time, **options)
    assert shorter.peak > 1.0
    limits = member_limits(model, options.get("task")) | dict(options.get("limits", {}))
    _, u = ctl.reference(np.linspace(0.0, ctl.move_time, 401))
    for j, nm in enumerate(model.input_names):
        lo, hi = limits[nm]
        assert lo <= u[j].min() and u[j].max() <= hi, nm
    # the inputs hold the rests at both ends: the model's own holding inputs
    assert np.allclose(ctl.reference(0.0)[1], equilibrium(model)[1], atol=1e-9)
    assert np.allclose(ctl.hold, equilibrium(model)[1], atol=1e-9)  # a hoist carries the same weight at any length


def _desc(**changes):
    table = {k: dict(v) for k, v in DRUM.items()}
    for path, value in changes.items():
        sect, _, key = path.partition(".")
        if value is None:
            table[sect].pop(key, None)
            if not table[sect]:
                del table[sect]
        else:
            table.setdefault(sect, {})[key] = value
    return parse_description(table)


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("ip02-pendulum", r"ip02-pendulum carries a rigid payload \(payload.type = 'rigid', inertia 0.00788 kg"),
        ("two-load", r"two-load is a double pendulum \(a hook of 100 kg and a payload on its rigging\)"),
    ],
)  # fmt: skip
def test_a_preset_whose_load_is_not_a_flat_output_is_refused_with_the_reason(name, message):
    assert re.search(message, flat_refusal(member_preset(name)))


def test_member_flatness_refuses_with_the_reason():
    damped = member_model(_desc(**{"rope.friction": 0.01}))
    with pytest.raises(OptionError, match=r"drum-planar has a viscous torque on the rope's swing"):
        member_flatness(damped, {"x": 0.6})


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"crane.moving": ["trolley"], "hoist.input": None, "hoist.drum_radius": None, "hoist.drum_inertia": None,
          "hoist.friction": None, "rope.min": None, "rope.max": None},
         r"drum-planar has a fixed rope \(crane.moving has no 'hoist'\): .*allowed: a member with a moving hoist"),
        ({"rope.friction": 0.01},
         r"drum-planar has a viscous torque on the rope's swing \(rope.friction = 0.01 N\*m\*s/rad\).*allowed: "
         r"rope.friction = 0"),
        ({"payload.type": "rigid", "payload.inertia": 0.01, "payload.offset": 0.05}, "carries a rigid payload"),
    ],
)  # fmt: skip
def test_a_description_whose_load_is_not_a_flat_output_is_refused_with_the_reason(changes, message):
    reason = flat_refusal(_desc(**changes))
    assert reason is not None and re.search(message, reason), reason


def test_the_refusals_spare_the_point_loads():
    assert flat_refusal(_desc()) is None
    assert flat_refusal(member_preset("inteco-3dcrane")) is None
    # a swing damper is no reason without friction in the model
    assert flat_refusal(_desc(**{"rope.friction": 0.01}), friction=False) is None
    table = member_preset("inteco-3dcrane").as_table()
    table["crane"]["moving"] = ["trolley", "hoist"]
    del table["bridge"]
    assert re.search(
        r"has its bridge locked .*allowed: every travel axis moving", flat_refusal(parse_description(table))
    )
    with pytest.raises(OptionError, match="crane = 'paper' is invalid; allowed: a member of the crane family"):
        flat_refusal("paper")


def test_the_point_loads_sway_rows_say_only_where_the_load_accelerates(moves):
    for name in ("inteco", "drum"):
        inverse = moves[name][3].inverse
        assert inverse.structure_error() < 1e-12
        # the flat output is the load's position: below the rope's top by the rope's length at the rest
        z = moves[name][0].state()
        assert inverse.position(z[: inverse.model.n])[-1] == pytest.approx(-moves[name][0].desc.values["l"], rel=1e-14)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"duration": 0.0}, r"duration = 0.0 is out of range; allowed: a finite number in \(0, 1e6\) \[s\] or None"),
        ({"smoothness": 2}, "smoothness = 2 is invalid; allowed: an integer 3 <= r <= 8"),
        ({"Ts": -0.01}, r"Ts = -0.01 is out of range; allowed: a finite number > 0 \[s\] or None"),
        ({"rope": 2.0}, r"rope = 2.0 is .*allowed: .*\[rope.min, rope.max\] = \[0.3, 1.2\]"),
        ({"target": {"x": 0.0}}, "make no move; allowed: a target away from the start or a new rope length"),
        ({"target": {"y": 0.3}}, "target: 'y' is unknown here; allowed: x"),
        ({"task": "fast"}, "task = 'fast' is invalid; allowed: a gantrylab.control.task.Task or None"),
    ],
)
def test_bad_options_name_the_field_the_value_and_the_range(moves, options, message):
    model = moves["drum"][0]
    with pytest.raises(OptionError, match=message):
        member_flatness(model, **({"target": {"x": 0.6}} | options))


def test_not_a_member():
    with pytest.raises(OptionError, match="model = 'inteco' is invalid; allowed: a MemberModel"):
        member_flatness("inteco", {"x": 1.0})
