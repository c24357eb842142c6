"""Bytes on disk per robot-step of a logged training run (run with ``tox -e bench``).

64 arms of ``suites/jaco_reach.yaml`` (from its committed policy) and of ``suites/jaco_obstacles.yaml``
(from the policy it starts from) collect 13 PPO rollouts of 32 steps in this process (416 steps;
no update, so every step comes from the same policy) with the run's own dataset logger attached,
``/tf`` every 5th step as by default. Reported (``extra_info``): the file's bytes per robot-step,
and where they go: each channel's messages compressed on their own as the writer does (zstd
level 3, 1 MiB pieces), the ``/rl/step`` messages uncompressed, and the rest of the file (chunk
and message indexes, summary, metadata, the URDF attached).
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import pytest
import zstandard
from conftest import ROOT
from mcap.records import Channel, Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

ROBOTS = 64
STEPS = 400
SUITES = {"reaching": ("jaco_reach", "results/policies/jaco_reach/best.pt"), "obstacles": ("jaco_obstacles", None)}


def log_training_steps(suite_name: str, init_from: str | None, out: Path) -> Path:
    """Collect at least STEPS steps of ROBOTS arms of a suite with logging on; the log's path."""
    from bench.runner import Run
    from bench.suite import load_suite

    suite, text = load_suite(ROOT / "suites" / f"{suite_name}.yaml")
    training = suite.training.model_copy(update={"init_from": str(ROOT / (init_from or suite.training.init_from))})
    suite = suite.model_copy(update={
        "env": suite.env.model_copy(update={"num_robots": ROBOTS, "workers": 0}),
        "ppo": suite.ppo.model_copy(update={"overlap": False}),
        "training": training,
    })
    run = Run(suite, text, out, echo=lambda _: None)
    try:
        run._open_log("size", run.trainer, 1)
        while run.trainer.env.step_count < STEPS:
            run.trainer.collect()
            run.learner.alg.storage.clear()
        run._close_log()
    finally:
        run.close()
    return out / "logs" / "size.mcap"


def channel_bytes(path: Path) -> tuple[dict[str, int], dict[str, int], int]:
    """Per topic: the messages' bytes compressed alone (zstd 3 in 1 MiB pieces) and uncompressed;
    and the number of ``/rl/step`` messages."""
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
        compressed[topic] = sum(len(zstandard.compress(blob[i : i + (1 << 20)], 3)) for i in range(0, len(blob), 1 << 20))
    return compressed, raw, len(messages["/rl/step"])


@pytest.mark.parametrize("kind", list(SUITES))
def test_bytes_per_robot_step_of_a_logged_run(benchmark, tmp_path, kind):
    from bench.logging import inspect

    suite_name, init_from = SUITES[kind]
    paths: list[Path] = []
    benchmark.pedantic(lambda: paths.append(log_training_steps(suite_name, init_from, tmp_path / f"run{len(paths)}")),
                       rounds=1, iterations=1)
    path = paths[-1]
    info = inspect(path)
    compressed, raw, steps = channel_bytes(path)
    robot_steps = info["robot_steps"]
    assert steps == info["steps"] >= STEPS and info["robots"] == ROBOTS and not info["truncated"]
    per = {f"{topic.strip('/').replace('/', '_')}_bytes_per_robot_step": round(size / robot_steps, 1)
           for topic, size in sorted(compressed.items())}
    figures = {
        "bytes_per_robot_step": round(path.stat().st_size / robot_steps, 1),
        **per,
        "rl_step_uncompressed_bytes_per_robot_step": round(raw["/rl/step"] / robot_steps, 1),
        "rest_of_file_bytes_per_robot_step": round((path.stat().st_size - sum(compressed.values())) / robot_steps, 1),
    }
    benchmark.extra_info.update({"log": kind, "robots": ROBOTS, "steps": steps, **figures})
    print(f"\n{kind}: {figures['bytes_per_robot_step']} bytes per robot-step ({ROBOTS} arms, {steps} steps, "
          f"/tf every 5th): " + ", ".join(f"{k} {v}" for k, v in figures.items() if k != "bytes_per_robot_step"))
