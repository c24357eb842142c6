"""One pybullet DIRECT world with N copies of a robot."""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet
from pybullet_utils import bullet_client

from jailer.robots import Robot


@dataclass
class SimState:
    """Joint angles q, velocities q̇ (N, n) and end-effector positions (N, 3) in each robot's base frame."""

    q: np.ndarray
    q_dot: np.ndarray
    end_effector: np.ndarray


def derived_urdf(robot: Robot, with_geometry: bool) -> Path:
    """Write (once, into the temp folder) the robot's URDF as the simulator loads it.

    The continuous joints lose the URDF's ±2π bounds so that pybullet never stops them, and mesh
    URIs become absolute paths. Without geometry the <visual> and <collision> elements are dropped: loading the Jaco's Collada
    collision meshes costs about 0.45 s per robot and the dynamics are unchanged.
    """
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
    if not with_geometry:
        for link in root.iter("link"):
            for tag in ("visual", "collision"):
                for element in link.findall(tag):
                    link.remove(element)
    for mesh in root.iter("mesh"):
        # The derived file lives in the temp folder, where pybullet cannot resolve package:// URIs.
        uri = mesh.get("filename", "")
        if uri.startswith("package://"):
            mesh.set("filename", str(robot.search_path / uri[len("package://"):]))
        elif uri and not Path(uri).is_absolute():
            mesh.set("filename", str(source.parent / uri))
    text = ET.tostring(root, encoding="unicode")
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    folder = Path(tempfile.gettempdir()) / "jailer-bench-urdf"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{robot.name}-{'geom' if with_geometry else 'bare'}-{digest}.urdf"
    if not path.exists():
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        tmp.replace(path)
    return path


class BulletWorld:
    """N robots in one DIRECT world, stepped together at the control period ``dt``."""

    def __init__(
        self,
        robot: Robot,
        num_robots: int,
        dt: float = 0.01,
        substeps: int = 1,
        with_geometry: bool = False,
        spacing: float = 2.0,
    ) -> None:
        self.robot = robot
        self.num_robots = num_robots
        self.dt = dt
        self.substeps = substeps
        self.client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        self.client.setAdditionalSearchPath(str(robot.search_path))
        self.client.setGravity(0, 0, -9.81)
        self.client.setTimeStep(dt / substeps)
        urdf = str(derived_urdf(robot, with_geometry))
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
        self.end_effector_index = link_names[robot.end_effector_link]
        self.lower = np.array(robot.joint_lower)
        self.upper = np.array(robot.joint_upper)
        self.velocity_limits = np.array(robot.velocity_limits)
        n = robot.num_joints
        self._kp = [robot.position_gain] * n
        self._kd = [robot.velocity_gain] * n
        self._efforts = list(robot.efforts)
        self.q_desired = np.tile(np.asarray(robot.home, dtype=float), (num_robots, 1))
        self.reset(np.arange(num_robots), self.q_desired.copy())

    def reset(self, ids: np.ndarray, q: np.ndarray) -> SimState:
        """Place robots ``ids`` at angles ``q`` (len(ids), n) at rest, with q_d = q."""
        for k, i in enumerate(np.asarray(ids, dtype=int)):
            body = self.bodies[i]
            for j, angle in zip(self.joint_indices, q[k]):
                self.client.resetJointState(body, j, float(angle), 0.0)
            self.q_desired[i] = q[k]
        return self.read()

    def step(self, q_dot_desired: np.ndarray) -> SimState:
        """Apply one control period of the joint PD law (eq. 1) and return the new state."""
        q_dot_desired = np.clip(q_dot_desired, -self.velocity_limits, self.velocity_limits)
        self.q_desired = np.clip(self.q_desired + q_dot_desired * self.dt, self.lower, self.upper)
        for i, body in enumerate(self.bodies):
            self.client.setJointMotorControlArray(
                body,
                self.joint_indices,
                pybullet.POSITION_CONTROL,
                targetPositions=self.q_desired[i].tolist(),
                targetVelocities=q_dot_desired[i].tolist(),
                positionGains=self._kp,
                velocityGains=self._kd,
                forces=self._efforts,
            )
        for _ in range(self.substeps):
            self.client.stepSimulation()
        return self.read()

    def read(self) -> SimState:
        """Batch read of q, q̇ and the end-effector position of every robot."""
        n = len(self.joint_indices)
        q = np.empty((self.num_robots, n))
        q_dot = np.empty((self.num_robots, n))
        ee = np.empty((self.num_robots, 3))
        for i, body in enumerate(self.bodies):
            states = self.client.getJointStates(body, self.joint_indices)
            q[i] = [s[0] for s in states]
            q_dot[i] = [s[1] for s in states]
            ee[i] = self.client.getLinkState(body, self.end_effector_index, computeForwardKinematics=True)[4]
        return SimState(q=q, q_dot=q_dot, end_effector=ee - self.base_positions)

    def end_effector_jacobian(self, i: int, q: np.ndarray) -> np.ndarray:
        """Position Jacobian (3, n) of robot ``i``'s end-effector point at angles ``q``."""
        zeros = [0.0] * len(q)
        linear, _ = self.client.calculateJacobian(
            self.bodies[i], self.end_effector_index, [0.0, 0.0, 0.0], list(map(float, q)), zeros, zeros
        )
        return np.asarray(linear)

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
        for i, body in enumerate(self.bodies):
            self.client.setJointMotorControlArray(body, self.joint_indices, pybullet.TORQUE_CONTROL,
                                                  forces=torques[i].tolist())
        for _ in range(self.substeps):
            self.client.stepSimulation()
        return self.read()

    def inverse_dynamics(self, q: np.ndarray, q_dot: np.ndarray, q_ddot: np.ndarray) -> np.ndarray:
        """τ = M(q) q̈ + C(q, q̇) q̇ + g(q), (N, n); with q̈ = 0 this is C q̇ + g."""
        return np.stack(
            [
                np.asarray(self.client.calculateInverseDynamics(b, q[i].tolist(), q_dot[i].tolist(), q_ddot[i].tolist()))
                for i, b in enumerate(self.bodies)
            ]
        )

    def jacobian_terms(self, state: SimState) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position Jacobian J (N, 3, n) and drift J̇q̇ (N, 3)."""
        jac = np.stack([self.end_effector_jacobian(i, state.q[i]) for i in range(self.num_robots)])
        ahead = np.stack(
            [self.end_effector_jacobian(i, state.q[i] + self.JDOT_EPS * state.q_dot[i]) for i in range(self.num_robots)]
        )
        return jac, np.einsum("nij,nj->ni", ahead - jac, state.q_dot) / self.JDOT_EPS


def solve_inverse_kinematics(
    world: BulletWorld,
    targets: np.ndarray,
    rng: np.random.Generator,
    attempts: int = 8,
    iterations: int = 150,
    tolerance: float = 1e-3,
    damping: float = 0.05,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles that put each robot's end effector at ``targets`` (N, 3), by damped least
    squares, Δq = Jᵀ(JJᵀ + λ²I)⁻¹ e, clamped to the joint limits.

    The first attempt starts at home, later ones at uniformly random angles (within the limits, or
    ±π for continuous joints) from ``rng``. pybullet's own IK placed the Jaco at only 59 % of R4
    start points; this reached all of 300 in a prototype. Returns the angles and the residual
    error (m). Leaves every robot at rest at its solution.
    """
    robot = world.robot
    home = np.asarray(robot.home, dtype=float)
    lower = np.where(np.isinf(world.lower), home - np.pi, world.lower)
    upper = np.where(np.isinf(world.upper), home + np.pi, world.upper)
    best_q = np.tile(home, (world.num_robots, 1))
    best_err = np.full(world.num_robots, np.inf)
    world_targets = targets + world.base_positions
    client = world.client
    for attempt in range(attempts):
        todo = np.flatnonzero(best_err > tolerance)
        if len(todo) == 0:
            break
        start = home if attempt == 0 else None
        for i in todo:
            body = world.bodies[i]
            q = start.copy() if start is not None else rng.uniform(lower, upper)
            err = np.inf
            for _ in range(iterations):
                for j, angle in zip(world.joint_indices, q):
                    client.resetJointState(body, j, float(angle), 0.0)
                ee = np.asarray(client.getLinkState(body, world.end_effector_index, computeForwardKinematics=True)[4])
                e = world_targets[i] - ee
                err = float(np.linalg.norm(e))
                if err < tolerance * 0.2:
                    break
                jac = world.end_effector_jacobian(i, q)
                dq = jac.T @ np.linalg.solve(jac @ jac.T + damping**2 * np.eye(3), e)
                q = np.clip(q + dq, world.lower, world.upper)
            if err < best_err[i]:
                best_err[i], best_q[i] = err, q
    world.reset(np.arange(world.num_robots), best_q)
    return best_q, best_err

