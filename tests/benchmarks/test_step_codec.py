"""Why the step record keeps a hand encoder but decodes with protobuf (run with ``tox -e bench``).

128 Jaco arms of a real pybullet world with obstacles, every field of the step table filled (the
records of ``tests/test_logging.py``). Timed per step, best of many rounds, in this process:
``StepEncoder.encode`` (a template copy of the numpy buffers, what ``RolloutLogger.log`` runs in the
training process) against filling protobuf's own message class and serialising it, and
``decode_step`` (protobuf's parser and the copy into numpy). Reported (``extra_info``): the times
and the encoder's speed-up; the benchmark fails if the hand encoder is not faster, since then it
should go.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from conftest import ROOT

from bench.logging.records import StepEncoder, decode_step, step_message_class
from jailer.records import STEP_FIELDS

ROBOTS = 128
ROUNDS = 200


def _best_us(function) -> float:
    times = []
    for _ in range(ROUNDS):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return 1e6 * min(times)


def _protobuf_encode(record) -> bytes:
    """The record as protobuf's own message object would write it (the fields the hand encoder
    writes: derived ones left out, carried ones included)."""
    message = step_message_class()(step=record.step, time_s=record.time_s, region=record.region,
                                   num_robots=record.num_robots, num_joints=record.num_joints,
                                   num_obstacles=record.obstacles.shape[1])
    for f in STEP_FIELDS:
        value = getattr(record, f.name)
        if not f.per_robot or f.derived or value is None:
            continue
        if f.name == "reward_terms":
            for name, values in value.items():
                message.reward_terms.add(name=name).values.extend(values.tolist())
        else:
            getattr(message, f.name).extend(np.asarray(value).ravel().tolist())
    return message.SerializeToString()


def test_hand_encoder_against_protobuf_encoder_and_decoder(benchmark, jaco):
    sys.path.insert(0, str(ROOT / "tests"))
    from test_logging import bullet_records

    records = bullet_records(jaco, robots=ROBOTS, steps=4)
    record = records[-1]
    encoder = StepEncoder(records[0])
    encoder.encode(records[0])  # the carried fields are written again when they change
    data = encoder.encode(record).tobytes()
    assert len(_protobuf_encode(record)) >= len(data) // 2
    assert np.array_equal(decode_step(data).q, record.q.astype(np.float32))

    hand_us = _best_us(lambda: encoder.encode(record))
    protobuf_us = _best_us(lambda: _protobuf_encode(record))
    decode_us = benchmark.pedantic(lambda: _best_us(lambda: decode_step(data)), rounds=1, iterations=1)
    figures = {"hand_encode_us": round(hand_us, 1), "protobuf_encode_us": round(protobuf_us, 1),
               "encoder_speed_up": round(protobuf_us / hand_us, 2), "protobuf_decode_us": round(decode_us, 1),
               "robots": ROBOTS, "message_bytes": len(data)}
    benchmark.extra_info.update(figures)
    print(f"\nstep codec, {ROBOTS} arms: " + ", ".join(f"{k} {v}" for k, v in figures.items()))
    assert hand_us < protobuf_us
