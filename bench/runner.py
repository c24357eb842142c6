"""``bench run``: train a suite with rsl-rl PPO through its curriculum, evaluate, write the run folder.

Run folder (``--out`` or the suite's ``output``):
  suite.yaml               the suite exactly as given
  checkpoints/model_I.pt   rsl-rl checkpoints every ``checkpoint_interval`` iterations (+ last.pt)
  best.pt                  the checkpoint that evaluated best on the final region
  train_log.csv            one row per iteration: steps, region, end-of-rollout error, success, steps/s
  curriculum_eval.csv      periodic evaluation on every region (the paper's Fig. 3) and curriculum.png
  policy.pt / policy.onnx  TorchScript and ONNX exports of best.pt (input: the concatenated observation)
  summary.json             final evaluation of best.pt on the final region, wall time, steps per region
  table2.csv / table2.md   with obstacles: Table II of this run's policy beside the reference controllers
  eval/                    per-trial and per-contact-event CSVs of those Table II trials
  logs/train_R<k>.mcap     every training step of every robot while training on region k (MCAP)
  logs/eval_final.mcap     the final evaluation's steps
"""

from __future__ import annotations

import copy
import os
import signal
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")

import pandas as pd
import torch
from tensordict import TensorDict

from bench.evaluate import pose_summary, rollout_outcomes, summarize
from bench.io import atomic_write_text, write_csv, write_json
from bench.logging import RolloutLogger, StepRecord
from bench.suite import Suite, SuiteError, parsed_suite_hash, suite_hash
from bench.training import EnvShape, EnvSpec, Learner, OverlapTrainer, SyncTrainer
from jailer.curriculum import CurriculumRule, CurriculumState
from jailer.env import ReachingEnv, Transition, observation_size
from jailer.policy import train_only_new_inputs, widen_inputs, widen_optimizer_state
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


def _fmt_time(seconds: float) -> str:
    seconds = int(max(0, seconds))
    return f"{seconds // 3600:d}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"


class Run:
    """Composes suite, environments, PPO runner and files; the numbers come from :mod:`jailer`
    and :mod:`bench.evaluate`."""

    def __init__(self, suite: Suite, suite_text: str, out: Path, echo=print, tables: bool = True) -> None:
        self.suite = suite
        self.tables = tables
        self.suite_text = suite_text
        self.out = out
        self.echo = echo
        self.robot = get_robot(suite.robot)
        torch.manual_seed(suite.seed)
        torch.set_num_threads(suite.training.torch_threads)
        placement = suite.obstacle_region if suite.obstacles is not None else None
        spec = EnvSpec(self.robot, suite.env, suite.reward, suite.regions[0], suite.obstacles, placement, suite.pose)
        if suite.ppo.overlap:
            size = observation_size(self.robot, suite.obstacles, suite.pose is not None)
            n = suite.env.num_robots
            obs = TensorDict({"policy": torch.zeros(n, size)}, batch_size=[n])
            self.learner = Learner(obs, EnvShape(n, self.robot.num_joints), ppo_train_cfg(suite))
            self.trainer: SyncTrainer | OverlapTrainer = OverlapTrainer(
                self.learner, spec, suite.ppo.num_steps_per_env, suite.env.workers, suite.seed,
                suite.ppo.overlap_weight_clip, suite.ppo.noise_correlation)
        else:
            env = ReachingEnv(self.robot, suite.env, suite.reward, suite.regions[0], seed=suite.seed,
                              obstacles=suite.obstacles, obstacle_region=placement, pose=suite.pose)
            self.learner = Learner(env.get_observations(), env, ppo_train_cfg(suite))
            self.trainer = SyncTrainer(self.learner, env, suite.ppo.num_steps_per_env)
        ev = suite.evaluation
        eval_cfg = suite.env.model_copy(
            update={"num_robots": ev.num_robots, "rollout_s": ev.rollout_s, "workers": min(suite.env.workers, ev.num_robots)}
        )
        # Evaluation rollouts last their full length (a penetration ends none of them), so every
        # evaluation scores the same goals; the entries are counted (sphere_collision_rate).
        eval_obstacles = (None if suite.obstacles is None else
                          suite.obstacles.model_copy(update={"end_rollout_on_penetration": False}))
        self.eval_env = ReachingEnv(self.robot, eval_cfg, suite.reward, suite.regions[-1], seed=ev.seed,
                                    obstacles=eval_obstacles, obstacle_region=placement, pose=suite.pose)
        self._terminates = suite.obstacles is not None and suite.obstacles.end_rollout_on_penetration
        self.rule = CurriculumRule(len(suite.regions), suite.curriculum.threshold_cm / 100,
                                   suite.curriculum.window_rollouts)
        if suite.training.init_from is not None:
            self._transfer(Path(suite.training.init_from))
        self.state = TrainingState()
        self.stop_requested = False
        self.stop_signal: str | None = None
        self.stop_timed_out = False
        """Set by the stop watchdog of :func:`run_suite` when the grace period ran out."""
        self.loop_exited = threading.Event()
        """Set when the training loop has ended (budget, final region or a stop): what is left is
        bounded work (checkpoint, export, evaluation), which the stop watchdog does not time."""
        self.train_rows: list[dict] = []
        self.eval_rows: list[dict] = []
        self.validation_rows: list[dict] = []
        self._validation_trials = None
        self._logger: RolloutLogger | None = None
        self._log_region = 0
        self._log_source = None

    def _transfer(self, path: Path) -> None:
        """Start from a trained policy's actor and critic (with ``training.transfer_optimizer`` also
        its Adam moments and learning rate; never its iteration). A
        reaching policy's first layer is widened (:func:`jailer.policy.widen_inputs`) for the d_i
        inputs of an obstacle suite (and the nearest obstacles' centres and radii with
        ``obstacles.observe_centers``), or for the δp_k inputs of a pose suite; these start with the
        normaliser spread of the clipped d_i (clip/3), or of the policy's own δx entries. The new
        weights are zero, so the widened network starts as the reaching policy."""
        if not path.is_file():
            raise SuiteError(f"training.init_from: no checkpoint at {path}")
        loaded = torch.load(path, weights_only=False, map_location="cpu")
        obstacles, pose = self.suite.obstacles is not None, self.suite.pose is not None
        wanted = observation_size(self.robot, self.suite.obstacles, pose)
        widened = False
        for key in ("actor_state_dict", "critic_state_dict"):
            state = loaded[key]
            have = state["mlp.0.weight"].shape[1]
            if have != wanted:
                if not (obstacles or pose) or have != observation_size(self.robot):
                    raise SuiteError(f"training.init_from: {path} takes {have} inputs, this suite's policy {wanted}")
                if obstacles:
                    # A third of the inputs' range: the d_i clip, or the proximity vectors' 1 at contact.
                    proximity = self.suite.obstacles.observation == "proximity"
                    extra_std = (1.0 if proximity else self.suite.obstacles.observe_clip) / 3
                else:
                    extra_std = float(state["obs_normalizer._std"][0, :3].mean()) if "obs_normalizer._std" in state else 1.0
                state = widen_inputs(state, wanted - have, extra_std)
                widened = True
            loaded[key] = state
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
        self.echo(f"initialised from {path}" + (f" (first layer widened for the {inputs} inputs)" if widened else ""))

    # --- dataset logging ---------------------------------------------------------------------
    def _open_log(self, name: str, source: SyncTrainer | OverlapTrainer | ReachingEnv, region: int) -> None:
        """Start logging the steps of ``source`` (the trainer's rollouts, or an evaluation
        environment) to ``logs/<name>.mcap``, closing any open log."""
        self._close_log()
        if not self.suite.logging.enabled:
            return
        folder = self.out / "logs"
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{name}.mcap"
        if path.exists():
            path = folder / f"{name}-resumed-{self.state.iteration}.mcap"
        metadata = {"suite": self.suite.name, "phase": name, "region": str(region), "iteration": str(self.state.iteration)}
        self._logger = RolloutLogger(path, self.robot, self.suite_text, metadata,
                                     transform_every=self.suite.logging.transform_every)
        self._log_region = region
        self._log_source = source
        source.add_listener(self._log_step)

    def _log_step(self, t: Transition) -> None:
        self._logger.log(StepRecord.from_transition(t, t.step * self.suite.env.dt, self._log_region))

    def _close_log(self) -> None:
        if self._logger is not None:
            self._log_source.remove_listener(self._log_step)
            self._logger.close()
            self._logger = None

    # --- files ------------------------------------------------------------------------------
    @property
    def checkpoint_dir(self) -> Path:
        return self.out / "checkpoints"

    def _save(self, path: Path) -> None:
        infos = {
            "training_state": asdict(self.state),
            **self.trainer.rng_state(),
            "torch_rng": torch.get_rng_state(),
            "suite_hash": suite_hash(self.suite_text),
            "parsed_suite_hash": parsed_suite_hash(self.suite),
        }
        self.learner.save(path, self.state.iteration, infos)

    def _write_tables(self) -> None:
        tables = [("train_log.csv", self.train_rows), ("curriculum_eval.csv", self.eval_rows)]
        if self.validation_rows:
            tables.append(("validation.csv", self.validation_rows))
        for name, rows in tables:
            write_csv(pd.DataFrame(rows), self.out / name)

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
        self.trainer.set_region(self.suite.regions[self.state.curriculum.region])
        self.trainer.resume(infos, self.state.iteration)
        torch.set_rng_state(infos["torch_rng"])
        for name, rows in (("train_log.csv", self.train_rows), ("curriculum_eval.csv", self.eval_rows),
                           ("validation.csv", self.validation_rows)):
            path = self.out / name
            if path.exists() and path.stat().st_size > 1:
                frame = pd.read_csv(path)
                rows.extend(frame[frame["iteration"] <= self.state.iteration].to_dict("records"))
        self.echo(f"resumed from {last} at iteration {self.state.iteration + 1} "
                  f"(region R{self.state.curriculum.region + 1})")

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
    def train(self, resume: bool = False) -> dict:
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
        mode = "overlapped with the update" if suite.ppo.overlap else "then the update"
        self.echo(
            f"{suite.name}: {suite.env.num_robots} {self.robot.name} arms in {max(1, suite.env.workers)} simulation "
            f"process(es), collection {mode}, {len(suite.regions)} curriculum regions, budget {budget / 1e6:g} M "
            f"steps -> {self.out}"
        )
        if st.iteration == 0 and not resume:
            self._evaluate()
        self._open_log(f"train_R{cur.region + 1}", self.trainer, cur.region + 1)
        while (st.env_steps < budget and not self.stop_requested
               and not (cur.final_region_passed and suite.training.stop_when_final_region_passes)):
            st.iteration += 1
            outcome = self.trainer.collect()
            region_before = cur.region
            reading = self.rule.observe(cur, outcome.curriculum_errors)
            event, mean_err = reading.event, reading.mean_error
            if event == "advance":
                self.trainer.set_region(suite.regions[cur.region])
            self.trainer.update()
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
                        f"{_fmt_time(st.wall_time_s)}: mean end-of-rollout error {100 * mean_err:.2f} cm"
                    )
                    self._open_log(f"train_R{cur.region + 1}", self.trainer, cur.region + 1)
                else:
                    self.echo(f"final region R{region_before + 1} passed at iteration {st.iteration}")
            if st.iteration % suite.training.eval_interval == 0:
                self._evaluate()
            if self._validates() and st.iteration % suite.training.validation_interval == 0:
                self._validate()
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
                    f"{st.env_steps / 1e6:6.2f}/{budget / 1e6:.1f} M steps | {_fmt_time(st.wall_time_s)} elapsed | "
                    f"ETA ≤ {_fmt_time(eta)}"
                )
            if st.iteration % suite.training.checkpoint_interval == 0:
                self._checkpoint()
            if self.stop_requested:
                self.echo(f"{self.stop_signal}: stopping after iteration {st.iteration}; checkpointing, exporting "
                          "and evaluating best.pt (Ctrl-C again to abort)")
        self.loop_exited.set()
        self._close_log()
        # A stop skips the evaluations of the last iteration: best.pt is chosen among those done.
        if not self.stop_requested and (not self.eval_rows or self.eval_rows[-1]["iteration"] != st.iteration):
            self._evaluate()
        if (not self.stop_requested and self._validates()
                and (not self.validation_rows or self.validation_rows[-1]["iteration"] != st.iteration)):
            self._validate()
        self._checkpoint()
        return self._finish()

    def _validates(self) -> bool:
        """Validation selects best.pt once training is on the final region (if the suite asks)."""
        return (self.suite.training.validation_trials > 0
                and self.state.curriculum.region == len(self.suite.regions) - 1)

    def _validate(self) -> None:
        """The Table I protocol on the validation trials (``training.validation_seed``, never the
        table's seed); the best (success@1cm, then the lower average error) becomes best.pt."""
        from bench.evaluate import make_trials, run_trials, table_row
        from bench.tables import controller_params

        st, training = self.state, self.suite.training
        if self._validation_trials is None:
            self._validation_trials = make_trials(self.robot, self.suite.regions[-1], training.validation_trials,
                                                  training.validation_seed)
        policy = self.checkpoint_dir / "validation_policy.pt"
        self.learner.export_jit(policy)
        frame = run_trials(self.robot, "policy", controller_params(self.suite, "policy", policy),
                           self._validation_trials, self.suite.protocol, self.suite.env.dt)
        row = {"iteration": st.iteration, "env_steps": st.env_steps, **table_row(frame)}
        self.validation_rows.append(row)
        score = (row["success_at_1cm"], -row["avg_error_cm"])
        best = st.best_score is None or score > tuple(st.best_score)
        if best:
            st.best_score, st.best_iteration = score, st.iteration
            self._save(self.out / "best.pt")
        self.echo(f"validation it {st.iteration} ({row['trials']} protocol trials, seed {training.validation_seed}): "
                  f"success@1cm {row['success_at_1cm']:.1%}, average {row['avg_error_cm']:.2f} cm, p99 "
                  f"{row['p99_error_cm']:.2f} cm, {row['trials_above_5cm']} above 5 cm" + (" (best so far)" if best else ""))

    def _checkpoint(self) -> None:
        """The logs first, then the checkpoint (each file written atomically): a kill at any
        moment leaves a last.pt whose iteration the CSVs and the MCAP log (flushed here) cover;
        ``--resume`` drops the CSV rows of later iterations."""
        self._write_tables()
        if self._logger is not None:
            self._logger.flush()
        self._save(self.checkpoint_dir / f"model_{self.state.iteration}.pt")
        self._save(self.checkpoint_dir / "last.pt")

    def _evaluate(self) -> None:
        """Evaluate the current policy on every region (Fig. 3); keep the best on the final one."""
        st, ev = self.state, self.suite.evaluation
        self.echo(f"evaluating iteration {st.iteration} on R1–R{len(self.suite.regions)} "
                  f"({ev.num_robots} arms × {ev.rollouts_per_robot} goals × {ev.rollout_s:g} s per region)…")
        policy = self.learner.inference_policy()
        final = None
        for k, region in enumerate(self.suite.regions):
            stats = self._outcomes(policy, region, ev.rollouts_per_robot, ev.seed)
            self.eval_rows.append(
                {"iteration": st.iteration, "env_steps": st.env_steps, "training_region": st.curriculum.region + 1,
                 "eval_region": k + 1, **stats}
            )
            final = stats
        self.learner.alg.train_mode()
        # With obstacles a rollout whose link spheres entered an obstacle does not count as a success.
        score = (final["success_at_1cm"] - final.get("sphere_collision_rate", 0.0), -final["mean_error_cm"])
        if self.suite.training.validation_trials == 0 and st.iteration > 0 and (
                st.best_score is None or score > st.best_score):
            st.best_score, st.best_iteration = score, st.iteration
            self._save(self.out / "best.pt")
        self.echo(
            f"eval it {st.iteration}: "
            + " | ".join(
                f"R{r['eval_region']} {r['mean_error_cm']:.2f} cm ({r['success_at_1cm']:.0%}"
                + (f", {r['sphere_collision_rate']:.0%} into obstacles)" if "sphere_collision_rate" in r else ")")
                + (f" {r['position_mean_error_cm']:.2f} cm {r['orientation_mean_error_deg']:.1f}°"
                   if "orientation_mean_error_deg" in r else "")
                for r in self.eval_rows[-len(self.suite.regions):]
            )
        )

    def _table2(self) -> list[dict]:
        """Table II for this run's policy beside the committed rows' controllers (a committed
        obstacle-aware policy as ``<row>_committed``), on the suite's obstacle trials and its
        blocking trials (``protocol.blocking_trials``): ``table2.csv``/``.md`` and per-trial CSVs
        under ``eval/``."""
        from dataclasses import replace

        from bench.project import Project
        from bench.tables import TABLE2, Entry, table2_rows, write_table2

        project = Project.here()
        protocol = self.suite.protocol
        own = Entry("policy_obstacles", str((self.out / "suite.yaml").resolve()), "policy",
                    str((self.out / "policy.pt").resolve()))

        def committed(entry: Entry) -> bool:
            policy = entry.policy_file
            return policy is None or (project.path(policy).exists()
                                      and project.path(policy).resolve() != Path(own.policy_file))

        entries = [own, *(replace(e, controller=f"{e.controller}_committed") if e.controller == own.controller
                          else e for e in TABLE2 if committed(e))]
        blocking = f" and {protocol.blocking_trials} blocking trials" if protocol.blocking_trials else ""
        self.echo(f"Table II: {', '.join(e.controller for e in entries)} on {protocol.obstacle_trials} trials"
                  f"{blocking} for each of {list(protocol.obstacle_counts)} obstacles…")
        rows = table2_rows(project, self.suite, entries, protocol.obstacle_trials, protocol.obstacle_counts,
                           self.out / "eval", echo=self.echo, blocking_n=protocol.blocking_trials)
        write_table2(project, rows, self.out)
        return rows

    def _outcomes(self, policy, region, rollouts: int, seed: int) -> dict:
        """:func:`bench.evaluate.summarize` of sequential evaluation rollouts, with the obstacle
        entry rate for obstacle suites and the position and orientation errors for pose suites."""
        errors, touched = rollout_outcomes(self.eval_env, policy, region, rollouts, seed)
        stats = summarize(errors, touched if self.suite.obstacles is not None else None)
        if self.suite.pose is not None:
            stats.update(pose_summary(*self.eval_env.drain_pose()))
        return stats

    def _finish(self) -> dict:
        from bench.export import export_policy
        from bench.plots import plot_curriculum

        st, ev = self.state, self.suite.evaluation
        self._write_tables()
        best = self.out / "best.pt"
        if best.exists():
            self.learner.load(best)
        self.learner.export_jit(self.out / "policy.pt")
        export_policy(self.learner, self.suite, self.suite_text, self.out)
        policy = self.learner.inference_policy()
        self.echo(f"final evaluation of {'best.pt' if best.exists() else 'the last policy'} on R{len(self.suite.regions)}…")
        self._open_log("eval_final", self.eval_env, len(self.suite.regions))
        final = self._outcomes(policy, self.suite.regions[-1], ev.final_rollouts_per_robot, ev.seed + 1)
        self._close_log()
        plot_curriculum(pd.DataFrame(self.eval_rows), st.region_switches, self.suite, self.out / "curriculum.png")
        steps_per_region = {}
        previous = 0
        for switch in st.region_switches:
            steps_per_region[f"R{switch['from_region']}"] = switch["env_steps"] - previous
            previous = switch["env_steps"]
        region = st.curriculum.region
        if f"R{region + 1}" not in steps_per_region:
            steps_per_region[f"R{region + 1}"] = st.env_steps - previous
        summary = {
            "suite": self.suite.name,
            "suite_hash": suite_hash(self.suite_text),
            "seed": self.suite.seed,
            "reward": self.suite.reward.model_dump(),
            "iterations": st.iteration,
            "env_steps": st.env_steps,
            "wall_time_s": round(st.wall_time_s, 1),
            "mean_env_steps_per_s": round(st.env_steps / max(st.wall_time_s, 1e-9)),
            "final_training_region": st.curriculum.region + 1,
            "regions_passed": len(st.region_switches),
            "stopped_early": self.stop_requested,
            "region_switches": st.region_switches,
            "steps_per_region": steps_per_region,
            "best_iteration": st.best_iteration,
            "best_selected_by": (f"validation: {self.suite.training.validation_trials} protocol trials, seed "
                                 f"{self.suite.training.validation_seed}") if self.validation_rows
            else "the sequential evaluation on the final region",
            "best_validation": next((r for r in self.validation_rows if r["iteration"] == st.best_iteration), None),
            "final_evaluation": {"checkpoint": "best.pt" if best.exists() else "last", "region": len(self.suite.regions), **final},
        }
        if self.suite.obstacles is not None and self.suite.protocol.obstacle_trials > 0 and self.tables:
            if self.stop_requested:
                self.echo("stopped early: Table II is left to `python -m bench tables --table 2`")
            else:
                summary["table2"] = self._table2()
        write_json(self.out / "summary.json", summary)
        self.echo(
            f"done: {st.env_steps / 1e6:.2f} M steps in {_fmt_time(st.wall_time_s)}, passed {len(st.region_switches)}"
            f"/{len(self.suite.regions)} regions. Final evaluation of {summary['final_evaluation']['checkpoint']} on "
            f"R{len(self.suite.regions)} ({final['rollouts']} rollouts): mean {final['mean_error_cm']:.2f} cm, "
            f"median {final['median_error_cm']:.2f} cm, success@1cm {final['success_at_1cm']:.1%}"
            + (f"; position {final['position_mean_error_cm']:.2f} ± {final['position_std_error_cm']:.2f} cm, "
               f"orientation {final['orientation_mean_error_deg']:.1f} ± {final['orientation_std_error_deg']:.1f}°"
               if "orientation_mean_error_deg" in final else "")
        )
        return summary

    def close(self) -> None:
        self._close_log()
        self.trainer.close()
        self.eval_env.close()


STOP_GRACE_S = float(os.environ.get("JAILER_BENCH_STOP_GRACE_S", "60"))
"""Seconds the training loop may take to end after the first SIGINT or SIGTERM before the run is
aborted (the last checkpoint and the closed logs are what it leaves); the checkpoint, export and
evaluation of ``best.pt`` that follow the loop are not timed."""


def run_suite(suite: Suite, suite_text: str, out: Path, resume: bool = False, echo=print, tables: bool = True,
              held_signals: list[int] | None = None) -> dict:
    """Train ``suite`` into ``out``. The first SIGINT (Ctrl-C) or SIGTERM stops training after the
    current iteration and still checkpoints, exports and evaluates ``best.pt`` (the summary says
    ``stopped_early``; an obstacle suite's Table II is left to ``bench tables``). Further SIGTERMs
    are ignored, a second SIGINT aborts, and a stop whose training loop does not end within
    :data:`STOP_GRACE_S` (one endless iteration, say) is aborted: the run leaves its last checkpoint.
    ``held_signals`` (from ``python -m bench``) holds signals that came while the run started; the
    first of them stops the run before its first iteration."""
    run = Run(suite, suite_text, out, echo, tables)
    main_thread = threading.main_thread()
    in_main_thread = threading.current_thread() is main_thread   # a Ray task may run elsewhere
    finished = threading.Event()

    def begin_stop(signum: int) -> None:
        """The first stop: set the flag (the loop reports it) and start the watchdog."""
        run.stop_signal = signal.Signals(signum).name
        run.stop_requested = True
        threading.Thread(target=watchdog, daemon=True).start()

    def request_stop(signum, frame) -> None:
        """Only sets the flag (the loop reports the stop); a second Ctrl-C aborts."""
        if run.stop_requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        if not run.stop_requested:
            begin_stop(signum)

    def watchdog() -> None:
        """After the grace period, interrupt the main thread with a real SIGINT (which also breaks
        a blocking wait on a worker); the handler above turns it into KeyboardInterrupt."""
        if not run.loop_exited.wait(STOP_GRACE_S) and not finished.is_set():
            run.stop_timed_out = True
            signal.pthread_kill(main_thread.ident, signal.SIGINT)

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)} if in_main_thread else {}
    if held_signals and not run.stop_requested:     # came while the run started: stop at once
        begin_stop(held_signals[0])
        echo(f"{run.stop_signal} while the run started: stopping before training; checkpointing, exporting and "
             "evaluating best.pt")
    try:
        return run.train(resume=resume)
    except KeyboardInterrupt:
        if run.stop_timed_out:
            echo(f"the stop took longer than {STOP_GRACE_S:g} s: aborted; the run folder keeps its last checkpoint")
        raise
    finally:
        finished.set()
        for s, handler in previous.items():
            signal.signal(s, handler)
        run.close()


def finetune_suite(
    suite: Suite,
    suite_text: str,
    out: Path,
    checkpoint: Path,
    updates: int,
    trials: int | None = None,
    echo=print,
) -> dict:
    """Fine-tuning as the paper did on the real Baxter (Sec. III-D): PPO continues from
    ``checkpoint`` with sequential goals in the final region only, λ_eff halved, for ``updates``
    iterations, in the suite's environment (its ``env.interface`` is the mismatched setting).
    The protocol (the suite's, with its ``protocol.interface``) is run on the policy before and
    after; ``finetune.json`` holds both rows and the settings."""
    from bench.evaluate import make_trials, run_trials, table_row
    from bench.tables import controller_params

    steps = updates * suite.env.num_robots * suite.ppo.num_steps_per_env
    tuned = suite.model_copy(update={
        # The real robot cannot be put back at a start: fine-tuning chains sequential goals only.
        "env": suite.env.model_copy(update={"start_home_share": 0.0, "start_random_share": 0.0,
                                            "start_joint_share": 0.0, "start_branch_share": 0.0}),
        "reward": suite.reward.model_copy(update={"lambda_eff": suite.reward.lambda_eff / 2}),
        "curriculum": suite.curriculum.model_copy(update={"regions": (suite.regions[-1],)}),
        "training": suite.training.model_copy(update={
            "max_env_steps": steps, "init_from": str(checkpoint), "stop_when_final_region_passes": False,
            "eval_interval": max(1, updates // 4), "checkpoint_interval": max(1, min(suite.training.checkpoint_interval,
                                                                                    updates))}),
        "obstacles": suite.obstacles,
    })
    out.mkdir(parents=True, exist_ok=True)
    run = Run(tuned, suite_text, out, echo, tables=False)
    # PPO continues where training left it: the optimiser's moments and the adaptive learning rate
    # too (a fresh Adam at the suite's initial rate undid the policy within 25 updates).
    saved = torch.load(checkpoint, weights_only=False, map_location="cpu")
    run.learner.alg.load(saved, {"optimizer": True}, strict=True)
    run.learner._multi_tensor_adam()
    echo(f"fine-tuning from {checkpoint} (iteration {saved.get('iter')}), learning rate "
         f"{run.learner.alg.learning_rate:.2e}")
    try:
        run.learner.export_jit(out / "policy_before.pt")
        summary = run.train()
    finally:
        run.close()
    robot = get_robot(suite.robot)
    n = trials or suite.protocol.trials
    shared = make_trials(robot, suite.regions[-1], n, suite.protocol.seed)
    rows = {}
    for name in ("before", "after"):
        policy = out / ("policy_before.pt" if name == "before" else "policy.pt")
        frame = run_trials(robot, "policy", controller_params(tuned, "policy", policy), shared, suite.protocol,
                           suite.env.dt)
        frame.to_csv(out / f"finetune_{name}.csv", index=False)
        rows[name] = {**table_row(frame), "std_error_cm": float(frame["final_error_cm"].std(ddof=1))}
        echo(f"{name} fine-tuning: average error {rows[name]['avg_error_cm']:.2f} ± {rows[name]['std_error_cm']:.2f} "
             f"cm, success@1cm {rows[name]['success_at_1cm']:.1%} ({n} protocol trials)")
    result = {"suite": suite.name, "suite_hash": suite_hash(suite_text), "from": str(checkpoint), "updates": updates,
              "env_steps": summary["env_steps"], "wall_time_s": summary["wall_time_s"],
              "lambda_eff": tuned.reward.lambda_eff, "interface": suite.env.interface.model_dump(),
              "protocol_interface": None if suite.protocol.interface is None else suite.protocol.interface.model_dump(),
              **rows}
    write_json(out / "finetune.json", result)
    return result
