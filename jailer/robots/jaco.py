"""Kinova Jaco2, 6 DoF, spherical wrist, two-finger hand (``j2s6s200`` of example-robot-data)."""

from __future__ import annotations

from jailer.robots.base import INF, LinkSphere, Robot


def jaco_j2s6s200() -> Robot:
    """The arm of the paper's simulated experiments (Sec. III-A, Table I).

    Limits, velocities and efforts are those of the URDF. q = 0 violates the limits of joints 2, 3
    and 5, so the home pose is a valid, folded-forward posture whose end effector sits at
    (0.45, 0, 0.276) m in the base frame, on the centre circle of the paper's torus.
    Joints 1, 4 and 6 are continuous. One sphere per moving link, centred on the link's centre of
    mass, for the obstacle inputs d_i.
    """
    return Robot(
        name="jaco",
        urdf_package="example-robot-data",
        urdf_path="example-robot-data/robots/kinova_description/robots/kinova.urdf",
        joints=tuple(f"j2s6s200_joint_{i}" for i in range(1, 7)),
        end_effector_link="j2s6s200_end_effector",
        continuous=(True, False, False, True, False, True),
        joint_lower=(-INF, 0.820304748437, 0.331612557879, -INF, 0.523598775598, -INF),
        joint_upper=(INF, 5.46288055874, 5.9515727493, INF, 5.75958653158, INF),
        velocity_limits=(0.628318530718,) * 3 + (0.837758040957,) * 3,
        efforts=(40.0, 80.0, 40.0, 20.0, 20.0, 20.0),
        home=(-1.476, 3.253, 0.850, 4.089, 3.295, -0.294),
        position_gain=1.0,
        velocity_gain=1.0,
        base_yaw=(0, -1.0),
        link_spheres=(
            LinkSphere("j2s6s200_link_1", (0.0, -0.002, -0.0605), 0.055),
            LinkSphere("j2s6s200_link_2", (0.0, -0.2065, -0.01), 0.05),
            LinkSphere("j2s6s200_link_3", (0.0, 0.081, -0.0086), 0.045),
            LinkSphere("j2s6s200_link_4", (0.0, 0.0028848942, -0.0541932613), 0.04),
            LinkSphere("j2s6s200_link_5", (0.0, 0.0497208855, -0.0028562765), 0.04),
            LinkSphere("j2s6s200_link_6", (0.0, 0.0, -0.06), 0.05),
        ),
    )
