"""One control step of every robot of a world, and the table of its fields.

:class:`Transition` is what the training environment hands its listeners; :class:`StepRecord` adds
the simulated time and curriculum region, and is what the dataset logger writes. Each field is
declared once, as a dataclass field whose metadata says how it is stored (:func:`column`);
:data:`STEP_FIELDS` collects them with the sizes of the arrays (:class:`Axis`) into the table that
drives the record's shape checks and, in :mod:`bench.logging`, the protobuf schema, the encoder,
the decoder, the stacked :class:`~bench.logging.records.StepLog` and the reader's columns.

Arrays have one row per robot (the robot axis, N, comes first); per robot they have the shape
listed in the table, in which an :class:`Axis` is a size read from the record (n joints, k
obstacles, links, L link spheres). Numpy only: the logger's writer process imports this module
and must start quickly.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Axis:
    """A size of the step's arrays; the message stores it as the uint32 field ``name``."""

    name: str
    number: int
    symbol: str


ROBOTS = Axis("num_robots", 4, "N")
JOINTS = Axis("num_joints", 5, "n")
OBSTACLES = Axis("num_obstacles", 17, "k")
LINKS = Axis("num_links", 19, "links")
LINK_SPHERES = Axis("num_link_spheres", 21, "L")
AXES = (ROBOTS, JOINTS, OBSTACLES, LINKS, LINK_SPHERES)


@dataclass(frozen=True)
class StepField:
    """One field of a step: its protobuf field number and element type (a protobuf scalar type,
    or ``RewardTerm``: one ``{name, values}`` message per term), its shape per robot (``None``: one
    value per step, not per robot), whether it may be absent (``None``), what it is, how the
    reader names its columns (``prefix``, by default the name, and one name per component of the
    last axis; ``parts`` empty: the components are numbered), and whether it is a per-rollout
    constant that a message carries only when it changed for some robot (``carried``; the first
    message of a file always has it, and a reader carries the last value forward), and whether the
    reader computes it from the rest of the step to float32 precision (``derived``: forward
    kinematics of the joint angles, the obstacles, the reward terms), so that the writer leaves it
    out (see ``bench.logging.derived``)."""

    name: str
    number: int
    kind: str
    shape: tuple[Axis | int, ...] | None
    optional: bool
    meaning: str
    prefix: str
    parts: tuple[str, ...]
    carried: bool = False
    derived: bool = False

    @property
    def per_robot(self) -> bool:
        """An array with one row per robot (every field but the step's own scalars)."""
        return self.shape is not None

    @property
    def axes(self) -> tuple[Axis, ...]:
        """The sizes this field's shape is read from, robots first."""
        return (ROBOTS, *(a for a in self.shape or () if isinstance(a, Axis)))


XYZ = ("x", "y", "z")
SPHERE = ("x", "y", "z", "radius")
QUATERNION = ("x", "y", "z", "w")


def column(number: int, kind: str, shape: tuple[Axis | int, ...] | None, meaning: str, prefix: str = "",
           parts: tuple[str, ...] = (), carried: bool = False, derived: bool = False) -> dict[str, Any]:
    """The metadata of a dataclass field that is a row of the step table (see :class:`StepField`);
    a field that defaults to ``None`` is optional."""
    return {"number": number, "kind": kind, "shape": shape, "meaning": meaning, "prefix": prefix, "parts": parts,
            "carried": carried, "derived": derived}


@dataclass(frozen=True)
class Transition:
    """One control step of every robot, as simulated (before any reset to home), for listeners
    such as a dataset logger. Arrays have one row per robot."""

    step: int = field(metadata=column(1, "uint64", None, "global step index"))
    q: np.ndarray = field(metadata=column(6, "float", (JOINTS,), "joint angles (rad)"))
    q_dot: np.ndarray = field(metadata=column(7, "float", (JOINTS,), "joint velocities (rad/s)"))
    q_dot_desired: np.ndarray = field(metadata=column(8, "float", (JOINTS,), "the action q̇_d (rad/s)"))
    end_effector: np.ndarray = field(metadata=column(9, "float", (3,), "in each robot's base frame (m); derived",
                                                     parts=XYZ, derived=True))
    goal: np.ndarray = field(metadata=column(10, "float", (3,), "in each robot's base frame (m); only when changed",
                                             parts=XYZ, carried=True))
    reward: np.ndarray = field(metadata=column(11, "float", (), "r, the sum of the terms; derived", derived=True))
    reward_terms: dict[str, np.ndarray] = field(metadata=column(12, "RewardTerm", (), "the terms of r by name (float values)"))
    done: np.ndarray = field(metadata=column(13, "bool", (), "rollout ended at this step"))
    reset: np.ndarray = field(metadata=column(14, "bool", (), "robot put back at home"))
    time_out: np.ndarray = field(metadata=column(15, "bool", (), "rollout ended by its time limit"))
    rollout: np.ndarray = field(metadata=column(16, "fixed32", (), "per-robot rollout counter; only when changed",
                                                carried=True))
    obstacles: np.ndarray | None = field(default=None, metadata=column(
        18, "float", (OBSTACLES, 4), "centre xyz + radius (m); only when changed", "obstacle", SPHERE, carried=True))
    link_obstacle_vectors: np.ndarray | None = field(default=None, metadata=column(
        20, "float", (LINKS, 3), "d_i of each link sphere (m); derived", "link_obstacle_vector", XYZ, derived=True))
    link_spheres: np.ndarray | None = field(default=None, metadata=column(
        22, "float", (LINK_SPHERES, 4), "link-sphere centre xyz + radius (m); derived", "link_sphere", SPHERE,
        derived=True))
    contact_points: np.ndarray | None = field(default=None, metadata=column(
        23, "float", (3,), "deepest robot-obstacle contact, NaN without contact (absent: no obstacle bodies)",
        "contact_point", XYZ))
    goal_orientation: np.ndarray | None = field(default=None, metadata=column(
        24, "float", (4,), "quaternion x, y, z, w (absent: position goals); only when changed", parts=QUATERNION,
        carried=True))
    end_effector_orientation: np.ndarray | None = field(default=None, metadata=column(
        25, "float", (4,), "the hand's, likewise", parts=QUATERNION))


def merge_transitions(parts: list[Transition]) -> Transition:
    """One :class:`Transition` of all the arms from the same step of several blocks of arms
    (environments of consecutive arm ranges, in order): arrays are joined along the arm axis."""
    first = parts[0]

    def join(name: str) -> np.ndarray | None:
        values = [getattr(p, name) for p in parts]
        return None if values[0] is None else np.concatenate(values)

    names = [f.name for f in fields(Transition) if f.name not in ("step", "reward_terms")]
    terms = {k: np.concatenate([p.reward_terms[k] for p in parts]) for k in first.reward_terms}
    return Transition(step=first.step, reward_terms=terms, **{name: join(name) for name in names})


@dataclass(frozen=True, kw_only=True)
class StepRecord(Transition):
    """One control step of every robot of a world as logged: a :class:`Transition` with its
    simulated time and curriculum region."""

    time_s: float = field(metadata=column(2, "double", None, "simulated time (s); the MCAP log time is this in ns"))
    region: int = field(metadata=column(3, "uint32", None, "curriculum region, 1-based"))

    @classmethod
    def from_transition(cls, transition: Transition, time_s: float, region: int) -> StepRecord:
        """The record of one :class:`Transition` of the training environment."""
        return cls(time_s=time_s, region=region, **{f.name: getattr(transition, f.name) for f in fields(Transition)})

    @property
    def num_robots(self) -> int:
        return int(np.shape(self.q)[0])

    @property
    def num_joints(self) -> int:
        return int(np.shape(self.q)[1])

    def layout(self) -> tuple:
        """Reward-term names and the shape of every array (``None``: absent); every record of one
        file must have the same layout."""
        shapes = (None if getattr(self, f.name) is None else np.shape(getattr(self, f.name)) for f in ARRAY_FIELDS)
        return (tuple(self.reward_terms), *shapes)

    def validate(self) -> None:
        """Raise ValueError when an array's shape does not fit N robots and n joints (q's shape)."""
        if np.ndim(self.q) != 2:
            raise ValueError(f"StepRecord.q must be (N, n), got shape {np.shape(self.q)}")
        sizes: dict[Axis, int] = dict(zip((ROBOTS, JOINTS), np.shape(self.q), strict=True))
        for f in ARRAY_FIELDS:
            value = getattr(self, f.name)
            if value is not None:
                check_shape(f"StepRecord.{f.name}", np.shape(value), f, sizes)
        terms = STEP_FIELD["reward_terms"]
        for name, values in self.reward_terms.items():
            check_shape(f"StepRecord.reward_terms[{name!r}]", np.shape(values), terms, sizes)


def check_shape(what: str, shape: tuple[int, ...], f: StepField, sizes: dict[Axis, int]) -> None:
    """Raise ValueError unless ``shape`` is N rows of ``f``'s per-robot shape; an axis missing from
    ``sizes`` may have any size."""
    expected = (ROBOTS, *(f.shape or ()))
    fits = len(shape) == len(expected) and all(
        (size == a if isinstance(a, int) else a not in sizes or size == sizes[a])
        for size, a in zip(shape, expected, strict=True)
    )
    if not fits:
        described = ", ".join(str(a) if isinstance(a, int) else str(sizes.get(a, a.symbol)) for a in expected)
        raise ValueError(f"{what} must have shape ({described}{',' * (len(expected) == 1)}), got {shape}")


STEP_FIELDS: tuple[StepField, ...] = tuple(
    sorted(
        (
            StepField(f.name, optional=f.default is None, **{**f.metadata, "prefix": f.metadata["prefix"] or f.name})
            for f in fields(StepRecord)
        ),
        key=lambda f: f.number,
    )
)
"""The step table: every field of :class:`StepRecord` in field-number order."""
STEP_FIELD = {f.name: f for f in STEP_FIELDS}
ARRAY_FIELDS = tuple(f for f in STEP_FIELDS if f.per_robot and f.kind != "RewardTerm")
"""The per-robot arrays (every field but the step's scalars and the reward terms)."""
