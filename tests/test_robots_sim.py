"""Robot data against its URDF, and the simulator's joint PD control (paper, eq. 1)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from jailer.robots import ROBOTS, get_robot
from jailer.sim import BulletWorld, ParallelWorld


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_robot_data_matches_its_urdf(name):
    robot = get_robot(name)
    root = ET.parse(robot.urdf_file).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    for i, joint_name in enumerate(robot.joints):
        limit = joints[joint_name].find("limit")
        assert float(limit.get("velocity")) == pytest.approx(robot.velocity_limits[i])
        assert float(limit.get("effort")) == pytest.approx(robot.efforts[i])
        if robot.continuous[i]:
            assert joints[joint_name].get("type") == "continuous"
            assert math.isinf(robot.joint_lower[i]) and math.isinf(robot.joint_upper[i])
        else:
            assert float(limit.get("lower")) == pytest.approx(robot.joint_lower[i])
            assert float(limit.get("upper")) == pytest.approx(robot.joint_upper[i])
    links = {link.get("name") for link in root.iter("link")}
    assert robot.end_effector_link in links
    assert {s.link for s in robot.link_spheres} <= links


def test_unknown_robot_names_the_registered_ones():
    with pytest.raises(KeyError, match="jaco"):
        get_robot("ur5")


def test_jaco_home_pose_end_effector(jaco):
    world = BulletWorld(jaco, 2)
    try:
        np.testing.assert_allclose(world.read().end_effector, [[0.45, 0.0, 0.276]] * 2, atol=2e-3)
    finally:
        world.close()


def test_pd_tracks_integrated_velocity_and_clips_to_limits(jaco):
    world = BulletWorld(jaco, 3)
    try:
        limits = np.asarray(jaco.velocity_limits)
        command = np.zeros((3, 6))
        command[0] = 0.3 * limits          # inside the limits: tracked
        command[1] = 10.0 * limits         # far beyond: clipped to the limits
        command[2, 0] = -0.5               # the continuous joint 1 alone
        start = world.read().q
        for _ in range(100):
            state = world.step(command)
        expected = start + np.clip(command, -limits, limits) * 1.0
        np.testing.assert_allclose(state.q[[0, 2]], expected[[0, 2]], atol=0.02)
        assert np.all(np.abs(state.q_dot[1]) <= limits * 1.02)
        bounded = ~np.asarray(jaco.continuous)
        assert np.all(state.q[1, bounded] <= np.asarray(jaco.joint_upper)[bounded] + 1e-3)
    finally:
        world.close()


def test_continuous_joint_turns_past_two_pi(jaco):
    world = BulletWorld(jaco, 1)
    try:
        command = np.zeros((1, 6))
        command[0, 0] = jaco.velocity_limits[0]
        q0 = world.read().q[0, 0]
        for _ in range(1500):
            state = world.step(command)
        assert state.q[0, 0] - q0 == pytest.approx(15 * jaco.velocity_limits[0], abs=0.05)
        assert state.q[0, 0] > 2 * math.pi
    finally:
        world.close()


def test_bounded_joint_stops_at_its_limit(jaco):
    world = BulletWorld(jaco, 1)
    try:
        command = np.zeros((1, 6))
        command[0, 4] = jaco.velocity_limits[4]
        for _ in range(600):
            state = world.step(command)
        assert state.q[0, 4] == pytest.approx(jaco.joint_upper[4], abs=0.01)
    finally:
        world.close()


def test_reset_places_robots_at_rest(jaco):
    world = BulletWorld(jaco, 2)
    try:
        for _ in range(20):
            world.step(np.full((2, 6), 0.3))
        q = np.tile(np.asarray(jaco.home), (1, 1)) + 0.1
        state = world.reset(np.array([1]), q)
        np.testing.assert_allclose(state.q[1], q[0], atol=1e-9)
        assert np.all(state.q_dot[1] == 0)
        assert np.any(state.q_dot[0] != 0)
    finally:
        world.close()


def test_parallel_world_gives_the_same_numbers_as_one_world(jaco):
    """Splitting robots over processes must not change the physics."""
    rng = np.random.default_rng(0)
    commands = rng.uniform(-1, 1, size=(60, 5, 6)) * np.asarray(jaco.velocity_limits)
    one = BulletWorld(jaco, 5)
    split = ParallelWorld(jaco, 5, workers=2)
    try:
        for command in commands:
            a, b = one.step(command), split.step(command)
        reset_q = np.tile(np.asarray(jaco.home), (2, 1))
        a, b = one.reset(np.array([1, 4]), reset_q), split.reset(np.array([1, 4]), reset_q)
        for command in commands[:10]:
            a, b = one.step(command), split.step(command)
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.q_dot, b.q_dot)
        # pybullet reports link positions in single precision in the world frame, and the robots
        # stand at other grid positions in the two worlds: equal up to float32 rounding.
        np.testing.assert_allclose(a.end_effector, b.end_effector, atol=1e-6)
    finally:
        one.close()
        split.close()
