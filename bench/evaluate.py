"""Evaluation: the quick one used while training, and the paper's protocol for the tables.

While training (:func:`rollout_errors`):

The deterministic policy (the Gaussian's mean) drives every evaluation robot from home through
``rollouts`` goals in sequence, each for the evaluation rollout length; the error of a rollout is
‖δx‖ at its end. Goals come from a generator re-seeded at every call, so every evaluation of a run
sees the same goals and the curves of Fig. 3 are comparable over time.

The paper's protocol (:func:`make_trials`, :func:`run_trials`): a trial is a start and a goal drawn
uniformly in the final region; the arm is put at rest at an IK solution for the start; the
controller runs until the arm settles (‖q̇‖ below ``settle_speed`` for ``settle_hold_s``) or
``max_time_s`` passes. Recorded per trial: the error when it settled (or at the cap), success@1cm,
whether it settled, and the completion time: the time after which the error stayed below 1 cm.
"""

from __future__ import annotations

import hashlib
import multiprocessing as mp
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from bench.logging import RolloutLogger, StepRecord
from bench.suite import ProtocolConfig, Suite
from jailer.controllers import make_controller
from jailer.env import EndedRollouts, EnvConfig, ReachingEnv
from jailer.env.config import START_SHARE_FIELDS
from jailer.obstacles import (
    ObstacleConfig,
    ObstaclePlacementError,
    crosses_segment,
    link_obstacle_vectors,
    place_obstacles,
    with_radii,
)
from jailer.processes import stop_signal_pool
from jailer.robots import Robot, get_robot
from jailer.sim import (
    BulletWorld,
    InterfaceConfig,
    ObstacleBodies,
    RobotInterface,
    TorqueWorld,
    solve_inverse_kinematics,
)
from jailer.workspaces import Region

SUCCESS_RADIUS_M = 0.01
SUCCESS_RADII_CM = (5.0, 2.0, 1.0, 0.5)
"""Success is reported at several radii so that the figures compare with rl_reach's (50 … 0.5 mm)."""
IK_CHUNK = 50
OBSTACLE_SPACING_M = 3.0
"""Robots of an obstacle world stand this far apart, so no arm reaches another's obstacles."""


def chained_env_config(env_cfg: EnvConfig, **update) -> EnvConfig:
    """The environment settings of an evaluation of sequential goals (the robots table, the region
    evaluations): ``env_cfg`` with ``update`` and no training starts (``start_*_share`` 0), so each
    goal's rollout starts where the last one ended, as the protocol says, and no start draw shifts
    the goals of the seeded generator."""
    return env_cfg.model_copy(update={**update, **dict.fromkeys(START_SHARE_FIELDS, 0.0)})


def rollout_outcomes(
    env: ReachingEnv, policy: Callable, region: Region, rollouts: int, seed: int
) -> EndedRollouts:
    """The ended rollouts of ``rollouts`` sequential goals per robot in ``region``: their errors (m),
    whether a link sphere entered one of the environment's virtual obstacles, for poses the position
    and orientation errors (:class:`jailer.env.EndedRollouts`)."""
    env.set_region(region)
    env.restart(seed)
    obs = env.get_observations()
    with torch.inference_mode():
        for _ in range(rollouts * env.max_episode_length):
            obs, _, _, _ = env.step(policy(obs))
    return env.drain_ended()


def rollout_errors(
    env: ReachingEnv, policy: Callable, region: Region, rollouts: int, seed: int
) -> np.ndarray:
    """End-of-rollout errors (m) of ``rollouts`` sequential goals per robot in ``region``."""
    return rollout_outcomes(env, policy, region, rollouts, seed).error


def summarize(errors: np.ndarray, touched: np.ndarray | None = None) -> dict[str, float]:
    """Mean ± std and median error (cm) and success@1cm of a batch of rollouts (and, given ``touched``,
    the fraction of rollouts in which a link sphere entered an obstacle)."""
    extra = {} if touched is None else {"sphere_collision_rate": float(np.mean(touched)) if len(touched) else 0.0}
    if len(errors) == 0:
        return {"rollouts": 0, "mean_error_cm": float("nan"), "median_error_cm": float("nan"), "success_at_1cm": 0.0,
                **extra}
    return {
        "rollouts": len(errors),
        "mean_error_cm": float(100 * errors.mean()),
        "std_error_cm": float(100 * errors.std(ddof=1)) if len(errors) > 1 else float("nan"),
        "median_error_cm": float(100 * np.median(errors)),
        "success_at_1cm": float(np.mean(errors < SUCCESS_RADIUS_M)),
        **extra,
    }


def pose_summary(position_errors: np.ndarray, orientation_errors_deg: np.ndarray) -> dict[str, float]:
    """The position (cm) and orientation (degrees) errors of pose rollouts: mean, std and median, and
    success@1cm of the position alone."""
    if len(position_errors) == 0:
        return {}
    cm = 100 * position_errors
    return {
        "position_mean_error_cm": float(cm.mean()),
        "position_std_error_cm": float(cm.std(ddof=1)) if len(cm) > 1 else float("nan"),
        "position_median_error_cm": float(np.median(cm)),
        "position_success_at_1cm": float(np.mean(position_errors < SUCCESS_RADIUS_M)),
        "orientation_mean_error_deg": float(orientation_errors_deg.mean()),
        "orientation_std_error_deg": float(orientation_errors_deg.std(ddof=1)) if len(cm) > 1 else float("nan"),
        "orientation_median_error_deg": float(np.median(orientation_errors_deg)),
    }


def sequential_outcomes(suite, policy_file: str | Path, robots: int, goals_per_robot: int, seed: int) -> EndedRollouts:
    """The real-robot tests' protocol (paper, Sec. III-D): ``robots`` arms start at home and reach
    ``goals_per_robot`` goals uniform in the suite's final region one after another, each for
    ``evaluation.rollout_s``, with no resets between goals (only the 0.8 m rule's). The suite's
    ``env.interface`` applies, so a deployment suite scores the policy under its mismatch. Returns
    the ended rollouts, one per goal (:class:`jailer.env.EndedRollouts`)."""
    robot = get_robot(suite.robot)
    cfg = chained_env_config(suite.env, num_robots=robots, rollout_s=suite.evaluation.rollout_s,
                             workers=min(suite.env.workers, robots))
    env = ReachingEnv(robot, cfg, suite.reward, suite.regions[-1], seed=seed, pose=suite.pose)
    exported = torch.jit.load(str(policy_file), map_location="cpu")
    exported.eval()
    try:
        return rollout_outcomes(env, lambda obs: exported(obs["policy"]), suite.regions[-1], goals_per_robot, seed)
    finally:
        env.close()


def sequential_summary(ended: EndedRollouts) -> dict:
    """:func:`summarize` of the end-of-goal errors (and :func:`pose_summary` for poses)."""
    stats = summarize(ended.error)
    if ended.pose_error is not None:
        stats.update(pose_summary(*ended.pose_error))
    return stats


def sequential_evaluation(suite, policy_file: str | Path, robots: int, goals_per_robot: int, seed: int) -> dict:
    """:func:`sequential_summary` of :func:`sequential_outcomes`: the robots table's figures."""
    return sequential_summary(sequential_outcomes(suite, policy_file, robots, goals_per_robot, seed))


def sequential_frame(ended: EndedRollouts) -> pd.DataFrame:
    """One row per goal, in the order the goals ended: the end-of-goal error (cm; poses: the mean
    point distance) and, for poses, the hand's position error (cm) and orientation error (degrees)."""
    columns = {"goal": np.arange(len(ended.error)), "final_error_cm": 100 * ended.error}
    if ended.pose_error is not None:
        columns["position_error_cm"] = 100 * ended.pose_error[0]
        columns["orientation_error_deg"] = ended.pose_error[1]
    return pd.DataFrame(columns)


def sequential_line(frame: pd.DataFrame) -> str:
    """The figures a validation of sequential goals is read by: the end-of-goal error's mean,
    median, success@1cm, 99th percentile and goals above 5 cm (:func:`error_tail`); for poses
    the same of the position error, and the orientation error's mean and median and the share of
    goals within both 1 cm and 5 degrees."""
    def figures(errors_cm: np.ndarray) -> str:
        stats, tail = summarize(errors_cm / 100), error_tail(errors_cm)
        return (f"mean {stats['mean_error_cm']:.2f} cm, median {stats['median_error_cm']:.2f} cm, "
                f"{stats['success_at_1cm']:.1%} within 1 cm, p99 {tail['p99_error_cm']:.2f} cm, "
                f"{tail['trials_above_5cm']} above 5 cm")

    if "orientation_error_deg" not in frame:
        return figures(frame["final_error_cm"].to_numpy())
    position, angle = frame["position_error_cm"].to_numpy(), frame["orientation_error_deg"].to_numpy()
    return (f"position {figures(position)}; orientation mean {angle.mean():.1f}°, median {np.median(angle):.1f}°; "
            f"{np.mean((position < 100 * SUCCESS_RADIUS_M) & (angle < 5.0)):.1%} within 1 cm and 5°")


# --- the paper's evaluation protocol (Table I) ---------------------------------------------------


def check_controller(spec: str, robot: Robot, params: dict, what: str = "--controller") -> None:
    """Raise a one-line :class:`bench.suite.SuiteError` unless ``spec`` names a controller (see
    :func:`jailer.controllers.resolve_controller`) that can be built for ``robot`` with ``params``:
    checked once, before any trial."""
    from bench.suite import SuiteError
    from jailer.controllers import ControllerSpecError, resolve_controller

    try:
        cls = resolve_controller(spec)
    except ControllerSpecError as exc:
        raise SuiteError(f"{what} {exc}") from None
    try:
        cls(robot=robot, **params)
    except Exception as exc:  # noqa: BLE001 - whatever the user's constructor raises, it cannot run the trials
        shown = ", ".join(["robot=…", *(f"{k}=…" for k in params)])
        reason = (str(exc).strip().splitlines() or [""])[0][:160]
        raise SuiteError(f"{what} {spec!r}: {cls.__name__}({shown}) raised {type(exc).__name__}: {reason}") from None


def file_stem(spec: str) -> str:
    """A controller spec as a file-name part (``pkg.module:Class`` → ``pkg.module-Class``)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", spec)


def check_policy_export(policy_file: str | Path, suite, what: str = "--policy") -> None:
    """Raise a one-line :class:`bench.suite.SuiteError` unless ``policy_file`` is a TorchScript or
    ONNX policy that takes ``suite``'s observation (its robot, with the obstacle or pose inputs
    the suite has) and returns one q̇_d per joint: checked on a zero observation before any trial."""
    from bench.suite import SuiteError
    from jailer.env import observation_size

    path = Path(policy_file)
    robot = get_robot(suite.robot)
    obstacles, pose = suite.obstacles is not None, suite.pose is not None
    width = observation_size(robot, suite.obstacles, pose)
    inputs = ("with obstacle inputs" if obstacles else
              "with pose inputs" if pose else "without obstacle inputs")
    expected = f"suite '{suite.name}' ({suite.robot}, {robot.num_joints} joints, {inputs}) gives {width}"
    if not path.is_file():
        raise SuiteError(f"{what} {path}: no such policy file")
    if path.suffix == ".onnx":
        _check_onnx_policy(path, width, robot.num_joints, expected, what)
        return
    try:
        module = torch.jit.load(str(path), map_location="cpu")
    except Exception as exc:  # noqa: BLE001 - torch raises RuntimeError, ValueError, pickle errors, … for foreign files
        reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:120]
        raise SuiteError(f"{what} {path}: not a TorchScript policy export (a run folder's policy.pt): "
                         f"{reason}") from None
    declared = [t.shape[-1] for t in module.state_dict().values() if t.dim() == 2]
    if declared and declared[0] != width:
        raise SuiteError(f"{what} {path}: the policy takes {declared[0]} inputs, but {expected}; "
                         "was it trained for another robot or with other inputs?")
    try:
        with torch.inference_mode():
            action = module(torch.zeros(2, width))
    except Exception as exc:  # noqa: BLE001 - whatever the scripted module raises, the answer is the same
        raise SuiteError(f"{what} {path}: the policy does not accept the observation: {expected} "
                         f"({type(exc).__name__})") from None
    if not isinstance(action, torch.Tensor) or tuple(action.shape) != (2, robot.num_joints):
        shape = tuple(action.shape[1:]) if isinstance(action, torch.Tensor) else type(action).__name__
        raise SuiteError(f"{what} {path}: the policy returns {shape} per observation, "
                         f"robot {suite.robot} needs ({robot.num_joints},)")


def _check_onnx_policy(path: Path, width: int, joints: int, expected: str, what: str) -> None:
    """:func:`check_policy_export` for an ONNX file: one input (batch, ``width``) with a free batch
    axis, one output of ``joints`` actions per observation."""
    from bench.suite import SuiteError

    try:
        import onnxruntime
    except ImportError:
        raise SuiteError(f"{what} {path}: ONNX policies need onnxruntime: pip install jailer-bench[onnx]") from None
    try:
        session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    except Exception as exc:  # noqa: BLE001 - onnxruntime raises its own exception types for foreign files
        reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:120]
        raise SuiteError(f"{what} {path}: not an ONNX model onnxruntime can run: {reason}") from None
    inputs = session.get_inputs()
    if len(inputs) != 1 or len(inputs[0].shape) != 2:
        shapes = ", ".join(f"{i.name} {i.shape}" for i in inputs)
        raise SuiteError(f"{what} {path}: a policy has one input of shape (batch, observation); this one has {shapes}")
    batch, declared = inputs[0].shape
    if isinstance(declared, int) and declared != width:
        raise SuiteError(f"{what} {path}: the policy takes {declared} inputs, but {expected}; "
                         "was it trained for another robot or with other inputs?")
    if isinstance(batch, int):
        raise SuiteError(f"{what} {path}: the batch axis is fixed at {batch}; the protocol runs many arms at once, "
                         "so export it with a dynamic batch axis")
    try:
        action = session.run(None, {inputs[0].name: np.zeros((2, width), dtype=np.float32)})[0]
    except Exception as exc:  # noqa: BLE001 - whatever the graph raises, it cannot take the observation
        raise SuiteError(f"{what} {path}: the policy does not accept the observation: {expected} "
                         f"({type(exc).__name__})") from None
    if action.shape != (2, joints):
        raise SuiteError(f"{what} {path}: the policy returns {tuple(action.shape[1:])} per observation, "
                         f"the robot needs ({joints},)")


@dataclass(frozen=True)
class Trials:
    """A shared, seeded set of reaching trials: start points and goals uniform in a region, and the
    start configuration solved once by inverse kinematics, so every controller sees the same trials."""

    start_points: np.ndarray
    start_q: np.ndarray
    goals: np.ndarray
    ik_residual: np.ndarray
    seed: int
    obstacles: np.ndarray | None = None
    obstacle_active: np.ndarray | None = None
    obstacle_cfg: ObstacleConfig | None = None

    def __len__(self) -> int:
        return len(self.goals)


BLOCKING_ROUNDS = 50
"""Rounds of new start/goal pairs :func:`make_trials` draws for blocking trials before it gives up."""


def make_trials(
    robot: Robot,
    region: Region,
    n: int,
    seed: int,
    obstacles: ObstacleConfig | None = None,
    obstacle_count: int = 0,
    placement: Region | None = None,
    turned_starts: bool = False,
    blocking: bool = False,
) -> Trials:
    """Draw ``n`` (start, goal) pairs uniformly in ``region`` and solve each start by damped least
    squares IK (see :func:`jailer.sim.solve_inverse_kinematics`).

    ``turned_starts`` (an arm with ``robot.base_yaw``, for trials over 360°): each start is solved
    turned about z to azimuth 0 and the solution turned back by the base joint, so that every start
    posture is one the arm has at the centre of its region, only rotated.

    With ``obstacles``, each trial also gets exactly ``obstacle_count`` spheres uniform in
    ``placement``, clear of the start point, the goal and the start configuration's link spheres
    by ``obstacles.clearance`` (the training rule, :func:`jailer.obstacles.place_obstacles`; the
    paper's uniform placement whatever the suite's ``blocking_share``). ``blocking``: the first
    obstacle of each trial is placed across the straight start–goal segment instead (the other
    ones stay uniform); a pair for which no blocking centre keeps the clearance (a short segment,
    an arm lying along it) is dropped, and new pairs are drawn from the same generator until ``n``
    trials have a blocking obstacle.
    """
    rng = np.random.default_rng(seed)
    if obstacles is None:
        return Trials(*_solve_starts(robot, region, n, rng, turned_starts)[:4], seed)
    if blocking and obstacle_count < 1:
        raise ValueError("blocking trials need at least one obstacle")
    cfg = obstacles.model_copy(update={"count_max": obstacle_count, "count_min": obstacle_count,
                                       "blocking_share": 0.0})
    radii = np.array([s.radius for s in robot.link_spheres])
    parts = []
    have = 0
    for _ in range(BLOCKING_ROUNDS if blocking else 1):
        m = n - have
        start_points, start_q, goals, residual, spheres = _solve_starts(robot, region, m, rng, turned_starts)
        mask = None
        if blocking:
            mask = np.zeros((m, obstacle_count), dtype=bool)
            mask[:, 0] = True
        centers, active = place_obstacles(rng, cfg, placement or region, np.full(m, obstacle_count),
                                          start_points, goals, spheres, radii, blocking=mask)
        keep = np.ones(m, dtype=bool)
        if blocking:
            keep = crosses_segment(centers[:, :1], cfg.radius, start_points, goals)[:, 0]
        parts.append(tuple(a[keep] for a in (start_points, start_q, goals, residual, centers, active)))
        have += int(keep.sum())
        if have == n:
            break
    else:
        raise ObstaclePlacementError(f"could not draw {n} trials whose first obstacle crosses the start-goal "
                                     f"segment in {BLOCKING_ROUNDS} rounds (found {have}); lower "
                                     "obstacles.radius or obstacles.clearance, or protocol.blocking_trials")
    joined = [np.concatenate(column) for column in zip(*parts)]
    return Trials(*joined[:4], seed, joined[4], joined[5], cfg)


def _solve_starts(robot: Robot, region: Region, n: int, rng: np.random.Generator, turned_starts: bool
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``n`` start points and goals uniform in ``region``, the IK start configurations, their
    residuals and their link-sphere centres (see :func:`make_trials`)."""
    start_points = region.sample(rng, n)
    goals = region.sample(rng, n)
    start_q = np.empty((n, robot.num_joints))
    residual = np.empty(n)
    spheres = np.empty((n, len(robot.link_spheres), 3))
    # pybullet's per-body calls slow down with the number of bodies in a world: solve in chunks.
    azimuth = np.arctan2(start_points[:, 1], start_points[:, 0]) if turned_starts else np.zeros(n)
    c, s = np.cos(-azimuth), np.sin(-azimuth)
    targets = np.stack([c * start_points[:, 0] - s * start_points[:, 1], s * start_points[:, 0] + c * start_points[:, 1],
                        start_points[:, 2]], axis=-1) if turned_starts else start_points
    for a in range(0, n, IK_CHUNK):
        b = min(a + IK_CHUNK, n)
        world = BulletWorld(robot, b - a, spacing=0.0, link_spheres=True)
        try:
            start_q[a:b], residual[a:b] = solve_inverse_kinematics(world, targets[a:b], rng)
            if turned_starts:
                joint, sign = robot.base_yaw
                start_q[a:b, joint] += sign * azimuth[a:b]
                world.reset(np.arange(b - a), start_q[a:b])
            spheres[a:b] = world.read().link_spheres
        finally:
            world.close()
    return start_points, start_q, goals, residual, spheres


@dataclass(frozen=True)
class BatchScene:
    """The static obstacles of a batch's trials: centres (B, K, 3), active slots (B, K)."""

    centers: np.ndarray
    active: np.ndarray
    cfg: ObstacleConfig


@dataclass(frozen=True)
class BatchLog:
    """Where a batch logs every step: the MCAP file, the suite text it records, the batch's first
    trial index (the rollout numbers) and the curriculum region it reports."""

    path: Path
    suite_text: str
    first_trial: int
    region: int


@dataclass(frozen=True)
class BatchTask:
    """One batch of one job's trials, as a pool worker receives it (:func:`_run_batch`)."""

    robot_name: str
    kind: str
    params: dict
    start_q: np.ndarray
    goals: np.ndarray
    scene: BatchScene | None
    protocol: ProtocolConfig
    dt: float
    log: BatchLog | None


@dataclass(frozen=True)
class BatchResult:
    """What a worker returns for one batch (:func:`_run_batch`): one entry per trial of the batch
    for each per-trial column of the trial frame, the batch's contact events (:class:`ContactEvents`,
    trials numbered within the batch) and the seconds the batch took."""

    columns: dict[str, np.ndarray]
    events: np.ndarray
    worker_s: float


@dataclass(frozen=True)
class TrialResults:
    """One controller on one set of trials (:func:`run_trials`): one row per trial (``frame``), one
    row per contact event with its force ratio (``contact_events``, see :func:`contact_event_frame`)
    and the seconds its batches took in their workers."""

    frame: pd.DataFrame
    contact_events: pd.DataFrame
    worker_s: float


def _run_batch(task: BatchTask) -> BatchResult:
    """One batch of trials in one world (runs in a worker process)."""
    kind, start_q, goals, scene, protocol, dt = task.kind, task.start_q, task.goals, task.scene, task.protocol, task.dt
    torch.set_num_threads(1)
    robot = get_robot(task.robot_name)
    controller = make_controller(kind, robot=robot, **task.params)
    world_class = TorqueWorld if controller.control_mode == "torque" else BulletWorld
    interface_cfg = getattr(protocol, "interface", None) or InterfaceConfig()
    # The sensor-noise stream of a batch is keyed by the protocol seed and the batch's start angles.
    digest = int.from_bytes(hashlib.sha256(np.ascontiguousarray(start_q).tobytes()).digest()[:4], "little")
    interface = RobotInterface(interface_cfg, np.random.default_rng([protocol.seed, 2, digest]))
    gains = {"position_gain_scale": interface_cfg.position_gain_scale}
    if scene is None:
        # All arms at the origin (they have no collision geometry): pybullet reports link positions in
        # single precision in the world frame, so a trial's numbers would otherwise depend on its batch.
        # An obstacle-aware policy still reads its link spheres: with no obstacle every d_i is the
        # "no obstacle" input it was trained with (jailer.obstacles.observed_vectors).
        spheres = {"link_spheres": True} if getattr(controller, "obstacles", None) is not None else {}
        world = world_class(robot, len(goals), dt=dt, spacing=0.0, **gains, **spheres)
    else:
        # Obstacles are static bodies and the arms have their collision geometry, so the arms stand
        # apart; a trial's numbers then depend (at float32 rounding) on its place in the batch.
        cfg = scene.cfg
        world = world_class(robot, len(goals), dt=dt, spacing=OBSTACLE_SPACING_M, geometry="collision",
                            link_spheres=True,
                            obstacles=ObstacleBodies(scene.centers.shape[1], cfg.radius, cfg.friction), **gains)
        world.set_obstacles(np.arange(len(goals)), scene.centers, scene.active)
    logger = None
    log = task.log
    if log is not None:
        region = log.region
        logger = RolloutLogger(log.path, robot, log.suite_text, {"phase": "evaluation", "controller": kind,
                                                                 "first_trial": log.first_trial},
                               base_positions=np.zeros((len(goals), 3)))
        trial_ids = log.first_trial + np.arange(len(goals))
        velocity_mode = controller.control_mode == "velocity"
        spheres = None if scene is None else with_radii(scene.centers, np.where(scene.active, scene.cfg.radius, 0.0))

        def on_step(t, state, command, settled_now, capped):
            logger.log(StepRecord(
                step=t, time_s=t * dt, region=region, q=state.q, q_dot=state.q_dot,
                q_dot_desired=command if velocity_mode else np.zeros_like(command), end_effector=state.end_effector,
                goal=goals, reward=np.zeros(len(goals)), reward_terms={}, done=settled_now | capped,
                reset=np.zeros(len(goals), dtype=bool), time_out=capped, rollout=trial_ids, obstacles=spheres,
                link_obstacle_vectors=None if scene is None else _link_vectors(world, state, scene.cfg),
                link_spheres=None if scene is None else with_radii(state.link_spheres, world.sphere_radii),
                contact_points=None if scene is None else world.contact.point,
            ))
    started = time.perf_counter()
    try:
        columns, events = _simulate(world, controller, start_q, goals, protocol, dt,
                                    on_step if logger is not None else None, interface)
        return BatchResult(columns, events, time.perf_counter() - started)
    finally:
        if logger is not None:
            logger.close()
        world.close()


def _link_vectors(world: BulletWorld, state, cfg: ObstacleConfig) -> np.ndarray:
    return link_obstacle_vectors(state.link_spheres, world.sphere_radii, world.obstacle_centers, cfg.radius,
                                 world.obstacle_active)[0]


class ContactEvents:
    """Contact events of a batch of trials, from :attr:`jailer.sim.BulletWorld.contact`.

    An event is a maximal run of consecutive control periods in which a robot touches one of its
    obstacles (a contact point at distance ≤ 0). Its force ratio is F_n / F_t, with F_n the sum of
    the normal forces and F_t the sum of the friction-force magnitudes, both over every contact
    point of every physics substep of the event. Only contact while a trial runs (before it
    settles) counts.
    """

    def __init__(self, n: int) -> None:
        self.normal = np.zeros(n)
        self.tangential = np.zeros(n)
        self.length = np.zeros(n, dtype=int)
        self.start = np.zeros(n, dtype=int)
        self.contact_steps = np.zeros(n, dtype=int)
        self.first_contact_step = np.full(n, -1)
        self.events: list[tuple[int, int, int, float, float]] = []

    def update(self, t: int, touching: np.ndarray, normal: np.ndarray, tangential: np.ndarray) -> None:
        ended = (self.length > 0) & ~touching
        self._close(np.flatnonzero(ended))
        begun = touching & (self.length == 0)
        self.start[begun] = t
        self.first_contact_step[begun & (self.first_contact_step < 0)] = t
        self.normal[touching] += normal[touching]
        self.tangential[touching] += tangential[touching]
        self.length[touching] += 1
        self.contact_steps[touching] += 1

    def finish(self) -> None:
        self._close(np.flatnonzero(self.length > 0))

    def _close(self, ids: np.ndarray) -> None:
        for i in ids:
            self.events.append((int(i), int(self.start[i]), int(self.length[i]), float(self.normal[i]),
                                float(self.tangential[i])))
        self.normal[ids] = self.tangential[ids] = 0.0
        self.length[ids] = 0

    def table(self) -> np.ndarray:
        """(events, 5): trial, first step, control periods, F_n, F_t."""
        return np.asarray(self.events, dtype=float).reshape(-1, 5)


def _simulate(world, controller, start_q, goals, protocol: ProtocolConfig, dt: float,
              on_step: Callable | None = None, interface: RobotInterface | None = None
              ) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Run one batch of trials; the controller acts on the interface's measurements (the ideal
    interface passes the true state through) and a velocity controller's q̇_d becomes the
    interface's joint reference. Settling, errors and contacts use the true state. Returns the
    per-trial columns and the contact events (:meth:`ContactEvents.table`)."""
    n = len(goals)
    state = world.reset(np.arange(n), start_q)
    interface = interface or RobotInterface(InterfaceConfig(), np.random.default_rng(0))
    measured = interface.reset(state)
    velocity_mode = controller.control_mode == "velocity"
    controller.reset(measured, goals)
    steps = round(protocol.max_time_s / dt)
    hold = max(1, round(protocol.settle_hold_s / dt))
    still = np.zeros(n, dtype=int)
    settled_step = np.full(n, -1)
    final_error = np.full(n, np.nan)
    last_above = np.zeros(n, dtype=int)
    contacts = ContactEvents(n)
    for t in range(1, steps + 1):
        command = controller.command(measured, goals, world)
        if velocity_mode:
            limits = world.velocity_limits
            state = world.step(command, interface.reference(np.clip(command, -limits, limits), dt))
        else:
            state = world.step(command)
        measured = interface.measure(state)
        error = np.linalg.norm(goals - state.end_effector, axis=-1)
        active = settled_step < 0
        contact = world.contact
        contacts.update(t, contact.touching & active, contact.normal, contact.tangential)
        still = np.where(np.linalg.norm(state.q_dot, axis=-1) < protocol.settle_speed, still + 1, 0)
        last_above[active & (error >= SUCCESS_RADIUS_M)] = t
        newly = active & (still >= hold)
        settled_step[newly] = t
        final_error[newly] = error[newly]
        if on_step is not None:
            on_step(t, state, command, newly, active & ~newly & (t == steps))
        if newly.any():
            # A settled trial is over: nothing of it is measured any more, so its arm leaves the
            # simulation (most trials settle long before the slowest of their batch).
            world.retire(np.flatnonzero(newly))
        if not active.any():
            break
    contacts.finish()
    unsettled = settled_step < 0
    final_error[unsettled] = error[unsettled]
    end_step = np.where(unsettled, t, settled_step)
    success = final_error < SUCCESS_RADIUS_M
    return {
        "final_error_m": final_error,
        "success": success,
        "settled": ~unsettled,
        "settle_time_s": end_step * dt,
        "completion_time_s": np.where(success, last_above * dt, np.nan),
        "collided": contacts.contact_steps > 0,
        "contact_steps": contacts.contact_steps,
        "first_contact_s": np.where(contacts.first_contact_step >= 0, contacts.first_contact_step * dt, np.nan),
    }, contacts.table()


@dataclass(frozen=True)
class TrialJob:
    """One controller on one set of trials: the arguments of :func:`run_trials`."""

    robot: Robot
    kind: str
    params: dict
    trials: Trials
    protocol: ProtocolConfig
    dt: float = 0.01
    log_dir: Path | None = None
    suite_text: str = ""
    region: int = 0


def run_trials(
    robot: Robot,
    kind: str,
    params: dict,
    trials: Trials,
    protocol: ProtocolConfig,
    dt: float = 0.01,
    log_dir: Path | None = None,
    suite_text: str = "",
    region: int = 0,
) -> TrialResults:
    """Run ``trials`` with one controller (:class:`TrialResults`: one row per trial). Batches of ``protocol.batch`` trials
    run concurrently in ``protocol.workers`` processes (0: in this process). With ``log_dir`` every
    step of every trial goes to ``<log_dir>/<kind>-trials-<first>-<last>.mcap``, the trial index
    as the rollout number."""
    job = TrialJob(robot, kind, params, trials, protocol, dt, log_dir, suite_text, region)
    return run_jobs([job], protocol.workers)[0]


STOP_POLL_S = 0.2
"""How often :func:`run_jobs` looks at its ``stop`` while it waits for a batch."""


class EvaluationStopped(Exception):
    """:func:`run_jobs` was asked to stop (``stop()`` came true) before its last batch: the batches
    running were dropped and the workers ended."""


def run_jobs(jobs: list[TrialJob], workers: int, progress: Callable[[int, int], None] | None = None,
             stop: Callable[[], bool] | None = None) -> list[TrialResults]:
    """The results of :func:`run_trials` for several jobs (the rows of a table), their batches run
    by one pool of ``workers`` processes (0 or 1: in this process). Starting the processes (each
    imports torch, pybullet and the controllers: seconds, more on a busy machine) happens once for
    the whole table instead of once per row, and no worker waits for a row's last batch while
    batches of other rows are left. A batch's numbers do not depend on the process that runs it
    (every batch builds a world of its own: a world restored to a snapshot and reused did not give
    a new world's numbers once its arms had touched obstacles), so each
    result is the one :func:`run_trials` gives for its job alone. ``progress(done, total)`` is
    called as the batches finish (in task order). ``stop`` (a flag a signal handler sets) is looked at
    between batches and every :data:`STOP_POLL_S` while the pool works: once true, the pool's workers
    are ended and :class:`EvaluationStopped` raised."""
    tasks, owner = [], []
    for j, job in enumerate(jobs):
        for task in _batch_tasks(job):
            tasks.append(task)
            owner.append(j)
    parts = []

    def check_stop() -> None:
        if stop is not None and stop():
            raise EvaluationStopped(f"stopped after {len(parts)} of {len(tasks)} batches")

    if workers <= 1 or len(tasks) <= 1:
        for task in tasks:
            check_stop()
            parts.append(_run_batch(task))
            if progress is not None:
                progress(len(parts), len(tasks))
    else:
        with stop_signal_pool(min(workers, len(tasks))) as pool:    # leaving it, also by a stop, ends the workers
            results = pool.imap(_run_batch, tasks, chunksize=1)
            while len(parts) < len(tasks):
                check_stop()
                try:
                    parts.append(results.next(timeout=STOP_POLL_S))
                except mp.TimeoutError:
                    continue
                if progress is not None:
                    progress(len(parts), len(tasks))
    return [_trial_results([p for p, o in zip(parts, owner) if o == j], job) for j, job in enumerate(jobs)]


def _batch_tasks(job: TrialJob) -> list[BatchTask]:
    """The :func:`_run_batch` tasks of a job: its trials in batches of ``protocol.batch``."""
    trials, protocol = job.trials, job.protocol
    tasks = []
    for a in range(0, len(trials), protocol.batch):
        b = min(a + protocol.batch, len(trials))
        log = None
        if job.log_dir is not None:
            log = BatchLog(Path(job.log_dir) / f"{file_stem(job.kind)}-trials-{a:04d}-{b - 1:04d}.mcap",
                           job.suite_text, a, job.region)
        scene = None
        if trials.obstacles is not None:
            scene = BatchScene(trials.obstacles[a:b], trials.obstacle_active[a:b], trials.obstacle_cfg)
        tasks.append(BatchTask(job.robot.name, job.kind, job.params, trials.start_q[a:b], trials.goals[a:b], scene,
                               protocol, job.dt, log))
    return tasks


def _trial_results(parts: list[BatchResult], job: TrialJob) -> TrialResults:
    """A job's batch results joined, one row per trial in trial order."""
    frame = pd.DataFrame({k: np.concatenate([p.columns[k] for p in parts]) for k in parts[0].columns})
    frame.insert(0, "trial", np.arange(len(frame)))
    frame["final_error_cm"] = 100 * frame.pop("final_error_m")
    offsets = np.cumsum([0] + [len(p.columns["final_error_m"]) for p in parts[:-1]])
    events = np.concatenate([p.events + [off, 0, 0, 0, 0] for p, off in zip(parts, offsets, strict=True)])
    return TrialResults(frame, contact_event_frame(events, job.dt), float(sum(p.worker_s for p in parts)))


def contact_event_frame(events: np.ndarray, dt: float) -> pd.DataFrame:
    """One row per contact event (see :class:`ContactEvents`) with its force ratio F_n / F_t (NaN
    when no friction force acted: the ratio is then undefined)."""
    frame = pd.DataFrame(events, columns=["trial", "start_step", "periods", "normal_force_sum_n", "tangential_force_sum_n"])
    frame = frame.astype({"trial": int, "start_step": int, "periods": int})
    frame["start_s"] = frame.pop("start_step") * dt
    frame["duration_s"] = frame["periods"] * dt
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = frame["normal_force_sum_n"] / frame["tangential_force_sum_n"]
    frame["force_ratio"] = ratio.where(frame["tangential_force_sum_n"] > 0)
    return frame


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval (no continuity correction) of a binomial proportion, from
    ``scipy.stats.binomtest``; NaN for no trials."""
    from scipy.stats import binomtest

    if n == 0:
        return (float("nan"), float("nan"))
    interval = binomtest(int(successes), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return (float(interval.low), float(interval.high))


def table2_row(results: TrialResults) -> dict[str, float]:
    """The Table II figures of one controller's obstacle trials: collision-free fraction, force
    ratio mean ± std over contact events, final error and success@1cm, over all trials and over
    the collision-free ones ('free': the precision of the trials that avoided every obstacle)."""
    frame, events = results.frame, results.contact_events
    clear = frame[~frame["collided"].astype(bool)]
    ratio = events["force_ratio"].dropna()
    n = len(frame)
    free = int((~frame["collided"]).sum())
    low, high = wilson_interval(free, n)
    return {
        "trials": n,
        "collision_free": free / n,
        "collision_free_ci95_low": low,
        "collision_free_ci95_high": high,
        "contact_events": len(events),
        "force_ratio_mean": float(ratio.mean()) if len(ratio) else float("nan"),
        "force_ratio_std": float(ratio.std(ddof=1)) if len(ratio) > 1 else float("nan"),
        "force_ratio_median": float(ratio.median()) if len(ratio) else float("nan"),
        "avg_error_cm": float(frame["final_error_cm"].mean()),
        "median_error_cm": float(frame["final_error_cm"].median()),
        "success_at_1cm": float(frame["success"].mean()),
        "avg_error_free_cm": float(clear["final_error_cm"].mean()) if len(clear) else float("nan"),
        "success_at_1cm_free": float(clear["success"].mean()) if len(clear) else float("nan"),
        "settled_fraction": float(frame["settled"].mean()),
    }


def table_row(frame: pd.DataFrame) -> dict[str, float]:
    """The Table I figures of one controller's trials."""
    n = len(frame)
    wins = int(frame["success"].sum())
    low, high = wilson_interval(wins, n)
    done = frame.loc[frame["success"], "completion_time_s"]
    return {
        "trials": n,
        "success_at_1cm": wins / n,
        "success_ci95_low": low,
        "success_ci95_high": high,
        "avg_error_cm": float(frame["final_error_cm"].mean()),
        "median_error_cm": float(frame["final_error_cm"].median()),
        "completion_time_mean_s": float(done.mean()) if len(done) else float("nan"),
        "completion_time_std_s": float(done.std(ddof=1)) if len(done) > 1 else float("nan"),
        "settled_fraction": float(frame["settled"].mean()),
        **error_tail(frame["final_error_cm"].to_numpy()),
    }


def error_tail(errors_cm: np.ndarray) -> dict[str, float]:
    """Success at :data:`SUCCESS_RADII_CM`, the 95th and 99th percentile error (cm) and the number
    of trials that end more than 5 cm away: the gross failures that set the average."""
    figures = {f"success_at_{r:g}cm".replace(".", "_"): float(np.mean(errors_cm < r)) for r in SUCCESS_RADII_CM
               if r != 1.0}
    return {
        **figures,
        "p95_error_cm": float(np.percentile(errors_cm, 95)),
        "p99_error_cm": float(np.percentile(errors_cm, 99)),
        "trials_above_5cm": int(np.sum(errors_cm > 5.0)),
    }


# --- ``bench eval``: the protocol for one controller ---------------------------------------------


DEFAULT_EVAL_OUT = Path("results") / "eval"
"""Where ``bench eval`` and ``bench sequential`` write their CSVs unless given ``--out``."""


def resolve_policy(suite, policy_file: str | Path | None, check: bool = True) -> Path:
    """The policy a command runs: ``policy_file`` (``--policy``) or the suite's output's
    ``policy.pt``; with ``check``, a missing default gets a message naming --policy and the file is
    checked against the suite's inputs (:func:`check_policy_export`) before anything runs."""
    from bench.suite import SuiteError

    policy = Path(policy_file) if policy_file else Path(suite.output) / "policy.pt"
    if check:
        if not policy_file and not policy.exists():
            raise SuiteError(f"{policy}: no policy export; give --policy FILE (a run folder's policy.pt or an "
                             "ONNX file)")
        check_policy_export(policy, suite, "--policy" if policy_file else "policy")
    return policy


def evaluate_controller(
    suite_file: str,
    controller: str,
    *,
    trials: int | None = None,
    policy_file: str | None = None,
    out: Path | None = None,
    log_dir: Path | None = None,
    obstacles: int | None = None,
    blocking: bool = False,
    echo: Callable[[str], None] = print,
) -> None:
    """The protocol of ``suite_file`` for one controller (with ``obstacles``, Table II's trials with
    that many, ``blocking`` or not): the per-trial CSV (and contact events) in ``out`` (default
    ``results/eval``) and one line of figures. The policy (default: the suite's output's ``policy.pt``), the trial count and the
    output folders are checked before the first trial is simulated."""
    from bench.io import write_csv
    from bench.runfolder import check_writable
    from bench.suite import SuiteError, check_position_suite, load_suite
    from jailer.controllers import is_plugin

    suite, text = load_suite(suite_file)
    check_position_suite(suite, suite_file, "bench eval")
    robot = get_robot(suite.robot)
    if is_plugin(controller):
        check_controller(controller, robot, controller_params(suite, controller, None))
    if obstacles is not None and suite.obstacles is None:
        raise SuiteError(f"{suite_file}: --obstacles needs a suite with an 'obstacles' section")
    if blocking and not obstacles:
        raise SuiteError("--blocking needs --obstacles N with N of at least 1")
    policy = resolve_policy(suite, policy_file, check=controller in ("policy", "policy_filtered"))
    if trials is not None:
        n = trials
    elif obstacles is None:
        n = suite.protocol.trials
    else:
        n = suite.protocol.obstacle_trials
        if blocking and suite.protocol.blocking_trials:
            n = suite.protocol.blocking_trials
        if n == 0:
            raise SuiteError(f"{suite_file}: field 'protocol.obstacle_trials' is 0; give --trials N")
    out = out if out is not None else DEFAULT_EVAL_OUT
    check_writable(out, "--out")
    if log_dir is not None:
        check_writable(log_dir, "--log")
    start = time.time()
    if obstacles is None:
        trial_set = make_trials(robot, suite.regions[-1], n, suite.protocol.seed)
    else:
        trial_set = obstacle_trials(suite, obstacles, n, blocking=blocking)
    results = run_trials(robot, controller, controller_params(suite, controller, policy), trial_set,
                         suite.protocol, suite.env.dt, log_dir=log_dir, suite_text=text, region=len(suite.regions))
    frame = results.frame
    stem = f"{suite.name}-{file_stem(controller)}" + ("" if obstacles is None else f"-{obstacles}obstacles")
    stem += "-blocking" if blocking else ""
    write_csv(frame, out / f"{stem}.csv")
    row = table_row(frame)
    line = (
        f"{controller} on {n} trials of R{len(suite.regions)} ({time.time() - start:.0f} s): "
        f"success@1cm {row['success_at_1cm']:.1%} [{row['success_ci95_low']:.1%}, {row['success_ci95_high']:.1%}], "
        f"average error {row['avg_error_cm']:.2f} cm, completion {row['completion_time_mean_s']:.1f} ± "
        f"{row['completion_time_std_s']:.1f} s, settled {row['settled_fraction']:.1%}"
    )
    if obstacles is not None:
        write_csv(results.contact_events, out / f"{stem}-contacts.csv")
        obstacle_row = table2_row(results)
        line += (f", {obstacles} obstacle(s): collision-free {obstacle_row['collision_free']:.1%}, force ratio "
                 f"{obstacle_row['force_ratio_mean']:.2f} ± {obstacle_row['force_ratio_std']:.2f}")
    echo(line + f" -> {out}")


BLOCKING_SEED_OFFSET = 1000
"""Blocking trials with k obstacles are seeded by the protocol's seed + k + this offset."""


def controller_params(suite: Suite, kind: str, policy_file: str | Path | None) -> dict:
    """Constructor parameters of a controller besides ``robot``, taken from the suite (a policy of a
    suite with obstacles is given the obstacle inputs; a plug-in gets the control period ``dt``)."""
    if kind not in ("policy", "policy_filtered", "osc_v", "osc_a", "avoid"):
        return {"dt": suite.env.dt}
    if kind in ("policy", "policy_filtered"):
        if policy_file is None:
            raise ValueError(f"the {kind} controller needs a policy file")
        params = {"policy_file": str(policy_file)}
        if suite.obstacles is not None:
            params["obstacles"] = suite.obstacles.model_dump()
        if kind == "policy_filtered":
            params["gains"] = suite.baselines.avoid.model_dump()
        return params
    return {"gains": getattr(suite.baselines, kind).model_dump(), "dt": suite.env.dt}


def obstacle_trials(suite: Suite, count: int, n: int, blocking: bool = False) -> Trials:
    """The seeded Table II trials with ``count`` obstacles, uniform (seed: the protocol's seed +
    count) or, with ``blocking``, the first one across the straight start–goal segment (seed + count
    + :data:`BLOCKING_SEED_OFFSET`; see :func:`bench.evaluate.make_trials`)."""
    seed = suite.protocol.seed + count + (BLOCKING_SEED_OFFSET if blocking else 0)
    return make_trials(get_robot(suite.robot), suite.regions[-1], n, seed, suite.obstacles, count,
                       suite.obstacle_region, blocking=blocking)
