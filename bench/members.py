"""``training.distill.concurrent_members``: an ensemble's students distilled several at a time, each
in a process of its own (:func:`train_members`).

A student's distillation is mostly serial: its process labels, infers and keeps the books for every
step while its simulation worker waits (about 72 % of a step; the worker is busy a fifth of the
time), so one student at a time leaves the second core mostly idle. Each member process runs exactly
what the one-at-a-time path runs (:func:`bench.pipeline.run_suite` with the member's suite: its
simulation workers, its fit threads), so the members, and the ensemble, are the same to the bit
whichever way they were trained; only the wall time differs. Members of one core each
(``env.workers`` 1, ``fit_threads`` 1) run side by side; members with a simulation worker or fit threads
of their own wait on each other (the worker polls its pipe for milliseconds after every reply, the
OpenMP threads spin), measured slower than one at a time on two cores (README).

Stops: a member process moves to a process group of its own, so a Ctrl-C or a SIGTERM to the run's
group reaches the ensemble process only, whose handler sets a flag; its loop then passes one SIGINT
to each member process per stop it received (the first ends the member after its current step,
which still checkpoints and exports; a second aborts it, as a second Ctrl-C does a lone run), and
starts no further members. A member that fails stops the others the same way."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
from dataclasses import dataclass
from multiprocessing.connection import wait
from pathlib import Path

from bench.suite import Suite
from jailer.processes import STOP_SIGNALS, stop_signals_blocked, stop_signals_recorded

POLL_S = 0.5
"""Seconds between the ensemble process's looks at its stop flag while members run."""


@dataclass(frozen=True)
class MemberJob:
    """One student to train: its index in the ensemble, its suite (:meth:`bench.suite.Suite.member_suites`),
    run folder, and whether it continues a stopped run there."""

    index: int
    suite: Suite
    folder: Path
    resume: bool


@dataclass
class _Running:
    job: MemberJob
    process: multiprocessing.process.BaseProcess
    stops_passed: int = 0


class MemberFailed(RuntimeError):
    """A member process ended with a non-zero exit code (its traceback is on stderr above)."""


def _member_main(job: MemberJob, suite_text: str, prefix: str, held_signals: list[int]) -> None:
    """A member process, started with SIGINT and SIGTERM blocked: leave the run's process group (its
    stops come from the ensemble process), then hold the stop signals in a list, as ``python -m bench``
    does, until :func:`bench.pipeline.run_suite` installs its handlers and takes the list: a SIGINT
    passed on while this process still imports its packages stops the member at its first chance
    instead of being lost."""
    os.setpgrp()
    held = list(held_signals)

    def hold(signum, frame) -> None:
        held.append(signum)

    for signum in STOP_SIGNALS:
        signal.signal(signum, hold)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    from bench.pipeline import run_suite

    def echo(line: str) -> None:
        print(prefix + line, flush=True)

    run_suite(job.suite, suite_text, job.folder, resume=job.resume, echo=echo, tables=False, held_signals=held)


def train_members(jobs: list[MemberJob], suite_text: str, at_once: int, total: int, echo=print,
                  held_signals: list[int] | None = None) -> dict[int, dict]:
    """Train ``jobs`` in member processes, at most ``at_once`` at a time, in their order; returns each
    started member's summary (``summary.json`` of its folder) by index. After a stop no further member
    starts (those that ran stopped early, as their summaries say); ``held_signals`` (signals that came
    while the run started) go to the first member, which then stops before training, as on the
    one-at-a-time path. Raises :class:`MemberFailed` after stopping the others if a member fails."""
    context = multiprocessing.get_context("spawn")
    pending = list(jobs)
    running: dict[int, _Running] = {}
    started: list[MemberJob] = []
    failed: list[tuple[int, int]] = []

    with stop_signals_recorded(held_signals) as stops:
        try:
            while running or (pending and (not started or not stops) and not failed):
                while pending and len(running) < at_once and (not started or not stops) and not failed:
                    held = [] if started else list(stops)       # the first member takes the held signals
                    job = pending.pop(0)
                    started.append(job)
                    with stop_signals_blocked():
                        process = context.Process(target=_member_main, name=f"member-{job.index}",
                                                  args=(job, suite_text, f"[member {job.index + 1}] ", held))
                        process.start()
                    echo(f"ensemble member {job.index + 1}/{total} into {job.folder} (process {process.pid}, a group "
                         f"of its own, {at_once} at a time)")
                    running[process.sentinel] = _Running(job, process, stops_passed=len(held))
                for sentinel in wait(list(running), timeout=POLL_S):
                    ended = running.pop(sentinel)
                    ended.process.join()
                    if ended.process.exitcode != 0:
                        failed.append((ended.job.index, ended.process.exitcode))
                wanted = min(len(stops) + (1 if failed else 0), 2)     # a second stop aborts
                for member in running.values():
                    while member.stops_passed < wanted:
                        os.kill(member.process.pid, signal.SIGINT)
                        member.stops_passed += 1
        finally:
            for member in running.values():     # only on an error of this loop itself
                member.process.terminate()
                member.process.join()
    if failed and len(stops) >= 2:
        raise KeyboardInterrupt     # aborted by a second Ctrl-C, as a lone run
    if failed:
        index, code = failed[0]
        raise MemberFailed(f"ensemble member {index + 1}/{total} failed (exit code {code}); the others were stopped "
                           "and keep their checkpoints for `python -m bench run --resume`")
    return {job.index: json.loads((job.folder / "summary.json").read_text()) for job in started}
