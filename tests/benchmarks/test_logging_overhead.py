"""What logging every step costs the simulation loop (run with ``tox -e bench``).

A real 128-robot :class:`jailer.sim.BulletWorld` is stepped and every step is logged; the timed
function is 300 such steps. Reported per step (``extra_info``): the caller's CPU time inside
``log()`` (its own thread), the wall time inside ``log()`` (median and mean: the mean includes
waits when the writer falls behind or the scheduler runs it instead), the caller process's CPU
time against an unlogged loop (for the thread backend this includes the writer thread), the writer
process's CPU time (less its start-up), and the bytes on disk per robot-step. On a busy machine the wall times are
indicative only; the CPU figures are not affected by other load.
"""

from __future__ import annotations

import os
import resource
import time

import numpy as np
import pytest
from conftest import ROOT

from bench.logging import RolloutLogger, StepRecord

ROBOTS = 128
STEPS = 300
REWARD_TERMS = ("tracking", "effort", "precision", "distance", "velocity", "action_excess")


def _simulate(world, rng, logger: RolloutLogger | None) -> dict[str, np.ndarray | float]:
    """Step ``world`` STEPS times, logging each step if ``logger`` is given."""
    robot = world.robot
    limits = np.asarray(robot.velocity_limits)
    goal = rng.uniform([0.3, -0.2, 0.1], [0.6, 0.2, 0.5], (ROBOTS, 3))
    rollout = np.zeros(ROBOTS, dtype=int)
    wall, cpu = np.zeros(STEPS), np.zeros(STEPS)
    process_cpu = time.process_time()
    for s in range(STEPS):
        q_dot_desired = rng.uniform(-0.3, 0.3, (ROBOTS, robot.num_joints)) * limits
        state = world.step(q_dot_desired)
        error = np.linalg.norm(goal - state.end_effector, axis=-1)
        done = np.full(ROBOTS, (s + 1) % 100 == 0)
        record = StepRecord(
            step=s,
            time_s=s * world.dt,
            region=1,
            q=state.q,
            q_dot=state.q_dot,
            q_dot_desired=q_dot_desired,
            end_effector=state.end_effector,
            goal=goal,
            reward=np.exp(-20 * error**2),
            reward_terms={name: error for name in REWARD_TERMS},
            done=done,
            reset=np.zeros(ROBOTS, bool),
            time_out=done,
            rollout=rollout,
        )
        if logger is not None:
            start_wall, start_cpu = time.perf_counter(), time.thread_time()
            logger.log(record)
            wall[s], cpu[s] = time.perf_counter() - start_wall, time.thread_time() - start_cpu
        rollout += done
    return {"wall": wall, "cpu": cpu, "process_cpu": time.process_time() - process_cpu}


@pytest.mark.parametrize(("backend", "transform_every"), [("process", 5), ("process", 1), ("thread", 5)])
def test_log_cost_per_step_for_128_robots(benchmark, tmp_path, backend, transform_every):
    from jailer.robots import get_robot
    from jailer.sim import BulletWorld

    robot = get_robot("jaco")
    world = BulletWorld(robot, ROBOTS)
    rng = np.random.default_rng(0)
    suite_text = (ROOT / "suites" / "jaco_reach.yaml").read_text()
    rounds: list[dict[str, float]] = []
    before = _children_cpu()
    RolloutLogger(tmp_path / "empty.mcap", robot, suite_text, {}, backend=backend).close()
    writer_startup_cpu = _children_cpu() - before

    def setup():
        path = tmp_path / f"run{len(rounds)}.mcap"
        baseline = _simulate(world, rng, None)["process_cpu"]
        logger = RolloutLogger(
            path, robot, suite_text, {"seed": 0}, backend=backend, transform_every=transform_every
        )
        rounds.append({"path": path, "baseline_cpu": baseline, "children": _children_cpu()})
        return (logger,), {}

    def logged_steps(logger: RolloutLogger) -> None:
        result = _simulate(world, rng, logger)
        logger.close()
        rounds[-1].update(result, writer_cpu=_children_cpu() - rounds[-1]["children"] - writer_startup_cpu)

    benchmark.pedantic(logged_steps, setup=setup, rounds=3, iterations=1)
    world.close()
    figures = [
        {
            "inside_log_cpu_us": r["cpu"].mean() * 1e6,
            "inside_log_wall_median_us": np.median(r["wall"]) * 1e6,
            "inside_log_wall_mean_us": r["wall"].mean() * 1e6,
            "caller_process_cpu_us": (r["process_cpu"] - r["baseline_cpu"]) / STEPS * 1e6,
            "writer_process_cpu_us": r["writer_cpu"] / STEPS * 1e6,
            "bytes_per_robot_step": os.path.getsize(r["path"]) / (ROBOTS * STEPS),
        }
        for r in rounds
    ]
    median = {k: float(np.median([f[k] for f in figures])) for k in figures[0]}
    benchmark.extra_info.update(
        {
            "robots": ROBOTS,
            "steps": STEPS,
            "backend": backend,
            "transform_every": transform_every,
            **{k: round(v, 1) for k, v in median.items()},
        }
    )
    print(
        f"\n{backend} backend, /tf every {transform_every} steps, {ROBOTS} robots, per step: "
        f"log() {median['inside_log_cpu_us']:.0f} us CPU, wall median {median['inside_log_wall_median_us']:.0f} us "
        f"(mean {median['inside_log_wall_mean_us']:.0f}); caller process CPU {median['caller_process_cpu_us']:+.0f} us; "
        f"writer process CPU {median['writer_process_cpu_us']:.0f} us; "
        f"{median['bytes_per_robot_step']:.0f} bytes/robot-step"
    )


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def test_training_throughput_with_logging_on_and_off(benchmark, tmp_path):
    """PPO training (jaco_reach settings, overlapped) with the MCAP logger attached and detached,
    alternating in one process; reports both rates, the slowdown and bytes per robot-step on disk."""
    from bench.suite import load_suite
    from bench.trainer import Trainer

    suite, text = load_suite(ROOT / "suites" / "jaco_reach.yaml")
    run = Trainer(suite, text, tmp_path / "run", echo=lambda _: None)
    iterations = 4
    steps = iterations * suite.env.num_robots * suite.ppo.num_steps_per_env

    def learn(n: int) -> None:
        for _ in range(n):
            run.iterations.collect()
            run.iterations.update()

    try:
        learn(1)

        def rate() -> float:
            start = time.perf_counter()
            learn(iterations)
            return steps / (time.perf_counter() - start)

        off, on = [], []
        for _ in range(2):
            off.append(rate())
            run.log.open("bench", run.iterations, 1, 0)
            on.append(rate())
            run.log.close()
        benchmark.pedantic(rate, rounds=1, iterations=1)
    finally:
        run.close()
    logs = list((tmp_path / "run" / "logs").glob("*.mcap"))
    logged_robot_steps = 2 * steps
    size = sum(p.stat().st_size for p in logs)
    slowdown = 1 - np.mean(on) / np.mean(off)
    benchmark.extra_info.update({
        "steps_per_s_logging_off": round(float(np.mean(off))), "steps_per_s_logging_on": round(float(np.mean(on))),
        "slowdown": round(float(slowdown), 3), "bytes_per_robot_step": round(size / logged_robot_steps, 1),
    })
    print(f"\ntraining {np.mean(off):.0f} steps/s without logging, {np.mean(on):.0f} with "
          f"({slowdown:.1%} slower); {size / logged_robot_steps:.0f} bytes per robot-step")
