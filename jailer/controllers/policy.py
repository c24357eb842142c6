"""The learned JAiLeR policy as a controller (deterministic: the Gaussian's mean)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from jailer.env import observe
from jailer.robots import Robot
from jailer.sim import BulletWorld, SimState


class PolicyController:
    """Runs a TorchScript export of the policy (``policy.pt`` of a run folder).

    Input: s = [δx, q, q̇] as the environment builds it; output: q̇_d in units of the joint
    velocity limits, scaled here to rad/s. The simulator clips and integrates it (eq. 1).
    """

    control_mode = "velocity"

    def __init__(self, robot: Robot, policy_file: str | Path) -> None:
        self.robot = robot
        self.policy = torch.jit.load(str(policy_file), map_location="cpu")
        self.policy.eval()
        self.velocity_limits = np.asarray(robot.velocity_limits)

    def reset(self, state: SimState, goal: np.ndarray) -> None:
        pass

    def command(self, state: SimState, goal: np.ndarray, world: BulletWorld) -> np.ndarray:
        obs = torch.as_tensor(observe(self.robot, goal, state), dtype=torch.float32)
        with torch.inference_mode():
            action = self.policy(obs).numpy().astype(np.float64)
        return action * self.velocity_limits
