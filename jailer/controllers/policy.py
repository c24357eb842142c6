"""The learned JAiLeR policy as a controller (deterministic: the Gaussian's mean)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from jailer.env import ObservationInputs, observation_terms, observe
from jailer.obstacles import ObstacleConfig, nearest_obstacles
from jailer.robots import Robot
from jailer.sim import BulletWorld, SimState


def load_policy(policy_file: str | Path) -> Callable[[np.ndarray], np.ndarray]:
    """The deterministic policy of an export as a function from observations (N, n_obs) to actions
    (N, n) in units of the joint velocity limits: TorchScript (``policy.pt``) or, for a ``.onnx``
    file, ONNX run by onnxruntime on one CPU thread (the optional extra ``onnx``) with its single
    input taking the float32 observation, whatever learner exported it."""
    path = Path(policy_file)
    if path.suffix == ".onnx":
        import onnxruntime

        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = options.inter_op_num_threads = 1
        session = onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        name = session.get_inputs()[0].name

        def run_onnx(obs: np.ndarray) -> np.ndarray:
            return session.run(None, {name: obs.astype(np.float32)})[0].astype(np.float64)

        return run_onnx
    module = torch.jit.load(str(path), map_location="cpu")
    module.eval()

    def run_torchscript(obs: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return module(torch.as_tensor(obs, dtype=torch.float32)).numpy().astype(np.float64)

    return run_torchscript


class PolicyController:
    """Runs an export of the policy: TorchScript (``policy.pt`` of a run folder) or ONNX
    (``policy.onnx``, or any learner's network exported with one (batch, n_obs) input; see
    :func:`load_policy`).

    Input: s = [δx, q, q̇] from the environment's observation terms
    (:func:`jailer.env.observation_terms`), or with ``obstacles`` (an obstacle-aware policy) s = [δx,
    q, q̇, d_1 … d_n] from the world's obstacle bodies and link spheres, followed by the nearest
    obstacles' centres and radii if the policy was trained with ``obstacles.observe_centers``; output:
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
        self.observation_terms = observation_terms(robot, self.obstacles)
        self.policy = load_policy(policy_file)
        self.velocity_limits = np.asarray(robot.velocity_limits)

    def reset(self, state: SimState, goal: np.ndarray) -> None:
        if self.azimuth_offset:
            start = np.arctan2(state.end_effector[:, 1], state.end_effector[:, 0])
            turn = np.angle(np.exp(1j * (np.arctan2(goal[:, 1], goal[:, 0]) - start)))   # shorter way, (−π, π]
            self.offset = start + turn / 2

    def _turned(self, state: SimState, goal: np.ndarray, offset: np.ndarray) -> tuple[SimState, np.ndarray]:
        """The state and goal as the policy sees them: turned about z by −φ (``offset``, one per arm)."""
        c, s = np.cos(-offset), np.sin(-offset)

        def turn(p: np.ndarray) -> np.ndarray:
            return np.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1], p[:, 2]], axis=-1)

        joint, sign = self.robot.base_yaw
        q = state.q.copy()
        q[:, joint] -= sign * offset
        return replace(state, q=q, end_effector=turn(state.end_effector)), turn(goal)

    def command(self, state: SimState, goal: np.ndarray, world: BulletWorld) -> np.ndarray:
        """q̇_d (N, n) of the arms still in the simulation; zero for the retired ones (settled trials,
        :meth:`jailer.sim.BulletWorld.retire`), which are no longer commanded. Their observations are
        not computed, but the network runs on all N rows (theirs zero), each arm in its own row:
        torch's CPU matrix product takes other kernels and thread splits for other numbers of rows,
        whose sums differ in the last bit (measured for this project's networks, torch 2.13: for 1-3
        rows with one thread, for 1-3, 5-7 and 9-11 rows and with a row's position among them with two).
        So an arm's trial comes out the same to the bit whichever arms have retired."""
        action = np.zeros((len(goal), len(self.velocity_limits)))
        live = world.live()
        if len(live) == 0:
            return action
        state, goal = state.rows(live), goal[live]
        cfg = self.obstacles
        nearest = None if cfg is None else nearest_obstacles(state.link_spheres, world.sphere_radii,
                                                             world.obstacle_centers[live], cfg.radius,
                                                             world.obstacle_active[live])
        if self.azimuth_offset:
            state, goal = self._turned(state, goal, self.offset[live])
        observation = observe(self.observation_terms, ObservationInputs(state, goal, obstacles=nearest))
        rows = np.zeros((len(action), observation.shape[1]))
        rows[live] = observation
        action[live] = self.policy(rows)[live]
        return action * self.velocity_limits
