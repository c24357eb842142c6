"""What one control step of a world looks like on disk.

A :class:`StepRecord` (:mod:`jailer.records`) holds one control step of *all* robots of a world
(arrays over robots). On disk it is one protobuf message ``jailer_bench.StepRecord`` per step on the
channel ``/rl/step`` (schema: :func:`step_schema`, a FileDescriptorSet, so Foxglove and any protobuf
reader can decode it). One message per step rather than per robot: the per-message cost of the MCAP
writer (a Python call, an index entry, a 31-byte record header) is then paid once per step, not 128
times.

The schema, the encoder, the decoder and :class:`StepLog` are all read off the step table,
:data:`jailer.records.STEP_FIELDS` (the tests check this listing against it).
``jailer_bench.StepRecord`` (proto3; arrays are packed, row-major, robot-major; measurements are
float32, the step's time float64)::

    uint64  step = 1;                      global step index
    double  time_s = 2;                    simulated time (s); the MCAP log time is this in ns
    uint32  region = 3;                    curriculum region, 1-based
    uint32  num_robots = 4;                N
    uint32  num_joints = 5;                n
    repeated float q = 6;                  (N, n) joint angles (rad)
    repeated float q_dot = 7;              (N, n) joint velocities (rad/s)
    repeated float q_dot_desired = 8;      (N, n) the action q̇_d (rad/s)
    repeated float end_effector = 9;       (N, 3) in each robot's base frame (m); derived
    repeated float goal = 10;              (N, 3) in each robot's base frame (m); carried
    repeated float reward = 11;            (N,) r, the sum of the terms; derived
    repeated RewardTerm reward_terms = 12; {string name = 1; repeated float values = 2;} (N,) each
    repeated bool   done = 13;             (N,) rollout ended at this step
    repeated bool   reset = 14;            (N,) robot put back at home
    repeated bool   time_out = 15;         (N,) rollout ended by its time limit
    repeated fixed32 rollout = 16;         (N,) per-robot rollout counter; carried
    uint32  num_obstacles = 17;            k (absent: no obstacles, or obstacles unchanged)
    repeated float obstacles = 18;         (N, k, 4) centre xyz + radius (m); carried
    uint32  num_links = 19;                links (absent: no link-obstacle vectors)
    repeated float link_obstacle_vectors = 20;  (N, links, 3) d_i; derived
    uint32  num_link_spheres = 21;         L (absent: no link spheres)
    repeated float link_spheres = 22;      (N, L, 4) link-sphere centre xyz + radius (m); derived
    repeated float contact_points = 23;    (N, 3) deepest robot-obstacle contact, NaN without contact
                                           (absent: no obstacle bodies in the world)
    repeated float goal_orientation = 24;  (N, 4) quaternion x, y, z, w (absent: position goals); carried
    repeated float end_effector_orientation = 25;  (N, 4) the hand's, likewise

An optional array is left out when it is ``None`` or one of its sizes (k, links, L) is 0; a size
field is written just before the first array that uses it. The carried fields (the per-rollout
constants of the table: goal, goal orientation, rollout counter, obstacles) are written together,
in the first message of a file and in each message where some robot's value of one of them changed
(a rollout ended), and left out of the others: :class:`StepDecoder` reads a file's messages in
order and carries the last values forward, so the stacked :class:`StepLog` and the Parquet export
have them on every step, while :func:`decode_step` of a single message gives ``None`` for them
(a protobuf reader of one message sees them empty).

The derived fields of the table (end effector, reward, link spheres, d_i) are in the schema but not
in the messages: the reader computes them from the rest of the step (:mod:`bench.logging.derived`),
and :func:`decode_step` of a message gives ``None`` for them. Files of format 3 and older store
them, and read as stored.

The encoder writes the wire format directly from numpy buffers: filling a protobuf message object
per step costs about five times as much in the training process (``tests/benchmarks/
test_step_codec.py`` in ``tox -e bench``), and the tests check its messages with protobuf's own
parser. :func:`decode_step` is that parser (:func:`step_message_class`): with the copy into numpy
it takes what the hand decoder it replaced took (42 and 44 µs for 128 arms).
"""

from __future__ import annotations

import functools
import struct
from dataclasses import field, make_dataclass, replace
from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from jailer.records import AXES, ROBOTS, STEP_FIELD, STEP_FIELDS, Axis, StepField, StepRecord

STEP_SCHEMA_NAME = "jailer_bench.StepRecord"
FORMAT_VERSION = "4"
"""Version of the step format, in every file's ``jailer_bench.run`` metadata; 4: the derived fields (end
effector, reward, link spheres, d_i) left to the reader (3: goal, goal orientation and rollout counter
carried like the obstacles; 2: float32 measurements, obstacles only when changed; 1: float64 everywhere)."""
READABLE_VERSIONS = ("2", "3", FORMAT_VERSION)
"""Step format versions :class:`StepDecoder` reads: a version-2 file is a version-3 file whose messages all
carry the goal and the rollout counter, a version-3 file a version-4 file that stores its derived fields."""
STEP_TOPIC = "/rl/step"

_WIRE_VARINT, _WIRE_I64, _WIRE_LEN, _WIRE_I32 = 0, 1, 2, 5

_TERMS = STEP_FIELD["reward_terms"]
_VALUE_TYPE = {"uint64": int, "uint32": int, "double": float}
"""Python type of a value per step (the step table's fields that are not per robot)."""
_STACKED_DTYPE = {"uint64": np.int64, "uint32": np.int64, "double": np.float64, "float": np.float32, "bool": np.bool_,
                  "fixed32": np.int64}
"""numpy type of a field once read back."""


class _StepArrays:
    """The methods of :class:`StepLog` (its fields are those of the step table)."""

    @staticmethod
    def stack(records: list[StepRecord]) -> StepLog:
        """Stack records of one layout (an empty list gives zero-length arrays)."""
        out: dict[str, Any] = {}
        for f in STEP_FIELDS:
            if f is _TERMS:
                out[f.name] = {k: np.stack([r.reward_terms[k] for r in records]) for k in
                               (records[0].reward_terms if records else ())}
            elif not records:
                out[f.name] = None if f.optional else np.empty(0, dtype=_STACKED_DTYPE[f.kind])
            elif getattr(records[0], f.name) is None:
                out[f.name] = None
            else:
                out[f.name] = np.stack([np.asarray(getattr(r, f.name)) for r in records])
        return StepLog(**out)

    def __len__(self) -> int:
        return len(self.step)

    def record(self, t: int) -> StepRecord:
        """The ``t``-th step as a :class:`StepRecord`."""
        values: dict[str, Any] = {}
        for f in STEP_FIELDS:
            v = getattr(self, f.name)
            if f is _TERMS:
                values[f.name] = {k: a[t] for k, a in v.items()}
            elif not f.per_robot:
                values[f.name] = _VALUE_TYPE[f.kind](v[t])
            else:
                values[f.name] = None if v is None else v[t]
        return StepRecord(**values)


def _stacked_field(f: StepField) -> tuple[str, Any, Any]:
    if f is _TERMS:
        return f.name, dict[str, np.ndarray], field()
    return (f.name, np.ndarray | None, field(default=None)) if f.optional else (f.name, np.ndarray, field())


StepLog = make_dataclass(
    "StepLog",
    [_stacked_field(f) for f in STEP_FIELDS],
    bases=(_StepArrays,),
    namespace={
        "__module__": __name__,
        "__doc__": "Every step of a file stacked over time: each field of :class:`StepRecord` with a leading "
        "(T,) axis (``reward_terms``: (T, N) arrays by name; an optional field the file lacks is None).",
    },
)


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


def timestamp_message(time_ns: int) -> bytes:
    """A google.protobuf.Timestamp {seconds = 1; nanos = 2;} for ``time_ns``."""
    seconds, nanos = divmod(int(time_ns), 1_000_000_000)
    return tag(1, _WIRE_VARINT) + varint(seconds) + tag(2, _WIRE_VARINT) + varint(nanos)


# --- jailer_bench.StepRecord ----------------------------------------------------------------------
_F = descriptor_pb2.FieldDescriptorProto
_PROTO_TYPE = {
    "uint64": _F.TYPE_UINT64,
    "uint32": _F.TYPE_UINT32,
    "double": _F.TYPE_DOUBLE,
    "float": _F.TYPE_FLOAT,
    "bool": _F.TYPE_BOOL,
    "fixed32": _F.TYPE_FIXED32,
    "RewardTerm": _F.TYPE_MESSAGE,
}
_WIRE_DTYPE = {"double": "<f8", "float": "<f4", "bool": "u1", "fixed32": "<u4"}
"""How each element type of an array sits in a packed field."""
_TERM_NAME_TAG, _TERM_VALUES_TAG = tag(1, _WIRE_LEN), tag(2, _WIRE_LEN)
_TERM_KIND = "float"
"""Element type of a reward term's values."""


def step_schema() -> bytes:
    """The serialized FileDescriptorSet of ``jailer_bench.StepRecord`` (MCAP schema data)."""
    proto = descriptor_pb2.FileDescriptorProto(
        name="jailer_bench/StepRecord.proto", package="jailer_bench", syntax="proto3"
    )
    term = proto.message_type.add(name="RewardTerm")
    term.field.add(name="name", number=1, type=_F.TYPE_STRING, label=_F.LABEL_OPTIONAL)
    term.field.add(name="values", number=2, type=_PROTO_TYPE[_TERM_KIND], label=_F.LABEL_REPEATED)
    msg = proto.message_type.add(name="StepRecord")
    entries = [(f.number, f.name, f.kind, f.per_robot) for f in STEP_FIELDS]
    entries += [(a.number, a.name, "uint32", False) for a in AXES]
    for number, name, kind, repeated in sorted(entries):
        f = msg.field.add(
            name=name, number=number, type=_PROTO_TYPE[kind],
            label=_F.LABEL_REPEATED if repeated else _F.LABEL_OPTIONAL,
        )
        if kind == _TERMS.kind:
            f.type_name = f".jailer_bench.{kind}"
    return descriptor_pb2.FileDescriptorSet(file=[proto]).SerializeToString()


def _sizes(record: StepRecord) -> dict[Axis, int]:
    """Every size of ``record``'s arrays, read off their shapes."""
    sizes: dict[Axis, int] = {}
    for f in STEP_FIELDS:
        value = getattr(record, f.name)
        if f.per_robot and f is not _TERMS and value is not None:
            sizes.update(zip(f.axes, (np.shape(value)[i] for i in _axis_positions(f)), strict=True))
    return sizes


def _axis_positions(f: StepField) -> list[int]:
    """Where each of ``f.axes`` stands in its arrays' shape."""
    return [0, *(i + 1 for i, a in enumerate(f.shape or ()) if isinstance(a, Axis))]


def _scalar_tag(f: StepField) -> bytes:
    return tag(f.number, _WIRE_I64 if f.kind == "double" else _WIRE_VARINT)


def _scalar_bytes(f: StepField, value: Any) -> bytes:
    return struct.pack("<d", float(value)) if f.kind == "double" else varint(int(value))


class StepEncoder:
    """Encodes records of one layout (shapes and reward-term names) into ``jailer_bench.StepRecord``.

    Everything but the per-step scalars (step, time, region) sits at fixed offsets, so the message
    is a copy of a template with each array copied into its slot (the copy ``log()`` has to make
    anyway) and the scalars appended (field order is free in protobuf). The carried fields of the
    table (per-rollout constants) come last in the template and are cut off when no robot's value
    changed since the last message of this encoder, which always writes them the first time. The
    derived fields are left out.
    """

    def __init__(self, record: StepRecord) -> None:
        record.validate()
        self.layout = record.layout()
        sizes = _sizes(record)
        n_rob = sizes[ROBOTS]
        blob = bytearray()
        written: set[Axis] = set()
        self._slots: list[tuple[str, str | None, str, int, int]] = []

        def slot(name: str, term: str | None, dtype: str, count: int, field_tag: bytes) -> None:
            size = count * np.dtype(dtype).itemsize
            blob.extend(field_tag + varint(size))
            self._slots.append((name, term, dtype, len(blob), size))
            blob.extend(bytes(size))

        present = [
            f for f in STEP_FIELDS
            if f.per_robot and not f.derived and getattr(record, f.name) is not None
            and not (f.optional and 0 in (sizes[a] for a in f.axes))
        ]
        carried_start = 0
        for f in sorted(present, key=lambda f: f.carried):
            value = getattr(record, f.name)
            if f.carried and not carried_start:
                carried_start, written = len(blob), set()  # a carried message holds its own sizes
                self._first_carried = len(self._slots)
            for axis in f.axes:
                if axis not in written:
                    blob.extend(tag(axis.number, _WIRE_VARINT) + varint(sizes[axis]))
                    written.add(axis)
            field_tag = tag(f.number, _WIRE_LEN)
            if f is not _TERMS:
                slot(f.name, None, _WIRE_DTYPE[f.kind], int(np.size(value)), field_tag)
                continue
            for term in value:
                name_field = _TERM_NAME_TAG + varint(len(term.encode())) + term.encode()
                values_size = np.dtype(_WIRE_DTYPE[_TERM_KIND]).itemsize * n_rob
                body_len = len(name_field) + len(_TERM_VALUES_TAG) + len(varint(values_size)) + values_size
                blob.extend(field_tag + varint(body_len) + name_field)
                slot(f.name, term, _WIRE_DTYPE[_TERM_KIND], n_rob, _TERM_VALUES_TAG)
        self._scalars = [(f.name, f, _scalar_tag(f)) for f in STEP_FIELDS if not f.per_robot]
        self._fixed = len(blob)
        self._carried_start = carried_start or self._fixed
        if not carried_start:
            self._first_carried = len(self._slots)
        self._carried_template = np.frombuffer(bytes(blob[self._carried_start :]), dtype=np.uint8)
        self._last: list[np.ndarray] | None = None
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
        """The message as a uint8 array holding a copy of every array of ``record`` (of a carried
        field only when it changed); the array is reused by the next call, so send or copy it first."""
        steady, carried = self._views[: self._first_carried], self._views[self._first_carried :]
        for name, term, view in steady:
            view[...] = record.reward_terms[term] if term is not None else getattr(record, name)
        start = self._carried_start
        if carried:
            values = [getattr(record, name) for name, _, _ in carried]
            if self._last is None or not all(
                np.array_equal(v, last, equal_nan=True) for v, last in zip(values, self._last, strict=True)
            ):
                self._last = [np.array(v, copy=True) for v in values]
                self._buffer[start : self._fixed] = self._carried_template
                for (_, _, view), v in zip(carried, values, strict=True):
                    view[...] = v
                start = self._fixed
        tail = b"".join(field_tag + _scalar_bytes(f, getattr(record, name)) for name, f, field_tag in self._scalars)
        end = start + len(tail)
        self._buffer[start:end] = np.frombuffer(tail, dtype=np.uint8)
        return self._buffer[:end]


def encode_step(record: StepRecord) -> bytes:
    """``record`` as a ``jailer_bench.StepRecord`` message."""
    return StepEncoder(record).encode(record).tobytes()


@functools.cache
def step_message_class() -> type:
    """protobuf's own message class for ``jailer_bench.StepRecord``, built from :func:`step_schema`."""
    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(step_schema()).file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(STEP_SCHEMA_NAME))


def decode_step(data: bytes | memoryview) -> StepRecord:
    """Parse a ``jailer_bench.StepRecord`` message (the inverse of :func:`encode_step`) with
    protobuf's own parser; an optional, carried or derived array the message leaves out is None."""
    message = step_message_class().FromString(bytes(data))
    sizes = {a: getattr(message, a.name) for a in AXES}
    values: dict[str, Any] = {}
    for f in STEP_FIELDS:
        if not f.per_robot:
            values[f.name] = getattr(message, f.name)
        elif f is _TERMS:
            values[f.name] = {t.name: np.array(t.values, dtype=_WIRE_DTYPE[_TERM_KIND]) for t in message.reward_terms}
        elif (f.optional or f.carried or f.derived) and not len(getattr(message, f.name)):
            values[f.name] = None
        else:
            shape = (sizes[ROBOTS], *(sizes[a] if isinstance(a, Axis) else a for a in f.shape))
            dtype = _WIRE_DTYPE[f.kind] if f.kind in ("double", "float") else _STACKED_DTYPE[f.kind]
            values[f.name] = np.array(getattr(message, f.name), dtype=dtype).reshape(shape)
    return StepRecord(**values)


_CARRIED = tuple(f.name for f in STEP_FIELDS if f.carried)


class StepDecoder:
    """Decodes the messages of one file in order: :func:`decode_step`, with each carried field that a
    message leaves out taken from the last message that had it (``None`` before the first, which
    the writer never leaves out: a value is never invented)."""

    def __init__(self) -> None:
        self._last: dict[str, np.ndarray | None] = dict.fromkeys(_CARRIED)

    def decode(self, data: bytes | memoryview) -> StepRecord:
        record = decode_step(data)
        missing = {}
        for name in _CARRIED:
            value = getattr(record, name)
            if value is None:
                missing[name] = self._last[name]
            else:
                self._last[name] = value
        return replace(record, **missing) if missing else record


# --- foxglove.FrameTransforms ---------------------------------------------------------------------
class FrameTransformsEncoder:
    """Writes ``foxglove.FrameTransforms`` messages for a fixed list of (parent, child) frames.

    Only the numbers change from one step to the next, so the bytes of every transform are laid
    out once (per width of the timestamp) and each message is a copy of that template with the
    translations, rotations and timestamp written in by numpy: about 30 times cheaper than
    building the message with the Foxglove SDK's objects. Each ``FrameTransform`` is written as
    {parent_frame_id = 2; child_frame_id = 3; translation = 4; rotation = 5; timestamp = 1} (field
    order is free in protobuf); every double is written, zeros included, rounded to float32 precision
    (quaternion components below :attr:`ROTATION_FLOOR` as 0).
    """

    _TRANSLATION = tag(4, _WIRE_LEN) + bytes([27])
    _ROTATION = tag(5, _WIRE_LEN) + bytes([36])
    _DOUBLE_TAGS = (tag(1, _WIRE_I64), tag(2, _WIRE_I64), tag(3, _WIRE_I64), tag(4, _WIRE_I64))
    ROTATION_FLOOR = 2.0**-24
    """Quaternion components smaller than this are written as 0 (half float32's step at 1)."""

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
        # Rounded to float32 precision (the logged joint angles' own): the low mantissa bits are then
        # zero, which zstd stores in a fraction of the space of full-precision noise. A quaternion
        # component below half float32's step at 1 (2^-24) is written as 0: such
        # components are zeros of the URDF's rotations left at 1e-13 by rounding (cos(pi/2)), and
        # their noise cost an eighth of the channel.
        rotations = np.where(np.abs(rotations) < self.ROTATION_FLOOR, 0.0, rotations)
        values = np.concatenate([translations, rotations], axis=1).astype(np.float32).astype("<f8")
        buf[double_index] = values.view(np.uint8).ravel()
        buf[ts_index] = np.tile(np.frombuffer(ts, dtype=np.uint8), len(self.frames))
        return buf.tobytes()
