"""The robot record shared by every registered arm."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from importlib import metadata, resources
from pathlib import Path
from xml.etree import ElementTree

import numpy as np

BUNDLED = "jailer"
"""The ``urdf_package`` of a robot whose URDF ships with this package, in ``jailer/robots/urdf``."""


@dataclass(frozen=True)
class LinkSphere:
    """A sphere rigidly attached to a link (the paper's per-link point set L_i, Sec. II-A)."""

    link: str
    center: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class Robot:
    """Everything the simulator and the environment need to know about one arm.

    Joint tuples are ordered like ``joints``. Continuous joints have infinite limits here: the
    simulator removes the URDF's ±2π bounds so that joint angles never wind into a stop.
    ``urdf_package`` names a cmeel distribution (``urdf_path`` is then relative to its share folder)
    or is :data:`BUNDLED` (relative to ``jailer/robots/urdf``). ``held_joints`` are other movable
    joints of the URDF (joint name, angle) that the simulator keeps rigidly at those angles, such as
    the second arm of a two-armed robot; they are not part of the state or the action.
    """

    name: str
    urdf_package: str
    urdf_path: str
    joints: tuple[str, ...]
    end_effector_link: str
    continuous: tuple[bool, ...]
    joint_lower: tuple[float, ...]
    joint_upper: tuple[float, ...]
    velocity_limits: tuple[float, ...]
    efforts: tuple[float, ...]
    home: tuple[float, ...]
    position_gain: float
    velocity_gain: float
    link_spheres: tuple[LinkSphere, ...]
    held_joints: tuple[tuple[str, float], ...] = ()
    base_yaw: tuple[int, float] | None = None
    """(index, sign) of a continuous joint that turns the whole arm about the base z axis, the
    end effector's azimuth changing by sign × the joint's change; None if the arm has none. The
    paper's 360° trick (Sec. III-A) rests on it."""

    def __post_init__(self) -> None:
        n = len(self.joints)
        held = [name for name, _ in self.held_joints]
        if len(set(held)) != len(held) or set(held) & set(self.joints):
            raise ValueError(f"robot {self.name}: held_joints must be distinct and not controlled joints")
        for field in ("continuous", "joint_lower", "joint_upper", "velocity_limits", "efforts", "home"):
            if len(getattr(self, field)) != n:
                raise ValueError(f"robot {self.name}: {field} has {len(getattr(self, field))} values, expected {n}")
        for i, (lo, hi, q) in enumerate(zip(self.joint_lower, self.joint_upper, self.home)):
            if not lo <= q <= hi:
                raise ValueError(f"robot {self.name}: home angle {q} of joint {i} outside [{lo}, {hi}]")

    @property
    def num_joints(self) -> int:
        return len(self.joints)

    @property
    def sphere_links(self) -> tuple[str, ...]:
        """The links that carry spheres, in the order of their first sphere: the paper's links i,
        each with its point set L_i (one or more of ``link_spheres``) and one d_i input."""
        return tuple(dict.fromkeys(sphere.link for sphere in self.link_spheres))

    @property
    def sphere_link_index(self) -> np.ndarray:
        """For each of ``link_spheres``, the index of its link in :attr:`sphere_links`."""
        links = self.sphere_links
        return np.array([links.index(sphere.link) for sphere in self.link_spheres], dtype=int)

    @property
    def urdf_file(self) -> Path:
        """Absolute path of the URDF inside its installed package."""
        return self.search_path / self.urdf_path

    @property
    def search_path(self) -> Path:
        """Directory that ``urdf_path`` is relative to and that resolves the URDF's ``package://`` URIs."""
        if self.urdf_package == BUNDLED:
            return bundled_urdf_dir()
        return package_share_dir(self.urdf_package)


def package_share_dir(distribution: str) -> Path:
    """The ``cmeel.prefix/share`` folder of an installed cmeel distribution such as example-robot-data."""
    share = Path(str(metadata.distribution(distribution).locate_file("cmeel.prefix/share")))
    if not share.is_dir():
        raise FileNotFoundError(f"{distribution} is installed but has no {share}")
    return share


def bundled_urdf_dir() -> Path:
    """The installed ``jailer/robots/urdf`` folder, home of the URDFs this package writes itself."""
    folder = Path(str(resources.files("jailer.robots") / "urdf"))
    if not folder.is_dir():
        raise FileNotFoundError(f"jailer is installed without its URDF folder {folder}")
    return folder


INF = math.inf


@functools.cache
def chain_length(robot: Robot) -> float:
    """Sum of the joint offsets (m) on the URDF's chain from its root link to the end-effector link:
    no posture puts the end effector farther than this from the base."""
    tree = ElementTree.parse(robot.urdf_file)
    parent_of = {}
    for joint in tree.getroot().findall("joint"):
        origin = joint.find("origin")
        xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()] if origin is not None else [0.0] * 3
        parent_of[joint.find("child").get("link")] = (joint.find("parent").get("link"), math.hypot(*xyz))
    total, link = 0.0, robot.end_effector_link
    while link in parent_of:
        link, length = parent_of[link]
        total += length
    return total
