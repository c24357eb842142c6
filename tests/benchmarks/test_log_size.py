"""Bytes on disk per robot-step of a logged training run (run with ``tox -e bench``).

64 arms of ``suites/jaco_reach.yaml`` (from its committed policy) and of ``suites/jaco_obstacles.yaml``
(from the policy it starts from) collect 13 PPO rollouts of 32 steps in this process (416 steps;
no update, so every step comes from the same policy) with the run's own dataset logger attached,
``/tf`` every 10th step as by default. Reported (``extra_info``): the file's bytes per robot-step,
and where they go: each channel's messages compressed on their own as the writer does (zstd
level 3, 1 MiB pieces), each field of ``/rl/step`` likewise (the bytes of that field in every
message, compressed alone; fields under 0.5 B together as ``other``), the ``/rl/step`` messages
uncompressed, and the rest of the file (chunk and message indexes, summary, metadata, the URDF
attached). Compressed alone, the parts add up to about the file, not exactly.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import pytest
import zstandard
from conftest import ROOT
from mcap.records import Channel, Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

from jailer.records import AXES, STEP_FIELDS

ROBOTS = 64
STEPS = 400
SUITES = {"reaching": ("jaco_reach", "results/policies/jaco_reach/best.pt"), "obstacles": ("jaco_obstacles", None)}
AIM_BYTES_PER_ROBOT_STEP = {"reaching": 100, "obstacles": 150}
"""Issue 16's aims for a logged training run (format 3 wrote 122 and 256)."""


def log_training_steps(suite_name: str, init_from: str | None, out: Path) -> Path:
    """Collect at least STEPS steps of ROBOTS arms of a suite with logging on; the log's path."""
    from bench.suite import load_suite
    from bench.trainer import Trainer

    suite, text = load_suite(ROOT / "suites" / f"{suite_name}.yaml")
    training = suite.training.model_copy(update={"init_from": str(ROOT / (init_from or suite.training.init_from))})
    suite = suite.model_copy(update={
        "env": suite.env.model_copy(update={"num_robots": ROBOTS, "workers": 0}),
        "ppo": suite.ppo.model_copy(update={"overlap": False}),
        "training": training,
    })
    run = Trainer(suite, text, out, echo=lambda _: None)
    try:
        run.log.open("size", run.iterations, 1, 0)
        while run.iterations.env.step_count < STEPS:
            run.iterations.collect()
            run.learner.alg.storage.clear()
        run.log.close()
    finally:
        run.close()
    return out / "logs" / "size.mcap"


def compressed_size(blob: bytes) -> int:
    """zstd level 3 in 1 MiB pieces, as the MCAP writer compresses its chunks."""
    return sum(len(zstandard.compress(blob[i : i + (1 << 20)], 3)) for i in range(0, len(blob), 1 << 20))


def read_varint(data: memoryview, pos: int) -> tuple[int, int]:
    """The protobuf varint at ``pos``: (value, next position)."""
    result = shift = 0
    while True:
        byte = data[pos]
        pos += 1
        result |= (byte & 0x7F) << shift
        if byte < 0x80:
            return result, pos
        shift += 7


def step_field_bytes(messages: list[bytes]) -> dict[str, int]:
    """Per field of the step table (and size field): its bytes, tag included, in every message,
    compressed alone."""
    names = {f.number: f.name for f in STEP_FIELDS} | {a.number: a.name for a in AXES}
    parts: dict[str, bytearray] = defaultdict(bytearray)
    for data in messages:
        view, pos = memoryview(data), 0
        while pos < len(view):
            start = pos
            key, pos = read_varint(view, pos)
            wire = key & 7
            if wire == 0:
                _, pos = read_varint(view, pos)
            elif wire == 2:
                length, pos = read_varint(view, pos)
                pos += length
            else:
                pos += 8 if wire == 1 else 4
            parts[names[key >> 3]] += view[start:pos]
    return {name: compressed_size(bytes(blob)) for name, blob in parts.items()}


def channel_bytes(path: Path) -> tuple[dict[str, int], dict[str, int], list[bytes]]:
    """Per topic: the messages' bytes compressed alone (zstd 3 in 1 MiB pieces) and uncompressed;
    and the ``/rl/step`` messages."""
    topics: dict[int, str] = {}
    messages: dict[str, list[bytes]] = defaultdict(list)
    with path.open("rb") as stream:
        for record in StreamReader(stream, emit_chunks=True, record_size_limit=None).records:
            for item in breakup_chunk(record) if isinstance(record, Chunk) else [record]:
                if isinstance(item, Channel):
                    topics[item.id] = item.topic
                elif isinstance(item, Message):
                    messages[topics[item.channel_id]].append(item.data)
    compressed, raw = {}, {}
    for topic, data in messages.items():
        blob = b"".join(data)
        raw[topic] = len(blob)
        compressed[topic] = compressed_size(blob)
    return compressed, raw, messages["/rl/step"]


@pytest.mark.parametrize("kind", list(SUITES))
def test_bytes_per_robot_step_of_a_logged_run(benchmark, tmp_path, kind):
    from bench.logging import inspect

    suite_name, init_from = SUITES[kind]
    paths: list[Path] = []
    benchmark.pedantic(lambda: paths.append(log_training_steps(suite_name, init_from, tmp_path / f"run{len(paths)}")),
                       rounds=1, iterations=1)
    path = paths[-1]
    info = inspect(path)
    compressed, raw, step_messages = channel_bytes(path)
    steps, robot_steps = len(step_messages), info["robot_steps"]
    assert steps == info["steps"] >= STEPS and info["robots"] == ROBOTS and not info["truncated"]
    per = {f"{topic.strip('/').replace('/', '_')}_bytes_per_robot_step": round(size / robot_steps, 1)
           for topic, size in sorted(compressed.items())}
    by_field = sorted(step_field_bytes(step_messages).items(), key=lambda item: -item[1])
    fields = {f"rl_step/{name}": round(size / robot_steps, 1) for name, size in by_field if size >= robot_steps / 2}
    fields["rl_step/other"] = round(sum(size for _, size in by_field if size < robot_steps / 2) / robot_steps, 1)
    figures = {
        "bytes_per_robot_step": round(path.stat().st_size / robot_steps, 1),
        **per,
        **fields,
        "rl_step_uncompressed_bytes_per_robot_step": round(raw["/rl/step"] / robot_steps, 1),
        "rest_of_file_bytes_per_robot_step": round((path.stat().st_size - sum(compressed.values())) / robot_steps, 1),
    }
    benchmark.extra_info.update({"log": kind, "robots": ROBOTS, "steps": steps, **figures})
    print(f"\n{kind}: {figures['bytes_per_robot_step']} bytes per robot-step ({ROBOTS} arms, {steps} steps, "
          f"/tf every 10th): " + ", ".join(f"{k} {v}" for k, v in figures.items() if k != "bytes_per_robot_step"))
    assert figures["bytes_per_robot_step"] <= AIM_BYTES_PER_ROBOT_STEP[kind]
