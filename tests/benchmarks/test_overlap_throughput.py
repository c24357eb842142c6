"""Training throughput: collection alone, update alone, synchronous and overlapped (``tox -e bench``).

All of them run in one process on the ``jaco_reach`` settings (128 Jaco arms, 2 simulation processes,
32 steps per rollout, rsl-rl PPO with 5 epochs × 4 mini-batches), logging off. Times on this
machine are noisy, so the figures that matter are ratios measured in the same run:

* overlapped / synchronous, and the same with rollout k+1 launched after the first of the update's
  five epochs (``ppo.overlap_launch_epoch: 1``, a lag of four epochs instead of five), and without
  any lag (``ppo.policy_lag: 0``: rollout k+1 launched once the actor's part of update k is done,
  beside the critic's part), with the actor's part on one torch thread or two
  (``ppo.actor_update_threads``);
* overlapped / balanced limit, the limit being ``cores / (c + u)``: c the collection's CPU time per
  env-step (summed over the simulation workers' ``process_time``) and u the update's CPU time per
  env-step (the learner's ``process_time``), both measured here;
* the CPU share stolen from this machine during the run (``/proc/stat``'s steal column) beside
  the absolute env-steps/s;
* what the overlapped loop leaves idle (``/proc/stat``'s idle and iowait columns) and the limit
  recomputed from the CPU per env-step that collection and learner spend during the overlapped
  loop itself: the two parts slow each other when every core is busy, so the limit from their
  single-part rates is not reachable even with no core idle;
* the update alone with two torch threads over one: what a learner with a second core of its own
  would gain (the projection to more cores in the README);
* rsl-rl's update over a bare torch loop doing the same arithmetic (the same two MLPs, Gaussian
  log-probabilities and entropy, clipped surrogate and value losses, the KL of the adaptive rate,
  gradient-norm clipping and Adam, over the same 5 epochs × 4 mini-batches): the overhead of the
  library's batching and model wrappers that a cheaper update could remove (issue 12).
"""

from __future__ import annotations

import copy
import math
import os
import time

import pytest
import torch
from conftest import ROOT
from tensordict import TensorDict

from bench.suite import PPOConfig, load_suite
from bench.trainer import ppo_train_cfg
from bench.training import EnvShape, EnvSpec, Learner, OverlapTrainer, SyncTrainer
from jailer.env import ReachingEnv, observation_size
from jailer.robots import get_robot

ITERATIONS = 12


def _cpu_times() -> list[int]:
    with open("/proc/stat") as f:
        return [int(v) for v in f.readline().split()[1:]]


def _steal_share(before: list[int], after: list[int]) -> float:
    delta = [b - a for a, b in zip(before, after)]
    return delta[7] / max(1, sum(delta))


def _idle_share(before: list[int], after: list[int]) -> float:
    delta = [b - a for a, b in zip(before, after)]
    return (delta[3] + delta[4]) / max(1, sum(delta))


def _bare_update_cpu_s(learner: Learner, samples: int, iterations: int) -> float:
    """CPU seconds per env-step of a plain torch PPO update with rsl-rl's arithmetic (see the module
    docstring), on random data of one rollout's size."""
    alg = learner.alg
    actor, critic = copy.deepcopy(alg.actor.mlp), copy.deepcopy(alg.critic.mlp)
    log_std = torch.nn.Parameter(torch.full((alg.actor.mlp[-1].out_features,), math.log(0.5)))
    params = [*actor.parameters(), log_std, *critic.parameters()]
    optimizer = torch.optim.Adam(params, lr=1e-3, foreach=True)
    generator = torch.Generator().manual_seed(0)
    obs = torch.randn(samples, actor[0].in_features, generator=generator)
    actions = torch.randn(samples, log_std.numel(), generator=generator)
    advantages, returns = torch.randn(samples, generator=generator), torch.randn(samples, generator=generator)
    with torch.no_grad():
        old_mean, old_values = actor(obs), critic(obs).squeeze(-1)
        old_std = log_std.exp().expand_as(old_mean)
        old_log_prob = torch.distributions.Normal(old_mean, old_std).log_prob(actions).sum(-1)
    mean_obs, std_obs = obs.mean(0), obs.std(0) + 1e-2
    clip, epochs, batches = alg.clip_param, alg.num_learning_epochs, alg.num_mini_batches
    size = samples // batches
    start = time.process_time()
    for _ in range(iterations):
        for _ in range(epochs):
            order = torch.randperm(samples, generator=generator)
            for b in range(batches):
                index = order[b * size:(b + 1) * size]
                x = (obs[index] - mean_obs) / std_obs
                mean, values = actor(x), critic(x).squeeze(-1)
                std = log_std.exp().expand_as(mean)
                distribution = torch.distributions.Normal(mean, std)
                log_prob = distribution.log_prob(actions[index]).sum(-1)
                entropy = distribution.entropy().sum(-1)
                with torch.no_grad():
                    o_std = old_std[index]
                    kl = (torch.log(std / o_std) + (o_std.square() + (old_mean[index] - mean).square())
                          / (2 * std.square()) - 0.5).sum(-1).mean()
                    kl.item()
                ratio = torch.exp(log_prob - old_log_prob[index])
                a = advantages[index]
                surrogate = torch.max(-a * ratio, -a * ratio.clamp(1 - clip, 1 + clip)).mean()
                v_old, r = old_values[index], returns[index]
                v_clipped = v_old + (values - v_old).clamp(-clip, clip)
                value_loss = torch.max((values - r).square(), (v_clipped - r).square()).mean()
                loss = surrogate + alg.value_loss_coef * value_loss - alg.entropy_coef * entropy.mean()
                optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_([*actor.parameters(), log_std], alg.max_grad_norm)
                torch.nn.utils.clip_grad_norm_(critic.parameters(), alg.max_grad_norm)
                optimizer.step()
    return (time.process_time() - start) / (iterations * samples)


def _loop_rate(trainer: SyncTrainer | OverlapTrainer, iterations: int, per_iteration: int) -> float:
    """Env-steps/s of ``iterations`` collect-then-update iterations, after one to warm up."""
    trainer.collect()
    trainer.update()
    start = time.perf_counter()
    for _ in range(iterations):
        trainer.collect()
        trainer.update()
    return iterations * per_iteration / (time.perf_counter() - start)


def _rates(iterations: int) -> dict[str, float]:
    torch.set_num_threads(1)
    suite, _ = load_suite(ROOT / "suites" / "jaco_reach.yaml")
    robot = get_robot(suite.robot)
    n, steps = suite.env.num_robots, suite.ppo.num_steps_per_env
    per_iteration = n * steps
    obs = TensorDict({"policy": torch.zeros(n, observation_size(robot))}, batch_size=[n])
    torch.manual_seed(0)
    learner = Learner(obs, EnvShape(n, robot.num_joints), ppo_train_cfg(suite))
    overlap = OverlapTrainer(learner, EnvSpec(robot, suite.env, suite.reward, suite.regions[0]), suite.ppo,
                             suite.env.workers, suite.seed)
    try:
        for _ in range(2):
            overlap.collect()
            overlap.update()
        overlap.collect()
        # collection alone: launch and wait, nothing else
        cpu = 0.0
        start = time.perf_counter()
        for _ in range(iterations):
            overlap._launch()
            overlap.collect()
            cpu += sum(overlap.last_cpu_s)
        collection = iterations * per_iteration / (time.perf_counter() - start)
        collection_cpu = cpu / (iterations * per_iteration)
        # update alone: the same rollout again and again, no collection in flight
        ready = overlap._ready
        launch = overlap._launch
        overlap._launch = lambda: None
        wall, cpu = 0.0, 0.0
        for _ in range(iterations):
            overlap._ready = ready
            start, start_cpu = time.perf_counter(), time.process_time()
            overlap.update()
            wall += time.perf_counter() - start
            cpu += time.process_time() - start_cpu
        update = iterations * per_iteration / wall
        update_cpu = cpu / (iterations * per_iteration)
        # the same with two torch threads: what a learner with a second core of its own would gain
        torch.set_num_threads(2)
        start = time.perf_counter()
        for _ in range(iterations):
            overlap._ready = ready
            overlap.update()
        update_two_threads = iterations * per_iteration / (time.perf_counter() - start)
        torch.set_num_threads(1)
        overlap._launch = launch
        bare_update_cpu = _bare_update_cpu_s(learner, per_iteration, iterations)
        # overlapped: collect k+1 while updating on k
        overlap._ready = ready
        overlap.update()
        before = _cpu_times()
        start, start_cpu, collection_cpu_overlapped = time.perf_counter(), time.process_time(), 0.0
        for _ in range(iterations):
            overlap.collect()
            collection_cpu_overlapped += sum(overlap.last_cpu_s)
            overlap.update()
        overlapped = iterations * per_iteration / (time.perf_counter() - start)
        learner_cpu_overlapped = (time.process_time() - start_cpu) / (iterations * per_iteration)
        collection_cpu_overlapped /= iterations * per_iteration
        after = _cpu_times()
        steal, idle = _steal_share(before, after), _idle_share(before, after)
        # overlapped with rollout k+1 launched after the first epoch of update k
        overlap.ppo = PPOConfig.model_validate({**suite.ppo.model_dump(), "overlap_launch_epoch": 1})
        launched_after_one_epoch = _loop_rate(overlap, iterations, per_iteration)
        # no lag: rollout k+1 launched once the actor is θ_{k+1}, beside the critic's part of update k
        unlagged = {}
        for threads in (1, 2):
            overlap.ppo = PPOConfig.model_validate({**suite.ppo.model_dump(), "policy_lag": 0,
                                                    "actor_update_threads": threads})
            unlagged[threads] = _loop_rate(overlap, iterations, per_iteration)
    finally:
        overlap.close()
    env = ReachingEnv(robot, suite.env, suite.reward, suite.regions[0], seed=suite.seed)
    try:
        sync = SyncTrainer(Learner(env.get_observations(), env, ppo_train_cfg(suite)), env, steps)
        synchronous = _loop_rate(sync, iterations, per_iteration)
    finally:
        env.close()
    cores = min(os.cpu_count() or 1, suite.env.workers + 1)
    limit = cores / (collection_cpu + update_cpu)
    limit_in_overlap = cores / (collection_cpu_overlapped + learner_cpu_overlapped)
    return {
        "collection_alone_steps_per_s": collection,
        "update_alone_steps_per_s": update,
        "collection_cpu_us_per_step": 1e6 * collection_cpu,
        "update_cpu_us_per_step": 1e6 * update_cpu,
        "bare_update_cpu_us_per_step": 1e6 * bare_update_cpu,
        "update_over_bare_update": update_cpu / bare_update_cpu,
        "synchronous_steps_per_s": synchronous,
        "overlapped_steps_per_s": overlapped,
        "balanced_limit_steps_per_s": limit,
        "overlapped_over_synchronous": overlapped / synchronous,
        "launch_epoch_1_steps_per_s": launched_after_one_epoch,
        "launch_epoch_1_over_synchronous": launched_after_one_epoch / synchronous,
        "unlagged_steps_per_s": unlagged[1],
        "unlagged_over_synchronous": unlagged[1] / synchronous,
        "unlagged_two_actor_threads_steps_per_s": unlagged[2],
        "unlagged_two_actor_threads_over_synchronous": unlagged[2] / synchronous,
        "overlapped_over_limit": overlapped / limit,
        "stolen_cpu_share": steal,
        "idle_cpu_share_overlapped": idle,
        "collection_cpu_us_per_step_overlapped": 1e6 * collection_cpu_overlapped,
        "learner_cpu_us_per_step_overlapped": 1e6 * learner_cpu_overlapped,
        "overlapped_over_limit_in_overlap": overlapped / limit_in_overlap,
        "update_alone_two_threads_steps_per_s": update_two_threads,
        "update_two_threads_over_one": update_two_threads / update,
    }


@pytest.mark.slow
def test_overlapped_training_throughput(benchmark):
    figures = benchmark.pedantic(_rates, args=(ITERATIONS,), rounds=2, iterations=1)
    benchmark.extra_info.update({k: round(v, 3) for k, v in figures.items()})
    print("\n" + "\n".join(f"{k:32s} {v:12.3f}" for k, v in figures.items()))
    assert figures["overlapped_steps_per_s"] > 0
