"""The controller interface."""

from __future__ import annotations

from typing import Literal, Protocol

import numpy as np

from jailer.sim import BulletWorld, SimState


class Controller(Protocol):
    control_mode: Literal["velocity", "torque"]

    def reset(self, state: SimState, goal: np.ndarray) -> None: ...

    def command(self, state: SimState, goal: np.ndarray, world: BulletWorld) -> np.ndarray: ...
