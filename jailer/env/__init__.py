"""The reaching task as an rsl-rl ``VecEnv``, its observation and reward as named terms."""

from __future__ import annotations

from jailer.env.config import EnvConfig, RewardConfig
from jailer.env.reaching import EndedRollouts, ReachingEnv
from jailer.env.terms import (
    ObservationInputs,
    ObservationTerm,
    RewardInputs,
    RewardTerm,
    evaluate_rewards,
    goal_distance,
    observation_size,
    observation_terms,
    observe,
    reward_terms,
    total_reward,
)
from jailer.records import Transition, merge_transitions

__all__ = [
    "EndedRollouts", "EnvConfig", "ObservationInputs", "ObservationTerm", "ReachingEnv", "RewardConfig", "RewardInputs", "RewardTerm",
    "Transition", "evaluate_rewards", "goal_distance", "merge_transitions", "observation_size", "observation_terms",
    "observe", "reward_terms", "total_reward",
]
