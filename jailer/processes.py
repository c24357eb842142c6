"""SIGINT and SIGTERM around child processes. A Ctrl-C or a SIGTERM to the process group reaches
every process of a run at once; only the parent acts on it (it stops the run, then its children).
A child started by ``spawn`` or as a subprocess imports its packages for seconds before its own
code can ignore the signals, so the parent starts children with both signals blocked: the child
inherits the blocked mask across fork and exec and unblocks them only once it has set them aside
(:func:`ignore_stop_signals`, :func:`leave_stop_signals_to_parent`)."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
from collections.abc import Iterator
from multiprocessing import resource_tracker
from multiprocessing.pool import Pool
from multiprocessing.synchronize import Event as EventType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def stop_signals_recorded(already: list[int] | None = None) -> Iterator[list[int]]:
    """SIGINT and SIGTERM only recorded while the block runs, in the list it gets (which starts with
    ``already``, signals held before the block), for a loop that looks at the list and stops its own
    work: an ensemble's members, its Table II. The previous handlers come back at the end."""
    stops: list[int] = []

    def record(signum, frame) -> None:
        stops.append(signum)

    previous = {s: signal.signal(s, record) for s in STOP_SIGNALS}
    stops[:0] = already or []       # after the handlers: a caller's holding list fills until then
    try:
        yield stops
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


@contextlib.contextmanager
def stop_signals_blocked() -> Iterator[None]:
    """Block SIGINT and SIGTERM in this thread while child processes start; a signal that arrives
    meanwhile is delivered to this process when the block ends, not lost. multiprocessing's
    resource tracker is started first: starting it unblocks both signals in the calling thread
    (``resource_tracker.ensure_running``), which let the first spawned child of a run start
    unblocked and die of a SIGTERM to the group."""
    resource_tracker.ensure_running()
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def ignore_stop_signals() -> None:
    """In a child that its parent stops (simulation workers, the log writer): ignore SIGINT and
    SIGTERM, then unblock them; a signal held while the child started is dropped."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


def leave_stop_signals_to_parent(pool_ended: EventType | None = None) -> None:
    """In a pool worker: move to a process group of its own (a signal to the run's group no longer
    reaches it), drop a signal held while it started, and restore the default actions, so that the
    pool can still end it with a SIGTERM of its own (ignoring that would hang the pool's exit).
    ``pool_ended`` is set by the parent before it ends the pool (:func:`stop_signal_pool`): the
    pool's SIGTERM to a worker still starting is dropped with the held ones, so a worker that finds
    it set ends itself."""
    os.setpgrp()
    ignore_stop_signals()
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if pool_ended is not None and pool_ended.is_set():
        signal.raise_signal(signal.SIGTERM)


@contextlib.contextmanager
def stop_signal_pool(processes: int) -> Iterator[Pool]:
    """A ``spawn`` pool of ``processes`` workers that leave SIGINT and SIGTERM to this process
    (:func:`leave_stop_signals_to_parent`), ended when the block exits, normally or by an exception
    (a stop): its workers are terminated and joined, those still starting too, with the stop signals
    held meanwhile: a second stop, which would cut the ending short and leave the workers running on
    as orphans, comes after it."""
    context = multiprocessing.get_context("spawn")
    ended = context.Event()
    with stop_signals_blocked():
        pool = context.Pool(processes, initializer=leave_stop_signals_to_parent, initargs=(ended,))
    try:
        yield pool
    finally:
        with stop_signals_blocked():    # a second stop (timeout signals the command, then its group) waits
            ended.set()     # before the SIGTERMs: a worker that drops its SIGTERM still sees the event
            pool.terminate()
            pool.join()
