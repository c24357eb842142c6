"""Stepping cost of the Gymnasium forms (``tox -e bench``): the vector form over the rsl-rl VecEnv
on the same arms (the same world and core underneath; aim ≥ 0.9), and the single arm's steps/s.

The two vector loops alternate in short paired rounds in one process and the figure is the median
ratio of the pairs, so a busy machine slows both alike; no threshold is asserted (timings here are
shared with other work), the aim of 0.9 is read off the closing table.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import torch
from conftest import ROOT

from bench.gym import make_reach_env, make_reach_vector_env
from bench.suite import load_suite
from jailer.env import ReachingEnv
from jailer.robots import get_robot

ROBOTS = 64
CHUNK = 50
ROUNDS = 12


def _rate(step, actions, robots: int) -> float:
    step(actions[0])
    start = time.perf_counter()
    for a in actions:
        step(a)
    return robots * len(actions) / (time.perf_counter() - start)


@pytest.mark.parametrize("workers", [1, 2])
def test_vector_form_steps_against_the_rsl_rl_vecenv(benchmark, workers):
    suite, _ = load_suite(ROOT / "suites" / "jaco_reach.yaml")
    vector = make_reach_vector_env(suite, num_envs=ROBOTS, workers=workers)
    cfg = suite.env.model_copy(update={"num_robots": ROBOTS, "workers": workers})
    vecenv = ReachingEnv(get_robot(suite.robot), cfg, suite.reward, suite.regions[-1], seed=suite.seed)
    actions = np.random.default_rng(0).uniform(-1, 1, (CHUNK, ROBOTS, 6)).astype(np.float32)
    tensors = torch.as_tensor(actions)
    rates = {"vector": [], "vecenv": []}

    def both() -> None:
        rates["vecenv"].append(_rate(vecenv.step, tensors, ROBOTS))
        rates["vector"].append(_rate(vector.step, actions, ROBOTS))

    try:
        vector.reset(seed=0)
        benchmark.pedantic(both, rounds=ROUNDS, iterations=1)
    finally:
        vector.close()
        vecenv.close()
    ratio = float(np.median(np.divide(rates["vector"], rates["vecenv"])))
    best = {k: max(v) for k, v in rates.items()}
    benchmark.extra_info.update({"robots": ROBOTS, "workers": workers, "vector_steps_per_s": round(best["vector"]),
                                 "vecenv_steps_per_s": round(best["vecenv"]),
                                 "ratio_vector_over_vecenv": round(ratio, 3)})
    print(f"\nworkers={workers}: Gymnasium vector {best['vector']:.0f} steps/s, rsl-rl VecEnv "
          f"{best['vecenv']:.0f} steps/s (best of {ROUNDS}), median ratio of the paired rounds {ratio:.3f}")


def test_single_arm_steps_per_second(benchmark):
    env = make_reach_env(ROOT / "suites" / "jaco_reach.yaml")
    actions = np.random.default_rng(0).uniform(-1, 1, (2000, 6)).astype(np.float32)
    env.reset(seed=0)

    def run() -> float:
        def step(a):
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()

        return _rate(step, actions, 1)

    try:
        rate = benchmark.pedantic(run, rounds=3, iterations=1)
    finally:
        env.close()
    benchmark.extra_info.update({"single_arm_steps_per_s": round(rate)})
    print(f"\nsingle arm: {rate:.0f} steps/s")
