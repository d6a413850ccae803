"""The Gymnasium environments: Gymnasium's checker, seeding, exactness against simulate, the task's rules."""

import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import gantrylab.gym  # noqa: E402  (registers the ids)
from gantrylab import CraneParams, crane_model, simulate  # noqa: E402
from gantrylab.control.base import PiecewiseConstantForce  # noqa: E402
from gantrylab.errors import OptionError  # noqa: E402
from gantrylab.gym import CraneEnv  # noqa: E402
from gantrylab.gym.cranes import hoisting_crane  # noqa: E402
from gantrylab.model.family.numeric import member_model  # noqa: E402
from gantrylab.sim.member import Profile, simulate_member  # noqa: E402
from gantrylab.sim.sensors import Sensor, Sensors  # noqa: E402


@pytest.fixture(scope="module")
def paper_env():
    return CraneEnv("paper", distance=(0.25, 0.5))


@pytest.fixture(scope="module")
def hoist_env():
    return CraneEnv("hoisting", distance=(0.2, 0.5), rope=(0.3, 0.7))


def episode(env, seed, steps, actions_seed=7):
    rng = np.random.default_rng(actions_seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


@pytest.mark.parametrize("env_id", sorted(gantrylab.gym.REGISTERED))
def test_gymnasiums_checker_passes_for_every_registered_id(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*Box observation space (minimum|maximum) value is")
        check_env(env.unwrapped, skip_render_check=False)
    assert env.unwrapped.observation_space.shape == (len(env.unwrapped.state_names),)


def test_two_resets_with_one_seed_give_the_same_episode_bit_for_bit(paper_env):
    a_obs, a_rew = episode(paper_env, 123, 60)
    b_obs, b_rew = episode(paper_env, 123, 60)
    assert np.array_equal(a_obs, b_obs) and np.array_equal(a_rew, b_rew)
    c_obs, _ = episode(paper_env, 124, 60)
    assert not np.array_equal(a_obs[0], c_obs[0])  # another seed, another target


def test_the_paper_crane_follows_simulate_with_the_same_held_force_to_1e9():
    env = CraneEnv("paper", distance=0.5, time_limit=4.0)
    rng = np.random.default_rng(3)
    acts = rng.uniform(-1, 1, (60, 1))
    env.reset(seed=0)
    Z = [env.crane_state()]
    for a in acts:
        env.step(a)
        Z.append(env.crane_state())
    Ts = env.config.period
    force = env.plant.holding[0] + env.config.action_scale[0] * acts[:, 0]
    times = Ts * np.arange(len(acts) + 1)
    model = crane_model(CraneParams.preset("paper"), "forced")
    res = simulate(model, (0.0, times[-1]), model.state(), controller=PiecewiseConstantForce(times[1:-1], force),
                   t_eval=times)  # fmt: skip
    ref = np.array([res[s] for s in env.state_names]).T
    assert np.max(np.abs(np.array(Z) - ref)) < 1e-9
    assert np.max(np.abs(ref[:, env.state_names.index("theta")])) > 1e-3  # the load did swing


def member_run_and_reference(env, model, seed, steps, actions_seed):
    """The crane's states over ``steps`` seeded random actions, and simulate_member's with the same held inputs."""
    acts = np.random.default_rng(actions_seed).uniform(-1, 1, (steps, env.action_space.shape[0]))
    env.reset(seed=seed)
    Z = [env.crane_state()]
    for a in acts:
        env.step(a)
        Z.append(env.crane_state())
    F = env.plant.holding + env.config.action_scale * acts
    times = env.config.period * np.arange(steps + 1)
    profiles = {u: Profile(tuple(times[:-1]), tuple(F[:, k])) for k, u in enumerate(env.input_names)}
    start = dict(zip(env.state_names, Z[0], strict=True))
    res = simulate_member(model, times[-1], [start[s] for s in model.state_names], profiles, t_eval=times)
    return np.array(Z), np.array([res[s] for s in env.state_names]).T


def test_the_hoisting_crane_follows_simulate_member_with_the_same_held_inputs_to_1e9(hoist_env):
    Z, ref = member_run_and_reference(hoist_env, member_model(hoisting_crane()), seed=0, steps=150, actions_seed=4)
    assert np.max(np.abs(Z - ref)) < 1e-9
    assert np.ptp(ref[:, hoist_env.state_names.index("l")]) > 1e-3  # the hoist moved


def test_the_spaces_and_the_observation_relative_to_the_target(hoist_env):
    assert hoist_env.state_names == ("x", "l", "theta", "x_dot", "l_dot", "theta_dot")
    assert hoist_env.input_names == ("F_x", "F_h")
    assert hoist_env.action_space.shape == (2,) and hoist_env.action_space.dtype == np.float32
    assert hoist_env.observation_space.dtype == np.float64
    obs, info = hoist_env.reset(seed=5, options={"target": {"x": 0.3, "l": 0.4}})
    assert np.array_equal(obs, hoist_env.crane_state() - info["target"])
    assert obs[0] == -0.3 and obs[1] == pytest.approx(0.1)


def test_zero_action_holds_the_load_and_truncates_at_the_time_limit():
    env = CraneEnv("hoisting", distance=0.3, time_limit=0.2)
    env.reset(seed=0)
    z0 = env.crane_state()
    flags = [env.step(np.zeros(2))[2:4] for _ in range(10)]
    assert flags[:-1] == [(False, False)] * 9 and flags[-1] == (False, True)
    assert np.max(np.abs(env.crane_state() - z0)) < 1e-12  # the holding force holds the load at rest


def test_reaching_the_target_at_rest_terminates_with_no_loss():
    env = CraneEnv("paper", distance=0.5)
    env.reset(seed=0, options={"target": {"x": 0.0}})
    _, reward, terminated, truncated, info = env.step(np.zeros(1))
    assert terminated and not truncated and info["arrived"] and not info["failed"]
    assert reward == 0.0


def test_leaving_the_rail_terminates_with_the_failure_penalty():
    env = CraneEnv("paper", distance=0.01, time_limit=30.0)
    env.reset(seed=0, options={"target": {"x": 0.01}})
    for _ in range(3000):
        _, reward, terminated, truncated, info = env.step(np.ones(1))
        if terminated:
            break
    assert terminated and info["failed"] and not truncated
    assert reward == -30.0 and abs(env.crane_state()[env.state_names.index("x")]) > 0.02


def test_the_default_reward_is_the_written_cost():
    env = CraneEnv("paper", distance=(0.25, 0.5), effort_weight=0.1, sway_weight=2.0)
    obs, _ = env.reset(seed=2)
    obs, reward, *_ = env.step(np.array([0.5]))
    le, D = env.plant.pendulum_length, 0.5
    th, x = obs[env.state_names.index("theta")], obs[env.state_names.index("x")]
    cost = x**2 / D**2 + 2.0 * le**2 * th**2 / D**2 + 0.1 * 0.25
    assert reward == pytest.approx(-0.02 * cost, rel=1e-12)


def test_a_reward_of_ones_own_replaces_the_default():
    seen = []

    def reward(obs, action, arrived, failed):
        seen.append((obs.shape, action.shape, arrived.shape))
        return -np.abs(obs).sum(axis=1) - action[:, 0]

    env = CraneEnv("paper", distance=0.5, reward=reward)
    env.reset(seed=1)
    obs, r, *_ = env.step(np.array([2.0]))  # clipped to 1
    assert r == pytest.approx(-np.abs(obs).sum() - 1.0, rel=1e-15)
    assert seen == [((1, 4), (1, 1), (1,))]
    with pytest.raises(OptionError, match="reward is a int; allowed: None"):
        CraneEnv("paper", distance=0.5, reward=3)


def test_sensors_delay_and_quantise_the_observation_and_their_noise_follows_the_seed():
    sensors = Sensors({"x": Sensor(counts=1e3, delay=2), "theta": Sensor(noise=1e-3)}, seed=0)
    env = CraneEnv("paper", distance=0.5, sensors=sensors)
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=9, options={"target": {"x": 0.5}})
        rows = [obs]
        for _ in range(5):
            rows.append(env.step(np.ones(1))[0])
        runs.append(np.array(rows))
    assert np.array_equal(runs[0], runs[1])
    ix, ith = env.state_names.index("x"), env.state_names.index("theta")
    assert np.all(runs[0][:3, ix] == -0.5)  # two samples late: the reading at rest
    assert np.allclose((runs[0][:, ix] + 0.5) * 1e3, np.round((runs[0][:, ix] + 0.5) * 1e3), atol=1e-9)
    assert np.std(runs[0][:, ith]) > 1e-4  # noise on a load that has hardly moved


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"distance": 0.0}, r"distance low = 0.0 is invalid; allowed: a finite number in \(0, 1000\] \[m\]"),
        ({"distance": 0.5, "period": -1.0}, "period = -1.0 is invalid; allowed: a finite number > 0"),
        ({"distance": 0.5, "rope": 0.4}, "rope: this crane does not hoist; allowed: None"),
        ({"distance": 0.5, "drives": {"F_y": None}}, "drives: 'F_y' is not an input; allowed: F"),
    ],
)
def test_bad_options_name_the_field_and_the_allowed_range(kwargs, message):
    with pytest.raises(OptionError, match=message):
        CraneEnv("paper", **kwargs)


def test_a_speed_drive_takes_speed_commands_that_the_cart_follows():
    from gantrylab.sim.drives import SpeedDrive

    drive = SpeedDrive(mass=1.0, bandwidth=20.0, damping=0.7)
    env = CraneEnv("paper", distance=0.5, drives={"F": drive}, action_scale=[0.2])
    env.reset(seed=0, options={"target": {"x": 0.5}})
    for _ in range(100):
        env.step(np.array([0.5]))
    assert env.crane_state()[env.state_names.index("x_dot")] == pytest.approx(0.1, rel=1e-3)
    with pytest.raises(OptionError, match="action_scale of F is missing"):
        CraneEnv("paper", distance=0.5, drives={"F": drive})


def test_the_3d_crane_follows_simulate_member_with_the_same_held_inputs_to_1e9():
    from gantrylab.model.family.presets import member_preset

    env = CraneEnv("inteco-3dcrane", distance=(0.2, 0.5), rope=(0.3, 0.7))
    Z, ref = member_run_and_reference(
        env, member_model(member_preset("inteco-3dcrane")), seed=1, steps=100, actions_seed=5
    )
    assert np.max(np.abs(Z - ref)) < 1e-9
    for moved in ("x", "y", "l"):  # every axis and the hoist moved (the hoist's friction keeps l within a mm)
        assert np.ptp(ref[:, env.state_names.index(moved)]) > 1e-4, moved
