"""The robot interface between a controller and the simulated arm: what it measures and which
joint reference it commands (paper, Sec. III-D, the real Baxter).

Two reference modes for a velocity controller's output q̇_d:

* ``integrated`` (training, eq. 1): q_d = ∫ q̇_d dt, tracked by the joint PD motor.
* ``measured`` (the paper's deployment on Baxter): q_r = q̃ + λ1 δt q̇_d, where q̃ are the
  measured joint angles after an exponential filter, q̃_t = β q̃_{t−1} + (1 − β) q_t, commanded
  with a lower proportional gain (``position_gain_scale`` of the robot's).

Measurements can carry Gaussian sensor noise on q and q̇ and a latency of whole control periods,
so a policy trained in the ideal simulator can be tested (and fine-tuned) under a sim-to-sim
mismatch. The controller sees the measured state; physics and the reward use the true one.
Pure numpy: the simulator wrapper applies the reference, this module never calls pybullet.
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from jailer.sim.world import SimState


class InterfaceConfig(BaseModel):
    """Reference mode, measurement filter, gains, noise and latency (defaults: the ideal simulator)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    reference: Literal["integrated", "measured"] = "integrated"
    lambda_1: float = Field(0.5, gt=0, description="q_r = q̃ + λ1 δt q̇_d (paper: 0.5)")
    filter_beta: float = Field(0.0, ge=0, lt=1, description="q̃_t = β q̃_{t−1} + (1 − β) q_t; 0: no filter")
    position_gain_scale: float = Field(1.0, gt=0, description="multiplies the robot's position gain")
    q_noise_std: float = Field(0.0, ge=0, description="rad, Gaussian noise on measured joint angles")
    q_dot_noise_std: float = Field(0.0, ge=0, description="rad/s, Gaussian noise on measured joint velocities")
    latency_steps: int = Field(0, ge=0, le=1000,
                               description="control periods between a measurement and its use")

    @property
    def ideal(self) -> bool:
        return self == InterfaceConfig()


class RobotInterface:
    """Measurements and references of N robots under one :class:`InterfaceConfig`; the noise comes
    from ``rng`` (the caller seeds it)."""

    MEASURED = ("q", "q_dot", "end_effector", "end_effector_orientation")
    """The :class:`SimState` fields a restarted robot's latency buffer takes from its new state."""

    def __init__(self, cfg: InterfaceConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        self._buffer: deque[SimState] = deque()
        self.filtered_q: np.ndarray | None = None

    def reset(self, state: SimState, ids: np.ndarray | None = None) -> SimState:
        """Start (or, for ``ids``, restart) the measurement of robots at rest in ``state``: the
        latency buffer and the filter are filled with the true state. Returns the measurement."""
        if ids is None or not self._buffer:
            self._buffer = deque([state] * (self.cfg.latency_steps + 1), maxlen=self.cfg.latency_steps + 1)
            self.filtered_q = state.q.copy()
            return state
        ids = np.asarray(ids, dtype=int)
        for k, old in enumerate(self._buffer):
            fields = {name: getattr(old, name).copy() for name in self.MEASURED}
            for name, values in fields.items():
                values[ids] = getattr(state, name)[ids]
            self._buffer[k] = replace(old, **fields)
        self.filtered_q[ids] = state.q[ids]
        return self.latest()

    def measure(self, state: SimState) -> SimState:
        """The state as the controller sees it: noisy, ``latency_steps`` periods old, q filtered."""
        cfg = self.cfg
        noisy = state
        if cfg.q_noise_std or cfg.q_dot_noise_std:
            noisy = replace(
                state,
                q=state.q + self.rng.normal(0.0, cfg.q_noise_std, state.q.shape) if cfg.q_noise_std else state.q,
                q_dot=(state.q_dot + self.rng.normal(0.0, cfg.q_dot_noise_std, state.q_dot.shape)
                       if cfg.q_dot_noise_std else state.q_dot),
            )
        self._buffer.append(noisy)
        delayed = self._buffer[0]
        self.filtered_q = cfg.filter_beta * self.filtered_q + (1.0 - cfg.filter_beta) * delayed.q
        return self.latest()

    def preview(self, state: SimState) -> SimState:
        """What :meth:`measure` would return for ``state``, without its sensor noise and without
        advancing the latency buffer or the filter (the last observation of a rollout that ends
        on this step; exact for an interface without noise)."""
        delayed = self._buffer[1] if self.cfg.latency_steps else state
        beta = self.cfg.filter_beta
        return replace(delayed, q=beta * self.filtered_q + (1.0 - beta) * delayed.q)

    def latest(self) -> SimState:
        delayed = self._buffer[0]
        return replace(delayed, q=self.filtered_q.copy())

    def reference(self, q_dot_desired: np.ndarray, dt: float) -> np.ndarray | None:
        """q_r = q̃ + λ1 δt q̇_d in ``measured`` mode; None in ``integrated`` mode (the simulator integrates)."""
        if self.cfg.reference == "integrated":
            return None
        return self.filtered_q + self.cfg.lambda_1 * dt * q_dot_desired
