"""The learned JAiLeR policy as a controller (deterministic: the Gaussian's mean)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from jailer.env import observe
from jailer.obstacles import ObstacleConfig, nearest_obstacles, observed_centers, observed_vectors
from jailer.robots import Robot
from jailer.sim import BulletWorld, SimState


class PolicyController:
    """Runs a TorchScript export of the policy (``policy.pt`` of a run folder).

    Input: s = [δx, q, q̇] as the environment builds it, or with ``obstacles`` (an obstacle-aware
    policy) s = [δx, q, q̇, d_1 … d_n] from the world's obstacle bodies and link spheres, followed
    by the nearest obstacles' centres and radii if the policy was trained with
    ``obstacles.observe_centers``; output:
    q̇_d in units of the joint velocity limits, scaled here to rad/s. The simulator clips and
    integrates it (eq. 1).

    ``azimuth_offset``: the paper's 360° trick for an arm whose base joint turns it about the
    base's z axis (``robot.base_yaw``). Each trial gets an offset φ, the circular midpoint of its
    start and goal azimuths, and the policy sees the trial turned by −φ (δx and the end effector
    rotated, the base joint's angle shifted to match): start and goal then lie within ±90° of
    +x, inside the 180° the policy was trained on, whatever their azimuths. Joint velocities are
    the same in both frames, so the action applies unchanged.
    """

    control_mode = "velocity"

    def __init__(self, robot: Robot, policy_file: str | Path, obstacles: ObstacleConfig | dict | None = None,
                 azimuth_offset: bool = False) -> None:
        if azimuth_offset and (robot.base_yaw is None or obstacles is not None):
            raise ValueError(f"azimuth_offset needs an arm with a base yaw joint (robot {robot.name}: "
                             f"{robot.base_yaw}) and no obstacles")
        self.robot = robot
        self.azimuth_offset = azimuth_offset
        self.offset = None
        self.obstacles = ObstacleConfig(**obstacles) if isinstance(obstacles, dict) else obstacles
        self.policy = torch.jit.load(str(policy_file), map_location="cpu")
        self.policy.eval()
        self.velocity_limits = np.asarray(robot.velocity_limits)

    def reset(self, state: SimState, goal: np.ndarray) -> None:
        if self.azimuth_offset:
            start = np.arctan2(state.end_effector[:, 1], state.end_effector[:, 0])
            turn = np.angle(np.exp(1j * (np.arctan2(goal[:, 1], goal[:, 0]) - start)))   # shorter way, (−π, π]
            self.offset = start + turn / 2

    def _turned(self, state: SimState, goal: np.ndarray) -> tuple[SimState, np.ndarray]:
        """The state and goal as the policy sees them: turned about z by −φ."""
        c, s = np.cos(-self.offset), np.sin(-self.offset)

        def turn(p: np.ndarray) -> np.ndarray:
            return np.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1], p[:, 2]], axis=-1)

        joint, sign = self.robot.base_yaw
        q = state.q.copy()
        q[:, joint] -= sign * self.offset
        return replace(state, q=q, end_effector=turn(state.end_effector)), turn(goal)

    def command(self, state: SimState, goal: np.ndarray, world: BulletWorld) -> np.ndarray:
        vectors = centers = None
        cfg = self.obstacles
        if cfg is not None:
            d, gap, offset = nearest_obstacles(state.link_spheres, world.sphere_radii, world.obstacle_centers,
                                               cfg.radius, world.obstacle_active)
            vectors = observed_vectors(d, gap, cfg.observe_clip)
            if cfg.observe_centers:
                centers = observed_centers(offset, gap, world.sphere_radii, cfg.radius, cfg.observe_clip)
        if self.azimuth_offset:
            state, goal = self._turned(state, goal)
        obs = torch.as_tensor(observe(self.robot, goal, state, vectors, obstacle_centers=centers),
                              dtype=torch.float32)
        with torch.inference_mode():
            action = self.policy(obs).numpy().astype(np.float64)
        return action * self.velocity_limits
