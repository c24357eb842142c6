"""Observation and reward as lists of named terms, composed from a suite (after Isaac Lab's
manager-based terms).

* An :class:`ObservationTerm` is a name, a size and a function of the :class:`ObservationInputs`
  giving (N, size). The policy input is the concatenation of the terms in order
  (:func:`observe`) and its size the sum of theirs (:func:`observation_size`).
* A :class:`RewardTerm` is a name, a signed weight and a function of the :class:`RewardInputs`
  giving (N,); it enters the reward as weight · function, and the reward is the sum of the terms in
  order (:func:`evaluate_rewards`, :func:`total_reward`).

The paper's s = [δx, q features, q̇] and the terms of eq. 2 are the base; a suite with poses
appends δp_k to the observation and measures ‖δx‖ as the three-point distance
(:func:`goal_distance`), a suite with obstacles appends what the links see of them and the
obstacle penalty. Every function works on whole batches (one row per robot).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from jailer.env.config import RewardConfig
from jailer.obstacles import (
    NearestObstacles,
    ObstacleConfig,
    observed_centers,
    observed_vectors,
    obstacle_penalty,
    per_link,
    per_link_gap,
    proximity_vectors,
)
from jailer.pose import PoseConfig, pose_distance, three_point_delta
from jailer.robots import Robot
from jailer.sim import SimState


@dataclass(frozen=True)
class ObservationInputs:
    """What the policy's inputs are computed from: the (measured) state, the goal and, for poses,
    its orientation (N, 4), and with obstacles what each link sphere sees of its nearest one."""

    state: SimState
    goal: np.ndarray
    goal_orientation: np.ndarray | None = None
    obstacles: NearestObstacles | None = None


@dataclass(frozen=True)
class ObservationTerm:
    """One segment of the policy input: ``function`` gives (N, ``size``)."""

    name: str
    size: int
    function: Callable[[ObservationInputs], np.ndarray]


@dataclass(frozen=True)
class GoalDistance:
    """‖δx‖ of one step (N,) each: ``position`` the end-effector distance (the reset rule),
    ``distance`` and ``distance_squared`` the ‖δx‖ and ‖δx‖² of eq. 2, ``error`` the rollout error
    (curriculum, success@1cm)."""

    position: np.ndarray
    distance: np.ndarray
    distance_squared: np.ndarray
    error: np.ndarray


@dataclass(frozen=True)
class RewardInputs:
    """What the reward terms of one step are computed from: the simulated state after the step,
    ‖δx‖ (:class:`GoalDistance`), q̈ (N, n), the action (N, n) in units of the joint velocity limits,
    the commanded action of the step before (clipped to ±1; zero for an arm just placed at rest) and, with obstacles, the signed gaps (N, L) and whether a link sphere entered one (N,)."""

    state: SimState
    distance: GoalDistance
    q_ddot: np.ndarray
    action: np.ndarray
    previous_action: np.ndarray
    obstacle_gap: np.ndarray | None = None
    entered: np.ndarray | None = None


@dataclass(frozen=True)
class RewardTerm:
    """One term of r: ``weight`` · ``function`` (N,), the weight signed as the term enters the sum."""

    name: str
    weight: float
    function: Callable[[RewardInputs], np.ndarray]

    def __call__(self, inputs: RewardInputs) -> np.ndarray:
        return self.weight * self.function(inputs)


# --- observation ----------------------------------------------------------------------------
def observation_terms(
    robot: Robot, obstacles: ObstacleConfig | None = None, pose: PoseConfig | None = None
) -> tuple[ObservationTerm, ...]:
    """The policy input s (paper, Sec. II-A) in order: δx (3); the bounded joints' angles ``q``;
    for continuous joints ``sin_q`` and ``cos_q`` (their raw angle grows without bound); ``q_dot``
    (n); for poses ``delta_p``, δp_1, δp_2, δp_3 of :func:`jailer.pose.three_point_delta` (9); with
    obstacles per link (its sphere nearest to an obstacle, :func:`jailer.obstacles.per_link`) the d_i of eq. 3 as the policy sees them (``d``, clipped) or the
    proximity vectors (``proximity``), 3 each, then with ``observe_centers`` the nearest centres
    and radii (``obstacle_centers``, 4 each)."""
    continuous = np.asarray(robot.continuous)
    bounded = ~continuous
    n = robot.num_joints
    terms = [
        ObservationTerm("delta_x", 3, lambda i: i.goal - i.state.end_effector),
        ObservationTerm("q", int(bounded.sum()), lambda i: i.state.q[:, bounded]),
    ]
    if continuous.any():
        terms += [
            ObservationTerm("sin_q", int(continuous.sum()), lambda i: np.sin(i.state.q[:, continuous])),
            ObservationTerm("cos_q", int(continuous.sum()), lambda i: np.cos(i.state.q[:, continuous])),
        ]
    terms.append(ObservationTerm("q_dot", n, lambda i: i.state.q_dot))
    if pose is not None:
        terms.append(ObservationTerm("delta_p", 9, _pose_delta_term(pose.point_offset_m)))
    if obstacles is not None:
        terms += _obstacle_observation_terms(robot, obstacles)
    return tuple(terms)


def _pose_delta_term(offset: float) -> Callable[[ObservationInputs], np.ndarray]:
    def delta_p(i: ObservationInputs) -> np.ndarray:
        delta = three_point_delta(i.goal, i.goal_orientation, i.state.end_effector, i.state.end_effector_orientation,
                                  offset)
        return delta.reshape(len(delta), 9)

    return delta_p


def _obstacle_observation_terms(robot: Robot, cfg: ObstacleConfig) -> list[ObservationTerm]:
    """The obstacle inputs (paper, Sec. II-A: d_i per link; with ``observe_spheres`` per link sphere),
    see :mod:`jailer.obstacles`."""
    links, link_index = len(robot.sphere_links), robot.sphere_link_index
    radii = np.array([s.radius for s in robot.link_spheres], dtype=float)
    spheres = np.arange(len(radii))
    count = len(radii) if cfg.observe_spheres else links

    def flat(values: np.ndarray) -> np.ndarray:
        return values.reshape(len(values), -1)

    def seen(i: ObservationInputs):
        if cfg.observe_spheres:
            return i.obstacles, np.broadcast_to(spheres, i.obstacles.gap.shape)
        return per_link(i.obstacles, link_index, links)

    def vectors(i: ObservationInputs) -> np.ndarray:
        nearest, _ = seen(i)
        if cfg.observation == "proximity":
            return flat(proximity_vectors(nearest.offset, nearest.gap, cfg.proximity_range))
        return flat(observed_vectors(nearest.d, nearest.gap, cfg.observe_clip))

    terms = [ObservationTerm("proximity" if cfg.observation == "proximity" else "d", 3 * count, vectors)]
    if cfg.observe_centers:
        def centers(i: ObservationInputs) -> np.ndarray:
            nearest, choice = seen(i)
            return flat(observed_centers(nearest.offset, nearest.gap, radii[choice], cfg.radius, cfg.observe_clip))

        terms.append(ObservationTerm("obstacle_centers", 4 * count, centers))
    return terms


def observe(terms: Sequence[ObservationTerm], inputs: ObservationInputs) -> np.ndarray:
    """The policy input (N, Σ sizes): the terms concatenated in order."""
    return np.concatenate([term.function(inputs) for term in terms], axis=-1)


def observation_size(
    robot: Robot, with_obstacles: bool | ObstacleConfig | None = False, with_pose: bool | PoseConfig | None = False
) -> int:
    """The sum of the sizes of :func:`observation_terms`; ``True`` stands for the default
    :class:`ObstacleConfig` (the paper's d_i only) or :class:`PoseConfig`."""
    obstacles = ObstacleConfig() if with_obstacles is True else with_obstacles or None
    pose = PoseConfig() if with_pose is True else with_pose or None
    return sum(term.size for term in observation_terms(robot, obstacles, pose))


# --- reward ---------------------------------------------------------------------------------
def goal_distance(pose: PoseConfig | None = None) -> Callable[[np.ndarray, np.ndarray, SimState], GoalDistance]:
    """The ‖δx‖ of eq. 2 as a function of (goal, goal orientation, state): the end-effector
    distance, with ‖δx‖² as Σ δx_i² (the rounding of the committed runs, so they stay reproducible
    to the last bit); for poses the three-point distance Σ_k ‖δp_k‖ of :func:`jailer.pose.pose_distance`
    (paper, Sec. II-B), whose mean point distance Σ_k ‖δp_k‖ / 3 is the rollout error."""

    def position(goal: np.ndarray, goal_orientation: np.ndarray, state: SimState) -> GoalDistance:
        delta_x = goal - state.end_effector
        norm = np.linalg.norm(delta_x, axis=-1)
        return GoalDistance(norm, norm, np.sum(delta_x**2, axis=-1), norm)

    if pose is None:
        return position
    offset = pose.point_offset_m

    def three_points(goal: np.ndarray, goal_orientation: np.ndarray, state: SimState) -> GoalDistance:
        distance = pose_distance(three_point_delta(goal, goal_orientation, state.end_effector,
                                                   state.end_effector_orientation, offset))
        return GoalDistance(np.linalg.norm(goal - state.end_effector, axis=-1), distance, distance**2, distance / 3)

    return three_points


def reward_terms(cfg: RewardConfig, robot: Robot, obstacles: ObstacleConfig | None = None) -> tuple[RewardTerm, ...]:
    """The terms of r in order (see :class:`RewardConfig`): eq. 2's ``tracking``
    exp(−λ_err‖δx‖²) and ``effort`` −λ_eff‖q̈‖, then ``precision``, ``distance``, ``velocity`` and
    ``action_excess`` (always present, so the logs keep their columns; weight 0 by default), then
    ``joint_limit``, ``posture`` and ``action_rate`` where their weights are not zero (``robot``'s limits, home). With
    obstacles eq. 2's ``obstacle`` −λ_obs Σ_i ψ_i over the links (:func:`jailer.obstacles.obstacle_penalty` of
    the gap of each link's nearest sphere) and,
    with a ``penetration_penalty``, ``penetration``: −penalty on the step a link sphere enters one."""
    lower, upper = np.asarray(robot.joint_lower), np.asarray(robot.joint_upper)
    home, bounded = np.asarray(robot.home, dtype=float), ~np.asarray(robot.continuous)
    terms = [
        RewardTerm("tracking", 1.0, lambda i: np.exp(-cfg.lambda_err * i.distance.distance_squared)),
        RewardTerm("effort", -cfg.lambda_eff, lambda i: np.linalg.norm(i.q_ddot, axis=-1)),
        RewardTerm("precision", cfg.precision_weight,
                   lambda i: np.exp(-cfg.lambda_precision * i.distance.distance_squared)),
        RewardTerm("distance", -cfg.distance_weight, lambda i: i.distance.distance),
        RewardTerm("velocity", -cfg.velocity_weight, lambda i: np.sum(i.state.q_dot**2, axis=-1)),
        RewardTerm("action_excess", -cfg.action_excess_weight,
                   lambda i: np.sum((i.action - np.clip(i.action, -1.0, 1.0))**2, axis=-1)),
    ]
    if cfg.joint_limit_weight > 0:
        terms.append(RewardTerm("joint_limit", -cfg.joint_limit_weight, lambda i: joint_limit_proximity(
            i.state.q, lower, upper, cfg.joint_limit_margin).sum(axis=-1)))
    if cfg.posture_weight > 0:
        terms.append(RewardTerm("posture", -cfg.posture_weight,
                                lambda i: posture_deviation(i.state.q, home, bounded).sum(axis=-1)))
    if cfg.action_rate_weight > 0:
        terms.append(RewardTerm("action_rate", -cfg.action_rate_weight,
                                lambda i: np.sum((np.clip(i.action, -1.0, 1.0) - i.previous_action)**2, axis=-1)))
    if obstacles is not None:
        links, link_index = len(robot.sphere_links), robot.sphere_link_index
        terms.append(RewardTerm("obstacle", -obstacles.lambda_obs,
                                lambda i: obstacle_penalty(per_link_gap(i.obstacle_gap, link_index, links),
                                                           obstacles.d_max).sum(axis=-1)))
        if obstacles.penetration_penalty > 0:
            terms.append(RewardTerm("penetration", -obstacles.penetration_penalty, lambda i: i.entered))
    return tuple(terms)


def joint_limit_proximity(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, margin: float) -> np.ndarray:
    """max(0, 1 − d / margin) per joint (N, n), d the distance (rad) from q to the nearer limit:
    0 farther than ``margin`` from both limits, 1 at a limit; 0 for unbounded (continuous) joints."""
    return np.clip(1.0 - np.minimum(q - lower, upper - q) / margin, 0.0, 1.0)


def posture_deviation(q: np.ndarray, home: np.ndarray, bounded: np.ndarray) -> np.ndarray:
    """|q − q_home| per bounded joint (N, n), 0 for continuous joints (whose angle winds)."""
    return np.where(bounded, np.abs(q - home), 0.0)


def evaluate_rewards(terms: Sequence[RewardTerm], inputs: RewardInputs) -> dict[str, np.ndarray]:
    """Each term of r by name, in order, signed as it enters the sum (N,) each."""
    return {term.name: term(inputs) for term in terms}


def total_reward(terms: dict[str, np.ndarray]) -> np.ndarray:
    """The reward r of eq. 2 (plus the suite's extra terms): the sum of the terms in order."""
    return np.sum(np.stack(list(terms.values())), axis=0)
