"""The paper's Tables I and II (and the robots table): their rows, evaluation and files, beside the paper's numbers.

Table I: every controller runs the same seeded trials (the protocol and final region of
``suites/jaco_reach.yaml``), so the rows are paired. Table II: for 1, 2 and 3 obstacles, the
obstacle-aware policy, the plain reaching policy and OSC-A run the same seeded obstacle trials of
``suites/jaco_obstacles.yaml`` (obstacles are static bodies; contact is measured by pybullet). The
learned policies are the committed exports under ``results/policies/``. Every file name here is
relative to the project's root, resolved by the :class:`bench.project.Project` a function is given;
:mod:`bench.regenerate` decides which tables ``bench tables`` rewrites.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pandas as pd

from bench.evaluate import (
    BLOCKING_SEED_OFFSET,
    TrialJob,
    Trials,
    controller_params,
    make_trials,
    obstacle_trials,
    run_jobs,
    run_trials,
    table2_row,
    table_row,
)
from bench.io import atomic_write_text, write_csv
from bench.project import Project
from bench.provenance import git_commit
from bench.suite import (
    ProtocolConfig,
    Suite,
    SuiteError,
    load_suite,
    parsed_suite_hash,
    suite_hash,
)
from jailer.robots import get_robot

REGRESSION_TRIALS = 100
REGRESSION_CONTROLLERS = ("policy", "policy_distilled", "policy_ensemble", "osc_v", "osc_a")
# Allowed drift of a committed regression figure: 3 trials in 100, 0.15 cm, 0.5 s.
REGRESSION_TOLERANCES = {"success_at_1cm": 0.03, "avg_error_cm": 0.15, "completion_time_mean_s": 0.5}

NAN = float("nan")
# Our rows that the paper has no figure for; one mapping shared by those rows, so it is read only.
NO_PAPER_FIGURE = MappingProxyType(
    {"success_at_1cm": NAN, "avg_error_cm": NAN, "completion_time_mean_s": NAN, "completion_time_std_s": NAN})
PAPER_TABLE1 = {
    "no_curriculum": {"success_at_1cm": 0.066, "avg_error_cm": 2.9, "completion_time_mean_s": NAN, "completion_time_std_s": NAN},
    "policy": {"success_at_1cm": 0.965, "avg_error_cm": 0.4, "completion_time_mean_s": 14.3, "completion_time_std_s": 2.2},
    "osc_v": {"success_at_1cm": 0.531, "avg_error_cm": 0.8, "completion_time_mean_s": 20.8, "completion_time_std_s": 3.6},
    "osc_a": {"success_at_1cm": 0.979, "avg_error_cm": 0.4, "completion_time_mean_s": 13.8, "completion_time_std_s": 2.3},
    # Our second stages of the policy (suites/jaco_reach_tail.yaml; suites/jaco_reach_distill.yaml, distilled from
    # the clamped resolved-rate controller; suites/jaco_reach_ensemble.yaml, the mean of two such students) and the
    # 360° rows: the paper claims the 360° reach by the azimuth offset (Sec. III-A) but reports no figure for it.
    "policy_branch_starts": NO_PAPER_FIGURE,
    "policy_distilled": NO_PAPER_FIGURE,
    "policy_ensemble": NO_PAPER_FIGURE,
    "policy_360": NO_PAPER_FIGURE,
    "policy_distilled_360": NO_PAPER_FIGURE,
    "policy_ensemble_360": NO_PAPER_FIGURE,
}


@dataclass(frozen=True)
class Entry:
    """One Table I controller: the suite it belongs to and, for learned ones, the policy export."""

    controller: str
    suite_file: str
    kind: str
    policy_file: str | None = None
    azimuth_offset: bool = False
    """The paper's 360° trick: trials uniform over the full torus (R4's radii, every azimuth), the
    policy run with a per-trial azimuth offset (:class:`jailer.controllers.PolicyController`)."""


TABLE1 = (
    Entry("policy", "suites/jaco_reach.yaml", "policy", "results/policies/jaco_reach/policy.pt"),
    Entry("no_curriculum", "suites/jaco_no_curriculum.yaml", "policy", "results/policies/jaco_no_curriculum/policy.pt"),
    Entry("policy_branch_starts", "suites/jaco_reach_tail.yaml", "policy",
          "results/policies/jaco_reach_tail/policy.pt"),
    Entry("policy_distilled", "suites/jaco_reach_distill.yaml", "policy",
          "results/policies/jaco_reach_distill/policy.pt"),
    Entry("policy_ensemble", "suites/jaco_reach_ensemble.yaml", "policy",
          "results/policies/jaco_reach_ensemble/policy.pt"),
    Entry("osc_v", "suites/jaco_reach.yaml", "osc_v"),
    Entry("osc_a", "suites/jaco_reach.yaml", "osc_a"),
    Entry("policy_360", "suites/jaco_reach.yaml", "policy", "results/policies/jaco_reach/policy.pt", azimuth_offset=True),
    Entry("policy_distilled_360", "suites/jaco_reach_distill.yaml", "policy",
          "results/policies/jaco_reach_distill/policy.pt", azimuth_offset=True),
    Entry("policy_ensemble_360", "suites/jaco_reach_ensemble.yaml", "policy",
          "results/policies/jaco_reach_ensemble/policy.pt", azimuth_offset=True),
)
TRIAL_SUITE = "suites/jaco_reach.yaml"


def shared_trials(project: Project, n: int, full_turn: bool = False) -> tuple[Suite, str, Trials]:
    """The Table I trials: ``n`` start/goal pairs uniform in R4 from the protocol's seed, or with
    ``full_turn`` over R4's radii at every azimuth (starts solved turned, see :func:`make_trials`)."""
    suite, text = load_suite(project.path(TRIAL_SUITE))  # a missing file is a SuiteError naming the path
    region = suite.regions[-1]
    if full_turn:
        region = region.model_copy(update={"angle_deg": 360.0})
    return suite, text, make_trials(get_robot(suite.robot), region, n, suite.protocol.seed, turned_starts=full_turn)


def entry_job(project: Project, entry: Entry, trials: Trials, protocol_suite: Suite) -> tuple[TrialJob, dict]:
    """``entry`` on the shared ``trials`` under the protocol of ``protocol_suite`` as a
    :class:`bench.evaluate.TrialJob`, and the row's columns that name what ran (suite, hashes)."""
    suite, text = load_suite(project.path(entry.suite_file))
    policy = project.path(entry.policy_file) if entry.policy_file else None
    if policy is not None and not policy.exists():
        raise FileNotFoundError(f"{entry.controller}: no committed policy at {policy}")
    params = controller_params(suite, entry.kind, policy)
    if entry.azimuth_offset:
        params["azimuth_offset"] = True
    job = TrialJob(get_robot(suite.robot), entry.kind, params, trials, protocol_suite.protocol, suite.env.dt)
    names = {"suite": entry.suite_file, "suite_hash": suite_hash(text),
             "policy_hash": _file_hash(policy) if policy is not None else ""}
    return job, names


def evaluate_entry(project: Project, entry: Entry, trials: Trials, protocol_suite: Suite) -> tuple[pd.DataFrame, dict]:
    """``entry`` on the shared ``trials`` under the protocol of ``protocol_suite``: the per-trial
    frame and its Table I row."""
    job, names = entry_job(project, entry, trials, protocol_suite)
    start = time.time()
    frame = run_jobs([job], job.protocol.workers)[0].frame
    row = {"controller": entry.controller, **table_row(frame), "eval_wall_time_s": round(time.time() - start, 1),
           **names}
    return frame, row


def check_replace(path: Path, rows: int | None = None, trials: int | None = None, *, column: str = "trials",
                  force: bool = False) -> None:
    """Refuse (one-line :class:`SuiteError`) to replace the CSV ``path`` with one of fewer ``rows``,
    or of fewer ``trials`` per row (the largest value of its ``column``), unless ``force``: a
    quick look must never replace a committed 1000-trial table. A missing or unreadable file may
    be replaced."""
    if force or not path.exists():
        return
    try:
        old = pd.read_csv(path)
    except (OSError, ValueError):
        return
    if trials is not None and column in old.columns and old[column].notna().any():
        held = int(old[column].max())
        if trials < held:
            raise SuiteError(f"{path}: holds {held} {column} per row, more than the {trials} this would "
                             "write; --force replaces it anyway")
    if rows is not None and len(old) > rows:
        raise SuiteError(f"{path}: holds {len(old)} rows, more than the {rows} this would write; "
                         "--force replaces it anyway")


def _fmt(value: float, spec: str) -> str:
    return "–" if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, spec)


def write_table1(project: Project, rows: list[dict], out: Path) -> pd.DataFrame:
    """table1.csv (one row per controller) and table1.md, with the paper's figures beside ours. A row
    kept from an earlier table (``--controllers``) keeps the commit it was evaluated at."""
    commit = git_commit(project.root)[:12]
    records = []
    for row in rows:
        row = dict(row)
        row_commit = row.pop("git_commit", commit)
        paper = PAPER_TABLE1[row["controller"]]
        records.append({**row, **{f"paper_{k}": v for k, v in paper.items()}, "git_commit": row_commit})
    evaluated_at = sorted({str(r["git_commit"]) for r in records})
    commits = (f"git commit {evaluated_at[0]}" if len(evaluated_at) == 1 else
               f"rows evaluated at git commits {', '.join(evaluated_at)} (each row's in table1.csv)")
    frame = pd.DataFrame(records)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(frame, out / "table1.csv")
    lines = [
        "# Table I: Jaco reaching in simulation, region R4 (ours beside the paper's)",
        "",
        (f"Trials: {rows[0]['trials']} shared start/goal pairs per controller (seed of `{TRIAL_SUITE}` protocol); "
         f"{commits}."),
        "",
        *TABLE1_HEADER,
    ]
    lines += [_table1_line(r) for r in records]
    lines += [
        "",
        ("policy_360, policy_distilled_360, policy_ensemble_360: the policy, its distilled second stage and the "
         "ensemble of two such students over the full torus (every azimuth, R4's radii; starts solved turned), run "
         "with the paper's azimuth offset; their trials are drawn from the same seed over 360°."),
        "",
        "Suite hashes: " + ", ".join(f"{r['controller']} `{r['suite_hash']}`" for r in records), "",
    ]
    atomic_write_text(out / "table1.md", "\n".join(lines))
    write_added_section(out, "1")
    return frame


TABLE1_HEADER = (
    ("| controller | success@1cm (95 % CI) | paper | avg error (cm) | paper | completion time (s) | paper | settled "
     "| success@5 / 2 / 0.5 cm | p95 / p99 error (cm) | trials > 5 cm |"),
    "|---|---|---|---|---|---|---|---|---|---|---|",
)


def _table1_line(r: dict, label: str | None = None) -> str:
    """One Markdown row of Table I (the paper's columns '–' where a record has none)."""
    tail = (f"{_fmt(r.get('success_at_5cm'), '.1%')} / {_fmt(r.get('success_at_2cm'), '.1%')} / "
            f"{_fmt(r.get('success_at_0_5cm'), '.1%')} | {_fmt(r.get('p95_error_cm'), '.2f')} / "
            f"{_fmt(r.get('p99_error_cm'), '.2f')} | {_fmt(r.get('trials_above_5cm'), '.0f')}")
    return (
        f"| {label or r['controller']} | {r['success_at_1cm']:.1%} ({r['success_ci95_low']:.1%}–"
        f"{r['success_ci95_high']:.1%}) | {_fmt(r.get('paper_success_at_1cm', NAN), '.1%')} | {r['avg_error_cm']:.2f} "
        f"| {_fmt(r.get('paper_avg_error_cm', NAN), '.1f')} "
        f"| {_fmt(r['completion_time_mean_s'], '.1f')} ± {_fmt(r['completion_time_std_s'], '.1f')} "
        f"| {_fmt(r.get('paper_completion_time_mean_s', NAN), '.1f')} ± "
        f"{_fmt(r.get('paper_completion_time_std_s', NAN), '.1f')} | {r['settled_fraction']:.1%} | {tail} |"
    )


# --- rows added with `bench tables --add NAME=SPEC` --------------------------------------------

ADDED_MARKER = "## Rows added with `bench tables --add` (not from the paper)"
"""The added rows' section of table1.md / table2.md: everything above it is the committed table, which
an added row never rewrites; their figures are in ``table1_added.csv`` / ``table2_added.csv``."""


def added_csv(out: Path, table: str) -> Path:
    return out / f"table{table}_added.csv"


def add_rows(project: Project, out: Path, table: str, rows: list[dict]) -> None:
    """Put ``rows`` into ``table{table}_added.csv`` (replacing earlier rows of the same names) and
    rewrite the added section of the table's Markdown."""
    path = added_csv(out, table)
    names = {r["controller"] for r in rows}
    kept = [r for r in pd.read_csv(path).to_dict("records") if r["controller"] not in names] if path.exists() else []
    commit = git_commit(project.root)[:12]
    write_csv(pd.DataFrame(kept + [{**r, "from_paper": False, "git_commit": commit} for r in rows]), path)
    write_added_section(out, table)


ADDED_NAME = re.compile(r"[A-Za-z0-9_.-]+")


def parse_added(text: str) -> tuple[str, str]:
    """``NAME=SPEC`` of ``--add``: a new row name (not a committed row's) and its spec."""
    name, sep, spec = text.partition("=")
    if not sep or not spec or not ADDED_NAME.fullmatch(name):
        raise SuiteError(f"--add {text!r}: give NAME=SPEC, NAME of letters, digits, '_', '.' or '-' and SPEC a "
                         "controller (package.module:Class, an entry point or a registered name) or a policy file "
                         "(.pt or .onnx)")
    committed = {e.controller for e in TABLE1 + TABLE2}
    if name in committed:
        raise SuiteError(f"--add {name}: the tables already have a committed row of that name; choose another")
    return name, spec


def added_entries(project: Project, name: str, spec: str, tables: set[str]) -> dict[str, Entry]:
    """The entries a ``--add NAME=SPEC`` puts into ``tables`` ("1", "2"), checked before any trial:
    a controller goes into both (in Table II it does not see the obstacles, as OSC-A); a policy
    into Table I if it takes the reaching observation, and into Table II with obstacle inputs if it
    takes the obstacle suite's observation, else obstacle-blind as the reaching policy's row.
    Raises a one-line :class:`SuiteError` for a spec that fits no asked table."""
    from bench.evaluate import check_controller, check_policy_export

    what = f"--add {name}:"
    reach, _ = load_suite(project.path(TRIAL_SUITE))
    if Path(spec).suffix not in (".pt", ".onnx") and not Path(spec).is_file():
        if spec == "policy":
            raise SuiteError(f"{what} 'policy': give the policy file itself (.pt or .onnx)")
        check_controller(spec, get_robot(reach.robot), controller_params(reach, spec, None), what)
        return {t: Entry(name, TRIAL_SUITE, spec) for t in sorted(tables)}
    policy = str(Path(spec).resolve())
    problems = {}
    for suite_file in (TRIAL_SUITE, TABLE2_SUITE):
        try:
            check_policy_export(policy, load_suite(project.path(suite_file))[0], what)
        except SuiteError as exc:
            problems[suite_file] = exc
    entries = {}
    if "1" in tables and TRIAL_SUITE not in problems:
        entries["1"] = Entry(name, TRIAL_SUITE, "policy", policy)
    if "2" in tables and (TABLE2_SUITE not in problems or TRIAL_SUITE not in problems):
        entries["2"] = Entry(name, TABLE2_SUITE if TABLE2_SUITE not in problems else TRIAL_SUITE, "policy", policy)
    if not entries:
        raise problems[TRIAL_SUITE if "1" in tables else TABLE2_SUITE]
    return entries


def write_added_section(out: Path, table: str) -> None:
    """table{table}.md up to :data:`ADDED_MARKER` as it is, then the added rows of its CSV, if any."""
    md, path = out / f"table{table}.md", added_csv(out, table)
    if not path.exists():
        return
    text = md.read_text() if md.exists() else ""
    committed = text.split(f"\n{ADDED_MARKER}\n")[0].rstrip("\n") + "\n" if text.strip() else ""
    rows = pd.read_csv(path).to_dict("records")
    if not rows:
        atomic_write_text(md, committed)
        return
    note = ("Each evaluated with `bench tables --add NAME=SPEC` on the table's shared, seeded trials (with "
            "`--trials N`, the trials `bench tables --trials N` draws); the paper has no figure for them.")
    lines = ["", ADDED_MARKER, "", note, ""]
    if table == "1":
        lines += [*TABLE1_HEADER, *(_table1_line(r, f"{r['controller']} (added)") for r in rows)]
    else:
        for placement in PLACEMENTS:
            part = [{**r, "added": True} for r in rows if r.get("placement", "random") == placement]
            if part:
                lines += [f"{placement} obstacles:" if placement == "random" else "blocking trials:", "",
                          *_table2_lines(part, paper=False), ""]
    lines += ["", "| added row | spec | trials | git commit |", "|---|---|---|---|"]
    seen = {}
    for r in rows:
        seen.setdefault(r["controller"], r)
    lines += [f"| {r['controller']} | `{r['spec']}` | {r['trials']} | {r['git_commit']} |" for r in seen.values()]
    atomic_write_text(md, committed + "\n".join(lines) + "\n")


def regression_figures(project: Project, trials: int = REGRESSION_TRIALS) -> dict:
    """The fixed-seed figures CI compares with ``results/regression/table1.json``."""
    suite, _, shared = shared_trials(project, trials)
    entries = [entry for entry in TABLE1 if entry.controller in REGRESSION_CONTROLLERS]
    jobs = [entry_job(project, entry, shared, suite)[0] for entry in entries]
    results = run_jobs(jobs, suite.protocol.workers)  # one pool for all rows: the numbers of one run_trials each
    figures = {}
    for entry, result in zip(entries, results):
        row = table_row(result.frame)
        figures[entry.controller] = {k: row[k] for k in REGRESSION_TOLERANCES}
    return {"trials": trials, "seed": suite.protocol.seed, "tolerances": REGRESSION_TOLERANCES, "figures": figures}


EVENT_MEANS = ("force_ratio_mean",)
"""Regression figures that average over contact events (NaN without any)."""


def regression_drift(committed: dict, measured: dict) -> list[str]:
    """Every figure that moved by more than its tolerance, as readable lines (empty: no drift)."""
    problems = []
    for controller, figures in committed["figures"].items():
        for key, value in figures.items():
            now = measured["figures"].get(controller, {}).get(key, NAN)
            # A mean over contact events is NaN where a run has none: one trial's contact more or less
            # then shows in collision_free, which stays compared.
            no_events = key in EVENT_MEANS and (math.isnan(value) or math.isnan(now))
            both_nan = math.isnan(value) and math.isnan(now)
            if not (both_nan or no_events) and not abs(now - value) <= committed["tolerances"][key]:
                problems.append(f"{controller}.{key}: committed {value:.4f}, measured {now:.4f} "
                                f"(tolerance ±{committed['tolerances'][key]})")
    return problems


def write_regression(figures: dict, path: Path) -> None:
    atomic_write_text(path, json.dumps(figures, indent=2) + "\n")


# --- seed-level statistics -----------------------------------------------------------------------

def t_quantile(dof: int, confidence: float = 0.95) -> float:
    """Two-sided Student t quantile for ``dof`` degrees of freedom (``scipy.stats.t``; dof 11 gives
    2.201, dof 100 1.984: never the normal 1.96 for a finite number of seeds)."""
    from scipy.stats import t

    if dof < 1:
        raise ValueError(f"the t quantile needs at least one degree of freedom (got {dof})")
    return float(t.ppf(0.5 + confidence / 2, dof))


def seed_statistics(per_seed: pd.DataFrame, figures: tuple[str, ...], by: list[str]) -> pd.DataFrame:
    """Per group ``by``: the per-seed rows, then rows ``mean``, ``std`` and ``ci95_low``/``ci95_high``
    (mean ± t·std/√n across seeds) of each figure."""
    rows = []
    for keys, group in per_seed.groupby(by, sort=True):
        keys = keys if isinstance(keys, tuple) else (keys,)
        base = dict(zip(by, keys))
        for _, row in group.sort_values("seed").iterrows():
            rows.append({**base, "row": f"seed {int(row['seed'])}", **{f: row[f] for f in figures}})
        n = len(group)
        mean = group[list(figures)].mean()
        std = group[list(figures)].std(ddof=1) if n > 1 else mean * math.nan
        half = t_quantile(n - 1) * std / math.sqrt(n) if n > 1 else std
        for name, values in (("mean", mean), ("std", std), ("ci95_low", mean - half), ("ci95_high", mean + half)):
            rows.append({**base, "row": name, "seeds": n, **values.to_dict()})
    return pd.DataFrame(rows)


def seed_eval_file(suite_name: str, seed: int) -> str:
    """The per-trial CSV of one training seed's policy on the Table I trials (``--seed-runs``)."""
    return f"table1-{suite_name}-seed-{seed}.csv"


def paper_row_of_suite(suite_name: str) -> str:
    """The paper's Table I row a suite's learned policy stands for: that of the :data:`TABLE1` entry
    trained by the suite (``jaco_no_curriculum`` is the paper's "without curriculum"), else "policy"."""
    rows = [e.controller for e in TABLE1 if e.kind == "policy" and not e.azimuth_offset
            and Path(e.suite_file).stem == suite_name and e.controller in PAPER_TABLE1
            and PAPER_TABLE1[e.controller] is not NO_PAPER_FIGURE]
    return rows[0] if rows else "policy"


def table1_seed_rows(project: Project, run_dirs: list[Path], trials: int, eval_dir: Path | None = None,
                     echo=print) -> pd.DataFrame:
    """Table I figures of each run folder's ``policy.pt`` (one training seed each) on the shared
    Table I trials, then, for each suite, their mean, std and 95 % t interval across its seeds beside
    the paper's figures of the row the suite stands for (:func:`paper_row_of_suite`)."""
    suite, _, shared = shared_trials(project, trials)
    rows = []
    for run in run_dirs:
        run = Path(run)
        run_suite, _ = load_suite(run / "suite.yaml")
        policy = run / "policy.pt"
        if not policy.exists():
            raise FileNotFoundError(f"{run}: no policy.pt")
        frame = run_trials(get_robot(run_suite.robot), "policy", controller_params(run_suite, "policy", policy),
                           shared, suite.protocol, run_suite.env.dt).frame
        if eval_dir is not None:
            eval_dir.mkdir(parents=True, exist_ok=True)
            write_csv(frame, eval_dir / seed_eval_file(run_suite.name, run_suite.seed))
        row = {"suite": run_suite.name, "seed": run_suite.seed, "run": str(run), **table_row(frame)}
        echo(f"{run_suite.name} seed {run_suite.seed} ({run}): success@1cm {row['success_at_1cm']:.1%}, average error "
             f"{row['avg_error_cm']:.2f} cm")
        rows.append(row)
    stats = seed_statistics(pd.DataFrame(rows), SEED_FIGURES, ["suite"])
    for key in ("success_at_1cm", "avg_error_cm", "completion_time_mean_s"):
        stats[f"paper_{key}"] = [PAPER_TABLE1[paper_row_of_suite(name)][key] for name in stats["suite"]]
    return stats


SEED_FIGURES = ("success_at_1cm", "avg_error_cm", "median_error_cm", "completion_time_mean_s", "settled_fraction")


def write_seed_table(stats: pd.DataFrame, stem: Path, figures: tuple[str, ...], title: str) -> Path:
    """``stem``.csv and a Markdown ``stem``.md of :func:`seed_statistics` output."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    write_csv(stats, stem.with_suffix(".csv"))
    keys = [c for c in stats.columns if c not in figures and c not in ("row", "seeds") and not c.startswith("paper_")]
    header = keys + ["row", *figures]
    lines = [f"# {title}", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for _, r in stats.iterrows():
        cells = [str(r[k]) for k in keys] + [r["row"]] + ["–" if pd.isna(r[f]) else f"{r[f]:.4g}" for f in figures]
        lines.append("| " + " | ".join(cells) + " |")
    paper_columns = [c for c in stats.columns if c.startswith("paper_")]
    groups = list(stats.groupby(keys, sort=False)) if keys and paper_columns else []
    for names, group in groups:   # the paper's figures of each suite (and obstacle count)
        figures_of_paper = ", ".join(f"{c.removeprefix('paper_')} {group[c].iloc[0]:.4g}" for c in paper_columns
                                     if not pd.isna(group[c].iloc[0]))
        where = " for " + ", ".join(f"{k} {v}" for k, v in zip(keys, names)) if len(groups) > 1 else ""
        lines += ["", f"Paper (one training run){where}: {figures_of_paper}"]
    atomic_write_text(stem.with_suffix(".md"), "\n".join(lines) + "\n")
    return stem.with_suffix(".csv")


# --- Table II: obstacle avoidance ----------------------------------------------------------------

TABLE2_SUITE = "suites/jaco_obstacles.yaml"
# An obstacle-aware policy is run with the suite of its own run folder, which says which inputs it takes
# (results/policies/jaco_obstacles/: our setting, suites/jaco_obstacles.yaml;
# results/policies/jaco_obstacles_paper/: the paper's, suites/jaco_obstacles_paper.yaml). A row whose
# policy is not committed is skipped. ``avoid`` is the analytic avoidance controller
# (jailer/controllers/avoid.py), the teacher the obstacle-aware policy is distilled from.
TABLE2 = (
    Entry("policy_obstacles", "results/policies/jaco_obstacles/suite.yaml", "policy",
          "results/policies/jaco_obstacles/policy.pt"),
    Entry("policy_obstacles_paper", "results/policies/jaco_obstacles_paper/suite.yaml", "policy",
          "results/policies/jaco_obstacles_paper/policy.pt"),
    Entry("policy", "suites/jaco_reach.yaml", "policy", "results/policies/jaco_reach/policy.pt"),
    Entry("osc_a", "suites/jaco_reach.yaml", "osc_a"),
    Entry("avoid", TABLE2_SUITE, "avoid"),
)
PLACEMENTS = ("random", "blocking")
"""Table II trial sets: the paper's uniform obstacles (the main rows), and trials whose first
obstacle crosses the straight start–goal segment (``protocol.blocking_trials`` per count)."""
PAPER_TABLE2 = {
    1: {"collision_free": 0.954, "force_ratio_mean": 0.27, "force_ratio_std": 0.08},
    2: {"collision_free": 0.917, "force_ratio_mean": 0.41, "force_ratio_std": 0.14},
    3: {"collision_free": 0.866, "force_ratio_mean": 0.63, "force_ratio_std": 0.12},
}
REGRESSION2_TRIALS = 50
REGRESSION2_CONTROLLERS = ("policy_obstacles",)
# Allowed drift: 3 trials in 50 collision-free, 1.0 in the mean force ratio, 2.5 cm of average error. The
# last two follow contacts, which amplify the last digits of the floating point: the same code and packages
# on another machine (2026-12-20, AMD EPYC with AVX-512) moved them by up to 0.75 and 1.8 cm, the
# collision-free rates by one trial.
REGRESSION2_TOLERANCES = {"collision_free": 0.06, "force_ratio_mean": 1.0, "avg_error_cm": 2.5}


def table2_sets(counts: tuple[int, ...], n: int, blocking_n: int = 0) -> list[tuple[str, int, int]]:
    """The Table II trial sets as (placement, obstacle count, trials): every count with ``n``
    uniform trials, then, if ``blocking_n``, every count of at least one obstacle with that many
    blocking trials."""
    sets = [("random", count, n) for count in counts]
    return sets + [("blocking", count, blocking_n) for count in counts if blocking_n and count >= 1]


def table2_csv_stem(controller: str, count: int, placement: str) -> str:
    """Per-trial CSV name of a Table II row (the random rows keep their names)."""
    return f"table2-{controller}-{count}" + ("" if placement == "random" else f"-{placement}")


def table2_rows(
    project: Project,
    suite: Suite,
    entries: tuple[Entry, ...] | list[Entry],
    n: int,
    counts: tuple[int, ...],
    eval_dir: Path | None = None,
    echo=print,
    blocking_n: int = 0,
    stop: Callable[[], bool] | None = None,
    previous: pd.DataFrame | None = None,
    previous_eval_dir: Path | None = None,
) -> list[dict]:
    """Evaluate every entry on the Table II trials of ``suite`` for each obstacle count (and, with
    ``blocking_n``, on that many blocking trials per count); one row per (controller, count,
    placement). Per-trial and per-contact-event CSVs go to ``eval_dir``.

    A row of ``previous`` (an earlier ``table2.csv``, its per-trial CSVs in ``previous_eval_dir``)
    whose :func:`table2_row_key` is the entry's is kept instead of evaluated again: the same kind of
    controller, suite, policy file, protocol and trials give the same numbers. The key does not cover
    the code: after a change to the simulation or a controller, pass no ``previous``.

    Every row's batches run in one pool of ``protocol.workers`` processes
    (:func:`bench.evaluate.run_jobs`): the numbers are those of one :func:`run_trials` per row.
    ``eval_wall_time_s`` is the wall time of the whole table, ``eval_worker_s`` the seconds the
    row's batches took in the workers. ``stop``: see :func:`bench.evaluate.run_jobs` (it raises
    :class:`bench.evaluate.EvaluationStopped`; nothing is written)."""
    sets = table2_sets(counts, n, blocking_n)
    trial_sets = [obstacle_trials(suite, count, size, blocking=placement == "blocking")
                  for placement, count, size in sets]
    prepared = []
    for entry in entries:
        entry_suite, text = load_suite(project.path(entry.suite_file))
        policy = project.path(entry.policy_file) if entry.policy_file else None
        if policy is not None and not policy.exists():
            raise FileNotFoundError(f"{entry.controller}: no policy at {policy}")
        hashes = {"suite_hash": suite_hash(text), "config": parsed_suite_hash(entry_suite),
                  "policy": _file_hash(policy) if policy is not None else ""}
        prepared.append((entry, entry_suite, controller_params(entry_suite, entry.kind, policy), hashes))
    jobs, labels, kept = [], [], {}
    for (placement, count, _), trials in zip(sets, trial_sets):
        trials_hash = table2_trials_hash(suite.protocol, trials)
        for entry, entry_suite, params, hashes in prepared:
            key = table2_row_key(entry.kind, count, placement, len(trials), hashes["config"], hashes["policy"],
                                 trials_hash)
            row = _kept_table2_row(previous, previous_eval_dir, key, entry.controller, eval_dir)
            if row is not None:
                kept[(placement, count, entry.controller)] = {**row, "suite": entry.suite_file}
                where = "" if placement == "random" else f" ({placement})"
                echo(f"{entry.controller}, {count} obstacle(s){where}: unchanged controller, suite, policy and "
                     "trials, row kept")
                continue
            jobs.append(TrialJob(get_robot(entry_suite.robot), entry.kind, params, trials, suite.protocol,
                                 entry_suite.env.dt))
            labels.append((placement, count, entry, {"suite_hash": hashes["suite_hash"], **key}))
    start = time.time()
    total_trials = sum(job.trials.goals.shape[0] for job in jobs)
    echo(f"Table II: {len(jobs)} rows to evaluate ({len(kept)} kept), {total_trials} trials in batches of "
         f"{suite.protocol.batch} on {max(1, suite.protocol.workers)} worker(s)…")

    def progress(done: int, total: int) -> None:
        if done == total or done % max(1, total // 20) == 0:
            elapsed = time.time() - start
            echo(f"Table II: {done}/{total} batches, {elapsed / 60:.1f} min elapsed, "
                 f"about {elapsed / done * (total - done) / 60:.1f} min left")

    results = run_jobs(jobs, suite.protocol.workers, progress, stop) if jobs else []
    wall = round(time.time() - start, 1)
    fresh = {}
    for (placement, count, entry, key), result in zip(labels, results):
        row = {"controller": entry.controller, "obstacles": count, "placement": placement, **table2_row(result),
               "eval_wall_time_s": wall, "eval_worker_s": round(result.worker_s, 1),
               "suite": entry.suite_file, **key}
        fresh[(placement, count, entry.controller)] = row
        if eval_dir is not None:
            eval_dir.mkdir(parents=True, exist_ok=True)
            stem = table2_csv_stem(entry.controller, count, placement)
            write_csv(result.frame, eval_dir / f"{stem}.csv")
            write_csv(result.contact_events, eval_dir / f"{stem}-contacts.csv")
        where = "" if placement == "random" else f" ({placement})"
        ratio = f"{_fmt(row['force_ratio_mean'], '.2f')} ± {_fmt(row['force_ratio_std'], '.2f')}"
        echo(f"{entry.controller}, {count} obstacle(s){where}: collision-free "
             f"{row['collision_free']:.1%}, force ratio {ratio}, average error "
             f"{row['avg_error_cm']:.2f} cm, success@1cm {row['success_at_1cm']:.1%} "
             f"({row['eval_worker_s']:.0f} worker-s for {row['trials']} trials)")
    echo(f"Table II: {total_trials} trials in {wall:.0f} s")
    rows = {**kept, **fresh}
    return [rows[(placement, count, entry.controller)]
            for placement, count, _ in sets for entry, *_ in prepared]


TABLE2_KEY_COLUMNS = ("kind", "obstacles", "placement", "trials", "suite_config_hash", "policy_hash", "trials_hash")
"""What decides a Table II row's numbers besides the code (:func:`table2_row_key`); the suite by its
parsed settings (:func:`bench.suite.canonical_suite_json`), so a comment does not count."""


def read_table2(path: Path) -> pd.DataFrame | None:
    """An earlier ``table2.csv`` to keep rows from (:func:`table2_rows`), its hashes read as text;
    None if there is none."""
    if not path.exists():
        return None
    text_columns = ("suite_hash", "suite_config_hash", "policy_hash", "trials_hash", "git_commit")
    frame = pd.read_csv(path, dtype=dict.fromkeys(text_columns, str))
    for column in set(text_columns) & set(frame.columns):
        frame[column] = frame[column].fillna("")     # an analytic controller has no policy hash
    return frame


def table2_trials_hash(protocol: ProtocolConfig, trials: Trials) -> str:
    """A digest of a Table II trial set and the protocol it runs under (its worker count aside,
    which does not change a number): starts, goals, obstacles and their settings."""
    digest = hashlib.sha256(json.dumps(protocol.model_dump(mode="json", exclude={"workers"}), sort_keys=True).encode())
    for array in (trials.start_q, trials.goals, trials.obstacles, trials.obstacle_active):
        digest.update(np.ascontiguousarray(array).tobytes())
    if trials.obstacle_cfg is not None:
        digest.update(json.dumps(trials.obstacle_cfg.model_dump(mode="json"), sort_keys=True).encode())
    return digest.hexdigest()[:12]


def table2_row_key(kind: str, obstacles: int, placement: str, trials: int, config_hash: str, policy_hash: str,
                   trials_hash: str) -> dict:
    """The columns of :data:`TABLE2_KEY_COLUMNS` of one Table II row (``config_hash``:
    :func:`bench.suite.parsed_suite_hash` of the entry's suite)."""
    return dict(zip(TABLE2_KEY_COLUMNS, (kind, obstacles, placement, trials, config_hash, policy_hash, trials_hash)))


def _kept_table2_row(previous: pd.DataFrame | None, previous_eval_dir: Path | None, key: dict, controller: str,
                     eval_dir: Path | None) -> dict | None:
    """The row of ``previous`` with ``key``, renamed ``controller``, its per-trial CSVs copied into
    ``eval_dir``; None if there is none or its CSVs are missing."""
    if previous is None or previous_eval_dir is None or not set(TABLE2_KEY_COLUMNS) <= set(previous.columns):
        return None
    same = previous[np.logical_and.reduce([previous[k].astype(str) == str(v) for k, v in key.items()])]
    if not len(same):
        return None
    row = {k: v for k, v in same.iloc[0].to_dict().items() if not k.startswith("paper_")}
    sources = [previous_eval_dir / f"{table2_csv_stem(row['controller'], key['obstacles'], key['placement'])}{end}"
               for end in (".csv", "-contacts.csv")]
    if not all(path.exists() for path in sources):
        return None
    if eval_dir is not None:
        eval_dir.mkdir(parents=True, exist_ok=True)
        for source, end in zip(sources, (".csv", "-contacts.csv")):
            target = eval_dir / f"{table2_csv_stem(controller, key['obstacles'], key['placement'])}{end}"
            if source.resolve() != target.resolve():
                atomic_write_text(target, source.read_text())
    return {**row, "controller": controller}


def write_table2(project: Project, rows: list[dict], out: Path) -> pd.DataFrame:
    """table2.csv (one row per controller, obstacle count and placement) and table2.md: the
    paper's random placement as the main table with the paper's figures beside ours, then the
    blocking trials (no paper figures: the paper has none). A row kept from an earlier table keeps
    the commit it was evaluated at."""
    commit = git_commit(project.root)[:12]
    records = []
    for row in rows:
        row = {"placement": "random", **row}
        row_commit = row.pop("git_commit", commit)
        paper = PAPER_TABLE2.get(row["obstacles"], {}) if row["placement"] == "random" else {}
        records.append({**row, **{f"paper_{k}": v for k, v in paper.items()}, "git_commit": row_commit})
    evaluated_at = sorted({str(r["git_commit"]) for r in records})
    commits = (f"git commit {evaluated_at[0]}" if len(evaluated_at) == 1 else
               f"rows evaluated at git commits {', '.join(evaluated_at)} (each row's in table2.csv)")
    frame = pd.DataFrame(records)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(frame, out / "table2.csv")
    main = [r for r in records if r["placement"] == "random"]
    blocking = [r for r in records if r["placement"] == "blocking"]
    first = (main or blocking)[0]
    lines = [
        "# Table II: Jaco obstacle avoidance in simulation, region R4 (ours beside the paper's)",
        "",
        (f"Trials: {first['trials']} per obstacle count, shared by the controllers (seed of `{TABLE2_SUITE}` "
         f"protocol + count); obstacles are static spheres of 8 cm; {commits}. Force ratio: F_n / F_t "
         "per contact event (see the README); with friction μ = 1 a sliding contact gives exactly 1. "
         "Error columns over the collision-free trials are marked 'free'."),
        "",
        *_table2_lines(main, paper=True),
        "",
        "The paper reports only the obstacle-aware policy's rows; its average error stayed below 1 cm.",
        "",
    ]
    if blocking:
        lines += [
            "## Blocking trials: the first obstacle crosses the straight start–goal segment",
            "",
            (f"Trials: {blocking[0]['trials']} per obstacle count (seed of the protocol + count + "
             f"{BLOCKING_SEED_OFFSET}); the other obstacles are placed as in the main rows. The paper has no "
             "such trials."),
            "",
            *_table2_lines(blocking, paper=False),
            "",
        ]
    atomic_write_text(out / "table2.md", "\n".join(lines))
    write_added_section(out, "2")
    return frame


def _table2_lines(records: list[dict], paper: bool) -> list[str]:
    """The Markdown rows of Table II records, with the paper's columns if ``paper``."""
    cells = ["controller", "obstacles", "collision-free (95 % CI)", "paper", "force ratio", "paper",
             "contact events", "avg error (cm)", "success@1cm", "avg error free (cm)", "success@1cm free"]
    if not paper:
        cells = [c for c in cells if c != "paper"]
    lines = ["| " + " | ".join(cells) + " |", "|" + "---|" * len(cells)]
    for r in records:
        # The paper's figures belong to its obstacle-aware policy; the reference and added rows have none.
        aware = r["controller"].startswith("policy_obstacles") and not r.get("added")
        theirs = PAPER_TABLE2.get(r["obstacles"], {}) if aware else {}
        free = (f"{_fmt(r.get('avg_error_free_cm', NAN), '.2f')} | "
                f"{_fmt(r.get('success_at_1cm_free', NAN), '.1%')}")
        collision_free = (f"{r['collision_free']:.1%} ({r['collision_free_ci95_low']:.1%}–"
                          f"{r['collision_free_ci95_high']:.1%})")
        ratio = f"{_fmt(r['force_ratio_mean'], '.2f')} ± {_fmt(r['force_ratio_std'], '.2f')}"
        label = f"{r['controller']} (added)" if r.get("added") else r["controller"]
        row = [label, str(r["obstacles"]), collision_free]
        if paper:
            row.append(_fmt(theirs.get("collision_free", NAN), ".1%"))
        row.append(ratio)
        if paper:
            row.append(f"{_fmt(theirs.get('force_ratio_mean', NAN), '.2f')} ± "
                       f"{_fmt(theirs.get('force_ratio_std', NAN), '.2f')}")
        row += [str(r["contact_events"]), f"{r['avg_error_cm']:.2f}", f"{r['success_at_1cm']:.1%}", free]
        lines.append("| " + " | ".join(row) + " |")
    return lines


def regression2_figures(project: Project, trials: int = REGRESSION2_TRIALS) -> dict:
    """The fixed-seed Table II figures CI compares with ``results/regression/table2.json``."""
    suite, _ = load_suite(project.path(TABLE2_SUITE))
    entries = [e for e in TABLE2 if e.controller in REGRESSION2_CONTROLLERS]
    rows = table2_rows(project, suite, entries, trials, suite.protocol.obstacle_counts, echo=lambda line: None)
    figures = {f"{r['controller']}/{r['obstacles']}": {k: r[k] for k in REGRESSION2_TOLERANCES} for r in rows}
    return {"trials": trials, "seed": suite.protocol.seed, "tolerances": REGRESSION2_TOLERANCES, "figures": figures}


# --- other arms, orientation and deployment (issue 6): the paper's real-robot figures -------------

ROBOTS_STEM = "table_robots"
SEQUENTIAL_ROBOTS = 32
SEQUENTIAL_GOALS = 8
"""Goals per arm of the robots table (``bench sequential``'s default too)."""
SEQUENTIAL_SEED = 4242


@dataclass(frozen=True)
class RobotRow:
    """One row of the robots table: a suite (its robot, final region and robot interface), the
    policy export it scores, and the paper's figure it stands beside (real robots; None if none)."""

    label: str
    suite_file: str
    policy_file: str
    setting: str
    paper_error_cm: float | None = None
    paper_std_cm: float | None = None
    paper_source: str = "–"


ROBOT_ROWS = (
    RobotRow("Jaco, torus R4", "suites/jaco_reach.yaml", "results/policies/jaco_reach/policy.pt", "ideal",
             0.4, None, "Table I (simulation, protocol)"),
    RobotRow("Jaco, torus R4", "suites/jaco_reach_deployment.yaml", "results/policies/jaco_reach/policy.pt",
             "deployment mismatch"),
    RobotRow("Jaco pose, torus R4", "suites/jaco_pose.yaml", "results/policies/jaco_pose/policy.pt", "ideal",
             None, None, "none (the paper ran no orientation test)"),
    RobotRow("Jaco pose, torus R4", "suites/jaco_pose_fine.yaml", "results/policies/jaco_pose_fine/policy.pt",
             "ideal, second stage (points 30 cm out)", None, None, "none (the paper ran no orientation test)"),
    RobotRow("Baxter, 30x40x30 cm box", "suites/baxter_box.yaml", "results/policies/baxter_box/policy.pt", "ideal",
             0.9, 0.6, "real Baxter"),
    RobotRow("Baxter, 30x40x30 cm box", "suites/baxter_box_distill.yaml", "results/policies/baxter_box_distill/policy.pt",
             "ideal, distilled second stage", 0.9, 0.6, "real Baxter"),
    RobotRow("Baxter, 30x40x30 cm box", "suites/baxter_box_deployment.yaml", "results/policies/baxter_box/policy.pt",
             "deployment mismatch", 0.9, 0.6, "real Baxter"),
    RobotRow("Baxter, 30x40x30 cm box", "suites/baxter_box_deployment.yaml",
             "results/policies/baxter_box_finetune/policy.pt", "deployment mismatch, fine-tuned", 0.7, None,
             "real Baxter after fine-tuning"),
    RobotRow("Gen3, 120 deg annulus", "suites/gen3_annulus_distill.yaml",
             "results/policies/gen3_annulus_distill/policy.pt", "ideal", 0.5, None, "real Gen3"),
)


def _file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:12]


def robot_rows(project: Project, goals_per_robot: int, echo=print, robots: int | None = None,
               previous: pd.DataFrame | None = None) -> list[dict]:
    """Score every :data:`ROBOT_ROWS` entry whose policy is committed with
    :func:`bench.evaluate.sequential_evaluation` (the same seed for every row; ``robots`` arms,
    default :data:`SEQUENTIAL_ROBOTS`). A row of ``previous`` (an earlier ``table_robots.csv``) with
    the same suite hash, policy hash, goal count and seed is reused instead of re-evaluated."""
    from bench.evaluate import sequential_evaluation

    robots = robots or SEQUENTIAL_ROBOTS
    rows = []
    for row in ROBOT_ROWS:
        if not project.path(row.policy_file).exists():
            echo(f"skipped: {row.label} ({row.setting}): no committed policy at {row.policy_file}")
            continue
        suite, text = load_suite(project.path(row.suite_file))
        key = {"suite_hash": suite_hash(text), "policy_sha256": _file_hash(project.path(row.policy_file)),
               "robots": robots, "goals_per_robot": goals_per_robot, "seed": SEQUENTIAL_SEED}
        if previous is not None and set(key) | set(ROBOT_TABLE_COLUMNS) <= set(previous.columns):
            same = previous[(previous["setting"] == row.setting) & (previous["policy_file"] == row.policy_file)]
            same = same[np.logical_and.reduce([same[k].astype(str) == str(v) for k, v in key.items()])]
            if len(same):
                rows.append({k: v for k, v in same.iloc[0].to_dict().items() if k != "git_commit"})
                echo(f"{row.label} ({row.setting}): unchanged suite and policy, row reused")
                continue
        started = time.time()
        stats = sequential_evaluation(suite, project.path(row.policy_file), robots, goals_per_robot, SEQUENTIAL_SEED)
        rows.append({"robot_row": row.label, "setting": row.setting, "suite": suite.name, **key,
                     "policy_file": row.policy_file, "goals": stats["rollouts"],
                     "avg_error_cm": stats["mean_error_cm"], "std_error_cm": stats["std_error_cm"],
                     "median_error_cm": stats["median_error_cm"], "success_at_1cm": stats["success_at_1cm"],
                     "position_avg_error_cm": stats.get("position_mean_error_cm", stats["mean_error_cm"]),
                     "position_std_error_cm": stats.get("position_std_error_cm", stats["std_error_cm"]),
                     "position_median_error_cm": stats.get("position_median_error_cm", stats["median_error_cm"]),
                     "position_success_at_1cm": stats.get("position_success_at_1cm", stats["success_at_1cm"]),
                     "orientation_avg_error_deg": stats.get("orientation_mean_error_deg", NAN),
                     "orientation_std_error_deg": stats.get("orientation_std_error_deg", NAN),
                     "orientation_median_error_deg": stats.get("orientation_median_error_deg", NAN),
                     "paper_error_cm": NAN if row.paper_error_cm is None else row.paper_error_cm,
                     "paper_std_cm": NAN if row.paper_std_cm is None else row.paper_std_cm,
                     "paper_source": row.paper_source, "eval_wall_time_s": round(time.time() - started, 1)})
        r = rows[-1]
        echo(f"{row.label} ({row.setting}): {r['position_avg_error_cm']:.2f} ± {r['position_std_error_cm']:.2f} cm"
             + (f", {r['orientation_avg_error_deg']:.1f}°" if suite.pose is not None else "")
             + f" over {r['goals']} sequential goals ({r['eval_wall_time_s']:.0f} s)")
    return rows


ROBOT_TABLE_COLUMNS = ("position_median_error_cm", "position_success_at_1cm", "orientation_median_error_deg")
"""Columns a reused row of an earlier ``table_robots.csv`` must have (older tables lack them)."""

REGRESSION_ROBOTS = 8
REGRESSION_ROBOTS_GOALS = 2
# Allowed drift on 16 sequential goals per row: 6 cm of average error, 2 goals in 16 under 1 cm. A goal that
# ends far away sets a row's mean, and where it ends follows the last digits of the floating point: on another
# machine (2026-12-20, AMD EPYC with AVX-512) the Gen3 row's mean moved from 5.3 to 10.6 cm with the same code and
# packages (one more goal of 16 above 1 cm), the fine-tuned Baxter row's success by two goals.
REGRESSION_ROBOTS_TOLERANCES = {"avg_error_cm": 6.0, "success_at_1cm": 0.13}


def robot_regression_figures(project: Project, robots: int = REGRESSION_ROBOTS,
                             goals: int = REGRESSION_ROBOTS_GOALS) -> dict:
    """The fixed-seed figures of every robots-table row whose policy is committed (``robots`` arms
    × ``goals`` sequential goals each), which CI compares with ``results/regression/table_robots.json``."""
    rows = robot_rows(project, goals, echo=lambda _: None, robots=robots)
    figures = {f"{r['robot_row']} / {r['setting']}": {k: float(r[k]) for k in REGRESSION_ROBOTS_TOLERANCES}
               for r in rows}
    return {"robots": robots, "goals_per_robot": goals, "seed": SEQUENTIAL_SEED,
            "tolerances": REGRESSION_ROBOTS_TOLERANCES, "figures": figures}


def write_robot_table(project: Project, rows: list[dict], out: Path) -> pd.DataFrame:
    """table_robots.csv and .md: our simulated counterparts of the paper's real-robot tests."""
    commit = git_commit(project.root)[:12]
    frame = pd.DataFrame([{**r, "git_commit": commit} for r in rows])
    out.mkdir(parents=True, exist_ok=True)
    write_csv(frame, out / f"{ROBOTS_STEM}.csv")
    goals = rows[0]["goals"] if rows else 0
    lines = [
        ("# Other arms, orientation and the deployment interface: our SIMULATED counterparts of the paper's "
         "real-robot tests"),
        "",
        (f"Every row: {SEQUENTIAL_ROBOTS} simulated arms start at home and reach {goals // SEQUENTIAL_ROBOTS} goals "
         f"each, uniform in the suite's final region, one after another with no resets (as the paper tested the "
         f"real robots), {goals} goals per row, seed {SEQUENTIAL_SEED}; the error is taken at the end of each goal's "
         f"rollout. 'Deployment mismatch' is the suite's robot interface (q_r = q̃ + λ1·δt·q̇_d, filter, lower gain, "
         f"noise, latency). The paper's figures are from real robots (the Jaco's from simulation, Table I's "
         f"protocol): they are targets, not like-for-like. git commit {commit}."),
        "",
        ("| arm and workspace | setting | position error (cm), mean ± std | median | success@1cm "
         "| orientation (°), mean ± std (median) | paper (cm) | paper's source |"),
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        paper = _fmt(r["paper_error_cm"], ".1f") + ("" if math.isnan(r["paper_std_cm"]) else f" ± {r['paper_std_cm']:.1f}")
        orientation = ("–" if math.isnan(r["orientation_avg_error_deg"])
                       else f"{r['orientation_avg_error_deg']:.1f} ± {r['orientation_std_error_deg']:.1f} "
                            f"({r['orientation_median_error_deg']:.1f})")
        lines.append(f"| {r['robot_row']} | {r['setting']} | {r['position_avg_error_cm']:.2f} ± "
                     f"{r['position_std_error_cm']:.2f} | {r['position_median_error_cm']:.2f} | {r['position_success_at_1cm']:.1%} "
                     f"| {orientation} | {paper} | {r['paper_source']} |")
    lines += ["", ("For the pose rows the median and success@1cm are of the hand's position, as the mean; the mean three-point "
                  "distance of jailer/pose.py, which the regression checks, is in the CSV (avg_error_cm, median_error_cm, "
                  "success_at_1cm) and depends on the suite's point offset."),
              "Suite hashes: " + ", ".join(f"{r['suite']} `{r['suite_hash']}`" for r in rows), ""]
    atomic_write_text(out / f"{ROBOTS_STEM}.md", "\n".join(lines))
    return frame

