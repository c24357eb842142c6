"""Throughput benchmarks (run with ``tox -e bench``; skipped by the default test run).

Times on this machine are noisy, so each benchmark also records a ratio measured in the same
process: our environment's steps/s over a bare pybullet loop doing the same stepping (same robots,
same motor calls, same state reads, no Python environment around it).
"""

from __future__ import annotations

import time

import numpy as np
import pybullet
import pytest
import torch
from conftest import ROOT

from bench.suite import load_suite
from bench.trainer import ppo_train_cfg
from jailer.env import EnvConfig, ReachingEnv, RewardConfig
from jailer.robots import get_robot
from jailer.sim import BulletWorld

ROBOTS = 64
STEPS = 200


def _bare_loop_steps_per_s(robot, robots: int, steps: int) -> float:
    """Our world only for loading; the loop itself calls pybullet directly."""
    world = BulletWorld(robot, robots)
    client, joints, ee = world.client, world.joint_indices, world.end_effector_index
    q = np.tile(np.asarray(robot.home), (robots, 1))
    kp, kd, efforts = [robot.position_gain] * 6, [robot.velocity_gain] * 6, list(robot.efforts)
    start = time.perf_counter()
    for _ in range(steps):
        for i, body in enumerate(world.bodies):
            client.setJointMotorControlArray(body, joints, pybullet.POSITION_CONTROL, targetPositions=q[i].tolist(),
                                             targetVelocities=[0.0] * 6, positionGains=kp, velocityGains=kd,
                                             forces=efforts)
        client.stepSimulation()
        for body in world.bodies:
            client.getJointStates(body, joints)
            client.getLinkState(body, ee, computeForwardKinematics=True)
    elapsed = time.perf_counter() - start
    world.close()
    return robots * steps / elapsed


def _env_steps_per_s(robot, robots: int, workers: int, steps: int) -> float:
    region = load_suite(ROOT / "suites" / "jaco_reach.yaml")[0].regions[0]
    env = ReachingEnv(robot, EnvConfig(num_robots=robots, workers=workers), RewardConfig(), region, seed=0)
    actions = torch.zeros(robots, robot.num_joints)
    env.step(actions)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(actions)
    elapsed = time.perf_counter() - start
    env.close()
    return robots * steps / elapsed


@pytest.mark.parametrize("workers", [1, 2])
def test_env_steps_against_bare_pybullet_loop(benchmark, workers):
    robot = get_robot("jaco")
    bare = _bare_loop_steps_per_s(robot, ROBOTS, STEPS)
    ours = benchmark.pedantic(_env_steps_per_s, args=(robot, ROBOTS, workers, STEPS), rounds=3, iterations=1)
    benchmark.extra_info.update(
        {"robots": ROBOTS, "workers": workers, "bare_loop_steps_per_s": round(bare),
         "env_steps_per_s": round(ours), "ratio_env_over_bare": round(ours / bare, 3)}
    )
    print(f"\nworkers={workers}: env {ours:.0f} steps/s, bare pybullet loop {bare:.0f} steps/s, ratio {ours / bare:.2f}")


def test_training_throughput_with_ppo(benchmark):
    """Env-steps/s of rsl-rl PPO on the jaco_reach settings, synchronous (collection, then update;
    tests/benchmarks/test_overlap_throughput.py measures the overlapped runner)."""
    from bench.training import Learner, SyncTrainer

    suite, _ = load_suite(ROOT / "suites" / "jaco_reach.yaml")
    torch.set_num_threads(suite.training.torch_threads)
    env = ReachingEnv(get_robot("jaco"), suite.env, suite.reward, suite.regions[0], seed=0)
    trainer = SyncTrainer(Learner(env.get_observations(), env, ppo_train_cfg(suite)), env, suite.ppo.num_steps_per_env)
    iterations = 5
    trainer.collect()
    trainer.update()

    def learn() -> float:
        start = time.perf_counter()
        for _ in range(iterations):
            trainer.collect()
            trainer.update()
        return iterations * env.num_envs * suite.ppo.num_steps_per_env / (time.perf_counter() - start)

    rate = benchmark.pedantic(learn, rounds=3, iterations=1)
    env.close()
    benchmark.extra_info.update({"robots": env.num_envs, "training_env_steps_per_s": round(rate)})
    print(f"\ntraining with PPO: {rate:.0f} env-steps/s ({env.num_envs} robots, {suite.env.workers} sim processes)")
