"""The only code that talks to pybullet.

:class:`BulletWorld` holds many copies of one robot in one DIRECT world; they have no collision
geometry between them (or stand far apart), so they never interact. :class:`ParallelWorld` splits
the robots over worker processes, one world per process, so that simulation uses every core while
the learner runs in the parent. Both expose the same three calls: ``reset``, ``step`` and ``read``.

Control follows the paper (Sec. II-A, eq. 1): the action q̇_d is clipped to the joint velocity
limits, integrated into q_d (kept inside the joint limits), and q_d, q̇_d are the targets of
pybullet's joint PD motor with the robot's gains and efforts.
"""

from __future__ import annotations

from jailer.sim.interface import InterfaceConfig, RobotInterface
from jailer.sim.parallel import ParallelWorld, make_world
from jailer.sim.world import (
    BulletWorld,
    ContactSample,
    ObstacleBodies,
    SimState,
    TorqueWorld,
    derived_urdf,
    solve_inverse_kinematics,
)

__all__ = [
    "BulletWorld", "ContactSample", "InterfaceConfig", "ObstacleBodies", "ParallelWorld", "RobotInterface", "SimState", "TorqueWorld", "derived_urdf", "make_world",
    "solve_inverse_kinematics",
]
