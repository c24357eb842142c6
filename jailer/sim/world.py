"""One pybullet DIRECT world with N copies of a robot."""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import pybullet
from pybullet_utils import bullet_client

from jailer.pose import rotate
from jailer.robots import Robot


@dataclass
class SimState:
    """Joint angles q, velocities q̇ (N, n), end-effector positions (N, 3) in each robot's base
    frame and orientations (N, 4, pybullet's x, y, z, w); with link-sphere tracking also the centres
    of the robot's link spheres (N, L, 3)."""

    q: np.ndarray
    q_dot: np.ndarray
    end_effector: np.ndarray
    end_effector_orientation: np.ndarray
    link_spheres: np.ndarray | None = None

    def rows(self, index: np.ndarray) -> SimState:
        """The state of robots ``index`` only."""
        return SimState(**{name: None if value is None else value[index] for name, value in vars(self).items()})


@dataclass
class ContactSample:
    """Robot-obstacle contact during the last control period, per robot (N,): the normal force and
    the tangential (friction) force magnitude, each summed over contact points and summed over the
    period's physics substeps, whether any point touched (distance ≤ 0), and the deepest point of
    the last substep in the robot's base frame (NaN without contact)."""

    normal: np.ndarray
    tangential: np.ndarray
    touching: np.ndarray
    point: np.ndarray


GEOMETRY = ("none", "collision", "full")


HULL_GRID_M = 0.003


def _hull_points_obj(source: Path, folder: Path) -> Path:
    """An OBJ of a mesh's vertices thinned to one per 3 mm grid cell, written once into ``folder``.

    pybullet collides with the convex hull of a mesh's vertices, and building that hull from the
    Jaco's full meshes (up to 26 k vertices a link) costs about 0.45 s per robot. The kept points
    are real vertices, so the hull shrinks by less than a grid cell (the link AABBs agree within
    0.1 mm); of them only the vertices of their convex hull are written (the same hull; pybullet
    then builds it from 4 k points a robot instead of 22 k, 2-3 times faster). The triangles only
    group the points, as the OBJ reader needs faces.
    """
    import trimesh
    from scipy.spatial import ConvexHull

    digest = hashlib.sha256(f"{source}:{HULL_GRID_M}:hull-vertices".encode()).hexdigest()[:8]
    target = folder / f"{source.stem}-hull-{digest}.obj"
    if not target.exists():
        vertices = np.asarray(trimesh.load(str(source), force="mesh").vertices)
        _, keep = np.unique(np.round(vertices / HULL_GRID_M).astype(np.int64), axis=0, return_index=True)
        points = vertices[np.sort(keep)]
        points = points[np.sort(ConvexHull(points).vertices)]
        points = np.concatenate([points, points[: (-len(points)) % 3]])
        lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in points]
        lines += [f"f {i + 1} {i + 2} {i + 3}" for i in range(0, len(points), 3)]
        tmp = target.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text("\n".join(lines) + "\n")
        tmp.replace(target)
    return target


def derived_urdf(robot: Robot, geometry: str = "none") -> Path:
    """Write (once, into the temp folder) the robot's URDF as the simulator loads it.

    The continuous joints lose the URDF's ±2π bounds so that pybullet never stops them, and mesh
    URIs become absolute paths. ``geometry``: "none" drops <visual> and <collision> (the dynamics
    are unchanged and loading is instant); "collision" keeps only <collision>, with Collada meshes
    replaced by thinned OBJ point sets of the same convex hull (see :func:`_hull_points_obj`;
    loading drops from about 0.9 s to a few tens of ms per robot); "full" keeps both as they are.
    """
    if geometry not in GEOMETRY:
        raise ValueError(f"geometry must be one of {GEOMETRY}, got {geometry!r}")
    source = robot.urdf_file
    tree = ET.parse(source)
    root = tree.getroot()
    continuous = {j for j, c in zip(robot.joints, robot.continuous) if c}
    for joint in root.iter("joint"):
        if joint.get("name") in continuous:
            limit = joint.find("limit")
            if limit is not None:
                limit.attrib.pop("lower", None)
                limit.attrib.pop("upper", None)
    dropped = {"none": ("visual", "collision"), "collision": ("visual",), "full": ()}[geometry]
    for link in root.iter("link"):
        for tag in dropped:
            for element in link.findall(tag):
                link.remove(element)
    folder = Path(tempfile.gettempdir()) / "jailer-bench-urdf"
    folder.mkdir(parents=True, exist_ok=True)
    for mesh in root.iter("mesh"):
        # The derived file lives in the temp folder, where pybullet cannot resolve package:// URIs.
        uri = mesh.get("filename", "")
        if uri.startswith("package://"):
            mesh.set("filename", str(robot.search_path / uri[len("package://"):]))
        elif uri and not Path(uri).is_absolute():
            mesh.set("filename", str(source.parent / uri))
        if geometry == "collision" and mesh.get("filename", "").lower().endswith(".dae"):
            mesh.set("filename", str(_hull_points_obj(Path(mesh.get("filename")), folder)))
    text = ET.tostring(root, encoding="unicode")
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    path = folder / f"{robot.name}-{geometry}-{digest}.urdf"
    if not path.exists():
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        tmp.replace(path)
    return path


@dataclass(frozen=True)
class ObstacleBodies:
    """Static sphere bodies per robot for evaluation: ``slots`` per robot, of ``radius`` (m) and
    lateral friction ``friction`` (the robot's links get 1.0, and Bullet multiplies the two)."""

    slots: int
    radius: float
    friction: float = 1.0


HOLD_FORCE = 1e4
"""Force limit (N·m, or N for a prismatic joint) of the motors that keep a robot's held joints at
their angles: far above any gravity load, so a held joint is rigid rather than a model of a drive."""


PARKING_DEPTH = 5.0
"""Unused obstacle slots wait this far (m) below their robot's base, out of reach."""


class BulletWorld:
    """N robots in one DIRECT world, stepped together at the control period ``dt``.

    ``geometry``: see :func:`derived_urdf`. ``link_spheres``: also report the centres of the
    robot's link spheres in :meth:`read`. ``obstacles``: create that many static sphere bodies per
    robot (placed by :meth:`set_obstacles`) and record robot-obstacle contact at every physics
    substep (:attr:`contact`); it needs collision geometry and robots far enough apart.
    The robot's ``held_joints`` are put at their angles on every reset and kept there by a stiff
    position motor (limit :data:`HOLD_FORCE`) that persists across steps.
    """

    def __init__(
        self,
        robot: Robot,
        num_robots: int,
        dt: float = 0.01,
        substeps: int = 1,
        geometry: str = "none",
        spacing: float = 2.0,
        link_spheres: bool = False,
        obstacles: ObstacleBodies | None = None,
        position_gain_scale: float = 1.0,
    ) -> None:
        self.robot = robot
        self.num_robots = num_robots
        self.dt = dt
        self.substeps = substeps
        self.client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        # The hot path (step, read) calls pybullet's functions with the client id: BulletClient's
        # attribute lookup costs a few microseconds per call, about a fifth of a robot-step.
        self._cid = self.client._client
        self.client.setAdditionalSearchPath(str(robot.search_path))
        self.client.setGravity(0, 0, -9.81)
        self.client.setTimeStep(dt / substeps)
        if obstacles is not None and geometry == "none":
            raise ValueError("obstacle bodies need the robot's collision geometry (geometry='collision')")
        urdf = str(derived_urdf(robot, geometry))
        side = max(1, math.ceil(math.sqrt(num_robots)))
        self.base_positions = np.array(
            [[(i % side) * spacing, (i // side) * spacing, 0.0] for i in range(num_robots)], dtype=float
        )
        flags = pybullet.URDF_USE_INERTIA_FROM_FILE
        self.bodies = [
            self.client.loadURDF(urdf, basePosition=pos.tolist(), useFixedBase=True, flags=flags)
            for pos in self.base_positions
        ]
        names = {
            self.client.getJointInfo(self.bodies[0], j)[1].decode(): j
            for j in range(self.client.getNumJoints(self.bodies[0]))
        }
        link_names = {
            self.client.getJointInfo(self.bodies[0], j)[12].decode(): j
            for j in range(self.client.getNumJoints(self.bodies[0]))
        }
        self.joint_indices = [names[j] for j in robot.joints]
        self.held_indices = [names[j] for j, _ in robot.held_joints]
        self.held_angles = [float(a) for _, a in robot.held_joints]
        self._movable = [
            j for j in range(self.client.getNumJoints(self.bodies[0]))
            if self.client.getJointInfo(self.bodies[0], j)[2] != pybullet.JOINT_FIXED
        ]
        self._columns = [self._movable.index(j) for j in self.joint_indices]
        self._controls_all = self._movable == self.joint_indices
        self.end_effector_index = link_names[robot.end_effector_link]
        self.track_link_spheres = link_spheres
        self.sphere_links = [link_names[s.link] for s in robot.link_spheres]
        self.sphere_offsets = np.array([s.center for s in robot.link_spheres], dtype=float).reshape(-1, 3)
        self.sphere_radii = np.array([s.radius for s in robot.link_spheres], dtype=float)
        self.lower = np.array(robot.joint_lower)
        self.upper = np.array(robot.joint_upper)
        self.velocity_limits = np.array(robot.velocity_limits)
        n = robot.num_joints
        self._kp = [robot.position_gain * position_gain_scale] * n
        self._kd = [robot.velocity_gain] * n
        self._efforts = list(robot.efforts)
        self.obstacle_spec = obstacles
        self.obstacle_bodies = np.empty((num_robots, 0), dtype=int)
        self.obstacle_centers = np.empty((num_robots, 0, 3))
        self.obstacle_active = np.empty((num_robots, 0), dtype=bool)
        self.contact = self._no_contact()
        if obstacles is not None:
            self._create_obstacles(obstacles)
        self.q_desired = np.tile(np.asarray(robot.home, dtype=float), (num_robots, 1))
        self.retired = np.zeros(num_robots, dtype=bool)
        self._last: SimState | None = None
        self.reset(np.arange(num_robots), self.q_desired.copy())

    def _create_obstacles(self, spec: ObstacleBodies) -> None:
        shape = self.client.createCollisionShape(pybullet.GEOM_SPHERE, radius=spec.radius)
        for body in self.bodies:
            for link in range(-1, self.client.getNumJoints(body)):
                self.client.changeDynamics(body, link, lateralFriction=1.0)
        bodies = np.empty((self.num_robots, spec.slots), dtype=int)
        for i, base in enumerate(self.base_positions):
            for k in range(spec.slots):
                bodies[i, k] = self.client.createMultiBody(
                    baseMass=0.0, baseCollisionShapeIndex=shape, basePosition=self._parking(base, k).tolist()
                )
                self.client.changeDynamics(int(bodies[i, k]), -1, lateralFriction=spec.friction)
        self.obstacle_bodies = bodies
        self.obstacle_centers = np.zeros((self.num_robots, spec.slots, 3))
        self.obstacle_active = np.zeros((self.num_robots, spec.slots), dtype=bool)
        self._obstacle_owner = {int(b): i for i, row in enumerate(bodies) for b in row}
        self._robot_of_body = {int(b): i for i, b in enumerate(self.bodies)}

    @staticmethod
    def _parking(base: np.ndarray, slot: int) -> np.ndarray:
        return base + np.array([0.0, 0.0, -PARKING_DEPTH - slot])

    def set_obstacles(self, ids: np.ndarray, centers: np.ndarray, active: np.ndarray) -> None:
        """Move the obstacle bodies of robots ``ids`` to ``centers`` (len(ids), slots, 3; base
        frame); slots not ``active`` are parked out of reach."""
        for row, i in enumerate(np.asarray(ids, dtype=int)):
            for k, body in enumerate(self.obstacle_bodies[i]):
                where = self.base_positions[i] + centers[row, k] if active[row, k] else self._parking(
                    self.base_positions[i], k)
                self.client.resetBasePositionAndOrientation(int(body), where.tolist(), [0.0, 0.0, 0.0, 1.0])
            self.obstacle_centers[i] = centers[row]
            self.obstacle_active[i] = active[row]

    def _no_contact(self) -> ContactSample:
        n = self.num_robots
        return ContactSample(np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool), np.full((n, 3), np.nan))

    def _simulate_period(self) -> None:
        """Run the period's physics substeps, accumulating robot-obstacle contact forces."""
        sample = self._no_contact()
        for _ in range(self.substeps):
            pybullet.stepSimulation(physicsClientId=self._cid)
            if self.obstacle_spec is not None:
                self._accumulate_contacts(sample)
        self.contact = sample

    def _accumulate_contacts(self, sample: ContactSample) -> None:
        """Add this substep's robot-obstacle contact points to ``sample``.

        One query for the whole world (a query per robot cost a Python loop over every robot at
        every substep). Points come in the order of the world's contact manifolds, as the per-robot
        queries gave them, so every sum is taken in the same order; a point whose body A is the
        obstacle is read from the robot's side (its position on B; the friction directions only
        change sign, which leaves ‖f₁ê₁ + f₂ê₂‖ as it is)."""
        deepest = np.zeros(self.num_robots)
        robot_of, owner = self._robot_of_body, self._obstacle_owner
        per_robot: dict[int, list] = {}
        for point in pybullet.getContactPoints(physicsClientId=self._cid):
            a, b, distance = point[1], point[2], point[8]
            if distance > 0.0:
                continue
            i = robot_of.get(a)
            if i is not None and owner.get(b) == i:
                per_robot.setdefault(i, []).append((point, 5))
            elif (i := robot_of.get(b)) is not None and owner.get(a) == i:
                per_robot.setdefault(i, []).append((point, 6))
        for i, points in per_robot.items():
            for point, on_robot in points:
                distance = point[8]
                friction = point[10] * np.asarray(point[11]) + point[12] * np.asarray(point[13])
                sample.normal[i] += point[9]
                sample.tangential[i] += float(np.linalg.norm(friction))
                sample.touching[i] = True
                if distance <= deepest[i]:
                    deepest[i] = distance
                    sample.point[i] = np.asarray(point[on_robot]) - self.base_positions[i]

    def reset(self, ids: np.ndarray, q: np.ndarray) -> SimState:
        """Place robots ``ids`` at angles ``q`` (len(ids), n) at rest, with q_d = q."""
        ids = np.asarray(ids, dtype=int)
        self._wake(ids[self.retired[ids]])
        for k, i in enumerate(ids):
            body = self.bodies[i]
            for j, angle in zip(self.joint_indices, q[k]):
                self.client.resetJointState(body, j, float(angle), 0.0)
            self._hold(body)
            self.q_desired[i] = q[k]
        return self.read()

    def _hold(self, body: int) -> None:
        """Put the held joints of ``body`` at rest at their angles and (re)set their motors."""
        if not self.held_indices:
            return
        for j, angle in zip(self.held_indices, self.held_angles):
            self.client.resetJointState(body, j, angle, 0.0)
        h = len(self.held_indices)
        self.client.setJointMotorControlArray(
            body,
            self.held_indices,
            pybullet.POSITION_CONTROL,
            targetPositions=self.held_angles,
            targetVelocities=[0.0] * h,
            positionGains=[1.0] * h,
            velocityGains=[1.0] * h,
            forces=[HOLD_FORCE] * h,
        )

    def step(self, q_dot_desired: np.ndarray, q_reference: np.ndarray | None = None) -> SimState:
        """Apply one control period of the joint PD law (eq. 1) and return the new state.

        The position target is q_d = ∫ q̇_d dt, or ``q_reference`` when given (the deployment
        reference of :mod:`jailer.sim.interface`); either is kept inside the joint limits."""
        q_dot_desired = np.clip(q_dot_desired, -self.velocity_limits, self.velocity_limits)
        target = self.q_desired + q_dot_desired * self.dt if q_reference is None else q_reference
        self.q_desired = np.clip(target, self.lower, self.upper)
        motors, cid, joints = pybullet.setJointMotorControlArray, self._cid, self.joint_indices
        for body, q_d, q_dot_d, gone in zip(self.bodies, self.q_desired.tolist(), q_dot_desired.tolist(), self.retired):
            if gone:
                continue
            motors(body, joints, pybullet.POSITION_CONTROL, targetPositions=q_d, targetVelocities=q_dot_d,
                   positionGains=self._kp, velocityGains=self._kd, forces=self._efforts, physicsClientId=cid)
        self._simulate_period()
        return self.read()

    def read(self) -> SimState:
        """Batch read of q, q̇ and the end-effector position of every robot (and, when tracked,
        of the link-sphere centres: link frame position + R · the sphere's offset). The pybullet
        replies of all robots are gathered first and turned into arrays at once."""
        if not self.retired.any():
            self._last = self._read(self.bodies, self.base_positions)
            return self._last
        live = self.live()
        fresh = self._read([self.bodies[i] for i in live], self.base_positions[live])
        merged = {}
        for name, old in vars(self._last).items():
            if old is not None:
                old = old.copy()
                old[live] = getattr(fresh, name)
            merged[name] = old
        self._last = SimState(**merged)
        return self._last

    def live(self) -> np.ndarray:
        """The indices of the robots still in the simulation (not retired)."""
        return np.flatnonzero(~self.retired)

    def retire(self, ids: np.ndarray) -> None:
        """Take robots ``ids`` out of the simulation until their next :meth:`reset` (a trial that has
        ended): their bodies are put to sleep, which Bullet's solver and integrator skip (about an
        eighth of an awake robot's cost), they are no longer commanded, and :meth:`read` keeps their
        last state. The other robots' motion does not change, to the bit (tests/test_evaluate.py);
        removing the bodies instead would be cheaper still, but it reorders Bullet's contact
        manifolds and moves other robots' trials by up to millimetres."""
        ids = np.asarray(ids, dtype=int)
        self._set_activation(ids[~self.retired[ids]], pybullet.ACTIVATION_STATE_ENABLE_SLEEPING,
                             pybullet.ACTIVATION_STATE_SLEEP)
        self.retired[ids] = True

    def _wake(self, ids: np.ndarray) -> None:
        """Bring retired robots ``ids`` back: awake, and never put to sleep by Bullet (as loaded)."""
        self._set_activation(ids, pybullet.ACTIVATION_STATE_WAKE_UP, pybullet.ACTIVATION_STATE_DISABLE_SLEEPING)
        self.retired[ids] = False

    def _set_activation(self, ids: np.ndarray, *states: int) -> None:
        """Apply Bullet's activation ``states``, in order, to every link of robots ``ids``."""
        cid = self._cid
        for i in ids:
            body = self.bodies[i]
            for link in range(-1, pybullet.getNumJoints(body, physicsClientId=cid)):
                for state in states:
                    pybullet.changeDynamics(body, link, activationState=state, physicsClientId=cid)

    def _read(self, bodies: list[int], base_positions: np.ndarray) -> SimState:
        joint_states, link_state, link_states = pybullet.getJointStates, pybullet.getLinkState, pybullet.getLinkStates
        cid, joints, n = self._cid, self.joint_indices, len(bodies)
        states = [joint_states(body, joints, physicsClientId=cid) for body in bodies]
        q = np.array([[s[0] for s in robot] for robot in states], dtype=float).reshape(n, len(joints))
        q_dot = np.array([[s[1] for s in robot] for robot in states], dtype=float).reshape(q.shape)
        if not self.track_link_spheres:
            ee = [link_state(body, self.end_effector_index, computeForwardKinematics=True, physicsClientId=cid)
                  for body in bodies]
            position = np.array([link[4] for link in ee], dtype=float).reshape(n, 3)
            orientation = np.array([link[5] for link in ee], dtype=float).reshape(n, 4)
            return SimState(q=q, q_dot=q_dot, end_effector=position - base_positions,
                            end_effector_orientation=orientation)
        links = [self.end_effector_index, *self.sphere_links]
        replies = [link_states(body, links, computeForwardKinematics=True, physicsClientId=cid) for body in bodies]
        positions = np.array([[link[4] for link in robot] for robot in replies], dtype=float)
        orientations = np.array([[link[5] for link in robot] for robot in replies], dtype=float)
        positions = positions.reshape(n, len(links), 3)
        orientations = orientations.reshape(n, len(links), 4)
        positions -= base_positions[:, None]
        spheres = positions[:, 1:] + rotate(orientations[:, 1:], np.broadcast_to(self.sphere_offsets, positions[:, 1:].shape))
        return SimState(q=q, q_dot=q_dot, end_effector=positions[:, 0], end_effector_orientation=orientations[:, 0],
                        link_spheres=spheres)

    def _all_joint_values(
        self, i: int, values: np.ndarray, others: Literal["current", "zero"] = "current"
    ) -> list[float]:
        """One value per movable joint of robot ``i``, as pybullet's Jacobian and dynamics calls take
        them: ``values`` (n,) for the controlled joints, and for the others (the held joints) their
        current angle (``others="current"``) or zero (``others="zero"``, for rates)."""
        if self._controls_all:
            return list(map(float, values))
        if others == "current":
            full = np.array([s[0] for s in self.client.getJointStates(self.bodies[i], self._movable)])
        else:
            full = np.zeros(len(self._movable))
        full[self._columns] = values
        return full.tolist()

    def end_effector_jacobian(self, i: int, q: np.ndarray) -> np.ndarray:
        """Position Jacobian (3, n) of robot ``i``'s end-effector point at angles ``q`` (the held
        joints where they are), columns of the controlled joints."""
        zeros = [0.0] * len(self._movable)
        q_all = self._all_joint_values(i, q)
        linear, _ = self.client.calculateJacobian(
            self.bodies[i], self.end_effector_index, [0.0, 0.0, 0.0], q_all, zeros, zeros
        )
        return np.asarray(linear)[:, self._columns]

    def jacobians(self, q: np.ndarray, spheres: np.ndarray | None = None,
                  hand_points: np.ndarray | None = None) -> np.ndarray:
        """Position Jacobians (N, 1 + L + P, 3, n) of every robot at angles ``q`` (N, n): the
        end-effector point's, then each link sphere centre's, then those of ``hand_points`` (P, 3),
        points fixed in the end-effector's link frame (the pose law's three points, jailer/pose.py);
        the held joints where they are, columns of the controlled joints. ``spheres`` (N, L) bool:
        only those spheres' Jacobians, the others NaN (each is a pybullet call; the avoidance law
        needs only the spheres near an obstacle). Retired robots' rows are zero (:meth:`retire`:
        their commands are not used)."""
        zeros = [0.0] * len(self._movable)
        # pybullet 3.2.7 takes the Jacobian's point in the URDF link frame, as the sphere offsets are
        # given (measured against finite differences: tests/test_avoid.py).
        extra = [] if hand_points is None else [(self.end_effector_index, p) for p in np.asarray(hand_points).tolist()]
        points = [(self.end_effector_index, [0.0, 0.0, 0.0]), *zip(self.sphere_links, self.sphere_offsets.tolist()),
                  *extra]
        wanted = np.ones((self.num_robots, len(points)), dtype=bool)
        if spheres is not None:
            wanted[:, 1:1 + len(self.sphere_links)] = spheres
        jacobian, cid = pybullet.calculateJacobian, self._cid
        out = np.full((self.num_robots, len(points), 3, len(self._movable)), np.nan)
        out[self.retired] = 0.0
        for i in self.live():
            body = self.bodies[i]
            q_all = self._all_joint_values(i, q[i])
            for k in np.flatnonzero(wanted[i]):
                link, point = points[k]
                out[i, k] = jacobian(body, link, point, q_all, zeros, zeros, physicsClientId=cid)[0]
        return out[..., self._columns]

    def close(self) -> None:
        if self.client is not None:
            self.client.disconnect()
            self.client = None


class TorqueWorld(BulletWorld):
    """A :class:`BulletWorld` under direct torque control, with the model terms OSC needs
    (inverse dynamics M q̈ + C q̇ + g, the end-effector Jacobian J and J̇q̇).

    pybullet's default velocity motors are switched off (zero force), so only the commanded torques
    (clipped to the joint efforts) and gravity act. The joints keep the robot's velocity limits
    (pybullet's maxJointVelocity), the same limits the learned policy's q̇_d is clipped to. J̇q̇ is taken by a forward difference of the
    Jacobian along the motion, J̇q̇ ≈ (J(q + ε q̇) − J(q)) q̇ / ε with ε = 1e-4 s: exact to first
    order and free of the noise of differentiating measured velocities.
    """

    JDOT_EPS = 1e-4

    def __init__(self, robot: Robot, num_robots: int, **kwargs) -> None:
        super().__init__(robot, num_robots, **kwargs)
        n = robot.num_joints
        for body in self.bodies:
            self.client.setJointMotorControlArray(body, self.joint_indices, pybullet.VELOCITY_CONTROL, forces=[0.0] * n)
            for j, limit in zip(self.joint_indices, robot.velocity_limits):
                self.client.changeDynamics(body, j, maxJointVelocity=limit)
        self.efforts = np.asarray(robot.efforts)

    def step(self, torques: np.ndarray) -> SimState:  # type: ignore[override]
        """Apply joint torques τ (N, n), clipped to the efforts, for one control period."""
        torques = np.clip(torques, -self.efforts, self.efforts)
        for i in self.live():
            self.client.setJointMotorControlArray(self.bodies[i], self.joint_indices, pybullet.TORQUE_CONTROL,
                                                  forces=torques[i].tolist())
        self._simulate_period()
        return self.read()

    def inverse_dynamics(self, q: np.ndarray, q_dot: np.ndarray, q_ddot: np.ndarray) -> np.ndarray:
        """τ = M(q) q̈ + C(q, q̇) q̇ + g(q), (N, n); with q̈ = 0 this is C q̇ + g. Held joints enter
        at their current angles and at rest. Zero for retired robots (:meth:`retire`)."""
        tau = np.zeros((self.num_robots, len(self.joint_indices)))
        for i in self.live():
            tau[i] = np.asarray(self.client.calculateInverseDynamics(
                self.bodies[i], self._all_joint_values(i, q[i]), self._all_joint_values(i, q_dot[i], "zero"),
                self._all_joint_values(i, q_ddot[i], "zero"),
            ))[self._columns]
        return tau

    def jacobian_terms(self, state: SimState) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position Jacobian J (N, 3, n) and drift J̇q̇ (N, 3); zero for retired robots
        (:meth:`retire`)."""
        jac = np.zeros((self.num_robots, 3, len(self.joint_indices)))
        ahead = np.zeros_like(jac)
        for i in self.live():
            jac[i] = self.end_effector_jacobian(i, state.q[i])
            ahead[i] = self.end_effector_jacobian(i, state.q[i] + self.JDOT_EPS * state.q_dot[i])
        return jac, np.einsum("nij,nj->ni", ahead - jac, state.q_dot) / self.JDOT_EPS


def solve_inverse_kinematics(
    world: BulletWorld,
    targets: np.ndarray,
    rng: np.random.Generator,
    attempts: int = 8,
    iterations: int = 150,
    tolerance: float = 1e-3,
    damping: float = 0.05,
    ids: np.ndarray | None = None,
    home_first: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles that put each robot's end effector at ``targets`` (N, 3), by damped least
    squares, Δq = Jᵀ(JJᵀ + λ²I)⁻¹ e, clamped to the joint limits.

    The first attempt starts at home (unless ``home_first`` is false), later ones at uniformly
    random angles (within the limits, or ±π for continuous joints) from ``rng``. pybullet's own IK placed the Jaco at only 59 % of R4
    start points; this reached all of 300 in a prototype. Returns the angles and the residual
    error (m). Leaves every robot at rest at its solution. ``ids``: solve only for these robots of
    the world (``targets`` then has one row per id); the others are left as they are.
    """
    robot = world.robot
    home = np.asarray(robot.home, dtype=float)
    lower = np.where(np.isinf(world.lower), home - np.pi, world.lower)
    upper = np.where(np.isinf(world.upper), home + np.pi, world.upper)
    ids = np.arange(world.num_robots) if ids is None else np.asarray(ids, dtype=int)
    best_q = np.tile(home, (len(ids), 1))
    best_err = np.full(len(ids), np.inf)
    world_targets = targets + world.base_positions[ids]
    client = world.client
    for attempt in range(attempts):
        todo = np.flatnonzero(best_err > tolerance)
        if len(todo) == 0:
            break
        start = home if attempt == 0 and home_first else None
        for k in todo:
            i = ids[k]
            body = world.bodies[i]
            q = start.copy() if start is not None else rng.uniform(lower, upper)
            err = np.inf
            for _ in range(iterations):
                for j, angle in zip(world.joint_indices, q):
                    client.resetJointState(body, j, float(angle), 0.0)
                ee = np.asarray(client.getLinkState(body, world.end_effector_index, computeForwardKinematics=True)[4])
                e = world_targets[k] - ee
                err = float(np.linalg.norm(e))
                if err < tolerance * 0.2:
                    break
                jac = world.end_effector_jacobian(i, q)
                dq = jac.T @ np.linalg.solve(jac @ jac.T + damping**2 * np.eye(3), e)
                q = np.clip(q + dq, world.lower, world.upper)
            if err < best_err[k]:
                best_err[k], best_q[k] = err, q
    world.reset(ids, best_q)
    return best_q, best_err

