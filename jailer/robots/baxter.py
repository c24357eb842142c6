"""Rethink Baxter, right arm (7 DoF), from ``baxter_description`` of example-robot-data."""

from __future__ import annotations

from jailer.robots.base import LinkSphere, Robot

RIGHT_ARM = tuple(f"right_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))
LEFT_ARM = tuple(j.replace("right_", "left_") for j in RIGHT_ARM)

HOME = (0.051, -0.883, 1.035, 1.925, -0.750, 0.932, 0.500)
"""Right-arm home: the Baxter SDK's table-top start pose (0.08, −1.0, 1.19, 1.94, −0.67, 1.03, 0.50),
moved by a few hundredths of a radian so that the gripper point sits at (0.600, −0.250, 0.050) m in
the base frame, the centre of the ``baxter_box`` workspace. The gripper points down (within 2°),
and gravity takes 57 % of the 50 N·m effort of s1 (in the SDK's "neutral" pose it takes 100 %)."""

HOME_END_EFFECTOR = (0.600, -0.250, 0.050)

LEFT_NEUTRAL = (0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0)
"""The left arm's pose: the Baxter SDK's "neutral" pose, its gripper point out to the left side at
(0.646, 0.841, 0.063) m, away from the right arm's workspace."""


def baxter_right_arm() -> Robot:
    """The 7-DoF arm of the paper's sim-to-real experiment (Sec. III-C), simulated.

    The URDF's root link ``base`` (the torso frame on the pedestal) is the base frame; the right
    shoulder's s0 axis is at (0.064, −0.259) m in it, the s1 axis 0.40 m above it. Limits,
    velocities and efforts are those of the URDF; no joint is continuous. The end effector is
    ``right_gripper``, the URDF's ``right_endpoint`` frame midway between the fingertips (0.158 m
    beyond the wrist flange ``right_hand_link``): the point the Baxter SDK reports as the arm's
    endpoint and the one a reach is for (the paper's caption of the real Baxter at a goal speaks
    loosely of "overlapping the wrist with the goal").

    The left arm (at :data:`LEFT_NEUTRAL`), the head pan and the four gripper fingers are held.
    The URDF models no gravity springs, and the s1 effort (50 N·m) barely carries the arm held
    straight out: the workspace is kept where gravity needs at most ~80 % of it.

    One sphere per moving link, centred on the link's centre of mass (the URDF's <inertial>) with
    the radius of the link's collision cylinder (0.06 m), for the obstacle inputs d_i.
    """
    return Robot(
        name="baxter",
        urdf_package="example-robot-data",
        urdf_path="example-robot-data/robots/baxter_description/urdf/baxter.urdf",
        joints=RIGHT_ARM,
        end_effector_link="right_gripper",
        continuous=(False,) * 7,
        joint_lower=(-1.70167993878, -2.147, -3.05417993878, -0.05, -3.059, -1.57079632679, -3.059),
        joint_upper=(1.70167993878, 1.047, 3.05417993878, 2.618, 3.059, 2.094, 3.059),
        velocity_limits=(1.5,) * 4 + (4.0,) * 3,
        efforts=(50.0,) * 4 + (15.0,) * 3,
        home=HOME,
        position_gain=1.0,
        velocity_gain=1.0,
        link_spheres=(
            LinkSphere("right_upper_shoulder", (0.01783, 0.00086, 0.19127), 0.06),
            LinkSphere("right_lower_shoulder", (0.06845, 0.00269, -0.00529), 0.06),
            LinkSphere("right_upper_elbow", (-0.00276, 0.00132, 0.18086), 0.06),
            LinkSphere("right_lower_elbow", (0.02611, 0.00159, -0.01117), 0.06),
            LinkSphere("right_upper_forearm", (-0.00168, 0.0046, 0.13952), 0.06),
            LinkSphere("right_lower_forearm", (0.06041, 0.00697, 0.006), 0.06),
            LinkSphere("right_wrist", (0.00198, 0.00125, 0.01855), 0.06),
        ),
        held_joints=(
            ("head_pan", 0.0),
            *zip(LEFT_ARM, LEFT_NEUTRAL),
            ("r_gripper_l_finger_joint", 0.0),
            ("r_gripper_r_finger_joint", 0.0),
            ("l_gripper_l_finger_joint", 0.0),
            ("l_gripper_r_finger_joint", 0.0),
        ),
    )
