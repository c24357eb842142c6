"""Kinova Jaco2, 6 DoF, spherical wrist, two-finger hand (``j2s6s200`` of example-robot-data)."""

from __future__ import annotations

from jailer.robots.base import INF, LinkSphere, Robot


def jaco_j2s6s200() -> Robot:
    """The arm of the paper's simulated experiments (Sec. III-A, Table I).

    Limits, velocities and efforts are those of the URDF. q = 0 violates the limits of joints 2, 3
    and 5, so the home pose is a valid, folded-forward posture whose end effector sits at
    (0.45, 0, 0.276) m in the base frame, on the centre circle of the paper's torus.
    Joints 1, 4 and 6 are continuous. The obstacle inputs d_i are per moving link, from its point
    set L_i (paper, Sec. II-A): spheres along the link's length that cover its collision mesh, 15 in
    all (four along the 41 cm upper arm, three along the forearm, four on the hand and its open fingers).
    One sphere per link at its centre of mass, as before, left the ends of the upper arm and the
    fingers uncovered: on validation obstacle trials the meshes of a distilled policy touched an
    obstacle while every sphere was still 2-9 cm (median 5.5 cm) from it (issue 14).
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
            *(LinkSphere("j2s6s200_link_2", (0.0, y, -0.01), 0.05) for y in (-0.05, -0.153, -0.257, -0.36)),
            LinkSphere("j2s6s200_link_3", (0.0, 0.0, -0.005), 0.05),
            LinkSphere("j2s6s200_link_3", (0.0, 0.081, -0.0086), 0.045),
            LinkSphere("j2s6s200_link_3", (0.0, 0.16, -0.01), 0.04),
            LinkSphere("j2s6s200_link_4", (0.0, 0.0028848942, -0.0541932613), 0.04),
            LinkSphere("j2s6s200_link_4", (0.0, 0.0, -0.10), 0.04),
            LinkSphere("j2s6s200_link_5", (0.0, 0.0497208855, -0.0028562765), 0.04),
            LinkSphere("j2s6s200_link_6", (0.0, 0.0, -0.06), 0.05),
            LinkSphere("j2s6s200_link_6", (0.0, 0.0, -0.13), 0.045),
            *(LinkSphere("j2s6s200_link_6", (-0.0025, y, -0.15), 0.03) for y in (0.08, -0.08)),   # fingertips
        ),
    )
