"""What one control step of a world looks like on disk.

A :class:`StepRecord` holds one control step of *all* robots of a world (arrays over robots). On
disk it is one protobuf message ``jailer_bench.StepRecord`` per step on the channel ``/rl/step``
(schema: :func:`step_schema`, a FileDescriptorSet, so Foxglove and any protobuf reader can decode
it). One message per step rather than per robot: the per-message cost of the MCAP writer (a Python
call, an index entry, a 31-byte record header) is then paid once per step, not 128 times.

``jailer_bench.StepRecord`` (proto3; arrays are packed, row-major, robot-major)::

    uint64  step = 1;                      global step index
    double  time_s = 2;                    simulated time (s); the MCAP log time is this in ns
    uint32  region = 3;                    curriculum region, 1-based
    uint32  num_robots = 4;                N
    uint32  num_joints = 5;                n
    repeated double q = 6;                 (N, n) joint angles (rad)
    repeated double q_dot = 7;             (N, n) joint velocities (rad/s)
    repeated double q_dot_desired = 8;     (N, n) the action q̇_d (rad/s)
    repeated double end_effector = 9;      (N, 3) in each robot's base frame (m)
    repeated double goal = 10;             (N, 3) in each robot's base frame (m)
    repeated double reward = 11;           (N,)
    repeated RewardTerm reward_terms = 12; {string name = 1; repeated double values = 2;} (N,) each
    repeated bool   done = 13;             (N,) rollout ended at this step
    repeated bool   reset = 14;            (N,) robot put back at home
    repeated bool   time_out = 15;         (N,) rollout ended by its time limit
    repeated fixed32 rollout = 16;         (N,) per-robot rollout counter
    uint32  num_obstacles = 17;            k (absent: no obstacles)
    repeated double obstacles = 18;        (N, k, 4) centre xyz + radius (m)
    uint32  num_links = 19;                links (absent: no link-obstacle vectors)
    repeated double link_obstacle_vectors = 20;  (N, links, 3)
    uint32  num_link_spheres = 21;         L (absent: no link spheres)
    repeated double link_spheres = 22;     (N, L, 4) link-sphere centre xyz + radius (m)
    repeated double contact_points = 23;   (N, 3) deepest robot-obstacle contact, NaN without contact
                                           (absent: no obstacle bodies in the world)
    repeated double goal_orientation = 24; (N, 4) quaternion x, y, z, w (absent: position goals)
    repeated double end_effector_orientation = 25;  (N, 4) the hand's, likewise

The encoder writes the wire format directly from numpy buffers (a protobuf message object per
step would cost more than the copy itself); :func:`decode_step` reads it back the same way, and the
tests check both against protobuf's own parser built from :func:`step_schema`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING

import numpy as np
from google.protobuf import descriptor_pb2

if TYPE_CHECKING:  # the writer process imports this module and must start quickly (no torch)
    from jailer.env.reaching import Transition

STEP_SCHEMA_NAME = "jailer_bench.StepRecord"
STEP_TOPIC = "/rl/step"

_WIRE_VARINT, _WIRE_I64, _WIRE_LEN, _WIRE_I32 = 0, 1, 2, 5


@dataclass
class StepRecord:
    """One control step of every robot of a world; arrays have one row per robot."""

    step: int
    time_s: float
    region: int
    q: np.ndarray
    q_dot: np.ndarray
    q_dot_desired: np.ndarray
    end_effector: np.ndarray
    goal: np.ndarray
    reward: np.ndarray
    reward_terms: dict[str, np.ndarray]
    done: np.ndarray
    reset: np.ndarray
    time_out: np.ndarray
    rollout: np.ndarray
    obstacles: np.ndarray | None = None
    link_obstacle_vectors: np.ndarray | None = None
    link_spheres: np.ndarray | None = None
    contact_points: np.ndarray | None = None
    goal_orientation: np.ndarray | None = None
    end_effector_orientation: np.ndarray | None = None

    @classmethod
    def from_transition(cls, transition: Transition, time_s: float, region: int) -> StepRecord:
        """The record of one :class:`jailer.env.Transition` of the training environment."""
        t = transition
        return cls(
            step=t.step, time_s=time_s, region=region, q=t.q, q_dot=t.q_dot, q_dot_desired=t.q_dot_desired,
            end_effector=t.end_effector, goal=t.goal, reward=t.reward, reward_terms=t.reward_terms, done=t.done,
            reset=t.reset, time_out=t.time_out, rollout=t.rollout, obstacles=t.obstacles,
            link_obstacle_vectors=t.link_obstacle_vectors, link_spheres=t.link_spheres,
            goal_orientation=t.goal_orientation, end_effector_orientation=t.end_effector_orientation,
        )

    @property
    def num_robots(self) -> int:
        return int(np.shape(self.q)[0])

    @property
    def num_joints(self) -> int:
        return int(np.shape(self.q)[1])

    def layout(self) -> tuple:
        """Shapes and term names; every record of one file must have the same layout."""
        return (
            np.shape(self.q),
            tuple(self.reward_terms),
            None if self.obstacles is None else np.shape(self.obstacles),
            None if self.link_obstacle_vectors is None else np.shape(self.link_obstacle_vectors),
            None if self.link_spheres is None else np.shape(self.link_spheres),
            None if self.contact_points is None else np.shape(self.contact_points),
            *(None if getattr(self, name) is None else np.shape(getattr(self, name)) for name in _ORIENTATIONS),
        )

    def validate(self) -> None:
        """Raise ValueError when an array's shape does not fit N robots and n joints."""
        if np.ndim(self.q) != 2:
            raise ValueError(f"StepRecord.q must be (N, n), got shape {np.shape(self.q)}")
        n_rob, n = np.shape(self.q)
        expected = {
            "q_dot": (n_rob, n),
            "q_dot_desired": (n_rob, n),
            "end_effector": (n_rob, 3),
            "goal": (n_rob, 3),
            "reward": (n_rob,),
            "done": (n_rob,),
            "reset": (n_rob,),
            "time_out": (n_rob,),
            "rollout": (n_rob,),
        }
        for name, shape in expected.items():
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(
                    f"StepRecord.{name} must have shape {shape}, got {np.shape(getattr(self, name))}"
                )
        for name, values in self.reward_terms.items():
            if np.shape(values) != (n_rob,):
                raise ValueError(
                    f"StepRecord.reward_terms[{name!r}] must have shape ({n_rob},), got {np.shape(values)}"
                )
        if self.obstacles is not None and (
            np.ndim(self.obstacles) != 3 or np.shape(self.obstacles)[::2] != (n_rob, 4)
        ):
            raise ValueError(f"StepRecord.obstacles must be (N, k, 4), got {np.shape(self.obstacles)}")
        if self.link_obstacle_vectors is not None and (
            np.ndim(self.link_obstacle_vectors) != 3
            or np.shape(self.link_obstacle_vectors)[::2] != (n_rob, 3)
        ):
            raise ValueError(
                f"StepRecord.link_obstacle_vectors must be (N, links, 3), got {np.shape(self.link_obstacle_vectors)}"
            )
        if self.link_spheres is not None and (
            np.ndim(self.link_spheres) != 3 or np.shape(self.link_spheres)[::2] != (n_rob, 4)
        ):
            raise ValueError(f"StepRecord.link_spheres must be (N, L, 4), got {np.shape(self.link_spheres)}")
        if self.contact_points is not None and np.shape(self.contact_points) != (n_rob, 3):
            raise ValueError(f"StepRecord.contact_points must be (N, 3), got {np.shape(self.contact_points)}")
        for name in _ORIENTATIONS:
            value = getattr(self, name)
            if value is not None and np.shape(value) != (n_rob, 4):
                raise ValueError(f"StepRecord.{name} must be (N, 4), got {np.shape(value)}")


@dataclass
class StepLog:
    """Every step of a file stacked over time: arrays of :class:`StepRecord` with a leading (T,) axis."""

    step: np.ndarray
    time_s: np.ndarray
    region: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    q_dot_desired: np.ndarray
    end_effector: np.ndarray
    goal: np.ndarray
    reward: np.ndarray
    reward_terms: dict[str, np.ndarray] = field(default_factory=dict)
    done: np.ndarray | None = None
    reset: np.ndarray | None = None
    time_out: np.ndarray | None = None
    rollout: np.ndarray | None = None
    obstacles: np.ndarray | None = None
    link_obstacle_vectors: np.ndarray | None = None
    link_spheres: np.ndarray | None = None
    contact_points: np.ndarray | None = None
    goal_orientation: np.ndarray | None = None
    end_effector_orientation: np.ndarray | None = None

    @staticmethod
    def stack(records: list[StepRecord]) -> StepLog:
        """Stack records of one layout (an empty list gives zero-length arrays)."""
        if not records:
            empty = np.empty(0)
            return StepLog(
                step=empty.astype(np.int64),
                time_s=empty,
                region=empty.astype(np.int64),
                q=empty,
                q_dot=empty,
                q_dot_desired=empty,
                end_effector=empty,
                goal=empty,
                reward=empty,
            )
        out = {}
        for f in fields(StepRecord):
            first = getattr(records[0], f.name)
            if f.name == "reward_terms":
                out[f.name] = {k: np.stack([r.reward_terms[k] for r in records]) for k in first}
            elif first is None:
                out[f.name] = None
            else:
                out[f.name] = np.stack([np.asarray(getattr(r, f.name)) for r in records])
        return StepLog(**out)

    def __len__(self) -> int:
        return len(self.step)

    def record(self, t: int) -> StepRecord:
        """The ``t``-th step as a :class:`StepRecord`."""
        values = {}
        for f in fields(StepRecord):
            v = getattr(self, f.name)
            if f.name == "reward_terms":
                values[f.name] = {k: a[t] for k, a in v.items()}
            else:
                values[f.name] = None if v is None else v[t]
        values["step"], values["time_s"], values["region"] = (
            int(values["step"]),
            float(values["time_s"]),
            int(values["region"]),
        )
        return StepRecord(**values)


# --- protobuf wire format -------------------------------------------------------------------------
def varint(value: int) -> bytes:
    """Protobuf base-128 varint of a non-negative integer."""
    if value < 0:
        raise ValueError(f"varint of a negative value {value}")
    out = bytearray()
    while value > 0x7F:
        out.append((value & 0x7F) | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def tag(field_number: int, wire_type: int) -> bytes:
    return varint((field_number << 3) | wire_type)


def read_varint(data: memoryview, pos: int) -> tuple[int, int]:
    """Decode the varint at ``pos``; returns (value, next position)."""
    result = shift = 0
    while True:
        b = data[pos]
        pos += 1
        result |= (b & 0x7F) << shift
        if b < 0x80:
            return result, pos
        shift += 7
        if shift > 63:
            raise ValueError("malformed varint")


def length_delimited(field_number: int, payload: bytes) -> bytes:
    return tag(field_number, _WIRE_LEN) + varint(len(payload)) + payload


def timestamp_message(time_ns: int) -> bytes:
    """A google.protobuf.Timestamp {seconds = 1; nanos = 2;} for ``time_ns``."""
    seconds, nanos = divmod(int(time_ns), 1_000_000_000)
    return tag(1, _WIRE_VARINT) + varint(seconds) + tag(2, _WIRE_VARINT) + varint(nanos)


# --- jailer_bench.StepRecord ----------------------------------------------------------------------
_F = descriptor_pb2.FieldDescriptorProto
# (number, name, type, repeated)
_STEP_FIELDS = (
    (1, "step", _F.TYPE_UINT64, False),
    (2, "time_s", _F.TYPE_DOUBLE, False),
    (3, "region", _F.TYPE_UINT32, False),
    (4, "num_robots", _F.TYPE_UINT32, False),
    (5, "num_joints", _F.TYPE_UINT32, False),
    (6, "q", _F.TYPE_DOUBLE, True),
    (7, "q_dot", _F.TYPE_DOUBLE, True),
    (8, "q_dot_desired", _F.TYPE_DOUBLE, True),
    (9, "end_effector", _F.TYPE_DOUBLE, True),
    (10, "goal", _F.TYPE_DOUBLE, True),
    (11, "reward", _F.TYPE_DOUBLE, True),
    (12, "reward_terms", _F.TYPE_MESSAGE, True),
    (13, "done", _F.TYPE_BOOL, True),
    (14, "reset", _F.TYPE_BOOL, True),
    (15, "time_out", _F.TYPE_BOOL, True),
    (16, "rollout", _F.TYPE_FIXED32, True),
    (17, "num_obstacles", _F.TYPE_UINT32, False),
    (18, "obstacles", _F.TYPE_DOUBLE, True),
    (19, "num_links", _F.TYPE_UINT32, False),
    (20, "link_obstacle_vectors", _F.TYPE_DOUBLE, True),
    (21, "num_link_spheres", _F.TYPE_UINT32, False),
    (22, "link_spheres", _F.TYPE_DOUBLE, True),
    (23, "contact_points", _F.TYPE_DOUBLE, True),
    (24, "goal_orientation", _F.TYPE_DOUBLE, True),
    (25, "end_effector_orientation", _F.TYPE_DOUBLE, True),
)
_ORIENTATIONS = ("goal_orientation", "end_effector_orientation")
_FIELD_NUMBER = {name: number for number, name, _, _ in _STEP_FIELDS}
_FIELD_NAME = {number: name for number, name, _, _ in _STEP_FIELDS}
_DOUBLE_ARRAYS = (
    "q",
    "q_dot",
    "q_dot_desired",
    "end_effector",
    "goal",
    "reward",
    "obstacles",
    "link_obstacle_vectors",
    "link_spheres",
    "contact_points",
    *_ORIENTATIONS,
)
_BOOL_ARRAYS = ("done", "reset", "time_out")
_LEN_TAG = {name: tag(number, _WIRE_LEN) for name, number in _FIELD_NUMBER.items()}
_TERM_NAME_TAG, _TERM_VALUES_TAG = tag(1, _WIRE_LEN), tag(2, _WIRE_LEN)


def step_schema() -> bytes:
    """The serialized FileDescriptorSet of ``jailer_bench.StepRecord`` (MCAP schema data)."""
    proto = descriptor_pb2.FileDescriptorProto(
        name="jailer_bench/StepRecord.proto", package="jailer_bench", syntax="proto3"
    )
    term = proto.message_type.add(name="RewardTerm")
    term.field.add(name="name", number=1, type=_F.TYPE_STRING, label=_F.LABEL_OPTIONAL)
    term.field.add(name="values", number=2, type=_F.TYPE_DOUBLE, label=_F.LABEL_REPEATED)
    msg = proto.message_type.add(name="StepRecord")
    for number, name, kind, repeated in _STEP_FIELDS:
        f = msg.field.add(
            name=name, number=number, type=kind, label=_F.LABEL_REPEATED if repeated else _F.LABEL_OPTIONAL
        )
        if kind == _F.TYPE_MESSAGE:
            f.type_name = ".jailer_bench.RewardTerm"
    return descriptor_pb2.FileDescriptorSet(file=[proto]).SerializeToString()


class StepEncoder:
    """Encodes records of one layout (shapes and reward-term names) into ``jailer_bench.StepRecord``.

    Everything but the three per-step scalars sits at fixed offsets, so the message is a copy of
    a template with each array copied into its slot (the copy ``log()`` has to make anyway) and
    the scalars appended (field order is free in protobuf).
    """

    def __init__(self, record: StepRecord) -> None:
        record.validate()
        self.layout = record.layout()
        n_rob, n = np.shape(record.q)
        blob = bytearray()
        self._slots: list[tuple[str, str | None, str, int, int]] = []

        def slot(name: str, term: str | None, dtype: str, count: int, field_tag: bytes) -> None:
            size = count * np.dtype(dtype).itemsize
            blob.extend(field_tag + varint(size))
            self._slots.append((name, term, dtype, len(blob), size))
            blob.extend(bytes(size))

        blob.extend(tag(4, _WIRE_VARINT) + varint(n_rob) + tag(5, _WIRE_VARINT) + varint(n))
        for name in ("q", "q_dot", "q_dot_desired", "end_effector", "goal", "reward"):
            slot(name, None, "<f8", int(np.size(getattr(record, name))), _LEN_TAG[name])
        for term in record.reward_terms:
            name_field = _TERM_NAME_TAG + varint(len(term.encode())) + term.encode()
            values_size = 8 * n_rob
            body_len = len(name_field) + len(_TERM_VALUES_TAG) + len(varint(values_size)) + values_size
            blob.extend(_LEN_TAG["reward_terms"] + varint(body_len) + name_field)
            slot("reward_terms", term, "<f8", n_rob, _TERM_VALUES_TAG)
        for name in _BOOL_ARRAYS:
            slot(name, None, "|b1", n_rob, _LEN_TAG[name])
        slot("rollout", None, "<u4", n_rob, _LEN_TAG["rollout"])
        for name, count_field in (("obstacles", 17), ("link_obstacle_vectors", 19), ("link_spheres", 21)):
            value = getattr(record, name)
            if value is not None and np.shape(value)[1] > 0:
                blob.extend(tag(count_field, _WIRE_VARINT) + varint(np.shape(value)[1]))
                slot(name, None, "<f8", int(np.size(value)), _LEN_TAG[name])
        if record.contact_points is not None:
            slot("contact_points", None, "<f8", 3 * n_rob, _LEN_TAG["contact_points"])
        for name in _ORIENTATIONS:
            if getattr(record, name) is not None:
                slot(name, None, "<f8", 4 * n_rob, _LEN_TAG[name])
        self._fixed = len(blob)
        self._buffer = np.zeros(self._fixed + 32, dtype=np.uint8)
        self._buffer[: self._fixed] = np.frombuffer(bytes(blob), dtype=np.uint8)
        self._views = [
            (
                name,
                term,
                self._buffer[offset : offset + size]
                .view(dtype)
                .reshape(np.shape(record.reward_terms[term] if term is not None else getattr(record, name))),
            )
            for name, term, dtype, offset, size in self._slots
        ]

    def encode(self, record: StepRecord) -> np.ndarray:
        """The message as a uint8 array holding a copy of every array of ``record``; the array is
        reused by the next call, so send or copy it first."""
        for name, term, view in self._views:
            view[...] = record.reward_terms[term] if term is not None else getattr(record, name)
        tail = (
            tag(1, _WIRE_VARINT)
            + varint(int(record.step))
            + tag(2, _WIRE_I64)
            + struct.pack("<d", float(record.time_s))
            + tag(3, _WIRE_VARINT)
            + varint(int(record.region))
        )
        end = self._fixed + len(tail)
        self._buffer[self._fixed : end] = np.frombuffer(tail, dtype=np.uint8)
        return self._buffer[:end]


def encode_step(record: StepRecord) -> bytes:
    """``record`` as a ``jailer_bench.StepRecord`` message."""
    return StepEncoder(record).encode(record).tobytes()


def _split_fields(data: memoryview) -> tuple[dict[int, int | bytes], dict[int, list]]:
    """Scalars (last value wins) and raw bytes of repeated fields; packed and unpacked both accepted."""
    scalars: dict[int, int | bytes] = {}
    chunks: dict[int, list] = {}
    pos, end = 0, len(data)
    while pos < end:
        key, pos = read_varint(data, pos)
        number, wire = key >> 3, key & 7
        if wire == _WIRE_VARINT:
            value, pos = read_varint(data, pos)
            scalars[number] = value
            chunks.setdefault(number, []).append(bytes([value & 0xFF]))
        elif wire == _WIRE_I64:
            scalars[number] = bytes(data[pos : pos + 8])
            chunks.setdefault(number, []).append(data[pos : pos + 8])
            pos += 8
        elif wire == _WIRE_LEN:
            length, pos = read_varint(data, pos)
            chunks.setdefault(number, []).append(data[pos : pos + length])
            pos += length
        elif wire == _WIRE_I32:
            chunks.setdefault(number, []).append(data[pos : pos + 4])
            pos += 4
        else:
            raise ValueError(f"unsupported protobuf wire type {wire}")
    if pos != end:
        raise ValueError("message ends inside a field")
    return scalars, chunks


def _joined(chunks: dict[int, list], name: str) -> bytes:
    parts = chunks.get(_FIELD_NUMBER[name], [])
    return parts[0].tobytes() if len(parts) == 1 else b"".join(bytes(p) for p in parts)


def decode_step(data: bytes | memoryview) -> StepRecord:
    """Parse a ``jailer_bench.StepRecord`` message (the inverse of :func:`encode_step`)."""
    scalars, chunks = _split_fields(memoryview(data))
    n_rob, n = int(scalars.get(4, 0)), int(scalars.get(5, 0))
    time_raw = scalars.get(2, b"\0" * 8)

    def doubles(name: str, shape: tuple[int, ...]) -> np.ndarray:
        return np.frombuffer(_joined(chunks, name), dtype="<f8").reshape(shape)

    terms: dict[str, np.ndarray] = {}
    for body in chunks.get(_FIELD_NUMBER["reward_terms"], []):
        _, sub = _split_fields(memoryview(body))
        name = b"".join(bytes(p) for p in sub.get(1, [])).decode()
        terms[name] = np.frombuffer(b"".join(bytes(p) for p in sub.get(2, [])), dtype="<f8")
    k, links, spheres = int(scalars.get(17, 0)), int(scalars.get(19, 0)), int(scalars.get(21, 0))
    has_contacts = _FIELD_NUMBER["contact_points"] in chunks
    return StepRecord(
        step=int(scalars.get(1, 0)),
        time_s=struct.unpack("<d", time_raw)[0],
        region=int(scalars.get(3, 0)),
        q=doubles("q", (n_rob, n)),
        q_dot=doubles("q_dot", (n_rob, n)),
        q_dot_desired=doubles("q_dot_desired", (n_rob, n)),
        end_effector=doubles("end_effector", (n_rob, 3)),
        goal=doubles("goal", (n_rob, 3)),
        reward=doubles("reward", (n_rob,)),
        reward_terms=terms,
        done=np.frombuffer(_joined(chunks, "done"), dtype=np.uint8).astype(bool),
        reset=np.frombuffer(_joined(chunks, "reset"), dtype=np.uint8).astype(bool),
        time_out=np.frombuffer(_joined(chunks, "time_out"), dtype=np.uint8).astype(bool),
        rollout=np.frombuffer(_joined(chunks, "rollout"), dtype="<u4").astype(np.int64),
        obstacles=doubles("obstacles", (n_rob, k, 4)) if k else None,
        link_obstacle_vectors=doubles("link_obstacle_vectors", (n_rob, links, 3)) if links else None,
        link_spheres=doubles("link_spheres", (n_rob, spheres, 4)) if spheres else None,
        contact_points=doubles("contact_points", (n_rob, 3)) if has_contacts else None,
        **{name: doubles(name, (n_rob, 4)) if _FIELD_NUMBER[name] in chunks else None for name in _ORIENTATIONS},
    )


# --- foxglove.FrameTransforms ---------------------------------------------------------------------
class FrameTransformsEncoder:
    """Writes ``foxglove.FrameTransforms`` messages for a fixed list of (parent, child) frames.

    Only the numbers change from one step to the next, so the bytes of every transform are laid
    out once (per width of the timestamp) and each message is a copy of that template with the
    translations, rotations and timestamp written in by numpy: about 30 times cheaper than
    building the message with the Foxglove SDK's objects. Each ``FrameTransform`` is written as
    {parent_frame_id = 2; child_frame_id = 3; translation = 4; rotation = 5; timestamp = 1} (field
    order is free in protobuf); every double is written, zeros included.
    """

    _TRANSLATION = tag(4, _WIRE_LEN) + bytes([27])
    _ROTATION = tag(5, _WIRE_LEN) + bytes([36])
    _DOUBLE_TAGS = (tag(1, _WIRE_I64), tag(2, _WIRE_I64), tag(3, _WIRE_I64), tag(4, _WIRE_I64))

    def __init__(self, frames: list[tuple[str, str]]) -> None:
        self.frames = list(frames)
        self._heads = [
            tag(2, _WIRE_LEN)
            + varint(len(p.encode()))
            + p.encode()
            + tag(3, _WIRE_LEN)
            + varint(len(c.encode()))
            + c.encode()
            for p, c in self.frames
        ]
        self._templates: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def _template(self, ts_len: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if ts_len in self._templates:
            return self._templates[ts_len]
        blob = bytearray()
        double_pos, ts_pos = [], []
        for head in self._heads:
            body_len = len(head) + 2 + 27 + 2 + 36 + 2 + ts_len
            blob += tag(1, _WIRE_LEN) + varint(body_len) + head
            positions = []
            blob += self._TRANSLATION
            for t in self._DOUBLE_TAGS[:3]:
                blob += t
                positions.append(len(blob))
                blob += bytes(8)
            blob += self._ROTATION
            for t in self._DOUBLE_TAGS:
                blob += t
                positions.append(len(blob))
                blob += bytes(8)
            blob += tag(1, _WIRE_LEN) + bytes([ts_len])
            ts_pos.append(len(blob))
            blob += bytes(ts_len)
            double_pos.append(positions)
        template = np.frombuffer(bytes(blob), dtype=np.uint8)
        double_index = (np.asarray(double_pos, dtype=np.int64)[:, :, None] + np.arange(8)).ravel()
        ts_index = (np.asarray(ts_pos, dtype=np.int64)[:, None] + np.arange(ts_len)).ravel()
        self._templates[ts_len] = (template, double_index, ts_index)
        return self._templates[ts_len]

    def encode(self, translations: np.ndarray, rotations: np.ndarray, time_ns: int) -> bytes:
        """Message bytes for translations (M, 3) and rotations (M, 4, quaternion x y z w)."""
        ts = timestamp_message(time_ns)
        template, double_index, ts_index = self._template(len(ts))
        buf = template.copy()
        values = np.concatenate([translations, rotations], axis=1).astype("<f8")
        buf[double_index] = values.view(np.uint8).ravel()
        buf[ts_index] = np.tile(np.frombuffer(ts, dtype=np.uint8), len(self.frames))
        return buf.tobytes()
