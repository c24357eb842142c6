"""The only code that writes MCAP: :class:`RolloutLogger`, off the caller's critical path.

``log(record)`` encodes the step into the ``jailer_bench.StepRecord`` wire format (this is also the
copy of the caller's arrays) and hands the bytes on; everything else (forward kinematics for the
transforms, the scene, MCAP records, zstd, disk) happens elsewhere:

* ``backend="process"`` (default): ``log()`` writes the bytes into a pipe to a writer process
  (a plain ``python -c`` subprocess, so it never re-imports the caller's main module). The pipe
  is the bounded queue; the writer reads it in batches (one wake-up per ``BATCH_WAIT_S``), and its
  Python work never takes the caller's GIL. If the caller dies, the writer sees the pipe close and
  still writes the summary, so a killed training run leaves a complete file holding every step
  that reached the pipe. Ctrl-C does not stop the writer; the caller's ``close()`` does.
* ``backend="thread"``: the writer runs in a thread of the caller. Measured (128 robots, a real
  BulletWorld loop): both spend about 0.1 ms of the caller's CPU inside ``log()``, but the thread's
  writing adds about 1 ms of the caller process's CPU per step under the GIL; the process backend
  moves that (0.6 to 1.2 ms per step with ``/tf`` every 5 steps) to the writer process.

When the writer falls behind by ``queue_size`` steps (process backend: as far as the kernel's pipe
size limit allows, 1 MiB by default, about 30 steps of 128 robots), ``log()`` blocks: step records
are never dropped.

File layout (one file per run phase; the caller opens one logger per phase):

=================  ============================  ==============================================
topic              schema (protobuf)             content
=================  ============================  ==============================================
``/rl/step``       ``jailer_bench.StepRecord``   every control step, all robots (see records.py)
``/tf``            ``foxglove.FrameTransforms``  moving joints, every ``transform_every`` steps
``/tf_static``     ``foxglove.FrameTransforms``  once: ``world`` → ``robot_{i}/<root link>`` and
                                                 the fixed joints
``/scene``         ``foxglove.SceneUpdate``      goal (red) and obstacle (grey) spheres of the
                                                 robots whose goal or obstacles changed
=================  ============================  ==============================================

Frames are the URDF's links prefixed ``robot_{i}/``; each robot's root sits in ``world`` at its
``base_positions`` row (by default the grid of :class:`jailer.sim.BulletWorld`). Log times are the
simulated ``time_s`` in nanoseconds. Metadata records ``jailer_bench.run`` (robot, seed, git commit,
the caller's metadata), ``jailer_bench.suite`` (the suite's YAML text) and ``jailer_bench.versions``
come first; the URDF is attached. Chunks are zstd-compressed and written to the OS as soon as they
are full, so a file cut by a crash opens up to its last complete chunk.
"""

from __future__ import annotations

import fcntl
import json
import os
import pickle
import queue
import struct
import subprocess
import sys
import threading
import time
import traceback
import weakref
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Self

import numpy as np
from mcap.writer import CompressionType, Writer

from bench.kinematics import ArmKinematics, grid_base_positions
from bench.logging.records import (
    FORMAT_VERSION,
    STEP_SCHEMA_NAME,
    STEP_TOPIC,
    FrameTransformsEncoder,
    StepDecoder,
    StepEncoder,
    StepRecord,
    step_schema,
)
from bench.provenance import git_commit, package_versions
from jailer.processes import ignore_stop_signals, stop_signals_blocked
from jailer.robots import Robot

TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
SCENE_TOPIC = "/scene"
WORLD_FRAME = "world"
GOAL_RADIUS = 0.02
GOAL_COLOR = (1.0, 0.0, 0.0, 1.0)
OBSTACLE_COLOR = (0.5, 0.5, 0.5, 0.6)
BATCH_WAIT_S = 0.02


class LogWriterError(RuntimeError):
    """The background writer failed (the message carries its traceback)."""


def robot_frame(i: int, link: str) -> str:
    """Frame id of ``link`` of robot ``i``."""
    return f"robot_{i}/{link}"


# --- kinematics -----------------------------------------------------------------------------------
def _seed_from_suite(suite_text: str) -> str:
    import yaml

    try:
        data = yaml.safe_load(suite_text)
    except yaml.YAMLError:
        return "unknown"
    return str(data.get("seed", "unknown")) if isinstance(data, dict) else "unknown"


def _as_text(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value, default=str)


# --- the writer proper ----------------------------------------------------------------------------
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
class _WriterSpec:
    """Everything the writer needs, picklable for the writer process."""

    path: str
    robot: Robot
    suite_text: str
    run_metadata: dict[str, str]
    base_positions: np.ndarray | None
    transform_every: int
    chunk_size: int


class _McapRecorder:
    """Turns encoded step records into the file's channels; runs in the writer thread or process."""

    def __init__(self, spec: _WriterSpec) -> None:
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
        entities = []
        for i in np.flatnonzero(goal_changed):
            entities.append(
                fox.SceneEntity(
                    timestamp=stamp,
                    frame_id=robot_frame(i, root),
                    id=robot_frame(i, "goal"),
                    spheres=[sphere(record.goal[i], GOAL_RADIUS, GOAL_COLOR)],
                )
            )
        for i in np.flatnonzero(obstacle_changed):
            entities.append(
                fox.SceneEntity(
                    timestamp=stamp,
                    frame_id=robot_frame(i, root),
                    id=robot_frame(i, "obstacles"),
                    spheres=[sphere(o[:3], o[3], OBSTACLE_COLOR) for o in obstacles[i]],
                )
            )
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


def _read_frame(stream: Any) -> bytes | None:
    """One length-prefixed frame from a binary stream; None at a clean or cut end."""
    header = stream.read(8)
    if len(header) < 8:
        return None
    (length,) = struct.unpack("<Q", header)
    data = stream.read(length)
    return data if len(data) == length else None


def _frame(data: bytes) -> bytes:
    return struct.pack("<Q", len(data)) + data


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _frames(fd: int) -> Iterator[bytes]:
    """Frames from ``fd`` until it closes, read in batches: after each read the process sleeps
    ``BATCH_WAIT_S`` so that the pipe collects several steps per wake-up (a wake-up per step
    costs the caller more than the writing itself on a loaded machine). A cut last frame is dropped."""
    buffer = bytearray()
    while True:
        data = os.read(fd, 1 << 22)
        if not data:
            return
        buffer += data
        start = 0
        while len(buffer) - start >= 8:
            (length,) = struct.unpack_from("<Q", buffer, start)
            if len(buffer) - start - 8 < length:
                break
            yield bytes(buffer[start + 8 : start + 8 + length])
            start += 8 + length
        del buffer[:start]
        time.sleep(BATCH_WAIT_S)


def writer_process_main() -> None:
    """Entry point of the writer process: a pickled spec, then step records, on stdin.

    It records until stdin closes (the logger was closed, or the caller died) and then writes the
    summary. An empty frame asks for a flush, answered by a "flushed" status. Status frames go to
    stdout. Ctrl-C and SIGTERM are ignored: the caller decides when to stop (a signal to the
    process group reaches this process too).
    """
    ignore_stop_signals()
    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer

    def status(kind: str, detail: str) -> None:
        try:
            stdout.write(_frame(pickle.dumps((kind, detail))))
            stdout.flush()
        except OSError:
            pass

    spec_data = _read_frame(stdin)
    if spec_data is None:
        return
    try:
        recorder = _McapRecorder(pickle.loads(spec_data))
    except BaseException:  # noqa: BLE001 (kept and raised to the logger's caller)
        status("error", traceback.format_exc())
        return
    status("ready", "")
    try:
        for payload in _frames(stdin.fileno()):
            if payload:
                recorder.handle(payload)
            else:
                recorder.flush()
                status("flushed", str(recorder.messages))
        recorder.close()
    except BaseException:  # noqa: BLE001 (kept and raised to the logger's caller)
        recorder.abort()
        status("error", traceback.format_exc())
        return
    status("closed", str(recorder.messages))


class _ProcessBackend:
    """Pipe → writer process (``python -c`` of this module); the pipe is the bounded queue.

    ``put`` writes the encoded step straight into the pipe: a copy into the kernel, no thread
    hand-off, and it blocks only when the pipe (sized to ``queue_size`` steps at the first step)
    is full. A plain subprocess rather than multiprocessing: it never re-imports the caller's main
    module and can be started from daemonic processes too.
    """

    def __init__(self, spec: _WriterSpec, queue_size: int) -> None:
        root = str(Path(__file__).resolve().parents[2])
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([root] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
        with stop_signals_blocked():
            self._process = subprocess.Popen(
                [
                    sys.executable,
                    "-c",
                    "from bench.logging.writer import writer_process_main; writer_process_main()",
                ],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                bufsize=0,
                env=env,
                close_fds=True,
            )
        self._stdin = self._process.stdin.fileno()
        self._queue_size = queue_size
        self._sized = False
        self.pipe_size = 0
        self.error: str | None = None
        self._path = spec.path
        _write_all(self._stdin, _frame(pickle.dumps(spec)))
        kind, detail = self._receive_status()
        if kind != "ready":
            self._process.stdin.close()
            self._process.wait(10)
            raise LogWriterError(f"{spec.path}: the MCAP writer process did not start:\n{detail}")

    def _receive_status(self) -> tuple[str, str]:
        data = _read_frame(self._process.stdout)
        if data is None:
            return "error", f"the writer process ended (exit code {self._process.poll()})"
        return pickle.loads(data)

    def _size_pipe(self, payload_size: int) -> None:
        """Make the pipe hold ``queue_size`` steps (as far as the kernel allows)."""
        self._sized = True
        wanted = max(1 << 16, self._queue_size * (payload_size + 8))
        setsize = getattr(fcntl, "F_SETPIPE_SZ", 1031)
        try:
            limit = int(Path("/proc/sys/fs/pipe-max-size").read_text())
        except (OSError, ValueError):
            limit = 1 << 20
        for size in (wanted, min(wanted, limit)):
            try:
                self.pipe_size = fcntl.fcntl(self._stdin, setsize, size)
                return
            except OSError:
                continue

    def check(self) -> None:
        if self.error is None and self._process.poll() is not None:
            self.error = (
                f"{self._path}: the MCAP writer process ended early (exit code {self._process.returncode})"
            )
        if self.error is not None:
            raise LogWriterError(self.error)

    def put(self, payload: np.ndarray) -> None:
        if not self._sized:
            self._size_pipe(len(payload))
        try:
            header = struct.pack("<Q", len(payload))
            written = os.writev(self._stdin, [header, payload])
            if written < len(header) + len(payload):
                _write_all(self._stdin, (header + payload)[written:])
        except OSError as exc:
            self.error = (
                f"{self._path}: the MCAP writer process is gone ({exc}, exit code {self._process.poll()})"
            )
            raise LogWriterError(self.error) from exc

    def flush(self) -> None:
        """Ask the writer to flush and wait until it has."""
        self.check()
        try:
            _write_all(self._stdin, _frame(b""))
        except OSError as exc:
            self.error = f"{self._path}: the MCAP writer process is gone ({exc})"
            raise LogWriterError(self.error) from exc
        kind, detail = self._receive_status()
        if kind != "flushed":
            self.error = f"{self._path}: {detail}"
            raise LogWriterError(self.error)

    def close(self) -> None:
        try:
            self._process.stdin.close()
        except OSError:
            pass
        kind, detail = self._receive_status()
        self._process.stdout.close()
        self._process.wait()
        if kind != "closed":
            raise LogWriterError(self.error or f"{self._path}: {detail}")


class _ThreadBackend:
    """Bounded queue → writer thread in the caller's process."""

    def __init__(self, spec: _WriterSpec, queue_size: int) -> None:
        self._recorder = _McapRecorder(spec)
        self._queue: queue.Queue[bytes | None] = queue.Queue(maxsize=queue_size)
        self.error: str | None = None
        self._thread = threading.Thread(target=self._run, name="jailer-bench-mcap-writer", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            payload = self._queue.get()
            if payload is None:
                break
            if isinstance(payload, threading.Event):
                if self.error is None:
                    self._recorder.flush()
                payload.set()
                continue
            if self.error is None:
                try:
                    self._recorder.handle(payload)
                except BaseException:  # noqa: BLE001 (kept and raised to the logger's caller)
                    self.error = traceback.format_exc()
                    self._recorder.abort()
        if self.error is None:
            try:
                self._recorder.close()
            except BaseException:  # noqa: BLE001 (kept and raised to the logger's caller)
                self.error = traceback.format_exc()

    def check(self) -> None:
        if self.error is not None:
            raise LogWriterError(self.error)

    def put(self, payload: np.ndarray) -> None:
        self._queue.put(payload.tobytes())

    def flush(self) -> None:
        done = threading.Event()
        self._queue.put(done)
        done.wait()
        self.check()

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join()
        self.check()


def _close_backend(backend: _ProcessBackend | _ThreadBackend) -> None:
    try:
        backend.close()
    except LogWriterError:
        pass


class RolloutLogger:
    """Logs :class:`StepRecord` s of one world to an MCAP file in the background.

    ``metadata`` (e.g. ``{"seed": 0, "phase": "train"}``) goes into the ``jailer_bench.run``
    metadata record, values as text (JSON for non-strings); ``seed`` defaults to the suite's.
    ``queue_size`` is in steps. ``transform_every`` thins the ``/tf`` channel only (10: 10 Hz at
    dt = 0.01 s, enough to watch an arm in Foxglove; ``bench replay`` animates every step from the
    step records); every step record is written. ``base_positions`` (N, 3) place the robots in the
    ``world`` frame (default: BulletWorld's grid). All records of a file must have the layout of
    the first (shapes, reward-term names, obstacles present or not).
    """

    def __init__(
        self,
        path: Path | str,
        robot: Robot,
        suite_text: str,
        metadata: dict[str, Any],
        queue_size: int = 256,
        *,
        transform_every: int = 10,
        base_positions: np.ndarray | None = None,
        backend: str = "process",
        chunk_size: int = 1 << 20,
    ) -> None:
        if transform_every < 1:
            raise ValueError(f"transform_every must be >= 1, got {transform_every}")
        if queue_size < 1:
            raise ValueError(f"queue_size must be >= 1, got {queue_size}")
        self.path = Path(path)
        self.robot = robot
        self.path.parent.mkdir(parents=True, exist_ok=True)
        run_metadata = {str(k): _as_text(v) for k, v in metadata.items()}
        run_metadata.setdefault("seed", _seed_from_suite(suite_text))
        run_metadata.update(
            {
                "robot": robot.name,
                "joints": ",".join(robot.joints),
                "git_commit": git_commit(),
                "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
                "format_version": FORMAT_VERSION,
                "transform_every": str(transform_every),
                "jailer_bench_version": package_versions()["jailer-bench"],
            }
        )
        spec = _WriterSpec(
            str(self.path),
            robot,
            suite_text,
            run_metadata,
            None if base_positions is None else np.asarray(base_positions, dtype=float),
            transform_every,
            chunk_size,
        )
        if backend == "process":
            self._backend: _ProcessBackend | _ThreadBackend = _ProcessBackend(spec, queue_size)
        elif backend == "thread":
            self._backend = _ThreadBackend(spec, queue_size)
        else:
            raise ValueError(f"backend must be 'process' or 'thread', got {backend!r}")
        self._encoder: StepEncoder | None = None
        self._closed = False
        self._finalizer = weakref.finalize(self, _close_backend, self._backend)

    def log(self, record: StepRecord) -> None:
        """Queue one step (the arrays are copied before this returns); blocks while the queue is full."""
        if self._closed:
            raise ValueError(f"{self.path}: log() on a closed RolloutLogger")
        self._backend.check()
        if self._encoder is None:
            self._check_derivable(record)
            self._encoder = StepEncoder(record)
        elif record.layout() != self._encoder.layout:
            raise ValueError(
                f"{self.path}: record layout {record.layout()} differs from the first record's "
                f"{self._encoder.layout}"
            )
        self._backend.put(self._encoder.encode(record))

    def _check_derivable(self, record: StepRecord) -> None:
        """The derived fields are left out of the file, so they must be what the reader computes
        (:mod:`bench.logging.derived`): link spheres (one per sphere of the robot) and d_i exactly
        when the record has obstacles."""
        spheres = len(self.robot.link_spheres)
        for name, width in (("link_spheres", 4), ("link_obstacle_vectors", 3)):
            value = getattr(record, name)
            expected = None if record.obstacles is None else (record.num_robots, spheres, width)
            if (None if value is None else np.shape(value)) != expected:
                raise ValueError(
                    f"{self.path}: StepRecord.{name} has shape {None if value is None else np.shape(value)}, "
                    f"but the reader computes it {'only with obstacles' if expected is None else expected} "
                    f"from the {self.robot.name}'s {spheres} link spheres"
                )

    def flush(self) -> None:
        """Return once every step logged so far is in the file as complete chunks."""
        if not self._closed:
            self._backend.flush()

    def close(self) -> None:
        """Write everything still queued, the indexes and the summary; raises if the writer failed."""
        if self._closed:
            return
        self._closed = True
        self._finalizer.detach()
        self._backend.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
