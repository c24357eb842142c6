"""What the writer of a log runs, in its process or thread: :class:`McapRecorder` turns encoded step
records into the file's channels (see :mod:`bench.logging.writer` for the layout): the step records
as they come, the link transforms (forward kinematics of q, :mod:`bench.kinematics`), the scene,
the metadata and the attached URDF, zstd-chunked by the mcap package."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import CompressionType, Writer

from bench.kinematics import ArmKinematics, grid_base_positions
from bench.logging.records import (
    STEP_SCHEMA_NAME,
    STEP_TOPIC,
    FrameTransformsEncoder,
    StepDecoder,
    StepRecord,
    step_schema,
)
from bench.provenance import package_versions
from jailer.robots import Robot

TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
SCENE_TOPIC = "/scene"
WORLD_FRAME = "world"
GOAL_RADIUS = 0.02
GOAL_COLOR = (1.0, 0.0, 0.0, 1.0)
OBSTACLE_COLOR = (0.5, 0.5, 0.5, 0.6)


def robot_frame(i: int, link: str) -> str:
    """Frame id of ``link`` of robot ``i``."""
    return f"robot_{i}/{link}"


class _FileSink:
    """Unbuffered file for the MCAP writer: each chunk reaches the OS in one write."""

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._position = 0

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        self._position += len(data)
        return len(data)

    def tell(self) -> int:
        return self._position

    def flush(self) -> None:
        """Nothing is buffered."""

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


@dataclass(frozen=True)
class WriterSpec:
    """Everything the writer needs, picklable for the writer process."""

    path: str
    robot: Robot
    suite_text: str
    run_metadata: dict[str, str]
    base_positions: np.ndarray | None
    transform_every: int
    chunk_size: int


class McapRecorder:
    """Turns encoded step records into the file's channels; runs in the writer thread or process."""

    def __init__(self, spec: WriterSpec) -> None:
        import foxglove.messages as fox

        self._fox = fox
        self.spec = spec
        self.kinematics = ArmKinematics(spec.robot.urdf_file, spec.robot.joints)
        self._sink = _FileSink(Path(spec.path))
        self._mcap = Writer(self._sink, chunk_size=spec.chunk_size, compression=CompressionType.ZSTD)
        self._mcap.start(
            profile="", library=f"jailer-bench {spec.run_metadata.get('jailer_bench_version', '')}".strip()
        )
        self._mcap.add_metadata("jailer_bench.run", spec.run_metadata)
        self._mcap.add_metadata("jailer_bench.suite", {"yaml": spec.suite_text})
        self._mcap.add_metadata("jailer_bench.versions", package_versions())
        urdf = spec.robot.urdf_file
        now = time.time_ns()
        self._mcap.add_attachment(
            create_time=now, log_time=0, name=urdf.name, media_type="application/xml", data=urdf.read_bytes()
        )
        self._step_schema = self._mcap.register_schema(STEP_SCHEMA_NAME, "protobuf", step_schema())
        self._tf_schema = self._register_foxglove(fox.FrameTransforms)
        self._scene_schema = self._register_foxglove(fox.SceneUpdate)
        self._channels: dict[str, int] = {}
        self._count = 0
        self._tf_encoder: FrameTransformsEncoder | None = None
        self._last_goal: np.ndarray | None = None
        self._last_obstacles: np.ndarray | None = None
        self._decoder = StepDecoder()
        self.messages = 0

    def _register_foxglove(self, cls: Any) -> int:
        schema = cls.get_schema()
        return self._mcap.register_schema(schema.name, schema.encoding, schema.data)

    def _open_channels(self, record: StepRecord) -> None:
        layout = {
            "layout": "one message per control step holding all robots (robot-major arrays)",
            "num_robots": str(record.num_robots),
            "joints": ",".join(self.spec.robot.joints),
            "reward_terms": ",".join(record.reward_terms),
            "frame_prefix": "robot_{i}/",
        }
        self._channels[STEP_TOPIC] = self._mcap.register_channel(
            STEP_TOPIC, "protobuf", self._step_schema, layout
        )
        for topic in (TF_TOPIC, TF_STATIC_TOPIC):
            self._channels[topic] = self._mcap.register_channel(topic, "protobuf", self._tf_schema)
        self._channels[SCENE_TOPIC] = self._mcap.register_channel(SCENE_TOPIC, "protobuf", self._scene_schema)
        n_rob = record.num_robots
        base = self.spec.base_positions
        self.base_positions = (
            grid_base_positions(n_rob) if base is None else np.asarray(base, dtype=float).reshape(n_rob, 3)
        )
        kin = self.kinematics
        moving = [j for j in kin.joints if j.q_index >= 0]
        self._tf_encoder = FrameTransformsEncoder(
            [(robot_frame(i, j.parent), robot_frame(i, j.child)) for i in range(n_rob) for j in moving]
        )
        fixed = [j for j in kin.joints if j.q_index < 0]
        static_frames = [(WORLD_FRAME, robot_frame(i, kin.root_link)) for i in range(n_rob)]
        static_frames += [
            (robot_frame(i, j.parent), robot_frame(i, j.child)) for i in range(n_rob) for j in fixed
        ]
        translations, rotations = kin.joint_transforms(np.zeros((n_rob, len(self.spec.robot.joints))))
        fixed_mask = ~kin.moving
        self._static = (
            FrameTransformsEncoder(static_frames),
            np.concatenate([self.base_positions, translations[:, fixed_mask].reshape(-1, 3)]),
            np.concatenate(
                [np.tile([0.0, 0.0, 0.0, 1.0], (n_rob, 1)), rotations[:, fixed_mask].reshape(-1, 4)]
            ),
        )

    def _add(self, topic: str, time_ns: int, data: bytes, sequence: int) -> None:
        self._mcap.add_message(
            self._channels[topic],
            log_time=time_ns,
            data=data,
            publish_time=time_ns,
            sequence=sequence & 0xFFFFFFFF,
        )
        self.messages += 1

    def handle(self, payload: bytes) -> None:
        """Write one encoded step record and whatever it implies on the other channels."""
        record = self._decoder.decode(payload)
        time_ns = max(0, round(record.time_s * 1e9))
        if self._count == 0:
            self._open_channels(record)
            encoder, translations, rotations = self._static
            self._add(TF_STATIC_TOPIC, time_ns, encoder.encode(translations, rotations, time_ns), record.step)
        self._add(STEP_TOPIC, time_ns, payload, record.step)
        if self._count % self.spec.transform_every == 0:
            translations, rotations = self.kinematics.joint_transforms(record.q)
            moving = self.kinematics.moving
            data = self._tf_encoder.encode(
                translations[:, moving].reshape(-1, 3), rotations[:, moving].reshape(-1, 4), time_ns
            )
            self._add(TF_TOPIC, time_ns, data, record.step)
        scene = self._scene_update(record, time_ns)
        if scene is not None:
            self._add(SCENE_TOPIC, time_ns, scene, record.step)
        self._count += 1

    def _scene_update(self, record: StepRecord, time_ns: int) -> bytes | None:
        fox = self._fox
        goal_changed = (
            np.ones(record.num_robots, bool)
            if self._last_goal is None
            else np.any(record.goal != self._last_goal, axis=1)
        )
        obstacles = record.obstacles
        if obstacles is None:
            obstacle_changed = np.zeros(record.num_robots, bool)
        elif self._last_obstacles is None or self._last_obstacles.shape != obstacles.shape:
            obstacle_changed = np.ones(record.num_robots, bool)
        else:
            obstacle_changed = np.any(obstacles != self._last_obstacles, axis=(1, 2))
        if not goal_changed.any() and not obstacle_changed.any():
            return None
        self._last_goal = record.goal.copy()
        self._last_obstacles = None if obstacles is None else obstacles.copy()
        seconds, nanos = divmod(time_ns, 1_000_000_000)
        stamp = fox.Timestamp(sec=seconds, nsec=nanos)
        identity = fox.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)

        def sphere(centre: np.ndarray, radius: float, color: tuple[float, ...]) -> Any:
            d = 2.0 * float(radius)
            return fox.SpherePrimitive(
                pose=fox.Pose(
                    position=fox.Vector3(x=float(centre[0]), y=float(centre[1]), z=float(centre[2])),
                    orientation=identity,
                ),
                size=fox.Vector3(x=d, y=d, z=d),
                color=fox.Color(r=color[0], g=color[1], b=color[2], a=color[3]),
            )

        root = self.kinematics.root_link

        def entity(i: int, name: str, spheres: list[Any]) -> Any:
            return fox.SceneEntity(timestamp=stamp, frame_id=robot_frame(i, root), id=robot_frame(i, name),
                                   spheres=spheres)

        entities = [entity(i, "goal", [sphere(record.goal[i], GOAL_RADIUS, GOAL_COLOR)])
                    for i in np.flatnonzero(goal_changed)]
        entities += [entity(i, "obstacles", [sphere(o[:3], o[3], OBSTACLE_COLOR) for o in obstacles[i]])
                     for i in np.flatnonzero(obstacle_changed)]
        return fox.SceneUpdate(entities=entities).encode()

    def flush(self) -> None:
        """End the chunk in progress and hand everything to the OS: a reader of the file, even
        after a SIGKILL of every process, then sees every step recorded so far."""
        self._mcap.flush()

    def close(self) -> None:
        """Write the last chunk, the indexes and the summary, and close the file."""
        try:
            self._mcap.finish()
        finally:
            self._sink.close()

    def abort(self) -> None:
        self._sink.close()
