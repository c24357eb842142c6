"""The reaching task as Gymnasium environments: one arm (:class:`ReachEnv`) or many arms stepped in
one call on one batched pybullet world (:class:`ReachVectorEnv`).

Both wrap :class:`jailer.env.ReachingEnv` (the rsl-rl ``VecEnv``, the fast path) and call its
numpy core :meth:`~jailer.env.ReachingEnv.step_arrays`, so observation, reward, goals, starts,
obstacles and the reset rule are the same code. What a Gymnasium user sees:

* observation s = [δx, q, q̇] (continuous joints as sin and cos), with obstacles [… , d_1 … d_n]
  and the nearest obstacles' centres if the configuration has them (the environment's
  :func:`~jailer.env.observation_terms`),
  float32, bounded by :func:`observation_bounds`;
* action a = q̇_d in units of each joint's velocity limit, in [−1, 1];
* ``terminated``: the reset-to-home rule (‖δx‖ grew past the reset distance; with the suite's
  ``env.reset_is_time_out`` a truncation instead) or a penetration that ends the rollout;
  ``truncated``: the rollout's ``rollout_s`` is up;
* goals chain as in the paper: when a rollout ends the environment has already drawn the next goal
  and the arm carries on from where it stands (or from the configured training starts), so
  ``reset()`` after an ended rollout returns that rollout's first observation; ``reset()`` at any
  other time puts the arm back at home, and ``reset(seed=s)`` also restarts every generator (goals,
  starts, obstacles, sensor noise) from ``s``: the same seed gives the same numbers.

The vector form resets within the step (Gymnasium's ``SAME_STEP`` autoreset): ``infos["final_obs"]``
holds the last observation of each rollout that ended (``infos["_final_obs"]`` marks them).
Suite files are read by the caller (``bench.gym`` registers ``jailer_bench/Reach-v0`` from one).
"""

from __future__ import annotations

import math
from typing import ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from jailer.env.config import EnvConfig, RewardConfig
from jailer.env.reaching import ReachingEnv, StepArrays
from jailer.env.terms import observation_terms
from jailer.obstacles import PROXIMITY_CAP, ObstacleConfig
from jailer.robots import Robot, chain_length
from jailer.workspaces import AnnularCylinder, Box, PartialTorus, Region

MAX_JOINT_VELOCITY = 100.0
"""rad/s: pybullet clamps every joint's velocity here (its default ``maxJointVelocity``). The arm can
move several times faster than its velocity limit when pushed or falling (10× measured on the Jaco
under full-speed commands), so this clamp is the only hard bound on q̇."""
JOINT_LIMIT_SLACK = 0.1
"""rad: pybullet keeps joint limits softly; 0.04 rad beyond a limit was measured on the Baxter."""
SUCCESS_RADIUS_M = 0.01


def farthest_point(region: Region) -> float:
    """An upper bound (m) on the distance of any point of ``region`` from the base's origin."""
    centre = float(np.linalg.norm(region.center))
    if isinstance(region, PartialTorus):
        return centre + region.major_radius + region.minor_radius
    if isinstance(region, Box):
        return float(np.linalg.norm(np.abs(region.center) + np.asarray(region.size) / 2))
    if isinstance(region, AnnularCylinder):
        return centre + math.hypot(region.outer_radius, region.height / 2)
    raise TypeError(f"unknown region shape {type(region).__name__}")


def observation_bounds(robot: Robot, workspace: Region,
                       obstacles: ObstacleConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Low and high of every observation entry, term by term: δx within the workspace's farthest
    point plus the arm's chain length, bounded joints within their limits (± :data:`JOINT_LIMIT_SLACK`),
    sin and cos within ±1, q̇ within ± :data:`MAX_JOINT_VELOCITY`, each d_i component within the
    clip (proximity vectors within :data:`~jailer.obstacles.PROXIMITY_CAP`), and the nearest-obstacle
    inputs within the clipped length and [0, obstacle radius]."""
    continuous = np.asarray(robot.continuous)
    reach = farthest_point(workspace) + chain_length(robot)
    links = len(robot.sphere_links)
    bounds = {
        "delta_x": lambda: (np.full(3, -reach), np.full(3, reach)),
        "q": lambda: (np.asarray(robot.joint_lower)[~continuous] - JOINT_LIMIT_SLACK,
                      np.asarray(robot.joint_upper)[~continuous] + JOINT_LIMIT_SLACK),
        "sin_q": lambda: (-np.ones(int(continuous.sum())), np.ones(int(continuous.sum()))),
        "cos_q": lambda: (-np.ones(int(continuous.sum())), np.ones(int(continuous.sum()))),
        "q_dot": lambda: (np.full(robot.num_joints, -MAX_JOINT_VELOCITY), np.full(robot.num_joints, MAX_JOINT_VELOCITY)),
        "d": lambda: (np.full(3 * links, -obstacles.observe_clip), np.full(3 * links, obstacles.observe_clip)),
        "proximity": lambda: (np.full(3 * links, -PROXIMITY_CAP), np.full(3 * links, PROXIMITY_CAP)),
        "obstacle_centers": lambda: _center_bounds(robot, obstacles),
    }
    low, high = zip(*(bounds[term.name]() for term in observation_terms(robot, obstacles)))
    return np.concatenate(low).astype(np.float32), np.concatenate(high).astype(np.float32)


def _center_bounds(robot: Robot, obstacles: ObstacleConfig) -> tuple[np.ndarray, np.ndarray]:
    far = max(s.radius for s in robot.link_spheres) + obstacles.radius + obstacles.observe_clip
    links = len(robot.sphere_links)
    return np.tile([-far, -far, -far, 0.0], links), np.tile([far, far, far, obstacles.radius], links)


class _Reaching:
    """What both forms share: the wrapped :class:`ReachingEnv`, its spaces and the region."""

    def _build(self, robot: Robot, cfg: EnvConfig, reward: RewardConfig, region: Region, workspace: Region,
               seed: int, obstacles: ObstacleConfig | None, obstacle_region: Region | None) -> None:
        if not region.within(workspace):
            raise ValueError("the goal region must lie inside the workspace (the observation bounds use it)")
        self.workspace = workspace
        self.env = ReachingEnv(robot, cfg, reward, region, seed, obstacles=obstacles,
                               obstacle_region=obstacle_region or (workspace if obstacles is not None else None))
        self.env.keep_final_observations = True
        low, high = observation_bounds(robot, workspace, obstacles)
        self.single_obs_space = spaces.Box(low, high, dtype=np.float32)
        self.single_act_space = spaces.Box(-1.0, 1.0, (robot.num_joints,), dtype=np.float32)
        self._ended = np.zeros(cfg.num_robots, dtype=bool)

    def set_region(self, region: Region) -> None:
        """Draw the following goals from ``region`` (a curriculum step; inside the workspace)."""
        if not region.within(self.workspace):
            raise ValueError("the goal region must lie inside the workspace")
        self.env.set_region(region)

    def _restart(self, seed: int | None) -> np.ndarray:
        self.env.restart(seed, interface_seed=None if seed is None else [seed, 1])
        self._ended[:] = False
        return self.env._observe().astype(np.float32)

    def _step(self, action: np.ndarray) -> StepArrays:
        result = self.env.step_arrays(np.asarray(action, dtype=np.float64).reshape(self.env.num_envs, -1))
        self._ended = result.terminated | result.truncated
        return result


class ReachEnv(_Reaching, gymnasium.Env):
    """One arm reaching chained goals (see the module's docstring). ``cfg.num_robots`` must be 1;
    the simulation runs in this process."""

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(self, robot: Robot, cfg: EnvConfig, reward: RewardConfig, region: Region, workspace: Region,
                 seed: int = 0, obstacles: ObstacleConfig | None = None,
                 obstacle_region: Region | None = None) -> None:
        if cfg.num_robots != 1:
            raise ValueError(f"ReachEnv is one arm (got num_robots={cfg.num_robots}); use ReachVectorEnv")
        self._build(robot, cfg.model_copy(update={"workers": 1}), reward, region, workspace, seed, obstacles,
                    obstacle_region)
        self.observation_space = self.single_obs_space
        self.action_space = self.single_act_space
        self._np_random = self.env.rng

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if seed is None and self._ended[0]:
            self._ended[:] = False
            obs = self.env._observe()[0].astype(np.float32)
        else:
            obs = self._restart(seed)[0]
        self._np_random = self.env.rng
        return obs, {"distance_m": self._distance()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One control period. When the rollout ends the observation is its last one (the next
        rollout's first comes from :meth:`reset`) and ``info["is_success"]`` is ‖δx‖ < 1 cm."""
        result = self._step(action)
        error = float(result.error[0])
        info = {"distance_m": error}
        obs = result.observation[0]
        if self._ended[0]:
            info["is_success"] = error < SUCCESS_RADIUS_M
            obs = result.final_observation[0]
        return (obs.astype(np.float32), float(result.reward[0]), bool(result.terminated[0]),
                bool(result.truncated[0]), info)

    def _distance(self) -> float:
        return float(np.linalg.norm(self.env.goal[0] - self.env.state.end_effector[0]))

    def close(self) -> None:
        self.env.close()


class ReachVectorEnv(_Reaching, VectorEnv):
    """``cfg.num_robots`` arms in one batched pybullet world (split over ``cfg.workers`` processes),
    stepped in one call; rollouts restart within the step (``SAME_STEP`` autoreset)."""

    metadata: ClassVar[dict] = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, robot: Robot, cfg: EnvConfig, reward: RewardConfig, region: Region, workspace: Region,
                 seed: int = 0, obstacles: ObstacleConfig | None = None,
                 obstacle_region: Region | None = None) -> None:
        self._build(robot, cfg, reward, region, workspace, seed, obstacles, obstacle_region)
        self.num_envs = cfg.num_robots
        self.single_observation_space = self.single_obs_space
        self.single_action_space = self.single_act_space
        self.observation_space = batch_space(self.single_obs_space, self.num_envs)
        self.action_space = batch_space(self.single_act_space, self.num_envs)
        self._np_random = self.env.rng

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Every arm to home; with ``seed`` (one for the batch: it is one world) every generator too."""
        if seed is not None and not isinstance(seed, int | np.integer):
            raise ValueError("ReachVectorEnv takes one seed for all its arms (they share one world)")
        super().reset(seed=seed)
        obs = self._restart(None if seed is None else int(seed))
        self._np_random = self.env.rng
        return obs, {}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        result = self._step(actions)
        infos: dict = {"distance_m": result.error, "_distance_m": np.ones(self.num_envs, dtype=bool)}
        ended = self._ended
        if ended.any():
            final = np.full(self.num_envs, None, dtype=object)
            final_info = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(ended):
                final[i] = result.final_observation[i].astype(np.float32)
                final_info[i] = {"distance_m": float(result.error[i]),
                                 "is_success": bool(result.error[i] < SUCCESS_RADIUS_M)}
            infos.update({"final_obs": final, "_final_obs": ended.copy(), "final_info": final_info,
                          "_final_info": ended.copy()})
        return (result.observation.astype(np.float32), result.reward, result.terminated, result.truncated, infos)

    def close_extras(self, **kwargs) -> None:
        self.env.close()
