"""Kinova Gen3, 7 DoF, without gripper (the URDF this package writes from the vendor's figures)."""

from __future__ import annotations

from math import radians

from jailer.robots.base import BUNDLED, INF, LinkSphere, Robot


def kinova_gen3() -> Robot:
    """A redundant 7-DoF arm beside the paper's 6-DoF Jaco.

    Joints 1, 3, 5 and 7 are continuous; limits, velocities and efforts are those of
    ``jailer/robots/urdf/kinova_gen3_7dof.urdf``. The home pose is the vendor's "Home" posture,
    (0°, 15°, 180°, −130°, 0°, 55°, 90°): the end effector sits at (0.457, 0.001, 0.434) m in the
    base frame, in front of the arm, its z axis pointing forward along +x. One sphere per moving
    link, centred on the link's centre of mass, for the obstacle inputs d_i.
    """
    return Robot(
        name="gen3",
        urdf_package=BUNDLED,
        urdf_path="kinova_gen3_7dof.urdf",
        joints=tuple(f"joint_{i}" for i in range(1, 8)),
        end_effector_link="end_effector_link",
        continuous=(True, False, True, False, True, False, True),
        joint_lower=(-INF, -2.41, -INF, -2.66, -INF, -2.23, -INF),
        joint_upper=(INF, 2.41, INF, 2.66, INF, 2.23, INF),
        velocity_limits=(1.3963,) * 4 + (1.2218,) * 3,
        efforts=(39.0,) * 4 + (9.0,) * 3,
        home=tuple(radians(a) for a in (0.0, 15.0, 180.0, -130.0, 0.0, 55.0, 90.0)),
        position_gain=1.0,
        velocity_gain=1.0,
        link_spheres=(
            LinkSphere("shoulder_link", (-2.3e-05, -0.010364, -0.07336), 0.055),
            LinkSphere("half_arm_1_link", (-4.4e-05, -0.09958, -0.013278), 0.05),
            LinkSphere("half_arm_2_link", (-4.4e-05, -0.006641, -0.117892), 0.05),
            LinkSphere("forearm_link", (-1.8e-05, -0.075478, -0.015006), 0.045),
            LinkSphere("spherical_wrist_1_link", (1e-06, -0.009432, -0.063883), 0.04),
            LinkSphere("spherical_wrist_2_link", (1e-06, -0.045483, -0.00965), 0.04),
            LinkSphere("bracelet_link", (-9.3e-05, 0.000132, -0.022905), 0.04),
        ),
    )
