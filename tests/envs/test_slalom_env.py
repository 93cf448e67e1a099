"""conesim/Slalom-v0: the env contract (checkers, seeding, pickling, vector envs) and a
scripted pure-pursuit driver that completes slalom_10 through it."""

from __future__ import annotations

import math
import pickle
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import conesim.envs  # noqa: F401  (registers conesim/Slalom-v0)
from conesim.envs.slalom import SlalomEnv

ENV_ID = "conesim/Slalom-v0"
N_OBS = 4 + 2 * 10 + 4 * 4  # speed, steer, cte, heading; 10 path points; 4 cones x 4


def _rollout(env: gymnasium.Env, seed: int, n_steps: int, action_seed: int = 0) -> list:
    """(obs, reward, terminated, reward_terms) of a rollout with seeded random actions."""
    rng = np.random.default_rng(action_seed)
    obs, _ = env.reset(seed=seed)
    out = [(obs, 0.0, False, {})]
    for _ in range(n_steps):
        a = rng.uniform(-0.3, 0.3, 2).astype(np.float32)
        a[1] += 0.3  # about 4.9 m/s: (0.3 + 1) / 2 * 7.5
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, info["reward_terms"]))
        if term or trunc:
            break
    return out


def _same(a: list, b: list) -> bool:
    return len(a) == len(b) and all(
        np.array_equal(x[0], y[0]) and x[1:] == y[1:] for x, y in zip(a, b, strict=True)
    )


def test_registered_with_string_entry_point_and_time_limit() -> None:
    spec = gymnasium.spec(ENV_ID)
    assert spec.entry_point == "conesim.envs.slalom:SlalomEnv"
    assert spec.max_episode_steps == 800  # 40 s at 20 Hz
    env = gymnasium.make(ENV_ID, scenario="slalom_2")
    assert env.spec.max_episode_steps == 800
    # 20 Hz control: render_fps = 1 / (25 ticks * 2 ms) = 20.
    assert env.metadata["render_fps"] == 20
    assert env.unwrapped.scenario.name == "slalom_2"
    env.close()


def test_spaces_are_finite_float32() -> None:
    env = SlalomEnv(scenario="slalom_2")
    assert env.action_space.dtype == np.float32
    assert (env.action_space.low == -1).all() and (env.action_space.high == 1).all()
    assert env.observation_space.dtype == np.float32
    assert env.observation_space.shape == (N_OBS,)
    assert np.isfinite(env.observation_space.low).all()
    assert np.isfinite(env.observation_space.high).all()


def test_gymnasium_check_env_without_warnings() -> None:
    # Made through gymnasium.make so that the checker has a spec and also tests the
    # rgb_array render mode. Allowlist: none needed, any warning fails.
    env = gymnasium.make(ENV_ID, scenario="slalom_2", render_height_px=60, render_width_px=80)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env.unwrapped)
    env.close()


def test_stable_baselines3_check_env_without_warnings() -> None:
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = SlalomEnv(scenario="slalom_2")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # Allowlist: none needed. (SB3 would warn about a non-[-1, 1] action Box, an
        # infinite observation bound or non-float rewards: none of these apply.)
        sb3_checker.check_env(env, warn=True)


def test_same_seed_same_rollout_and_other_seed_differs() -> None:
    a = _rollout(SlalomEnv(scenario="slalom_2"), seed=7, n_steps=60)
    b = _rollout(SlalomEnv(scenario="slalom_2"), seed=7, n_steps=60)
    c = _rollout(SlalomEnv(scenario="slalom_2"), seed=8, n_steps=60)
    assert _same(a, b)
    # Another seed draws other jitter (slalom_2: lateral_jitter_m = 0.2), so the mapped
    # cones, hence the observations, differ.
    assert not _same(a, c)


def test_reset_draws_a_new_course_each_time() -> None:
    env = SlalomEnv(scenario="slalom_2")
    env.reset(seed=1)
    first = env.unwrapped._ep.loop.referee.initial_cones_xyz_m.copy()
    env.reset()
    second = env.unwrapped._ep.loop.referee.initial_cones_xyz_m
    assert (abs(first - second) > 1e-6).any()


def test_loop_seed_option_matches_conesim_run() -> None:
    env = SlalomEnv(scenario="slalom_2")
    _, info = env.reset(options={"loop_seed": 3})
    assert info["loop_seed"] == 3
    assert env._ep.loop.seed == 3


def test_pickle_round_trip_restores_the_episode() -> None:
    env = SlalomEnv(scenario="slalom_2")
    _rollout(env, seed=5, n_steps=20)
    clone = pickle.loads(pickle.dumps(env))
    # The clone replayed the 20 actions: the next steps are identical, bit for bit,
    # and so is the next reset (the np_random state came along).
    for a in ([0.1, 0.3], [-0.2, 0.3], [0.0, 0.5]):
        x = env.step(np.array(a, dtype=np.float32))
        y = clone.step(np.array(a, dtype=np.float32))
        assert np.array_equal(x[0], y[0]) and x[1:4] == y[1:4]
    assert np.array_equal(env.reset()[0], clone.reset()[0])
    # A fresh env (never reset) round-trips to one that resets like the original.
    fresh = pickle.loads(pickle.dumps(SlalomEnv(scenario="slalom_2", n_cones=2)))
    assert fresh.n_cones == 2
    assert np.array_equal(fresh.reset(seed=4)[0], SlalomEnv("slalom_2", n_cones=2).reset(seed=4)[0])


def test_observations_are_fresh_arrays() -> None:
    env = SlalomEnv(scenario="slalom_2")
    o0, _ = env.reset(seed=0)
    o1 = env.step(np.zeros(2, dtype=np.float32))[0]
    assert not np.shares_memory(o0, o1)


def test_observation_matches_the_controller_geometry() -> None:
    env = SlalomEnv(scenario="slalom_2")
    env.reset(seed=2)
    for _ in range(40):
        obs = env.step(np.array([0.1, 0.0], dtype=np.float32))[0]
    loop = env._ep.loop
    pose = loop.sense()
    # Same definitions as pure pursuit's (+ = path left of the car; tangent - yaw).
    assert obs[2] == pytest.approx(
        loop.autonomy.controller.cross_track_error_m(pose, loop.autonomy.path), abs=1e-5
    )
    assert obs[3] == pytest.approx(
        loop.autonomy.controller.heading_error_rad(pose, loop.autonomy.path), abs=1e-5
    )
    assert obs[0] == pytest.approx(loop.world.vehicle_speed_mps(), abs=1e-5)
    # Consecutive path points are path_spacing_m = 2 m apart along the path, so at most
    # 2 m apart in a straight line, and close to 2 m on a gentle slalom.
    pts = obs[4:24].reshape(10, 2)
    gaps = np.hypot(*np.diff(pts, axis=0).T)
    assert (gaps <= 2.0 + 1e-4).all() and (gaps > 1.8).all()
    # The nearest cone row is a real, mapped cone with an assigned side.
    cone0 = obs[24:28]
    assert cone0[3] == 1.0 and cone0[2] in (-1.0, 1.0)


def test_straight_ahead_hits_the_first_cone_and_terminates() -> None:
    # Zero action: steering 0 and (0 + 1) / 2 * 1.5 * 3 m/s = 2.25 m/s straight ahead.
    # slalom_2's first cone is at x = 15 m, |y| <= 0.2 m: inside the car's half width
    # 0.81 m, so the car hits it after about 15 - 2.58 (front overhang) = 12.4 m.
    env = SlalomEnv(scenario="slalom_2")
    env.reset(seed=0)
    for _ in range(400):
        obs, r, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
        assert set(info["reward_terms"]) == {
            "progress",
            "cone_hit",
            "wrong_side",
            "lateral_error",
            "steer_rate",
        }
        assert r == pytest.approx(sum(info["reward_terms"].values()))
        assert isinstance(r, float) and isinstance(term, bool) and trunc is False
        if term:
            break
    assert term and info["end_reason"] == "cone_hit"
    assert info["reward_terms"]["cone_hit"] == -10.0
    assert info["metrics"]["cones_hit"] >= 1
    assert 11.0 < info["progress_m"] < 14.0


def test_residual_zero_action_is_pure_pursuit_and_completes_slalom_10() -> None:
    env = gymnasium.make(ENV_ID, scenario="slalom_10", residual=True)
    obs, info = env.reset(seed=0)
    total, steps = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
        total += r
        steps += 1
        if term or trunc:
            break
    assert term and info["end_reason"] == "course_complete", info
    m = info["metrics"]
    assert m["success"] and m["cones_hit"] == 0 and m["cones_passed"] == 10, m
    # About 111 m of path (15 m run-in, 9 x 9 m, 15 m run-out) at <= 5 m/s: >= 22 s.
    assert 440 < steps < 800
    assert info["progress_m"] > 100.0
    assert total > 90.0


def _pure_pursuit_from_observation(obs: np.ndarray) -> np.ndarray:
    """Pure pursuit on the observation alone: the path point 4 m ahead (k = 1) as the
    goal, steer = atan(2 L sin(alpha) / Ld) with L = 2.1 m, at 5 m/s."""
    x, y = float(obs[6]), float(obs[7])
    ld = math.hypot(x, y)
    steer = math.atan(2.0 * 2.1 * (y / ld) / ld) if ld > 1e-6 else 0.0
    # Speed action: 5 m/s of max_speed_mps = 1.5 * 5 = 7.5 -> 2 * 5 / 7.5 - 1 = 1/3.
    return np.array([np.clip(steer / 0.5, -1, 1), 1.0 / 3.0], dtype=np.float32)


def test_scripted_pure_pursuit_on_observations_completes_slalom_10() -> None:
    env = gymnasium.make(ENV_ID, scenario="slalom_10")
    obs, _ = env.reset(seed=1)
    while True:
        obs, r, term, trunc, info = env.step(_pure_pursuit_from_observation(obs))
        if term or trunc:
            break
    assert info["end_reason"] == "course_complete", info
    assert info["cones_passed"] == 10 and info["cones_hit"] == 0 and info["wrong_side"] == 0
    assert info["metrics"]["success"], info["metrics"]


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_env_of_two(mode: str) -> None:
    envs = gymnasium.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, scenario="slalom_2")
    try:
        obs, info = envs.reset(seed=[0, 1])
        assert obs.shape == (2, N_OBS) and obs.dtype == np.float32
        # Different seeds: different jitter, different nearest cones.
        assert not np.array_equal(obs[0], obs[1])
        for _ in range(5):
            obs, r, term, trunc, info = envs.step(np.zeros((2, 2), dtype=np.float32))
        assert r.shape == (2,) and obs.shape == (2, N_OBS)
        assert np.allclose(info["t_s"], 0.25)  # 5 steps of 25 ticks of 2 ms
    finally:
        envs.close()


def test_render_is_lazy_and_does_not_change_the_dynamics() -> None:
    plain = SlalomEnv(scenario="slalom_2")
    shown = SlalomEnv(
        scenario="slalom_2", render_mode="rgb_array", render_height_px=48, render_width_px=64
    )
    a = _rollout(plain, seed=3, n_steps=5)
    assert shown._renderer is None
    shown.reset(seed=3)
    assert shown._renderer is None  # reset() and step() never make a renderer
    frames = [shown.render()]
    rng = np.random.default_rng(0)
    b = [(a[0][0], 0.0, False, {})]
    for _ in range(5):
        x = rng.uniform(-0.3, 0.3, 2).astype(np.float32)
        x[1] += 0.3
        obs, r, term, _, info = shown.step(x)
        b.append((obs, r, term, info["reward_terms"]))
        frames.append(shown.render())
    assert _same(a, b)
    assert frames[0].shape == (48, 64, 3) and frames[0].dtype == np.uint8
    assert frames[0].std() > 1.0  # not a blank image
    assert plain.render() is None
    shown.close()


def test_bad_override_is_rejected() -> None:
    with pytest.raises(ValueError, match="perception"):
        SlalomEnv(scenario="slalom_2", perception="no_such_thing")
    with pytest.raises(ValueError, match="render_mode"):
        SlalomEnv(scenario="slalom_2", render_mode="human")
