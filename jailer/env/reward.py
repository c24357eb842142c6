"""Reward terms as plain functions of batched arrays (one row per robot)."""

from __future__ import annotations

import numpy as np

from jailer.env.config import RewardConfig


def reward_terms(
    cfg: RewardConfig,
    delta_x_norm: np.ndarray,
    q_dot: np.ndarray,
    q_ddot: np.ndarray,
    action: np.ndarray,
    delta_x_norm_squared: np.ndarray | None = None,
    limit_proximity: np.ndarray | None = None,
    posture_deviation: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Each term of the reward (signed as it enters the sum), per robot, from ‖δx‖ (N,): the
    end-effector distance, or for poses the three-point distance of :func:`jailer.pose.pose_distance`.
    ``delta_x_norm_squared`` (default ‖δx‖²): position callers pass Σ δx_i², which rounds as the
    reward of the committed runs did, so they stay reproducible to the last bit.

    ``action`` is the policy output in units of the joint velocity limits, so ‖a − clip(a, −1, 1)‖
    measures how far it asks beyond what the joints can do. ``limit_proximity`` and
    ``posture_deviation`` (N, n) are :func:`joint_limit_proximity` and :func:`posture_deviation`;
    their terms are only present when their weights are not zero.
    """
    err2 = delta_x_norm**2 if delta_x_norm_squared is None else delta_x_norm_squared
    excess = action - np.clip(action, -1.0, 1.0)
    terms = {
        "tracking": np.exp(-cfg.lambda_err * err2),
        "effort": -cfg.lambda_eff * np.linalg.norm(q_ddot, axis=-1),
        "precision": cfg.precision_weight * np.exp(-cfg.lambda_precision * err2),
        "distance": -cfg.distance_weight * delta_x_norm,
        "velocity": -cfg.velocity_weight * np.sum(q_dot**2, axis=-1),
        "action_excess": -cfg.action_excess_weight * np.sum(excess**2, axis=-1),
    }
    if cfg.joint_limit_weight > 0:
        terms["joint_limit"] = -cfg.joint_limit_weight * limit_proximity.sum(axis=-1)
    if cfg.posture_weight > 0:
        terms["posture"] = -cfg.posture_weight * posture_deviation.sum(axis=-1)
    return terms


def joint_limit_proximity(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, margin: float) -> np.ndarray:
    """max(0, 1 − d / margin) per joint (N, n), d the distance (rad) from q to the nearer limit:
    0 farther than ``margin`` from both limits, 1 at a limit; 0 for unbounded (continuous) joints."""
    return np.clip(1.0 - np.minimum(q - lower, upper - q) / margin, 0.0, 1.0)


def posture_deviation(q: np.ndarray, home: np.ndarray, bounded: np.ndarray) -> np.ndarray:
    """|q − q_home| per bounded joint (N, n), 0 for continuous joints (whose angle winds)."""
    return np.where(bounded, np.abs(q - home), 0.0)


def total_reward(terms: dict[str, np.ndarray]) -> np.ndarray:
    """The reward r of eq. 2 (plus whichever extra terms have non-zero weight)."""
    return np.sum(np.stack(list(terms.values())), axis=0)
