"""The overlapped trainer (``ppo.overlap``): one update of policy lag, determinism, resume, and
the synchronous path still reproducing the committed run."""

from __future__ import annotations

import copy
import shutil

import numpy as np
import pandas as pd
import pytest
import torch
from conftest import ROOT
from tensordict import TensorDict

from bench import training
from bench.cli import main
from bench.suite import load_suite, parse_suite
from bench.trainer import Trainer
from bench.training import CorrelatedNoise, OverlapTrainer, _in_step_order, truncated_trace_advantages
from jailer.curriculum import CurriculumRule, CurriculumState, counted_errors

SMOKE = ROOT / "suites" / "smoke.yaml"
OVERLAP_TEXT = SMOKE.read_text().replace(
    "ppo: {num_steps_per_env: 16, num_mini_batches: 2, num_learning_epochs: 2, overlap: false}",
    "ppo: {num_steps_per_env: 16, num_mini_batches: 2, num_learning_epochs: 2, policy_lag: 1, overlap: true}",
).replace("workers: 0", "workers: 2")
"""The smoke suite with the lagged overlap (``policy_lag: 1``, not the default); the tests below add
settings before the closing brace or replace the lag."""

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def overlap_suite(tmp_path_factory):
    path = tmp_path_factory.mktemp("overlap") / "smoke_overlap.yaml"
    assert "overlap: true" in OVERLAP_TEXT
    path.write_text(OVERLAP_TEXT)
    return path


@pytest.fixture(scope="module")
def overlap_run(overlap_suite, tmp_path_factory):
    out = tmp_path_factory.mktemp("overlap_run") / "run"
    assert main(["run", str(overlap_suite), "--out", str(out)]) == 0
    return out


def _under(actor_state: dict, run: Trainer, observations: torch.Tensor, actions: torch.Tensor
           ) -> tuple[torch.Tensor, torch.Tensor]:
    """log π(a|s) of a rollout's actions (T, B) and the action means (T, B, A) under an actor state
    (the learner's actor, restored after)."""
    actor = run.learner.alg.get_policy()
    saved = {k: v.clone() for k, v in actor.state_dict().items()}
    actor.load_state_dict(actor_state)
    with torch.inference_mode():
        flat = TensorDict({"policy": observations.reshape(-1, observations.shape[-1])},
                          batch_size=[observations.shape[0] * observations.shape[1]])
        mean = actor.mlp(actor.get_latent(flat))
        actor.distribution.update(mean)
        log_prob = actor.get_output_log_prob(actions.reshape(-1, actions.shape[-1])).reshape(actions.shape[:2])
    actor.load_state_dict(saved)
    return log_prob, mean.reshape(*actions.shape[:2], -1)


def _log_prob(actor_state: dict, run: Trainer, observations: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    return _under(actor_state, run, observations, actions)[0]


def test_update_k_learns_from_a_batch_collected_by_the_policy_before(tmp_path):
    """θ_k updates on rollout k, whose stored log-probabilities are those of θ_{k−1} (and not θ_k's),
    while rollout k+1 is already being collected with θ_k."""
    suite = parse_suite(OVERLAP_TEXT)
    run = Trainer(suite, OVERLAP_TEXT, tmp_path / "run", echo=lambda _: None)
    try:
        trainer = run.iterations
        assert isinstance(trainer, OverlapTrainer)
        policies = []
        for k in range(4):
            policies.append({key: v.clone() for key, v in run.learner.alg.get_policy().state_dict().items()})
            trainer.collect()
            behaviour = trainer.last_behaviour_state
            expected = policies[max(0, k - 1)]
            assert all(torch.equal(behaviour[key], expected[key]) for key in expected)
            blocks = [block for _, block in trainer._ready]
            obs = torch.from_numpy(np.concatenate([b.observations[:-1] for b in blocks], axis=1))
            actions = torch.from_numpy(np.concatenate([b.actions for b in blocks], axis=1))
            stored = torch.from_numpy(np.concatenate([b.log_prob for b in blocks], axis=1))
            torch.testing.assert_close(stored, _log_prob(expected, run, obs, actions), rtol=1e-5, atol=1e-5)
            if k >= 2:
                current = _log_prob(policies[k], run, obs, actions)
                assert (stored - current).abs().max() > 1e-3
            trainer.update()
            if k >= 2:
                # the importance weights are π_θk / π_θk−1 on those samples, truncated
                weights = trainer.last_weights
                torch.testing.assert_close(
                    weights, torch.exp(_log_prob(policies[k], run, obs, actions) - stored).clamp(max=2.0),
                    rtol=1e-5, atol=1e-5)
            assert trainer._in_flight is not None
            in_flight = trainer._in_flight
            assert all(torch.equal(in_flight[key], policies[k][key]) for key in in_flight)
    finally:
        run.close()


def test_policy_lag_zero_collects_each_rollout_with_the_policy_updated_on_it(tmp_path):
    """``ppo.policy_lag: 0``: rollout k+1 is launched inside update k once the actor is θ_{k+1}, so
    θ_k both collects rollout k and is updated on it, and every importance weight is 1."""
    text = OVERLAP_TEXT.replace("policy_lag: 1, overlap: true}", "policy_lag: 0, overlap: true, actor_update_threads: 1}")
    run = Trainer(parse_suite(text), text, tmp_path / "run", echo=lambda _: None)
    try:
        trainer = run.iterations
        for _ in range(3):
            current = {key: v.clone() for key, v in run.learner.alg.get_policy().state_dict().items()}
            trainer.collect()
            assert all(torch.equal(trainer.last_behaviour_state[key], current[key]) for key in current)
            trainer.update()
            updated = run.learner.alg.get_policy().state_dict()
            assert all(torch.equal(trainer._in_flight[key], updated[key]) for key in updated)
            assert not all(torch.equal(updated[key], current[key]) for key in current)
            torch.testing.assert_close(trainer.last_weights, torch.ones_like(trainer.last_weights),
                                       rtol=1e-4, atol=1e-4)
    finally:
        run.close()


def _learner_state(alg) -> dict[str, torch.Tensor]:
    """Every tensor an update moves: both models (with their normalisers) and Adam's moments."""
    state = {f"actor.{k}": v for k, v in alg.actor.state_dict().items()}
    state |= {f"critic.{k}": v for k, v in alg.critic.state_dict().items()}
    for index, moments in alg.optimizer.state_dict()["state"].items():
        state |= {f"adam.{index}.{k}": v for k, v in moments.items()}
    return state


@pytest.mark.parametrize("actor_threads", [1, 2])
def test_the_update_in_two_parts_is_rsl_rls_update(tmp_path, monkeypatch, actor_threads):
    """The unlagged pipeline's update (the actor's epochs, the launch of the next rollout, then the
    critic's beside it) leaves the models, normalisers, Adam's moments, learning rate and losses of
    rsl-rl's ``PPO.update`` on the same storage: to the last bit with the actor's part on the
    critic's one thread, to float32 rounding with two; and the rollout is launched with the actor
    the update ends with."""
    text = OVERLAP_TEXT.replace("policy_lag: 1, overlap: true}",
                                f"policy_lag: 0, overlap: true, actor_update_threads: {actor_threads}}}")
    run = Trainer(parse_suite(text), text, tmp_path / "run", echo=lambda _: None)
    two_parts = training.update_actor_then_critic
    compared = []

    def against_rsl_rl(alg, between, threads):
        reference = copy.deepcopy(alg)
        rng = torch.get_rng_state()
        launched = {}
        losses = two_parts(alg, lambda: (launched.update(alg.actor.state_dict()), between()), threads)
        torch.set_rng_state(rng)
        expected = reference.update()
        got, want = _learner_state(alg), _learner_state(reference)
        assert got.keys() == want.keys()
        for key in want:
            if actor_threads == 1:
                assert torch.equal(got[key], want[key]), key
            else:
                torch.testing.assert_close(got[key], want[key], rtol=1e-4, atol=1e-6, msg=key)
        assert all(torch.equal(launched[k], v) for k, v in alg.actor.state_dict().items())
        assert alg.learning_rate == reference.learning_rate
        if actor_threads == 1:
            assert losses == expected
        compared.append(alg.learning_rate)
        return losses

    monkeypatch.setattr(training, "update_actor_then_critic", against_rsl_rl)
    try:
        for _ in range(4):
            run.iterations.collect()
            run.iterations.update()
    finally:
        run.close()
    assert len(compared) == 4 and len(set(compared)) > 1      # the adaptive rate moved in between


def test_overlap_from_the_final_region_lags_only_there(tmp_path):
    """``ppo.overlap_from: final_region``: before the curriculum's final region, rollout k+1 is
    launched inside update k with θ_{k+1}'s actor (weights 1); from the final region on, before it,
    with θ_k; and a switch back to an earlier region ends the lag again."""
    text = OVERLAP_TEXT.replace("overlap: true}", "overlap: true, overlap_from: final_region}")
    suite = parse_suite(text)
    run = Trainer(suite, text, tmp_path / "run", echo=lambda _: None)
    try:
        trainer = run.iterations
        for k, region in enumerate([0, 0, -1, -1, 0]):
            trainer.set_region(suite.regions[region])
            before = {key: v.clone() for key, v in run.learner.alg.get_policy().state_dict().items()}
            trainer.collect()
            if k == 1:
                torch.testing.assert_close(trainer.last_weights, torch.ones_like(trainer.last_weights),
                                           rtol=1e-4, atol=1e-4)
            trainer.update()
            launched_with = before if region == -1 else run.learner.alg.get_policy().state_dict()
            assert all(torch.equal(trainer._in_flight[key], launched_with[key]) for key in launched_with)
    finally:
        run.close()


def test_a_later_launch_collects_with_the_policy_after_those_epochs(tmp_path):
    """``ppo.overlap_launch_epoch: 1`` (of 2 epochs): rollout k+1 is launched inside update k, with
    the actor one epoch of mini-batches from θ_k has (a copy of the learner updated for one epoch on
    the same storage and random state) and θ_k's normaliser, so neither θ_k nor θ_{k+1}."""
    text = OVERLAP_TEXT.replace("overlap: true}", "overlap: true, overlap_launch_epoch: 1}")
    run = Trainer(parse_suite(text), text, tmp_path / "run", echo=lambda _: None)
    alg = run.learner.alg
    full_update, after_one_epoch = alg.update, []

    def update_after_one_epoch_of_it():
        """One epoch first (too few mini-batches to launch), its actor kept, then all put back."""
        saved = [copy.deepcopy(part.state_dict()) for part in (alg.actor, alg.critic, alg.optimizer)]
        rate, random_state = alg.learning_rate, torch.get_rng_state()
        alg.num_learning_epochs = 1
        full_update()
        after_one_epoch.append(policy())
        for part, state in zip((alg.actor, alg.critic, alg.optimizer), saved):
            part.load_state_dict(state)
        alg.num_learning_epochs, alg.learning_rate, alg.storage.step = 2, rate, run.iterations.ppo.num_steps_per_env
        for group in alg.optimizer.param_groups:
            group["lr"] = rate
        torch.set_rng_state(random_state)
        return full_update()

    def policy() -> dict:
        return {key: v.clone() for key, v in alg.get_policy().state_dict().items()}

    alg.update = update_after_one_epoch_of_it
    try:
        trainer = run.iterations
        for _ in range(3):
            before = policy()
            trainer.collect()
            trainer.update()
            after, in_flight = policy(), trainer._in_flight
            for key, value in in_flight.items():
                expected = before[key] if "normalizer" in key else after_one_epoch[-1][key]
                assert torch.equal(value, expected), key
            moved = [key for key in in_flight if "normalizer" not in key]
            assert not all(torch.equal(in_flight[key], before[key]) for key in moved)
            assert not all(torch.equal(in_flight[key], after[key]) for key in moved)
    finally:
        run.close()


def test_behaviour_ratio_learns_from_the_collected_log_probabilities(tmp_path):
    """``ppo.overlap_ratio: behaviour``: the update's ratio is taken against the log-probabilities
    θ_{k−1} stored at collection, with unit weights, while the KL of the adaptive rate is still taken
    from θ_k's action distribution."""
    text = OVERLAP_TEXT.replace("overlap: true}", "overlap: true, overlap_ratio: behaviour}")
    suite = parse_suite(text)
    assert suite.ppo.overlap_ratio == "behaviour"
    run = Trainer(suite, text, tmp_path / "run", echo=lambda _: None)
    try:
        trainer = run.iterations
        for k in range(3):
            current = {key: v.clone() for key, v in run.learner.alg.get_policy().state_dict().items()}
            trainer.collect()
            blocks = [block for _, block in trainer._ready]
            obs = torch.from_numpy(np.concatenate([b.observations[:-1] for b in blocks], axis=1))
            actions = torch.from_numpy(np.concatenate([b.actions for b in blocks], axis=1))
            stored = torch.from_numpy(np.concatenate([b.log_prob for b in blocks], axis=1))
            trainer.update()
            storage = run.learner.alg.storage
            assert torch.equal(storage.actions_log_prob.squeeze(-1), stored)
            assert torch.equal(trainer.last_weights, torch.ones_like(stored))
            if k >= 1:
                log_prob, mean = _under(current, run, obs, actions)
                assert (stored - log_prob).abs().max() > 1e-3
                torch.testing.assert_close(storage.distribution_params[0], mean)
    finally:
        run.close()


def _storages(folder, setting: str, iterations: int = 3):
    """The learner's storage after each of ``iterations`` overlapped updates of the smoke suite with
    one more ``ppo`` setting (the run is closed once the last is taken)."""
    text = OVERLAP_TEXT.replace("overlap: true}", f"overlap: true, {setting}}}")
    run = Trainer(parse_suite(text), text, folder, echo=lambda _: None)
    try:
        for _ in range(iterations):
            run.iterations.collect()
            run.iterations.update()
            yield run.learner.alg.storage
    finally:
        run.close()


def test_renormalized_weighted_advantages_have_the_synchronous_scale(tmp_path):
    """``ppo.overlap_renormalize``: the weighted advantages the update sees have mean 0 and std 1
    again (without it the weights change their spread)."""
    spreads = {}
    for renormalize in (False, True):
        *_, storage = _storages(tmp_path / str(renormalize), f"overlap_renormalize: {str(renormalize).lower()}")
        advantages = storage.advantages.squeeze(-1)
        spreads[renormalize] = float(advantages.std())
        if renormalize:
            assert abs(float(advantages.mean())) < 1e-5 and abs(spreads[True] - 1.0) < 1e-5
    assert abs(spreads[False] - 1.0) > 1e-3


def _random_rollout(steps: int = 12, arms: int = 5, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    rewards = torch.randn(steps, arms, 1, generator=g)
    values = torch.randn(steps, arms, 1, generator=g)
    last_values = torch.randn(arms, 1, generator=g)
    dones = torch.rand(steps, arms, 1, generator=g) < 0.15
    return rewards, values, last_values, dones


def test_traces_with_weights_of_at_least_one_are_rsl_rls_gae():
    """Where θ_k is at least as likely as θ_k−1 to take each action, nothing is cut: rsl-rl's own
    ``PPO.compute_returns`` gives the same returns."""
    from types import SimpleNamespace

    from rsl_rl.algorithms import PPO

    rewards, values, last_values, dones = _random_rollout()
    storage = SimpleNamespace(num_transitions_per_env=rewards.shape[0], rewards=rewards, values=values, dones=dones,
                              returns=torch.zeros_like(values))
    ppo = SimpleNamespace(storage=storage, critic=_Critic(last_values), gamma=0.99, lam=0.95,
                          normalize_advantage_per_mini_batch=True)
    PPO.compute_returns(ppo, None)
    weights = 1.0 + torch.rand(rewards.shape[:2], generator=torch.Generator().manual_seed(1))
    traced = truncated_trace_advantages(rewards, values, last_values, dones, weights, 0.99, 0.95)
    torch.testing.assert_close(values + traced, storage.returns)


class _Critic:
    """What ``PPO.compute_returns`` asks of a critic: the last values and its hidden state."""

    def __init__(self, last_values: torch.Tensor) -> None:
        self.last_values = last_values

    def __call__(self, obs) -> torch.Tensor:
        return self.last_values

    def get_hidden_state(self):
        return None

    def reset(self, hidden_state=None) -> None:
        pass


def test_a_weight_below_one_cuts_the_trace_in_proportion():
    """A_t = δ_t + γλ min(1, w_{t+1}) A_{t+1}: a later action θ_k would never take (w = 0) leaves
    A_t its one-step TD error, whatever the rewards after it; w = 0.5 halves what follows."""
    rewards, values, last_values, dones = _random_rollout()
    dones[:] = False
    gamma, lam, t = 0.99, 0.95, 5
    weights = torch.ones(rewards.shape[:2])
    weights[t + 1] = 0.0
    traced = truncated_trace_advantages(rewards, values, last_values, dones, weights, gamma, lam)
    delta = rewards[t] + gamma * values[t + 1] - values[t]
    torch.testing.assert_close(traced[t], delta)
    later = rewards.clone()
    later[t + 1:] += 10.0
    again = truncated_trace_advantages(later, values, last_values, dones, weights, gamma, lam)
    torch.testing.assert_close(again[: t + 1], traced[: t + 1])
    assert (again[t + 1:] - traced[t + 1:]).abs().min() > 1.0
    weights[t + 1] = 0.5
    half = truncated_trace_advantages(rewards, values, last_values, dones, weights, gamma, lam)
    torch.testing.assert_close(half[t], delta + gamma * lam * 0.5 * half[t + 1])


def test_overlap_trace_changes_the_returns_only_once_the_policies_differ(tmp_path):
    """``ppo.overlap_trace``: the first update, whose samples θ_0 collected for θ_0, has GAE's returns;
    the later ones, whose samples θ_k−1 collected for θ_k, have the cut traces' returns."""
    returns = {trace: [storage.returns.clone()
                       for storage in _storages(tmp_path / str(trace), f"overlap_trace: {str(trace).lower()}")]
               for trace in (False, True)}
    assert torch.equal(returns[False][0], returns[True][0])
    assert (returns[False][2] - returns[True][2]).abs().max() > 1e-4


def test_overlapped_runs_are_deterministic(overlap_suite, overlap_run, tmp_path):
    assert main(["run", str(overlap_suite), "--out", str(tmp_path / "again")]) == 0
    a = pd.read_csv(overlap_run / "train_log.csv").drop(columns=["wall_time_s"])
    b = pd.read_csv(tmp_path / "again" / "train_log.csv").drop(columns=["wall_time_s"])
    pd.testing.assert_frame_equal(a, b)
    wa = torch.load(overlap_run / "best.pt", weights_only=False)["actor_state_dict"]
    wb = torch.load(tmp_path / "again" / "best.pt", weights_only=False)["actor_state_dict"]
    assert all(torch.equal(wa[k], wb[k]) for k in wa)


def test_overlapped_run_logs_every_trained_step(overlap_run):
    """Every step of every rollout the updates learned from is in the MCAP logs, arms in order."""
    from bench.logging import inspect, to_dataframe

    files = sorted((overlap_run / "logs").glob("train_R*.mcap"))
    frame = pd.concat([to_dataframe(path) for path in files])
    assert len(frame) == 10 * 8 * 16 and all(inspect(p)["robots"] == 8 for p in files)
    log = pd.read_csv(overlap_run / "train_log.csv")
    assert int(frame["done"].sum()) == int(log["rollouts_ended"].sum())
    goal = frame[["goal_x", "goal_y", "goal_z"]].to_numpy()
    ee = frame[["end_effector_x", "end_effector_y", "end_effector_z"]].to_numpy()
    np.testing.assert_allclose(frame["error"], np.linalg.norm(goal - ee, axis=1), atol=1e-6)


def test_overlapped_resume_continues_and_is_deterministic(overlap_suite, overlap_run, tmp_path, capsys):
    runs = []
    for name in ("a", "b"):
        killed = tmp_path / name
        shutil.copytree(overlap_run, killed)
        shutil.copyfile(killed / "checkpoints" / "model_5.pt", killed / "checkpoints" / "last.pt")
        (killed / "checkpoints" / "model_10.pt").unlink()
        capsys.readouterr()
        assert main(["run", str(overlap_suite), "--out", str(killed), "--resume"]) == 0
        assert "at iteration 6" in capsys.readouterr().out
        log = pd.read_csv(killed / "train_log.csv")
        assert log["iteration"].tolist() == list(range(1, 11))
        pd.testing.assert_frame_equal(log.iloc[:5], pd.read_csv(overlap_run / "train_log.csv").iloc[:5])
        runs.append(log.drop(columns=["wall_time_s"]))
    pd.testing.assert_frame_equal(*runs)


def test_sync_path_reproduces_the_committed_runs_first_iterations():
    """The synchronous trainer on the suite of the first committed jaco_reach run (2.9 M steps,
    synchronous; its suite.yaml and first training-log rows are kept in tests/data) gives those
    rows: the adaptive learning rate to the bit, the action std and every reward term to 1e-6 of
    itself. The rows were recorded on another machine; on an AMD EPYC with AVX-512 (numpy 2.4.6,
    2026-12-20) the same code gives the learning rate and std to the bit and the reward terms within
    4e-8 of themselves (the simulation's floating point differs in its last digits between machines
    and the rollouts carry it), while any change to what the synchronous path computes (seeds, the
    order of draws, the update, the reward) moves them by far more than 1e-6."""
    suite, text = load_suite(ROOT / "tests" / "data" / "jaco_reach_sync_suite.yaml")
    assert not suite.ppo.overlap
    committed = pd.read_csv(ROOT / "tests" / "data" / "jaco_reach_sync_first_iterations.csv")
    run = Trainer(suite, text, ROOT / "runs" / "unused", echo=lambda _: None)
    try:
        for _, row in committed.iterrows():
            outcome = run.iterations.collect()
            run.iterations.update()
            assert run.learner.alg.learning_rate == row["learning_rate"]
            assert len(outcome.reward_terms) == 6
            std = float(run.learner.alg.get_policy().output_std.detach().mean())
            assert std == pytest.approx(row["action_std"], rel=1e-6, abs=0)
            for term, value in outcome.reward_terms.items():
                assert value == pytest.approx(row[f"reward_{term}"], rel=1e-6, abs=1e-12), term
    finally:
        run.close()


def test_blocks_errors_come_in_the_order_one_environment_gives():
    """Rollouts that end in two blocks of arms are ordered by step, then by arm, over all arms."""

    class Block:
        def __init__(self, ended):
            self.ended = np.asarray(ended, dtype=bool)

    first = Block([[1, 0], [0, 1]])     # arms 0, 1: arm 0 ends at step 0, arm 1 at step 1
    second = Block([[0, 1], [1, 0]])    # arms 2, 3: arm 3 ends at step 0, arm 2 at step 1
    values = [np.array([10.0, 11.0]), np.array([23.0, 22.0])]
    np.testing.assert_array_equal(_in_step_order([(0, first), (2, second)], values), [10.0, 23.0, 11.0, 22.0])
    # A rollout a penetration cut short (done, but no error drained) takes no place in the order.
    cut = Block([[0, 0], [1, 0]])       # arms 2, 3: arm 3 was cut at step 0, arm 2 ends at step 1
    np.testing.assert_array_equal(_in_step_order([(0, first), (2, cut)], [values[0], np.array([22.0])]),
                                  [10.0, 11.0, 22.0])


def test_curriculum_rule_advances_on_a_full_window_below_the_threshold():
    rule = CurriculumRule(num_regions=2, threshold_m=0.01, window_rollouts=4)
    state = CurriculumState()
    assert rule.observe(state, np.array([0.001, 0.002, 0.003])).event is None      # window not full
    reading = rule.observe(state, np.array([0.004]))
    assert reading.event == "advance" and state.region == 1 and state.window == []
    assert reading.mean_error == pytest.approx(0.0025) and reading.success_at_1cm == 1.0
    assert rule.observe(state, np.array([0.05, 0.0, 0.0, 0.0])).event is None       # mean 1.25 cm
    assert rule.observe(state, np.array([0.0])).event == "final" and state.final_region_passed
    assert rule.observe(state, np.array([0.0])).event is None and state.region == 1


def test_the_rule_counts_no_rare_start_and_knows_the_final_region():
    errors = np.array([0.01, 0.02, 0.03])
    np.testing.assert_array_equal(counted_errors(errors, np.array([False, True, False])), [0.01, 0.03])
    rule = CurriculumRule(num_regions=2)
    assert not rule.on_final_region(CurriculumState()) and rule.on_final_region(CurriculumState(region=1))


def test_correlated_noise_is_standard_normal_with_lag_one_correlation_rho_and_restarts_fresh():
    """ppo.noise_correlation: every ε_t is N(0, 1) (so each action is a draw from π(·|s_t)), successive
    draws correlate by ρ, and an arm whose rollout ended starts from a draw independent of its past."""
    torch.manual_seed(0)
    noise = CorrelatedNoise(0.9)
    draws = torch.stack([noise.draw((2000, 3)).clone() for _ in range(60)])   # (t, arm, joint)
    tail = draws[10:].reshape(-1)
    assert abs(float(tail.mean())) < 0.02 and abs(float(tail.std()) - 1.0) < 0.02
    lag1 = float((draws[1:] * draws[:-1]).mean())
    assert abs(lag1 - 0.9) < 0.02
    before = noise.draw((2000, 3)).clone()
    ended = torch.zeros(2000, dtype=torch.bool)
    ended[:1000] = True
    noise.restart(ended)
    after = noise.draw((2000, 3))
    assert abs(float((after[1000:] * before[1000:]).mean()) - 0.9) < 0.05
    restarted = (after[:1000] * before[:1000]).mean()
    assert abs(float(restarted)) < 0.05 and abs(float(after[:1000].std()) - 1.0) < 0.05


def test_correlated_noise_needs_the_overlapped_workers(tmp_path, capsys):
    text = (ROOT / "suites" / "smoke.yaml").read_text()
    suite = parse_suite(text)
    assert not suite.ppo.overlap
    path = tmp_path / "suite.yaml"
    path.write_text(text.replace("ppo: {", "ppo: {noise_correlation: 0.9, ", 1))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "ppo.noise_correlation" in err and "overlap" in err and "Traceback" not in err


def test_a_worker_with_correlated_noise_acts_mean_plus_std_times_the_noise(jaco):
    """_collect with CorrelatedNoise: each stored action minus the policy's mean, over its std, is
    the noise process (lag-1 correlation ρ), and the stored log-probabilities are those of the
    actions under N(μ, σ²)."""
    from bench.training import _collect
    from jailer.env import EnvConfig, ReachingEnv, RewardConfig, observation_size
    from jailer.policy import LayerwiseMLPModel
    from jailer.workspaces import PartialTorus

    region = PartialTorus(major_radius=0.45, minor_radius=0.15, angle_deg=90, center=(0, 0, 0.2755))
    env = ReachingEnv(jaco, EnvConfig(num_robots=64, workers=0, rollout_s=5.0), RewardConfig(), region, seed=0)
    obs = TensorDict({"policy": torch.zeros(1, observation_size(jaco))}, batch_size=[1])
    actor = LayerwiseMLPModel(obs, {"actor": ["policy"]}, "actor", 6, obs_normalization=False,
                              distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.3})
    torch.manual_seed(1)
    try:
        block = _collect(env, actor, 100, CorrelatedNoise(0.8))
    finally:
        env.close()
    assert not block.dones.any()
    with torch.no_grad():
        flat = TensorDict({"policy": torch.from_numpy(block.observations[:100].reshape(6400, -1))},
                          batch_size=[6400])
        mean = actor(flat).reshape(100, 64, 6)
        actor(flat, stochastic_output=True)
        log_prob = actor.get_output_log_prob(torch.from_numpy(block.actions.reshape(6400, 6))).reshape(100, 64)
    epsilon = (torch.from_numpy(block.actions) - mean) / 0.3
    assert abs(float(epsilon.std()) - 1.0) < 0.1
    assert abs(float((epsilon[1:] * epsilon[:-1]).mean() / epsilon.pow(2).mean()) - 0.8) < 0.05
    torch.testing.assert_close(log_prob, torch.from_numpy(block.log_prob), atol=1e-4, rtol=1e-5)
