"""``python -m bench``: validate and run suites."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bench.suite import SuiteError, load_suite

EXIT_BAD_INPUT = 2


def _validate(args: argparse.Namespace) -> int:
    suite, _ = load_suite(args.suite)
    print(f"{args.suite}: valid suite '{suite.name}' (robot {suite.robot}, {len(suite.regions)} curriculum regions)")
    return 0


def _run(args: argparse.Namespace) -> int:
    suite, text = load_suite(args.suite)
    from bench.runner import run_suite

    out = Path(args.out) if args.out else Path(suite.output)
    if args.resume and not (out / "checkpoints" / "last.pt").exists():
        raise SuiteError(f"{out}: --resume needs a checkpoint at {out / 'checkpoints' / 'last.pt'}, none found")
    run_suite(suite, text, out, resume=args.resume, echo=lambda line: print(line, flush=True))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m bench", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("validate", help="check a suite file against the schema")
    p.add_argument("suite")
    p.set_defaults(func=_validate)
    p = sub.add_parser("run", help="train a suite through its curriculum, then evaluate")
    p.add_argument("suite")
    p.add_argument("--out", help="run folder (default: the suite's output)")
    p.add_argument("--resume", action="store_true", help="continue from the run folder's last checkpoint")
    p.set_defaults(func=_run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except SuiteError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
