"""Replaying a logged run in rerun: the only module that talks to rerun.

:func:`replay` builds a recording from a run log (:mod:`bench.logging`): the arm's URDF meshes
animated from the logged joint angles, the goal and obstacle spheres, the end-effector point and
each rollout's trail, and time series of the error ‖goal − end_effector‖ and of every reward term.
Timelines: ``step`` (the global step index) and ``sim_time`` (simulated seconds).

Entity layout, per robot ``i``::

    robot_{i}                                  the robot's base, placed in the world
    robot_{i}/<root link>/<link>/.../<link>    one entity per link (joint transforms), following
        .../visual_{k}                         the URDF tree; meshes as Asset3D (glTF)
    robot_{i}/goal, robot_{i}/obstacles        Points3D, Ellipsoids3D
    robot_{i}/link_spheres                     Points3D (green), the spheres of the inputs d_i
    robot_{i}/link_obstacle_vectors            Arrows3D d_i = p_i − l_i from each link sphere's surface
    robot_{i}/contacts                         Points3D (yellow), robot-obstacle contact (evaluation)
    robot_{i}/end_effector, robot_{i}/trail    Points3D, LineStrips3D (one strip per rollout)
    robot_{i}/goal_frame, robot_{i}/hand_frame Arrows3D x, y, z (red, green, blue), pose goals only
    plots/robot_{i}/error                      Scalars (m)
    plots/robot_{i}/orientation_error          Scalars (degrees), pose goals only
    plots/robot_{i}/reward[/<term>]            Scalars

The Jaco's meshes are Collada, which rerun does not read: each is converted once with trimesh into
glTF binary in a cache folder (``$JAILER_BENCH_CACHE`` or ``~/.cache/jailer-bench``), keyed by a
hash of the source file.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

import numpy as np
import rerun as rr
from rerun.chunk import RrdReader

from bench.io import atomic_path
from bench.kinematics import ArmKinematics, UrdfVisual, grid_base_positions
from bench.logging.reader import EXIT_BAD_INPUT, LogFileError, read_log
from bench.logging.recorder import GOAL_RADIUS
from bench.logging.records import StepLog
from jailer.pose import orientation_error_deg, pose_points
from jailer.robots import Robot

APPLICATION_ID = "jailer-bench"
GOAL_COLOR = (230, 30, 30, 255)
OBSTACLE_COLOR = (128, 128, 128, 160)
END_EFFECTOR_COLOR = (30, 120, 230, 255)
TRAIL_COLOR = (30, 120, 230, 200)
LINK_SPHERE_COLOR = (40, 200, 60, 200)
VECTOR_COLOR = (250, 160, 20, 255)
CONTACT_COLOR = (255, 230, 0, 255)


def cache_dir() -> Path:
    """Where converted meshes are kept (outside the repository)."""
    base = (
        os.environ.get("JAILER_BENCH_CACHE")
        or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "jailer-bench"
    )
    return Path(base)


def resolve_mesh(robot: Robot, uri: str) -> Path:
    """The file behind a URDF mesh URI (``package://``, ``file://`` or relative to the URDF)."""
    if uri.startswith("package://"):
        return robot.search_path / uri[len("package://") :]
    if uri.startswith("file://"):
        return Path(uri[len("file://") :])
    path = Path(uri)
    return path if path.is_absolute() else robot.urdf_file.parent / path


def converted_mesh(source: Path) -> Path:
    """``source`` as glTF binary (.glb) in the mesh cache, converted with trimesh on first use."""
    digest = hashlib.sha256(source.read_bytes()).hexdigest()[:16]
    folder = cache_dir() / "meshes"
    target = folder / f"{source.stem}-{digest}.glb"
    if target.exists():
        return target
    import trimesh

    folder.mkdir(parents=True, exist_ok=True)
    scene = trimesh.load(str(source), force="scene")
    tmp = target.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_bytes(scene.export(file_type="glb"))
    tmp.replace(target)
    return target


def _entity_paths(kinematics: ArmKinematics, prefix: str) -> dict[str, str]:
    """Entity path of each link: the chain of links from the root."""
    parent = {j.child: j.parent for j in kinematics.joints}
    paths: dict[str, str] = {}

    def path(link: str) -> str:
        if link not in paths:
            paths[link] = f"{prefix}/{link}" if link not in parent else f"{path(parent[link])}/{link}"
        return paths[link]

    for link in kinematics.links:
        path(link)
    return paths


def _select(log: StepLog, robot_index: int, rollout: int | None) -> np.ndarray:
    if rollout is None:
        return np.arange(len(log))
    rows = np.flatnonzero(log.rollout[:, robot_index] == rollout)
    if len(rows) == 0:
        found = np.unique(log.rollout[:, robot_index])
        raise LogFileError(
            f"robot {robot_index} has no rollout {rollout} in this file "
            f"(rollouts {found.min()}..{found.max()})"
        )
    return rows


def _log_meshes(
    rec: rr.RecordingStream, robot: Robot, visuals: list[UrdfVisual], paths: dict[str, str]
) -> None:
    count: dict[str, int] = {}
    for visual in visuals:
        k = count.get(visual.link, 0)
        count[visual.link] = k + 1
        entity = f"{paths[visual.link]}/visual_{k}"
        mesh = converted_mesh(resolve_mesh(robot, visual.mesh))
        rec.log(
            entity,
            rr.Transform3D(
                translation=visual.xyz, quaternion=rr.Quaternion(xyzw=visual.quaternion), scale=visual.scale
            ),
            static=True,
        )
        rec.log(entity, rr.Asset3D(contents=mesh.read_bytes(), media_type="model/gltf-binary"), static=True)


def check_selection(
    log: StepLog, robot_index: int | None = None, rollout: int | None = None
) -> range | list[int]:
    """The robots of ``log`` that ``robot_index`` selects; raises :class:`LogFileError` when the file
    is empty, the robot is not in it, or a selected robot has no such ``rollout``."""
    if len(log) == 0:
        raise LogFileError("the file holds no step records")
    n_rob = log.q.shape[1]
    if robot_index is not None and not 0 <= robot_index < n_rob:
        raise LogFileError(f"robot {robot_index} is not in this file (robots 0..{n_rob - 1})")
    robots = range(n_rob) if robot_index is None else [robot_index]
    for i in robots:
        _select(log, i, rollout)
    return robots


def build_recording(
    log: StepLog,
    robot: Robot,
    rec: rr.RecordingStream,
    robot_index: int | None = None,
    rollout: int | None = None,
) -> None:
    """Log the selected robots and steps of ``log`` into ``rec``."""
    robots = check_selection(log, robot_index, rollout)
    n_rob = log.q.shape[1]
    bases = grid_base_positions(n_rob) if robot_index is None else np.zeros((n_rob, 3))
    kinematics = ArmKinematics(robot.urdf_file, robot.joints)
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for i in robots:
        rows = _select(log, i, rollout)
        prefix = f"robot_{i}"
        paths = _entity_paths(kinematics, prefix)
        rec.log(prefix, rr.Transform3D(translation=bases[i]), static=True)
        _log_meshes(rec, robot, kinematics.visuals, paths)
        times = [
            rr.TimeColumn("step", sequence=log.step[rows]),
            rr.TimeColumn("sim_time", duration=log.time_s[rows]),
        ]
        translations, rotations = kinematics.joint_transforms(log.q[rows, i])
        for k, joint in enumerate(kinematics.joints):
            entity = paths[joint.child]
            if joint.q_index < 0:
                rec.log(
                    entity,
                    rr.Transform3D(
                        translation=translations[0, k], quaternion=rr.Quaternion(xyzw=rotations[0, k])
                    ),
                    static=True,
                )
            else:
                rec.send_columns(
                    entity,
                    times,
                    rr.Transform3D.columns(translation=translations[:, k], quaternion=rotations[:, k]),
                )
        count = len(rows)
        rec.send_columns(
            f"{prefix}/goal",
            times,
            rr.Points3D.columns(
                positions=log.goal[rows, i],
                radii=np.full(count, GOAL_RADIUS),
                colors=np.tile(GOAL_COLOR, (count, 1)),
            ),
        )
        rec.send_columns(
            f"{prefix}/end_effector",
            times,
            rr.Points3D.columns(
                positions=log.end_effector[rows, i],
                radii=np.full(count, 0.01),
                colors=np.tile(END_EFFECTOR_COLOR, (count, 1)),
            ),
        )
        if log.obstacles is not None:
            obstacles = log.obstacles[rows, i]
            k = obstacles.shape[1]
            rec.send_columns(
                f"{prefix}/obstacles",
                times,
                rr.Ellipsoids3D.columns(
                    centers=obstacles[..., :3].reshape(-1, 3),
                    half_sizes=np.repeat(obstacles[..., 3].reshape(-1, 1), 3, axis=1),
                    colors=np.tile(OBSTACLE_COLOR, (count * k, 1)),
                ).partition(np.full(count, k)),
            )
        _log_obstacle_inputs(rec, log, rows, i, prefix, times)
        _log_pose_frames(rec, log, rows, i, prefix, times)
        _log_trails(rec, log, rows, i, prefix)
        error = np.linalg.norm(log.goal[rows, i] - log.end_effector[rows, i], axis=-1)
        rec.send_columns(f"plots/{prefix}/error", times, rr.Scalars.columns(scalars=error))
        rec.send_columns(f"plots/{prefix}/reward", times, rr.Scalars.columns(scalars=log.reward[rows, i]))
        for name, values in log.reward_terms.items():
            rec.send_columns(
                f"plots/{prefix}/reward/{name}", times, rr.Scalars.columns(scalars=values[rows, i])
            )


POSE_AXIS_LENGTH = 0.08
POSE_AXIS_COLORS = np.array([[230, 60, 60], [60, 200, 60], [60, 100, 230]], dtype=np.uint8)


def _log_pose_frames(rec: rr.RecordingStream, log: StepLog, rows: np.ndarray, i: int, prefix: str,
                     times: list) -> None:
    """For pose goals: the goal's and the hand's frames as three arrows each, and the orientation error."""
    if log.goal_orientation is None or log.end_effector_orientation is None:
        return
    count = len(rows)
    for name, position, orientation in (("goal_frame", log.goal, log.goal_orientation),
                                        ("hand_frame", log.end_effector, log.end_effector_orientation)):
        origin = position[rows, i]
        tips = pose_points(origin, orientation[rows, i], POSE_AXIS_LENGTH)
        rec.send_columns(
            f"{prefix}/{name}",
            times,
            rr.Arrows3D.columns(
                origins=np.repeat(origin, 3, axis=0), vectors=(tips - origin[:, None]).reshape(-1, 3),
                colors=np.tile(POSE_AXIS_COLORS, (count, 1)),
            ).partition(np.full(count, 3)),
        )
    # float64: the log's float32 quaternions would lose the small angles in arccos
    error = orientation_error_deg(log.goal_orientation[rows, i].astype(np.float64),
                                  log.end_effector_orientation[rows, i].astype(np.float64))
    rec.send_columns(f"plots/{prefix}/orientation_error", times, rr.Scalars.columns(scalars=error))


def _log_obstacle_inputs(rec: rr.RecordingStream, log: StepLog, rows: np.ndarray, i: int, prefix: str,
                         times: list) -> None:
    """Link spheres, the vectors d_i from their surfaces and contact points, where logged."""
    count = len(rows)
    if log.link_spheres is not None:
        spheres = log.link_spheres[rows, i]
        links = spheres.shape[1]
        rec.send_columns(
            f"{prefix}/link_spheres",
            times,
            rr.Points3D.columns(
                positions=spheres[..., :3].reshape(-1, 3), radii=spheres[..., 3].reshape(-1),
                colors=np.tile(LINK_SPHERE_COLOR, (count * links, 1)),
            ).partition(np.full(count, links)),
        )
        if log.link_obstacle_vectors is not None:
            d = log.link_obstacle_vectors[rows, i]
            length = np.linalg.norm(d, axis=-1, keepdims=True)
            surface = spheres[..., :3] + spheres[..., 3:] * np.where(length > 0, d / np.maximum(length, 1e-12), 0.0)
            rec.send_columns(
                f"{prefix}/link_obstacle_vectors",
                times,
                rr.Arrows3D.columns(
                    origins=surface.reshape(-1, 3), vectors=d.reshape(-1, 3),
                    colors=np.tile(VECTOR_COLOR, (count * links, 1)),
                ).partition(np.full(count, links)),
            )
    if log.contact_points is not None:
        points = log.contact_points[rows, i]
        touching = np.isfinite(points).all(axis=-1)
        rec.send_columns(
            f"{prefix}/contacts",
            times,
            rr.Points3D.columns(
                positions=points[touching], radii=np.full(int(touching.sum()), 0.015),
                colors=np.tile(CONTACT_COLOR, (int(touching.sum()), 1)),
            ).partition(touching.astype(int)),
        )


def _log_trails(rec: rr.RecordingStream, log: StepLog, rows: np.ndarray, i: int, prefix: str) -> None:
    """Each rollout's end-effector path, shown from the rollout's first step on."""
    rollouts = log.rollout[rows, i]
    starts = np.flatnonzero(np.r_[True, rollouts[1:] != rollouts[:-1]])
    ends = np.r_[starts[1:], len(rows)]
    for start, end in zip(starts, ends):
        rec.set_time("step", sequence=int(log.step[rows[start]]))
        rec.set_time("sim_time", duration=float(log.time_s[rows[start]]))
        rec.log(
            f"{prefix}/trail",
            rr.LineStrips3D([log.end_effector[rows[start:end], i]], radii=0.003, colors=[TRAIL_COLOR]),
        )
    rec.reset_time()


def replay(
    mcap_path: Path | str,
    robot: Robot | None = None,
    robot_index: int | None = None,
    rollout: int | None = None,
    save: Path | str | None = None,
) -> Path | None:
    """Build the rerun recording of a run log; spawn the viewer, or write ``save`` (.rrd) and return it.

    ``robot`` defaults to the one named in the file's metadata; ``robot_index`` None shows every
    robot of the world side by side (meshes for each: pick one robot for large worlds);
    ``rollout`` None shows every step, otherwise the steps of that per-robot rollout counter.
    The selection is checked before ``save`` is opened, and ``save`` is replaced only by a
    complete recording (written beside it, then renamed).
    """
    log, robot, _ = read_log(mcap_path, robot)
    check_selection(log, robot_index, rollout)
    rec = rr.RecordingStream(
        APPLICATION_ID, recording_id=f"{Path(mcap_path).stem}-robot{robot_index}-rollout{rollout}"
    )
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    if save is None:
        rec.spawn()
        build_recording(log, robot, rec, robot_index, rollout)
        rec.flush()
        rec.disconnect()
        return None
    save = Path(save)
    with atomic_path(save) as tmp:
        rec.save(tmp)
        build_recording(log, robot, rec, robot_index, rollout)
        rec.flush()
        rec.disconnect()
    return save


def rrd_entities(path: Path | str) -> dict[str, set[str]]:
    """Entity paths of a saved .rrd (read with rerun's own reader) and their component columns."""
    entities: dict[str, set[str]] = {}
    for chunk in RrdReader(path).stream():
        columns = entities.setdefault(chunk.entity_path, set())
        columns.update(chunk.to_record_batch().schema.names)
    return entities


def replay_command(
    path: str, robot_index: int | None = None, rollout: int | None = None, save: str | None = None
) -> int:
    """``python -m bench replay FILE [--robot I] [--rollout K] [--save OUT.rrd]``."""
    try:
        out = replay(path, robot_index=robot_index, rollout=rollout, save=save)
    except LogFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if out is not None:
        print(f"wrote {out}")
    return 0
