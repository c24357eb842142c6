"""The Gymnasium forms of the reaching task (jailer/env/gym.py, registered by bench/gym.py)."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
import torch
from conftest import ROOT, SUITES

import bench  # noqa: F401 - registers jailer_bench/Reach-v0
from bench.gym import ENV_ID, make_reach_vector_env
from bench.suite import SuiteError, load_suite
from jailer.env import ReachingEnv
from jailer.robots import get_robot

POSITION_SUITES = [p for p in SUITES if load_suite(p)[0].pose is None]


def _make(name: str, **kwargs):
    return gymnasium.make(ENV_ID, suite=str(ROOT / "suites" / f"{name}.yaml"), **kwargs)


@pytest.mark.parametrize("name", ["jaco_reach", "jaco_obstacles", "baxter_box"])
def test_gymnasium_env_checker_passes_without_warnings(name):
    from gymnasium.utils.env_checker import check_env

    env = _make(name)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped)
        assert [str(w.message) for w in caught] == []
    finally:
        env.close()


@pytest.mark.parametrize("path", POSITION_SUITES, ids=[p.stem for p in POSITION_SUITES])
def test_every_position_suite_resets_and_steps_inside_its_spaces(path):
    suite, _ = load_suite(path)
    env = gymnasium.make(ENV_ID, suite=str(path), region=1)
    try:
        width = 3 + 2 * len(get_robot(suite.robot).joints) + sum(get_robot(suite.robot).continuous)
        assert env.observation_space.shape[0] >= width
        assert env.action_space.low.min() == -1.0 and env.action_space.high.max() == 1.0
        obs, _ = env.reset(seed=1)
        assert obs in env.observation_space
        rng = np.random.default_rng(0)
        for _ in range(150):   # full-speed commands push the arm hardest against its bounds
            obs, reward, terminated, truncated, _ = env.step(np.sign(rng.uniform(-1, 1, env.action_space.shape)))
            assert obs in env.observation_space and np.isfinite(reward)
            if terminated or truncated:
                obs, _ = env.reset()
    finally:
        env.close()


@pytest.mark.parametrize("name", ["jaco_reach", "jaco_obstacles"])
def test_vector_form_gives_the_rsl_rl_vecenvs_observations_and_rewards(name):
    """Same suite, seed and actions: the Gymnasium vector form and the rsl-rl VecEnv agree step for
    step, through time-outs, resets to home, IK starts and obstacle redraws."""
    suite, _ = load_suite(ROOT / "suites" / f"{name}.yaml")
    overrides = {"rollout_s": 0.5, "workers": 1}
    vector = make_reach_vector_env(suite, num_envs=6, seed=7, **overrides)
    cfg = suite.env.model_copy(update={**overrides, "num_robots": 6})
    reference = ReachingEnv(get_robot(suite.robot), cfg, suite.reward, suite.regions[-1], seed=7,
                            obstacles=suite.obstacles,
                            obstacle_region=suite.obstacle_region if suite.obstacles else None)
    try:
        obs, _ = vector.reset(seed=7)
        expected = reference.get_observations()["policy"].numpy()
        np.testing.assert_array_equal(obs, expected)
        rng = np.random.default_rng(3)
        ended = 0
        for _ in range(240):
            action = rng.uniform(-1.5, 1.5, (6, reference.num_actions)).astype(np.float32)
            obs, reward, terminated, truncated, _ = vector.step(action)
            ref_obs, ref_reward, ref_done, ref_extras = reference.step(torch.as_tensor(action))
            np.testing.assert_array_equal(obs, ref_obs["policy"].numpy())
            np.testing.assert_array_equal(reward.astype(np.float32), ref_reward.numpy())
            np.testing.assert_array_equal(terminated | truncated, ref_done.numpy().astype(bool))
            np.testing.assert_array_equal(truncated, ref_extras["time_outs"].numpy().astype(bool))
            ended += int((terminated | truncated).sum())
        assert ended >= 6 * 4
    finally:
        vector.close()
        reference.close()


def test_vector_final_obs_is_the_ended_rollouts_last_observation():
    suite, _ = load_suite(ROOT / "suites" / "jaco_reach.yaml")
    vector = make_reach_vector_env(suite, num_envs=3, rollout_s=0.2, workers=1, start_home_share=0.0,
                                   start_random_share=0.0)
    seen = []
    vector.env.add_listener(seen.append)
    try:
        vector.reset(seed=0)
        for _ in range(20):
            obs, _, _, truncated, infos = vector.step(np.zeros((3, 6), dtype=np.float32))
        assert truncated.all() and infos["_final_obs"].all()
        last = seen[-1]
        for i in range(3):
            np.testing.assert_allclose(infos["final_obs"][i][:3], last.goal[i] - last.end_effector[i], atol=1e-6)
            assert not np.allclose(obs[i][:3], infos["final_obs"][i][:3])   # the next goal's δx
            np.testing.assert_array_equal(obs[i][3:], infos["final_obs"][i][3:])   # the arm carries on
        assert isinstance(infos["final_info"][0]["is_success"], bool)
    finally:
        vector.close()


def test_single_arm_chains_goals_and_reset_with_a_seed_repeats_the_rollout():
    env = _make("jaco_reach", rollout_s=0.3, start_home_share=0.0, start_random_share=0.0)
    try:
        first, _ = env.reset(seed=11)
        actions = np.random.default_rng(0).uniform(-1, 1, (30, 6)).astype(np.float32)
        trace = []
        for a in actions:
            obs, reward, terminated, truncated, info = env.step(a)
            trace.append((obs, reward))
        assert truncated and not terminated and "is_success" in info
        chained, _ = env.reset()
        np.testing.assert_array_equal(chained[3:], obs[3:])    # same arm state, where it stands
        assert not np.allclose(chained[:3], obs[:3])           # a new goal
        again, _ = env.reset(seed=11)
        np.testing.assert_array_equal(again, first)
        for a, (obs, reward) in zip(actions, trace):
            o, r, *_ = env.step(a)
            np.testing.assert_array_equal(o, obs)
            assert r == reward
    finally:
        env.close()


def test_terminated_on_the_reset_to_home_rule_and_the_arm_restarts_at_home():
    env = _make("jaco_reach")
    inner = env.unwrapped.env
    try:
        env.reset(seed=0)
        inner.goal[0] = inner.state.end_effector[0] + np.array([0.0, 0.0, 0.9])
        inner.initial_error[0] = 0.0
        _, _, terminated, truncated, _ = env.step(np.zeros(6, dtype=np.float32))
        assert terminated and not truncated
        np.testing.assert_allclose(inner.state.q[0], get_robot("jaco").home, atol=1e-9)
    finally:
        env.close()


def test_reset_with_a_seed_is_deterministic_under_sensor_noise():
    env = _make("jaco_reach_deployment")
    try:
        runs = []
        for _ in range(2):
            obs, _ = env.reset(seed=5)
            runs.append([obs] + [env.step(np.full(6, 0.3, dtype=np.float32))[0] for _ in range(20)])
        np.testing.assert_array_equal(np.array(runs[0]), np.array(runs[1]))
    finally:
        env.close()


def test_suite_problems_are_one_line_suite_errors():
    with pytest.raises(SuiteError, match="region must be from 1 to 4"):
        _make("jaco_reach", region=5)
    with pytest.raises(SuiteError, match="position suites"):
        _make("jaco_pose")
