"""Behaviour cloning of the analytic avoidance controller into the policy (``training.distill``).

Why (issue 14, README "Obstacle avoidance"): thirteen PPO variants started from the reaching policy
left the link spheres entering obstacles as often as at the start. Going around a blocking obstacle
takes the hand 9–13 cm off its straight path, and PPO's exploration noise moves it well under 1 cm
before it gets there, so no sampled rollout shows a way around and the termination's advantages
carry no direction. The resolved-rate controller with link-sphere repulsion
(:mod:`jailer.controllers.avoid`) does go around, from exactly the quantities the policy's
obstacle inputs describe, in the policy's action space. So the policy first imitates it, by DAgger
(Ross et al. 2011): round r drives each arm's rollout by the teacher with probability β_r
(1, then halved every round) and by the policy otherwise, labels every visited state with the
teacher's action clip(q̇_teacher / q̇_max, −1, 1), adds the pairs to one growing data set and fits
the actor's mean to it (mean squared error, Adam). PPO then continues from the cloned policy.

With ``teacher: avoid_near_obstacles`` the label is the avoidance controller's only near obstacles
(within ``teacher_blend`` of ρ, :func:`teacher_actions`), and elsewhere the action of the policy the
run started from (the reaching policy, widened: it ignores the obstacle inputs). The student starts as that policy, so away
from obstacles it already fits its labels and keeps the reaching policy's precision; a fitted
regression of the whole avoidance controller is too coarse at the goal, where its commands are
small (measured: mean squared error 0.03 over all pairs after 20 k Adam steps, 0.002 within 2 cm of the
goal, where the labels average 0.045 in magnitude).

The environment is the suite's training environment on its final region (start shares, obstacle
placement, penetration rule); the actor keeps the normaliser it was initialised with. Only the
actor's mean is fitted: the critic and the action std are PPO's.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDict

from jailer.controllers.avoid import AvoidanceGains, avoidance_q_dot, law_jacobians, pose_task
from jailer.env import ReachingEnv
from jailer.env.terms import joint_limit_proximity
from jailer.obstacles import nearest_obstacles


@dataclass(frozen=True)
class DistillRound:
    """What one DAgger round did: its teacher share β, the pairs collected and held, the fit's
    mean squared error before and after (normalised actions), and, of the rollouts that ended
    in the round, the share the policy drove and the share of those a termination ended (a
    penetration, or the reset to home: without obstacles only the latter); how many rollouts of
    either ended more than ``env.replay_error`` from the goal and how many started as a replay of
    such a failure (``env.start_replay_share``)."""

    round: int
    beta: float
    samples: int
    dataset: int
    loss_before: float
    loss_after: float
    policy_rollouts: int
    policy_penetrated: float
    teacher_rollouts: int
    teacher_penetrated: float
    failed: int
    replayed: int
    wall_time_s: float


def teacher_actions(env: ReachingEnv, gains: AvoidanceGains, far: np.ndarray | None = None,
                    blend: tuple[float, float] = (0.5, 1.0), with_weight: bool = False,
                    limit_margin: float = 0.0, goal_margin: float = 0.0, far_margin: float = 0.0,
                    far_retreat: bool = False, far_policy: np.ndarray | None = None):
    """The teacher's action (N, n) for the environment's current state, in units of the velocity
    limits: the avoidance controller's a_avoid, or, with ``far`` (N, n), w a_avoid + (1 − w) far with
    w = clip((b₁ρ − g) / ((b₁ − b₀)ρ), 0, 1) of each arm's smallest link-sphere gap g and
    ``blend`` = (b₀, b₁): the avoidance controller's within b₀ρ, ``far`` beyond b₁ρ, a continuous
    label in between (a switch left the fit blending two unrelated commands there).

    Blended inside ρ (b = 0.5, 1, the suite's), where the controller's repulsion acts, the start
    policy's pull toward the goal and the repulsion balance, and the blended teacher itself hovers
    or chatters there (200 validation trials with 3 obstacles, collision-free / success over them /
    mean error over them: 97.5 % / 84.6 % / 2.21 cm; b = 1, 2: 97.5 / 95.4 / 1.12; b = 1.5, 3:
    98.5 / 95.9 / 0.91; the controller alone 100 / 94.0 / 0.54). The students of the blends outside
    ρ were still less precise (suites/jaco_obstacles.yaml): more states carry the controller's
    labels, which the network fits about half as well.

    With ``limit_margin`` > 0 (rad) the controller's share is at least max(0, 1 − d / margin), d the
    distance of the bounded joint nearest its limit (:func:`jailer.env.terms.joint_limit_proximity`):
    the start policy's own action is no label where it is trapped, and its trap is a joint at its
    limit (README, Table I: the elbow at its upper limit in 13 of its 15 gross failures).

    For a pose suite the controller's reaching rows are the three-point pose rows
    (:func:`jailer.controllers.avoid.pose_task`) and ‖δx‖ below is the rollout error, the mean point
    distance (jailer/pose.py).

    With ``goal_margin`` > 0 (m) the share is also at least clip(2 − ‖δx‖ / margin, 0, 1): all of it
    within the margin, none beyond twice it. At the goal the controller's resolved rate κ δx comes to
    rest, where a policy may hold a chattering limit cycle (README, the Gen3); a share that only
    reached 1 at the goal itself (1 − ‖δx‖ / margin) kept a few per cent of the chattering start
    policy in every label there, and the student chattered at that amplitude.

    With ``far_margin`` > 0 (m) the share is also at least clip(‖δx‖ / margin − 1, 0, 1): none within
    the margin, all of it beyond twice it. The controller, clamped at the joint limits
    (``AvoidanceGains.limit_clamp``), reaches the goal from every start (the Jaco's validation trials:
    99.8 %), where a start policy may drive a folded arm away; near the goal the start policy's label
    keeps its precision. With ``far_retreat`` too, beyond the margin the share is all of it wherever
    the start policy's action moves the hand away from the goal ((J q̇_far) · δx < 0): in the blend
    zone a start policy that drives the arm away and a controller that drives it back cancel, and the
    student came to rest there (Table I: 7-9 cm from the goal, in the middle of the 5-10 cm blend).

    With ``far_policy`` (N, n) too, the action of another reaching policy (``training.distill.far_policy``)
    takes the controller's place beyond the far margin: there the label is s far_policy + (1 − s) far,
    s = clip(‖δx‖ / margin − 1, 0, 1), and the controller's share w comes from the obstacles, joint
    limits and goal margin alone. A policy that was distilled from the clamped controller reaches
    from the starts where the start policy is trapped (Table I: 4 of 1000 trials above 5 cm against
    15), and the student keeps a network's label there, which it fits better than the clamped
    controller's (the far labels of the controller left the fit at 0.054 against 0.030).

    With ``with_weight`` it returns (action, w), w (N,) the controller's share of each label (1
    everywhere without ``far``, 0 where no obstacle, joint limit or goal is within its margin)."""
    scene, state = env.scene, env.state
    nearest = None
    if scene is not None:
        nearest = nearest_obstacles(state.link_spheres, env.sphere_radii, scene.centers, scene.cfg.radius, scene.active)
    pose = env.pose
    hand_points = None if pose is None else pose.point_offset_m * np.eye(3)
    jacobians = law_jacobians(env.world, state.q, gains, nearest, hand_points)
    task = None if pose is None else pose_task(gains, state, env.goal, env.goal_orientation, pose.point_offset_m,
                                               jacobians[:, -3:])
    q_dot = avoidance_q_dot(gains, env.robot, state, env.goal, jacobians, nearest, task)
    action = np.clip(q_dot / env.velocity_limits, -1.0, 1.0)
    if far is None:
        weight = np.ones(len(action))
    else:
        weight = np.zeros(len(far))
        if nearest is not None:
            inner, outer = blend[0] * gains.influence, blend[1] * gains.influence
            weight = np.clip((outer - nearest.gap.min(axis=-1)) / (outer - inner), 0.0, 1.0)
        if limit_margin > 0:
            robot = env.robot
            at_limit = joint_limit_proximity(state.q, np.asarray(robot.joint_lower),
                                             np.asarray(robot.joint_upper), limit_margin).max(axis=-1)
            weight = np.maximum(weight, at_limit)
        if goal_margin > 0 or far_margin > 0:
            distance = env.goal_distance(env.goal, env.goal_orientation, state).error
        if goal_margin > 0:
            weight = np.maximum(weight, np.clip(2.0 - distance / goal_margin, 0.0, 1.0))
        if far_margin > 0:
            far_share = np.clip(distance / far_margin - 1.0, 0.0, 1.0)
            if far_policy is not None:
                far = far_share[:, None] * far_policy + (1.0 - far_share[:, None]) * far
            else:
                weight = np.maximum(weight, far_share)
            if far_retreat:
                hand_velocity = np.einsum("nij,nj->ni", jacobians[:, 0], far * env.velocity_limits)
                retreating = np.einsum("ni,ni->n", hand_velocity, env.goal - state.end_effector) < 0
                weight = np.where(retreating & (distance > far_margin), 1.0, weight)
        action = weight[:, None] * action + (1.0 - weight[:, None]) * far
    return (action, weight) if with_weight else action


def distill(actor: torch.nn.Module, env: ReachingEnv, cfg, teacher: AvoidanceGains, seed: int,
            stop: Callable[[], bool] = lambda: False, echo=print,
            far_policy: torch.nn.Module | None = None) -> list[DistillRound]:
    """Fit ``actor`` (rsl-rl's actor model) to the ``teacher`` by DAgger in ``env`` (module
    docstring); ``cfg`` is the suite's :class:`bench.suite.DistillConfig`, ``far_policy`` the actor
    of ``cfg.far_policy`` in the student's network (:func:`teacher_actions`). ``stop`` is polled every
    step and before every minibatch of a fit: a stop ends the distillation there, leaving the actor as
    the rounds before fitted it.
    Returns one row per fitted round."""
    rng = np.random.default_rng([seed, 7])
    initial = copy.deepcopy(actor) if cfg.teacher == "avoid_near_obstacles" else None
    generator = torch.Generator().manual_seed(seed)
    parameters = [p for name, p in actor.named_parameters() if not name.startswith("distribution")]
    optimizer = torch.optim.Adam(parameters, lr=cfg.learning_rate)
    n = env.num_envs
    steps_per_round = max(1, cfg.env_steps // (cfg.rounds * n))
    observations: list[torch.Tensor] = []
    labels: list[torch.Tensor] = []
    sample_weights: list[torch.Tensor] = []
    rows: list[DistillRound] = []
    obs = env.get_observations()
    started = time.time()
    for r in range(cfg.rounds):
        beta = 1.0 if r == 0 else cfg.teacher_share_decay**r
        by_teacher = rng.random(n) < beta
        ended = {True: [0, 0], False: [0, 0]}
        env.drain_ended()
        replays_before = env.starts_replay
        for _ in range(steps_per_round):
            if stop():
                break
            with torch.no_grad():
                own = actor(obs).numpy()
                far = None if initial is None else initial(obs).numpy()
                distant = None if far_policy is None else far_policy(obs).numpy()
            target, near = teacher_actions(env, teacher, far, cfg.teacher_blend, with_weight=True,
                                           limit_margin=cfg.limit_margin, goal_margin=cfg.goal_margin,
                                           far_margin=cfg.far_margin, far_retreat=cfg.far_retreat,
                                           far_policy=distant)
            observations.append(obs["policy"].clone())
            labels.append(torch.as_tensor(target, dtype=torch.float32))
            sample_weights.append(torch.as_tensor(1.0 + (cfg.near_weight - 1.0) * near, dtype=torch.float32))
            action = np.where(by_teacher[:, None], target, own)
            obs, _, done, extras = env.step(torch.as_tensor(action, dtype=torch.float32))
            done = done.numpy().astype(bool)
            if done.any():
                terminated = done & ~extras["time_outs"].numpy().astype(bool)
                for who in (True, False):
                    rows_of = done & (by_teacher == who)
                    ended[who][0] += int(rows_of.sum())
                    ended[who][1] += int((terminated & rows_of).sum())
                by_teacher[done] = rng.random(int(done.sum())) < beta
        if stop() or not observations:
            break
        x, y, w = torch.cat(observations), torch.cat(labels), torch.cat(sample_weights)
        before = _fit(actor, optimizer, x, y, w, cfg, generator, stop)
        if before is None:
            break
        after = _loss(actor, x, y)
        failed = int((env.drain_ended().error > env.env_cfg.replay_error).sum())
        row = DistillRound(r, beta, len(x) - (rows[-1].dataset if rows else 0), len(x), before, after, ended[False][0],
                           ended[False][1] / max(ended[False][0], 1), ended[True][0],
                           ended[True][1] / max(ended[True][0], 1), failed, env.starts_replay - replays_before,
                           round(time.time() - started, 1))
        rows.append(row)
        echo(f"distill round {r + 1}/{cfg.rounds}: teacher share {beta:.2f}, {len(x) / 1e6:.2f} M pairs, "
             f"loss {before:.4f} -> {after:.4f}; rollouts terminated (penetration or reset): policy "
             f"{row.policy_penetrated:.1%} of {row.policy_rollouts}, teacher {row.teacher_penetrated:.1%} of "
             f"{row.teacher_rollouts}; {row.failed} ended over {env.env_cfg.replay_error * 100:g} cm off, "
             f"{row.replayed} replays ({row.wall_time_s:.0f} s)")
    return rows


def _loss(actor: torch.nn.Module, x: torch.Tensor, y: torch.Tensor, chunk: int = 65536) -> float:
    with torch.no_grad():
        total = sum(float(((actor(_td(x[i:i + chunk])) - y[i:i + chunk])**2).sum()) for i in range(0, len(x), chunk))
    return total / (len(x) * y.shape[1])


def _fit(actor, optimizer, x: torch.Tensor, y: torch.Tensor, w: torch.Tensor, cfg,
         generator: torch.Generator, stop: Callable[[], bool] = lambda: False) -> float | None:
    """``cfg.epochs`` passes of minibatch Adam over (x, y) (or ``cfg.fit_pairs`` pairs drawn in such
    passes, the last cut short) on ``cfg.fit_threads`` torch threads, each
    pair's squared error weighted by w (``cfg.near_weight`` where the label is the controller's, 1
    where it is the start policy's; normalised by the batch's weight sum); returns the unweighted
    loss before them. ``stop`` is polled before every minibatch (a late round's fit takes minutes): a
    stop puts the actor back as it was before this fit and returns None. (A learning rate annealed
    along a half cosine in every round, from 1e-3, left the loss after the last round at 0.053
    instead of 0.056 and the student no safer: 76.5 % collision-free on the 3-obstacle validation
    trials instead of 79.0 %.)"""
    before = _loss(actor, x, y)
    unfitted = copy.deepcopy(actor.state_dict())
    threads = torch.get_num_threads()
    torch.set_num_threads(cfg.fit_threads)
    pairs = cfg.epochs * len(x) if cfg.fit_pairs is None else cfg.fit_pairs
    try:
        while pairs > 0:
            order = torch.randperm(len(x), generator=generator)[:pairs]
            pairs -= len(order)
            for i in range(0, len(order), cfg.batch_size):
                if stop():
                    actor.load_state_dict(unfitted)
                    return None
                batch = order[i:i + cfg.batch_size]
                weight = w[batch]
                loss = (((actor(_td(x[batch])) - y[batch])**2).mean(dim=1) * weight).sum() / weight.sum()
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
    finally:
        torch.set_num_threads(threads)
    return before


def _td(x: torch.Tensor) -> TensorDict:
    return TensorDict({"policy": x}, batch_size=[len(x)])
