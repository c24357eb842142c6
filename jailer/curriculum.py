"""The paper's curriculum rule (Sec. II-C): train on R_i until the average error is below th.

Nested regions R_1 ⊂ … ⊂ R_k; the average is taken over the last ``window_rollouts`` training
rollouts as they end (stochastic policy; a rollout that ends with a reset to home counts with its
large error; one that started at uniform joint angles, which may lie anywhere, does not count), and the move to R_{i+1} happens as soon as a full window averages below the
threshold (the paper's th = 1 cm). Passing the last region is recorded but moves nowhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class CurriculumState:
    """Where training stands in the curriculum: the region index (0-based), the end-of-rollout
    errors (m) of the current window, and whether the final region has been passed."""

    region: int = 0
    window: list[float] = field(default_factory=list)
    final_region_passed: bool = False

    def mean_error(self) -> float | None:
        """Mean of the window (m), or None before the region's first rollout has ended."""
        return float(np.mean(self.window)) if self.window else None

    def success_at(self, threshold_m: float) -> float | None:
        return float(np.mean(np.asarray(self.window) < threshold_m)) if self.window else None


def counted_errors(errors: np.ndarray, rare_start: np.ndarray) -> np.ndarray:
    """The end-of-rollout errors the rule counts: not those of rollouts with a rare start (uniform
    joint angles or an IK solution of any branch; ``rare_start``, one flag per error)."""
    return errors[~rare_start]


@dataclass(frozen=True)
class WindowReading:
    """The window as one batch of ended rollouts left it, before any move to the next region
    empties it: ``event`` is ``"advance"`` (the region was passed and the next one starts),
    ``"final"`` (the last region was passed for the first time) or None; the mean error (m) and
    the share of rollouts within 1 cm are None while the window is empty."""

    event: str | None
    mean_error: float | None
    success_at_1cm: float | None


@dataclass(frozen=True)
class CurriculumRule:
    """The 1 cm rule over ``num_regions`` nested regions."""

    num_regions: int
    threshold_m: float = 0.01
    window_rollouts: int = 128

    def observe(self, state: CurriculumState, errors: np.ndarray) -> WindowReading:
        """Add the end-of-rollout errors (m) of rollouts that just ended and apply the rule."""
        state.window = (state.window + [float(e) for e in errors])[-self.window_rollouts:]
        mean, success = state.mean_error(), state.success_at(0.01)
        event = None
        if len(state.window) >= self.window_rollouts and mean is not None and mean < self.threshold_m:
            if state.region < self.num_regions - 1:
                state.region += 1
                state.window = []
                event = "advance"
            elif not state.final_region_passed:
                state.final_region_passed = True
                event = "final"
        return WindowReading(event, mean, success)

    def on_final_region(self, state: CurriculumState) -> bool:
        return state.region == self.num_regions - 1
