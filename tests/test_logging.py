"""Dataset logging to MCAP, reading back, crash safety, Parquet export, rerun replay and rendering."""

from __future__ import annotations

import copy
import os
import signal
import subprocess
import sys
import textwrap
import time
import types
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

from bench.kinematics import ArmKinematics
from bench.logging import LogFileError, RolloutLogger, StepRecord, export_parquet, inspect, read_steps, scan
from bench.logging import records as records_module
from bench.logging.derived import DerivedFields
from bench.logging.reader import inspect_command
from bench.logging.records import (
    STEP_SCHEMA_NAME,
    StepDecoder,
    StepLog,
    decode_step,
    encode_step,
    step_schema,
)
from jailer.obstacles import with_radii
from jailer.pose import rotation_matrix
from jailer.records import ARRAY_FIELDS, AXES, STEP_FIELD, STEP_FIELDS

ROBOTS, STEPS, ROLLOUT_STEPS, TRANSFORM_EVERY = 3, 40, 10, 2
ARRAYS = tuple(f.name for f in ARRAY_FIELDS)
LINK_SPHERES = 6
DERIVED = ["end_effector", "reward", "link_obstacle_vectors", "link_spheres"]

def bullet_records(robot, robots: int = ROBOTS, steps: int = STEPS, seed: int = 0) -> list[StepRecord]:
    """Steps of real pybullet arms under random joint-velocity commands, with goals, rollouts,
    flags, reward terms, (synthetic) obstacles, the link spheres and their link-obstacle vectors,
    (synthetic) contact points (NaN without contact) and goal and hand orientations: every field
    of the step table."""
    from jailer.sim import BulletWorld

    world = BulletWorld(robot, robots, link_spheres=True)
    rng = np.random.default_rng(seed)
    limits = np.asarray(robot.velocity_limits)
    goal = rng.uniform([0.3, -0.2, 0.1], [0.6, 0.2, 0.5], (robots, 3))
    obstacles = np.concatenate(
        [rng.uniform(-0.5, 0.5, (robots, 2, 3)), np.full((robots, 2, 1), 0.05)], axis=-1
    )
    goal_orientation = unit_quaternions(rng, robots)
    rollout = np.zeros(robots, dtype=int)
    records = []
    for s in range(steps):
        q_dot_desired = rng.uniform(-1, 1, (robots, robot.num_joints)) * limits
        state = world.step(q_dot_desired)
        error = np.linalg.norm(goal - state.end_effector, axis=-1)
        done = np.full(robots, (s + 1) % ROLLOUT_STEPS == 0)
        reset = done & (np.arange(robots) == 0) & (s < steps // 2)
        records.append(
            StepRecord(
                step=1000 + s,
                time_s=10.0 + s * world.dt,
                region=1 + s // 20,
                q=state.q,
                q_dot=state.q_dot,
                q_dot_desired=q_dot_desired,
                end_effector=state.end_effector,
                goal=goal.copy(),
                reward=np.exp(-20 * error**2) - 0.2 * error,
                reward_terms={"tracking": np.exp(-20 * error**2), "distance": -0.2 * error},
                done=done,
                reset=reset,
                time_out=done & ~reset,
                rollout=rollout.copy(),
                obstacles=obstacles.copy(),
                link_obstacle_vectors=hand_vectors(state.link_spheres, world.sphere_radii, obstacles),
                link_spheres=with_radii(state.link_spheres, world.sphere_radii),
                contact_points=np.where(rng.random((robots, 1)) < 0.5, np.nan, rng.normal(size=(robots, 3))),
                goal_orientation=goal_orientation.copy(),
                end_effector_orientation=unit_quaternions(rng, robots),
            )
        )
        rollout = rollout + done
        if done.any():
            goal[done] = rng.uniform([0.3, -0.2, 0.1], [0.6, 0.2, 0.5], (int(done.sum()), 3))
            goal_orientation[done] = unit_quaternions(rng, int(done.sum()))
            obstacles[done, :, :3] += 0.1
        if reset.any():
            world.reset(np.flatnonzero(reset), np.tile(robot.home, (int(reset.sum()), 1)))
    world.close()
    return records


def hand_vectors(centres: np.ndarray, radii: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
    """d_i (eq. 3) by hand: from each link sphere's surface to the nearest obstacle's surface,
    along the line of centres (obstacle slots of radius 0 are empty)."""
    out = np.zeros_like(centres)
    for i, j in np.ndindex(centres.shape[:2]):
        gaps = [(np.linalg.norm(o[:3] - centres[i, j]) - radii[j] - o[3], o[:3]) for o in obstacles[i] if o[3] > 0]
        if gaps:
            gap, centre = min(gaps, key=lambda g: g[0])
            out[i, j] = gap * (centre - centres[i, j]) / np.linalg.norm(centre - centres[i, j])
    return out


def unit_quaternions(rng: np.random.Generator, count: int) -> np.ndarray:
    q = rng.normal(size=(count, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def log_and_scribble(logger: RolloutLogger, records: list[StepRecord]) -> list[StepRecord]:
    """Log each record, then overwrite its arrays the way a simulation reuses buffers; returns the
    untouched originals."""
    originals = copy.deepcopy(records)
    for record in records:
        logger.log(record)
        for name in ARRAYS:
            value = getattr(record, name)
            if value is not None:
                value[...] = 0
        for values in record.reward_terms.values():
            values[...] = np.nan
    return originals


@pytest.fixture(scope="module")
def logged_run(tmp_path_factory, jaco):
    path = tmp_path_factory.mktemp("logs") / "train.mcap"
    suite_text = (ROOT / "suites" / "smoke.yaml").read_text()
    records = bullet_records(jaco)
    with RolloutLogger(
        path,
        jaco,
        suite_text,
        {"phase": "train", "iteration": 3},
        transform_every=TRANSFORM_EVERY,
        chunk_size=4096,
    ) as logger:
        originals = log_and_scribble(logger, records)
    return path, originals, suite_text


def on_wire(values, kind: str = "float") -> np.ndarray:
    """``values`` as the log stores them: float32 for the table's ``float`` fields (and reward terms)."""
    return np.asarray(values, dtype=np.float32) if kind in ("float", "RewardTerm") else np.asarray(values)


DERIVED_TOLERANCE_M = 1e-6
"""How close the reader's forward kinematics comes to pybullet's link frames (measured: 2.4e-7 m)."""


def assert_same_steps(log, records: list[StepRecord]) -> None:
    """Every field of the step table, read back exactly as stored (float32 where the table says
    ``float``; NaN where NaN was written); the derived fields, which the file leaves out, as the
    simulator gave them to within float32 rounding of the logged angles and terms."""
    assert len(log) == len(records)
    for f in STEP_FIELDS:
        values = getattr(log, f.name)
        if f.name == "reward_terms":
            assert list(values) == list(records[0].reward_terms)
            for term, stacked in values.items():
                expected = on_wire(np.stack([r.reward_terms[term] for r in records]))
                assert stacked.dtype == np.float32 and np.array_equal(stacked, expected), term
        elif getattr(records[0], f.name) is None:
            assert values is None, f.name
        else:
            expected = on_wire(np.stack([getattr(r, f.name) for r in records]), f.kind)
            assert values.dtype == expected.dtype or f.kind != "float", f.name
            if f.derived:
                np.testing.assert_allclose(values, expected, rtol=1e-6, atol=DERIVED_TOLERANCE_M, err_msg=f.name)
            else:
                np.testing.assert_array_equal(values, expected, err_msg=f.name)


def protobuf_class(schema):
    """protobuf's own message class for an MCAP schema (a FileDescriptorSet)."""
    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def test_round_trip_of_bullet_steps_is_exact(logged_run):
    path, records, _ = logged_run
    assert {f.name for f in STEP_FIELDS} == set(records[0].__dataclass_fields__)
    assert [f.name for f in STEP_FIELDS if getattr(records[0], f.name) is None] == []
    assert_same_steps(read_steps(path), records)


def test_every_field_of_the_table_is_in_the_schema_and_the_message(jaco):
    """protobuf's own parser finds every field of the step table (and every size) in a message of
    the hand encoder, with the values of the record, but for the derived fields, which it leaves
    out; the hand decoder reads back the same, and the reader computes the derived fields."""
    (record,) = bullet_records(jaco, steps=1)
    schema = types.SimpleNamespace(name=STEP_SCHEMA_NAME, data=step_schema())
    message = protobuf_class(schema).FromString(encode_step(record))
    sizes = {"num_robots": ROBOTS, "num_joints": jaco.num_joints, "num_obstacles": 2}
    assert {d.name: d.number for d in message.DESCRIPTOR.fields} == {
        **{f.name: f.number for f in STEP_FIELDS}, **{a.name: a.number for a in AXES}}
    assert [f.name for f in STEP_FIELDS if f.derived] == DERIVED
    assert {d.name for d, _ in message.ListFields()} == {*(f.name for f in STEP_FIELDS if not f.derived), *sizes}
    assert {name: getattr(message, name) for name in sizes} == sizes
    for f in STEP_FIELDS:
        value = getattr(record, f.name)
        if f.name == "reward_terms":
            assert {t.name: list(t.values) for t in message.reward_terms} == {
                k: list(on_wire(v)) for k, v in value.items()}
        elif not f.derived:
            np.testing.assert_array_equal(np.reshape(getattr(message, f.name), np.shape(value)),
                                          on_wire(value, f.kind), err_msg=f.name)
    decoded = decode_step(encode_step(record))
    assert all(getattr(decoded, name) is None for name in DERIVED)
    assert_same_steps(StepLog.stack(DerivedFields(jaco).complete([decoded])), [record])


@pytest.mark.parametrize("robot_name", ["jaco", "baxter", "gen3"])
def test_derived_fields_read_back_as_the_environment_computed_them(tmp_path, robot_name):
    """The file leaves out the end effector, the link spheres, d_i and r; read back, they are the
    training environment's own (pybullet's link frames, eq. 3, eq. 2's sum) to within float32."""
    from jailer.env import EnvConfig, ReachingEnv, RewardConfig
    from jailer.obstacles import ObstacleConfig
    from jailer.robots import get_robot
    from jailer.workspaces import PartialTorus

    robot = get_robot(robot_name)
    region = PartialTorus(major_radius=0.45, minor_radius=0.15, angle_deg=90, center=(0, 0, 0.2755))
    workspace = PartialTorus(major_radius=0.45, minor_radius=0.30, angle_deg=180, center=(0, 0, 0.2755))
    env = ReachingEnv(robot, EnvConfig(num_robots=3, workers=0, rollout_s=0.2),
                      RewardConfig(precision_weight=1.0, distance_weight=0.2, joint_limit_weight=0.2), region, seed=5,
                      obstacles=ObstacleConfig(count_min=1, count_max=3), obstacle_region=workspace)
    path = tmp_path / f"{robot_name}.mcap"
    transitions = []
    rng = np.random.default_rng(1)
    with RolloutLogger(path, robot, "", {}) as logger:
        env.add_listener(lambda t: (transitions.append(copy.deepcopy(t)),
                                    logger.log(StepRecord.from_transition(t, 0.01 * t.step, 1))))
        for _ in range(45):
            env.step_arrays(1.3 * rng.normal(size=(3, robot.num_joints)))
    env.close()
    log = read_steps(path)
    assert len(log) == 45 and log.link_spheres.shape == (45, 3, len(robot.link_spheres), 4)
    assert len({tuple(t.rollout) for t in transitions}) > 1  # rollouts ended and obstacles moved
    for name in DERIVED:
        expected = np.stack([getattr(t, name) for t in transitions])
        assert np.abs(expected).max() > 0.01, name
        np.testing.assert_allclose(getattr(log, name), expected, rtol=1e-6, atol=DERIVED_TOLERANCE_M, err_msg=name)


def test_records_whose_derived_fields_the_reader_would_not_compute_are_refused(tmp_path, jaco):
    (record,) = bullet_records(jaco, steps=1)
    wrong = {
        "no link spheres with obstacles": {"link_spheres": None},
        "other link spheres": {"link_spheres": record.link_spheres[:, :4]},
        "link spheres without obstacles": {"obstacles": None},
    }
    for case, change in wrong.items():
        logger = RolloutLogger(tmp_path / "refused.mcap", jaco, "", {}, backend="thread")
        with pytest.raises(ValueError, match="the reader computes it"):
            logger.log(StepRecord(**{**record.__dict__, **change}))
        logger.close()
        assert not read_steps(tmp_path / "refused.mcap").step.size, case


def test_the_schema_listing_in_the_docstring_follows_the_table():
    for number, name in sorted([*((f.number, f.name) for f in STEP_FIELDS), *((a.number, a.name) for a in AXES)]):
        assert f" {name} = {number};" in records_module.__doc__, name


CARRIED = ["goal", "rollout", "obstacles", "goal_orientation"]


def test_per_rollout_constants_are_written_once_per_change_and_carried_forward(logged_run):
    """Carried fields (goal, rollout counter, obstacles, goal orientation) are in the first message
    and where some robot's changed (a rollout ended, a reset included); the stacked log has them on
    every step (test_round_trip_of_bullet_steps_is_exact), a single message without them decodes
    to None, and a fresh encoder writes them again."""
    path, records, _ = logged_run
    assert [f.name for f in STEP_FIELDS if f.carried] == CARRIED
    messages = []
    scan(path, lambda channel, message: messages.append(message.data) if channel.topic == "/rl/step" else None)
    changed = [k for k in range(len(records)) if k == 0 or not all(
        np.array_equal(getattr(records[k], name), getattr(records[k - 1], name)) for name in CARRIED)]
    assert 1 < len(changed) < len(records) // 2
    decoder = StepDecoder()
    decoded = [decoder.decode(data) for data in messages]
    for name in CARRIED:
        written = [k for k, data in enumerate(messages) if getattr(decode_step(data), name) is not None]
        assert written == changed, name
        assert all(np.array_equal(getattr(d, name), on_wire(getattr(r, name), STEP_FIELD[name].kind))
                   for d, r in zip(decoded, records, strict=True)), name
        assert getattr(StepDecoder().decode(messages[1]), name) is None  # never invented before the first write
    assert len(encode_step(records[1])) > len(messages[1])


def test_carried_fields_follow_robots_whose_rollouts_end_at_different_steps(tmp_path, jaco):
    """Rollouts that end at different steps per robot, resets among them, and a killed caller:
    every step of every robot reads back its own goal, rollout counter and obstacles."""
    records = bullet_records(jaco, robots=3, steps=30, seed=2)
    rng = np.random.default_rng(5)
    goal, rollout = records[0].goal.copy(), np.zeros(3, dtype=np.int64)
    obstacles = records[0].obstacles.copy()
    staggered = []
    for s, record in enumerate(records):
        done = rng.random(3) < 0.2
        reset = done & (rng.random(3) < 0.5)
        vectors = hand_vectors(record.link_spheres[..., :3], record.link_spheres[0, :, 3], obstacles)
        staggered.append(StepRecord(**{**record.__dict__, "goal": goal.copy(), "rollout": rollout.copy(),
                                       "obstacles": obstacles.copy(), "link_obstacle_vectors": vectors,
                                       "done": done, "reset": reset, "time_out": done & ~reset}))
        rollout = rollout + done
        goal[done] = rng.uniform(0.2, 0.5, (int(done.sum()), 3))
        obstacles[done, :, 3] = rng.uniform(0.02, 0.08, (int(done.sum()), obstacles.shape[1]))
    path = tmp_path / "staggered.mcap"
    with RolloutLogger(path, jaco, "", {}, chunk_size=4096) as logger:
        originals = log_and_scribble(logger, staggered)
    assert len({tuple(r.rollout) for r in originals}) > 5
    assert_same_steps(read_steps(path), originals)
    frame = pd.read_parquet(export_parquet(path, tmp_path / "staggered.parquet"))
    assert np.array_equal(frame["rollout"].to_numpy().reshape(30, 3), np.stack([r.rollout for r in originals]))
    assert np.array_equal(frame["goal_x"].to_numpy().reshape(30, 3), on_wire(np.stack([r.goal[:, 0] for r in originals])))


def test_link_poses_of_chosen_links_walk_only_their_chains():
    """The reader's forward kinematics for the end effector and the link spheres: the same poses
    as the whole tree's, without the links off those chains (Baxter's other arm and head)."""
    from jailer.robots import get_robot

    robot = get_robot("baxter")
    kinematics = ArmKinematics(robot.urdf_file, robot.joints)
    q = np.random.default_rng(0).uniform(-1, 1, (5, robot.num_joints))
    wanted = [robot.end_effector_link, *(s.link for s in robot.link_spheres)]
    chosen, everything = kinematics.link_poses(q, wanted), kinematics.link_poses(q)
    assert set(wanted) <= set(chosen) and len(chosen) < len(everything) // 2
    for link, (position, rotation) in chosen.items():
        assert np.array_equal(position, everything[link][0]) and np.array_equal(rotation, everything[link][1]), link


def test_messages_parse_with_their_schemas_and_transforms_place_the_end_effector(logged_run, jaco):
    """What Foxglove or rerun sees: protobuf's parser reads every channel, and chaining the
    logged frame transforms puts each end effector where pybullet had it."""
    path, records, _ = logged_run
    messages = []
    contents = scan(path, lambda channel, message: messages.append((channel.topic, message.data)))
    classes = {c.topic: protobuf_class(contents.schemas[c.schema_id]) for c in contents.channels.values()}
    steps = [classes["/rl/step"].FromString(data) for topic, data in messages if topic == "/rl/step"]
    assert [m.step for m in steps] == [r.step for r in records]
    assert np.array_equal(np.reshape(steps[5].q, (ROBOTS, -1)), on_wire(records[5].q))
    assert list(steps[9].done) == list(records[9].done)
    assert [t.name for t in steps[0].reward_terms] == ["tracking", "distance"]

    static = [classes["/tf_static"].FromString(d) for t, d in messages if t == "/tf_static"]
    moving = [classes["/tf"].FromString(d) for t, d in messages if t == "/tf"]
    assert len(static) == 1 and len(moving) == STEPS // TRANSFORM_EVERY
    kinematics = ArmKinematics(jaco.urdf_file, jaco.joints)
    for k, message in enumerate(moving[:3]):
        record = records[k * TRANSFORM_EVERY]
        assert message.transforms[0].timestamp.seconds == int(record.time_s)
        edges = {t.child_frame_id: t for t in list(static[0].transforms) + list(message.transforms)}
        for i in range(ROBOTS):
            frame, position = f"robot_{i}/{jaco.end_effector_link}", np.zeros(3)
            while frame != f"robot_{i}/{kinematics.root_link}":
                t = edges[frame]
                q = np.array([t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w])
                position = rotation_matrix(q) @ position + [t.translation.x, t.translation.y, t.translation.z]
                frame = t.parent_frame_id
            assert np.allclose(position, record.end_effector[i], atol=1e-6)
    rotations = np.array([[t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w] for m in moving for t in m.transforms])
    assert np.allclose(np.linalg.norm(rotations, axis=1), 1, atol=1e-6)
    tiny = (rotations != 0) & (np.abs(rotations) < 2.0**-24)  # URDF zeros left at 1e-13 by rounding: written as 0
    assert (rotations == 0).any() and not tiny.any()

    scene = [classes["/scene"].FromString(d) for t, d in messages if t == "/scene"]
    first = {e.id: e for e in scene[0].entities}
    goal = first["robot_1/goal"].spheres[0].pose.position
    assert np.allclose([goal.x, goal.y, goal.z], records[0].goal[1])
    assert len(first["robot_2/obstacles"].spheres) == 2


def test_metadata_holds_suite_text_seed_versions_commit_and_urdf(logged_run, jaco):
    path, _, suite_text = logged_run
    contents = scan(path)
    assert contents.metadata["jailer_bench.suite"]["yaml"] == suite_text
    run = contents.metadata["jailer_bench.run"]
    assert (
        run["seed"] == "7" and run["robot"] == "jaco" and run["phase"] == "train" and run["iteration"] == "3"
    )
    assert run["git_commit"]
    versions = contents.metadata["jailer_bench.versions"]
    for package in ("torch", "rsl-rl-lib", "pybullet", "mcap", "numpy"):
        assert versions[package] not in ("", "missing"), package
    (urdf,) = contents.attachments
    assert urdf.name == jaco.urdf_file.name and urdf.data == jaco.urdf_file.read_bytes()


def test_inspect_summarises_a_complete_file(logged_run):
    path, records, _ = logged_run
    info = inspect(path)
    assert info["status"] == "complete" and not info["truncated"]
    assert (info["robots"], info["joints"], info["steps"]) == (ROBOTS, 6, STEPS)
    assert info["step_range"] == [1000, 1000 + STEPS - 1]
    assert info["rollouts"] == ROBOTS * STEPS // ROLLOUT_STEPS
    assert info["resets"] == sum(int(r.reset.sum()) for r in records)
    assert info["channels"]["/rl/step"] == {
        "schema": "jailer_bench.StepRecord",
        "encoding": "protobuf",
        "messages": STEPS,
    }
    assert info["channels"]["/tf"]["messages"] == STEPS // TRANSFORM_EVERY
    assert info["time_range_s"] == pytest.approx([records[0].time_s, records[-1].time_s])
    assert info["regions"] == [1, 2]


def test_parquet_export_has_a_row_per_robot_step(logged_run, tmp_path):
    path, records, _ = logged_run
    frame = pd.read_parquet(export_parquet(path, tmp_path / "steps.parquet"))
    assert len(frame) == ROBOTS * STEPS
    row = frame[(frame.step == records[7].step) & (frame.robot == 2)].iloc[0]
    assert row.q_3 == on_wire(records[7].q[2, 3])
    assert row["reward/tracking"] == on_wire(records[7].reward_terms["tracking"][2])
    assert row.error == pytest.approx(np.linalg.norm(records[7].goal[2] - records[7].end_effector[2]), rel=1e-5)
    assert {
        "goal_x",
        "end_effector_z",
        "obstacle_1_radius",
        "link_obstacle_vector_5_z",
        f"link_sphere_{LINK_SPHERES - 1}_radius",
        "contact_point_y",
        "goal_orientation_w",
        "end_effector_orientation_x",
        "orientation_error_deg",
        "rollout",
        "done",
    } <= set(frame.columns)
    # Derived by the reader's kinematics: equal to float32 rounding (README, "Logging").
    assert row.link_sphere_3_x == pytest.approx(float(records[7].link_spheres[2, 3, 0]), abs=1e-6)
    assert np.array_equal(row[["contact_point_x", "contact_point_y", "contact_point_z"]].to_numpy(float),
                          on_wire(records[7].contact_points[2]), equal_nan=True)


WRITER_SCRIPT = textwrap.dedent("""
    import sys, time
    import numpy as np
    from bench.logging import RolloutLogger, StepRecord
    from jailer.robots import get_robot

    N = 4
    with RolloutLogger(sys.argv[1], get_robot("jaco"), "seed: 1\\n", {}, chunk_size=8192, transform_every=1) as log:
        for s in range(100_000):
            q = s + 0.1 * np.arange(N)[:, None] + 0.01 * np.arange(6)
            zeros = np.zeros(N, bool)
            rollout = (s + 3 * np.arange(N)) // 10  # the robots' rollouts end at different steps
            done = (s + 1 + 3 * np.arange(N)) % 10 == 0
            log.log(StepRecord(step=s, time_s=0.01 * s, region=1, q=q, q_dot=q, q_dot_desired=q, end_effector=q[:, :3],
                               goal=rollout[:, None] + 0.5 * np.arange(3), reward=q[:, 0],
                               reward_terms={"tracking": q[:, 1]}, done=done, reset=zeros, time_out=done,
                               rollout=rollout))
            if s == 200:
                print("logging", flush=True)
            time.sleep(0.001)
""")


def start_writer_script(tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    script, path = tmp_path / "writer.py", tmp_path / "killed.mcap"
    script.write_text(WRITER_SCRIPT)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    process = subprocess.Popen(
        [sys.executable, str(script), str(path)],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
        start_new_session=True,
    )
    assert process.stdout.readline().strip() == "logging"
    time.sleep(0.3)
    return process, path


def assert_prefix_of_script_steps(path: Path) -> int:
    log = read_steps(path)
    steps = len(log)
    assert steps > 0
    assert np.array_equal(log.step, np.arange(steps))
    expected = np.arange(steps)[:, None, None] + 0.1 * np.arange(4)[:, None] + 0.01 * np.arange(6)
    assert np.array_equal(log.q, on_wire(expected))
    rollout = (np.arange(steps)[:, None] + 3 * np.arange(4)) // 10  # carried: written where it changed
    assert np.array_equal(log.rollout, rollout)
    assert np.array_equal(log.goal, on_wire(rollout[..., None] + 0.5 * np.arange(3)))
    assert np.array_equal(log.done, (np.arange(steps)[:, None] + 1 + 3 * np.arange(4)) % 10 == 0)
    return steps


def test_sigkill_of_the_whole_run_leaves_a_truncated_prefix(tmp_path):
    """Caller and writer killed together (as in a crash): the file opens up to its last complete
    chunk, is reported truncated, and holds the first steps logged."""
    process, path = start_writer_script(tmp_path)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    info = inspect(path)
    assert info["truncated"] and info["status"].startswith("truncated")
    assert info["metadata"] == ["jailer_bench.run", "jailer_bench.suite", "jailer_bench.versions"]
    assert info["steps"] == assert_prefix_of_script_steps(path) > 50


def test_sigkill_of_the_caller_alone_still_finishes_the_file(tmp_path):
    """The writer process notices its caller is gone and writes the summary."""
    process, path = start_writer_script(tmp_path)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    deadline = time.monotonic() + 10
    while inspect(path)["truncated"] and time.monotonic() < deadline:
        time.sleep(0.1)
    info = inspect(path)
    assert info["status"] == "complete"
    assert info["steps"] == assert_prefix_of_script_steps(path) > 200


def test_cut_files_and_foreign_files_are_reported_clearly(logged_run, tmp_path, capsys):
    path, records, _ = logged_run
    data = path.read_bytes()
    with path.open("rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    steps_start = min(c.chunk_start_offset for c in chunks)  # the metadata and the URDF come first
    steps_end = max(c.chunk_start_offset + c.chunk_length for c in chunks)  # the summary follows
    for fraction in (0.5, 0.9):
        cut = tmp_path / f"cut{fraction}.mcap"
        cut.write_bytes(data[: int(steps_start + (steps_end - steps_start) * fraction)])
        info = inspect(cut)
        assert info["truncated"] and info["status"].startswith("truncated")
        log = read_steps(cut)
        assert 0 < len(log) < STEPS
        assert_same_steps(log, records[: len(log)])
    for name, content in (("notes.mcap", b"just some text, not a log\n" * 10), ("empty.mcap", b"")):
        foreign = tmp_path / name
        foreign.write_bytes(content)
        with pytest.raises(LogFileError, match="not an MCAP file"):
            inspect(foreign)
    assert inspect_command(str(tmp_path / "notes.mcap")) == 2
    assert "not an MCAP file" in capsys.readouterr().err
    with pytest.raises(LogFileError, match="no such file"):
        inspect(tmp_path / "missing.mcap")


def test_thread_backend_layout_checks_and_encoding(tmp_path, jaco):
    records = bullet_records(jaco, robots=2, steps=6, seed=1)
    record = records[0]
    assert_same_steps(StepLog.stack(DerivedFields(jaco).complete([decode_step(encode_step(r)) for r in records])),
                      records)
    path = tmp_path / "thread.mcap"
    logger = RolloutLogger(path, jaco, "seed: 3\n", {}, backend="thread")
    originals = log_and_scribble(logger, records)
    with pytest.raises(ValueError, match="layout"):
        logger.log(StepRecord(**{**record.__dict__, "reward_terms": {"other": record.reward}}))
    logger.close()
    with pytest.raises(ValueError, match="closed"):
        logger.log(record)
    assert_same_steps(read_steps(path), originals)
    with RolloutLogger(tmp_path / "bad.mcap", jaco, "", {}, backend="thread") as bad, \
            pytest.raises(ValueError, match="q_dot must have shape"):
        bad.log(StepRecord(**{**record.__dict__, "q_dot": record.q_dot[:1]}))


def test_replay_writes_an_rrd_with_meshes_goal_trail_and_plots(logged_run, tmp_path, monkeypatch, jaco):
    from bench.replay import replay, rrd_entities

    monkeypatch.setenv("JAILER_BENCH_CACHE", str(tmp_path / "cache"))
    path, _, _ = logged_run
    out = replay(path, robot_index=1, save=tmp_path / "replay.rrd")
    entities = rrd_entities(out)
    meshes = [e for e, columns in entities.items() if "Asset3D:blob" in columns]
    assert len(meshes) >= 10 and all(e.startswith("/robot_1/base/") for e in meshes)
    assert "Points3D:positions" in entities["/robot_1/goal"]
    assert "LineStrips3D:strips" in entities["/robot_1/trail"]
    assert "Ellipsoids3D:centers" in entities["/robot_1/obstacles"]
    for plot in ("/plots/robot_1/error", "/plots/robot_1/reward", "/plots/robot_1/reward/tracking"):
        assert "Scalars:scalars" in entities[plot], plot
    moving = [
        e for e, columns in entities.items() if "Transform3D:quaternion" in columns and "step" in columns
    ]
    assert len(moving) == 6
    assert not any(e.startswith("/robot_0") for e in entities)
    distinct_meshes = {v.mesh for v in ArmKinematics(jaco.urdf_file, jaco.joints).visuals}
    assert len(list((tmp_path / "cache" / "meshes").glob("*.glb"))) == len(distinct_meshes)


def test_render_shows_the_red_goal_and_writes_a_gif(logged_run, tmp_path, jaco):
    from PIL import Image

    from bench.render import render_rollout
    from jailer.sim.render import render_frames

    (frame,) = render_frames(
        jaco, np.asarray([jaco.home]), np.array([0.45, 0.15, 0.45]), width=240, height=180
    )
    assert frame.shape == (180, 240, 3) and frame.dtype == np.uint8
    red = (frame[..., 0] > 180) & (frame[..., 1] < 80) & (frame[..., 2] < 80)
    assert red.sum() > 5
    assert (frame.std(axis=-1) > 0).any() and (frame < 200).any()

    path, _, _ = logged_run
    gif = render_rollout(path, 2, 1, tmp_path / "rollout.gif", width=120, height=90)
    with Image.open(gif) as image:
        assert image.n_frames >= 2 and image.size == (120, 90)


def test_rerun_decodes_the_mcap_frame_transforms_and_step_records(logged_run):
    """``rerun file.mcap`` sees the arm's frames (foxglove.FrameTransforms → Transform3D)."""
    from rerun.chunk import McapReader

    path, _, _ = logged_run
    columns: dict[str, set[str]] = {}
    for chunk in McapReader(path, timeline_type="duration_ns").stream():
        columns.setdefault(chunk.entity_path, set()).update(chunk.to_record_batch().schema.names)
    for topic in ("/tf", "/tf_static"):
        assert {"Transform3D:child_frame", "Transform3D:parent_frame", "Transform3D:quaternion"} <= columns[topic]
    assert "jailer_bench.StepRecord:message" in columns["/rl/step"]


def test_replay_checks_its_selection_before_touching_the_output(logged_run, tmp_path, capsys, monkeypatch):
    """``replay FILE --robot 99 --save good.rrd`` must not turn a good recording into junk."""
    from bench.cli import main

    monkeypatch.setenv("JAILER_BENCH_CACHE", str(tmp_path / "cache"))
    path, _, _ = logged_run
    good = tmp_path / "good.rrd"
    good.write_bytes(b"a good recording")
    for argv in (["--robot", "99"], ["--robot", "1", "--rollout", "999"], ["--rollout", "999"]):
        assert main(["replay", str(path), *argv, "--save", str(good)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and len(err.strip().splitlines()) == 1
        assert good.read_bytes() == b"a good recording"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["good.rrd"]


def test_render_and_replay_replace_their_output_only_when_complete(logged_run, tmp_path, monkeypatch):
    from bench import replay as replay_module
    from bench.render import render_rollout

    monkeypatch.setenv("JAILER_BENCH_CACHE", str(tmp_path / "cache"))
    path, _, _ = logged_run
    good = tmp_path / "good.rrd"
    good.write_bytes(b"a good recording")

    def failing(*args, **kwargs):
        raise RuntimeError("crashed half-way")

    monkeypatch.setattr(replay_module, "_log_trails", failing)
    with pytest.raises(RuntimeError):
        replay_module.replay(path, robot_index=0, save=good)
    assert good.read_bytes() == b"a good recording"
    picture = tmp_path / "last.png"
    picture.write_bytes(b"old picture")
    monkeypatch.setattr("bench.render.render_frames", failing)
    with pytest.raises(RuntimeError):
        render_rollout(path, 0, None, picture)
    assert picture.read_bytes() == b"old picture"
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "cache") == ["good.rrd", "last.png"]


def test_export_of_an_empty_or_truncated_log_says_so(logged_run, tmp_path, capsys, jaco):
    """No step: exit 2 and no file. Truncated: the complete steps are written, a warning, exit 1."""
    from bench.cli import main

    empty = tmp_path / "empty.mcap"
    RolloutLogger(empty, jaco, "", {}).close()
    out = tmp_path / "empty.parquet"
    assert main(["logs", "export", str(empty), "--parquet", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds no complete step record; nothing exported" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
    path, _, _ = logged_run
    data = path.read_bytes()
    header_only = tmp_path / "header.mcap"
    header_only.write_bytes(data[:200])
    assert main(["logs", "export", str(header_only), "--parquet", str(out)]) == 2
    assert "and it is truncated" in capsys.readouterr().err and not out.exists()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    assert main(["logs", "export", str(cut), "--parquet", str(out)]) == 1
    err = capsys.readouterr().err
    steps = len(read_steps(cut))
    assert err.startswith(f"warning: {cut} is truncated") and f"wrote only its {steps} complete steps" in err
    assert len(pd.read_parquet(out)) == steps * ROBOTS
    assert main(["logs", "export", str(path), "--parquet", str(out)]) == 0
    assert f"({STEPS} steps)" in capsys.readouterr().out and len(pd.read_parquet(out)) == STEPS * ROBOTS


def test_a_log_of_another_step_format_version_is_refused_with_one_line(tmp_path, capsys):
    """A file whose run metadata names a step format version this reader does not read (1: float64
    steps; 5: a later one) is not misread: the reader stops at its metadata, and ``logs export``
    says so in one line, exit 2."""
    from mcap.writer import Writer

    from bench.cli import main

    for version in ("1", "5"):
        old = tmp_path / f"v{version}.mcap"
        with old.open("wb") as stream:
            writer = Writer(stream)
            writer.start(profile="", library="jailer-bench test")
            writer.add_metadata("jailer_bench.run", {"robot": "jaco", "format_version": version})
            writer.finish()
        with pytest.raises(LogFileError, match=f"step format version {version}; this reader reads versions 2, 3, 4"):
            read_steps(old)
        out = tmp_path / f"v{version}.parquet"
        assert main(["logs", "export", str(old), "--parquet", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"step format version {version}" in err and len(err.strip().splitlines()) == 1 and not out.exists()


def test_a_version_2_log_reads_as_the_same_steps_and_rows(tmp_path, jaco):
    """Version 2 wrote the goal and rollout counter in every message; such a file reads back the same
    steps, and exports the same rows, as the version-3 file of the same records."""
    from mcap.writer import Writer

    from bench.logging.reader import to_dataframe

    records = bullet_records(jaco, robots=2, steps=25, seed=4)
    old = tmp_path / "v2.mcap"
    with old.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="jailer-bench test")
        writer.add_metadata("jailer_bench.run", {"robot": "jaco", "format_version": "2"})
        schema = writer.register_schema(STEP_SCHEMA_NAME, "protobuf", step_schema())
        channel = writer.register_channel("/rl/step", "protobuf", schema)
        for r in records:  # a fresh encoder per message writes every carried field, as version 2 did
            writer.add_message(channel, log_time=round(r.time_s * 1e9), data=encode_step(r),
                               publish_time=round(r.time_s * 1e9))
        writer.finish()
    new = tmp_path / "v3.mcap"
    with RolloutLogger(new, jaco, "", {}) as logger:
        for r in records:
            logger.log(r)
    assert_same_steps(read_steps(old), records)
    assert_same_steps(read_steps(new), records)
    pd.testing.assert_frame_equal(to_dataframe(old), to_dataframe(new))
