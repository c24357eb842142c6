"""``python -m bench``: validate, run, evaluate and tabulate suites; inspect, export, replay and render logs.

Bad input (a suite, an option, a policy file, an output folder) gets one line on stderr naming
the file or option, the field and what is allowed, and exit code 2; it is checked before any
work starts and before anything is written.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from bench.members import MemberFailed
from bench.project import Project
from bench.runfolder import check_writable, claim_run_folder
from bench.suite import MAX_TRIALS, SuiteError, check_position_suite, load_suite
from jailer.processes import STOP_SIGNALS

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line (and exit code 2), like every other kind of bad input."""

    def error(self, message: str) -> None:  # type: ignore[override]
        print(f"error: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _count(minimum: int, maximum: int | None = None):
    """An argparse type: a whole number in [minimum, maximum]."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number (got {text!r})") from None
        if value < minimum or (maximum is not None and value > maximum):
            allowed = f"at least {minimum}" if maximum is None else f"from {minimum} to {maximum}"
            raise argparse.ArgumentTypeError(f"must be {allowed} (got {value})")
        return value

    parse.__name__ = "count"
    return parse


TRIALS = _count(1, MAX_TRIALS)


def _validate(args: argparse.Namespace) -> int:
    suite, _ = load_suite(args.suite)
    check_writable(suite.output, f"{args.suite}: field 'output'")
    print(f"{args.suite}: valid suite '{suite.name}' (robot {suite.robot}, {len(suite.regions)} curriculum regions)")
    return 0


def _echo(line: str) -> None:
    print(line, flush=True)


def _run(args: argparse.Namespace) -> int:
    """Train into the run folder, which this run locks for its life; an existing run there is
    continued with ``--resume``, replaced with ``--force`` and otherwise refused."""
    suite, text = load_suite(args.suite)
    out = Path(args.out) if args.out else Path(suite.output)
    what = "--out" if args.out else f"{args.suite}: field 'output'"
    with claim_run_folder(out, resume=args.resume, force=args.force, what=what, echo=_echo):
        from bench.pipeline import run_ensemble, run_suite

        distill = suite.training.distill
        run = run_ensemble if distill is not None and distill.members else run_suite
        run(suite, text, out, resume=args.resume, echo=_echo, tables=not args.no_tables,
            held_signals=args.held_signals)
    return 0


def _finetune(args: argparse.Namespace) -> int:
    suite, text = load_suite(args.suite)
    check_position_suite(suite, args.suite, "bench finetune")
    from bench.pipeline import finetune_suite

    checkpoint = Path(args.checkpoint)
    if not checkpoint.is_file():
        raise SuiteError(f"--from {checkpoint}: no such checkpoint")
    out = Path(args.out) if args.out else Path(suite.output + "_finetune")
    what = "--out" if args.out else "fine-tuning folder"
    with claim_run_folder(out, force=args.force, what=what, echo=_echo):
        finetune_suite(suite, text, out, checkpoint, args.updates, args.trials, echo=_echo)
    return 0


def _eval(args: argparse.Namespace) -> int:
    from bench.evaluate import evaluate_controller

    evaluate_controller(args.suite, args.controller, trials=args.trials, policy_file=args.policy,
                        out=Path(args.out) if args.out else None, log_dir=Path(args.log) if args.log else None,
                        obstacles=args.obstacles, blocking=args.blocking, echo=_echo)
    return 0


def _export(args: argparse.Namespace) -> int:
    """An rsl-rl checkpoint as the policy exports ``bench run`` writes (for ``bench eval --policy``)."""
    from bench.export import export_checkpoint

    suite, text = load_suite(args.suite)
    check_writable(args.out, "--out")
    if (Path(args.out) / "policy.pt").exists() and not args.force:
        raise SuiteError(f"--out {args.out}: already holds a policy.pt; give --force to replace it")
    policy = export_checkpoint(suite, text, args.checkpoint, args.out)
    _echo(f"{args.checkpoint} -> {policy}, {policy.with_suffix('.onnx')}, {policy.with_name('policy.json')}")
    return 0


def _sequential(args: argparse.Namespace) -> int:
    """The robots table's protocol for one policy, with a seed of the caller's (validation trials)."""
    from bench.evaluate import (
        DEFAULT_EVAL_OUT,
        resolve_policy,
        sequential_frame,
        sequential_line,
        sequential_outcomes,
    )
    from bench.io import write_csv
    from bench.tables import SEQUENTIAL_GOALS, SEQUENTIAL_ROBOTS

    suite, _ = load_suite(args.suite)
    if suite.obstacles is not None:
        raise SuiteError(f"{args.suite}: bench sequential scores goals without obstacles; for an obstacle suite use "
                         "bench eval --obstacles N")
    policy = resolve_policy(suite, args.policy)
    out = Path(args.out) if args.out else DEFAULT_EVAL_OUT
    check_writable(out, "--out")
    robots, goals = args.robots or SEQUENTIAL_ROBOTS, args.goals or SEQUENTIAL_GOALS
    frame = sequential_frame(sequential_outcomes(suite, policy, robots, goals, args.seed))
    path = write_csv(frame, out / f"{suite.name}-sequential-seed{args.seed}.csv")
    _echo(f"{policy}: {robots} arms x {goals} goals from home in R{len(suite.regions)}, seed {args.seed}: "
          f"{sequential_line(frame)} -> {path}")
    return 0


def _tables(args: argparse.Namespace) -> int:
    from bench.regenerate import TablesRequest, regenerate

    request = TablesRequest(table=args.table, trials=args.trials, controllers=tuple(args.controllers or ()),
                            fresh=args.fresh, seed_runs=tuple(Path(p) for p in args.seed_runs or ()),
                            add=tuple(args.add or ()), force=args.force, update_regression=args.update_regression)
    regenerate(args.project, request, echo=_echo)
    return 0


def _sweep(args: argparse.Namespace) -> int:
    try:
        import ray  # noqa: F401
    except ImportError:
        raise SuiteError("bench sweep needs Ray: pip install -e .[sweep]") from None
    from bench.sweep import run_sweep

    for path in args.suites:
        check_position_suite(load_suite(path)[0], path, "bench sweep")
    sweep = run_sweep(Path(args.out), args.suites, args.seeds, address=args.address, trials=args.trials,
                      echo=lambda line: print(line, flush=True))
    counts = sweep.counts()
    print(f"sweep finished: {counts['done']} done, {counts['failed']} failed -> {sweep.manifest_path}")
    for task in sweep.tasks.values():
        if task.status == "failed":
            print(f"  failed: {task.kind} {task.suite} seed {task.seed}: {task.error} (log: {task.log})")
    return 1 if counts["failed"] else 0


def _logs_inspect(args: argparse.Namespace) -> int:
    from bench.logging.reader import inspect_command

    return inspect_command(args.file, args.json)


def _logs_export(args: argparse.Namespace) -> int:
    from bench.logging.reader import export_command

    return export_command(args.file, args.parquet)


def _replay(args: argparse.Namespace) -> int:
    from bench.replay import replay_command

    return replay_command(args.file, args.robot, args.rollout, args.save)


def _render(args: argparse.Namespace) -> int:
    from bench.render import render_command

    return render_command(args.file, args.out, args.robot if args.robot is not None else 0, args.rollout)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m bench", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("validate", help="check a suite file against the schema")
    p.add_argument("suite")
    p.set_defaults(func=_validate)
    p = sub.add_parser("run", help="train a suite through its curriculum, then evaluate")
    p.add_argument("suite")
    p.add_argument("--out", help="run folder (default: the suite's output)")
    again = p.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true", help="continue from the run folder's last checkpoint")
    again.add_argument("--force", action="store_true",
                       help="replace the run already in the run folder (its checkpoints, exports, logs "
                            "and tables are removed)")
    p.add_argument("--no-tables", action="store_true", help="skip the Table II evaluation at the end (obstacle suites)")
    p.set_defaults(func=_run)
    p = sub.add_parser("finetune", help="continue PPO from a checkpoint (lambda_eff halved, sequential goals, "
                                        "final region) in the suite's setting; protocol error before and after")
    p.add_argument("suite")
    p.add_argument("--from", dest="checkpoint", required=True, help="rsl-rl checkpoint (.pt) to start from")
    p.add_argument("--updates", type=_count(1), default=4000, help="PPO iterations (paper: up to 4000)")
    p.add_argument("--out", help="run folder (default: the suite's output + '_finetune')")
    p.add_argument("--trials", type=TRIALS, help="protocol trials before and after (default: the suite's)")
    p.add_argument("--force", action="store_true",
                   help="replace a previous fine-tuning run in the output folder")
    p.set_defaults(func=_finetune)
    p = sub.add_parser("eval", help="run the paper's evaluation protocol for one controller")
    p.add_argument("suite")
    p.add_argument("--controller", required=True,
                   help="policy, osc_v, osc_a, avoid, policy_filtered, an entry point of jailer_bench.controllers or package.module:Class "
                        "(a plug-in, built as Class(robot=..., dt=...); see jailer/controllers/base.py)")
    p.add_argument("--trials", type=TRIALS, help="number of trials (default: the suite's protocol.trials, or "
                                                 "protocol.obstacle_trials with --obstacles)")
    p.add_argument("--policy", help="policy export, TorchScript (.pt) or ONNX (.onnx, any learner's; needs "
                                    "onnxruntime) (default: <suite output>/policy.pt)")
    p.add_argument("--out", help="folder for the per-trial CSV (default: results/eval)")
    p.add_argument("--log", help="folder for MCAP logs of every step of every trial")
    p.add_argument("--obstacles", type=_count(0, 64),
                   help="Table II trials with this many static obstacles (obstacle suites)")
    p.add_argument("--blocking", action="store_true",
                   help="with --obstacles: Table II's blocking trials (the first obstacle crosses the "
                        "straight start-goal segment)")
    p.set_defaults(func=_eval)
    p = sub.add_parser("export", help="export an rsl-rl checkpoint (best.pt, checkpoints/model_N.pt) of a suite "
                                      "as policy.pt, policy.onnx and policy.json, for bench eval --policy")
    p.add_argument("suite")
    p.add_argument("--checkpoint", required=True, help="rsl-rl checkpoint (.pt) trained on the suite")
    p.add_argument("--out", required=True, help="folder for policy.pt, policy.onnx and policy.json")
    p.add_argument("--force", action="store_true", help="replace the exports already in --out")
    p.set_defaults(func=_export)
    p = sub.add_parser("sequential", help="the robots table's protocol for one policy: arms start at home and reach "
                                          "chained goals in the final region (position or pose suites)")
    p.add_argument("suite")
    p.add_argument("--seed", type=_count(0), required=True,
                   help="goal seed; validate on a seed of your own, not the robots table's (bench.tables.SEQUENTIAL_SEED)")
    p.add_argument("--policy", help="TorchScript policy export (default: <suite output>/policy.pt)")
    p.add_argument("--robots", type=_count(1, 256), help="arms (default: as many as the robots table)")
    p.add_argument("--goals", type=_count(1, 1000), help="chained goals per arm (default: as many as the robots table)")
    p.add_argument("--out", help="folder for the per-goal CSV (default: results/eval)")
    p.set_defaults(func=_sequential)
    p = sub.add_parser("tables", help="regenerate Tables I and II next to the paper's numbers")
    p.add_argument("--table", choices=("1", "2", "robots", "all"), default="all",
                   help="1, 2, robots (other arms, orientation, deployment: sequential goals) or all")
    p.add_argument("--trials", type=TRIALS, help="trials (default: 1000 for Table I, the protocol's "
                                                 "obstacle_trials "
                                                "per obstacle count for Table II, 256 sequential goals per row of "
                                                "the robots table)")
    p.add_argument("--controllers", type=lambda text: [c for c in text.split(",") if c],
                   help="Table I: evaluate only these rows (comma-separated, e.g. policy,policy_360) and keep the "
                        "others from results/table1.csv")
    p.add_argument("--fresh", action="store_true", help="Table II and the robots table: evaluate every row again, even "
                                                        "those whose controller, suite, policy and trials are unchanged "
                                                        "(after a change to the simulation or a controller's code)")
    p.add_argument("--seed-runs", nargs="+", metavar="RUN",
                   help="run folders of one suite trained with different seeds: Table I of each policy.pt, "
                        "with mean, std and 95 %% CI across seeds (results/table1_seeds.*)")
    p.add_argument("--add", action="append", metavar="NAME=SPEC",
                   help="evaluate your controller (package.module:Class, an entry point of jailer_bench.controllers) "
                        "or policy file (.pt, .onnx) on the shared trials and add its rows, marked as not from "
                        "the paper, to Table I and II (results/table1_added.csv, table2_added.csv); the committed "
                        "rows are kept as they are; repeatable")
    p.add_argument("--force", action="store_true",
                   help="replace tables and per-trial CSVs even when they hold more trials or rows than "
                        "the new ones")
    p.add_argument("--update-regression", action="store_true",
                   help="rewrite results/regression/table1.json and table2.json (the figures CI checks) on purpose")
    p.set_defaults(func=_tables)
    p = sub.add_parser("sweep", help="train and evaluate suites x seeds as Ray tasks; seed-level tables")
    p.add_argument("suites", nargs="+")
    p.add_argument("--seeds", type=_count(1, 1000), required=True, help="seeds 0..N-1 of every suite")
    p.add_argument("--address", help="join this Ray cluster (default: start a local instance)")
    p.add_argument("--out", default="runs/sweep", help="sweep folder (default: runs/sweep)")
    p.add_argument("--trials", type=TRIALS, help="evaluation trials per run (default: the suite's protocol)")
    p.set_defaults(func=_sweep)
    logs = sub.add_parser("logs", help="read the MCAP rollout logs").add_subparsers(dest="logs_command", required=True)
    p = logs.add_parser("inspect", help="summarise an MCAP log (rollouts, robots, steps, channels, time range)")
    p.add_argument("file")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_logs_inspect)
    p = logs.add_parser("export", help="one row per robot-step, for pandas")
    p.add_argument("file")
    p.add_argument("--parquet", required=True, help="output .parquet file")
    p.set_defaults(func=_logs_export)
    p = sub.add_parser("replay", help="replay logged rollouts in rerun (viewer, or a .rrd file with --save)")
    p.add_argument("file")
    p.add_argument("--robot", type=_count(0))
    p.add_argument("--rollout", type=_count(0))
    p.add_argument("--save", help="write OUT.rrd instead of spawning the viewer")
    p.set_defaults(func=_replay)
    p = sub.add_parser("render", help="draw a logged rollout with pybullet's CPU renderer")
    p.add_argument("file")
    p.add_argument("--robot", type=_count(0))
    p.add_argument("--rollout", type=_count(0))
    p.add_argument("--out", required=True, help="OUT.gif or OUT.png")
    p.set_defaults(func=_render)
    return parser


def main(argv: list[str] | None = None, held_signals: list[int] | None = None, project: Project | None = None) -> int:
    """``held_signals``: SIGINT/SIGTERM numbers that ``python -m bench`` held while it started (the
    list goes on filling until ``bench run`` installs its own handlers; in the other commands both
    raise KeyboardInterrupt, as Ctrl-C does, and they exit 130, also if a signal came while they
    started). ``project``: the project the tables are of (default: the folder the command runs in)."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2, already reported in one line)
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    args.held_signals = held_signals if held_signals is not None else []
    args.project = project if project is not None else Project.here()
    if held_signals is not None and args.func is not _run:
        # SIGTERM (a timeout, Slurm, Docker) stops these commands as Ctrl-C does: KeyboardInterrupt
        # unwinds them, so a protocol pool ends its workers and nothing half-done is written.
        for signum in STOP_SIGNALS:
            signal.signal(signum, signal.default_int_handler)
        if held_signals:
            print("interrupted", file=sys.stderr)
            return 130
    try:
        return args.func(args)
    except SuiteError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MemberFailed as exc:     # the member's own traceback is on stderr above
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
