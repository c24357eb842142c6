"""The Baxter right-arm model, its held joints and the ``baxter_box`` suite (paper, Sec. III-C)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterator

import numpy as np
import pybullet
import pytest
import torch
from conftest import ROOT

from bench.suite import Suite, load_suite
from jailer.env import ReachingEnv, observation_size
from jailer.robots import Robot, get_robot
from jailer.sim import BulletWorld, solve_inverse_kinematics
from jailer.workspaces import Box

RIGHT_ARM = ["right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2"]
HOME_END_EFFECTOR = (0.600, -0.250, 0.050)
LEFT_NEUTRAL = (0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0)
GRIPPER_BEYOND_FLANGE_M = 0.025 + 0.1327


@pytest.fixture(scope="module")
def baxter() -> Robot:
    return get_robot("baxter")


@pytest.fixture(scope="module")
def suite() -> Suite:
    return load_suite(ROOT / "suites" / "baxter_box.yaml")[0]


@pytest.fixture
def world(baxter: Robot) -> Iterator[BulletWorld]:
    sim = BulletWorld(baxter, 2)
    yield sim
    sim.close()


def urdf_joints(robot: Robot) -> dict[str, ET.Element]:
    """The URDF's top-level <joint> elements by name."""
    return {j.get("name"): j for j in ET.parse(robot.urdf_file).getroot().findall("joint")}


def link_index(sim: BulletWorld, name: str) -> int:
    client, body = sim.client, sim.bodies[0]
    links = {client.getJointInfo(body, j)[12].decode(): j for j in range(client.getNumJoints(body))}
    return links[name]


def held_angles(sim: BulletWorld) -> np.ndarray:
    """Angles (N, h) of the held joints, as simulated."""
    return np.array([[s[0] for s in sim.client.getJointStates(b, sim.held_indices)] for b in sim.bodies])


def test_controls_exactly_the_seven_right_arm_joints_and_holds_every_other(world, baxter):
    client, body = world.client, world.bodies[0]
    assert [client.getJointInfo(body, j)[1].decode() for j in world.joint_indices] == RIGHT_ARM
    assert world.read().q.shape == (2, 7)
    movable = {
        client.getJointInfo(body, j)[1].decode()
        for j in range(client.getNumJoints(body))
        if client.getJointInfo(body, j)[2] != pybullet.JOINT_FIXED
    }
    held = dict(baxter.held_joints)
    assert movable == set(RIGHT_ARM) | set(held)
    assert {n for n in held if n.startswith("left_")} == {n.replace("right_", "left_") for n in RIGHT_ARM}
    assert [held[n.replace("right_", "left_")] for n in RIGHT_ARM] == list(LEFT_NEUTRAL)
    assert {"head_pan", "r_gripper_l_finger_joint", "r_gripper_r_finger_joint"} <= set(held)


def test_limits_velocities_and_efforts_are_the_urdf(baxter):
    joints = urdf_joints(baxter)
    for i, name in enumerate(baxter.joints):
        assert joints[name].get("type") == "revolute" and not baxter.continuous[i]
        limit = joints[name].find("limit").attrib
        assert baxter.joint_lower[i] == pytest.approx(float(limit["lower"]), abs=1e-12)
        assert baxter.joint_upper[i] == pytest.approx(float(limit["upper"]), abs=1e-12)
        assert baxter.velocity_limits[i] == pytest.approx(float(limit["velocity"]))
        assert baxter.efforts[i] == pytest.approx(float(limit["effort"]))


def test_end_effector_is_the_gripper_point_and_the_base_is_the_root(world, baxter):
    root = ET.parse(baxter.urdf_file).getroot()
    children = {j.find("child").get("link") for j in root.findall("joint")}
    assert [link.get("name") for link in root.findall("link") if link.get("name") not in children] == ["base"]
    assert baxter.end_effector_link == "right_gripper"
    client, body = world.client, world.bodies[0]
    flange = client.getLinkState(body, link_index(world, "right_hand_link"), computeForwardKinematics=True)[4]
    gripper = client.getLinkState(body, link_index(world, "right_gripper"), computeForwardKinematics=True)[4]
    assert np.linalg.norm(np.subtract(gripper, flange)) == pytest.approx(GRIPPER_BEYOND_FLANGE_M, abs=1e-6)


def test_home_in_limits_end_effector_where_documented_and_held_under_gravity(baxter):
    home = np.asarray(baxter.home)
    assert np.all((np.asarray(baxter.joint_lower) < home) & (home < np.asarray(baxter.joint_upper)))
    sim = BulletWorld(baxter, 1)
    try:
        np.testing.assert_allclose(sim.read().end_effector[0], HOME_END_EFFECTOR, atol=1e-3)
        for _ in range(200):
            state = sim.step(np.zeros((1, 7)))
        np.testing.assert_allclose(state.q[0], home, atol=1e-3)
        np.testing.assert_allclose(state.end_effector[0], HOME_END_EFFECTOR, atol=1e-3)
    finally:
        sim.close()


def test_held_joints_stay_put_while_the_right_arm_moves(world, baxter):
    target = np.array([a for _, a in baxter.held_joints])
    np.testing.assert_allclose(held_angles(world), np.tile(target, (2, 1)), atol=1e-9)
    rates = np.array([0.4, -0.4, 0.8, -0.6, 1.5, -1.5, 2.0])
    worst, start = 0.0, world.read().q.copy()
    travel = np.zeros(7)
    for k in range(200):
        state = world.step(np.tile(rates * np.cos(k / 40.0), (2, 1)))
        travel = np.maximum(travel, np.abs(state.q - start).max(axis=0))
        worst = max(worst, float(np.abs(held_angles(world) - target).max()))
    assert worst < 1e-3
    assert np.all(travel > 0.1), "every right-arm joint should have moved"
    world.reset(np.arange(2), np.tile(baxter.home, (2, 1)))
    np.testing.assert_allclose(held_angles(world), np.tile(target, (2, 1)), atol=1e-9)


def test_workspace_is_the_papers_box_and_its_final_region_is_reachable(suite, baxter):
    assert suite.robot == "baxter"
    assert isinstance(suite.workspace, Box) and suite.workspace.size == pytest.approx((0.30, 0.40, 0.30))
    final = suite.regions[-1]
    assert final == suite.workspace and final.contains(np.array(HOME_END_EFFECTOR))
    goals = final.sample(np.random.default_rng(0), 40)
    sim = BulletWorld(baxter, len(goals), spacing=0.0)
    try:
        _, err = solve_inverse_kinematics(sim, goals, np.random.default_rng(1))
    finally:
        sim.close()
    assert err.max() < 2e-3


def test_reaching_env_with_the_suite_config_steps(suite, baxter):
    cfg = suite.env.model_copy(update={"num_robots": 4, "workers": 0})
    env = ReachingEnv(baxter, cfg, suite.reward, suite.regions[0], seed=0)
    try:
        size = observation_size(baxter)
        assert size == 3 + 7 + 7
        assert env.get_observations()["policy"].shape == (4, size)
        generator = torch.Generator().manual_seed(0)
        for _ in range(20):
            obs, reward, _, _ = env.step(torch.randn(4, 7, generator=generator))
            assert obs["policy"].shape == (4, size)
            assert torch.isfinite(obs["policy"]).all() and torch.isfinite(reward).all()
    finally:
        env.close()
