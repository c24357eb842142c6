"""``bench run``, ``bench finetune`` and the sweep's tasks: train -> evaluate -> tabulate.

Run folder (``--out`` or the suite's ``output``):
  suite.yaml               the suite exactly as given
  checkpoints/model_I.pt   rsl-rl checkpoints every ``checkpoint_interval`` iterations (+ last.pt)
  best.pt                  the checkpoint that evaluated best on the final region
  train_log.csv            one row per iteration: steps, region, end-of-rollout error, success, steps/s
  curriculum_eval.csv      periodic evaluation on every region (the paper's Fig. 3) and curriculum.png
  validation.csv           with ``training.validation_trials``: one Table I row per validation
  policy.pt / policy.onnx  TorchScript and ONNX exports of best.pt (input: the concatenated observation)
  summary.json             final evaluation of best.pt on the final region, wall time, steps per region
  table2.csv / table2.md   with obstacles: Table II of this run's policy beside the reference controllers
  eval/                    per-trial and per-contact-event CSVs of those Table II trials
  logs/train_R<k>.mcap     every training step of every robot while training on region k (MCAP)
  logs/eval_final.mcap     the final evaluation's steps

Training and checkpoints are :class:`bench.trainer.Trainer`'s; the evaluations it runs as it goes
are the hooks here (:class:`RegionEvaluation`, :class:`Validation`).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import pandas as pd

from bench.evaluate import (
    EvaluationStopped,
    chained_env_config,
    controller_params,
    make_trials,
    pose_summary,
    rollout_outcomes,
    run_trials,
    summarize,
    table_row,
)
from bench.io import atomic_write_text, write_csv, write_json
from bench.suite import Suite, SuiteError, load_suite, suite_hash
from bench.trainer import DatasetLog, Trainer, TrainingState, fmt_time, read_rows
from jailer.env import ReachingEnv
from jailer.env.config import START_SHARE_FIELDS
from jailer.processes import STOP_SIGNALS, stop_signals_recorded
from jailer.robots import get_robot

STOP_GRACE_S = float(os.environ.get("JAILER_BENCH_STOP_GRACE_S", "60"))
"""Seconds the training loop may take to end after the first SIGINT or SIGTERM before the run is
aborted (the last checkpoint and the closed logs are what it leaves); the checkpoint, export and
evaluation of ``best.pt`` that follow the loop are not timed."""


# --- evaluation ------------------------------------------------------------------------------


def table1_trials(suite: Suite, n: int | None = None, seed: int | None = None):
    """``n`` (default ``protocol.trials``) protocol trials in the final region from ``seed``
    (default ``protocol.seed``)."""
    return make_trials(get_robot(suite.robot), suite.regions[-1], n or suite.protocol.trials,
                       suite.protocol.seed if seed is None else seed)


def run_protocol(suite: Suite, policy: Path, trials) -> pd.DataFrame:
    """The suite's protocol (its interface, dt and obstacle inputs) for an exported policy on ``trials``."""
    return run_trials(get_robot(suite.robot), "policy", controller_params(suite, "policy", policy), trials,
                      suite.protocol, suite.env.dt).frame


class RegionEvaluation:
    """Sequential-goal evaluation of the current policy on every region (the paper's Fig. 3,
    ``curriculum_eval.csv``); without validation trials the best on the final region becomes
    ``best.pt``. Also the final evaluation of the exported policy."""

    def __init__(self, suite: Suite, suite_text: str, out: Path, echo=print) -> None:
        self.suite = suite
        self.suite_text = suite_text
        self.out = out
        self.echo = echo
        self.rows: list[dict] = []
        ev = suite.evaluation
        eval_cfg = chained_env_config(suite.env, num_robots=ev.num_robots, rollout_s=ev.rollout_s,
                                      workers=min(suite.env.workers, ev.num_robots))
        # Evaluation rollouts last their full length (a penetration ends none of them), so every
        # evaluation scores the same goals; the entries are counted (sphere_collision_rate).
        eval_obstacles = (None if suite.obstacles is None else
                          suite.obstacles.model_copy(update={"end_rollout_on_penetration": False}))
        self.env = ReachingEnv(get_robot(suite.robot), eval_cfg, suite.reward, suite.regions[-1], seed=ev.seed,
                               obstacles=eval_obstacles, obstacle_region=suite.obstacle_region, pose=suite.pose)

    def due(self, trainer: Trainer) -> bool:
        return trainer.state.iteration % self.suite.training.eval_interval == 0

    def pending(self, trainer: Trainer) -> bool:
        return not self.rows or self.rows[-1]["iteration"] != trainer.state.iteration

    def write(self) -> None:
        write_csv(pd.DataFrame(self.rows), self.out / "curriculum_eval.csv")

    def resume(self, iteration: int) -> None:
        self.rows.extend(read_rows(self.out / "curriculum_eval.csv", iteration))

    def __call__(self, trainer: Trainer) -> None:
        """Evaluate the current policy on every region; keep the best on the final one."""
        st, ev = trainer.state, self.suite.evaluation
        self.echo(f"evaluating iteration {st.iteration} on R1–R{len(self.suite.regions)} "
                  f"({ev.num_robots} arms × {ev.rollouts_per_robot} goals × {ev.rollout_s:g} s per region)…")
        policy = trainer.learner.inference_policy()
        final = None
        for k, region in enumerate(self.suite.regions):
            stats = self.outcomes(policy, region, ev.rollouts_per_robot, ev.seed)
            self.rows.append(
                {"iteration": st.iteration, "env_steps": st.env_steps, "training_region": st.curriculum.region + 1,
                 "eval_region": k + 1, **stats}
            )
            final = stats
        trainer.learner.alg.train_mode()
        # With obstacles a rollout whose link spheres entered an obstacle does not count as a success.
        score = (final["success_at_1cm"] - final.get("sphere_collision_rate", 0.0), -final["mean_error_cm"])
        # Iteration 0 is the policy the run started from, unless training.distill has trained it.
        if self.suite.training.validation_trials == 0 and (st.iteration > 0 or trainer.distilled) and (
                st.best_score is None or score > st.best_score):
            st.best_score, st.best_iteration = score, st.iteration
            trainer.save(self.out / "best.pt")
        self.echo(
            f"eval it {st.iteration}: "
            + " | ".join(
                f"R{r['eval_region']} {r['mean_error_cm']:.2f} cm ({r['success_at_1cm']:.0%}"
                + (f", {r['sphere_collision_rate']:.0%} into obstacles)" if "sphere_collision_rate" in r else ")")
                + (f" {r['position_mean_error_cm']:.2f} cm {r['orientation_mean_error_deg']:.1f}°"
                   if "orientation_mean_error_deg" in r else "")
                for r in self.rows[-len(self.suite.regions):]
            )
        )

    def outcomes(self, policy, region, rollouts: int, seed: int) -> dict:
        """:func:`bench.evaluate.summarize` of sequential evaluation rollouts, with the obstacle
        entry rate for obstacle suites and the position and orientation errors for pose suites."""
        ended = rollout_outcomes(self.env, policy, region, rollouts, seed)
        stats = summarize(ended.error, ended.touched if self.suite.obstacles is not None else None)
        if ended.pose_error is not None:
            stats.update(pose_summary(*ended.pose_error))
        return stats

    def close(self) -> None:
        self.env.close()


class Validation:
    """The Table I protocol on the validation trials (``training.validation_seed``, never the
    table's seed) every ``validation_interval`` iterations once training is on the final region;
    the best (success@1cm, then the lower average error) becomes ``best.pt`` (``validation.csv``)."""

    def __init__(self, suite: Suite, out: Path, echo=print) -> None:
        self.suite = suite
        self.out = out
        self.echo = echo
        self.rows: list[dict] = []
        self._trials = None

    def _on(self, trainer: Trainer) -> bool:
        # A distilled policy was trained on the final region, wherever the curriculum stands.
        return self.suite.training.validation_trials > 0 and (
            trainer.rule.on_final_region(trainer.state.curriculum) or (trainer.distilled and trainer.state.iteration == 0))

    def due(self, trainer: Trainer) -> bool:
        it = trainer.state.iteration
        return self._on(trainer) and it > 0 and it % self.suite.training.validation_interval == 0

    def pending(self, trainer: Trainer) -> bool:
        return self._on(trainer) and (not self.rows or self.rows[-1]["iteration"] != trainer.state.iteration)

    def write(self) -> None:
        if self.rows:
            write_csv(pd.DataFrame(self.rows), self.out / "validation.csv")

    def resume(self, iteration: int) -> None:
        self.rows.extend(read_rows(self.out / "validation.csv", iteration))

    def __call__(self, trainer: Trainer) -> None:
        st, training = trainer.state, self.suite.training
        if self._trials is None:
            self._trials = table1_trials(self.suite, training.validation_trials, training.validation_seed)
        policy = trainer.checkpoint_dir / "validation_policy.pt"
        trainer.learner.export_jit(policy)
        frame = run_protocol(self.suite, policy, self._trials)
        row = {"iteration": st.iteration, "env_steps": st.env_steps, **table_row(frame)}
        self.rows.append(row)
        score = (row["success_at_1cm"], -row["avg_error_cm"])
        best = st.best_score is None or score > tuple(st.best_score)
        if best:
            st.best_score, st.best_iteration = score, st.iteration
            trainer.save(self.out / "best.pt")
        self.echo(f"validation it {st.iteration} ({row['trials']} protocol trials, seed {training.validation_seed}): "
                  f"success@1cm {row['success_at_1cm']:.1%}, average {row['avg_error_cm']:.2f} cm, p99 "
                  f"{row['p99_error_cm']:.2f} cm, {row['trials_above_5cm']} above 5 cm" + (" (best so far)" if best else ""))


def evaluate(trainer: Trainer, evaluation: RegionEvaluation) -> dict:
    """Export ``best.pt`` (or the last policy) and evaluate it on the final region
    (``logs/eval_final.mcap``); returns the final evaluation."""
    from bench.export import export_policy

    suite, out, echo = trainer.suite, trainer.out, trainer.echo
    best = out / "best.pt"
    if best.exists():
        trainer.learner.load(best)
    trainer.learner.export_jit(out / "policy.pt")
    export_policy(trainer.learner, suite, trainer.suite_text, out)
    policy = trainer.learner.inference_policy()
    echo(f"final evaluation of {'best.pt' if best.exists() else 'the last policy'} on R{len(suite.regions)}…")
    log = DatasetLog(suite, trainer.suite_text, out / "logs")
    log.open("eval_final", evaluation.env, len(suite.regions), trainer.state.iteration)
    ev = suite.evaluation
    try:
        final = evaluation.outcomes(policy, suite.regions[-1], ev.final_rollouts_per_robot, ev.seed + 1)
    finally:
        log.close()
    return {"checkpoint": "best.pt" if best.exists() else "last", "region": len(suite.regions), **final}


# --- tables -----------------------------------------------------------------------------------


TABLE2_LEFT = "stopped early: Table II is left to `python -m bench tables --table 2`"


def table2(suite: Suite, out: Path, echo=print, stop: Callable[[], bool] | None = None) -> list[dict] | None:
    """Table II for the run's policy beside the committed rows' controllers (a committed
    obstacle-aware policy as ``<row>_committed``), on the suite's obstacle trials and its
    blocking trials (``protocol.blocking_trials``): ``table2.csv``/``.md`` and per-trial CSVs
    under ``eval/``. A committed row of ``results/table2.csv`` whose controller, suite, policy and
    trials are unchanged is kept, with its per-trial CSVs (:func:`bench.tables.table2_rows`), so the
    run evaluates its own policy's rows. Once ``stop()`` is true (a stop signal) the table's workers
    are ended and nothing is written; returns None then."""
    from bench.project import Project
    from bench.tables import TABLE2, Entry, read_table2, table2_rows, write_table2

    project = Project.here()
    protocol = suite.protocol
    own = Entry("policy_obstacles", str((out / "suite.yaml").resolve()), "policy", str((out / "policy.pt").resolve()))

    def committed(entry: Entry) -> bool:
        policy = entry.policy_file
        return policy is None or (project.path(policy).exists()
                                  and project.path(policy).resolve() != Path(own.policy_file))

    entries = [own, *(replace(e, controller=f"{e.controller}_committed") if e.controller == own.controller
                      else e for e in TABLE2 if committed(e))]
    blocking = f" and {protocol.blocking_trials} blocking trials" if protocol.blocking_trials else ""
    echo(f"Table II: {', '.join(e.controller for e in entries)} on {protocol.obstacle_trials} trials"
         f"{blocking} for each of {list(protocol.obstacle_counts)} obstacles…")
    try:
        rows = table2_rows(project, suite, entries, protocol.obstacle_trials, protocol.obstacle_counts,
                           out / "eval", echo=echo, blocking_n=protocol.blocking_trials, stop=stop,
                           previous=read_table2(project.results / "table2.csv"), previous_eval_dir=project.eval_dir)
    except EvaluationStopped as exc:
        echo(f"Table II {exc}")
        return None
    write_table2(project, rows, out)
    return rows


def _steps_per_region(st: TrainingState) -> dict[str, int]:
    steps, previous = {}, 0
    for switch in st.region_switches:
        steps[f"R{switch['from_region']}"] = switch["env_steps"] - previous
        previous = switch["env_steps"]
    if f"R{st.curriculum.region + 1}" not in steps:
        steps[f"R{st.curriculum.region + 1}"] = st.env_steps - previous
    return steps


def tabulate(trainer: Trainer, evaluation: RegionEvaluation, validation: Validation, final: dict,
             tables: bool = True) -> dict:
    """``curriculum.png``, Table II for an obstacle suite (with ``tables``, unless stopped) and
    ``summary.json``; returns the summary."""
    from bench.plots import plot_curriculum

    suite, st, out, echo = trainer.suite, trainer.state, trainer.out, trainer.echo
    if evaluation.rows:         # a stop during training.distill comes before the first evaluation
        plot_curriculum(pd.DataFrame(evaluation.rows), st.region_switches, suite, out / "curriculum.png")
    summary = {
        "suite": suite.name,
        "suite_hash": suite_hash(trainer.suite_text),
        "seed": suite.seed,
        "reward": suite.reward.model_dump(),
        "iterations": st.iteration,
        "env_steps": st.env_steps,
        "wall_time_s": round(st.wall_time_s, 1),
        "mean_env_steps_per_s": round(st.env_steps / max(st.wall_time_s, 1e-9)),
        "final_training_region": st.curriculum.region + 1,
        "regions_passed": len(st.region_switches),
        "stopped_early": trainer.stop_requested,
        "region_switches": st.region_switches,
        "steps_per_region": _steps_per_region(st),
        "best_iteration": st.best_iteration,
        "best_selected_by": (f"validation: {suite.training.validation_trials} protocol trials, seed "
                             f"{suite.training.validation_seed}") if validation.rows
        else "the sequential evaluation on the final region",
        "best_validation": next((r for r in validation.rows if r["iteration"] == st.best_iteration), None),
        "final_evaluation": final,
    }
    distillation = trainer.distillation_summary()
    if distillation is not None:
        summary["distillation"] = distillation
    if suite.has_table2 and tables:
        rows = None if trainer.stop_requested else table2(suite, out, echo, stop=lambda: trainer.stop_requested)
        if rows is None:
            echo(TABLE2_LEFT)
        else:
            summary["table2"] = rows
        summary["stopped_early"] = trainer.stop_requested
    write_json(out / "summary.json", summary)
    distilled = summary.get("distillation")
    echo(
        (f"distilled: {distilled['env_steps'] / 1e6:.2f} M steps in {distilled['rounds']} rounds, "
         f"{fmt_time(distilled['wall_time_s'])}; " if distilled else "") +
        f"done: {st.env_steps / 1e6:.2f} M steps in {fmt_time(st.wall_time_s)}, passed {len(st.region_switches)}"
        f"/{len(suite.regions)} regions. Final evaluation of {final['checkpoint']} on "
        f"R{len(suite.regions)} ({final['rollouts']} rollouts): mean {final['mean_error_cm']:.2f} cm, "
        f"median {final['median_error_cm']:.2f} cm, success@1cm {final['success_at_1cm']:.1%}"
        + (f"; position {final['position_mean_error_cm']:.2f} ± {final['position_std_error_cm']:.2f} cm, "
           f"orientation {final['orientation_mean_error_deg']:.1f} ± {final['orientation_std_error_deg']:.1f}°"
           if "orientation_mean_error_deg" in final else "")
    )
    return summary


# --- the commands -----------------------------------------------------------------------------


@contextlib.contextmanager
def stop_on_signals(trainer: Trainer, echo=print, held_signals: list[int] | None = None):
    """The first SIGINT or SIGTERM sets ``trainer.stop_requested`` (the loop ends after the current
    iteration); further SIGTERMs are ignored, a second SIGINT aborts, and a loop that does not end
    within :data:`STOP_GRACE_S` is aborted. ``held_signals`` came while the run started: the first
    stops it before its first iteration."""
    main_thread = threading.main_thread()
    in_main_thread = threading.current_thread() is main_thread   # a Ray task may run elsewhere
    finished = threading.Event()
    timed_out = threading.Event()

    def begin_stop(signum: int) -> None:
        """The first stop: set the flag (the loop reports it) and start the watchdog."""
        trainer.stop_signal = signal.Signals(signum).name
        trainer.stop_requested = True
        threading.Thread(target=watchdog, daemon=True).start()

    def request_stop(signum, frame) -> None:
        """Only sets the flag (the loop reports the stop); a second Ctrl-C aborts."""
        if trainer.stop_requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        if not trainer.stop_requested:
            begin_stop(signum)

    def watchdog() -> None:
        """After the grace period, interrupt the main thread with a real SIGINT (which also breaks
        a blocking wait on a worker); the handler above turns it into KeyboardInterrupt."""
        if not trainer.loop_exited.wait(STOP_GRACE_S) and not finished.is_set():
            timed_out.set()
            signal.pthread_kill(main_thread.ident, signal.SIGINT)

    previous = {s: signal.signal(s, request_stop) for s in STOP_SIGNALS} if in_main_thread else {}
    if held_signals and not trainer.stop_requested:     # came while the run started: stop at once
        begin_stop(held_signals[0])
        echo(f"{trainer.stop_signal} while the run started: stopping before training; checkpointing, exporting and "
             "evaluating best.pt")
    try:
        yield
    except KeyboardInterrupt:
        if timed_out.is_set():
            echo(f"the stop took longer than {STOP_GRACE_S:g} s: aborted; the run folder keeps its last checkpoint")
        raise
    finally:
        finished.set()
        for s, handler in previous.items():
            signal.signal(s, handler)


def run_suite(suite: Suite, suite_text: str, out: Path, resume: bool = False, echo=print, tables: bool = True,
              held_signals: list[int] | None = None) -> dict:
    """Train ``suite`` into ``out``, evaluate ``best.pt``, tabulate; returns the summary. A first
    SIGINT or SIGTERM stops training after the current iteration (:func:`stop_on_signals`); the run
    still checkpoints, exports and evaluates ``best.pt`` (the summary says ``stopped_early``; an
    obstacle suite's Table II is left to ``bench tables``)."""
    trainer = Trainer(suite, suite_text, out, echo)
    evaluation, validation = RegionEvaluation(suite, suite_text, out, echo), Validation(suite, out, echo)
    try:
        with stop_on_signals(trainer, echo, held_signals):
            trainer.train(resume=resume, hooks=(evaluation, validation))
            final = evaluate(trainer, evaluation)
            return tabulate(trainer, evaluation, validation, final, tables)
    finally:
        trainer.close()
        evaluation.close()


def run_ensemble(suite: Suite, suite_text: str, out: Path, resume: bool = False, echo=print, tables: bool = True,
                 held_signals: list[int] | None = None) -> dict:
    """``training.distill.members``: each student distilled by :func:`run_suite` in a run folder of its
    own, ``members/<i>`` (the first with the suite's own settings), one after another in this process
    or, with ``training.distill.concurrent_members`` > 1, that many at a time in processes of their own
    (:mod:`bench.members`; the same students to the bit); then the mean of their actions exported as
    the run's policy (:func:`bench.export.export_ensemble`) and, for an obstacle suite, its Table II;
    returns the summary. With ``resume`` a member that finished is kept and one that stopped
    continues; a stop ends the run after the members in training, without an ensemble."""
    import json
    import time

    from bench.export import export_ensemble
    from bench.members import MemberJob, train_members

    started = time.time()
    members = suite.member_suites()
    summaries: dict[int, dict] = {}
    jobs = []
    for i, member in enumerate(members):
        folder = out / "members" / str(i)
        finished = folder / "summary.json"
        previous = json.loads(finished.read_text()) if resume and finished.exists() else None
        if previous is not None and not previous["stopped_early"]:
            kept, _ = load_suite(folder / "suite.yaml")   # the ensemble's suite, or one member's
            kept_members = kept.member_suites() if kept.training.distill and kept.training.distill.members else ()
            if i < len(kept_members):
                kept = kept_members[i]
            if kept.model_dump(mode="json", exclude={"output"}) != member.model_dump(mode="json", exclude={"output"}):
                raise SuiteError(f"{folder}: this member was trained with other settings than "
                                 f"{'the suite' if i == 0 else f'training.distill.members[{i - 1}]'} now gives; "
                                 "--force trains the ensemble afresh")
            echo(f"ensemble member {i + 1}/{len(members)}: finished in {folder}, kept")
            summaries[i] = previous
            continue
        jobs.append(MemberJob(i, member, folder, resume and (folder / "checkpoints").exists()))
    at_once = min(suite.training.distill.concurrent_members, len(jobs))
    if at_once > 1 and (suite.env.workers > 1 or suite.training.distill.fit_threads > 1 or at_once > os.cpu_count()):
        echo(f"note: {at_once} members at a time, each with {max(1, suite.env.workers)} simulation process(es) and "
             f"{suite.training.distill.fit_threads} fit thread(s), on {os.cpu_count()} cores: members that want more "
             "than a core each wait on each other (two with 2 of each ran 1.3 times slower than one after the other on "
             "2 cores); env.workers 1 and fit_threads 1 give each member one core")
    if at_once > 1:
        summaries.update(train_members(jobs, suite_text, at_once, len(members), echo, held_signals))
    else:
        for job in jobs:
            echo(f"ensemble member {job.index + 1}/{len(members)} into {job.folder}")
            summaries[job.index] = run_suite(job.suite, suite_text, job.folder, resume=job.resume, echo=echo,
                                             tables=False, held_signals=held_signals if job is jobs[0] else None)
            if summaries[job.index]["stopped_early"]:
                break
    stopped = [summaries[i] for i in sorted(summaries) if summaries[i]["stopped_early"]]
    if stopped or len(summaries) < len(members):
        echo("stopped early: the ensemble is left to `python -m bench run --resume`")
        return stopped[0] if stopped else {"suite": suite.name, "stopped_early": True}
    policies = [out / "members" / str(i) / "policy.pt" for i in range(len(members))]
    export_ensemble(suite, suite_text, out, policies)
    atomic_write_text(out / "suite.yaml", suite_text)
    ordered = [summaries[i] for i in range(len(members))]
    summary = {
        "suite": suite.name,
        "suite_hash": suite_hash(suite_text),
        "seed": suite.seed,
        "ensemble": [{"folder": str(policy.parent.relative_to(out)),
                      "distill": m.training.distill.model_dump(mode="json", exclude={"members"}),
                      "distillation": s.get("distillation"), "final_evaluation": s.get("final_evaluation")}
                     for policy, m, s in zip(policies, members, ordered)],
        "wall_time_s": round(sum(s["wall_time_s"] + s.get("distillation", {}).get("wall_time_s", 0.0)
                                 for s in ordered), 1),
        "concurrent_members": at_once if jobs else None,
        "elapsed_s": round(time.time() - started, 1),
        "stopped_early": False,
    }
    echo(f"ensemble of {len(members)} students: policy.pt, policy.onnx (the mean of their actions) in {out}")
    if suite.has_table2 and tables:
        with stop_signals_recorded() as stops:
            rows = table2(suite, out, echo, stop=lambda: bool(stops))
        if rows is None:
            echo(TABLE2_LEFT)
            summary["stopped_early"] = True
        else:
            summary["table2"] = rows
    write_json(out / "summary.json", summary)
    return summary


def finetune_settings(suite: Suite, checkpoint: Path, updates: int) -> Suite:
    """The suite of a fine-tuning from ``checkpoint``: sequential goals in the final region only,
    λ_eff halved, ``updates`` iterations."""
    steps = updates * suite.env.num_robots * suite.ppo.num_steps_per_env
    return suite.model_copy(update={
        # The real robot cannot be put back at a start: fine-tuning chains sequential goals only.
        "env": suite.env.model_copy(update=dict.fromkeys(START_SHARE_FIELDS, 0.0)),
        "reward": suite.reward.model_copy(update={"lambda_eff": suite.reward.lambda_eff / 2}),
        "curriculum": suite.curriculum.model_copy(update={"regions": (suite.regions[-1],)}),
        "training": suite.training.model_copy(update={
            # PPO continues where training left it: the optimiser's moments and the adaptive learning
            # rate too (a fresh Adam at the suite's initial rate undid the policy within 25 updates).
            "max_env_steps": steps, "init_from": str(checkpoint), "transfer_optimizer": True,
            "stop_when_final_region_passes": False,
            "eval_interval": max(1, updates // 4), "checkpoint_interval": max(1, min(suite.training.checkpoint_interval,
                                                                                    updates))}),
        "obstacles": suite.obstacles,
    })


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
    tuned = finetune_settings(suite, checkpoint, updates)
    out.mkdir(parents=True, exist_ok=True)
    trainer = Trainer(tuned, suite_text, out, echo)
    evaluation, validation = RegionEvaluation(tuned, suite_text, out, echo), Validation(tuned, out, echo)
    try:
        echo(f"fine-tuning from {checkpoint} (iteration {trainer.init_iteration}), learning rate "
             f"{trainer.learner.alg.learning_rate:.2e}")
        trainer.learner.export_jit(out / "policy_before.pt")
        trainer.train(hooks=(evaluation, validation))
        summary = tabulate(trainer, evaluation, validation, evaluate(trainer, evaluation), tables=False)
    finally:
        trainer.close()
        evaluation.close()
    n = trials or suite.protocol.trials
    shared = table1_trials(suite, n)
    rows = {}
    for name in ("before", "after"):
        frame = run_protocol(tuned, out / ("policy_before.pt" if name == "before" else "policy.pt"), shared)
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
