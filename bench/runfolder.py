"""Run folders: one run at a time in a folder, and no finished or interrupted run silently replaced.

:func:`run_folder_lock` holds an exclusive ``flock`` on ``<folder>/.lock`` for as long as a run owns
the folder; a second run on the same folder (any process on this machine, or on a file system
with working ``flock``) is refused at once with one line naming the holder. The kernel drops the
lock when the holding process ends, however it ends, so a killed run never leaves a stale lock.
The ``.lock`` file itself stays (removing it would let two runs lock two different files).

:func:`claim_run_folder` is what ``bench run`` and ``bench finetune`` use: it checks that the folder
can be written, that ``--resume`` has a checkpoint to resume from, takes the lock, and then refuses
a folder that already holds a run's outputs unless ``--resume`` (continue it) or ``--force``
(remove that run's outputs, see :data:`RUN_OUTPUTS`, and start afresh; other files are left).
"""

from __future__ import annotations

import fcntl
import os
import shutil
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from bench.io import unwritable_reason
from bench.suite import SuiteError

LOCK_NAME = ".lock"
RUN_OUTPUTS = (
    "suite.yaml", "checkpoints", "best.pt", "train_log.csv", "curriculum_eval.csv", "curriculum.png",
    "policy.pt", "policy.onnx", "policy.onnx.data", "policy.json", "policy_before.pt", "summary.json",
    "table2.csv", "table2.md", "eval", "logs", "finetune.json", "finetune_before.csv", "finetune_after.csv",
    "distill.csv", "members",
)
"""What ``bench run`` and ``bench finetune`` write into a run folder (and ``--force`` removes)."""


class RunFolderBusy(SuiteError):
    """Another run holds the run folder's lock."""


@contextmanager
def run_folder_lock(folder: str | Path) -> Iterator[Path]:
    """Hold the run folder's lock (creating the folder) for the body of the ``with``; raises
    :class:`RunFolderBusy` at once if another run holds it. The lock file names the holder."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "a process that did not say which"
        os.close(fd)
        raise RunFolderBusy(f"{folder}: another run is using this run folder ({holder}); wait for it to end "
                            "or choose another --out") from None
    try:
        os.ftruncate(fd, 0)
        since = time.strftime("%Y-%m-%d %H:%M:%S")
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()} since {since}\n".encode(), 0)
        yield folder
    finally:
        os.ftruncate(fd, 0)
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def existing_run_outputs(folder: str | Path) -> list[str]:
    """The entries of :data:`RUN_OUTPUTS` present in ``folder``."""
    folder = Path(folder)
    return [name for name in RUN_OUTPUTS if (folder / name).exists()]


def clear_run_outputs(folder: str | Path) -> list[str]:
    """Remove a previous run's outputs (:data:`RUN_OUTPUTS`) from ``folder``; returns what was removed."""
    folder = Path(folder)
    removed = existing_run_outputs(folder)
    for name in removed:
        target = folder / name
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        else:
            target.unlink()
    return removed


def check_writable(folder: str | Path, what: str) -> None:
    """Raise a one-line :class:`SuiteError` if files cannot be created in ``folder``; ``what`` names
    the option or field it came from (``--out``, ``output``)."""
    reason = unwritable_reason(folder)
    if reason is not None:
        raise SuiteError(f"{what} {folder}: cannot write there ({reason})")


@contextmanager
def claim_run_folder(folder: str | Path, *, resume: bool = False, force: bool = False, what: str = "--out",
                     echo=print) -> Iterator[Path]:
    """Check, lock and (with ``force``) clear a run folder, then hold its lock for the ``with`` body.

    Refuses (:class:`SuiteError`, one line) before creating anything when the folder cannot be
    written or ``resume`` finds no checkpoint (``last.pt`` or ``model_I.pt``); after taking the lock, refuses a folder
    that already holds a run's outputs unless ``resume`` or ``force``.
    """
    folder = Path(folder)
    check_writable(folder, what)
    checkpoints = folder / "checkpoints"
    # An ensemble's students (training.distill.members) checkpoint in members/<i>/checkpoints.
    if resume and not any(folder.glob("checkpoints/*.pt")) and not any(folder.glob("members/*/checkpoints/*.pt")):
        raise SuiteError(f"{folder}: --resume needs a checkpoint in {checkpoints} (last.pt or model_I.pt), "
                         "none found")
    with run_folder_lock(folder):
        if not resume:
            existing = existing_run_outputs(folder)
            if existing and not force:
                shown = ", ".join(existing[:4]) + (", …" if len(existing) > 4 else "")
                raise SuiteError(f"{folder}: already holds a run ({shown}); --resume continues it, --force "
                                 "replaces it, or choose another --out")
            if existing:
                clear_run_outputs(folder)
                echo(f"--force: removed the previous run's {', '.join(existing)} from {folder}")
        yield folder
