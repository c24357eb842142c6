"""Trials per second of the evaluation protocol (``tox -e bench``)."""

from __future__ import annotations

import time

import pytest
from conftest import ROOT

from bench.evaluate import controller_params, make_trials, run_trials
from bench.suite import load_suite
from jailer.robots import get_robot

TRIALS = 100
POLICY = ROOT / "results" / "policies" / "jaco_reach" / "policy.pt"


@pytest.mark.parametrize("kind", ["policy", "osc_v", "osc_a"])
def test_trials_per_second(benchmark, kind):
    suite, _ = load_suite(ROOT / "suites" / "jaco_reach.yaml")
    robot = get_robot("jaco")
    trials = make_trials(robot, suite.regions[-1], TRIALS, suite.protocol.seed)
    params = controller_params(suite, kind, POLICY)

    def run() -> float:
        start = time.perf_counter()
        frame = run_trials(robot, kind, params, trials, suite.protocol, suite.env.dt).frame
        benchmark.extra_info["simulated_s_per_trial"] = float(frame["settle_time_s"].mean())
        return TRIALS / (time.perf_counter() - start)

    rate = benchmark.pedantic(run, rounds=2, iterations=1)
    benchmark.extra_info.update({"trials": TRIALS, "trials_per_s": round(rate, 2), "workers": suite.protocol.workers})
    print(f"\n{kind}: {rate:.2f} trials/s ({TRIALS} trials, {suite.protocol.workers} processes)")
