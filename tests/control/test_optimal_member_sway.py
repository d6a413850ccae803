"""The time-optimal move of family members with a sway or an acceleration bound, verified on the nonlinear model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gantrylab.control.optimal_member import member_time_optimal
from gantrylab.control.task import X_BAND_FRACTION, Task
from gantrylab.errors import OptionError
from gantrylab.model.family.numeric import member_model
from gantrylab.model.family.presets import member_preset
from gantrylab.sim.member import Profile, simulate_member

#: The most sway a move may leave after T [rad].
RESIDUAL = math.radians(0.05)
#: How far the simulated angle may bulge past the bound between collocation points, relative to the bound.
BULGE = 0.02
#: Simulation samples per control interval: the angle is checked between the nodes too.
SAMPLES = 50


def _task(distance: float, **limits) -> Task:
    return Task(distance=distance, x_band=X_BAND_FRACTION * distance, theta_band=RESIDUAL, **limits)


def _simulate(model, move, tail: float):
    inputs = {name: Profile(*pair) for name, pair in move.schedule().items()}
    return simulate_member(model, move.T + tail, inputs=inputs, dt=move.h / SAMPLES)


def _peaks(run, model) -> dict[str, float]:
    return {a: float(np.max(np.abs(run[a]))) for a in model.desc.sway_names}


@pytest.fixture(scope="module")
def inteco():
    """Bridge, trolley and hoist at once (0.4 m by 0.3 m, the rope 0.5 m -> 0.3 m), free and with 1.5 degrees."""
    model = member_model(member_preset("inteco-3dcrane"))
    options = dict(task=_task(0.5, force_limit=20.0), rope=0.3, limits={"F_h": (4.0, 16.0)}, N=10)
    free = member_time_optimal(model, {"x": 0.4, "y": 0.3}, **options)
    bound = math.radians(1.5)
    bounded = member_time_optimal(model, {"x": 0.4, "y": 0.3}, sway_limit=bound, **options)
    return model, free, bounded, bound, 3.0, 0.5


@pytest.fixture(scope="module")
def two_load():
    """The double pendulum over 10 m, free and with both angles within 3 degrees."""
    model = member_model(member_preset("two-load"))
    free = member_time_optimal(model, {"x": 10.0}, N=20)
    bound = math.radians(3.0)
    bounded = member_time_optimal(model, {"x": 10.0}, N=20, sway_limit=bound)
    return model, free, bounded, bound, 30.0, 10.0


@pytest.mark.parametrize("case", ["inteco", "two_load"])
def test_the_sway_bound_holds_in_the_nonlinear_simulation(case, request):
    model, free, bounded, bound, tail, distance = request.getfixturevalue(case)
    assert bounded.solver["status"] == "Solve_Succeeded" and bounded.sway_limit == bound
    names = model.desc.sway_names
    # the bound binds: the free move swings every angle past it
    free_peaks = _peaks(_simulate(model, free, 0.0), model)
    assert min(free_peaks.values()) > 1.3 * bound, free_peaks
    # at the optimiser's nodes within the bound, in the simulation between them within the bulge
    for a in names:
        assert np.max(np.abs(bounded.states[model.state_names.index(a)])) <= bound * (1 + 1e-6), a
    run = _simulate(model, bounded, tail)
    peaks = _peaks(run, model)
    for a in names:
        assert peaks[a] <= bound * (1 + BULGE), (a, math.degrees(peaks[a]))
    assert max(peaks.values()) >= bound * (1 - BULGE)  # the move uses the bound it is given
    # still a rest-to-rest move: at the target within the task's band, the sway gone
    after = run.t >= bounded.T
    for c, v in bounded.target.items():
        assert np.max(np.abs(run[c][after] - v)) <= X_BAND_FRACTION * distance, c
    assert max(float(np.max(np.abs(run[a][after]))) for a in names) < RESIDUAL
    # the price of the bound is move time
    assert bounded.T > free.T


def test_the_acceleration_bound_holds_on_both_sides_of_every_switch(two_load):
    """The double pendulum's cart within 0.3 m/s^2, in the simulation at every sample (a switch's both sides too)."""
    model, free, _, _, tail, distance = two_load
    limit = 0.3
    move = member_time_optimal(model, {"x": distance}, N=20, accel_limit=limit)
    assert move.solver["status"] == "Solve_Succeeded" and move.accel_limit == limit

    def accelerations(mv, t_end):
        run = _simulate(model, mv, t_end)
        Z = np.array([run[k] for k in model.state_names])
        U = np.array([run[k] for k in model.input_names])
        i = model.n + model.state_names.index("x")
        return run, np.array([model.rhs(0.0, Z[:, k], U[:, k])[i] for k in range(run.t.size)])

    _, free_acc = accelerations(free, 0.0)
    assert np.max(np.abs(free_acc)) > 2 * limit  # the free move's cart accelerates well past it
    run, acc = accelerations(move, tail)
    assert np.max(np.abs(acc)) <= limit * (1 + 1e-6)
    assert np.max(np.abs(acc)) >= limit * (1 - 1e-3)  # the bound binds
    after = run.t >= move.T
    assert np.max(np.abs(run["x"][after] - distance)) <= X_BAND_FRACTION * distance
    assert max(float(np.max(np.abs(run[a][after]))) for a in model.desc.sway_names) < RESIDUAL
    assert move.T > free.T


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (0.0, r"sway_limit = 0.0 is out of range; allowed: a finite number in \(0, 1.5708\) \[rad\] or None"),
        (2.0, r"sway_limit = 2.0 is out of range; allowed: a finite number in \(0, 1.5708\) \[rad\] or None"),
        ("ten", r"sway_limit = 'ten' is invalid; allowed: a finite number in \(0, 1.5708\) \[rad\]"),
    ],
)
def test_a_bad_sway_limit_names_the_field_the_value_and_the_range(value, message):
    model = member_model(member_preset("two-load"))
    with pytest.raises(OptionError, match=message):
        member_time_optimal(model, {"x": 10.0}, sway_limit=value)


def test_a_bad_accel_limit_names_the_field_the_value_and_the_range():
    model = member_model(member_preset("two-load"))
    with pytest.raises(
        OptionError, match=r"accel_limit = -1.0 is out of range; allowed: a finite number > 0 \[m/s\^2\]"
    ):
        member_time_optimal(model, {"x": 10.0}, accel_limit=-1.0)
