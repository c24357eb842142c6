"""JAiLeR reaching (paper, Sec. II–III): s = [δx, q, q̇] → a = q̇_d, many robots in lockstep."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from jailer.env.config import EnvConfig, RewardConfig
from jailer.env.terms import (
    ObservationInputs,
    RewardInputs,
    evaluate_rewards,
    goal_distance,
    observation_terms,
    observe,
    reward_terms,
    total_reward,
)
from jailer.obstacles import (
    NearestObstacles,
    ObstacleConfig,
    nearest_obstacles,
    place_obstacles,
    sample_counts,
    with_radii,
)
from jailer.pose import PoseConfig, orientation_error_deg, sample_goal_orientations
from jailer.records import Transition
from jailer.robots import Robot
from jailer.sim import BulletWorld, RobotInterface, SimState, make_world, solve_inverse_kinematics
from jailer.workspaces import Region


@dataclass
class ObstacleScene:
    """The obstacles of every robot (centres (N, K, 3), active slots (N, K)) and what the links see
    of them: d_i (N, L, 3), the signed gaps (N, L) and the offsets from each link sphere's centre to
    its nearest obstacle's (N, L, 3); see :mod:`jailer.obstacles`."""

    cfg: ObstacleConfig
    centers: np.ndarray
    active: np.ndarray
    d: np.ndarray
    gap: np.ndarray
    offset: np.ndarray | None = None

    def update(self, state: SimState, sphere_radii: np.ndarray) -> None:
        self.d, self.gap, self.offset = nearest_obstacles(state.link_spheres, sphere_radii, self.centers,
                                                          self.cfg.radius, self.active)

    @property
    def nearest(self) -> NearestObstacles:
        """What the link spheres see of their nearest obstacles (the obstacle observation terms' input)."""
        return NearestObstacles(self.d, self.gap, self.offset)

    def as_spheres(self) -> np.ndarray:
        """(N, K, 4) centre and radius, radius 0 for unused slots (the logging layout)."""
        return with_radii(self.centers, np.where(self.active, self.cfg.radius, 0.0))


class FailedStarts:
    """The latest ``capacity`` rollouts that ended more than ``EnvConfig.replay_error`` from their
    goal: the start posture (rest there), the goal and its orientation (``start_replay_share``). A
    ring of arrays; rollouts that were themselves replays are not added, so one persistent failure
    does not fill it."""

    def __init__(self, capacity: int, num_joints: int) -> None:
        self.q = np.zeros((capacity, num_joints))
        self.goal = np.zeros((capacity, 3))
        self.goal_orientation = np.zeros((capacity, 4))
        self.size = 0
        self.added = 0

    def add(self, q: np.ndarray, goal: np.ndarray, goal_orientation: np.ndarray) -> None:
        capacity = len(self.q)
        slots = (self.added + np.arange(len(q))) % capacity
        self.q[slots], self.goal[slots], self.goal_orientation[slots] = q, goal, goal_orientation
        self.added += len(q)
        self.size = min(self.added, capacity)


@dataclass(frozen=True)
class StepArrays:
    """One control step of every robot: the observation after the step (a new rollout's first
    where one ended), the reward, ``terminated`` (the reset-to-home rule, or a penetration that ends
    the rollout), ``truncated`` (the rollout's time is up; with ``reset_is_time_out`` also the reset),
    the rollout error ‖δx‖ (m; poses: the mean point distance) before any reset and, with
    :attr:`ReachingEnv.keep_final_observations`, the observation of the step's own state, whose rows
    for the rollouts that ended are their last."""

    observation: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    error: np.ndarray
    final_observation: np.ndarray | None = None


@dataclass(frozen=True)
class EndedRollouts:
    """The rollouts that ended since the last :meth:`ReachingEnv.drain_ended`, one entry per rollout
    in the order they ended (by step, then arm): the end-of-rollout error ‖δx‖ (m; poses: the mean
    point distance), whether a link sphere entered a (virtual) obstacle during it (all False
    without obstacles), whether it had a rare start (uniform joint angles, ``start_joint_share``, an
    IK solution of any branch, ``start_branch_share``, or a replayed failure, ``start_replay_share``:
    postures the arm does not reach by itself, from which the error measures a recovery, so the
    curriculum's 1 cm rule does not count it), for poses the end-effector distance (m) and
    orientation error (degrees) at its end (else None); how many of them ended by a reset to home;
    and how many rollouts a penetration ended, which are counted only
    (``end_rollout_on_penetration``: their error is that of a reach cut short)."""

    error: np.ndarray
    touched: np.ndarray
    rare_start: np.ndarray
    pose_error: tuple[np.ndarray, np.ndarray] | None
    resets: int
    penetrations: int

    @classmethod
    def join(cls, parts: list[EndedRollouts], pose: bool) -> EndedRollouts:
        """The parts one after another (an empty list: no rollout ended)."""
        def cat(name: str, dtype: type) -> np.ndarray:
            return np.concatenate([getattr(p, name) for p in parts]) if parts else np.empty(0, dtype=dtype)

        pose_error = None
        if pose:
            pose_error = tuple(np.concatenate([p.pose_error[k] for p in parts]) if parts else np.empty(0)
                               for k in range(2))
        return cls(cat("error", float), cat("touched", bool), cat("rare_start", bool), pose_error,
                   sum(p.resets for p in parts), sum(p.penetrations for p in parts))


class ReachingEnv(VecEnv):
    """Goal reaching with sequential goals and no resets between rollouts.

    * Observation group ``policy``: [δx, q features, q̇] and the suite's pose and obstacle inputs, the
      concatenation of :attr:`observation_terms` (:func:`jailer.env.terms.observation_terms`). Bounded
      joints enter as angles, continuous joints (Jaco: 1, 4, 6) as sin and cos: their raw angle grows
      without bound and a policy that sees it drifts late in training.
    * Reward: the sum of :attr:`reward_terms` (eq. 2 and the suite's extras,
      :func:`jailer.env.terms.reward_terms`); :attr:`last_terms` holds the last step's by name.
    * Action: q̇_d in units of the joint velocity limits (a = ±1 is full speed); the simulator clips it.
    * A rollout lasts ``rollout_s``; when it ends a new goal is drawn in the current curriculum region
      and the robot carries on from where it stands (a time-out for PPO's bootstrapping). Only when
      the distance to the goal *grows* beyond ``reset_distance`` is the robot put back at home (a
      termination): ‖δx‖ > max(reset_distance, ‖δx‖ at the rollout's start + 5 cm). The paper's
      wording ("if the distance … increases greater than 80 cm"); a plain ‖δx‖ > 0.8 m would reset
      every rollout whose goal starts more than 0.8 m away, which the 120° and 180° regions contain.
      With ``reset_is_time_out`` the reset is a time-out instead: PPO bootstraps the far state's value
      rather than taking a termination's zero return, which beats the negative per-step reward of an
      arm far from its goal (measured on the Jaco tail in the README).
    * With ``pose`` (:mod:`jailer.pose`) every goal also has an orientation; the reward's ‖δx‖ is
      the three-point distance, the rollout error (curriculum, success@1cm) the mean point distance,
      and :meth:`drain_ended` gives each finished rollout's position and orientation errors. The
      reset rule keeps the position distance.
    * With obstacles, a robot *penetrates* on the step at which one of its link spheres is inside a
      (virtual) obstacle, gap < 0, while none was at the step before. ``penetration_penalty`` adds
      the reward term ``penetration`` = −penalty on exactly those steps; with
      ``end_rollout_on_penetration`` such a step also ends the rollout as a termination (``done``
      without the time-out bootstrap). Like every ended rollout it gets a new goal and new obstacles,
      placed clear of the arm as it stands, so the arm is free again. Its error is that of a reach cut
      short, not of the arm's precision, so it stays out of :meth:`drain_ended`'s rollouts (the
      curriculum's window), which only counts them.
    """

    RESET_GROWTH_MARGIN = 0.05

    def __init__(
        self,
        robot: Robot,
        cfg: EnvConfig,
        reward: RewardConfig,
        region: Region,
        seed: int,
        device: str = "cpu",
        obstacles: ObstacleConfig | None = None,
        obstacle_region: Region | None = None,
        pose: PoseConfig | None = None,
    ) -> None:
        self.robot = robot
        self.pose = pose
        self.env_cfg = cfg
        self.region = region
        self.device = device
        self.cfg = {"env": cfg.model_dump(), "reward": reward.model_dump()}
        self.num_envs = cfg.num_robots
        self.num_actions = robot.num_joints
        self.max_episode_length = round(cfg.rollout_s / cfg.dt)
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long)
        self.velocity_limits = np.asarray(robot.velocity_limits)
        self.home = np.asarray(robot.home, dtype=float)
        self.lower, self.upper = np.asarray(robot.joint_lower), np.asarray(robot.joint_upper)
        self.bounded = ~np.asarray(robot.continuous)
        self._ik_world: BulletWorld | None = None
        self.starts_home = self.starts_random = self.starts_joint = self.starts_branch = self.starts_replay = 0
        self.rng = np.random.default_rng(seed)
        self.world = make_world(robot, cfg.num_robots, cfg.workers, dt=cfg.dt, substeps=cfg.substeps,
                                link_spheres=obstacles is not None,
                                position_gain_scale=cfg.interface.position_gain_scale)
        self.state: SimState = self.world.read()
        # Sensor noise has its own stream, so an ideal interface leaves the goal draws unchanged.
        self.interface = RobotInterface(cfg.interface, np.random.default_rng([seed, 1]))
        self.measured: SimState = self.interface.reset(self.state)
        self.home_end_effector = self.state.end_effector[0].copy()
        self.home_orientation = self.state.end_effector_orientation[0].copy()
        self.goal, self.goal_orientation = self._draw_goals(self.num_envs)
        self.initial_error = np.linalg.norm(self.goal - self.state.end_effector, axis=-1)
        self.sphere_radii = np.array([s.radius for s in robot.link_spheres])
        self.observation_terms = observation_terms(robot, obstacles, pose)
        self.reward_terms = reward_terms(reward, robot, obstacles)
        self.goal_distance = goal_distance(pose)
        self.obstacle_region = obstacle_region
        self.scene: ObstacleScene | None = None
        if obstacles is not None:
            if obstacle_region is None:
                raise ValueError("obstacles need a placement region")
            k, links = obstacles.count_max, len(robot.link_spheres)
            self.scene = ObstacleScene(obstacles, np.zeros((self.num_envs, k, 3)), np.zeros((self.num_envs, k), bool),
                                       np.zeros((self.num_envs, links, 3)), np.zeros((self.num_envs, links)))
            self._place_obstacles(np.arange(self.num_envs))
        self.q_dot_prev = self.state.q_dot.copy()
        self.last_terms: dict[str, np.ndarray] = {}
        self.last_action = np.zeros((self.num_envs, self.num_actions))
        """The commanded action of the step before, clipped to the velocity limits (zero at rest)."""
        self._ended: list[EndedRollouts] = []
        self.rare_start = np.zeros(self.num_envs, dtype=bool)
        self.start_q = self.state.q.copy()
        """Each robot's joint angles at the start of its current rollout."""
        self.replayed = np.zeros(self.num_envs, dtype=bool)
        self.failed_starts = FailedStarts(cfg.replay_capacity, self.num_actions)
        self.touched = np.zeros(self.num_envs, dtype=bool)
        self.inside = np.zeros(self.num_envs, dtype=bool)
        self.last_ended = np.zeros(self.num_envs, dtype=bool)
        self.step_count = 0
        self.rollout = np.zeros(self.num_envs, dtype=np.int64)
        self.keep_final_observations = False
        """Give :attr:`StepArrays.final_observation` on steps where a rollout ends (the Gymnasium
        vector form's ``final_obs``); off on the rsl-rl path, which does not use it."""
        self._listeners: list[Callable[[Transition], None]] = []

    def add_listener(self, listener: Callable[[Transition], None]) -> None:
        """Call ``listener`` with the :class:`Transition` of every following step."""
        self._listeners.append(listener)

    def remove_listener(self, listener: Callable[[Transition], None]) -> None:
        self._listeners.remove(listener)

    # --- rsl-rl VecEnv contract -------------------------------------------------------------
    def get_observations(self) -> TensorDict:
        return TensorDict({"policy": torch.as_tensor(self._observe(), dtype=torch.float32)}, batch_size=[self.num_envs])

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        result = self.step_arrays(actions.detach().cpu().numpy().astype(np.float64))
        done = result.terminated | result.truncated
        extras = {
            "time_outs": torch.as_tensor(result.truncated, dtype=torch.float32),
            "log": {f"/reward/{k}": float(v.mean()) for k, v in self.last_terms.items()},
        }
        return (
            TensorDict({"policy": torch.as_tensor(result.observation, dtype=torch.float32)},
                       batch_size=[self.num_envs]),
            torch.as_tensor(result.reward, dtype=torch.float32),
            torch.as_tensor(done, dtype=torch.long),
            extras,
        )

    def step_arrays(self, action: np.ndarray) -> StepArrays:
        """One control step of every robot from actions a (N, n) in units of the joint velocity
        limits; the numpy core of :meth:`step`, shared with the Gymnasium forms
        (:mod:`jailer.env.gym`)."""
        q_dot_desired = action * self.velocity_limits
        q_reference = self.interface.reference(np.clip(q_dot_desired, -self.velocity_limits, self.velocity_limits),
                                               self.env_cfg.dt)
        state = self.world.step(q_dot_desired, q_reference)
        q_ddot = (state.q_dot - self.q_dot_prev) / self.env_cfg.dt
        distance = self.goal_distance(self.goal, self.goal_orientation, state)
        position_error, error = distance.position, distance.error
        penetrated = np.zeros(self.num_envs, dtype=bool)
        gap = entered = None
        if self.scene is not None:
            self.scene.update(state, self.sphere_radii)
            gap = self.scene.gap
            inside = (gap < 0).any(axis=-1)
            entered = inside & ~self.inside
            self.inside = inside
            self.touched |= inside
            if self.scene.cfg.end_rollout_on_penetration:
                penetrated = entered
        terms = evaluate_rewards(self.reward_terms,
                                 RewardInputs(state, distance, q_ddot, action, self.last_action, gap, entered))
        reward = total_reward(terms)
        self.last_action = np.clip(action, -1.0, 1.0)

        self.episode_length_buf += 1
        far = position_error > np.maximum(self.env_cfg.reset_distance, self.initial_error + self.RESET_GROWTH_MARGIN)
        time_out = (self.episode_length_buf.numpy() >= self.max_episode_length) & ~far & ~penetrated
        done = far | time_out | penetrated
        self.step_count += 1
        if self._listeners:
            transition = Transition(
                step=self.step_count, q=state.q, q_dot=state.q_dot,
                q_dot_desired=np.clip(q_dot_desired, -self.velocity_limits, self.velocity_limits),
                end_effector=state.end_effector, goal=self.goal.copy(), reward=reward, reward_terms=terms, done=done,
                reset=far, time_out=time_out, rollout=self.rollout.copy(),
                obstacles=None if self.scene is None else self.scene.as_spheres(),
                link_obstacle_vectors=None if self.scene is None else self.scene.d.copy(),
                link_spheres=None if self.scene is None else with_radii(state.link_spheres, self.sphere_radii),
                goal_orientation=None if self.pose is None else self.goal_orientation.copy(),
                end_effector_orientation=None if self.pose is None else state.end_effector_orientation,
            )
            for listener in self._listeners:
                listener(transition)
        self.rollout += done
        final = None
        if self.keep_final_observations and done.any():
            final = self._observe(self.interface.preview(state))
        cut = penetrated & ~far
        ended = done & ~cut
        self.last_ended = ended
        if done.any():
            pose_error = None if self.pose is None else (position_error[ended], orientation_error_deg(
                self.goal_orientation[ended], state.end_effector_orientation[ended]))
            self._ended.append(EndedRollouts(error[ended], self.touched[ended], self.rare_start[ended], pose_error,
                                             int(far.sum()), int(cut.sum())))
            if self.env_cfg.start_replay_share > 0:
                failed = ended & ~self.replayed & (error > self.env_cfg.replay_error)
                self.failed_starts.add(self.start_q[failed], self.goal[failed], self.goal_orientation[failed])
            self.rare_start[done] = False
            self.replayed[done] = False
            self.touched[done] = False
            self.inside[done] = False
            if far.any():
                ids = np.flatnonzero(far)
                state = self.world.reset(ids, np.tile(self.home, (len(ids), 1)))
                self.interface.reset(state, ids)
                self.last_action[ids] = 0.0
            replay = None
            if any(share > 0 for share in self.env_cfg.start_shares):
                state, replay = self._new_starts(np.flatnonzero(done & ~far), state)
            self.goal[done], self.goal_orientation[done] = self._draw_goals(int(done.sum()))
            if self.env_cfg.goal_far_share > 0:
                self._far_goals(np.flatnonzero(done), state)
            if replay is not None:
                ids, slots = replay
                self.goal[ids] = self.failed_starts.goal[slots]
                self.goal_orientation[ids] = self.failed_starts.goal_orientation[slots]
            self.start_q[done] = state.q[done]
            self.initial_error[done] = np.linalg.norm(self.goal[done] - state.end_effector[done], axis=-1)
            self.episode_length_buf[torch.as_tensor(done)] = 0
            self.state = state
            if self.scene is not None:
                self._place_obstacles(np.flatnonzero(done))

        self.state = state
        self.measured = self.interface.measure(state)
        self.q_dot_prev = state.q_dot.copy()
        self.last_terms = terms
        far_time_out = far & self.env_cfg.reset_is_time_out
        return StepArrays(self._observe(), reward, (far & ~far_time_out) | penetrated, time_out | far_time_out,
                          error, final)

    # --- curriculum and bookkeeping ---------------------------------------------------------
    def set_region(self, region: Region) -> None:
        """Draw the following goals from ``region`` (the current goals finish their rollouts)."""
        self.region = region

    def restart(self, seed: int | None = None, interface_seed: list[int] | None = None) -> None:
        """All robots to home, fresh goals, rollout clocks at zero (for evaluation runs); ``seed``
        restarts the goal generator, ``interface_seed`` the sensor-noise generator (the Gymnasium
        forms' ``reset(seed=…)``; the evaluations keep one noise stream, so their figures stay)."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        if interface_seed is not None:
            self.interface.rng = np.random.default_rng(interface_seed)
        self.state = self.world.reset(np.arange(self.num_envs), np.tile(self.home, (self.num_envs, 1)))
        self.measured = self.interface.reset(self.state)
        self.q_dot_prev = self.state.q_dot.copy()
        self.goal, self.goal_orientation = self._draw_goals(self.num_envs)
        self.initial_error = np.linalg.norm(self.goal - self.state.end_effector, axis=-1)
        if self.scene is not None:
            self._place_obstacles(np.arange(self.num_envs))
        self.episode_length_buf.zero_()
        self._ended = []
        self.rare_start[:] = False
        self.replayed[:] = False
        self.start_q = self.state.q.copy()
        self.touched[:] = False
        self.inside[:] = False

    def drain_ended(self) -> EndedRollouts:
        """The rollouts that ended since the last call (:class:`EndedRollouts`)."""
        ended, self._ended = EndedRollouts.join(self._ended, self.pose is not None), []
        return ended

    def close(self) -> None:
        self.world.close()
        if self._ik_world is not None:
            self._ik_world.close()

    def _new_starts(self, ids: np.ndarray, state: SimState) -> tuple[SimState, tuple[np.ndarray, np.ndarray] | None]:
        """Training starts beside the paper's chained rollouts: of the robots ``ids`` whose rollout
        just ended, a ``start_home_share`` goes back to home, a ``start_random_share`` to rest at an
        IK solution for a point uniform in the current region (the protocol's starts,
        :func:`jailer.sim.solve_inverse_kinematics`) and a ``start_joint_share`` to rest at joint
        angles uniform within the limits (home ± π for continuous joints), which include the folded,
        near-limit postures, and a ``start_branch_share`` to rest at an IK solution found from random
        angles (any branch: the protocol's starts where its first, home-seeded attempt failed, from
        which the policy fails most), and a ``start_replay_share`` to rest at the start posture of a
        rollout that failed (:class:`FailedStarts`), whose goal it gets again: returned as (robots,
        slots of :attr:`failed_starts`) for the caller to set after drawing the new goals (None if
        there are none; while nothing has failed those robots chain). The others carry on from where
        they stand."""
        u = self.rng.random(len(ids))
        edges = np.cumsum(self.env_cfg.start_shares)
        home = ids[u < edges[0]]
        random = ids[(u >= edges[0]) & (u < edges[1])]
        joint = ids[(u >= edges[1]) & (u < edges[2])]
        branch = ids[(u >= edges[2]) & (u < edges[3])]
        replay = ids[(u >= edges[3]) & (u < edges[4])] if self.failed_starts.size else ids[:0]
        if len(home):
            state = self.world.reset(home, np.tile(self.home, (len(home), 1)))
            self.interface.reset(state, home)
        if len(random):
            state = self._ik_start(random, home_first=True)
        if len(joint):
            low = np.where(self.bounded, self.lower, self.home - np.pi)
            high = np.where(self.bounded, self.upper, self.home + np.pi)
            state = self.world.reset(joint, self.rng.uniform(low, high, (len(joint), self.num_actions)))
            self.interface.reset(state, joint)
            self.rare_start[joint] = True
        if len(branch):
            state = self._ik_start(branch, home_first=False)
            self.rare_start[branch] = True
        slots = None
        if len(replay):
            slots = self.rng.integers(self.failed_starts.size, size=len(replay))
            state = self.world.reset(replay, self.failed_starts.q[slots])
            self.interface.reset(state, replay)
            self.rare_start[replay] = self.replayed[replay] = True
        self.last_action[np.concatenate([home, random, joint, branch, replay])] = 0.0
        self.starts_home += len(home)
        self.starts_random += len(random)
        self.starts_joint += len(joint)
        self.starts_branch += len(branch)
        self.starts_replay += len(replay)
        return state, None if slots is None else (replay, slots)

    def _ik_start(self, ids: np.ndarray, home_first: bool) -> SimState:
        """Put the robots ``ids`` at rest at IK solutions for points uniform in the current region."""
        if self._ik_world is None:
            self._ik_world = BulletWorld(self.robot, self.num_envs, spacing=0.0)
        points = self.region.sample(self.rng, len(ids))
        q, _ = solve_inverse_kinematics(self._ik_world, points, self.rng, ids=np.arange(len(ids)),
                                        home_first=home_first)
        state = self.world.reset(ids, q)
        self.interface.reset(state, ids)
        return state

    def _far_goals(self, ids: np.ndarray, state: SimState) -> None:
        """Replace the new goals of a ``goal_far_share`` of the robots ``ids`` by the farthest from
        their hand of ``goal_far_candidates`` goals uniform in the current region (for poses with
        orientations drawn for them as in :meth:`_draw_goals`)."""
        far = ids[self.rng.random(len(ids)) < self.env_cfg.goal_far_share]
        if not len(far):
            return
        k = self.env_cfg.goal_far_candidates
        candidates = self.region.sample(self.rng, len(far) * k).reshape(len(far), k, 3)
        distance = np.linalg.norm(candidates - state.end_effector[far, None], axis=-1)
        positions = candidates[np.arange(len(far)), np.argmax(distance, axis=1)]
        self.goal[far] = positions
        if self.pose is not None:
            self.goal_orientation[far] = sample_goal_orientations(self.rng, positions, self.home_end_effector,
                                                                  self.home_orientation, self.pose.max_angle_deg)

    def _draw_goals(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Goal positions uniform in the current region and, for poses, their orientations
        (:func:`jailer.pose.sample_goal_orientations`); orientations are drawn after the positions
        from the same generator, so position-only suites see the same goals as before."""
        positions = self.region.sample(self.rng, n)
        if self.pose is None:
            return positions, np.tile(self.home_orientation, (n, 1))
        return positions, sample_goal_orientations(self.rng, positions, self.home_end_effector, self.home_orientation,
                                                   self.pose.max_angle_deg)

    def _place_obstacles(self, ids: np.ndarray) -> None:
        """New obstacles for robots ``ids`` at the start of their rollouts (paper, Sec. III-C), clear
        of the start point, the goal and the arm's link spheres as it stands."""
        scene = self.scene
        counts = sample_counts(self.rng, scene.cfg, len(ids))
        centers, active = place_obstacles(
            self.rng, scene.cfg, self.obstacle_region, counts, self.state.end_effector[ids], self.goal[ids],
            self.state.link_spheres[ids], self.sphere_radii,
        )
        scene.centers[ids], scene.active[ids] = centers, active
        scene.update(self.state, self.sphere_radii)

    def _observe(self, measured: SimState | None = None) -> np.ndarray:
        """The policy input of every robot from ``measured`` (default: the current measurement): the
        :attr:`observation_terms` concatenated, the obstacle terms from :attr:`scene` (which follows
        the simulated state, not the measured one)."""
        return observe(self.observation_terms, ObservationInputs(
            self.measured if measured is None else measured, self.goal, self.goal_orientation,
            None if self.scene is None else self.scene.nearest))
