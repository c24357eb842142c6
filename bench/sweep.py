"""``bench sweep``: every (suite, seed) trained and evaluated as Ray tasks, with seed-level tables.

A sweep folder holds::

  manifest.json                 one entry per task: suite, seed, suite hash, kind, status, times, paths
  suites/<name>-s<seed>.yaml    the suite with its ``seed`` replaced (the text whose hash keys the task)
  runs/<name>-s<seed>/          the run folder of ``bench run`` (checkpoints, policy, summary, logs)
  runs/<name>-s<seed>/train.log the task's output
  eval/<name>-s<seed>.csv       per-trial Table I protocol results of the run's policy (and table2 rows)
  table1_seeds.csv / .md        per-seed rows, then mean, std and a 95 % t interval across seeds

Ray does the scheduling: one task per training run, pinned to ``max(1, env.workers)`` CPUs, and one
per evaluation, pinned to ``max(1, protocol.workers)`` CPUs, released when the run finishes. A task
that asks for more CPUs than the largest node has would never be scheduled (the sweep would wait
forever): it is given the largest node's CPUs instead, and the sweep says so.
Without ``address`` a local Ray instance is started with this machine's CPUs; with one the sweep
joins that cluster. Nothing here schedules on its own.

Idempotent: a task whose outputs exist for the same suite hash is skipped (``done``); a training
run that was interrupted restarts from its ``checkpoints/last.pt`` (``--resume``). A task that
raises is marked ``failed`` with its log path; the others carry on. Each finished task records
the Ray node and host it ran on (``outputs.node_id``, ``outputs.host``). The manifest, markers and
tables are written atomically, and a training task holds its run folder's lock
(:func:`bench.runfolder.run_folder_lock`).
"""

from __future__ import annotations

import json
import os
import re
import socket
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from bench.io import atomic_write_text, dumps_json, write_csv, write_json
from bench.suite import load_suite, parse_suite, suite_hash

SEED_LINE = re.compile(r"^seed:\s*[-+]?\d+\s*(#.*)?$", re.MULTILINE)
FIGURES2 = ("collision_free", "force_ratio_mean", "avg_error_cm", "success_at_1cm")


def seeded_text(text: str, seed: int) -> str:
    """The suite text with its top-level ``seed`` set to ``seed`` (added when absent)."""
    if SEED_LINE.search(text):
        return SEED_LINE.sub(f"seed: {seed}", text, count=1)
    return text.rstrip("\n") + f"\nseed: {seed}\n"


@dataclass
class Task:
    """One unit of a sweep, as the manifest records it."""

    key: str
    kind: str  # "train" or "eval"
    suite: str
    seed: int
    suite_hash: str
    suite_file: str
    run_dir: str
    log: str
    status: str = "pending"  # pending | running | done | failed
    attempts: int = 0
    completions: int = 0
    started: float | None = None
    finished: float | None = None
    error: str | None = None
    outputs: dict = field(default_factory=dict)


# --- the work done inside Ray tasks (plain functions, so they can be tested without Ray) ----------


def where() -> dict[str, str]:
    """The Ray node id (empty outside Ray) and host name of the calling process."""
    node = ""
    try:
        import ray

        if ray.is_initialized():
            node = ray.get_runtime_context().get_node_id()
    except ImportError:
        pass
    return {"node_id": node, "host": socket.gethostname()}



def train_task(suite_file: str, run_dir: str, log: str) -> dict:
    """Train one (suite, seed): ``bench run`` in the run folder, resuming from its last checkpoint."""
    from bench.pipeline import run_suite
    from bench.runfolder import run_folder_lock

    suite, text = load_suite(suite_file)
    out = Path(run_dir)
    Path(log).parent.mkdir(parents=True, exist_ok=True)
    with run_folder_lock(out), open(log, "a") as stream:
        resume = (out / "checkpoints" / "last.pt").exists()

        def echo(line: str) -> None:
            stream.write(line + "\n")
            stream.flush()

        echo(f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} {'resuming' if resume else 'starting'} {suite_file}")
        summary = run_suite(suite, text, out, resume=resume, echo=echo, tables=False)
    return {"summary": str(out / "summary.json"), "final_evaluation": summary["final_evaluation"], **where()}


def eval_task(suite_file: str, run_dir: str, eval_csv: str, trials: int | None) -> dict:
    """The Table I protocol (the suite's trials and seed) for the run's exported policy; with
    obstacles also the suite's Table II trials for that policy. Returns the table rows."""
    from bench.evaluate import table_row
    from bench.pipeline import run_protocol, table1_trials
    from bench.project import Project
    from bench.tables import Entry, table2_rows

    suite, text = load_suite(suite_file)
    policy = Path(run_dir) / "policy.pt"
    frame = run_protocol(suite, policy, table1_trials(suite, trials))
    write_csv(frame, eval_csv)
    result = {"table1": {"suite": suite.name, "seed": suite.seed, "suite_hash": suite_hash(text), **table_row(frame)}}
    if suite.has_table2:
        entry = Entry("policy_obstacles", str(Path(suite_file).resolve()), "policy", str(policy.resolve()))
        rows = table2_rows(Project.here(), suite, [entry], trials or suite.protocol.obstacle_trials, suite.protocol.obstacle_counts,
                           echo=lambda line: None)
        result["table2"] = [{"suite": suite.name, "seed": suite.seed, **row} for row in rows]
    write_json(Path(eval_csv).with_suffix(".json"), result)
    return {**result, **where()}


# --- the sweep -----------------------------------------------------------------------------------


class Sweep:
    """Plans the tasks of ``suites × seeds`` in ``folder`` and keeps the manifest."""

    def __init__(self, folder: Path, suite_files: list[str], seeds: int, trials: int | None = None) -> None:
        self.folder = Path(folder)
        self.trials = trials
        self.manifest_path = self.folder / "manifest.json"
        previous = self._read_manifest()
        self.tasks: dict[str, Task] = {}
        for suite_file in suite_files:
            suite, text = load_suite(suite_file)
            for seed in range(seeds):
                self._plan(suite.name, seeded_text(text, seed), seed, previous)

    def _read_manifest(self) -> dict[str, Task]:
        if not self.manifest_path.exists():
            return {}
        data = json.loads(self.manifest_path.read_text())
        return {t["key"]: Task(**t) for t in data["tasks"]}

    def _plan(self, name: str, text: str, seed: int, previous: dict[str, Task]) -> None:
        parse_suite(text, f"{name} seed {seed}")
        digest = suite_hash(text)
        stem = f"{name}-s{seed}"
        suite_file = self.folder / "suites" / f"{stem}.yaml"
        if not suite_file.exists() or suite_file.read_text() != text:
            atomic_write_text(suite_file, text)
        run_dir = self.folder / "runs" / stem
        for kind in ("train", "eval"):
            key = f"{kind}:{stem}:{digest}"
            log = run_dir / "train.log" if kind == "train" else self.folder / "eval" / f"{stem}.log"
            task = previous.get(key) or Task(key, kind, name, seed, digest, str(suite_file), str(run_dir), str(log))
            if task.status == "running":  # interrupted: plan it again
                task.status = "pending"
            if task.status != "done" and self.is_done(task):
                task.status = "done"
            self.tasks[key] = task

    def eval_csv(self, task: Task) -> Path:
        return self.folder / "eval" / f"{task.suite}-s{task.seed}.csv"

    def is_done(self, task: Task) -> bool:
        """Whether the task's outputs exist for its suite hash."""
        if task.kind == "train":
            summary = Path(task.run_dir) / "summary.json"
            return summary.exists() and json.loads(summary.read_text()).get("suite_hash") == task.suite_hash
        result = self.eval_csv(task).with_suffix(".json")
        return result.exists() and json.loads(result.read_text())["table1"]["suite_hash"] == task.suite_hash

    def save(self) -> None:
        data = {"folder": str(self.folder), "updated": time.strftime("%Y-%m-%d %H:%M:%S"),
                "tasks": [asdict(t) for t in self.tasks.values()]}
        atomic_write_text(self.manifest_path, dumps_json(data))

    def counts(self) -> dict[str, int]:
        out = {s: 0 for s in ("done", "running", "failed", "pending")}
        for task in self.tasks.values():
            out[task.status] += 1
        return out

    def train_of(self, task: Task) -> Task:
        return self.tasks[task.key.replace("eval:", "train:", 1)]


def _cpus_for(task: Task) -> int:
    suite, _ = load_suite(task.suite_file)
    workers = suite.env.workers if task.kind == "train" else suite.protocol.workers
    return max(1, workers)


def largest_node_cpus(nodes: list[dict]) -> int | None:
    """The CPUs of the largest live node of ``ray.nodes()`` (None if none reports CPUs)."""
    cpus = [node.get("Resources", {}).get("CPU", 0) for node in nodes if node.get("Alive", True)]
    return int(max(cpus)) if cpus and max(cpus) >= 1 else None


def run_sweep(
    folder: Path,
    suite_files: list[str],
    seeds: int,
    address: str | None = None,
    trials: int | None = None,
    echo=print,
    poll_s: float = 5.0,
) -> Sweep:
    """Run every pending task of the sweep on Ray; returns the sweep with its final manifest."""
    import ray

    sweep = Sweep(folder, suite_files, seeds, trials)
    sweep.save()
    if address is None:
        ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=address, log_to_driver=False)
    try:
        _drive(ray, sweep, echo, poll_s)
    finally:
        ray.shutdown()
    write_seed_tables(sweep)
    return sweep


def _drive(ray, sweep: Sweep, echo, poll_s: float) -> None:
    remote_train = ray.remote(max_retries=0)(train_task)
    remote_eval = ray.remote(max_retries=0)(eval_task)
    in_flight: dict = {}
    durations: list[float] = []
    began = time.time()
    largest = largest_node_cpus(ray.nodes())
    capped: set[tuple[str, str]] = set()

    def submit(task: Task) -> None:
        cpus = _cpus_for(task)
        if largest is not None and cpus > largest:
            if (task.kind, task.suite) not in capped:
                capped.add((task.kind, task.suite))
                echo(f"note: {task.kind} tasks of {task.suite} ask for {cpus} CPUs (their workers), "
                     f"the largest node has {largest}: they get {largest}")
            cpus = largest
        if task.kind == "train":
            ref = remote_train.options(num_cpus=cpus).remote(task.suite_file, task.run_dir, task.log)
        else:
            ref = remote_eval.options(num_cpus=cpus).remote(task.suite_file, task.run_dir,
                                                            str(sweep.eval_csv(task)), sweep.trials)
        task.status, task.attempts, task.started, task.error = "running", task.attempts + 1, time.time(), None
        in_flight[ref] = task

    while True:
        for task in sweep.tasks.values():
            if task.status != "pending":
                continue
            if task.kind == "eval":
                train = sweep.train_of(task)
                if train.status == "failed":
                    task.status, task.error = "failed", f"its training run failed (see {train.log})"
                    continue
                if train.status != "done":
                    continue
            submit(task)
        sweep.save()
        if not in_flight:
            break
        ready, _ = ray.wait(list(in_flight), num_returns=1, timeout=poll_s)
        for ref in ready:
            task = in_flight.pop(ref)
            task.finished = time.time()
            try:
                task.outputs = ray.get(ref)
                task.status, task.completions = "done", task.completions + 1
                durations.append(task.finished - task.started)
            except Exception as exc:  # noqa: BLE001 (a failed run is reported, the sweep goes on)
                task.status = "failed"
                cause = getattr(exc, "cause", None) or exc
                task.error = "".join(traceback.format_exception_only(type(cause), cause)).strip()
                Path(task.log).parent.mkdir(parents=True, exist_ok=True)
                with open(task.log, "a") as stream:
                    stream.write(f"--- failed: {task.error}\n")
                echo(f"FAILED {task.kind} {task.suite} seed {task.seed}: {task.error} (log: {task.log})")
        echo(_progress(sweep, durations, len(in_flight), time.time() - began))
    sweep.save()


def _progress(sweep: Sweep, durations: list[float], running: int, elapsed: float) -> str:
    c = sweep.counts()
    left = c["pending"] + c["running"]
    eta = "?"
    if durations and left:
        eta = f"{int(np.mean(durations) * left / max(1, running)) // 60:d} min"
    elif not left:
        eta = "0 min"
    return (f"sweep: {c['done']} done, {c['running']} running, {c['failed']} failed, {c['pending']} pending "
            f"| {int(elapsed)} s elapsed | ETA {eta}")


# --- seed-level tables ---------------------------------------------------------------------------

def write_seed_tables(sweep: Sweep) -> dict[str, Path]:
    """table1_seeds.csv/.md (and table2_seeds for obstacle suites) from the finished evaluations."""
    from bench.tables import PAPER_TABLE1, PAPER_TABLE2, SEED_FIGURES, seed_statistics, write_seed_table

    table1, table2 = [], []
    for task in sweep.tasks.values():
        if task.kind == "eval" and task.status == "done":
            result = json.loads(sweep.eval_csv(task).with_suffix(".json").read_text())
            table1.append(result["table1"])
            table2.extend(result.get("table2", []))
    written = {}
    if table1:  # strict JSON holds a missing figure (NaN) as null: back to NaN
        stats = seed_statistics(pd.DataFrame(table1).astype({f: float for f in SEED_FIGURES}), SEED_FIGURES,
                                ["suite"])
        paper = PAPER_TABLE1["policy"]
        stats["paper_success_at_1cm"], stats["paper_avg_error_cm"] = paper["success_at_1cm"], paper["avg_error_cm"]
        written["table1"] = write_seed_table(stats, sweep.folder / "table1_seeds", SEED_FIGURES,
                                   "Table I across seeds (the policy of each suite; paper: one run, "
                                   f"{paper['success_at_1cm']:.1%} success@1cm, {paper['avg_error_cm']} cm)")
    if table2:
        stats = seed_statistics(pd.DataFrame(table2).astype({f: float for f in FIGURES2}), FIGURES2,
                                ["suite", "obstacles"])
        for count, figures in PAPER_TABLE2.items():
            for key, value in figures.items():
                stats.loc[stats["obstacles"] == count, f"paper_{key}"] = value
        written["table2"] = write_seed_table(stats, sweep.folder / "table2_seeds", FIGURES2,
                                   "Table II across seeds (obstacle-aware policy of each suite)")
    return written
