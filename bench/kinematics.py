"""Forward kinematics of a robot's URDF in numpy, for the dataset's transforms and the replay.

:class:`ArmKinematics` reads the URDF's joint tree once and computes every link's pose for a batch
of joint vectors; it needs no simulator, so the log writer process and ``bench replay`` use it
without pybullet. Quaternions are x y z w (:mod:`jailer.pose`).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from jailer.pose import quaternion_from_rpy, quaternion_multiply, rotation_matrix


def grid_base_positions(num_robots: int, spacing: float = 2.0) -> np.ndarray:
    """Robot base positions on the square grid :class:`jailer.sim.BulletWorld` uses by default."""
    side = max(1, math.ceil(math.sqrt(num_robots)))
    return np.array(
        [[(i % side) * spacing, (i // side) * spacing, 0.0] for i in range(num_robots)], dtype=float
    )


@dataclass(frozen=True)
class UrdfJoint:
    """A ``<joint>`` of the URDF: parent → child transform is origin ∘ motion about ``axis``."""

    name: str
    kind: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    axis: tuple[float, float, float]
    q_index: int


@dataclass(frozen=True)
class UrdfVisual:
    """A ``<visual>`` mesh of a link, with its origin in the link frame."""

    link: str
    mesh: str
    xyz: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    scale: tuple[float, float, float]


def _floats(text: str | None, default: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split()) if text else default


def _origin(element: ET.Element) -> tuple[tuple[float, float, float], tuple[float, ...]]:
    origin = element.find("origin")
    xyz = _floats(origin.get("xyz") if origin is not None else None, (0.0, 0.0, 0.0))
    rpy = _floats(origin.get("rpy") if origin is not None else None, (0.0, 0.0, 0.0))
    return xyz, tuple(quaternion_from_rpy(*rpy))


class ArmKinematics:
    """The URDF's kinematic tree with each joint's parent → child transform as a function of q.

    Only the top-level ``<joint>`` elements are joints (those inside ``<transmission>`` are not).
    Revolute and continuous joints rotate about their axis, prismatic ones slide along it; joints
    that are not among the controlled ``joints`` stay at zero.
    """

    MOVING = ("revolute", "continuous", "prismatic")

    def __init__(self, urdf_file: Path | str, joints: tuple[str, ...] | list[str]) -> None:
        self.urdf_file = Path(urdf_file)
        root = ET.parse(self.urdf_file).getroot()
        index = {name: i for i, name in enumerate(joints)}
        self.joints: list[UrdfJoint] = []
        for element in root.findall("joint"):
            xyz, quat = _origin(element)
            name, kind = element.get("name"), element.get("type")
            if kind not in self.MOVING + ("fixed",):
                raise ValueError(f"{self.urdf_file}: joint {name} of type {kind} is not supported")
            axis = element.find("axis")
            self.joints.append(
                UrdfJoint(
                    name=name,
                    kind=kind,
                    parent=element.find("parent").get("link"),
                    child=element.find("child").get("link"),
                    xyz=xyz,
                    quaternion=quat,
                    axis=_floats(axis.get("xyz") if axis is not None else None, (1.0, 0.0, 0.0)),
                    q_index=index.get(name, -1) if kind in self.MOVING else -1,
                )
            )
        missing = set(joints) - {j.name for j in self.joints if j.q_index >= 0}
        if missing:
            raise ValueError(f"{self.urdf_file}: no moving joints named {sorted(missing)}")
        children = {j.child for j in self.joints}
        links = [link.get("name") for link in root.findall("link")]
        roots = [link for link in links if link not in children]
        if len(roots) != 1:
            raise ValueError(f"{self.urdf_file}: expected one root link, found {roots}")
        self.root_link = roots[0]
        self.links = links
        self.visuals = [
            UrdfVisual(
                link.get("name"),
                mesh.get("filename"),
                *_origin(visual),
                scale=_floats(mesh.get("scale"), (1.0, 1.0, 1.0)),
            )
            for link in root.findall("link")
            for visual in link.findall("visual")
            if (mesh := visual.find("geometry/mesh")) is not None
        ]
        self.moving = np.array([j.q_index >= 0 for j in self.joints])
        self._xyz = np.array([j.xyz for j in self.joints])
        self._quat = np.array([j.quaternion for j in self.joints])
        self._axis = np.array([j.axis for j in self.joints])
        self._q_index = np.array([j.q_index for j in self.joints])
        self._prismatic = np.array([j.kind == "prismatic" for j in self.joints])
        self._slide = np.einsum("jab,jb->ja", rotation_matrix(self._quat), self._axis)

    def joint_transforms(self, q: np.ndarray, joints: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Parent → child translations (N, J, 3) and rotations (N, J, 4, x y z w) of every joint (or
        of the joints at the indices ``joints``, in that order)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        pick = np.arange(len(self.joints)) if joints is None else np.asarray(joints, dtype=int)
        moving, prismatic, axis = self.moving[pick], self._prismatic[pick], self._axis[pick]
        angle = np.zeros((q.shape[0], len(pick)))
        angle[:, moving] = q[:, self._q_index[pick][moving]]
        half = np.where(prismatic, 0.0, angle)[..., None] / 2
        motion = np.concatenate([axis * np.sin(half), np.cos(half)], axis=-1)
        rotations = quaternion_multiply(self._quat[pick], motion)
        translations = np.broadcast_to(self._xyz[pick], (q.shape[0], len(pick), 3))
        if prismatic.any():
            translations = translations + np.where(prismatic, angle, 0.0)[..., None] * self._slide[pick]
        return np.array(translations), rotations

    def link_poses(self, q: np.ndarray, links: list[str] | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Every link's (position (N, 3), rotation (N, 4)) in the root link's frame; with ``links``,
        those links and the links on their chains from the root only."""
        pending = list(enumerate(self.joints))
        if links is not None:
            parent = {j.child: j.parent for j in self.joints}
            needed = set()
            for link in links:
                while link in parent and link not in needed:
                    needed.add(link)
                    link = parent[link]
            pending = [(k, joint) for k, joint in pending if joint.child in needed]
        translations, rotations = self.joint_transforms(q, [k for k, _ in pending])
        pending = [(column, joint) for column, (_, joint) in enumerate(pending)]
        n_rob = translations.shape[0]
        poses = {self.root_link: (np.zeros((n_rob, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (n_rob, 1)))}
        while pending:
            rest = []
            for k, joint in pending:
                if joint.parent not in poses:
                    rest.append((k, joint))
                    continue
                p, r = poses[joint.parent]
                position = p + np.einsum("nab,nb->na", rotation_matrix(r), translations[:, k])
                poses[joint.child] = (position, quaternion_multiply(r, rotations[:, k]))
            if len(rest) == len(pending):
                raise ValueError(
                    f"{self.urdf_file}: joints {[j.name for _, j in rest]} are not connected to the root"
                )
            pending = rest
        return poses
