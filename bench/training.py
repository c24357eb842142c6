"""Training iterations with rsl-rl 5.5 PPO: synchronous, or overlapped with the update.

One PPO iteration is split in two calls, so that the curriculum can act between them:

* :meth:`collect` returns the outcome of rollout k (the errors of the rollouts that ended in it);
* :meth:`update` runs PPO's update θ_k → θ_{k+1} on rollout k.

:class:`SyncTrainer` is rsl-rl's ``OnPolicyRunner.learn`` loop, one iteration at a time: rollout k
is collected by θ_k in the learner's process (its simulation spread over ``env.workers``
processes), then the update runs while the simulation waits. It reproduces the committed runs bit
for bit.

:class:`OverlapTrainer` (``ppo.overlap``, the default) collects the rollouts in worker processes
beside the learner's update. With ``ppo.policy_lag: 0`` (the default) it launches rollout k+1 with
θ_{k+1}'s actor once the actor's part of update k is done, and the critic's part runs beside it
(:func:`update_actor_then_critic`): no lag, rsl-rl's update to the bit. With ``policy_lag: 1`` (the
shipped curriculum suites' committed policies) rollout k+1 is collected with θ_k while the learner
updates θ_k → θ_{k+1} on rollout k: a policy lag of exactly one update. Either way the pipeline is the
same whatever the timing, so the same suite and seed give the same numbers
(``ppo.overlap_from: final_region`` runs without the lag until the curriculum reaches its final
region; ``ppo.overlap_launch_epoch: e`` launches rollout k+1 after the first e epochs of the update,
with the policy after them, so that the lag is the update's last epochs only). Each worker owns a
block of the arms, a whole :class:`jailer.env.ReachingEnv` of them and a copy of the actor, and runs its rollout
without talking to the learner; the learner's process simulates nothing. Threads would not do:
pybullet and the small torch operations hold the GIL (``shared/notes/overlap-facts.md``). What
sees the lag, and how each is made right (all of it in :meth:`OverlapTrainer.update`):

* the values V(s_t) for GAE, the time-out bootstrap and value clipping are recomputed by the
  critic θ_k, exactly what the synchronous path stores at collection time;
* the clipped ratio and the adaptive-KL learning rate are taken against θ_k, the policy the
  update starts from (as in the synchronous path), not against the behaviour policy θ_{k−1}: the
  stored log-probabilities and distribution parameters are θ_k's. The samples come from θ_{k−1},
  so each advantage is weighted by π_θk(a|s) / π_θk−1(a|s), truncated at
  ``ppo.overlap_weight_clip`` (decoupled PPO, Hilton et al. 2022, "Batch size-invariance for
  policy optimization"; the weight scales both branches of the clipped objective alike).
  ``ppo.overlap_ratio: behaviour`` takes the ratio against θ_{k−1} instead, from the log-probabilities
  stored at collection, unweighted (APPO, as in Sample Factory); the adaptive-KL rate still measures
  the KL from θ_k. ``ppo.overlap_renormalize`` normalises the weighted advantages again to mean 0
  and std 1, the scale of the synchronous update's. GAE's later steps still follow θ_{k−1};
  ``ppo.overlap_trace`` cuts each trace by the weight of the later action (V-trace), see
  :func:`truncated_trace_advantages`;
* the observation normaliser moves at the end of each update, as in rsl-rl; rollout k+1 is
  collected with θ_k's normaliser, which is what its behaviour log-probabilities used;
* the entropy bonus is the current policy's, as in the synchronous path.
"""

from __future__ import annotations

import copy
import itertools
import multiprocessing as mp
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch
from rsl_rl.algorithms import PPO
from rsl_rl.utils import check_nan
from tensordict import TensorDict

from jailer.curriculum import counted_errors
from jailer.env import EnvConfig, ReachingEnv, RewardConfig, Transition, merge_transitions
from jailer.obstacles import ObstacleConfig
from jailer.pose import PoseConfig
from jailer.processes import ignore_stop_signals, stop_signals_blocked
from jailer.robots import Robot
from jailer.workspaces import Region

if TYPE_CHECKING:
    from bench.suite import PPOConfig


@dataclass(frozen=True)
class EnvShape:
    """What PPO's construction reads of an environment: the number of arms and of actions."""

    num_envs: int
    num_actions: int


class Learner:
    """rsl-rl's PPO (models, normaliser, storage, optimiser) with rsl-rl's checkpoint format:
    the dict of ``PPO.save`` plus ``iter`` and ``infos``, as ``OnPolicyRunner.save`` writes it."""

    def __init__(self, obs: TensorDict, env: EnvShape | ReachingEnv, train_cfg: dict) -> None:
        cfg = copy.deepcopy(train_cfg)
        cfg["multi_gpu"] = None
        self.cfg = cfg
        self.alg: PPO = PPO.construct_algorithm(obs, env, cfg, "cpu")
        self._multi_tensor_adam()

    def _multi_tensor_adam(self) -> None:
        """Adam's multi-tensor (foreach) step: the same arithmetic as the per-tensor loop that
        torch picks on the CPU, to the last bit, in fewer calls."""
        for group in self.alg.optimizer.param_groups:
            group["foreach"] = True

    def save(self, path: Path, iteration: int, infos: dict) -> None:
        """Write a checkpoint atomically (a temp file renamed over ``path``)."""
        saved = self.alg.save()
        saved["iter"] = iteration
        saved["infos"] = infos
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        torch.save(saved, tmp)
        os.replace(tmp, path)

    def load(self, path: Path, load_cfg: dict | None = None) -> dict:
        return self.load_saved(torch.load(path, weights_only=False, map_location="cpu"), load_cfg)

    def load_saved(self, saved: dict, load_cfg: dict | None = None) -> dict:
        """:meth:`load` of a checkpoint already read (``torch.load``); returns its ``infos``."""
        self.alg.load(saved, load_cfg, strict=True)
        self._multi_tensor_adam()
        return saved["infos"]

    def inference_policy(self):
        self.alg.eval_mode()
        return self.alg.get_policy()

    def export_jit(self, path: Path) -> None:
        """TorchScript of the deterministic actor (input: the concatenated observation)."""
        path.parent.mkdir(parents=True, exist_ok=True)
        model = torch.jit.script(self.alg.get_policy().as_jit().to("cpu"))
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        model.save(str(tmp))
        os.replace(tmp, path)


@dataclass(frozen=True)
class RolloutOutcome:
    """What one collected rollout tells the curriculum and the training log: the end-of-rollout
    errors (m) of the rollouts that ended in it, in the order they ended (by step, then arm), how
    many ended by a reset to home, whether each entered a (virtual) obstacle, the mean of each
    reward term over the arms at the rollout's last step, the seconds the learner waited, and how
    many rollouts a penetration ended (not among the errors; ``obstacles.end_rollout_on_penetration``)."""

    errors: np.ndarray
    resets: int
    touched: np.ndarray
    reward_terms: dict[str, float]
    wait_s: float
    rare_start: np.ndarray
    penetrations: int = 0

    @property
    def curriculum_errors(self) -> np.ndarray:
        """The errors the curriculum rule counts (:func:`jailer.curriculum.counted_errors`; the
        rare starts come from :meth:`jailer.env.ReachingEnv.drain_ended`)."""
        return counted_errors(self.errors, self.rare_start)


def _terms_mean(terms: dict[str, np.ndarray]) -> dict[str, float]:
    return {k: float(v.mean()) for k, v in terms.items()}


class SyncTrainer:
    """Collect rollout k with θ_k, then update: rsl-rl's ``OnPolicyRunner.learn`` iteration."""

    def __init__(self, learner: Learner, env: ReachingEnv, num_steps: int) -> None:
        self.learner = learner
        self.env = env
        self.num_steps = num_steps
        self._last_obs: TensorDict | None = None

    def collect(self) -> RolloutOutcome:
        alg, env = self.learner.alg, self.env
        start = time.perf_counter()
        obs = env.get_observations()
        alg.train_mode()
        with torch.inference_mode():
            for _ in range(self.num_steps):
                actions = alg.act(obs)
                obs, rewards, dones, extras = env.step(actions)
                check_nan(obs, rewards, dones)
                alg.process_env_step(obs, rewards, dones, extras)
        self._last_obs = obs
        ended = env.drain_ended()
        return RolloutOutcome(ended.error, ended.resets, ended.touched, _terms_mean(env.last_terms),
                              time.perf_counter() - start, ended.rare_start, ended.penetrations)

    def update(self) -> dict[str, float]:
        with torch.inference_mode():
            self.learner.alg.compute_returns(self._last_obs)
        return self.learner.alg.update()

    def set_region(self, region: Region) -> None:
        self.env.set_region(region)

    def add_listener(self, listener: Callable[[Transition], None]) -> None:
        self.env.add_listener(listener)

    def remove_listener(self, listener: Callable[[Transition], None]) -> None:
        self.env.remove_listener(listener)

    def rng_state(self) -> dict:
        return {"env_rng": self.env.rng.bit_generator.state}

    def resume(self, state: dict, iteration: int) -> None:
        """Continue after a checkpoint: the goal generator as saved, every arm back at home."""
        self.env.rng.bit_generator.state = state["env_rng"]
        self.env.restart()

    def close(self) -> None:
        self.env.close()


# --- overlapped collection ------------------------------------------------------------------


@dataclass(frozen=True)
class EnvSpec:
    """Everything a collection worker needs to build its block's environment."""

    robot: Robot
    env: EnvConfig
    reward: RewardConfig
    region: Region
    obstacles: ObstacleConfig | None = None
    obstacle_region: Region | None = None
    pose: PoseConfig | None = None


@dataclass(frozen=True)
class CollectedBlock:
    """One worker's rollout of ``T`` steps over its ``B`` arms, as collected by the behaviour
    policy: observations (T + 1, B, D) including the one after the last step, actions (T, B, A),
    their log-probabilities (T, B), rewards, dones and time-outs (T, B), what the environment
    drained (errors, resets to home, obstacle entries), the reward terms at the last step (B,
    each) and, when recorded, every step's :class:`Transition`."""

    observations: np.ndarray
    actions: np.ndarray
    log_prob: np.ndarray
    rewards: np.ndarray
    dones: np.ndarray
    time_outs: np.ndarray
    errors: np.ndarray
    resets: int
    touched: np.ndarray
    reward_terms: dict[str, np.ndarray]
    rare_start: np.ndarray
    busy_s: float = 0.0
    cpu_s: float = 0.0
    transitions: list[Transition] | None = None
    penetrations: int = 0
    ended: np.ndarray | None = None


COLLECTOR_NICE = 10
"""Niceness of the collection workers. The learner's update is the longer half of an iteration
on two cores, so it must not share its core with a worker: at nice 10 the workers take what the
learner leaves (on a machine with a core per process this changes nothing)."""


def _derived_seeds(seed: int, iteration: int, workers: int) -> list[tuple[int, int]]:
    """(environment seed, torch seed) of each worker for a pipeline started at ``iteration``."""
    children = np.random.SeedSequence([seed, iteration]).spawn(workers)
    return [tuple(int(v) for v in child.generate_state(2, np.uint32)) for child in children]


class CorrelatedNoise:
    """Temporally correlated exploration (``ppo.noise_correlation``): the action is μ(s_t) + σ ε_t
    with ε_t = ρ ε_{t−1} + √(1 − ρ²) ξ_t, ξ_t ~ N(0, I), per arm and joint, restarted from a fresh
    ξ when a rollout ends. Each ε_t is N(0, I), so every action is still a draw from
    π(·|s_t) = N(μ(s_t), σ²) and PPO's log-probabilities stand; successive draws are correlated, so
    over T steps the commanded velocities wander by about σ √(T (1 + ρ)/(1 − ρ)) instead of σ √T,
    so larger deviations from the policy's path are explored (measured on the Jaco, σ = 0.25, 0.42 s:
    the hand ends a median 0.38 cm off the deterministic path with white noise, 1.0 cm with
    ρ = 0.95). The same idea as gSDE (Raffin et al. 2021) and pink noise (Eberhard et al. 2023), in
    its simplest form."""

    def __init__(self, rho: float) -> None:
        self.rho = rho
        self.epsilon: torch.Tensor | None = None

    def draw(self, shape: tuple[int, int]) -> torch.Tensor:
        fresh = torch.randn(shape)
        if self.epsilon is None:
            self.epsilon = fresh
        else:
            self.epsilon = self.rho * self.epsilon + (1.0 - self.rho**2) ** 0.5 * fresh
        return self.epsilon

    def restart(self, ended: torch.Tensor) -> None:
        """Arms whose rollout ended start their next one from a fresh draw."""
        if self.epsilon is not None and bool(ended.any()):
            self.epsilon[ended] = torch.randn(int(ended.sum()), self.epsilon.shape[1])

    def reset(self) -> None:
        self.epsilon = None


def _collect_worker(conn: Connection, spec: EnvSpec, actor: torch.nn.Module, env_seed: int, torch_seed: int,
                    noise_correlation: float = 0.0) -> None:
    """A collection worker: builds its block's environment, then serves ``collect``, ``restart``
    and ``close``. Signals are the learner's to handle (it stops the run and then this worker), so
    SIGINT and SIGTERM are ignored here."""
    ignore_stop_signals()
    os.nice(COLLECTOR_NICE)
    torch.set_num_threads(1)
    torch.manual_seed(torch_seed)
    env = ReachingEnv(spec.robot, spec.env, spec.reward, spec.region, seed=env_seed, obstacles=spec.obstacles,
                      obstacle_region=spec.obstacle_region, pose=spec.pose)
    noise = CorrelatedNoise(noise_correlation) if noise_correlation > 0 else None
    recorded: list[Transition] = []
    conn.send(("ready", None))
    try:
        while True:
            command, *args = conn.recv()
            if command == "collect":
                state, region, steps, record = args
                actor.load_state_dict(state)
                env.set_region(region)
                if record:
                    env.add_listener(recorded.append)
                try:
                    block = _collect(env, actor, steps, noise)
                finally:
                    if record:
                        env.remove_listener(recorded.append)
                conn.send(("ok", replace(block, transitions=recorded) if record else block))
                recorded = []
            elif command == "restart":
                env_seed, torch_seed = args
                torch.manual_seed(torch_seed)
                env.restart(seed=env_seed)
                if noise is not None:
                    noise.reset()
                conn.send(("ok", None))
            elif command == "close":
                break
    except EOFError:
        pass
    finally:
        env.close()
        conn.close()


def _collect(env: ReachingEnv, actor: torch.nn.Module, steps: int, noise: CorrelatedNoise | None = None
             ) -> CollectedBlock:
    """Run ``steps`` control steps of ``env`` with the stochastic ``actor`` (rsl-rl's ``act``), its
    noise drawn by ``noise`` if given."""
    start, start_cpu = time.perf_counter(), time.process_time()
    n, a = env.num_envs, env.num_actions
    obs = env.get_observations()["policy"]
    observations = np.empty((steps + 1, n, obs.shape[1]), dtype=np.float32)
    actions = np.empty((steps, n, a), dtype=np.float32)
    log_prob = np.empty((steps, n), dtype=np.float32)
    rewards = np.empty((steps, n), dtype=np.float32)
    dones = np.empty((steps, n), dtype=bool)
    ended = np.empty((steps, n), dtype=bool)
    time_outs = np.empty((steps, n), dtype=np.float32)
    actor.train()
    with torch.inference_mode():
        for t in range(steps):
            observations[t] = obs.numpy()
            batch = TensorDict({"policy": obs}, batch_size=[n])
            if noise is None:
                action = actor(batch, stochastic_output=True)
            else:
                actor.distribution.update(actor.mlp(actor.get_latent(batch)))
                action = actor.distribution.mean + actor.distribution.std * noise.draw((n, a))
            log_prob[t] = actor.get_output_log_prob(action).numpy()
            actions[t] = action.numpy()
            next_obs, reward, done, extras = env.step(action)
            check_nan(next_obs, reward, done)
            rewards[t], dones[t], time_outs[t] = reward.numpy(), done.numpy().astype(bool), extras["time_outs"].numpy()
            ended[t] = env.last_ended
            if noise is not None:
                noise.restart(done.bool())
            obs = next_obs["policy"]
    observations[steps] = obs.numpy()
    rollouts = env.drain_ended()
    return CollectedBlock(observations, actions, log_prob, rewards, dones, time_outs, rollouts.error, rollouts.resets,
                          rollouts.touched, {k: np.asarray(v).copy() for k, v in env.last_terms.items()},
                          rollouts.rare_start, time.perf_counter() - start, time.process_time() - start_cpu,
                          penetrations=rollouts.penetrations, ended=ended)


def truncated_trace_advantages(rewards: torch.Tensor, values: torch.Tensor, last_values: torch.Tensor,
                               dones: torch.Tensor, weights: torch.Tensor, gamma: float, lam: float
                               ) -> torch.Tensor:
    """Advantages A_t of the actions of a rollout collected by θ_k−1, as estimates for θ_k: GAE
    whose trace is cut at each later action by c_t = min(1, w_t), w_t = π_θk(a_t|s_t) / π_θk−1(a_t|s_t),

        A_t = δ_t + γλ (1 − d_t) c_{t+1} A_{t+1},   δ_t = r_t + γ (1 − d_t) V(s_{t+1}) − V(s_t),

    V-trace's truncated traces (Espeholt et al. 2018, eq. 1) in GAE form; V(s_t) + c_t A_t is then
    V-trace's value target v_t with ρ̄ = c̄ = 1. Weights of at least 1 give rsl-rl's GAE. Shapes as in
    rsl-rl's storage: (T, N, 1), ``last_values`` (N, 1), ``weights`` (T, N)."""
    traces = weights.clamp(max=1.0).unsqueeze(-1)
    advantages = torch.zeros_like(values)
    following, next_values, next_trace = torch.zeros_like(last_values), last_values, traces[-1]
    for step in reversed(range(values.shape[0])):
        not_terminal = 1.0 - dones[step].float()
        delta = rewards[step] + not_terminal * gamma * next_values - values[step]
        following = delta + not_terminal * gamma * lam * next_trace * following
        advantages[step] = following
        next_values, next_trace = values[step], traces[step]
    return advantages


def _in_step_order(blocks: list[tuple[int, CollectedBlock]], values: list[np.ndarray]) -> np.ndarray:
    """Per-rollout values of several blocks (each in its environment's order: by step, then arm)
    in the order one environment of all the arms would give: by step, then arm. Only rollouts
    that ended with an error count (``ReachingEnv.last_ended``: not those a penetration cut)."""
    steps, arms = [], []
    for start, block in blocks:
        t, r = np.nonzero(block.ended)
        steps.append(t)
        arms.append(r + start)
    order = np.lexsort((np.concatenate(arms), np.concatenate(steps)))
    return np.concatenate(values)[order]


def _standardised(advantages: torch.Tensor) -> torch.Tensor:
    """Advantages at mean 0 and std 1, as rsl-rl's ``PPO.compute_returns`` leaves them."""
    return (advantages - advantages.mean()) / (advantages.std() + 1e-8)


def _launching_after(batches: Iterator, count: int, launch: Callable[[], None]) -> Iterator:
    """The mini-batches of ``batches``, with ``launch()`` called once when the consumer asks for the
    one after the first ``count``: in rsl-rl's ``PPO.update`` loop, after the optimiser has stepped on
    those ``count`` (``ppo.overlap_launch_epoch`` epochs of mini-batches)."""
    for index, batch in enumerate(batches):
        if index == count:
            launch()
        yield batch


def _actor_epochs(alg: PPO) -> tuple[list, list[list[float]], float, float]:
    """The actor's part of rsl-rl's ``PPO.update``: its mini-batches, the learning rates they were
    stepped at, and the summed surrogate loss and entropy."""
    batches, rates = [], []
    surrogate_sum = entropy_sum = 0.0
    for batch in alg.storage.mini_batch_generator(alg.num_mini_batches, alg.num_learning_epochs):
        size = batch.observations.batch_size[0]
        if alg.normalize_advantage_per_mini_batch:
            with torch.no_grad():
                batch.advantages = _standardised(batch.advantages)
        alg.actor(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[0], stochastic_output=True)
        log_prob = alg.actor.get_output_log_prob(batch.actions)
        params = tuple(p[:size] for p in alg.actor.output_distribution_params)
        entropy = alg.actor.output_entropy[:size]
        if alg.desired_kl is not None and alg.schedule == "adaptive":
            with torch.inference_mode():
                kl_mean = torch.mean(alg.actor.get_kl_divergence(batch.old_distribution_params, params))
                if kl_mean > alg.desired_kl * 2.0:
                    alg.learning_rate = max(1e-5, alg.learning_rate / 1.5)
                elif kl_mean < alg.desired_kl / 2.0 and kl_mean > 0.0:
                    alg.learning_rate = min(1e-2, alg.learning_rate * 1.5)
                for group in alg.optimizer.param_groups:
                    group["lr"] = alg.learning_rate
        rates.append([group["lr"] for group in alg.optimizer.param_groups])
        ratio = torch.exp(log_prob - torch.squeeze(batch.old_actions_log_prob))
        surrogate = -torch.squeeze(batch.advantages) * ratio
        surrogate_clipped = -torch.squeeze(batch.advantages) * torch.clamp(ratio, 1.0 - alg.clip_param,
                                                                           1.0 + alg.clip_param)
        surrogate_loss = torch.max(surrogate, surrogate_clipped).mean()
        loss = surrogate_loss - alg.entropy_coef * entropy.mean()
        alg.optimizer.zero_grad()
        if loss.requires_grad:      # not while training.critic_warmup holds the actor
            loss.backward()
            torch.nn.utils.clip_grad_norm_(alg.actor.parameters(), alg.max_grad_norm)
            alg.optimizer.step()
        surrogate_sum += surrogate_loss.item()
        entropy_sum += entropy.mean().item()
        batches.append(batch)
    return batches, rates, surrogate_sum, entropy_sum


def _critic_epochs(alg: PPO, batches: list, rates: list[list[float]]) -> float:
    """The critic's part of rsl-rl's ``PPO.update`` on the actor's mini-batches, each stepped at the
    rate the actor's was; returns the summed value loss."""
    value_sum = 0.0
    for batch, rate in zip(batches, rates):
        values = alg.critic(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[1])
        if alg.use_clipped_value_loss:
            value_clipped = batch.values + (values - batch.values).clamp(-alg.clip_param, alg.clip_param)
            value_loss = torch.max((values - batch.returns).pow(2), (value_clipped - batch.returns).pow(2)).mean()
        else:
            value_loss = (batch.returns - values).pow(2).mean()
        for group, lr in zip(alg.optimizer.param_groups, rate):
            group["lr"] = lr
        alg.optimizer.zero_grad()
        (alg.value_loss_coef * value_loss).backward()
        torch.nn.utils.clip_grad_norm_(alg.critic.parameters(), alg.max_grad_norm)
        alg.optimizer.step()
        value_sum += value_loss.item()
    return value_sum


def update_actor_then_critic(alg: PPO, between: Callable[[], None], actor_threads: int | None = None
                             ) -> dict[str, float]:
    """rsl-rl's ``PPO.update`` in two parts, with ``between()`` called when the actor is θ_{k+1}.

    The parts touch disjoint parameters: rsl-rl clips the actor's and the critic's gradients each on
    its own norm, Adam is elementwise, the value loss reaches only the critic and the surrogate and
    entropy only the actor. What joins them is the mini-batch order and the learning rate that the
    adaptive-KL rule sets from the actor's KL before each step. So the actor's epochs run first,
    recording both; its normaliser moves as at the end of ``PPO.update``; ``between()`` runs (the next
    rollout is launched with the new actor); then the critic's epochs replay the same mini-batches at
    the same rates, and its normaliser moves. The parameters, optimiser state and losses are
    ``PPO.update``'s to the last bit (``tests/test_overlap.py``); only feed-forward models without RND,
    symmetry, mixed precision or several GPUs, as the suites build them. ``actor_threads``: torch
    threads for the actor's part (None: as set; other than the critic's, the last digits differ)."""
    if alg.rnd or alg.symmetry or alg.use_mixed_precision or alg.is_multi_gpu \
            or alg.actor.is_recurrent or alg.critic.is_recurrent:
        raise ValueError("the two-part update needs feed-forward models without RND, symmetry, "
                         "mixed precision or several GPUs")
    threads = torch.get_num_threads()
    torch.set_num_threads(actor_threads or threads)
    try:
        batches, rates, surrogate_sum, entropy_sum = _actor_epochs(alg)
    finally:
        torch.set_num_threads(threads)
    obs = alg.storage.observations.flatten(0, 1)
    alg.actor.update_normalization(obs)
    between()
    value_sum = _critic_epochs(alg, batches, rates)
    alg.critic.update_normalization(obs)
    alg.storage.clear()
    count = max(1, len(batches))
    return {"value": value_sum / count, "surrogate": surrogate_sum / count, "entropy": entropy_sum / count}


@dataclass
class _Rollout:
    """The blocks of one rollout put together along the arm axis (torch, float32)."""

    observations: torch.Tensor
    actions: torch.Tensor
    behaviour_log_prob: torch.Tensor
    rewards: torch.Tensor
    dones: torch.Tensor
    time_outs: torch.Tensor


class OverlapTrainer:
    """Rollout k+1 collected by θ_k in ``workers`` processes while the learner updates on rollout k."""

    def __init__(self, learner: Learner, spec: EnvSpec, ppo: PPOConfig, workers: int, seed: int,
                 final_region: Region | None = None) -> None:
        """``ppo`` gives the rollout length and how the lag is taken (``overlap_weight_clip``,
        ``overlap_ratio``, ``overlap_renormalize``, ``noise_correlation``, ``overlap_from``);
        ``learner`` was built from the same settings. ``final_region`` is the curriculum's last
        region (``ppo.overlap_from: final_region`` overlaps from there on; None: the first region)."""
        num_robots = spec.env.num_robots
        workers = max(1, min(workers, num_robots))
        bounds = np.linspace(0, num_robots, workers + 1).round().astype(int)
        self.blocks = [(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
        self.learner = learner
        self.spec = spec
        self.seed = seed
        self.ppo = ppo
        self.final_region = spec.region if final_region is None else final_region
        self.region = spec.region
        self.num_envs = num_robots
        self._listeners: list[Callable[[Transition], None]] = []
        self._in_flight: dict | None = None
        self._ready: list[tuple[int, CollectedBlock]] | None = None
        self.last_behaviour_state: dict | None = None
        self.last_busy_s: list[float] = []
        self.last_cpu_s: list[float] = []
        self.last_weights: torch.Tensor | None = None
        ctx = mp.get_context("spawn")
        actor = copy.deepcopy(learner.alg.get_policy())
        self._conns: list[Connection] = []
        self._procs = []
        for (a, b), (env_seed, torch_seed) in zip(self.blocks, _derived_seeds(seed, 0, workers)):
            block_spec = EnvSpec(spec.robot, spec.env.model_copy(update={"num_robots": b - a, "workers": 1}),
                                 spec.reward, spec.region, spec.obstacles, spec.obstacle_region, spec.pose)
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_collect_worker,
                               args=(child, block_spec, actor, env_seed, torch_seed, ppo.noise_correlation),
                               daemon=True)
            with stop_signals_blocked():
                proc.start()
            child.close()
            self._conns.append(parent)
            self._procs.append(proc)
        try:
            for conn in self._conns:
                self._receive(conn)
        except BaseException:
            self.close()        # the others ignore SIGTERM: left running, they would hang the exit
            raise

    @property
    def lagged(self) -> bool:
        """Whether the next rollout is launched before the update (``ppo.policy_lag`` 1, and with
        ``ppo.overlap_from: final_region`` only once the current region is the curriculum's final one)."""
        return self.ppo.policy_lag == 1 and (self.ppo.overlap_from == "start" or self.region == self.final_region)

    # --- the pipeline -----------------------------------------------------------------------
    def _receive(self, conn: Connection):
        try:
            _, payload = conn.recv()
        except EOFError:
            raise RuntimeError("a collection worker process died") from None
        return payload

    def _launch(self) -> None:
        """Start the next rollout with the current policy θ (and the current region)."""
        state = {k: v.detach().clone() for k, v in self.learner.alg.get_policy().state_dict().items()}
        record = bool(self._listeners)
        for conn in self._conns:
            conn.send(("collect", state, self.region, self.ppo.num_steps_per_env, record))
        self._in_flight = state

    def collect(self) -> RolloutOutcome:
        """Wait for the rollout in flight (start one with θ if none is) and read what the
        curriculum needs of it; the rest waits for :meth:`update`, after the next launch."""
        if self._in_flight is None:
            self._launch()
        start = time.perf_counter()
        parts = [(a, self._receive(conn)) for (a, _), conn in zip(self.blocks, self._conns)]
        waited = time.perf_counter() - start
        self.last_behaviour_state, self._in_flight = self._in_flight, None
        self._ready = parts
        blocks = [block for _, block in parts]
        errors = _in_step_order(parts, [b.errors for b in blocks])
        touched = _in_step_order(parts, [b.touched for b in blocks]) if any(len(b.touched) for b in blocks) \
            else np.zeros(len(errors), dtype=bool)
        terms = {k: np.concatenate([b.reward_terms[k] for b in blocks]) for k in blocks[0].reward_terms}
        self.last_busy_s = [b.busy_s for b in blocks]
        self.last_cpu_s = [b.cpu_s for b in blocks]
        rare = _in_step_order(parts, [b.rare_start for b in blocks])
        return RolloutOutcome(errors, sum(b.resets for b in blocks), touched, _terms_mean(terms), waited, rare,
                              sum(b.penetrations for b in blocks))

    def _assemble(self, blocks: list[CollectedBlock]) -> _Rollout:
        """The blocks joined along the arm axis; their transitions go to the listeners."""
        if blocks[0].transitions is not None:
            for step in zip(*(b.transitions for b in blocks)):
                merged = merge_transitions(list(step))
                for listener in self._listeners:
                    listener(merged)

        def cat(name: str) -> torch.Tensor:
            return torch.from_numpy(np.concatenate([getattr(b, name) for b in blocks], axis=1))

        return _Rollout(cat("observations"), cat("actions"), cat("log_prob"), cat("rewards"), cat("dones"),
                        cat("time_outs"))

    def update(self) -> dict[str, float]:
        """Start rollout k+1 with θ_k, then log rollout k and update θ_k → θ_{k+1} on it (see
        the module docstring for what the lag changes). With ``ppo.policy_lag: 0`` rollout k+1 is
        launched with θ_{k+1}'s actor once the actor's part of the update is done, and collected while the
        critic's part runs (:func:`update_actor_then_critic`: no lag, the numbers of the update in one
        piece); so too before the final region with ``ppo.overlap_from: final_region``. With
        ``ppo.overlap_launch_epoch: e`` it is launched inside rsl-rl's update, once e epochs of
        mini-batches have stepped the optimiser (the normaliser still θ_k's: it moves at the end)."""
        blocks = [block for _, block in self._ready]
        self._ready = None
        if self.lagged and not self.ppo.overlap_launch_epoch:
            self._launch()
        rollout = self._assemble(blocks)
        alg = self.learner.alg
        alg.train_mode()
        steps, n = rollout.actions.shape[:2]
        with torch.inference_mode():
            flat = TensorDict({"policy": rollout.observations[:steps].reshape(steps * n, -1)}, batch_size=[steps * n])
            values = alg.critic(flat).reshape(steps, n, 1)
            actor = alg.actor
            actor.distribution.update(actor.mlp(actor.get_latent(flat)))
            log_prob = actor.get_output_log_prob(rollout.actions.reshape(steps * n, -1)).reshape(steps, n)
            params = tuple(p.reshape(steps, n, -1) for p in actor.output_distribution_params)
            st = alg.storage
            st.observations["policy"].copy_(rollout.observations[:steps])
            st.actions.copy_(rollout.actions)
            st.rewards.copy_((rollout.rewards + alg.gamma * values.squeeze(-1) * rollout.time_outs).unsqueeze(-1))
            st.dones.copy_(rollout.dones.unsqueeze(-1))
            st.values.copy_(values)
            st.distribution_params = tuple(p.clone() for p in params)
            st.step = steps
            last_obs = TensorDict({"policy": rollout.observations[steps]}, batch_size=[n])
            weights = torch.exp(log_prob - rollout.behaviour_log_prob)
            if self.ppo.overlap_trace:
                traced = truncated_trace_advantages(st.rewards, st.values, alg.critic(last_obs), st.dones,
                                                    weights, alg.gamma, alg.lam)
                st.returns = st.values + weights.clamp(max=1.0).unsqueeze(-1) * traced
                st.advantages = traced if alg.normalize_advantage_per_mini_batch else _standardised(traced)
            else:
                alg.compute_returns(last_obs)
            if self.ppo.overlap_ratio == "behaviour":
                st.actions_log_prob.copy_(rollout.behaviour_log_prob.unsqueeze(-1))
                self.last_weights = torch.ones_like(log_prob)
            else:
                st.actions_log_prob.copy_(log_prob.unsqueeze(-1))
                self.last_weights = weights.clamp(max=self.ppo.overlap_weight_clip)
                st.advantages = st.advantages * self.last_weights.unsqueeze(-1)
                if self.ppo.overlap_renormalize:
                    st.advantages = _standardised(st.advantages)
        if not self.lagged:
            return update_actor_then_critic(alg, self._launch, self.ppo.actor_update_threads)
        if not self.ppo.overlap_launch_epoch:
            return alg.update()
        batches = st.mini_batch_generator
        st.mini_batch_generator = lambda count, epochs: _launching_after(
            batches(count, epochs), self.ppo.overlap_launch_epoch * count, self._launch)
        try:
            return alg.update()
        finally:
            del st.mini_batch_generator

    # --- what the run controls ------------------------------------------------------------
    def set_region(self, region: Region) -> None:
        """Draw the goals of the rollouts launched from now on from ``region`` (and overlap them
        from now on if ``ppo.overlap_from`` waited for it)."""
        self.region = region

    def add_listener(self, listener: Callable[[Transition], None]) -> None:
        self._listeners.append(listener)

    def remove_listener(self, listener: Callable[[Transition], None]) -> None:
        self._listeners.remove(listener)

    def rng_state(self) -> dict:
        return {}

    def resume(self, state: dict, iteration: int) -> None:
        """Continue after a checkpoint: every arm back at home, each worker's generators derived
        from (seed, iteration), and the pipeline restarted with the checkpoint's policy."""
        self._drain()
        for conn, seeds in zip(self._conns, _derived_seeds(self.seed, iteration, len(self._conns))):
            conn.send(("restart", *seeds))
        for conn in self._conns:
            self._receive(conn)

    def _drain(self) -> None:
        if self._in_flight is not None:
            for conn in self._conns:
                self._receive(conn)
            self._in_flight = None

    def close(self) -> None:
        """Stop the workers; a rollout in flight is received first (so that no worker blocks on
        a full pipe) and dropped."""
        try:
            self._drain()
        except RuntimeError:
            pass
        for conn in self._conns:
            try:
                conn.send(("close",))
            except (BrokenPipeError, OSError):
                pass
        for proc in self._procs:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.kill()         # it ignores SIGTERM (see the worker loop)
        for conn in self._conns:
            conn.close()
        self._conns, self._procs = [], []
