"""Frozen configuration of the reaching environment and its reward (read once from a suite)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from jailer.sim.interface import InterfaceConfig


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class RewardConfig(_Frozen):
    """Weights of the reward terms (the paper's eq. 2 plus optional named extras).

    r = exp(−λ_err‖δx‖²) − λ_eff‖q̈‖                                   (paper, eq. 2)
        + w_precision·exp(−λ_precision‖δx‖²)                         (sharp kernel for sub-cm precision)
        − w_distance‖δx‖                                              (gradient far from the goal)
        − w_velocity‖q̇‖²                                              (settling: no motion at the goal)
        − w_action_excess‖a − clip(a)‖²                               (normalised actions beyond the velocity clip)
        − w_joint_limit Σ_j max(0, 1 − d_j / m)                        (bounded joints near a limit: d_j to the
                                                                        nearer limit, margin m in rad)
        − w_posture Σ_j |q_j − q_home,j|                               (rest posture: bounded joints' L1 deviation)
        − w_action_rate‖a_t − a_{t−1}‖²                                (smooth commands: no chattering q̇_d at the
                                                                        goal; a in units of the velocity limits)

    Defaults are the paper's as written: every extra term is off (and a term whose weight is zero
    only enters the logs when it is one of the first six).
    """

    lambda_err: float = Field(20.0, ge=0)
    lambda_eff: float = Field(0.005, ge=0)
    precision_weight: float = Field(0.0, ge=0)
    lambda_precision: float = Field(1000.0, ge=0)
    distance_weight: float = Field(0.0, ge=0)
    velocity_weight: float = Field(0.0, ge=0)
    action_excess_weight: float = Field(0.0, ge=0)
    joint_limit_weight: float = Field(0.0, ge=0)
    joint_limit_margin: float = Field(0.2, gt=0, description="rad")
    posture_weight: float = Field(0.0, ge=0)
    action_rate_weight: float = Field(
        0.0, ge=0, description="weight of the change of the normalised action from the step before; a "
        "policy that alternates the sign of q̇_d at the goal never settles (the protocol's ‖q̇‖ < 0.02 rad/s)")


START_SHARE_FIELDS = ("start_home_share", "start_random_share", "start_joint_share", "start_branch_share",
                      "start_replay_share")
"""The :class:`EnvConfig` fields of the training starts, in the order of :attr:`EnvConfig.start_shares`."""


class EnvConfig(_Frozen):
    """Rollout timing, reset rule and parallelism (paper, Sec. III-A)."""

    num_robots: int = Field(64, ge=1, le=4096)
    workers: int = Field(2, ge=0, le=256, description="simulation processes, the learner's included; "
                                                       "0 or 1: all in the learner's")
    dt: float = Field(0.01, gt=0, le=0.1, description="s, control period")
    substeps: int = Field(1, ge=1, le=100, description="physics steps per control period")
    rollout_s: float = Field(8.0, gt=0, le=600)
    reset_distance: float = Field(0.8, gt=0, le=10)
    reset_is_time_out: bool = Field(
        False, description="the reset to home (the distance grown past reset_distance) ends the rollout as a "
        "time-out that PPO bootstraps, not as a termination: far from the goal the per-step reward is "
        "negative, so a termination's zero return pays a policy that drives away to be reset")
    interface: InterfaceConfig = Field(InterfaceConfig(), description="reference mode, filter, gains, noise and "
                                                                      "latency between policy and arm")
    start_home_share: float = Field(0.0, ge=0, le=1, description="share of rollouts that start with the arm put "
                                                                 "back at home (the rest chain, as in the paper)")
    start_random_share: float = Field(0.0, ge=0, le=1, description="share of rollouts that start at rest at an IK "
                                                                   "solution for a point uniform in the current "
                                                                   "region (the protocol's starts)")

    start_joint_share: float = Field(0.0, ge=0, le=1, description="share of rollouts that start at rest at joint "
                                                                  "angles uniform within the limits (continuous "
                                                                  "joints: home ± π), folded and near-limit "
                                                                  "postures included")

    start_branch_share: float = Field(0.0, ge=0, le=1, description="share of rollouts that start at rest at an "
                                                                   "IK solution for a point uniform in the region "
                                                                   "found from random joint angles: any branch of "
                                                                   "the inverse kinematics, where the protocol's "
                                                                   "failing starts lie")

    start_replay_share: float = Field(
        0.0, ge=0, le=1, description="share of rollouts that restart at rest from the start posture and with "
        "the goal of an earlier rollout that ended more than replay_error from its goal (training where the "
        "failures are); they chain while no rollout has failed")
    replay_error: float = Field(0.05, gt=0, le=10, description="m (poses: mean point distance); a rollout "
                                                               "ending farther from its goal is kept for replay")
    replay_capacity: int = Field(256, ge=1, le=1_000_000, description="failed rollouts kept for replay, the "
                                                                      "latest")
    goal_far_share: float = Field(
        0.0, ge=0, le=1, description="share of new goals (after a rollout ends) drawn as the farthest from the "
        "hand of goal_far_candidates goals uniform in the region: reaches across the workspace, where the "
        "gross failures lie (the evaluation's goals stay uniform)")
    goal_far_candidates: int = Field(4, ge=2, le=64, description="uniform goals a far goal is the farthest of")

    @property
    def start_shares(self) -> tuple[float, ...]:
        """The shares of ended rollouts restarted at home, at an IK solution (home first), at uniform
        joint angles, at an IK solution of any branch and from a failed rollout's start; the rest
        chain (the paper's rule)."""
        return tuple(getattr(self, name) for name in START_SHARE_FIELDS)

    @model_validator(mode="after")
    def _shares(self) -> EnvConfig:
        if sum(self.start_shares) > 1:
            raise ValueError(" + ".join(START_SHARE_FIELDS) + " must not exceed 1")
        return self
