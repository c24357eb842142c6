"""The step fields a log leaves out because its reader computes them (``derived`` in the step table).

From step format 4 on, the writer does not store what follows from the rest of the step:

* ``end_effector`` and ``link_spheres``: forward kinematics of the logged joint angles ``q`` through
  the robot's URDF (:class:`bench.kinematics.ArmKinematics`, in the robot's base frame, as the
  simulator reports them), each link sphere its link's frame plus the rotated offset of
  :attr:`jailer.robots.Robot.link_spheres`, with the robot's sphere radii;
* ``link_obstacle_vectors``: d_i of eq. 3 (:func:`jailer.obstacles.nearest_obstacles`) from those
  spheres to the logged obstacles (a slot of radius 0 is empty);
* ``reward``: r, the sum of the logged reward terms in their order (eq. 2 plus the suite's terms;
  a record without terms, such as an evaluation's, has r = 0).

Exact up to float32: pybullet reports link frames as float32 world positions (an arm D metres from
the world's origin has them to about D × 6e-8 m) that differ from the URDF's kinematics of the same
angles by up to 1.2e-7 m even at the origin; the reader's kinematics of the logged float32 angles
is exact to their rounding (2.4e-7 m) wherever the arm stands, within 2.4e-7 m of pybullet's values
at the origin on the Jaco, the Baxter and the Gen3 (``tests/test_logging.py`` holds them to
1e-6 m), and d_i follows them. r from the float32 terms is within float32 rounding of the
environment's float64 sum. Only a field a record lacks is
computed, so a file of format 3, which stores them, reads as stored; link spheres and d_i are
computed for records with obstacles, which is when the environment and the evaluation log them
(:class:`bench.logging.RolloutLogger` refuses a first record that breaks that rule).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from bench.kinematics import ArmKinematics
from jailer.obstacles import nearest_obstacles, with_radii
from jailer.pose import rotate
from jailer.records import STEP_FIELDS, StepRecord
from jailer.robots import Robot

DERIVED = tuple(f.name for f in STEP_FIELDS if f.derived)
"""The fields the writer leaves out, in table order."""


class DerivedFields:
    """Computes the left-out fields (:data:`DERIVED`) of a robot's step records."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.kinematics = ArmKinematics(robot.urdf_file, robot.joints)
        self._sphere_links = [s.link for s in robot.link_spheres]
        self._sphere_offsets = np.array([s.center for s in robot.link_spheres], dtype=float).reshape(-1, 3)
        self.sphere_radii = np.array([s.radius for s in robot.link_spheres], dtype=float)

    def end_effector(self, q: np.ndarray) -> np.ndarray:
        """The end effector (M, 3) in the base frame at joint angles (M, n)."""
        link = self.robot.end_effector_link
        return self.kinematics.link_poses(np.asarray(q, dtype=np.float64), [link])[link][0]

    def complete(self, records: list[StepRecord]) -> list[StepRecord]:
        """``records`` with each field they lack computed (one batch of forward kinematics for all)."""
        need_spheres = self._sphere_links and any(
            r.obstacles is not None and (r.link_spheres is None or r.link_obstacle_vectors is None) for r in records)
        if not need_spheres and all(r.end_effector is not None and r.reward is not None for r in records):
            return records
        n_rob = records[0].num_robots
        links = [self.robot.end_effector_link, *(self._sphere_links if need_spheres else [])]
        poses = self.kinematics.link_poses(np.concatenate([r.q for r in records]).astype(np.float64), links)
        end_effector = poses[self.robot.end_effector_link][0].reshape(len(records), n_rob, 3)
        spheres = None
        if need_spheres:
            centres = [position + rotate(rotation, np.broadcast_to(offset, position.shape))
                       for (position, rotation), offset in
                       zip((poses[link] for link in self._sphere_links), self._sphere_offsets, strict=True)]
            spheres = np.stack(centres, axis=1).reshape(len(records), n_rob, len(centres), 3)
        out = []
        for t, record in enumerate(records):
            values: dict[str, np.ndarray] = {}
            if record.end_effector is None:
                values["end_effector"] = end_effector[t].astype(np.float32)
            if record.reward is None:
                terms = [np.asarray(v, dtype=np.float64) for v in record.reward_terms.values()]
                values["reward"] = (np.sum(terms, axis=0) if terms else np.zeros(n_rob)).astype(np.float32)
            if record.obstacles is not None and spheres is not None:
                if record.link_spheres is None:
                    values["link_spheres"] = with_radii(spheres[t], self.sphere_radii).astype(np.float32)
                if record.link_obstacle_vectors is None:
                    values["link_obstacle_vectors"] = self._vectors(spheres[t], record.obstacles)
            out.append(replace(record, **values) if values else record)
        return out

    def _vectors(self, centres: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
        """d_i (N, L, 3) from link-sphere centres (N, L, 3) to obstacle spheres (N, K, 4)."""
        obstacles = np.asarray(obstacles, dtype=np.float64)
        radii = obstacles[..., 3]
        d = nearest_obstacles(centres, self.sphere_radii, obstacles[..., :3], radii[:, None, :], radii > 0).d
        return d.astype(np.float32)
