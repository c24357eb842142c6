"""Observation and reward terms (jailer/env/terms.py): the observation size is the sum of the term
sizes, the names and order are fixed, and composing the variants from terms leaves every input and
reward exactly as the branching environment before it gave them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import jaco_one_sphere_per_link

ROOT = Path(__file__).resolve().parents[1]
SUITES = sorted((ROOT / "suites").glob("*.yaml"))
REFERENCE = ROOT / "tests" / "data" / "env_terms_reference.npz"
FLOAT_ULPS = 4
"""Relative tolerance, in units of float64 epsilon, of the reference comparison across CPUs."""
BASE_REWARDS = ["tracking", "effort", "precision", "distance", "velocity", "action_excess"]
STEPS = 20


def _variants() -> dict:
    """Environment settings that together use every observation and reward term."""
    from jailer.env import RewardConfig
    from jailer.obstacles import ObstacleConfig
    from jailer.pose import PoseConfig

    extra = RewardConfig(precision_weight=0.3, distance_weight=0.2, velocity_weight=0.01, action_excess_weight=0.1,
                         joint_limit_weight=0.5, posture_weight=0.05)
    return {
        "reach_extras": {"reward": extra},
        "pose_extras": {"reward": extra, "pose": PoseConfig(point_offset_m=0.07)},
        "obstacles_centers_penetration": {"obstacles": ObstacleConfig(observe_centers=True, penetration_penalty=1.0)},
        "proximity_centers_end_on_penetration": {"obstacles": ObstacleConfig(
            observation="proximity", observe_centers=True, count_min=0, penetration_penalty=2.0,
            end_rollout_on_penetration=True)},
    }


def _trace(robot_name: str, variant: str) -> dict[str, np.ndarray]:
    """Observations (float64), rewards and reward terms of ``STEPS`` steps of 3 arms under fixed
    random actions (only the environment's public stepping, so the reference could be made with
    the code before the terms: main at d4995dd)."""
    from jailer.env import EnvConfig, ReachingEnv, RewardConfig
    from jailer.robots import get_robot
    from jailer.workspaces import PartialTorus

    region = PartialTorus(major_radius=0.45, minor_radius=0.15, angle_deg=90, center=(0, 0, 0.2755))
    workspace = PartialTorus(major_radius=0.45, minor_radius=0.30, angle_deg=180, center=(0, 0, 0.2755))
    settings = _variants()[variant]
    # The reference traces were made before the Jaco's spheres covered its meshes (conftest).
    robot = jaco_one_sphere_per_link() if robot_name == "jaco" else get_robot(robot_name)
    obstacles = settings.get("obstacles")
    env = ReachingEnv(robot, EnvConfig(num_robots=3, workers=0, rollout_s=0.12), settings.get("reward", RewardConfig()),
                      region, seed=3, obstacles=obstacles, obstacle_region=workspace if obstacles else None,
                      pose=settings.get("pose"))
    rng = np.random.default_rng(7)
    observations, rewards, terms = [env._observe()], [], {}
    try:
        for _ in range(STEPS):
            result = env.step_arrays(1.3 * rng.normal(size=(3, robot.num_joints)))
            observations.append(result.observation)
            rewards.append(result.reward)
            for name, values in env.last_terms.items():
                terms.setdefault(name, []).append(np.asarray(values, dtype=float))
    finally:
        env.close()
    prefix = f"{robot_name}/{variant}/"
    trace = {prefix + "observations": np.stack(observations), prefix + "rewards": np.stack(rewards),
             prefix + "term_names": np.array(list(terms))}
    trace.update({prefix + f"term/{name}": np.stack(values) for name, values in terms.items()})
    return trace


CASES = [("jaco", v) for v in ("reach_extras", "pose_extras", "obstacles_centers_penetration",
                                "proximity_centers_end_on_penetration")] + [("baxter", "obstacles_centers_penetration")]


@pytest.mark.parametrize(("robot_name", "variant"), CASES, ids=[f"{r}-{v}" for r, v in CASES])
def test_terms_step_exactly_as_the_environment_before_them(robot_name, variant):
    """Every observation entry, reward and reward term of 20 steps equals the reference made with the
    branching environment of main before the terms (d4995dd), to the bit on the AVX-512 machine that
    made it and to FLOAT_ULPS elsewhere: numpy's float64 exp dispatches to another kernel on a CPU
    without AVX-512 (measured: the tracking term and the rewards 1 ulp apart, every observation equal)."""
    reference = np.load(REFERENCE)
    trace = _trace(robot_name, variant)
    assert sorted(trace) == sorted(k for k in reference.files if k.startswith(f"{robot_name}/{variant}/"))
    for key, values in trace.items():
        assert values.dtype == reference[key].dtype and values.shape == reference[key].shape, key
        if values.dtype.kind == "f":
            np.testing.assert_allclose(values, reference[key], rtol=FLOAT_ULPS * np.finfo(values.dtype).eps, atol=0,
                                       err_msg=key)
        else:
            np.testing.assert_array_equal(values, reference[key], err_msg=key)


def _build(path: Path):
    from bench.suite import load_suite
    from jailer.env import ReachingEnv
    from jailer.robots import get_robot

    suite, _ = load_suite(path)
    robot = get_robot(suite.robot)
    cfg = suite.env.model_copy(update={"num_robots": 2, "workers": 0})
    env = ReachingEnv(robot, cfg, suite.reward, suite.regions[0], seed=suite.seed, obstacles=suite.obstacles,
                      obstacle_region=suite.obstacle_region if suite.obstacles is not None else None, pose=suite.pose)
    return suite, robot, env


@pytest.mark.parametrize("path", SUITES, ids=[p.stem for p in SUITES])
def test_observation_size_is_the_sum_of_the_term_sizes(path):
    """For every shipped suite (reaching, pose, obstacles): each term gives (N, its size), the
    observation is their concatenation, observation_size is their sum, and the export's layout
    (policy.json) names the same segments with the same sizes and offsets."""
    from bench.export import observation_layout
    from jailer.env import ObservationInputs, observation_size

    suite, robot, env = _build(path)
    try:
        obs = env._observe()
        inputs = ObservationInputs(env.measured, env.goal, env.goal_orientation,
                                   None if env.scene is None else env.scene.nearest)
        parts = [term.function(inputs) for term in env.observation_terms]
        assert [p.shape for p in parts] == [(2, term.size) for term in env.observation_terms]
        np.testing.assert_array_equal(obs, np.concatenate(parts, axis=-1))
        size = sum(term.size for term in env.observation_terms)
        assert obs.shape == (2, size) == (2, observation_size(robot, suite.obstacles, suite.pose))
        assert observation_size(robot, suite.obstacles, suite.pose is not None) == size
        layout = observation_layout(robot, suite)
        assert [(s["name"], s["size"]) for s in layout] == [(t.name, t.size) for t in env.observation_terms]
        assert layout[-1]["offset"] + layout[-1]["size"] == size
        per_link = {"d": 3, "proximity": 3, "obstacle_centers": 4}
        for segment in layout:   # one entry per link that carries spheres, whatever its number of spheres
            if segment["name"] in per_link:
                assert len(segment["links"]) * per_link[segment["name"]] == segment["size"], segment["name"]
    finally:
        env.close()


def test_term_names_and_order(jaco):
    """s = [δx, q, sin q, cos q, q̇] (paper, Sec. II-A), then the pose's δp_k, then the obstacle
    inputs; r = eq. 2's terms, the always-logged extras, then the optional and obstacle terms."""
    from jailer.env import RewardConfig, observation_terms, reward_terms
    from jailer.obstacles import ObstacleConfig
    from jailer.pose import PoseConfig

    def names(terms):
        return [t.name for t in terms]

    base = ["delta_x", "q", "sin_q", "cos_q", "q_dot"]
    assert names(observation_terms(jaco)) == base
    assert [t.size for t in observation_terms(jaco)] == [3, 3, 3, 3, 6]
    assert names(observation_terms(jaco, pose=PoseConfig())) == [*base, "delta_p"]
    assert names(observation_terms(jaco, ObstacleConfig())) == [*base, "d"]
    assert names(observation_terms(jaco, ObstacleConfig(observation="proximity", observe_centers=True))) == [
        *base, "proximity", "obstacle_centers"]
    assert names(observation_terms(jaco, ObstacleConfig(observe_centers=True), PoseConfig())) == [
        *base, "delta_p", "d", "obstacle_centers"]

    assert names(reward_terms(RewardConfig(), jaco)) == BASE_REWARDS
    assert names(reward_terms(RewardConfig(posture_weight=0.1, joint_limit_weight=0.1), jaco)) == [
        *BASE_REWARDS, "joint_limit", "posture"]
    assert names(reward_terms(RewardConfig(), jaco, ObstacleConfig())) == [*BASE_REWARDS, "obstacle"]
    assert names(reward_terms(RewardConfig(posture_weight=0.1), jaco, ObstacleConfig(penetration_penalty=1.0))) == [
        *BASE_REWARDS, "posture", "obstacle", "penetration"]
    weights = {t.name: t.weight for t in reward_terms(RewardConfig(), jaco, ObstacleConfig())}
    assert weights == {"tracking": 1.0, "effort": -0.005, "precision": 0.0, "distance": -0.0, "velocity": -0.0,
                       "action_excess": -0.0, "obstacle": -0.1}


def test_a_robot_without_continuous_joints_has_no_sin_cos_terms():
    from jailer.env import observation_terms
    from jailer.robots import ROBOTS, get_robot

    for name in ROBOTS:
        robot = get_robot(name)
        terms = {t.name: t.size for t in observation_terms(robot)}
        assert ("sin_q" in terms) == any(robot.continuous)
        assert terms["q"] + terms.get("sin_q", 0) == robot.num_joints and terms["q_dot"] == robot.num_joints
