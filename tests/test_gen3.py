"""The Kinova Gen3 model against the figures of shared/robots/kinova_gen3_7dof.md."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterator

import numpy as np
import pybullet
import pytest

from jailer.robots import Robot, get_robot
from jailer.sim import BulletWorld
from jailer.sim.world import derived_urdf

Vec3 = tuple[float, float, float]

# joint: (origin xyz, origin rpy, lower, upper, effort, velocity); None limits for continuous joints.
JOINTS: dict[str, tuple[Vec3, Vec3, float | None, float | None, float, float]] = {
    "joint_1": ((0, 0, 0.15643), (3.1416, 0, 0), None, None, 39, 1.3963),
    "joint_2": ((0, 0.005375, -0.12838), (1.5708, 0, 0), -2.41, 2.41, 39, 1.3963),
    "joint_3": ((0, -0.21038, -0.006375), (-1.5708, 0, 0), None, None, 39, 1.3963),
    "joint_4": ((0, 0.006375, -0.21038), (1.5708, 0, 0), -2.66, 2.66, 39, 1.3963),
    "joint_5": ((0, -0.20843, -0.006375), (-1.5708, 0, 0), None, None, 9, 1.2218),
    "joint_6": ((0, 0.00017505, -0.10593), (1.5708, 0, 0), -2.23, 2.23, 9, 1.2218),
    "joint_7": ((0, -0.10593, -0.00017505), (-1.5708, 0, 0), None, None, 9, 1.2218),
}
END_EFFECTOR = ((0, 0, -0.061525), (3.14159265, 0, 0))
# link: (mass, centre of mass, (ixx, ixy, ixz, iyy, iyz, izz))
LINKS: dict[str, tuple[float, Vec3, tuple[float, ...]]] = {
    "base_link": (1.697, (-0.000648, -0.000166, 0.084487),
                  (0.004622, 9e-06, 6e-05, 0.004495, 9e-06, 0.002079)),
    "shoulder_link": (1.3773, (-2.3e-05, -0.010364, -0.07336),
                      (0.00457, 1e-06, 2e-06, 0.004831, 0.000448, 0.001409)),
    "half_arm_1_link": (1.1636, (-4.4e-05, -0.09958, -0.013278),
                        (0.011088, 5e-06, 0, 0.001072, -0.000691, 0.011255)),
    "half_arm_2_link": (1.1636, (-4.4e-05, -0.006641, -0.117892),
                        (0.010932, 0, -7e-06, 0.011127, 0.000606, 0.001043)),
    "forearm_link": (0.9302, (-1.8e-05, -0.075478, -0.015006),
                     (0.008147, -1e-06, 0, 0.000631, -0.0005, 0.008316)),
    "spherical_wrist_1_link": (0.6781, (1e-06, -0.009432, -0.063883),
                               (0.001596, 0, 0, 0.001607, 0.000256, 0.000399)),
    "spherical_wrist_2_link": (0.6781, (1e-06, -0.045483, -0.00965),
                               (0.001641, 0, 0, 0.00041, -0.000278, 0.001641)),
    "bracelet_link": (0.364, (-9.3e-05, 0.000132, -0.022905),
                      (0.000214, 0, 1e-06, 0.000223, -2e-06, 0.00024)),
}
HOME_END_EFFECTOR = (0.457, 0.001, 0.434)


def transform(xyz: Vec3, rpy: Vec3, angle: float = 0.0) -> np.ndarray:
    """Homogeneous transform of a URDF joint origin (R = Rz(yaw) Ry(pitch) Rx(roll)), then Rz(angle)."""

    def rot(axis: int, a: float) -> np.ndarray:
        c, s = math.cos(a), math.sin(a)
        i, j = [k for k in range(3) if k != axis]
        m = np.eye(3)
        m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
        return m if axis != 1 else m.T

    out = np.eye(4)
    out[:3, :3] = rot(2, rpy[2]) @ rot(1, rpy[1]) @ rot(0, rpy[0]) @ rot(2, angle)
    out[:3, 3] = xyz
    return out


def hand_end_effector(q: list[float]) -> np.ndarray:
    """End-effector position in the base frame, composed from the figures' joint origins."""
    pose = np.eye(4)
    for (xyz, rpy, *_), angle in zip(JOINTS.values(), q):
        pose = pose @ transform(xyz, rpy, angle)
    return (pose @ transform(*END_EFFECTOR))[:3, 3]


@pytest.fixture(scope="module")
def gen3() -> Robot:
    return get_robot("gen3")


@pytest.fixture(scope="module")
def body(gen3: Robot) -> Iterator[tuple[int, int]]:
    """(client, body) of the shipped URDF, loaded as the simulator does, with geometry."""
    client = pybullet.connect(pybullet.DIRECT)
    uid = pybullet.loadURDF(
        str(gen3.urdf_file), useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
        physicsClientId=client,
    )
    yield client, uid
    pybullet.disconnect(client)


def joint_infos(client: int, uid: int) -> list[tuple]:
    """pybullet's getJointInfo of every joint, in index order."""
    count = pybullet.getNumJoints(uid, physicsClientId=client)
    return [pybullet.getJointInfo(uid, j, physicsClientId=client) for j in range(count)]


def moving_joints(client: int, uid: int) -> list[tuple]:
    return [info for info in joint_infos(client, uid) if info[2] != pybullet.JOINT_FIXED]


def end_effector_at(client: int, uid: int, gen3: Robot, q: list[float]) -> np.ndarray:
    joints = moving_joints(client, uid)
    for info, angle in zip(joints, q):
        pybullet.resetJointState(uid, info[0], angle, 0.0, physicsClientId=client)
    link = next(info[0] for info in joint_infos(client, uid) if info[12].decode() == gen3.end_effector_link)
    state = pybullet.getLinkState(uid, link, computeForwardKinematics=True, physicsClientId=client)
    return np.asarray(state[4])


def test_seven_moving_joints_named_as_the_figures(body, gen3):
    joints = moving_joints(*body)
    assert [info[1].decode() for info in joints] == list(JOINTS) == list(gen3.joints)
    assert all(info[2] == pybullet.JOINT_REVOLUTE for info in joints)
    assert [info[12].decode() for info in joints][-1] == "bracelet_link"


def test_limits_efforts_velocities_match_record_and_figures(body, gen3):
    for i, info in enumerate(moving_joints(*body)):
        _, _, lower, upper, effort, velocity = JOINTS[gen3.joints[i]]
        assert info[10] == pytest.approx(effort) == pytest.approx(gen3.efforts[i])
        assert info[11] == pytest.approx(velocity) == pytest.approx(gen3.velocity_limits[i])
        assert gen3.continuous[i] == (lower is None)
        if lower is None:
            assert info[8] > info[9], "pybullet marks an unlimited joint with lower > upper"
            assert gen3.joint_lower[i] == -math.inf and gen3.joint_upper[i] == math.inf
        else:
            assert (info[8], info[9]) == pytest.approx((lower, upper))
            assert (gen3.joint_lower[i], gen3.joint_upper[i]) == pytest.approx((lower, upper))


def test_urdf_types_origins_and_primitive_geometry(gen3):
    root = ET.parse(gen3.urdf_file).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    for name, (xyz, rpy, lower, *_) in JOINTS.items():
        assert joints[name].get("type") == ("continuous" if lower is None else "revolute")
        origin = joints[name].find("origin")
        assert [float(v) for v in origin.get("xyz").split()] == pytest.approx(xyz)
        assert [float(v) for v in origin.get("rpy").split()] == pytest.approx(rpy)
    assert joints["end_effector"].get("type") == "fixed"
    assert joints["end_effector"].find("child").get("link") == gen3.end_effector_link
    assert root.find(".//mesh") is None
    for link in root.findall("link"):
        if link.get("name") in LINKS:
            assert link.findall("collision") and link.findall("visual")


def test_end_effector_forward_kinematics_by_hand(body, gen3):
    # Straight up at q = 0 the height is the sum of the axial offsets, and with joint 2 at π/2 the
    # arm above the shoulder lies along +x: its reach is that sum less the two base offsets.
    height = 0.15643 + 0.12838 + 2 * 0.21038 + 0.20843 + 2 * 0.10593 + 0.061525
    side = -(0.005375 + 3 * 0.006375 + 2 * 0.00017505)
    poses = {
        (0.0,) * 7: (0.0, side, height),
        (0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0): (height - 0.15643 - 0.12838, side, 0.15643 + 0.12838),
    }
    for q, closed_form in poses.items():
        hand = hand_end_effector(list(q))
        np.testing.assert_allclose(end_effector_at(*body, gen3, list(q)), hand, atol=1e-4)
        np.testing.assert_allclose(hand, closed_form, atol=1e-4)


def test_masses_centres_and_inertias_are_the_figures(body, gen3):
    client, _ = body
    # A fixed base reports zero mass, so this copy floats.
    flags = pybullet.URDF_USE_INERTIA_FROM_FILE
    uid = pybullet.loadURDF(str(gen3.urdf_file), flags=flags, physicsClientId=client)
    names = {-1: "base_link"} | {info[0]: info[12].decode() for info in joint_infos(client, uid)}
    total = 0.0
    for index, name in names.items():
        info = pybullet.getDynamicsInfo(uid, index, physicsClientId=client)
        total += info[0]
        if name not in LINKS:
            assert info[0] == 0.0
            continue
        mass, com, (ixx, ixy, ixz, iyy, iyz, izz) = LINKS[name]
        assert info[0] == pytest.approx(mass)
        np.testing.assert_allclose(info[3], com, atol=1e-9)
        tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        principal = np.linalg.eigvalsh(tensor)
        np.testing.assert_allclose(sorted(info[2]), principal, rtol=1e-4, atol=1e-9)
    assert total == pytest.approx(sum(m for m, _, _ in LINKS.values())) == pytest.approx(8.0519)


def test_link_spheres_one_per_moving_link_at_its_centre_of_mass(gen3):
    moving = [name for name in LINKS if name != "base_link"]
    assert [s.link for s in gen3.link_spheres] == moving
    for sphere in gen3.link_spheres:
        assert sphere.center == pytest.approx(LINKS[sphere.link][1])
        assert 0.04 <= sphere.radius <= 0.055


def test_home_pose_in_limits_and_end_effector_in_front(body, gen3):
    home = np.asarray(gen3.home)
    assert np.all((np.asarray(gen3.joint_lower) <= home) & (home <= np.asarray(gen3.joint_upper)))
    np.testing.assert_allclose(hand_end_effector(list(home)), HOME_END_EFFECTOR, atol=1e-3)
    np.testing.assert_allclose(end_effector_at(*body, gen3, list(home)), HOME_END_EFFECTOR, atol=1e-3)


@pytest.mark.parametrize("geometry", ["none", "collision", "full"])
def test_bullet_world_loads_steps_and_holds_home(gen3, geometry):
    assert derived_urdf(gen3, geometry).is_file()
    world = BulletWorld(gen3, 2, geometry=geometry, link_spheres=True)
    try:
        np.testing.assert_allclose(world.read().end_effector, [HOME_END_EFFECTOR] * 2, atol=1e-3)
        for _ in range(50):
            state = world.step(np.zeros((2, gen3.num_joints)))
        np.testing.assert_allclose(state.q, np.tile(gen3.home, (2, 1)), atol=1e-3)
        np.testing.assert_allclose(state.end_effector, [HOME_END_EFFECTOR] * 2, atol=1e-3)
        assert state.link_spheres.shape == (2, 7, 3)
    finally:
        world.close()
