"""``bench eval`` and ``bench tables``: the paper's Table I, regenerated next to the paper's numbers.

Every controller runs the same seeded trials (the protocol and final region of
``suites/jaco_reach.yaml``), so the rows are paired. The learned policies are the committed exports
under ``results/policies/``.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from bench.evaluate import Trials, make_trials, run_trials, table_row
from bench.logging.writer import git_commit
from bench.suite import Suite, load_suite, suite_hash
from jailer.robots import get_robot

# Tables are about the project's files (suites/, results/): paths are relative to the folder the
# command runs in, the project's root, also when the package is installed rather than editable.
ROOT = Path.cwd()
RESULTS = ROOT / "results"
REGRESSION_FILE = RESULTS / "regression" / "table1.json"
REGRESSION_TRIALS = 100
REGRESSION_CONTROLLERS = ("policy", "osc_v", "osc_a")
# Allowed drift of a committed regression figure: 3 trials in 100, 0.15 cm, 0.5 s.
REGRESSION_TOLERANCES = {"success_at_1cm": 0.03, "avg_error_cm": 0.15, "completion_time_mean_s": 0.5}

NAN = float("nan")
PAPER_TABLE1 = {
    "no_curriculum": {"success_at_1cm": 0.066, "avg_error_cm": 2.9, "completion_time_mean_s": NAN, "completion_time_std_s": NAN},
    "policy": {"success_at_1cm": 0.965, "avg_error_cm": 0.4, "completion_time_mean_s": 14.3, "completion_time_std_s": 2.2},
    "osc_v": {"success_at_1cm": 0.531, "avg_error_cm": 0.8, "completion_time_mean_s": 20.8, "completion_time_std_s": 3.6},
    "osc_a": {"success_at_1cm": 0.979, "avg_error_cm": 0.4, "completion_time_mean_s": 13.8, "completion_time_std_s": 2.3},
}


@dataclass(frozen=True)
class Entry:
    """One Table I controller: the suite it belongs to and, for learned ones, the policy export."""

    controller: str
    suite_file: str
    kind: str
    policy_file: str | None = None


TABLE1 = (
    Entry("policy", "suites/jaco_reach.yaml", "policy", "results/policies/jaco_reach/policy.pt"),
    Entry("no_curriculum", "suites/jaco_no_curriculum.yaml", "policy", "results/policies/jaco_no_curriculum/policy.pt"),
    Entry("osc_v", "suites/jaco_reach.yaml", "osc_v"),
    Entry("osc_a", "suites/jaco_reach.yaml", "osc_a"),
)
TRIAL_SUITE = "suites/jaco_reach.yaml"


def controller_params(suite: Suite, kind: str, policy_file: str | Path | None) -> dict:
    """Constructor parameters of a registered controller, taken from the suite."""
    if kind == "policy":
        if policy_file is None:
            raise ValueError("the policy controller needs a policy file")
        return {"policy_file": str(policy_file)}
    return {"gains": getattr(suite.baselines, kind).model_dump(), "dt": suite.env.dt}


def shared_trials(n: int) -> tuple[Suite, str, Trials]:
    suite, text = load_suite(ROOT / TRIAL_SUITE)  # a missing file is a SuiteError naming the path
    return suite, text, make_trials(get_robot(suite.robot), suite.regions[-1], n, suite.protocol.seed)


def evaluate_entry(entry: Entry, trials: Trials, protocol_suite: Suite) -> tuple[pd.DataFrame, dict]:
    suite, text = load_suite(ROOT / entry.suite_file)
    policy = ROOT / entry.policy_file if entry.policy_file else None
    if policy is not None and not policy.exists():
        raise FileNotFoundError(f"{entry.controller}: no committed policy at {policy}")
    params = controller_params(suite, entry.kind, policy)
    start = time.time()
    frame = run_trials(get_robot(suite.robot), entry.kind, params, trials, protocol_suite.protocol, suite.env.dt)
    row = {"controller": entry.controller, **table_row(frame), "eval_wall_time_s": round(time.time() - start, 1),
           "suite": entry.suite_file, "suite_hash": suite_hash(text)}
    return frame, row


def _fmt(value: float, spec: str) -> str:
    return "–" if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, spec)


def write_table1(rows: list[dict], out: Path) -> pd.DataFrame:
    """table1.csv (one row per controller) and table1.md, with the paper's figures beside ours."""
    commit = git_commit(ROOT)[:12]
    records = []
    for row in rows:
        paper = PAPER_TABLE1[row["controller"]]
        records.append({**row, **{f"paper_{k}": v for k, v in paper.items()}, "git_commit": commit})
    frame = pd.DataFrame(records)
    out.mkdir(parents=True, exist_ok=True)
    frame.to_csv(out / "table1.csv", index=False)
    lines = [
        "# Table I: Jaco reaching in simulation, region R4 (ours beside the paper's)",
        "",
        f"Trials: {rows[0]['trials']} shared start/goal pairs per controller (seed of `{TRIAL_SUITE}` protocol); "
        f"git commit {commit}.",
        "",
        "| controller | success@1cm (95 % CI) | paper | avg error (cm) | paper | completion time (s) | paper | settled |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in records:
        lines.append(
            f"| {r['controller']} | {r['success_at_1cm']:.1%} ({r['success_ci95_low']:.1%}–{r['success_ci95_high']:.1%}) "
            f"| {r['paper_success_at_1cm']:.1%} | {r['avg_error_cm']:.2f} | {r['paper_avg_error_cm']:.1f} "
            f"| {_fmt(r['completion_time_mean_s'], '.1f')} ± {_fmt(r['completion_time_std_s'], '.1f')} "
            f"| {_fmt(r['paper_completion_time_mean_s'], '.1f')} ± {_fmt(r['paper_completion_time_std_s'], '.1f')} "
            f"| {r['settled_fraction']:.1%} |"
        )
    lines += ["", "Suite hashes: " + ", ".join(f"{r['controller']} `{r['suite_hash']}`" for r in records), ""]
    (out / "table1.md").write_text("\n".join(lines))
    return frame


def regression_figures(trials: int = REGRESSION_TRIALS) -> dict:
    """The fixed-seed figures CI compares with ``results/regression/table1.json``."""
    suite, _, shared = shared_trials(trials)
    figures = {}
    for entry in TABLE1:
        if entry.controller in REGRESSION_CONTROLLERS:
            _, row = evaluate_entry(entry, shared, suite)
            figures[entry.controller] = {k: row[k] for k in REGRESSION_TOLERANCES}
    return {"trials": trials, "seed": suite.protocol.seed, "tolerances": REGRESSION_TOLERANCES, "figures": figures}


def regression_drift(committed: dict, measured: dict) -> list[str]:
    """Every figure that moved by more than its tolerance, as readable lines (empty: no drift)."""
    problems = []
    for controller, figures in committed["figures"].items():
        for key, value in figures.items():
            now = measured["figures"].get(controller, {}).get(key, NAN)
            both_nan = math.isnan(value) and math.isnan(now)
            if not both_nan and not abs(now - value) <= committed["tolerances"][key]:
                problems.append(f"{controller}.{key}: committed {value:.4f}, measured {now:.4f} "
                                f"(tolerance ±{committed['tolerances'][key]})")
    return problems


def write_regression(figures: dict, path: Path = REGRESSION_FILE) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(figures, indent=2) + "\n")
