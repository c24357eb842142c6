"""The learned JAiLeR policy as a controller (deterministic: the Gaussian's mean)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from jailer.env import observe
from jailer.obstacles import ObstacleConfig, link_obstacle_vectors, observed_vectors
from jailer.robots import Robot
from jailer.sim import BulletWorld, SimState


class PolicyController:
    """Runs a TorchScript export of the policy (``policy.pt`` of a run folder).

    Input: s = [δx, q, q̇] as the environment builds it, or with ``obstacles`` (an obstacle-aware
    policy) s = [δx, q, q̇, d_1 … d_n] from the world's obstacle bodies and link spheres; output:
    q̇_d in units of the joint velocity limits, scaled here to rad/s. The simulator clips and
    integrates it (eq. 1).
    """

    control_mode = "velocity"

    def __init__(self, robot: Robot, policy_file: str | Path, obstacles: ObstacleConfig | dict | None = None) -> None:
        self.robot = robot
        self.obstacles = ObstacleConfig(**obstacles) if isinstance(obstacles, dict) else obstacles
        self.policy = torch.jit.load(str(policy_file), map_location="cpu")
        self.policy.eval()
        self.velocity_limits = np.asarray(robot.velocity_limits)

    def reset(self, state: SimState, goal: np.ndarray) -> None:
        pass

    def command(self, state: SimState, goal: np.ndarray, world: BulletWorld) -> np.ndarray:
        vectors = None
        if self.obstacles is not None:
            d, gap = link_obstacle_vectors(state.link_spheres, world.sphere_radii, world.obstacle_centers,
                                           self.obstacles.radius, world.obstacle_active)
            vectors = observed_vectors(d, gap, self.obstacles.observe_clip)
        obs = torch.as_tensor(observe(self.robot, goal, state, vectors), dtype=torch.float32)
        with torch.inference_mode():
            action = self.policy(obs).numpy().astype(np.float64)
        return action * self.velocity_limits
