"""Resolved-rate reaching with link-sphere repulsion: an analytic obstacle-avoiding controller.

Not in the paper (whose obstacle-aware controller is the learned policy): a reference for Table II
that sees what the policy's inputs d_i describe (the link spheres and the obstacles), acting in the
policy's own action space (velocity mode: q̇_d through the joint PD of eq. 1), and the teacher that
the obstacle-aware policy can be distilled from (``training.distill``).

Per arm and control period, with x the end-effector point, J its position Jacobian, c_l the centre
of link sphere l, J_l its Jacobian, g_l the signed gap to its nearest obstacle and u_l the unit
vector from that obstacle's centre to c_l:

    ẋ_r = κ (x_d − x), its length capped at v_max                          (reaching)
    ẋ_l = v_rep (1 − g_l / ρ) along u_l, for each link with g_l < ρ          (repulsion "push")
    ẋ_l = −ξ (g_l − g_s) / (ρ − g_s) along u_l                               (repulsion "damper")

q̇_d solves, by damped least squares (damping λ), J q̇ = ẋ_r together with the rows
w_l u_lᵀ J_l q̇ = w_l ẋ_l, w_l = w (1 − g_l / ρ), of the links that the reaching motion alone would
not move away from their obstacle at least that fast (a one-step active set: ẋ_l is a lower bound
on the speed away, not a speed to hold), plus the null-space pull −α (I − J⁺J) f toward home
(f = q − q_home, as in the OSC baselines). For a pose goal (jailer/pose.py) the reaching rows are
those of the three hand points, J_k q̇ = κ δp_k (:func:`pose_task`). "push" drives every link
within ρ away, so an arm at rest at a goal near an obstacle is pushed off it (by about ρ − g_l).
"damper" is the velocity damper of Faverjon and Tournassoud (ICRA 1987): it only caps the speed
of approach, at ξ on entering ρ and falling linearly to zero at the safety gap g_s (inside g_s it
pushes away), so an arm may rest anywhere farther than g_s from the obstacles, at a goal near one
too. Near an
obstacle the weighted rows dominate and the hand slides around it; an obstacle centred on the line
to the goal is a saddle of this field, which the rest of the arm's motion usually breaks. The
default gains were set once, before any Table II trial was run, and are not tuned on them.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from jailer.controllers.osc import _null_space_force
from jailer.controllers.policy import PolicyController
from jailer.obstacles import NearestObstacles, ObstacleConfig, nearest_obstacles
from jailer.pose import three_point_delta
from jailer.robots import Robot
from jailer.sim import BulletWorld, SimState


class AvoidanceGains(BaseModel):
    """Gains of :func:`avoidance_q_dot` (κ 1/s, speeds m/s, ρ and λ m, α 1/s)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    kappa: float = Field(4.0, gt=0)
    max_speed: float = Field(0.5, gt=0)
    influence: float = Field(0.10, gt=0, description="ρ: the gap at which the repulsion starts")
    repulsion_speed: float = Field(0.5, ge=0)
    weight: float = Field(10.0, ge=0)
    damping: float = Field(0.02, ge=0)
    alpha: float = Field(0.5, ge=0)
    repulsion: Literal["push", "damper"] = Field(
        "push", description="push: move away at v_rep (1 − g/ρ); damper: approach at most ξ (g − g_s)/(ρ − g_s)")
    safety_gap: float = Field(0.01, ge=0, description="g_s (m) of the damper: the gap at which approach stops")
    approach_speed: float = Field(0.2, gt=0, description="ξ (m/s) of the damper: the approach speed allowed at ρ")
    limit_clamp: float = Field(0.0, ge=0, description="rad: a bounded joint within this of a limit that q̇_d drives "
                               "further into it is clamped (held still) and the law re-solved without it; 0: never")

    @model_validator(mode="after")
    def _safety_gap_inside_influence(self) -> AvoidanceGains:
        if self.repulsion == "damper" and self.safety_gap >= self.influence:
            raise ValueError(f"safety_gap ({self.safety_gap} m) must be below influence ({self.influence} m)")
        return self


def avoidance_q_dot(
    gains: AvoidanceGains,
    robot: Robot,
    state: SimState,
    goal: np.ndarray,
    jacobians: np.ndarray,
    nearest: NearestObstacles | None,
    task: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """q̇_d (N, n) of the module's law from the state, the goals (N, 3), the Jacobians (N, 1 + L, 3, n)
    of :meth:`jailer.sim.BulletWorld.jacobians` and each link sphere's nearest obstacle (None: none).
    ``task`` (rows (N, m, n), targets (N, m)) replaces the reaching rows J q̇ = ẋ_r, e.g. by the
    pose rows of :func:`pose_task`."""
    g = gains
    if task is None:
        x_dot_r = _capped(g, goal - state.end_effector)
        jacobian = jacobians[:, 0]
    else:
        jacobian, x_dot_r = task
    free = np.ones(jacobian.shape[::2], dtype=bool)
    while True:
        q_dot = _law(g, robot, state.q, jacobian, x_dot_r, jacobians, nearest, free)
        if g.limit_clamp == 0:
            return q_dot
        pushing = _into_limits(robot, state.q, q_dot, g.limit_clamp) & free
        if not pushing.any():
            return q_dot
        free &= ~pushing


def _law(g: AvoidanceGains, robot: Robot, q: np.ndarray, jacobian: np.ndarray, x_dot_r: np.ndarray,
         jacobians: np.ndarray, nearest: NearestObstacles | None, free: np.ndarray) -> np.ndarray:
    """The law of :func:`avoidance_q_dot` with only the ``free`` (N, n) joints moving: the others'
    columns of every row are zero, and so are their q̇ and null-space pull."""
    jacobian = jacobian * free[:, None, :]
    pinv = np.linalg.pinv(jacobian)
    projector = np.eye(robot.num_joints) - pinv @ jacobian
    null_space = -g.alpha * free * np.einsum("nij,nj->ni", projector, _null_space_force(robot, q))
    q_dot = _damped_solve(jacobian, x_dot_r, g.damping) + null_space
    if nearest is None:
        return q_dot
    for i in np.flatnonzero((nearest.gap < g.influence).any(axis=-1)):
        rows, targets = _repulsion_rows(g, i, q_dot[i], jacobians, nearest)
        if rows:
            a = np.vstack([jacobian[i], *rows])[None] * free[i]
            b = np.concatenate([x_dot_r[i], *targets])[None]
            q_dot[i] = _damped_solve(a, b, g.damping)[0] + null_space[i]
    return q_dot


def _into_limits(robot: Robot, q: np.ndarray, q_dot: np.ndarray, margin: float) -> np.ndarray:
    """(N, n): the bounded joints within ``margin`` (rad) of a limit that ``q_dot`` drives further into it."""
    lower, upper = np.asarray(robot.joint_lower), np.asarray(robot.joint_upper)
    return ((q - lower < margin) & (q_dot < 0)) | ((upper - q < margin) & (q_dot > 0))


def pose_task(gains: AvoidanceGains, state: SimState, goal: np.ndarray, goal_orientation: np.ndarray,
              offset: float, point_jacobians: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The law's reaching rows for a pose goal: J_k q̇ = κ δp_k for the three points p_k = o + L R e_k
    of the hand frame (:func:`jailer.pose.three_point_delta`, L = ``offset``; ``point_jacobians``
    (N, 3, 3, n) their Jacobians, :meth:`jailer.sim.BulletWorld.jacobians` with ``hand_points`` L·I),
    each point's target capped at v_max. The paper's pose δx (Sec. II-B) driven to zero at the rate
    κ of the position law: an offset δ of the hand moves all three points by δ, a turn only the
    points. Returns the rows (N, 9, n) and targets (N, 9) for :func:`avoidance_q_dot`'s ``task``."""
    delta = three_point_delta(goal, goal_orientation, state.end_effector, state.end_effector_orientation, offset)
    n = len(delta)
    return point_jacobians.reshape(n, 9, -1), _capped(gains, delta).reshape(n, 9)


def _capped(g: AvoidanceGains, delta: np.ndarray) -> np.ndarray:
    """κ δ (..., 3), each vector's length capped at v_max."""
    x_dot = g.kappa * delta
    speed = np.linalg.norm(x_dot, axis=-1, keepdims=True)
    return x_dot * np.minimum(1.0, g.max_speed / np.maximum(speed, 1e-12))


def avoidance_filter(gains: AvoidanceGains, nominal: np.ndarray, jacobians: np.ndarray,
                     nearest: NearestObstacles | None) -> np.ndarray:
    """The smallest change (damped least squares) of another controller's q̇_d ``nominal`` (N, n) that
    meets the repulsion rows of :func:`avoidance_q_dot` taken against it: a safety filter that leaves
    the command alone wherever no link sphere is within ρ of an obstacle."""
    q_dot = nominal.copy()
    if nearest is None:
        return q_dot
    for i in np.flatnonzero((nearest.gap < gains.influence).any(axis=-1)):
        rows, targets = _repulsion_rows(gains, i, nominal[i], jacobians, nearest)
        if rows:
            a, b = np.vstack(rows), np.concatenate(targets)
            q_dot[i] += _damped_solve(a[None], (b - a @ nominal[i])[None], gains.damping)[0]
    return q_dot


def _repulsion_rows(g: AvoidanceGains, i: int, reference: np.ndarray, jacobians: np.ndarray,
                    nearest: NearestObstacles) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Arm ``i``'s weighted rows w_l u_lᵀ J_l and targets w_l ẋ_l for the links within ρ of an
    obstacle that ``reference`` (n,) does not already move away from it at least that fast."""
    rows, targets = [], []
    for k in np.flatnonzero(nearest.gap[i] < g.influence):
        away = -nearest.offset[i, k] / max(float(np.linalg.norm(nearest.offset[i, k])), 1e-9)
        closeness = 1.0 - nearest.gap[i, k] / g.influence
        row = away @ jacobians[i, 1 + k]
        wanted = _speed_away(g, float(nearest.gap[i, k]))
        if row @ reference < wanted:
            rows.append(g.weight * closeness * row[None])
            targets.append(np.array([g.weight * closeness * wanted]))
    return rows, targets


def _speed_away(g: AvoidanceGains, gap: float) -> float:
    """The least speed ẋ_l (m/s) of a link sphere away from its obstacle at ``gap`` (negative: the
    most speed of approach) of the module's two repulsion laws."""
    if g.repulsion == "push":
        return g.repulsion_speed * (1.0 - gap / g.influence)
    return -g.approach_speed * (gap - g.safety_gap) / (g.influence - g.safety_gap)


def _damped_solve(a: np.ndarray, b: np.ndarray, damping: float) -> np.ndarray:
    """Damped least squares per row of the batch: aᵀ (a aᵀ + λ² I)⁻¹ b, a (N, m, n), b (N, m)."""
    m = a.shape[1]
    gram = a @ np.swapaxes(a, 1, 2) + damping**2 * np.eye(m)
    return np.einsum("nmj,nm->nj", a, np.linalg.solve(gram, b[..., None])[..., 0])


def law_jacobians(world: BulletWorld, q: np.ndarray, gains: AvoidanceGains,
                  nearest: NearestObstacles | None, hand_points: np.ndarray | None = None) -> np.ndarray:
    """The Jacobians the law reads: the hand's and those of the link spheres within ρ of an obstacle
    (:meth:`jailer.sim.BulletWorld.jacobians`, the others NaN; all of them without obstacles), then
    those of ``hand_points`` (the pose rows' points)."""
    return world.jacobians(q, None if nearest is None else nearest.gap < gains.influence, hand_points)


def _world_nearest(state: SimState, world: BulletWorld) -> NearestObstacles | None:
    """Each link sphere's nearest obstacle body of ``world`` (None: the world has no obstacles)."""
    if world.obstacle_spec is None or state.link_spheres is None:
        return None
    return nearest_obstacles(state.link_spheres, world.sphere_radii, world.obstacle_centers,
                             world.obstacle_spec.radius, world.obstacle_active)


class RepulsiveRateControl:
    """The module's law as a Table II controller (velocity mode; the world's real obstacle spheres)."""

    control_mode = "velocity"

    def __init__(self, robot: Robot, dt: float = 0.01, gains: AvoidanceGains | dict | None = None) -> None:
        self.robot = robot
        self.dt = dt
        self.gains = gains if isinstance(gains, AvoidanceGains) else AvoidanceGains(**(gains or {}))

    def reset(self, state: SimState, goal: np.ndarray) -> None:
        pass

    def command(self, state: SimState, goal: np.ndarray, world: BulletWorld) -> np.ndarray:
        """q̇_d (N, n) of the arms still in the simulation; zero for the retired ones (settled trials,
        :meth:`jailer.sim.BulletWorld.retire`), whose law is not solved."""
        q_dot = np.zeros_like(state.q)
        live = world.live()
        if len(live) == 0:
            return q_dot
        nearest = _world_nearest(state, world)
        jacobians = law_jacobians(world, state.q, self.gains, nearest)[live]
        nearest = None if nearest is None else nearest.rows(live)
        q_dot[live] = avoidance_q_dot(self.gains, self.robot, state.rows(live), goal[live], jacobians, nearest)
        return q_dot


class FilteredPolicy(PolicyController):
    """A policy export (see :class:`PolicyController`) guarded near obstacles: ``mode="filter"`` passes
    its q̇_d through :func:`avoidance_filter`; ``mode="switch"`` hands the arm to
    :func:`avoidance_q_dot` while any link sphere is within ρ of an obstacle."""

    def __init__(self, robot: Robot, policy_file: str, obstacles: ObstacleConfig | dict | None = None,
                 gains: AvoidanceGains | dict | None = None, mode: str = "filter") -> None:
        super().__init__(robot, policy_file, obstacles)
        self.gains = gains if isinstance(gains, AvoidanceGains) else AvoidanceGains(**(gains or {}))
        self.mode = mode

    def command(self, state: SimState, goal: np.ndarray, world: BulletWorld) -> np.ndarray:
        nominal = super().command(state, goal, world)
        nearest = _world_nearest(state, world)
        if nearest is None:
            return nominal
        if self.mode == "filter":
            return avoidance_filter(self.gains, nominal, law_jacobians(world, state.q, self.gains, nearest), nearest)
        near = (nearest.gap < self.gains.influence).any(axis=-1)
        analytic = avoidance_q_dot(self.gains, self.robot, state, goal, law_jacobians(world, state.q, self.gains, nearest),
                                   nearest)
        return np.where(near[:, None], analytic, nominal)
