"""The reaching VecEnv: rsl-rl contract, reward formula, rollouts without resets, reset to home."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import SUITES, jaco_one_sphere_per_link
from tensordict import TensorDict

from jailer.env import (
    EnvConfig,
    ReachingEnv,
    RewardConfig,
    RewardInputs,
    evaluate_rewards,
    goal_distance,
    observation_size,
    reward_terms,
    total_reward,
)
from jailer.sim import SimState
from jailer.workspaces import PartialTorus

REGION = PartialTorus(major_radius=0.45, minor_radius=0.15, angle_deg=90, center=(0, 0, 0.2755))


@pytest.fixture
def env(jaco):
    environment = ReachingEnv(jaco, EnvConfig(num_robots=4, workers=0, rollout_s=0.2), RewardConfig(), REGION, seed=0)
    yield environment
    environment.close()


def test_vecenv_contract(env, jaco):
    obs = env.get_observations()
    assert isinstance(obs, TensorDict)
    assert obs["policy"].shape == (4, observation_size(jaco)) == (4, 18)
    assert obs["policy"].dtype == torch.float32
    for _ in range(30):
        obs, reward, done, extras = env.step(torch.randn(4, 6))
        assert reward.shape == (4,) and reward.dtype == torch.float32
        assert done.shape == (4,)
        assert extras["time_outs"].shape == (4,)
        assert torch.isfinite(obs["policy"]).all() and torch.isfinite(reward).all()
    assert env.num_actions == 6 and env.max_episode_length == 20


def test_observation_is_delta_x_angles_and_velocities(env, jaco):
    obs = env.get_observations()["policy"].numpy()
    q = env.state.q
    np.testing.assert_allclose(obs[:, :3], env.goal - env.state.end_effector, atol=1e-6)
    cont = np.asarray(jaco.continuous)
    np.testing.assert_allclose(obs[:, 3:6], q[:, ~cont], atol=1e-6)
    np.testing.assert_allclose(obs[:, 6:9], np.sin(q[:, cont]), atol=1e-6)
    np.testing.assert_allclose(obs[:, 9:12], np.cos(q[:, cont]), atol=1e-6)
    np.testing.assert_allclose(obs[:, 12:], env.state.q_dot, atol=1e-6)


def _hand_terms(cfg, robot, delta_x, q_dot, q_ddot, action, q=None, previous_action=None):
    """The reward terms of hand-made states: the goal at δx from an end effector at the origin."""
    n = len(delta_x)
    q = np.zeros_like(q_dot) if q is None else q
    previous_action = np.zeros_like(action) if previous_action is None else previous_action
    state = SimState(q, q_dot, np.zeros((n, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)))
    distance = goal_distance()(delta_x, None, state)
    return evaluate_rewards(reward_terms(cfg, robot), RewardInputs(state, distance, q_ddot, action, previous_action))


def test_reward_equals_the_formula_on_hand_computed_states(jaco):
    cfg = RewardConfig(lambda_err=20, lambda_eff=0.005, precision_weight=1.0, lambda_precision=1000,
                       distance_weight=0.2, velocity_weight=0.01, action_excess_weight=0.1)
    delta_x = np.array([[0.03, 0.04, 0.0], [0.0, 0.0, 0.0]])      # ‖δx‖ = 5 cm and 0
    q_dot = np.array([[0.1] * 6, [0.0] * 6])
    q_ddot = np.array([[3.0, 4.0, 0, 0, 0, 0], [0.0] * 6])           # ‖q̈‖ = 5
    action = np.array([[1.5, -2.0, 0, 0, 0, 0], [0.5] * 6])           # excess 0.5 and 1.0
    terms = _hand_terms(cfg, jaco, delta_x, q_dot, q_ddot, action)
    expected_0 = (
        np.exp(-20 * 0.0025) - 0.005 * 5 + np.exp(-1000 * 0.0025) - 0.2 * 0.05 - 0.01 * 0.06 - 0.1 * (0.25 + 1.0)
    )
    assert total_reward(terms)[0] == pytest.approx(expected_0, rel=1e-12)
    assert total_reward(terms)[1] == pytest.approx(2.0, rel=1e-12)
    paper = _hand_terms(RewardConfig(), jaco, delta_x, q_dot, q_ddot, action)
    assert total_reward(paper)[0] == pytest.approx(np.exp(-20 * 0.0025) - 0.005 * 5, rel=1e-12)


def test_reward_of_a_step_uses_the_simulated_acceleration(env, jaco):
    env.step(torch.zeros(4, 6))
    before = env.state
    action = torch.full((4, 6), 0.5)
    _, reward, _, _ = env.step(action)
    q_ddot = (env.state.q_dot - before.q_dot) / 0.01
    delta_x = env.goal - env.state.end_effector
    expected = np.exp(-20 * np.sum(delta_x**2, axis=-1)) - 0.005 * np.linalg.norm(q_ddot, axis=-1)
    np.testing.assert_allclose(reward.numpy(), expected, rtol=1e-5, atol=1e-6)


def test_rollouts_end_with_a_new_goal_and_no_reset(env):
    goals = env.goal.copy()
    for _ in range(env.max_episode_length - 1):
        _, _, done, extras = env.step(torch.full((4, 6), 0.2))
        assert not done.any()
    q_before = env.state.q.copy()
    _, _, done, extras = env.step(torch.full((4, 6), 0.2))
    assert done.all() and extras["time_outs"].bool().all()
    assert not np.allclose(env.goal, goals)
    assert np.all(np.abs(env.state.q - q_before) < 0.05), "a time-out must not move the robot home"
    ended = env.drain_ended()
    assert len(ended.error) == 4 and ended.resets == 0 and ended.pose_error is None
    assert len(env.drain_ended().error) == 0
    assert (env.episode_length_buf == 0).all()


def test_reset_to_home_when_the_error_exceeds_the_reset_distance(env, jaco):
    for _ in range(5):
        env.step(torch.full((4, 6), 0.5))
    env.goal[2] = env.state.end_effector[2] + np.array([0.9, 0.0, 0.0])
    _, _, done, extras = env.step(torch.zeros(4, 6))
    assert done.tolist() == [0, 0, 1, 0]
    assert extras["time_outs"].tolist() == [0, 0, 0, 0]
    np.testing.assert_allclose(env.state.q[2], jaco.home, atol=1e-9)
    assert not np.allclose(env.state.q[0], jaco.home, atol=1e-3)
    assert REGION.contains(env.goal).all()
    ended = env.drain_ended()
    assert ended.resets == 1 and ended.error[0] > 0.8


def test_a_reset_that_is_a_time_out_is_bootstrapped_and_still_goes_home(jaco):
    """``reset_is_time_out``: the same reset to home, but ended as a time-out (rsl-rl bootstraps
    it), not as a termination with zero return."""
    environment = ReachingEnv(jaco, EnvConfig(num_robots=4, workers=0, rollout_s=0.2, reset_is_time_out=True),
                              RewardConfig(), REGION, seed=0)
    try:
        environment.step(torch.full((4, 6), 0.5))
        environment.goal[2] = environment.state.end_effector[2] + np.array([0.9, 0.0, 0.0])
        result = environment.step_arrays(np.zeros((4, 6)))
        assert result.terminated.tolist() == [False] * 4
        assert result.truncated.tolist() == [False, False, True, False]
        np.testing.assert_allclose(environment.state.q[2], jaco.home, atol=1e-9)
        assert environment.drain_ended().resets == 1
    finally:
        environment.close()


def test_a_goal_that_starts_far_away_does_not_reset(env, jaco):
    """Only a distance that grows beyond 0.8 m resets: a new goal 1 m away is a rollout to do."""
    env.goal[1] = env.state.end_effector[1] + np.array([0.0, 1.0, 0.0])
    env.initial_error[1] = 1.0
    _, _, done, _ = env.step(torch.zeros(4, 6))
    assert not done[1]
    env.goal[1] = env.state.end_effector[1] + np.array([0.0, 1.06, 0.0])
    _, _, done, _ = env.step(torch.zeros(4, 6))
    assert done[1] and env.drain_ended().resets == 1
    np.testing.assert_allclose(env.state.q[1], jaco.home, atol=1e-9)


def test_goals_come_from_the_current_region(env):
    bigger = PartialTorus(major_radius=0.45, minor_radius=0.3, angle_deg=180, center=(0, 0, 0.2755))
    env.set_region(bigger)
    for _ in range(3 * env.max_episode_length):
        env.step(torch.zeros(4, 6))
    assert bigger.contains(env.goal).all()
    assert not REGION.contains(env.goal).all()


def test_same_seed_same_rollout(jaco):
    def run():
        e = ReachingEnv(jaco, EnvConfig(num_robots=3, workers=0, rollout_s=0.1), RewardConfig(), REGION, seed=5)
        g = torch.Generator().manual_seed(1)
        rewards = [e.step(torch.randn(3, 6, generator=g))[1] for _ in range(25)]
        e.close()
        return torch.stack(rewards), e.goal

    (r1, g1), (r2, g2) = run(), run()
    assert torch.equal(r1, r2)
    np.testing.assert_array_equal(g1, g2)


def test_listeners_see_every_step_before_the_reset(env, jaco):
    seen = []
    env.add_listener(seen.append)
    for _ in range(3):
        env.step(torch.full((4, 6), 0.3))
    env.goal[0] = env.state.end_effector[0] + np.array([0.9, 0.0, 0.0])
    env.initial_error[0] = 0.0
    env.step(torch.full((4, 6), 2.0))
    env.remove_listener(seen.append)
    env.step(torch.zeros(4, 6))
    assert [t.step for t in seen] == [1, 2, 3, 4]
    last = seen[-1]
    assert last.reset.tolist() == [True, False, False, False]
    assert not np.allclose(last.q[0], jaco.home), "the transition holds the simulated state, not the reset one"
    np.testing.assert_allclose(last.q_dot_desired, np.tile(jaco.velocity_limits, (4, 1)))
    assert last.rollout.tolist() == [0, 0, 0, 0] and env.rollout.tolist() == [1, 0, 0, 0]
    np.testing.assert_allclose(last.reward, sum(last.reward_terms.values()))


def test_obstacle_env_observes_d_i_and_pays_the_obstacle_penalty():
    """One sphere per link (several per link: tests/test_obstacles.py)."""
    from jailer.obstacles import ObstacleConfig, link_obstacle_vectors, observed_vectors, obstacle_penalty

    jaco = jaco_one_sphere_per_link()
    cfg = ObstacleConfig()
    workspace = PartialTorus(major_radius=0.45, minor_radius=0.30, angle_deg=180, center=(0, 0, 0.2755))
    env = ReachingEnv(jaco, EnvConfig(num_robots=4, workers=0, rollout_s=0.1), RewardConfig(), REGION, seed=0,
                      obstacles=cfg, obstacle_region=workspace)
    try:
        radii = np.array([s.radius for s in jaco.link_spheres])
        obs = env.get_observations()["policy"].numpy()
        assert obs.shape == (4, observation_size(jaco, with_obstacles=True)) == (4, 36)
        d, gap = link_obstacle_vectors(env.state.link_spheres, radii, env.scene.centers, cfg.radius, env.scene.active)
        np.testing.assert_allclose(obs[:, 18:], observed_vectors(d, gap, cfg.observe_clip).reshape(4, -1), atol=1e-6)
        assert (gap > cfg.clearance - 1e-9).all()  # placed clear of the arm as it stood
        first = env.scene.centers.copy()
        changed = False
        for _ in range(12):
            _, _, done, _ = env.step(torch.zeros(4, 6))
            d, gap = link_obstacle_vectors(env.state.link_spheres, radii, env.scene.centers, cfg.radius,
                                           env.scene.active)
            if not done.any():
                expected = -cfg.lambda_obs * obstacle_penalty(gap, cfg.d_max).sum(axis=-1)
                np.testing.assert_allclose(env.last_terms["obstacle"], expected)
            changed |= not np.allclose(env.scene.centers, first)
        assert changed  # new obstacles with every new rollout (10 steps each)
        assert 1 <= env.scene.active.sum(axis=1).min() and env.scene.active.sum(axis=1).max() <= 3
    finally:
        env.close()


@pytest.mark.parametrize("path", SUITES, ids=[p.stem for p in SUITES])
def test_every_shipped_suite_steps(path):
    """Each suite's robot, first region, reward, obstacles and pose goals build an environment that
    steps (a pose suite as a pose environment: goal orientations and the δp inputs)."""
    from bench.suite import load_suite
    from jailer.robots import get_robot

    suite, _ = load_suite(path)
    robot = get_robot(suite.robot)
    cfg = suite.env.model_copy(update={"num_robots": 2, "workers": 0})
    env = ReachingEnv(robot, cfg, suite.reward, suite.regions[0], seed=suite.seed, obstacles=suite.obstacles,
                      obstacle_region=suite.obstacle_region if suite.obstacles is not None else None,
                      pose=suite.pose)
    try:
        assert suite.regions[0].contains(env.goal).all()
        names = [term.name for term in env.observation_terms]
        assert ("delta_p" in names) == (suite.pose is not None)
        assert suite.pose is not None or path.stem != "jaco_pose"
        if suite.pose is not None:
            np.testing.assert_allclose(np.linalg.norm(env.goal_orientation, axis=-1), 1.0)
        for _ in range(10):
            obs, reward, _, _ = env.step(torch.zeros(2, robot.num_joints))
        assert obs["policy"].shape == (2, observation_size(robot, suite.obstacles, suite.pose))
        assert torch.isfinite(obs["policy"]).all() and torch.isfinite(reward).all()
    finally:
        env.close()


def test_joint_limit_and_posture_terms_equal_their_formulas(jaco):
    from jailer.env.terms import joint_limit_proximity, posture_deviation

    lower, upper = np.asarray(jaco.joint_lower), np.asarray(jaco.joint_upper)
    q = np.array(jaco.home, dtype=float)[None].repeat(3, axis=0)
    q[0, 2] = lower[2]                 # joint 3 at its lower limit: 1
    q[1, 2] = upper[2] - 0.05          # 0.05 rad inside the upper limit, margin 0.2: 0.75
    q[2, 0] = 40.0                     # a wound continuous joint: never near a limit
    proximity = joint_limit_proximity(q, lower, upper, 0.2)
    assert proximity[0, 2] == pytest.approx(1.0) and proximity[1, 2] == pytest.approx(0.75)
    assert proximity[2].sum() == 0.0 and proximity[:, [0, 3, 5]].sum() == 0.0
    deviation = posture_deviation(q, np.asarray(jaco.home), ~np.asarray(jaco.continuous))
    assert deviation[2].sum() == 0.0 and deviation[0, 2] == pytest.approx(jaco.home[2] - lower[2])
    cfg = RewardConfig(joint_limit_weight=0.5, posture_weight=0.1)
    zeros = np.zeros((3, 6))
    terms = _hand_terms(cfg, jaco, np.zeros((3, 3)), zeros, zeros, zeros, q)
    np.testing.assert_allclose(terms["joint_limit"], -0.5 * proximity.sum(axis=-1))
    np.testing.assert_allclose(terms["posture"], -0.1 * deviation.sum(axis=-1))
    assert "joint_limit" not in _hand_terms(RewardConfig(), jaco, np.zeros((3, 3)), zeros, zeros, zeros, q)


def test_action_rate_term_penalises_the_change_of_the_commanded_action(jaco):
    """−w‖clip(a_t) − a_{t−1}‖²: a command alternating sign at the goal pays, a steady one does not."""
    zeros = np.zeros((3, 6))
    action = np.array([[0.5] * 6, [0.5] * 6, [3.0, 0, 0, 0, 0, 0]])
    previous = np.array([[0.5] * 6, [-0.5] * 6, [0.0] * 6])
    terms = _hand_terms(RewardConfig(action_rate_weight=0.1), jaco, np.zeros((3, 3)), zeros, zeros, action,
                        previous_action=previous)
    np.testing.assert_allclose(terms["action_rate"], [0.0, -0.1 * 6.0, -0.1 * 1.0])   # the 3.0 is clipped to 1
    assert "action_rate" not in _hand_terms(RewardConfig(), jaco, np.zeros((3, 3)), zeros, zeros, action)


def test_action_rate_sees_the_previous_command_and_zero_after_a_start_at_rest(jaco):
    env = ReachingEnv(jaco, EnvConfig(num_robots=4, workers=0, rollout_s=0.03, start_home_share=1.0),
                      RewardConfig(action_rate_weight=1.0), REGION, seed=3)
    try:
        env.step(torch.full((4, 6), 0.4))
        env.step(torch.full((4, 6), -0.4))
        np.testing.assert_allclose(env.last_terms["action_rate"], -6 * 0.8**2, rtol=1e-6)
        _, _, done, _ = env.step(torch.full((4, 6), -0.4))      # the rollout's third step: all restart at home
        assert done.all()
        np.testing.assert_allclose(env.last_terms["action_rate"], 0.0, atol=1e-12)
        env.step(torch.full((4, 6), 0.3))
        np.testing.assert_allclose(env.last_terms["action_rate"], -6 * 0.3**2, rtol=1e-6)
    finally:
        env.close()


def test_branch_starts_are_ik_solutions_on_other_branches_than_the_home_seeded_ones(jaco):
    """start_branch_share = 1: every ended rollout restarts at rest at an IK solution (end effector in
    the region) found from random angles. Home-seeded IK puts 1.5 % of R4 starts on the Jaco's rare
    branches (joint 3 beyond 5 rad or joint 2 below 2 rad), from which the policy fails most; these
    starts put about 58 % there (measured on 200 R4 points)."""
    env = ReachingEnv(jaco, EnvConfig(num_robots=48, workers=0, rollout_s=0.05, start_branch_share=1.0),
                      RewardConfig(), REGION, seed=1)
    try:
        for _ in range(5):
            env.step(torch.zeros(env.num_envs, 6))
        q = env.state.q
        assert env.starts_branch == 48 and np.allclose(env.state.q_dot, 0.0)
        assert REGION.contains(env.state.end_effector).all()
        rare = (q[:, 2] > 5.0) | (q[:, 1] < 2.0)
        assert rare.mean() > 0.25, rare.mean()
        # the curriculum counts the first rollouts (from home), not those from the branch starts
        assert not env.drain_ended().rare_start.any()
        for _ in range(5):
            env.step(torch.zeros(env.num_envs, 6))
        assert env.drain_ended().rare_start.all()
    finally:
        env.close()


def test_replay_starts_restart_failed_rollouts_from_their_start_posture_and_goal(jaco):
    """start_replay_share: an arm that holds still ends every rollout more than replay_error (1 mm)
    from its goal, so every rollout is kept; a replayed rollout starts at rest at a
    kept start posture with that rollout's goal, does not count in the curriculum's window and is
    not kept again when it fails. With nothing failed (replay_error 10 m) the replay share chains."""
    cfg = EnvConfig(num_robots=16, workers=0, rollout_s=0.05, start_random_share=0.5, start_replay_share=0.5,
                    replay_error=0.001)
    env = ReachingEnv(jaco, cfg, RewardConfig(), REGION, seed=3)
    quiet = ReachingEnv(jaco, cfg.model_copy(update={"replay_error": 10.0}), RewardConfig(), REGION, seed=3)
    try:
        zero = torch.zeros(16, 6)
        kept = env.failed_starts
        replayed_before = np.zeros(16, dtype=bool)
        starts_ik = set()
        for rollout in range(4):
            added = kept.added
            for _ in range(5):
                env.step(zero)
            assert kept.added == added + 16 - replayed_before.sum()    # replays that failed are not kept
            if rollout == 0:
                np.testing.assert_allclose(kept.q[:16], np.tile(jaco.home, (16, 1)))   # the first starts
            replayed = env.replayed.copy()
            assert env.drain_ended().rare_start.sum() == replayed_before.sum()
            for i in np.flatnonzero(replayed):
                slots = np.flatnonzero(np.all(np.isclose(kept.q[:kept.size], env.state.q[i]), axis=1))
                assert any(np.allclose(kept.goal[s], env.goal[i]) for s in slots)
                if not np.allclose(env.state.q[i], jaco.home):
                    starts_ik.add(tuple(np.round(env.state.q[i], 6)))
            np.testing.assert_allclose(env.state.q_dot, 0.0)
            np.testing.assert_allclose(env.start_q, env.state.q)
            replayed_before = replayed
        assert 0 < env.starts_replay < 64 and starts_ik                 # IK starts replayed too
        for _ in range(20):
            quiet.step(zero)
        assert quiet.failed_starts.size == 0 and quiet.starts_replay == 0
    finally:
        env.close()
        quiet.close()


def test_far_goals_are_the_farthest_of_uniform_candidates(jaco):
    """goal_far_share 1: every goal drawn after a rollout ends lies in the region and is the farthest
    of four uniform ones from the hand, so the hand-to-goal distances of those rollouts stochastically
    dominate the uniform ones' (the first goals, drawn before any rollout ended, stay uniform)."""
    cfg = EnvConfig(num_robots=64, workers=0, rollout_s=0.05)
    uniform = ReachingEnv(jaco, cfg, RewardConfig(), REGION, seed=5)
    far = ReachingEnv(jaco, cfg.model_copy(update={"goal_far_share": 1.0}), RewardConfig(), REGION, seed=5)
    try:
        np.testing.assert_array_equal(far.goal, uniform.goal)
        zero = torch.zeros(64, 6)
        distances = {"uniform": [], "far": []}
        for _ in range(4):
            for _ in range(5):
                uniform.step(zero)
                far.step(zero)
            assert REGION.contains(far.goal).all()
            for name, env in (("uniform", uniform), ("far", far)):
                distances[name].append(np.linalg.norm(env.goal - env.state.end_effector, axis=-1))
        d_uniform, d_far = (np.concatenate(distances[name]) for name in ("uniform", "far"))
        # the farthest of four uniform draws: its median is the uniform distances' 0.5 ** 0.25 = 84th percentile
        assert np.median(d_far) > np.quantile(d_uniform, 0.7), (np.median(d_far), np.quantile(d_uniform, [0.5, 0.7]))
    finally:
        uniform.close()
        far.close()


def test_branch_share_counts_towards_the_start_shares():
    with pytest.raises(ValueError, match="start_branch_share"):
        EnvConfig(start_random_share=0.6, start_branch_share=0.5)


def test_rollouts_start_at_home_or_at_ik_solutions_in_the_region(jaco):
    """start_home_share = 1 puts every arm back at home when its rollout ends; start_random_share = 1
    puts it at rest at a joint configuration whose end effector lies in the current region."""
    home = ReachingEnv(jaco, EnvConfig(num_robots=4, workers=0, rollout_s=0.05, start_home_share=1.0),
                       RewardConfig(), REGION, seed=0)
    random = ReachingEnv(jaco, EnvConfig(num_robots=4, workers=0, rollout_s=0.05, start_random_share=1.0),
                         RewardConfig(), REGION, seed=0)
    joint = ReachingEnv(jaco, EnvConfig(num_robots=64, workers=0, rollout_s=0.05, start_joint_share=1.0),
                        RewardConfig(), REGION, seed=0)
    try:
        for env in (home, random, joint):
            for _ in range(4):
                env.step(torch.ones(env.num_envs, 6) * 0.5)
            assert env.episode_length_buf.tolist() == [4] * env.num_envs
            env.step(torch.ones(env.num_envs, 6) * 0.5)       # the rollout ends: new starts
            assert np.allclose(env.state.q_dot, 0.0)
        np.testing.assert_allclose(home.state.q, np.tile(jaco.home, (4, 1)))
        assert home.starts_home == 4 and random.starts_random == 4
        assert REGION.contains(random.state.end_effector).all()
        lower, upper = np.asarray(jaco.joint_lower), np.asarray(jaco.joint_upper)
        assert ((random.state.q >= lower - 1e-9) & (random.state.q <= upper + 1e-9)).all()
        assert not np.allclose(random.state.q, np.tile(jaco.home, (4, 1)))
        # and the rollout's distance is measured from the new start
        np.testing.assert_allclose(random.initial_error, np.linalg.norm(random.goal - random.state.end_effector, axis=-1))
        # joint-space starts: within the limits, spread over them (some within 0.3 rad of a limit)
        q = joint.state.q
        bounded = ~np.asarray(jaco.continuous)
        assert joint.starts_joint == 64 and ((q >= lower - 1e-9) & (q <= upper + 1e-9)).all()
        near = np.minimum(q - lower, upper - q)[:, bounded] < 0.3
        assert near.any(axis=1).mean() > 0.2
        assert (np.abs(q[:, ~bounded] - np.asarray(jaco.home)[~bounded]) <= np.pi + 1e-9).all()
        # the curriculum does not count rollouts from such starts: the first rollouts (from the
        # initial home pose) count, the next ones (from uniform joint angles) do not
        assert not joint.drain_ended().rare_start.any()
        for _ in range(5):
            joint.step(torch.zeros(64, 6))
        ended = joint.drain_ended()
        assert len(ended.error) == len(ended.rare_start) == 64 and ended.rare_start.all()
    finally:
        home.close()
        random.close()
        joint.close()
