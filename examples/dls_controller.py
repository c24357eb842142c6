"""A damped-least-squares velocity controller, a plug-in for ``bench eval`` and ``bench tables --add``.

    q̇_d = Jᵀ (J Jᵀ + λ² I)⁻¹ κ (x_goal − x)

J is the end effector's (3, n) position Jacobian at the measured angles, κ a gain (1/s) and λ (m)
the damping that keeps q̇_d bounded near singularities. In velocity mode the simulator clips q̇_d
to the joint velocity limits and tracks it with the joint PD motor, as for the learned policy::

    python -m bench eval suites/jaco_reach.yaml --controller examples.dls_controller:DampedLeastSquares
"""

from __future__ import annotations

import numpy as np


class DampedLeastSquares:
    """The Jacobian-transpose-damped pseudo-inverse law, one arm at a time."""

    control_mode = "velocity"

    def __init__(self, robot, dt: float, gain: float = 4.0, damping: float = 0.05) -> None:
        self.gain = gain
        self.damping = damping
        self.identity = np.eye(3)

    def reset(self, state, goal: np.ndarray) -> None:
        """Nothing to remember between trials."""

    def command(self, state, goal: np.ndarray, world) -> np.ndarray:
        """q̇_d (N, n) in rad/s toward ``goal`` (N, 3) from the measured ``state``."""
        velocity = self.gain * (goal - state.end_effector)
        q_dot = np.empty_like(state.q)
        for i, q in enumerate(state.q):
            jacobian = world.end_effector_jacobian(i, q)
            q_dot[i] = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + self.damping**2 * self.identity,
                                                    velocity[i])
        return q_dot
