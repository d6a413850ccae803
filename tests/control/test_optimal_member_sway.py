"""The time-optimal move of family members with a sway bound, verified on the nonlinear model between the nodes."""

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
