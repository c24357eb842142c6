"""``bench tables``: which tables, rows and per-trial CSVs a request (re)writes, then their evaluation.

Every table and per-trial CSV that would be replaced is checked before the first trial: one holding
more trials or more rows than the new one is kept (a one-line :class:`SuiteError`) unless ``force``.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from bench import tables
from bench.io import write_csv
from bench.project import Project
from bench.runfolder import check_writable
from bench.suite import SuiteError, load_suite

Echo = Callable[[str], None]


@dataclass(frozen=True)
class TablesRequest:
    """What ``bench tables`` was asked for (its options, parsed)."""

    table: str = "all"
    """"1", "2", "robots" or "all"."""
    trials: int | None = None
    controllers: tuple[str, ...] = ()
    """Table I: only these rows; the others are kept from ``table1.csv``."""
    fresh: bool = False
    seed_runs: tuple[Path, ...] = ()
    add: tuple[str, ...] = ()
    """``NAME=SPEC`` of every ``--add``."""
    force: bool = False
    update_regression: bool = False

    @property
    def which(self) -> set[str]:
        return {"1", "2", "robots"} if self.table == "all" else {self.table}


def regenerate(project: Project, request: TablesRequest, echo: Echo = print) -> None:
    """Regenerate the tables of ``request``: the regression figures, added rows, the seed table or
    the tables themselves."""
    if request.update_regression:
        update_regression(project, request.which, echo)
        return
    check_writable(project.eval_dir, "results folder")
    if request.add:
        add(project, request, echo)
    elif request.seed_runs:
        seed_table(project, request, echo)
    else:
        committed_tables(project, request, echo)


def update_regression(project: Project, which: set[str], echo: Echo = print) -> None:
    """Rewrite the fixed-seed figures CI checks, of the tables in ``which``."""
    if "1" in which:
        figures = tables.regression_figures(project)
        tables.write_regression(figures, project.regression_file)
        echo(f"wrote {project.regression_file}: " + json.dumps(figures["figures"]))
    if "2" in which:
        figures = tables.regression2_figures(project)
        tables.write_regression(figures, project.regression2_file)
        echo(f"wrote {project.regression2_file}: " + json.dumps(figures["figures"]))
    if "robots" in which:
        figures = tables.robot_regression_figures(project)
        tables.write_regression(figures, project.regression_robots_file)
        echo(f"wrote {project.regression_robots_file}: " + json.dumps(figures["figures"]))


def committed_tables(project: Project, request: TablesRequest, echo: Echo = print) -> None:
    """Tables I, II and the robots table (those of ``request.which``) on their shared trials; the
    rows whose policy is not committed are skipped."""
    which, force, eval_dir = request.which, request.force, project.eval_dir
    table1_trials = request.trials or 1000
    table1 = [e for e in tables.TABLE1 if e.policy_file is None or project.path(e.policy_file).exists()]
    table2_suite = table2_trials = None
    table2 = [e for e in tables.TABLE2 if e.policy_file is None or project.path(e.policy_file).exists()]
    goals = math.ceil((request.trials or tables.SEQUENTIAL_GOALS * tables.SEQUENTIAL_ROBOTS) / tables.SEQUENTIAL_ROBOTS)
    robot_rows = [r for r in tables.ROBOT_ROWS if project.path(r.policy_file).exists()]
    if "1" in which:
        names = [e.controller for e in tables.TABLE1]
        unknown = sorted(set(request.controllers) - set(names))
        if unknown:
            raise SuiteError(f"--controllers {','.join(unknown)}: not a Table I row; allowed: {', '.join(names)}")
        redo = [e for e in table1 if not request.controllers or e.controller in request.controllers]
        if not request.controllers:
            tables.check_replace(project.results / "table1.csv", len(table1), table1_trials, force=force)
        for entry in redo:
            tables.check_replace(eval_dir / f"table1-{entry.controller}.csv", table1_trials, force=force)
    if "2" in which:
        table2_suite, _ = load_suite(project.path(tables.TABLE2_SUITE))
        table2_trials = request.trials or table2_suite.protocol.obstacle_trials
        blocking_trials = (request.trials or table2_suite.protocol.blocking_trials
                           if table2_suite.protocol.blocking_trials else 0)
        sets = tables.table2_sets(table2_suite.protocol.obstacle_counts, table2_trials, blocking_trials)
        tables.check_replace(project.results / "table2.csv", len(table2) * len(sets), table2_trials, force=force)
        for entry in table2:
            for placement, count, size in sets:
                stem = tables.table2_csv_stem(entry.controller, count, placement)
                tables.check_replace(eval_dir / f"{stem}.csv", size, force=force)
    if "robots" in which:
        tables.check_replace(project.results / f"{tables.ROBOTS_STEM}.csv", len(robot_rows), goals,
                             column="goals_per_robot", force=force)
    if "1" in which:
        table1_rows(project, table1_trials, request.controllers, echo)
    if "2" in which:
        for entry in tables.TABLE2:
            if entry not in table2:
                echo(f"skipped: {entry.controller}: no committed policy at {entry.policy_file}")
        previous = None if request.fresh else tables.read_table2(project.results / "table2.csv")
        rows = tables.table2_rows(project, table2_suite, table2, table2_trials, table2_suite.protocol.obstacle_counts,
                                  eval_dir, echo=echo, blocking_n=blocking_trials, previous=previous,
                                  previous_eval_dir=eval_dir)
        tables.write_table2(project, rows, project.results)
        echo((project.results / "table2.md").read_text())
    if "robots" in which:
        previous = project.results / f"{tables.ROBOTS_STEM}.csv"
        rows = tables.robot_rows(project, goals, echo=echo,
                                 previous=pd.read_csv(previous) if previous.exists() and not request.fresh else None)
        if not rows:
            raise SuiteError("no committed policy for any row of the robots table")
        tables.write_robot_table(project, rows, project.results)
        echo((project.results / f"{tables.ROBOTS_STEM}.md").read_text())


def table1_rows(project: Project, trials: int, only: tuple[str, ...] = (), echo: Echo = print) -> None:
    """Table I: every row evaluated on the shared trials, or with ``only`` just those rows, the
    others kept from table1.csv (each row carries the git commit and hashes it was made with)."""
    kept = {}
    previous = project.results / "table1.csv"
    if only and previous.exists():
        kept = {r["controller"]: r for r in pd.read_csv(previous).to_dict("records")}
    shared = {}
    rows = []
    for entry in tables.TABLE1:
        if only and entry.controller not in only:
            if entry.controller in kept:
                rows.append({k: v for k, v in kept[entry.controller].items() if not k.startswith("paper_")})
                echo(f"{entry.controller}: kept from {previous}")
            continue
        if entry.azimuth_offset not in shared:
            shared[entry.azimuth_offset] = tables.shared_trials(project, trials, full_turn=entry.azimuth_offset)
        suite, _, trial_set = shared[entry.azimuth_offset]
        try:
            frame, row = tables.evaluate_entry(project, entry, trial_set, suite)
        except FileNotFoundError as exc:
            echo(f"skipped: {exc}")
            continue
        write_csv(frame, project.eval_dir / f"table1-{entry.controller}.csv")
        rows.append(row)
        echo(f"{entry.controller}: success@1cm {row['success_at_1cm']:.1%}, average error {row['avg_error_cm']:.2f} cm, "
             f"p99 {row['p99_error_cm']:.2f} cm, {row['trials_above_5cm']} trials above 5 cm, completion "
             f"{row['completion_time_mean_s']:.1f} s ({row['eval_wall_time_s']:.0f} s for {row['trials']} trials)")
    if not rows:
        raise SuiteError("no controller could be evaluated")
    tables.write_table1(project, rows, project.results)
    echo((project.results / "table1.md").read_text())


def add(project: Project, request: TablesRequest, echo: Echo = print) -> None:
    """``--add NAME=SPEC``: every spec is checked, then each is evaluated on the tables' shared
    trials and its rows go to table1_added.csv / table2_added.csv and the tables' added sections; the
    committed rows and CSVs are left as they are."""
    if request.table == "robots" or request.seed_runs or request.controllers or request.update_regression:
        raise SuiteError("--add goes with --table 1, 2 or all only (not robots, --seed-runs, --controllers or "
                         "--update-regression)")
    force, eval_dir = request.force, project.eval_dir
    which = request.which - {"robots"}
    added = []
    for text in request.add:
        name, spec = tables.parse_added(text)
        if name in [n for n, _, _ in added]:
            raise SuiteError(f"--add {name}: given twice")
        added.append((name, spec, tables.added_entries(project, name, spec, which)))

    def committed_trials(table: str, default: int) -> int:
        path = project.results / f"table{table}.csv"
        return int(pd.read_csv(path)["trials"].max()) if path.exists() else default

    table1 = [(spec, e["1"]) for _, spec, e in added if "1" in e]
    table2 = [(spec, e["2"]) for _, spec, e in added if "2" in e]
    n1 = request.trials or committed_trials("1", 1000)
    for _, entry in table1:
        tables.check_replace(eval_dir / f"table1-{entry.controller}.csv", n1, force=force)
    if table2:
        suite2, _ = load_suite(project.path(tables.TABLE2_SUITE))
        n2 = request.trials or committed_trials("2", suite2.protocol.obstacle_trials)
        blocking = (request.trials or suite2.protocol.blocking_trials) if suite2.protocol.blocking_trials else 0
        for _, entry in table2:
            for placement, count, size in tables.table2_sets(suite2.protocol.obstacle_counts, n2, blocking):
                tables.check_replace(eval_dir / f"{tables.table2_csv_stem(entry.controller, count, placement)}.csv",
                                     size, force=force)
    if table1:
        suite, _, trials = tables.shared_trials(project, n1)
        rows = []
        for spec, entry in table1:
            frame, row = tables.evaluate_entry(project, entry, trials, suite)
            write_csv(frame, eval_dir / f"table1-{entry.controller}.csv")
            rows.append({**row, "spec": spec})
            echo(f"{entry.controller} (added): success@1cm {row['success_at_1cm']:.1%}, average error "
                 f"{row['avg_error_cm']:.2f} cm, completion {row['completion_time_mean_s']:.1f} s "
                 f"({row['eval_wall_time_s']:.0f} s for {row['trials']} trials)")
        tables.add_rows(project, project.results, "1", rows)
        echo((project.results / "table1.md").read_text())
    if table2:
        rows = tables.table2_rows(project, suite2, [e for _, e in table2], n2, suite2.protocol.obstacle_counts,
                                  eval_dir, echo=echo, blocking_n=blocking)
        specs = {e.controller: spec for spec, e in table2}
        tables.add_rows(project, project.results, "2", [{**r, "spec": specs[r["controller"]]} for r in rows])
        echo((project.results / "table2.md").read_text())


def seed_table(project: Project, request: TablesRequest, echo: Echo = print) -> None:
    """``--seed-runs``: Table I of every run folder's policy (one training seed each) and the
    statistics across seeds; every folder's suite and policy are checked before any trial."""
    from bench.evaluate import check_policy_export

    runs = list(request.seed_runs)
    trials = request.trials or 1000
    seeds = []   # (suite name, seed) of each run
    for run in runs:
        if not run.is_dir():
            raise SuiteError(f"--seed-runs {run}: no such run folder")
        run_suite, _ = load_suite(run / "suite.yaml")
        policy = run / "policy.pt"
        if not policy.is_file():
            raise SuiteError(f"--seed-runs {run}: no policy.pt in this run folder "
                             "(a finished `bench run` exports it)")
        check_policy_export(policy, run_suite, "--seed-runs")
        seeds.append((run_suite.name, run_suite.seed))
    if len(set(seeds)) < len(seeds):
        raise SuiteError(f"--seed-runs: two run folders are the same suite with the same seed "
                         f"({', '.join(f'{n} seed {s}' for n, s in sorted(seeds))}); give one run per suite and seed")
    stem = project.results / "table1_seeds"
    seeds_per_suite = max(Counter(name for name, _ in seeds).values())
    tables.check_replace(stem.with_suffix(".csv"), trials=seeds_per_suite, column="seeds", force=request.force)
    for name, seed in seeds:
        tables.check_replace(project.eval_dir / tables.seed_eval_file(name, seed), trials, force=request.force)
    stats = tables.table1_seed_rows(project, runs, trials, project.eval_dir, echo=echo)
    out = tables.write_seed_table(stats, stem, tables.SEED_FIGURES,
                                  f"Table I across training seeds ({len(runs)} runs, shared trials)")
    echo(out.with_suffix(".md").read_text())
