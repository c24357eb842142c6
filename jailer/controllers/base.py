"""The controller interface: what the Table I and II protocol (``bench.evaluate``) runs."""

from __future__ import annotations

from typing import Literal, Protocol

import numpy as np

from jailer.sim import BulletWorld, SimState


class Controller(Protocol):
    """One controller drives a batch of N arms of one robot, all in one world.

    Construction: a registered controller takes its own parameters (``robot`` and, for instance,
    ``policy_file`` or ``gains``); a plug-in (``package.module:Class`` or an entry point of the group
    ``jailer_bench.controllers``) is built as ``Class(robot=robot, dt=dt)``, with ``robot`` a
    :class:`jailer.robots.Robot` (joint order, limits, velocity limits, home pose) and ``dt`` the
    control period in s. The harness builds it once before any trial, to check it.

    ``control_mode``:

    * ``"velocity"``: :meth:`command` returns q̇_d (N, n) in rad/s; the simulator clips it to the
      robot's velocity limits, integrates it into q_d (kept inside the joint limits) and the joint
      PD motor tracks (q_d, q̇_d), as the paper's eq. 1 and the learned policy.
    * ``"torque"``: :meth:`command` returns joint torques (N, n) in N·m, applied with the joint
      motors off; ``world`` is then a :class:`jailer.sim.TorqueWorld`, which also gives
      ``inverse_dynamics`` (M q̈ + C q̇ + g) and ``jacobian_terms`` (J, J̇q̇), as the OSC baselines use.

    ``reset(state, goal)`` is called once, at the start of a batch of trials, with the arms at rest
    at their start configurations; ``command(state, goal, world)`` once per control period until
    every trial of the batch has settled or the time cap passed (a settled arm is still commanded).
    ``state`` is a :class:`jailer.sim.SimState` as measured through the suite's robot interface: q
    (N, n) rad and q̇ (N, n) rad/s in ``robot.joints`` order, the end-effector point (N, 3) m and its
    orientation (N, 4, quaternion x, y, z, w), both in each arm's base frame, and, when the world
    tracks them, the link-sphere centres (N, L, 3) m. ``goal`` (N, 3) m is in the same frame and
    fixed for the trial. ``world`` may be queried (``end_effector_jacobian(i, q)``: the (3, n)
    position Jacobian of arm i at angles q, ``velocity_limits``, ``obstacle_centers``) but never
    stepped or reset: the harness does that.
    """

    control_mode: Literal["velocity", "torque"]

    def reset(self, state: SimState, goal: np.ndarray) -> None: ...

    def command(self, state: SimState, goal: np.ndarray, world: BulletWorld) -> np.ndarray: ...
