"""Evaluation while training and at the end of a run.

The deterministic policy (the Gaussian's mean) drives every evaluation robot from home through
``rollouts`` goals in sequence, each for the evaluation rollout length; the error of a rollout is
‖δx‖ at its end. Goals come from a generator re-seeded at every call, so every evaluation of a run
sees the same goals and the curves of Fig. 3 are comparable over time.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from jailer.env import ReachingEnv
from jailer.workspaces import Region

SUCCESS_RADIUS_M = 0.01


def rollout_errors(
    env: ReachingEnv, policy: Callable, region: Region, rollouts: int, seed: int
) -> np.ndarray:
    """End-of-rollout errors (m) of ``rollouts`` sequential goals per robot in ``region``."""
    env.set_region(region)
    env.restart(seed)
    obs = env.get_observations()
    with torch.inference_mode():
        for _ in range(rollouts * env.max_episode_length):
            obs, _, _, _ = env.step(policy(obs))
    errors, _ = env.drain_finished()
    return errors


def summarize(errors: np.ndarray) -> dict[str, float]:
    """Mean and median error (cm) and success@1cm of a batch of rollouts."""
    if len(errors) == 0:
        return {"rollouts": 0, "mean_error_cm": float("nan"), "median_error_cm": float("nan"), "success_at_1cm": 0.0}
    return {
        "rollouts": int(len(errors)),
        "mean_error_cm": float(100 * errors.mean()),
        "median_error_cm": float(100 * np.median(errors)),
        "success_at_1cm": float(np.mean(errors < SUCCESS_RADIUS_M)),
    }
