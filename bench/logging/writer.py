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

import json
import weakref
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Self

import numpy as np

from bench.logging.backends import LogWriterError, ProcessBackend, ThreadBackend, close_backend
from bench.logging.recorder import WriterSpec
from bench.logging.records import FORMAT_VERSION, StepEncoder, StepRecord
from bench.provenance import git_commit, package_versions
from jailer.robots import Robot

__all__ = ["LogWriterError", "RolloutLogger"]


def _seed_from_suite(suite_text: str) -> str:
    import yaml

    try:
        data = yaml.safe_load(suite_text)
    except yaml.YAMLError:
        return "unknown"
    return str(data.get("seed", "unknown")) if isinstance(data, dict) else "unknown"


def _as_text(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value, default=str)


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
        spec = WriterSpec(
            str(self.path),
            robot,
            suite_text,
            run_metadata,
            None if base_positions is None else np.asarray(base_positions, dtype=float),
            transform_every,
            chunk_size,
        )
        if backend == "process":
            self._backend: ProcessBackend | ThreadBackend = ProcessBackend(spec, queue_size)
        elif backend == "thread":
            self._backend = ThreadBackend(spec, queue_size)
        else:
            raise ValueError(f"backend must be 'process' or 'thread', got {backend!r}")
        self._encoder: StepEncoder | None = None
        self._closed = False
        self._finalizer = weakref.finalize(self, close_backend, self._backend)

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
