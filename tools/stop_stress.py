"""Stop a 2-worker training run at random moments and check what it leaves (issue 15, "Stops").

    python tools/stop_stress.py --tries 20 [--work DIR]

For SIGTERM and for SIGINT, ``--tries`` runs of a longer ``suites/smoke.yaml`` (two simulation
processes, collection overlapped with the update) each get the signal sent to their whole process
group at a moment drawn uniformly over the run's measured length; every run must exit 0 with its
policy export and ``summary.json``. For SIGKILL, ``--tries`` runs are killed the same way and then
continued with ``--resume`` (started afresh with ``--force`` if the kill came before the first
checkpoint): every continuation must exit 0 and its ``train_log.csv`` must hold every iteration
once, with no gap. Prints one line per try and a summary; exit 1 if any try failed.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
SUITE = (ROOT / "suites" / "smoke.yaml").read_text().replace(
    "workers: 0", "workers: 2").replace(
    "num_learning_epochs: 2}", "num_learning_epochs: 2, overlap: true}").replace(
    "max_env_steps: 1280", "max_env_steps: 6400")


def _start(suite: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "bench", "run", str(suite), "--out", str(out), *extra],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)


def _finish(proc: subprocess.Popen, timeout: float = 300.0) -> tuple[int, str]:
    _, err = proc.communicate(timeout=timeout)
    lines = err.decode(errors="replace").strip().splitlines()
    return proc.returncode, lines[-1] if lines else ""


def _log_complete(out: Path) -> str:
    """'' if train_log.csv holds every iteration from its first to its last once, else what is wrong."""
    log = pd.read_csv(out / "train_log.csv")
    iterations = log["iteration"].to_numpy()
    if len(np.unique(iterations)) != len(iterations):
        return "repeated iterations"
    if not np.array_equal(iterations, np.arange(iterations[0], iterations[0] + len(iterations))):
        return "gap in iterations"
    if log.drop(columns=[c for c in log.columns if log[c].isna().all()]).isna().all(axis=1).any():
        return "empty row"
    return ""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tries", type=int, default=20)
    parser.add_argument("--work", type=Path, default=None)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="stop_stress_"))
    work.mkdir(parents=True, exist_ok=True)
    suite = work / "smoke_stress.yaml"
    suite.write_text(SUITE)
    rng = np.random.default_rng(args.seed)

    started = time.time()
    code, last = _finish(_start(suite, work / "reference"))
    length = time.time() - started
    if code != 0:
        print(f"reference run failed ({code}): {last}")
        return 1
    print(f"reference run: {length:.1f} s")

    failures, results = 0, {}
    for name in ("SIGTERM", "SIGINT", "SIGKILL"):
        sig = getattr(signal, name)
        ok = 0
        for k in range(args.tries):
            out = work / f"{name.lower()}-{k:02d}"
            delay = float(rng.uniform(0.5, length))
            proc = _start(suite, out)
            time.sleep(delay)
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                pass
            code, last = _finish(proc)
            problem = ""
            if name != "SIGKILL":
                if code != 0:
                    problem = f"exit {code}: {last}"
                elif not (out / "policy.pt").exists() or not (out / "summary.json").exists():
                    problem = "no export or summary"
                else:
                    json.loads((out / "summary.json").read_text())
            else:
                resumed = list((out / "checkpoints").glob("model_*.pt")) if (out / "checkpoints").exists() else []
                again = _start(suite, out, "--resume" if resumed else "--force")
                code, last = _finish(again)
                if code != 0:
                    problem = f"{'--resume' if resumed else '--force'} exit {code}: {last}"
                else:
                    problem = _log_complete(out)
            ok += not problem
            print(f"{name} try {k + 1:2d} at {delay:5.1f} s: {problem or 'ok'}", flush=True)
        results[name] = ok
        failures += args.tries - ok
    print("; ".join(f"{name}: {ok}/{args.tries} ok" for name, ok in results.items())
          + f" ({time.time() - started:.0f} s, run length {length:.1f} s)")
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
