"""The vectorised environment: N cranes in one compiled call behave as N single environments, autoreset included."""

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import gantrylab.gym  # noqa: E402, F401  (registers the ids)
from gantrylab.errors import OptionError  # noqa: E402
from gantrylab.gym import CraneEnv, CraneVectorEnv  # noqa: E402

#: More than one block of lanes (16), the last one partly filled.
N = 19


def test_the_vector_env_equals_n_single_envs_bit_for_bit_through_autoresets():
    opts = {"distance": (0.2, 0.5), "rope": (0.3, 0.7), "time_limit": 0.1}
    venv = CraneVectorEnv(N, "hoisting", **opts)
    rng = np.random.default_rng(0)
    steps = 12  # two episodes of 5 steps, each followed by its reset step
    actions = rng.uniform(-1, 1, (steps, N, 2))
    obs, _ = venv.reset(seed=40)
    V = [(obs, None, None, None)]
    for a in actions:
        o, r, te, tr, _ = venv.step(a)
        V.append((o, r, te, tr))
    singles = [CraneEnv("hoisting", **opts) for _ in range(2)]
    for i in range(N):
        env = singles[i % 2]
        o, _ = env.reset(seed=40 + i)
        assert np.array_equal(o, V[0][0][i])
        done = False
        for k, a in enumerate(actions):
            vo, vr, vte, vtr = V[k + 1]
            if done:  # NEXT_STEP autoreset: this step reset the sub-env
                o, _ = env.reset()
                assert np.array_equal(o, vo[i]) and vr[i] == 0.0 and not vte[i] and not vtr[i]
                done = False
                continue
            o, r, te, tr, _ = env.step(a[i])
            assert np.array_equal(o, vo[i]) and r == vr[i] and te == vte[i] and tr == vtr[i]
            done = te or tr
    assert V[5][3].all() and not V[6][3].any()  # every sub-env truncated at 0.1 s, then reset


def test_make_vec_builds_it_from_the_registered_id_with_its_spaces():
    envs = gym.make_vec("gantrylab/PaperCrane-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, CraneVectorEnv)
    assert envs.observation_space.shape == (3, 4) and envs.action_space.shape == (3, 1)
    obs, _ = envs.reset(seed=1)
    assert obs.shape == (3, 4) and obs.dtype == np.float64
    with pytest.raises(OptionError, match=r"actions have shape \(3,\); allowed: \(3, 1\)"):
        envs.step(np.zeros(3))
