"""CPU rendering of an arm with pybullet's TinyRenderer (works in DIRECT mode, no display)."""

from __future__ import annotations

import numpy as np
import pybullet
from pybullet_utils import bullet_client

from jailer.robots import Robot
from jailer.sim.world import derived_urdf

GOAL_RADIUS = 0.02
GOAL_RGBA = (1.0, 0.0, 0.0, 1.0)
OBSTACLE_RGBA = (0.55, 0.55, 0.55, 1.0)
CAMERA_TARGET = (0.15, 0.0, 0.35)
CAMERA_EYE = (1.0, -0.85, 0.8)


def render_frames(
    robot: Robot,
    q_sequence: np.ndarray,
    goal: np.ndarray,
    obstacles: np.ndarray | None = None,
    width: int = 320,
    height: int = 240,
    camera_eye: tuple[float, float, float] = CAMERA_EYE,
    camera_target: tuple[float, float, float] = CAMERA_TARGET,
) -> list[np.ndarray]:
    """One RGB image (height, width, 3) uint8 per row of ``q_sequence`` (T, n).

    The robot is loaded with its visual geometry at the origin of its base frame; the goal is a
    small red sphere and each obstacle (centre xyz + radius) a grey one, visual shapes only.
    ``goal`` is (3,) or one position per frame (T, 3); ``obstacles`` (k, 4) or (T, k, 4).
    """
    q_sequence = np.atleast_2d(np.asarray(q_sequence, dtype=float))
    frames = len(q_sequence)
    goals = np.broadcast_to(np.asarray(goal, dtype=float), (frames, 3))
    client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
    try:
        client.setAdditionalSearchPath(str(robot.search_path))
        body = client.loadURDF(str(derived_urdf(robot, geometry="full")), useFixedBase=True)
        names = {client.getJointInfo(body, j)[1].decode(): j for j in range(client.getNumJoints(body))}
        joints = [names[j] for j in robot.joints]
        goal_shape = client.createVisualShape(
            pybullet.GEOM_SPHERE, radius=GOAL_RADIUS, rgbaColor=list(GOAL_RGBA)
        )
        goal_body = client.createMultiBody(
            baseMass=0, baseVisualShapeIndex=goal_shape, basePosition=goals[0].tolist()
        )
        obstacle_bodies: list[int] = []
        obstacle_frames = None
        if obstacles is not None and np.size(obstacles):
            obstacle_frames = np.broadcast_to(
                np.asarray(obstacles, dtype=float), (frames,) + np.shape(obstacles)[-2:]
            )
            for centre_radius in obstacle_frames[0]:
                shape = client.createVisualShape(
                    pybullet.GEOM_SPHERE, radius=float(centre_radius[3]), rgbaColor=list(OBSTACLE_RGBA)
                )
                obstacle_bodies.append(
                    client.createMultiBody(
                        baseMass=0, baseVisualShapeIndex=shape, basePosition=centre_radius[:3].tolist()
                    )
                )
        view = client.computeViewMatrix(list(camera_eye), list(camera_target), [0.0, 0.0, 1.0])
        projection = client.computeProjectionMatrixFOV(
            fov=50.0, aspect=width / height, nearVal=0.05, farVal=10.0
        )
        images = []
        for t in range(frames):
            for j, angle in zip(joints, q_sequence[t]):
                client.resetJointState(body, j, float(angle), 0.0)
            client.resetBasePositionAndOrientation(goal_body, goals[t].tolist(), [0.0, 0.0, 0.0, 1.0])
            if obstacle_frames is not None:
                for b, centre_radius in zip(obstacle_bodies, obstacle_frames[t]):
                    client.resetBasePositionAndOrientation(
                        b, centre_radius[:3].tolist(), [0.0, 0.0, 0.0, 1.0]
                    )
            _, _, rgba, _, _ = client.getCameraImage(
                width, height, view, projection, renderer=pybullet.ER_TINY_RENDERER
            )
            images.append(np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy())
        return images
    finally:
        client.disconnect()
