import math

import numpy as np
import pytest

from gantrylab import OptionError, initial_condition_on_level, level_x, potential_surface
from gantrylab.model import paper as paper_data


def test_level_zero_exact_value(free_model, paper):
    x = level_x(free_model, 0.0, 0.0)
    exact = math.sqrt(2 * paper.g * paper.l * (paper.m1 + paper.m2 / 2) / paper.K)
    assert x == pytest.approx(exact, rel=1e-15)
    assert free_model.potential_energy(free_model.state(x=x)) == pytest.approx(0.0, abs=1e-15)
    # the paper's 0.0624 is this value truncated, not rounded (rounded: 0.0625)
    assert paper_data.printed_match(x, paper_data.INITIAL_X) == "truncated"


@pytest.mark.parametrize("level,theta", [(0.0, 0.5), (0.1, -1.0), (0.2, 3.0)])
def test_points_on_levels(free_model, level, theta):
    z = initial_condition_on_level(free_model, level, theta)
    assert z[1] == 0 and z[3] == 0 and z[2] > 0
    assert free_model.potential_energy(z) == pytest.approx(level, abs=1e-14)
    zn = initial_condition_on_level(free_model, level, theta, branch="negative")
    assert zn[2] == pytest.approx(-z[2])


def test_level_errors(free_model, forced_model):
    with pytest.raises(OptionError, match=r"level = -0.5 J is below U\(theta=0, x=0\) = -0.195142 J"):
        level_x(free_model, -0.5)
    with pytest.raises(OptionError, match="needs the spring"):
        level_x(forced_model, 0.0)
    with pytest.raises(OptionError, match="branch = 'up' is unknown"):
        level_x(free_model, 0.0, branch="up")


def test_surface(free_model):
    s = potential_surface(free_model)
    assert s.U.shape == (201, 241)
    assert s.theta[0] == -math.pi and s.x[-1] == 0.1
    assert s.minimum == pytest.approx(
        -free_model.params.g * free_model.params.l * (free_model.params.m1 + free_model.params.m2 / 2), rel=1e-12
    )
    # the level-0 contour is closed: U > 0 on the whole boundary of the grid
    border = np.concatenate([s.U[0], s.U[-1], s.U[:, 0], s.U[:, -1]])
    assert border.min() > 0
    with pytest.raises(OptionError, match="x_range"):
        potential_surface(free_model, x_range=(0.1, -0.1))


def test_level_at_its_boundary(free_model):
    u0 = float(free_model.potential_energy(free_model.state(theta=-0.2)))
    assert abs(level_x(free_model, u0, -0.2)) < 1e-6
