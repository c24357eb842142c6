"""Operational space controllers of the paper's Appendix, in torque control.

OSC-V (velocity-based):
    ẋ_r = κ_p (x_d − x) + ẋ_d,   q̇_r = J⁺ ẋ_r − α (I − J⁺J) f,
    τ = M q̈_r + C q̇_r + g + k_d (q̇_r − q̇)                         (q̈_r by differencing q̇_r)
OSC-A (acceleration-based):
    ẍ_r = κ_p (x_d − x) + κ_d (ẋ_d − ẋ) + ẍ_d,   q̈_r = J⁺ (ẍ_r − J̇ q̇),
    τ = M q̈_r + C q̇ + g − (I − J⁺J)(k_d q̇ + α f)

Goals are fixed points (ẋ_d = ẍ_d = 0). f = q − q_home (continuous joints wrapped to ±π) is the
null-space force pulling the arm toward its home posture. M q̈ + C q̇ + g comes from pybullet's
inverse dynamics in one call: OSC-V's M q̈_r + C q̇_r + g is evaluated at (q, q̇_r, q̈_r) (so C is
taken at q̇_r, a second-order difference), OSC-A's M q̈_r + C q̇ + g at (q, q̇, q̈_r).

The joint-space gains act through the inertia: OSC-V's k_d (q̇_r − q̇) enters as M k_d (q̇_r − q̇) and
OSC-A's (I − J⁺J)(k_d q̇ + α f) as M (I − J⁺J)(k_d q̇ + α f), i.e. both are folded into the
acceleration handed to the inverse dynamics (k_d in 1/s, α in 1/s² for OSC-A, 1/s for OSC-V). A
scalar gain in N·m·s/rad is either unstable at the 100 Hz control rate on the Jaco's light wrist
(link inertias near 1e-3 kg·m²) or too weak at the shoulder: with the largest stable scalar
damping, OSC-A left the wrist spinning at its velocity limit in the null space (joints 4 and 6
counter-rotating near the wrist singularity). J is the end-effector point's position
Jacobian and J̇q̇ a forward difference of J along q̇ (see :class:`jailer.sim.TorqueWorld`).
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from jailer.robots import Robot
from jailer.sim import SimState, TorqueWorld


class OSCGains(BaseModel):
    """Gains of one OSC variant (units: κ_p 1/s for OSC-V, 1/s² for OSC-A; κ_d 1/s; k_d N·m·s/rad)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    kappa_p: float = Field(gt=0)
    kappa_d: float = Field(0.0, ge=0)
    k_d: float = Field(ge=0)
    alpha: float = Field(ge=0)


def _null_space_force(robot: Robot, q: np.ndarray) -> np.ndarray:
    diff = q - np.asarray(robot.home)
    continuous = np.asarray(robot.continuous)
    diff[:, continuous] = (diff[:, continuous] + np.pi) % (2 * np.pi) - np.pi
    return diff


class _OSC:
    control_mode = "torque"

    def __init__(self, robot: Robot, gains: OSCGains | dict, dt: float = 0.01) -> None:
        self.robot = robot
        self.gains = gains if isinstance(gains, OSCGains) else OSCGains(**gains)
        self.dt = dt
        self.identity = np.eye(robot.num_joints)

    def _pinv_and_projector(self, jacobian: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pinv = np.linalg.pinv(jacobian)
        return pinv, self.identity - pinv @ jacobian


class OSCV(_OSC):
    """Velocity-based OSC (the Appendix's first law)."""

    def reset(self, state: SimState, goal: np.ndarray) -> None:
        self._q_dot_r_prev: np.ndarray | None = None

    def command(self, state: SimState, goal: np.ndarray, world: TorqueWorld) -> np.ndarray:
        g = self.gains
        jacobian, _ = world.jacobian_terms(state)
        pinv, projector = self._pinv_and_projector(jacobian)
        x_dot_r = g.kappa_p * (goal - state.end_effector)
        f = _null_space_force(self.robot, state.q)
        q_dot_r = np.einsum("nij,nj->ni", pinv, x_dot_r) - g.alpha * np.einsum("nij,nj->ni", projector, f)
        prev = q_dot_r if self._q_dot_r_prev is None else self._q_dot_r_prev
        q_ddot_r = (q_dot_r - prev) / self.dt
        self._q_dot_r_prev = q_dot_r
        return world.inverse_dynamics(state.q, q_dot_r, q_ddot_r + g.k_d * (q_dot_r - state.q_dot))


class OSCA(_OSC):
    """Acceleration-based OSC (the Appendix's second law)."""

    def reset(self, state: SimState, goal: np.ndarray) -> None:
        pass

    def command(self, state: SimState, goal: np.ndarray, world: TorqueWorld) -> np.ndarray:
        g = self.gains
        jacobian, jacobian_dot_q_dot = world.jacobian_terms(state)
        pinv, projector = self._pinv_and_projector(jacobian)
        x_dot = np.einsum("nij,nj->ni", jacobian, state.q_dot)
        x_ddot_r = g.kappa_p * (goal - state.end_effector) - g.kappa_d * x_dot
        q_ddot_r = np.einsum("nij,nj->ni", pinv, x_ddot_r - jacobian_dot_q_dot)
        f = _null_space_force(self.robot, state.q)
        null_space = np.einsum("nij,nj->ni", projector, g.k_d * state.q_dot + g.alpha * f)
        return world.inverse_dynamics(state.q, state.q_dot, q_ddot_r - null_space)
