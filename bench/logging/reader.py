"""Reading logged runs back: step arrays, one-row-per-robot-step frames, a summary, Parquet.

Files are read in one sequential pass (the mcap package's stream reader, chunk by chunk), so a
file without summary or footer, such as one cut short by a crash, opens up to its last complete
chunk and is reported as truncated.
"""

from __future__ import annotations

import json
import struct
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import zstandard
from mcap.exceptions import InvalidMagic, McapError
from mcap.records import Attachment, Channel, Chunk, Footer, Header, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader, breakup_chunk

from bench.logging.derived import DerivedFields
from bench.logging.records import READABLE_VERSIONS, STEP_TOPIC, StepDecoder, StepLog, StepRecord
from jailer.pose import orientation_error_deg
from jailer.records import ARRAY_FIELDS, StepField
from jailer.robots import Robot, get_robot

EXIT_BAD_INPUT = 2
EXIT_PARTIAL = 1
"""``logs export`` of a truncated log: what could be read was written, but the log is incomplete."""


class LogFileError(Exception):
    """A file that is not a readable run log."""


@dataclass
class LogContents:
    """What one pass over a file found (message payloads go to the caller's callback)."""

    path: Path
    size_bytes: int
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    message_counts: dict[int, int] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: list[Attachment] = field(default_factory=list)
    chunks: int = 0
    statistics: Statistics | None = None
    footer: bool = False
    truncation: str = ""
    time_range_ns: tuple[int, int] | None = None

    @property
    def truncated(self) -> bool:
        return not self.footer


def scan(path: Path | str, on_message: Callable[[Channel, Message], None] | None = None) -> LogContents:
    """Read every complete record of ``path``; ``on_message(channel, message)`` for each message."""
    path = Path(path)
    if not path.is_file():
        raise LogFileError(f"{path}: no such file")
    contents = LogContents(path=path, size_bytes=path.stat().st_size)
    with path.open("rb") as stream:
        reader = StreamReader(stream, emit_chunks=True, record_size_limit=None)
        records = reader.records
        try:
            header = next(records)
        except (InvalidMagic, McapError, struct.error, StopIteration) as exc:
            raise LogFileError(f"{path}: not an MCAP file") from exc
        if not isinstance(header, Header):
            raise LogFileError(f"{path}: not an MCAP file (no header record)")
        contents.library = header.library
        try:
            for record in records:
                if isinstance(record, Chunk):
                    inner = _complete_chunk(record)
                    contents.chunks += 1
                    for item in inner:
                        _take(contents, item, on_message)
                else:
                    _take(contents, record, on_message)
                if isinstance(record, Footer):
                    contents.footer = True
                    break
        except (McapError, struct.error, ValueError, EOFError, MemoryError, zstandard.ZstdError) as exc:
            contents.truncation = f"the last record is cut: {type(exc).__name__} {exc}".strip()
    if not contents.footer and not contents.truncation:
        contents.truncation = "the file ends between records"
    return contents


def _complete_chunk(chunk: Chunk) -> list:
    """The records of a chunk; raises when it was cut short (decompression or CRC fails)."""
    return breakup_chunk(chunk, validate_crc=True)


def _take(contents: LogContents, record: Any, on_message: Callable[[Channel, Message], None] | None) -> None:
    if isinstance(record, Schema):
        contents.schemas[record.id] = record
    elif isinstance(record, Channel):
        contents.channels[record.id] = record
    elif isinstance(record, Message):
        channel = contents.channels.get(record.channel_id)
        if channel is None:
            raise McapError(f"message on unknown channel {record.channel_id}")
        contents.message_counts[record.channel_id] = contents.message_counts.get(record.channel_id, 0) + 1
        low, high = contents.time_range_ns or (record.log_time, record.log_time)
        contents.time_range_ns = (min(low, record.log_time), max(high, record.log_time))
        if on_message is not None:
            on_message(channel, record)
    elif isinstance(record, Metadata):
        contents.metadata[record.name] = dict(record.metadata)
        version = record.metadata.get("format_version") if record.name == "jailer_bench.run" else None
        if version is not None and version not in READABLE_VERSIONS:
            raise LogFileError(f"{contents.path}: step format version {version}; this reader reads versions "
                               f"{', '.join(READABLE_VERSIONS)} (log it again with this version of jailer-bench)")
    elif isinstance(record, Attachment):
        contents.attachments.append(record)
    elif isinstance(record, Statistics):
        contents.statistics = record


COMPLETE_BLOCK = 512
"""Records whose derived fields are computed in one batch."""


def read_records(path: Path | str, robot: Robot | None = None) -> tuple[list[StepRecord], LogContents]:
    """Every step record of ``path`` in file order, with the fields the file left out computed
    (:mod:`bench.logging.derived`, for ``robot``, by default the one the metadata names), and what
    else the pass found."""
    records: list[StepRecord] = []
    decoder = StepDecoder()

    def on_message(channel: Channel, message: Message) -> None:
        if channel.topic == STEP_TOPIC:
            records.append(decoder.decode(message.data))

    contents = scan(path, on_message)
    if records and records[0].end_effector is None:
        derived = DerivedFields(robot or _robot_of(contents))
        records = [r for k in range(0, len(records), COMPLETE_BLOCK)
                   for r in derived.complete(records[k : k + COMPLETE_BLOCK])]
    return records, contents


def _robot_of(contents: LogContents) -> Robot:
    name = contents.metadata.get("jailer_bench.run", {}).get("robot")
    if not name:
        raise LogFileError(f"{contents.path}: no robot named in the metadata")
    return get_robot(name)


def read_log(path: Path | str, robot: Robot | None = None) -> tuple[StepLog, Robot, LogContents]:
    """The stacked steps of ``path`` and its robot (by default the one its metadata names)."""
    records, contents = read_records(path, robot)
    return StepLog.stack(records), robot or _robot_of(contents), contents


def read_steps(path: Path | str) -> StepLog:
    """Every step of ``path`` stacked over time (arrays with a leading (T,) axis)."""
    records, _ = read_records(path)
    return StepLog.stack(records)


def to_dataframe(path: Path | str) -> pd.DataFrame:
    """One row per robot and step: step, time_s, region, robot, rollout, flags, reward, its terms,
    the error ‖goal − end_effector‖ and the arrays as numbered columns (q_0, …, goal_x, …)."""
    return _frame(read_steps(path))


_PER_ROBOT_VALUES = tuple(f for f in ARRAY_FIELDS if f.shape == ())
"""Fields with one value per robot (a column each)."""


def _frame(log: StepLog) -> pd.DataFrame:
    if len(log) == 0:
        return pd.DataFrame(columns=["step", "time_s", "region", "robot", *(f.name for f in _PER_ROBOT_VALUES), "error"])
    steps, n_rob, _ = log.q.shape

    def per_step(values: np.ndarray) -> np.ndarray:
        return np.repeat(values, n_rob)

    columns: dict[str, np.ndarray] = {
        "step": per_step(log.step),
        "time_s": per_step(log.time_s),
        "region": per_step(log.region),
        "robot": np.tile(np.arange(n_rob), steps),
        **{f.name: getattr(log, f.name).reshape(-1) for f in _PER_ROBOT_VALUES},
        "error": np.linalg.norm(log.goal.astype(np.float64) - log.end_effector, axis=-1).reshape(-1),
    }
    for name, values in log.reward_terms.items():
        columns[f"reward/{name}"] = values.reshape(-1)
    for f in ARRAY_FIELDS:
        values = getattr(log, f.name)
        if f.shape == () or values is None:
            continue
        columns.update(_array_columns(f, values.reshape(steps * n_rob, *values.shape[2:])))
    if log.goal_orientation is not None and log.end_effector_orientation is not None:
        # in float64: the stored float32 quaternions would lose small angles in arccos
        columns["orientation_error_deg"] = orientation_error_deg(
            log.goal_orientation.astype(np.float64), log.end_effector_orientation.astype(np.float64)).reshape(-1)
    return pd.DataFrame(columns)


def _array_columns(f: StepField, rows: np.ndarray) -> dict[str, np.ndarray]:
    """The columns of one array field (one row per robot-step): ``q_0`` … for the components of a
    per-robot vector without part names, ``goal_x`` … with them, ``obstacle_0_radius`` … (the
    field's prefix, the slot and the part) for an array of slots."""
    parts = f.parts or tuple(str(j) for j in range(rows.shape[-1]))
    if rows.ndim == 2:
        return {f"{f.prefix}_{part}": rows[:, j] for j, part in enumerate(parts)}
    return {f"{f.prefix}_{k}_{part}": rows[:, k, j] for k in range(rows.shape[1]) for j, part in enumerate(parts)}


def export_log(path: Path | str, out: Path | str) -> tuple[Path, int, LogContents]:
    """Write :func:`to_dataframe` of ``path`` to the Parquet file ``out`` (atomically); returns
    ``out``, the number of steps written and what the pass found (``contents.truncated``: the
    steps are those of the complete chunks). A log without a step record raises
    :class:`LogFileError` and writes nothing."""
    from bench.io import atomic_path

    records, contents = read_records(path)
    if not records:
        cut = f", and it is truncated ({contents.truncation})" if contents.truncated else ""
        raise LogFileError(f"{path}: the log holds no complete step record{cut}; nothing exported")
    frame = _frame(StepLog.stack(records))
    out = Path(out)
    with atomic_path(out) as tmp:
        frame.to_parquet(tmp, engine="pyarrow", index=False)
    return out, len(records), contents


def export_parquet(path: Path | str, out: Path | str) -> Path:
    """:func:`export_log` returning only ``out``."""
    return export_log(path, out)[0]


@dataclass
class _StepStats:
    """Running totals over the step records of a file (memory independent of its length, but for
    the joint angles and goals where rollouts ended when the file leaves the end effector to us)."""

    steps: int = 0
    robots: int = 0
    joints: int = 0
    first_step: int = 0
    last_step: int = 0
    regions: set[int] = field(default_factory=set)
    reward_terms: list[str] = field(default_factory=list)
    rollouts: int = 0
    ended: int = 0
    resets: int = 0
    time_outs: int = 0
    final_error_sum: float = 0.0
    last_rollout: np.ndarray | None = None
    final_q: list[np.ndarray] = field(default_factory=list)
    """q and goal where rollouts ended, in a file that leaves the end effector to its reader."""
    final_goal: list[np.ndarray] = field(default_factory=list)

    def add(self, record: StepRecord) -> None:
        if self.steps == 0:
            self.robots, self.joints = record.num_robots, record.num_joints
            self.first_step, self.reward_terms = record.step, list(record.reward_terms)
            self.rollouts = record.num_robots
        else:
            self.rollouts += int(np.count_nonzero(record.rollout != self.last_rollout))
        self.last_rollout = record.rollout
        self.steps += 1
        self.last_step = record.step
        self.regions.add(record.region)
        self.ended += int(record.done.sum())
        self.resets += int(record.reset.sum())
        self.time_outs += int(record.time_out.sum())
        if record.done.any() and record.end_effector is None:
            self.final_q.append(record.q[record.done])
            self.final_goal.append(record.goal[record.done])
        elif record.done.any():
            self.final_error_sum += float(
                np.linalg.norm(record.goal - record.end_effector, axis=-1)[record.done].sum()
            )


def inspect(path: Path | str) -> dict[str, Any]:
    """A summary of a run log: status (complete or truncated), robots, steps, rollouts, channels,
    message counts, time range, metadata and attachments, in one streaming pass. Raises
    :class:`LogFileError` for a file that is not MCAP.

    ``rollouts`` counts (robot, rollout counter) runs: a robot's rollout starts when its counter
    changes. ``rollouts_ended`` counts ``done`` flags; ``mean_final_error_m`` is the mean ‖δx‖ there.
    """
    stats = _StepStats()
    decoder = StepDecoder()

    def on_message(channel: Channel, message: Message) -> None:
        if channel.topic == STEP_TOPIC:
            stats.add(decoder.decode(message.data))

    contents = scan(path, on_message)
    if stats.final_q:  # a file that leaves the hand to its reader
        hand = DerivedFields(_robot_of(contents)).end_effector(np.concatenate(stats.final_q))
        stats.final_error_sum += float(np.linalg.norm(np.concatenate(stats.final_goal) - hand, axis=-1).sum())
    run = contents.metadata.get("jailer_bench.run", {})
    channels = {
        c.topic: {
            "schema": contents.schemas[c.schema_id].name if c.schema_id in contents.schemas else "",
            "encoding": c.message_encoding,
            "messages": contents.message_counts.get(c.id, 0),
        }
        for c in contents.channels.values()
    }
    info: dict[str, Any] = {
        "path": str(contents.path),
        "size_bytes": contents.size_bytes,
        "status": "complete"
        if not contents.truncated
        else (f"truncated: no summary or footer, read up to the last complete chunk ({contents.truncation})"),
        "truncated": contents.truncated,
        "complete_chunks": contents.chunks,
        "robot": run.get("robot", ""),
        "seed": run.get("seed", ""),
        "git_commit": run.get("git_commit", ""),
        "channels": channels,
        "messages": sum(contents.message_counts.values()),
        "metadata": sorted(contents.metadata),
        "attachments": [a.name for a in contents.attachments],
        "robots": stats.robots,
        "steps": stats.steps,
        "rollouts": stats.rollouts,
    }
    if contents.time_range_ns is not None:
        info["time_range_s"] = [contents.time_range_ns[0] / 1e9, contents.time_range_ns[1] / 1e9]
    if stats.steps:
        robot_steps = stats.steps * stats.robots
        info.update(
            {
                "joints": stats.joints,
                "step_range": [stats.first_step, stats.last_step],
                "regions": sorted(stats.regions),
                "rollouts_ended": stats.ended,
                "resets": stats.resets,
                "time_outs": stats.time_outs,
                "reward_terms": stats.reward_terms,
                "robot_steps": robot_steps,
                "bytes_per_robot_step": round(contents.size_bytes / robot_steps, 1),
                "mean_final_error_m": stats.final_error_sum / stats.ended if stats.ended else None,
            }
        )
    return info


def format_inspect(info: dict[str, Any]) -> str:
    """:func:`inspect`'s summary as a few human-readable lines."""
    lines = [
        f"{info['path']}: {info['status']}, {info['size_bytes']} bytes, {info['complete_chunks']} complete chunks",
        f"robot {info['robot'] or '?'} x {info['robots']}, seed {info['seed'] or '?'}, commit {info['git_commit'] or '?'}",
    ]
    if info.get("steps"):
        t0, t1 = info["time_range_s"]
        lines.append(
            f"{info['steps']} steps ({info['step_range'][0]}..{info['step_range'][1]}), t = {t0:.2f}..{t1:.2f} s, "
            f"regions {info['regions']}, {info['rollouts']} rollouts ({info['rollouts_ended']} ended, "
            f"{info['resets']} resets, {info['time_outs']} time-outs), {info['bytes_per_robot_step']} bytes/robot-step"
        )
    for topic, channel in sorted(info["channels"].items()):
        lines.append(f"  {topic:12s} {channel['schema']:28s} {channel['messages']:8d} messages")
    if info["attachments"]:
        lines.append(f"attachments: {', '.join(info['attachments'])}")
    return "\n".join(lines)


def inspect_command(path: str, as_json: bool = False) -> int:
    """``python -m bench logs inspect FILE [--json]``: print the summary; exit 2 if not a log."""
    try:
        info = inspect(path)
    except LogFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(json.dumps(info, indent=2) if as_json else format_inspect(info))
    return 0


def export_command(path: str, parquet: str) -> int:
    """``python -m bench logs export FILE --parquet OUT``: write one row per robot-step. Exit 2 (and
    no file) for a file that is not a log or holds no step; exit 1 with a warning for a truncated
    log, whose complete steps are written."""
    try:
        out, steps, contents = export_log(path, parquet)
    except LogFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if contents.truncated:
        print(f"warning: {path} is truncated ({contents.truncation}): wrote only its {steps} complete steps "
              f"to {out}", file=sys.stderr)
        return EXIT_PARTIAL
    print(f"wrote {out} ({steps} steps)")
    return 0
