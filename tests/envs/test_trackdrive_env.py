"""``conesim/Trackdrive-v0``: the env contract and its FS reward terms."""

from __future__ import annotations

import pickle

import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env

import conesim.envs  # noqa: F401  (registers the envs)


def test_trackdrive_env_contract_and_terms() -> None:
    env = gymnasium.make("conesim/Trackdrive-v0", residual=True)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    total = 0.0
    for _ in range(40):  # 2 s on pure pursuit (zero residual)
        obs, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        total += reward
        assert not terminated and not truncated
    terms = info["reward_terms"]
    assert {"progress", "cone_hit", "off_course", "lateral_error", "steer_rate"} <= set(terms)
    assert terms["off_course"] == 0.0 and info["cones_hit"] == 0
    # from rest at <= 2.5 m/s^2: at most 0.5 * 2.5 * 2^2 = 5 m in 2 s
    assert 3.0 < info["progress_m"] <= 5.0 and total > 0.0
    # a pickled env replays its episode and goes on identically
    twin = pickle.loads(pickle.dumps(env.unwrapped))
    a = env.unwrapped.step(np.zeros(2, dtype=np.float32))
    b = twin.step(np.zeros(2, dtype=np.float32))
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1]
    env.close()
    twin.close()
