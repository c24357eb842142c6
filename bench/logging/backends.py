"""Where a log's writer runs: :class:`ProcessBackend` (a writer process fed through a pipe, the
default) or :class:`ThreadBackend` (a thread of the caller); both hand encoded step records to a
:class:`~bench.logging.recorder.McapRecorder` (see :mod:`bench.logging.writer` for what each costs)."""

from __future__ import annotations

import fcntl
import os
import pickle
import queue
import struct
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from bench.logging.recorder import McapRecorder, WriterSpec
from jailer.processes import ignore_stop_signals, stop_signals_blocked

BATCH_WAIT_S = 0.02


class LogWriterError(RuntimeError):
    """The background writer failed (the message carries its traceback)."""


def _read_frame(stream: Any) -> bytes | None:
    """One length-prefixed frame from a binary stream; None at a clean or cut end."""
    header = stream.read(8)
    if len(header) < 8:
        return None
    (length,) = struct.unpack("<Q", header)
    data = stream.read(length)
    return data if len(data) == length else None


def _frame(data: bytes) -> bytes:
    return struct.pack("<Q", len(data)) + data


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _frames(fd: int) -> Iterator[bytes]:
    """Frames from ``fd`` until it closes, read in batches: after each read the process sleeps
    ``BATCH_WAIT_S`` so that the pipe collects several steps per wake-up (a wake-up per step
    costs the caller more than the writing itself on a loaded machine). A cut last frame is dropped."""
    buffer = bytearray()
    while True:
        data = os.read(fd, 1 << 22)
        if not data:
            return
        buffer += data
        start = 0
        while len(buffer) - start >= 8:
            (length,) = struct.unpack_from("<Q", buffer, start)
            if len(buffer) - start - 8 < length:
                break
            yield bytes(buffer[start + 8 : start + 8 + length])
            start += 8 + length
        del buffer[:start]
        time.sleep(BATCH_WAIT_S)


def writer_process_main() -> None:
    """Entry point of the writer process: a pickled spec, then step records, on stdin.

    It records until stdin closes (the logger was closed, or the caller died) and then writes the
    summary. An empty frame asks for a flush, answered by a "flushed" status. Status frames go to
    stdout. Ctrl-C and SIGTERM are ignored: the caller decides when to stop (a signal to the
    process group reaches this process too).
    """
    ignore_stop_signals()
    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer

    def status(kind: str, detail: str) -> None:
        try:
            stdout.write(_frame(pickle.dumps((kind, detail))))
            stdout.flush()
        except OSError:
            pass

    spec_data = _read_frame(stdin)
    if spec_data is None:
        return
    try:
        recorder = McapRecorder(pickle.loads(spec_data))
    except BaseException:  # noqa: BLE001 (kept and raised to the logger's caller)
        status("error", traceback.format_exc())
        return
    status("ready", "")
    try:
        for payload in _frames(stdin.fileno()):
            if payload:
                recorder.handle(payload)
            else:
                recorder.flush()
                status("flushed", str(recorder.messages))
        recorder.close()
    except BaseException:  # noqa: BLE001 (kept and raised to the logger's caller)
        recorder.abort()
        status("error", traceback.format_exc())
        return
    status("closed", str(recorder.messages))


class ProcessBackend:
    """Pipe → writer process (``python -c`` of this module); the pipe is the bounded queue.

    ``put`` writes the encoded step straight into the pipe: a copy into the kernel, no thread
    hand-off, and it blocks only when the pipe (sized to ``queue_size`` steps at the first step)
    is full. A plain subprocess rather than multiprocessing: it never re-imports the caller's main
    module and can be started from daemonic processes too.
    """

    def __init__(self, spec: WriterSpec, queue_size: int) -> None:
        root = str(Path(__file__).resolve().parents[2])
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([root] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
        with stop_signals_blocked():
            self._process = subprocess.Popen(
                [
                    sys.executable,
                    "-c",
                    "from bench.logging.backends import writer_process_main; writer_process_main()",
                ],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                bufsize=0,
                env=env,
                close_fds=True,
            )
        self._stdin = self._process.stdin.fileno()
        self._queue_size = queue_size
        self._sized = False
        self.pipe_size = 0
        self.error: str | None = None
        self._path = spec.path
        _write_all(self._stdin, _frame(pickle.dumps(spec)))
        kind, detail = self._receive_status()
        if kind != "ready":
            self._process.stdin.close()
            self._process.wait(10)
            raise LogWriterError(f"{spec.path}: the MCAP writer process did not start:\n{detail}")

    def _receive_status(self) -> tuple[str, str]:
        data = _read_frame(self._process.stdout)
        if data is None:
            return "error", f"the writer process ended (exit code {self._process.poll()})"
        return pickle.loads(data)

    def _size_pipe(self, payload_size: int) -> None:
        """Make the pipe hold ``queue_size`` steps (as far as the kernel allows)."""
        self._sized = True
        wanted = max(1 << 16, self._queue_size * (payload_size + 8))
        setsize = getattr(fcntl, "F_SETPIPE_SZ", 1031)
        try:
            limit = int(Path("/proc/sys/fs/pipe-max-size").read_text())
        except (OSError, ValueError):
            limit = 1 << 20
        for size in (wanted, min(wanted, limit)):
            try:
                self.pipe_size = fcntl.fcntl(self._stdin, setsize, size)
                return
            except OSError:
                continue

    def check(self) -> None:
        if self.error is None and self._process.poll() is not None:
            self.error = (
                f"{self._path}: the MCAP writer process ended early (exit code {self._process.returncode})"
            )
        if self.error is not None:
            raise LogWriterError(self.error)

    def put(self, payload: np.ndarray) -> None:
        if not self._sized:
            self._size_pipe(len(payload))
        try:
            header = struct.pack("<Q", len(payload))
            written = os.writev(self._stdin, [header, payload])
            if written < len(header) + len(payload):
                _write_all(self._stdin, (header + payload)[written:])
        except OSError as exc:
            self.error = (
                f"{self._path}: the MCAP writer process is gone ({exc}, exit code {self._process.poll()})"
            )
            raise LogWriterError(self.error) from exc

    def flush(self) -> None:
        """Ask the writer to flush and wait until it has."""
        self.check()
        try:
            _write_all(self._stdin, _frame(b""))
        except OSError as exc:
            self.error = f"{self._path}: the MCAP writer process is gone ({exc})"
            raise LogWriterError(self.error) from exc
        kind, detail = self._receive_status()
        if kind != "flushed":
            self.error = f"{self._path}: {detail}"
            raise LogWriterError(self.error)

    def close(self) -> None:
        try:
            self._process.stdin.close()
        except OSError:
            pass
        kind, detail = self._receive_status()
        self._process.stdout.close()
        self._process.wait()
        if kind != "closed":
            raise LogWriterError(self.error or f"{self._path}: {detail}")


class ThreadBackend:
    """Bounded queue → writer thread in the caller's process."""

    def __init__(self, spec: WriterSpec, queue_size: int) -> None:
        self._recorder = McapRecorder(spec)
        self._queue: queue.Queue[bytes | None] = queue.Queue(maxsize=queue_size)
        self.error: str | None = None
        self._thread = threading.Thread(target=self._run, name="jailer-bench-mcap-writer", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            payload = self._queue.get()
            if payload is None:
                break
            if isinstance(payload, threading.Event):
                if self.error is None:
                    self._recorder.flush()
                payload.set()
                continue
            if self.error is None:
                try:
                    self._recorder.handle(payload)
                except BaseException:  # noqa: BLE001 (kept and raised to the logger's caller)
                    self.error = traceback.format_exc()
                    self._recorder.abort()
        if self.error is None:
            try:
                self._recorder.close()
            except BaseException:  # noqa: BLE001 (kept and raised to the logger's caller)
                self.error = traceback.format_exc()

    def check(self) -> None:
        if self.error is not None:
            raise LogWriterError(self.error)

    def put(self, payload: np.ndarray) -> None:
        self._queue.put(payload.tobytes())

    def flush(self) -> None:
        done = threading.Event()
        self._queue.put(done)
        done.wait()
        self.check()

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join()
        self.check()


def close_backend(backend: ProcessBackend | ThreadBackend) -> None:
    try:
        backend.close()
    except LogWriterError:
        pass
