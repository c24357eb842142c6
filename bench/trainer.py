"""Train a suite with rsl-rl PPO through its curriculum and checkpoint it: nothing else.

:class:`Trainer` builds the learner and the iterations (:mod:`bench.training`), starts from a
trained policy (``training.init_from``) or a checkpoint (``--resume``), runs the loop (curriculum
rule from :mod:`jailer.curriculum`, ``train_log.csv``, progress lines, the MCAP log of the training
steps) and writes ``checkpoints/``. What is computed on the policy as training goes (evaluations,
validation selecting ``best.pt``) is passed in as :class:`Hook` s, which the trainer only schedules.
"""

from __future__ import annotations

import copy
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Protocol

os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")

import pandas as pd
import torch
from tensordict import TensorDict

from bench.distill import distill
from bench.io import atomic_write_text, write_csv
from bench.logging import RolloutLogger, StepRecord
from bench.suite import Suite, SuiteError, parsed_suite_hash, suite_hash
from bench.training import EnvShape, EnvSpec, Learner, OverlapTrainer, SyncTrainer
from jailer.curriculum import CurriculumRule, CurriculumState
from jailer.env import ReachingEnv, Transition, observation_size
from jailer.policy import (
    hidden_widths,
    train_only_new_inputs,
    widen_hidden,
    widen_inputs,
    widen_optimizer_state,
)
from jailer.robots import get_robot


@dataclass
class TrainingState:
    """What a checkpoint must carry, beyond the networks, for ``--resume`` to continue exactly."""

    iteration: int = 0
    env_steps: int = 0
    wall_time_s: float = 0.0
    curriculum: CurriculumState = field(default_factory=CurriculumState)
    region_switches: list[dict] = field(default_factory=list)
    best_score: tuple[float, float] | None = None
    best_iteration: int | None = None

    @classmethod
    def from_dict(cls, saved: dict) -> TrainingState:
        saved = dict(saved)
        saved["best_score"] = tuple(saved["best_score"]) if saved["best_score"] is not None else None
        saved["curriculum"] = CurriculumState(**saved["curriculum"])
        return cls(**saved)


def ppo_train_cfg(suite: Suite) -> dict:
    """The flat rsl-rl 5.5 runner configuration of a suite."""
    ppo = suite.ppo
    model = {
        "class_name": "jailer.policy:LayerwiseMLPModel",
        "hidden_dims": list(ppo.hidden_dims),
        "activations": list(ppo.activations),
        "obs_normalization": ppo.obs_normalization,
    }
    return {
        "num_steps_per_env": ppo.num_steps_per_env,
        "save_interval": suite.training.checkpoint_interval,
        "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
        "actor": {
            **model,
            "distribution_cfg": {
                "class_name": "GaussianDistribution",
                "init_std": ppo.init_std,
                "std_range": (ppo.min_std, 10.0),
            },
        },
        "critic": copy.deepcopy(model),
        "algorithm": {
            "class_name": "PPO",
            "learning_rate": ppo.learning_rate,
            "schedule": ppo.schedule,
            "desired_kl": ppo.desired_kl,
            "gamma": ppo.gamma,
            "lam": ppo.lam,
            "clip_param": ppo.clip_param,
            "entropy_coef": ppo.entropy_coef,
            "value_loss_coef": ppo.value_loss_coef,
            "use_clipped_value_loss": ppo.clipped_value_loss,
            "num_learning_epochs": ppo.num_learning_epochs,
            "num_mini_batches": ppo.num_mini_batches,
            "max_grad_norm": ppo.max_grad_norm,
        },
        "check_for_nan": True,
    }


def fmt_time(seconds: float) -> str:
    """``H:MM:SS``."""
    seconds = int(max(0, seconds))
    return f"{seconds // 3600:d}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"


class Hook(Protocol):
    """Work on the policy as training goes (an evaluation, say): the trainer decides when, the hook
    what. It runs before the first iteration of a fresh run and after an iteration when ``due``,
    once more after the loop when ``pending`` (unless stopped), writes its files before each
    checkpoint and takes its rows back from them on ``--resume``."""

    def due(self, trainer: Trainer) -> bool: ...

    def pending(self, trainer: Trainer) -> bool: ...

    def __call__(self, trainer: Trainer) -> None: ...

    def write(self) -> None: ...

    def resume(self, iteration: int) -> None: ...


class DatasetLog:
    """The MCAP log of one source's steps (the trainer's rollouts or an evaluation environment):
    a listener on that source while open."""

    def __init__(self, suite: Suite, suite_text: str, folder: Path) -> None:
        self.suite = suite
        self.suite_text = suite_text
        self.folder = folder
        self.robot = get_robot(suite.robot)
        self._logger: RolloutLogger | None = None
        self._region = 0
        self._source = None

    def open(self, name: str, source: SyncTrainer | OverlapTrainer | ReachingEnv, region: int,
             iteration: int) -> None:
        """Log the steps of ``source`` to ``<folder>/<name>.mcap``, closing any open log."""
        self.close()
        if not self.suite.logging.enabled:
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / f"{name}.mcap"
        if path.exists():
            path = self.folder / f"{name}-resumed-{iteration}.mcap"
        metadata = {"suite": self.suite.name, "phase": name, "region": str(region), "iteration": str(iteration)}
        self._logger = RolloutLogger(path, self.robot, self.suite_text, metadata,
                                     transform_every=self.suite.logging.transform_every)
        self._region = region
        self._source = source
        source.add_listener(self._log_step)

    def _log_step(self, t: Transition) -> None:
        self._logger.log(StepRecord.from_transition(t, t.step * self.suite.env.dt, self._region))

    def flush(self) -> None:
        if self._logger is not None:
            self._logger.flush()

    def close(self) -> None:
        if self._logger is not None:
            self._source.remove_listener(self._log_step)
            self._logger.close()
            self._logger = None


class Trainer:
    """PPO through the suite's curriculum into ``out``: checkpoints, ``train_log.csv``, the
    training steps' MCAP logs. ``stop_requested`` (set by a signal handler) ends the loop after the
    current iteration."""

    def __init__(self, suite: Suite, suite_text: str, out: Path, echo=print) -> None:
        self.suite = suite
        self.suite_text = suite_text
        self.out = out
        self.echo = echo
        self.robot = get_robot(suite.robot)
        torch.manual_seed(suite.seed)
        torch.set_num_threads(suite.training.torch_threads)
        spec = EnvSpec(self.robot, suite.env, suite.reward, suite.regions[0], suite.obstacles, suite.obstacle_region,
                       suite.pose)
        if suite.ppo.overlap:
            size = observation_size(self.robot, suite.obstacles, suite.pose is not None)
            n = suite.env.num_robots
            obs = TensorDict({"policy": torch.zeros(n, size)}, batch_size=[n])
            self.learner = Learner(obs, EnvShape(n, self.robot.num_joints), ppo_train_cfg(suite))
            self.iterations: SyncTrainer | OverlapTrainer = OverlapTrainer(
                self.learner, spec, suite.ppo, suite.env.workers, suite.seed, final_region=suite.regions[-1])
        else:
            env = ReachingEnv(self.robot, suite.env, suite.reward, suite.regions[0], seed=suite.seed,
                              obstacles=suite.obstacles, obstacle_region=suite.obstacle_region, pose=suite.pose)
            self.learner = Learner(env.get_observations(), env, ppo_train_cfg(suite))
            self.iterations = SyncTrainer(self.learner, env, suite.ppo.num_steps_per_env)
        self._terminates = suite.obstacles is not None and suite.obstacles.end_rollout_on_penetration
        self.rule = CurriculumRule(len(suite.regions), suite.curriculum.threshold_cm / 100,
                                   suite.curriculum.window_rollouts)
        self.distilled = False
        """Whether ``training.distill`` has trained the policy before the first PPO iteration."""
        self.distill_rows: list = []
        """The fitted DAgger rounds of ``training.distill`` (:class:`bench.distill.DistillRound`) in this process."""
        self.init_iteration: int | None = None
        """The iteration of the ``training.init_from`` checkpoint, if any."""
        if suite.training.init_from is not None:
            self._transfer(Path(suite.training.init_from))
        self.far_policy = self._far_policy()
        """``training.distill.far_policy`` fitted to this suite's network, if set."""
        self.state = TrainingState()
        self.stop_requested = False
        self.stop_signal: str | None = None
        self.loop_exited = threading.Event()
        """Set when the training loop has ended (budget, final region or a stop): what is left is
        bounded work (checkpoint, export, evaluation), which the stop watchdog does not time."""
        self.train_rows: list[dict] = []
        self.hooks: Sequence[Hook] = ()
        self.log = DatasetLog(suite, suite_text, out / "logs")

    def _transfer(self, path: Path) -> None:
        """Start from a trained policy's actor and critic (with ``training.transfer_optimizer`` also
        its Adam moments and learning rate; never its iteration). A
        reaching policy's first layer is widened (:func:`jailer.policy.widen_inputs`) for the d_i
        inputs of an obstacle suite (and the nearest obstacles' centres and radii with
        ``obstacles.observe_centers``), or for the δp_k inputs of a pose suite; these start with the
        normaliser spread of the clipped d_i (clip/3), or of the policy's own δx entries. The new
        weights are zero, so the widened network starts as the reaching policy. Hidden layers wider
        in ``ppo.hidden_dims`` than in the checkpoint are widened too (:func:`jailer.policy.widen_hidden`),
        again computing what the checkpoint did."""
        if not path.is_file():
            raise SuiteError(f"training.init_from: no checkpoint at {path}")
        loaded = torch.load(path, weights_only=False, map_location="cpu")
        self.init_iteration = loaded.get("iter")
        obstacles = self.suite.obstacles is not None
        wanted = observation_size(self.robot, self.suite.obstacles, self.suite.pose is not None)
        widened = hidden = False
        generator = torch.Generator().manual_seed(self.suite.seed)
        for key in ("actor_state_dict", "critic_state_dict"):
            loaded[key], widened, hidden = self._fitted_state(loaded[key], path, "training.init_from", generator)
            if hidden and self.suite.training.transfer_optimizer:
                raise SuiteError("training.transfer_optimizer: the checkpoint's Adam moments do not fit "
                                 "wider hidden layers (ppo.hidden_dims)")
        self.learner.alg.load(loaded, {"actor": True, "critic": True}, strict=True)
        if self.suite.training.transfer_optimizer:
            alg = self.learner.alg
            parameters = [*alg.actor.parameters(), *alg.critic.parameters()]
            alg.optimizer.load_state_dict(widen_optimizer_state(loaded["optimizer_state_dict"], parameters))
            alg.learning_rate = alg.optimizer.param_groups[0]["lr"]
            self.learner._multi_tensor_adam()
        if self.suite.training.transfer_std is not None:
            with torch.no_grad():
                self.learner.alg.get_policy().distribution.std_param.fill_(self.suite.training.transfer_std)
        if self.suite.training.transfer_trainable == "new_inputs":
            if not widened:
                raise SuiteError(f"training.transfer_trainable: new_inputs needs a policy with fewer inputs than "
                                 f"this suite's {wanted} (init_from {path} has as many)")
            train_only_new_inputs(self.learner.alg.get_policy(), observation_size(self.robot))
        inputs = "obstacle" if obstacles else "pose"
        notes = ([f"first layer widened for the {inputs} inputs"] if widened else []) + (
            [f"hidden layers widened to {list(self.suite.ppo.hidden_dims)}"] if hidden else [])
        self.echo(f"initialised from {path}" + (f" ({'; '.join(notes)})" if notes else ""))

    def _fitted_state(self, state: dict, path: Path, field: str,
                      generator: torch.Generator) -> tuple[dict, bool, bool]:
        """A checkpoint's actor or critic ``state`` made to fit this suite's network: its first layer
        widened for the obstacle or pose inputs (new weights zero; normaliser spread of the clipped d_i,
        clip/3, or of the policy's own δx entries) and its hidden layers widened to ``ppo.hidden_dims``,
        each computing what the checkpoint did. Returns (state, inputs widened, hidden layers widened);
        ``field`` names the suite field in the one-line error for a checkpoint that can not fit."""
        obstacles, pose = self.suite.obstacles is not None, self.suite.pose is not None
        wanted = observation_size(self.robot, self.suite.obstacles, pose)
        widened = hidden = False
        have = state["mlp.0.weight"].shape[1]
        if have != wanted:
            if not (obstacles or pose) or have != observation_size(self.robot):
                raise SuiteError(f"{field}: {path} takes {have} inputs, this suite's policy {wanted}")
            if obstacles:
                # A third of the inputs' range: the d_i clip, or the proximity vectors' 1 at contact.
                proximity = self.suite.obstacles.observation == "proximity"
                extra_std = (1.0 if proximity else self.suite.obstacles.observe_clip) / 3
            else:
                extra_std = float(state["obs_normalizer._std"][0, :3].mean()) if "obs_normalizer._std" in state else 1.0
            state = widen_inputs(state, wanted - have, extra_std)
            widened = True
        if hidden_widths(state) != tuple(self.suite.ppo.hidden_dims):
            try:
                state = widen_hidden(state, tuple(self.suite.ppo.hidden_dims), generator)
            except ValueError as error:
                raise SuiteError(f"ppo.hidden_dims: {path} has {error}; only wider layers are allowed") from None
            hidden = True
        return state, widened, hidden

    def _far_policy(self) -> torch.nn.Module | None:
        """``training.distill.far_policy``: that checkpoint's actor in this suite's network (its new
        inputs' weights zero, so it ignores the obstacles), the distillation's label far from the goal."""
        distill_cfg = self.suite.training.distill
        path = None if distill_cfg is None else distill_cfg.far_policy
        if path is None:
            return None
        if not Path(path).is_file():
            raise SuiteError(f"training.distill.far_policy: no checkpoint at {path}")
        loaded = torch.load(path, weights_only=False, map_location="cpu")
        state, _, _ = self._fitted_state(loaded["actor_state_dict"], Path(path), "training.distill.far_policy",
                                         torch.Generator().manual_seed(self.suite.seed))
        actor = copy.deepcopy(self.learner.alg.get_policy())
        actor.load_state_dict(state, strict=True)
        return actor.eval()

    def _update(self) -> None:
        """The PPO update of this iteration; within ``training.critic_warmup`` only the critic's, at
        the warm-up's fixed learning rate (the actor's parameters take no gradient, so Adam leaves
        them and the KL that adapts the rate is zero), and after its last iteration the rate
        restarts at ``ppo.learning_rate``."""
        warmup = self.suite.training.critic_warmup
        if warmup is None or self.state.iteration > warmup.iterations:
            self.iterations.update()
            return
        alg = self.learner.alg
        actor_parameters = list(alg.actor.parameters())
        trainable = [p.requires_grad for p in actor_parameters]
        for parameter in actor_parameters:
            parameter.requires_grad_(False)
        _set_learning_rate(alg, warmup.learning_rate)
        try:
            self.iterations.update()
        finally:
            for parameter, was in zip(actor_parameters, trainable, strict=True):
                parameter.requires_grad_(was)
            last = self.state.iteration == warmup.iterations
            _set_learning_rate(alg, self.suite.ppo.learning_rate if last else warmup.learning_rate)

    # --- files ------------------------------------------------------------------------------
    @property
    def checkpoint_dir(self) -> Path:
        return self.out / "checkpoints"

    def save(self, path: Path) -> None:
        """An rsl-rl checkpoint of the current policy with the training state and the generators."""
        infos = {
            "training_state": asdict(self.state),
            **self.iterations.rng_state(),
            "torch_rng": torch.get_rng_state(),
            "suite_hash": suite_hash(self.suite_text),
            "parsed_suite_hash": parsed_suite_hash(self.suite),
        }
        self.learner.save(path, self.state.iteration, infos)

    def _checkpoint(self) -> None:
        """The logs first, then the checkpoint (each file written atomically): a kill at any
        moment leaves a last.pt whose iteration the CSVs and the MCAP log (flushed here) cover;
        ``--resume`` drops the CSV rows of later iterations."""
        write_csv(pd.DataFrame(self.train_rows), self.out / "train_log.csv")
        for hook in self.hooks:
            hook.write()
        self.log.flush()
        self.save(self.checkpoint_dir / f"model_{self.state.iteration}.pt")
        self.save(self.checkpoint_dir / "last.pt")

    def _resume(self) -> None:
        last = self._newest_readable_checkpoint()
        infos = torch.load(last, weights_only=False)["infos"]
        # The parsed suite decides (a comment-only edit still resumes); older checkpoints carry the text hash only.
        saved, now = ((infos["parsed_suite_hash"], parsed_suite_hash(self.suite)) if "parsed_suite_hash" in infos
                      else (infos["suite_hash"], suite_hash(self.suite_text)))
        if saved != now:
            raise SuiteError(
                f"{last}: the checkpoint was written by another version of the suite "
                f"(hash {saved}, now {now}); resume with the suite it was trained on"
            )
        self.learner.load(last)
        self.state = TrainingState.from_dict(infos["training_state"])
        self.iterations.set_region(self.suite.regions[self.state.curriculum.region])
        self.iterations.resume(infos, self.state.iteration)
        torch.set_rng_state(infos["torch_rng"])
        self.train_rows.extend(read_rows(self.out / "train_log.csv", self.state.iteration))
        for hook in self.hooks:
            hook.resume(self.state.iteration)
        self.echo(f"resumed from {last} at iteration {self.state.iteration + 1} "
                  f"(region R{self.state.curriculum.region + 1})")

    def _distillation_cut_short(self) -> bool:
        """Whether the run to resume was stopped during ``training.distill`` (``distill.csv`` has fewer
        rounds than the suite asks for, and no PPO iteration followed): a distillation is not continued
        mid-way (its data set is not checkpointed), it starts afresh from ``training.init_from``, which
        gives the student of a run that was never stopped; says so."""
        cfg = self.suite.training.distill
        if cfg is None:
            return False

        def rows(name: str) -> int:
            path = self.out / name
            return len(pd.read_csv(path)) if path.exists() and path.stat().st_size > 1 else 0

        done = rows("distill.csv")
        if done >= cfg.rounds or rows("train_log.csv") > 0:
            return False
        self.echo(f"--resume: the distillation was stopped after {done} of its {cfg.rounds} rounds; it starts afresh "
                  "(a distillation is not continued mid-way), as a run that was never stopped")
        return True

    def _newest_readable_checkpoint(self) -> Path:
        """last.pt, or if it cannot be read (a kill while it was copied by an older version, a
        full disk) the newest model_I.pt that can; says which."""
        candidates = [self.checkpoint_dir / "last.pt"] + sorted(
            self.checkpoint_dir.glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]), reverse=True)
        for path in candidates:
            if not path.exists():
                continue
            try:
                torch.load(path, weights_only=False, map_location="cpu")["infos"]["training_state"]
            except Exception as exc:  # noqa: BLE001 (a truncated or foreign file: try the next one)
                self.echo(f"--resume: {path} is not a readable checkpoint ({type(exc).__name__}); trying an older one")
                continue
            return path
        raise FileNotFoundError(f"--resume: no readable checkpoint in {self.checkpoint_dir}")

    # --- the loop ---------------------------------------------------------------------------
    def train(self, resume: bool = False, hooks: Sequence[Hook] = ()) -> TrainingState:
        """Train to the budget (or until the final region passes, or a stop), running ``hooks``
        as they are due, and checkpoint; returns the final state."""
        self.hooks = tuple(hooks)
        if resume and self._distillation_cut_short():
            resume = False
        if resume:
            self._resume()
        self.checkpoint_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.out / "suite.yaml", self.suite_text)
        suite, st = self.suite, self.state
        cur = st.curriculum
        budget = suite.training.max_env_steps
        steps_per_iteration = suite.env.num_robots * suite.ppo.num_steps_per_env
        started = time.time() - st.wall_time_s
        recent = time.time()
        recent_steps = 0
        ppo = suite.ppo
        mode = ("then the update" if not ppo.overlap else
                "beside the critic's update" if ppo.policy_lag == 0 else
                "overlapped with the update" + (" from the final region on" if ppo.overlap_from == "final_region" else ""))
        regions = f"{len(suite.regions)} curriculum region" + ("s" if len(suite.regions) > 1 else "")
        self.echo(
            f"{suite.name}: {suite.env.num_robots} {self.robot.name} arms in {max(1, suite.env.workers)} simulation "
            f"process(es), collection {mode}, {regions}, budget {budget / 1e6:g} M "
            f"steps -> {self.out}"
        )
        if st.iteration == 0 and not resume:
            if suite.training.distill is not None:
                self._distill()
            if not self.stop_requested:
                self._run_hooks(lambda hook: hook.due(self))
        self.log.open(f"train_R{cur.region + 1}", self.iterations, cur.region + 1, st.iteration)
        while (st.env_steps < budget and not self.stop_requested
               and not (cur.final_region_passed and suite.training.stop_when_final_region_passes)):
            st.iteration += 1
            outcome = self.iterations.collect()
            region_before = cur.region
            reading = self.rule.observe(cur, outcome.curriculum_errors)
            event, mean_err = reading.event, reading.mean_error
            if event == "advance":
                self.iterations.set_region(suite.regions[cur.region])
            self._update()
            st.env_steps += steps_per_iteration
            recent_steps += steps_per_iteration
            st.wall_time_s = time.time() - started
            self.train_rows.append(
                {
                    "iteration": st.iteration,
                    "env_steps": st.env_steps,
                    "wall_time_s": round(st.wall_time_s, 2),
                    "region": region_before + 1,
                    "rollouts_ended": len(outcome.errors),
                    "resets_to_home": outcome.resets,
                    **({"rollouts_penetrated": outcome.penetrations} if self._terminates else {}),
                    "window_mean_error_cm": float("nan") if mean_err is None else 100 * mean_err,
                    "window_success_at_1cm": reading.success_at_1cm or 0.0,
                    "learning_rate": self.learner.alg.learning_rate,
                    "action_std": float(self.learner.alg.get_policy().output_std.detach().mean()),
                    **{f"reward_{k}": v for k, v in outcome.reward_terms.items()},
                }
            )
            if event is not None:
                st.region_switches.append(
                    {"from_region": region_before + 1, "iteration": st.iteration, "env_steps": st.env_steps,
                     "wall_time_s": round(st.wall_time_s, 1)}
                )
                if event == "advance":
                    self.echo(
                        f"R{region_before + 1} passed at iteration {st.iteration}, {st.env_steps / 1e6:.2f} M steps, "
                        f"{fmt_time(st.wall_time_s)}: mean end-of-rollout error {100 * mean_err:.2f} cm"
                    )
                    self.log.open(f"train_R{cur.region + 1}", self.iterations, cur.region + 1, st.iteration)
                else:
                    self.echo(f"final region R{region_before + 1} passed at iteration {st.iteration}")
            self._run_hooks(lambda hook: hook.due(self))
            if st.iteration % suite.training.progress_interval == 0:
                rate = recent_steps / max(time.time() - recent, 1e-9)
                recent, recent_steps = time.time(), 0
                eta = (budget - st.env_steps) / max(rate, 1e-9)
                row = self.train_rows[-1]
                window = ("no rollout has ended in this region yet" if mean_err is None else
                          f"end-of-rollout error {100 * mean_err:6.2f} cm | success@1cm "
                          f"{row['window_success_at_1cm']:5.1%}")
                self.echo(
                    f"it {st.iteration:6d} | R{cur.region + 1} | {window} | {rate / 1e3:5.1f} k steps/s | "
                    f"{st.env_steps / 1e6:6.2f}/{budget / 1e6:.1f} M steps | {fmt_time(st.wall_time_s)} elapsed | "
                    f"ETA ≤ {fmt_time(eta)}"
                )
            if st.iteration % suite.training.checkpoint_interval == 0:
                self._checkpoint()
            if self.stop_requested:
                self.echo(f"{self.stop_signal}: stopping after iteration {st.iteration}; checkpointing, exporting "
                          "and evaluating best.pt (Ctrl-C again to abort)")
        self.loop_exited.set()
        self.log.close()
        # A stop skips the hooks of the last iteration: best.pt is chosen among those done.
        if not self.stop_requested:
            self._run_hooks(lambda hook: hook.pending(self))
        self._checkpoint()
        return st

    def _distill(self) -> None:
        """``training.distill``: clone the avoidance controller into the actor (:mod:`bench.distill`) in
        an environment of the final region, then save ``checkpoints/distilled.pt``; PPO goes on from it."""
        suite = self.suite
        env = ReachingEnv(self.robot, suite.env, suite.reward, suite.regions[-1], seed=suite.seed + 1,
                          obstacles=suite.obstacles, obstacle_region=suite.obstacle_region, pose=suite.pose)
        cfg = suite.training.distill
        teacher = cfg.teacher_gains(suite.baselines.avoid)
        self.echo(f"distilling baselines.avoid (ρ {teacher.influence * 100:g} cm) into the policy: "
                  f"{cfg.env_steps / 1e6:g} M steps in {cfg.rounds} DAgger rounds on the final region")
        try:
            rows = distill(self.learner.alg.get_policy(), env, cfg, teacher, suite.seed,
                           stop=lambda: self.stop_requested, echo=self.echo, far_policy=self.far_policy)
        finally:
            env.close()
        write_csv(pd.DataFrame([asdict(r) for r in rows]), self.out / "distill.csv")
        self.save(self.checkpoint_dir / "distilled.pt")
        self.distilled = True
        self.distill_rows = rows

    def distillation_summary(self) -> dict | None:
        """The summary's ``distillation`` entry (rounds, data set size, wall time) of this run's
        ``training.distill``: from the rounds fitted in this process or, in a resumed run whose
        distillation had finished, from its ``distill.csv``; None without a distillation."""
        if self.distill_rows:
            last = self.distill_rows[-1]
            return {"rounds": len(self.distill_rows), "env_steps": last.dataset, "wall_time_s": last.wall_time_s}
        path = self.out / "distill.csv"
        if self.suite.training.distill is None or not path.exists() or path.stat().st_size <= 1:
            return None
        rounds = pd.read_csv(path)
        return {"rounds": len(rounds), "env_steps": int(rounds["dataset"].iloc[-1]),
                "wall_time_s": float(rounds["wall_time_s"].iloc[-1])}

    def _run_hooks(self, when: Callable[[Hook], bool]) -> None:
        for hook in self.hooks:
            if when(hook):
                hook(self)

    def close(self) -> None:
        self.log.close()
        self.iterations.close()


def read_rows(path: Path, iteration: int) -> list[dict]:
    """The rows of a run's CSV up to ``iteration`` (none if the file is absent or empty)."""
    if path.exists() and path.stat().st_size > 1:
        frame = pd.read_csv(path)
        return frame[frame["iteration"] <= iteration].to_dict("records")
    return []


def _set_learning_rate(alg, learning_rate: float) -> None:
    """Set rsl-rl PPO's learning rate, as its adaptive schedule does (the attribute and every group)."""
    alg.learning_rate = learning_rate
    for group in alg.optimizer.param_groups:
        group["lr"] = learning_rate
