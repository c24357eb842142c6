"""The orientation variant: three-point pose distance, goal orientations, the pose environment and a
pose run widened from the reaching policy."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import torch
from conftest import ROOT

from bench.cli import main
from bench.logging import StepRecord, read_steps
from bench.logging.reader import to_dataframe
from bench.logging.records import decode_step, encode_step
from jailer.env import EnvConfig, ReachingEnv, RewardConfig, observation_size
from jailer.pose import (
    PoseConfig,
    orientation_error_deg,
    pose_distance,
    pose_points,
    quaternion_from_rotation_vector,
    quaternion_multiply,
    rotate,
    sample_goal_orientations,
    three_point_delta,
)
from jailer.sim import BulletWorld, ParallelWorld
from jailer.workspaces import PartialTorus

REGION = PartialTorus(major_radius=0.45, minor_radius=0.15, angle_deg=90, center=(0, 0, 0.2755))
L = 0.1


def _random_quaternions(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def test_three_point_distance_is_zero_only_at_the_goal_pose():
    rng = np.random.default_rng(0)
    position, orientation = rng.normal(size=(200, 3)), _random_quaternions(rng, 200)
    same = pose_distance(three_point_delta(position, orientation, position, orientation, L))
    np.testing.assert_allclose(same, 0.0, atol=1e-12)
    # q and −q are the same orientation.
    np.testing.assert_allclose(pose_distance(three_point_delta(position, orientation, position, -orientation, L)), 0,
                               atol=1e-12)
    # A pure translation moves all three points by it: Σ = 3‖Δ‖.
    shift = rng.normal(size=(200, 3)) * 0.05
    np.testing.assert_allclose(pose_distance(three_point_delta(position + shift, orientation, position, orientation, L)),
                               3 * np.linalg.norm(shift, axis=-1), rtol=1e-12)
    # A pure turn by θ about the frame's own z axis moves the x and y points by 2L·sin(θ/2) each.
    theta = np.radians(rng.uniform(0.5, 170, size=200))
    turned = quaternion_multiply(orientation, quaternion_from_rotation_vector(theta[:, None] * [0.0, 0.0, 1.0]))
    np.testing.assert_allclose(pose_distance(three_point_delta(position, turned, position, orientation, L)),
                               2 * 2 * L * np.sin(theta / 2), rtol=1e-9)
    # Any other pose is strictly farther than zero, and no farther than position plus 3·2L.
    other_p, other_q = rng.normal(size=(200, 3)), _random_quaternions(rng, 200)
    d = pose_distance(three_point_delta(other_p, other_q, position, orientation, L))
    assert (d > 1e-6).all()
    assert (d <= 3 * np.linalg.norm(other_p - position, axis=-1) + 6 * L + 1e-12).all()


def test_orientation_error_is_the_turn_angle():
    rng = np.random.default_rng(1)
    base = _random_quaternions(rng, 100)
    angle = rng.uniform(0, 180, size=100)
    axis = rng.normal(size=(100, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    turned = quaternion_multiply(quaternion_from_rotation_vector(np.radians(angle)[:, None] * axis), base)
    np.testing.assert_allclose(orientation_error_deg(turned, base), angle, atol=1e-5)
    v = rng.normal(size=(100, 3))
    np.testing.assert_allclose(np.linalg.norm(rotate(turned, v), axis=-1), np.linalg.norm(v, axis=-1), rtol=1e-12)


def test_goal_orientations_face_the_goal_and_spread_up_to_the_limit():
    rng = np.random.default_rng(2)
    home_position = np.array([0.45, 0.0, 0.28])
    home = _random_quaternions(rng, 1)[0]
    goals = REGION.sample(rng, 4000)
    nominal = sample_goal_orientations(np.random.default_rng(3), goals, home_position, home, 0.0)
    azimuth = np.degrees(np.abs(np.arctan2(goals[:, 1], goals[:, 0])))
    np.testing.assert_allclose(orientation_error_deg(nominal, np.broadcast_to(home, nominal.shape)), azimuth, atol=1e-4)
    # The home hand's x axis turns with the azimuth about z: its z component is unchanged.
    x_home = rotate(home, np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(rotate(nominal, np.array([1.0, 0.0, 0.0]))[:, 2], x_home[2], atol=1e-12)
    spread = sample_goal_orientations(np.random.default_rng(3), goals, home_position, home, 20.0)
    turn = orientation_error_deg(spread, nominal)
    assert turn.max() <= 20.0 + 1e-6
    # Turn angles are uniform in [0, 20]: the mean is 10 and a quarter fall below 5.
    assert turn.mean() == pytest.approx(10.0, abs=0.3)
    assert np.mean(turn < 5.0) == pytest.approx(0.25, abs=0.03)


def test_simulated_hand_orientation_turns_with_the_base_joint(jaco):
    """Turning the Jaco's first joint (about the base z axis) by α turns the hand frame by α."""
    world = BulletWorld(jaco, 3)
    try:
        home = np.tile(np.asarray(jaco.home, dtype=float), (3, 1))
        at_home = world.reset(np.arange(3), home)
        alpha = np.array([0.0, 0.3, -1.1])
        q = home.copy()
        q[:, 0] += alpha
        turned = world.reset(np.arange(3), q)
        np.testing.assert_allclose(orientation_error_deg(turned.end_effector_orientation, at_home.end_effector_orientation),
                                   np.degrees(np.abs(alpha)), atol=1e-4)
        np.testing.assert_allclose(np.linalg.norm(turned.end_effector_orientation, axis=-1), 1.0, atol=1e-9)
    finally:
        world.close()


def test_pose_environment_observes_and_rewards_the_three_points(jaco):
    cfg = EnvConfig(num_robots=4, workers=0, rollout_s=0.1)
    env = ReachingEnv(jaco, cfg, RewardConfig(), REGION, seed=0, pose=PoseConfig(point_offset_m=L, max_angle_deg=20))
    plain = ReachingEnv(jaco, cfg, RewardConfig(), REGION, seed=0)
    try:
        obs = env.get_observations()["policy"].numpy()
        assert obs.shape == (4, observation_size(jaco, with_pose=True)) == (4, 27)
        np.testing.assert_allclose(plain.goal, env.goal)       # orientations are drawn after the same positions
        for _ in range(9):
            env.step(torch.full((4, 6), 0.2))
        goal, goal_orientation = env.goal.copy(), env.goal_orientation.copy()
        obs, _, done, _ = env.step(torch.full((4, 6), 0.2))
        assert done.all()                                                # 10 steps: every rollout ended
        state = env.state
        ended = three_point_delta(goal, goal_orientation, state.end_effector, state.end_effector_orientation, L)
        rollouts = env.drain_ended()
        errors, (position, orientation) = rollouts.error, rollouts.pose_error
        np.testing.assert_allclose(errors, pose_distance(ended) / 3, rtol=1e-12)
        np.testing.assert_allclose(position, np.linalg.norm(goal - state.end_effector, axis=-1), rtol=1e-12)
        np.testing.assert_allclose(orientation, orientation_error_deg(goal_orientation, state.end_effector_orientation))
        assert (orientation > 0).all()
        # The observation is of the new goals, drawn when the rollouts ended.
        delta = three_point_delta(env.goal, env.goal_orientation, state.end_effector, state.end_effector_orientation, L)
        np.testing.assert_allclose(obs["policy"].numpy()[:, :3], env.goal - state.end_effector, atol=1e-6)
        np.testing.assert_allclose(obs["policy"].numpy()[:, -9:], delta.reshape(4, 9), atol=1e-6)
        np.testing.assert_allclose(env.last_terms["tracking"], np.exp(-20 * pose_distance(ended) ** 2), rtol=1e-12)
    finally:
        env.close()
        plain.close()


def test_pose_suite_rejects_obstacles_and_protocol_commands(tmp_path, capsys):
    text = (ROOT / "suites" / "smoke_obstacles.yaml").read_text() + "pose: {max_angle_deg: 10}\n"
    suite = tmp_path / "bad.yaml"
    suite.write_text(text)
    assert main(["validate", str(suite)]) == 2
    err = capsys.readouterr().err
    assert "pose and obstacles cannot be combined" in err and "Traceback" not in err
    assert main(["eval", str(ROOT / "suites" / "jaco_pose.yaml"), "--controller", "osc_a"]) == 2
    assert "needs a position suite" in capsys.readouterr().err


def test_step_records_carry_orientations_exactly():
    rng = np.random.default_rng(4)
    n = 3
    record = StepRecord(
        step=5, time_s=0.05, region=1, q=rng.normal(size=(n, 6)), q_dot=rng.normal(size=(n, 6)),
        q_dot_desired=rng.normal(size=(n, 6)), end_effector=rng.normal(size=(n, 3)), goal=rng.normal(size=(n, 3)),
        reward=rng.normal(size=n), reward_terms={"tracking": rng.normal(size=n)}, done=np.zeros(n, bool),
        reset=np.zeros(n, bool), time_out=np.zeros(n, bool), rollout=np.arange(n),
        goal_orientation=_random_quaternions(rng, n), end_effector_orientation=_random_quaternions(rng, n),
    )
    back = decode_step(encode_step(record))
    np.testing.assert_array_equal(back.goal_orientation, record.goal_orientation.astype(np.float32))
    np.testing.assert_array_equal(back.end_effector_orientation, record.end_effector_orientation.astype(np.float32))
    plain = decode_step(encode_step(StepRecord(**{**record.__dict__, "goal_orientation": None,
                                                  "end_effector_orientation": None})))
    assert plain.goal_orientation is None and plain.end_effector_orientation is None
    with pytest.raises(ValueError, match="goal_orientation must have shape"):
        StepRecord(**{**record.__dict__, "goal_orientation": np.zeros((n, 3))}).validate()


@pytest.mark.slow
def test_pose_run_widens_the_reaching_policy_and_reports_orientation(tmp_path, monkeypatch):
    text = (ROOT / "suites" / "smoke.yaml").read_text().replace(
        "  max_env_steps: 1280",
        f"  max_env_steps: 640\n  init_from: {ROOT / 'results' / 'policies' / 'jaco_reach' / 'best.pt'}",
    ) + "pose: {point_offset_m: 0.1, max_angle_deg: 20}\n"
    suite = tmp_path / "smoke_pose.yaml"
    suite.write_text(text)
    out = tmp_path / "run"
    assert main(["run", str(suite), "--out", str(out)]) == 0
    start = torch.load(ROOT / "results" / "policies" / "jaco_reach" / "best.pt", weights_only=False)["actor_state_dict"]
    first = torch.load(out / "checkpoints" / "model_5.pt", weights_only=False)["actor_state_dict"]
    assert first["mlp.0.weight"].shape == (128, 27)
    assert (first["mlp.2.weight"] - start["mlp.2.weight"]).abs().max() < 0.1
    final = json.loads((out / "summary.json").read_text())["final_evaluation"]
    assert {"position_mean_error_cm", "orientation_mean_error_deg", "orientation_median_error_deg"} <= set(final)
    assert 0 < final["orientation_mean_error_deg"] < 180
    # Every logged step carries both orientations; the export and the replay show them.
    log_file = out / "logs" / "eval_final.mcap"
    log = read_steps(log_file)
    assert log.goal_orientation.shape == log.end_effector_orientation.shape == (len(log), 4, 4)
    np.testing.assert_allclose(np.linalg.norm(log.end_effector_orientation, axis=-1), 1.0, atol=1e-6)  # float32 in pybullet
    frame = to_dataframe(log_file)
    # The export computes the angle in float64 from the stored float32 quaternions (small angles).
    np.testing.assert_allclose(frame["orientation_error_deg"],
                               orientation_error_deg(log.goal_orientation.astype(np.float64),
                                                     log.end_effector_orientation.astype(np.float64)).reshape(-1))
    monkeypatch.setenv("JAILER_BENCH_CACHE", str(tmp_path / "cache"))
    from bench.replay import replay, rrd_entities

    entities = rrd_entities(replay(log_file, robot_index=0, save=tmp_path / "pose.rrd"))
    assert "Arrows3D:vectors" in entities["/robot_0/goal_frame"]
    assert "Arrows3D:vectors" in entities["/robot_0/hand_frame"]
    assert "Scalars:scalars" in entities["/plots/robot_0/orientation_error"]


def test_hand_point_jacobians_predict_the_motion_of_the_three_points(jaco):
    """J_k(q) dq equals the change of the pose points p_k = o + L R e_k for a small dq, in one world
    and split over two processes (the points are fixed in the hand's link frame, as the state's
    orientation is that frame's)."""
    one, split = BulletWorld(jaco, 3), ParallelWorld(jaco, 3, workers=2)
    try:
        rng = np.random.default_rng(3)
        q = np.asarray(jaco.home) + rng.uniform(-0.5, 0.5, (3, 6))
        before = one.reset(np.arange(3), q)
        split.reset(np.arange(3), q)
        jacobians = one.jacobians(q, hand_points=L * np.eye(3))
        assert jacobians.shape == (3, 1 + len(jaco.link_spheres) + 3, 3, 6)
        np.testing.assert_allclose(split.jacobians(q, hand_points=L * np.eye(3)), jacobians, atol=1e-9)
        dq = rng.normal(size=(3, 6)) * 1e-4
        after = one.reset(np.arange(3), q + dq)
        moved = (pose_points(after.end_effector, after.end_effector_orientation, L)
                 - pose_points(before.end_effector, before.end_effector_orientation, L))
        predicted = np.einsum("nkij,nj->nki", jacobians[:, -3:], dq)
        np.testing.assert_allclose(moved, predicted, atol=3e-7)            # float32 link states
        assert np.abs(predicted - np.einsum("nij,nj->ni", jacobians[:, 0], dq)[:, None]).max() > 1e-6  # not the origin's
    finally:
        one.close()
        split.close()


def test_the_pose_law_reaches_position_and_orientation(jaco):
    """From home, the avoidance controller's pose rows (the distillation's teacher for a pose suite)
    bring the hand to the goal position and orientation; the position rows alone leave the turn."""
    from bench.distill import teacher_actions
    from jailer.controllers.avoid import AvoidanceGains

    cfg = EnvConfig(num_robots=4, workers=0, rollout_s=30.0)
    env = ReachingEnv(jaco, cfg, RewardConfig(), REGION, seed=7, pose=PoseConfig(point_offset_m=L, max_angle_deg=20))
    try:
        env.get_observations()
        home = env.state.end_effector_orientation.copy()
        turned = orientation_error_deg(env.goal_orientation, home) > 5
        assert turned.sum() >= 3
        for _ in range(400):       # 4 s (slower near the wrist's singularity, where damping holds it back)
            env.step(torch.as_tensor(teacher_actions(env, AvoidanceGains()), dtype=torch.float32))
        state = env.state
        assert np.linalg.norm(env.goal - state.end_effector, axis=-1).max() < 1e-3
        assert orientation_error_deg(env.goal_orientation, state.end_effector_orientation).max() < 0.5
        env.pose = None                                    # the teacher's position rows only
        env.state = env.world.reset(np.arange(4), np.tile(np.asarray(jaco.home), (4, 1)))
        for _ in range(300):
            env.step(torch.as_tensor(teacher_actions(env, AvoidanceGains()), dtype=torch.float32))
        assert np.linalg.norm(env.goal - env.state.end_effector, axis=-1).max() < 1e-3
        assert (orientation_error_deg(env.goal_orientation, env.state.end_effector_orientation)[turned] > 2).all()
    finally:
        env.close()


def test_sequential_command_scores_a_pose_policy_with_its_own_seed(tmp_path, capsys):
    """``bench sequential``: the robots table's protocol with the caller's seed writes one row per goal
    whose figures are the protocol's; an obstacle suite and a policy of another width are refused
    before anything is written."""
    from bench.evaluate import sequential_evaluation
    from bench.suite import load_suite

    suite_file = ROOT / "suites" / "jaco_pose.yaml"
    policy = ROOT / "results" / "policies" / "jaco_pose" / "policy.pt"
    out = tmp_path / "eval"
    argv = ["sequential", str(suite_file), "--policy", str(policy), "--robots", "2", "--goals", "2", "--out", str(out)]
    assert main([*argv, "--seed", "5"]) == 0
    line = capsys.readouterr().out
    frame = pd.read_csv(out / "jaco_pose-sequential-seed5.csv")
    assert list(frame.columns) == ["goal", "final_error_cm", "position_error_cm", "orientation_error_deg"]
    assert len(frame) == 4
    stats = sequential_evaluation(load_suite(suite_file)[0], policy, 2, 2, seed=5)
    assert frame["position_error_cm"].median() == pytest.approx(stats["position_median_error_cm"])
    assert frame["orientation_error_deg"].mean() == pytest.approx(stats["orientation_mean_error_deg"])
    assert frame["final_error_cm"].mean() == pytest.approx(stats["mean_error_cm"])
    assert f"median {frame['position_error_cm'].median():.2f} cm" in line and "within 1 cm and 5°" in line

    assert main([*argv, "--seed", "6"]) == 0
    other = pd.read_csv(out / "jaco_pose-sequential-seed6.csv")
    assert not np.allclose(other["position_error_cm"], frame["position_error_cm"])   # the seed draws the goals
    capsys.readouterr()

    refused = tmp_path / "refused"
    assert main(["sequential", str(ROOT / "suites" / "jaco_obstacles.yaml"), "--seed", "5", "--out", str(refused)]) == 2
    assert "bench eval --obstacles" in capsys.readouterr().err
    reach = ROOT / "results" / "policies" / "jaco_reach" / "policy.pt"
    assert main(["sequential", str(suite_file), "--policy", str(reach), "--seed", "5", "--out", str(refused)]) == 2
    err = capsys.readouterr().err
    assert "--policy" in err and "with pose inputs" in err and "Traceback" not in err
    assert not refused.exists()
