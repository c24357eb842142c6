"""The reaching task as an rsl-rl ``VecEnv``."""

from __future__ import annotations

from jailer.env.config import EnvConfig, RewardConfig
from jailer.env.reaching import ReachingEnv, observation_size, observe
from jailer.env.reward import reward_terms, total_reward
from jailer.records import Transition, merge_transitions

__all__ = [
    "EnvConfig", "ReachingEnv", "RewardConfig", "Transition", "merge_transitions", "observation_size", "observe",
    "reward_terms", "total_reward",
]
