"""Writing files so that a reader never sees half of one: atomic writers and strict JSON.

Every writer puts its bytes in a temporary file in the target's folder and renames it over the
target (``os.replace``, atomic on POSIX within one file system) only once the writing succeeded.
A crash, a kill or an exception leaves either the old file or the new one, never a truncated
one; on an exception the temporary file is removed.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

TMP_PREFIX = ".tmp-"
_UMASK = os.umask(0o022)
os.umask(_UMASK)


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` to write to; on success it is fsynced and renamed to
    ``path``, on an exception removed. The temporary name keeps ``path``'s suffix (writers such as
    matplotlib, pandas or PIL pick the format from it). Creates the parent folder; the new file
    gets the permissions a plain ``open`` would give it (0666 less the umask)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f"{TMP_PREFIX}{path.stem}-", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_UMASK)
        with open(tmp, "rb+") as stream:
            os.fsync(stream.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path``."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically; returns ``path``."""
    return atomic_write_bytes(path, text.encode(encoding))


def write_csv(frame, path: str | Path, **kwargs: Any) -> Path:
    """``frame.to_csv(path, index=False, **kwargs)`` written atomically; returns ``path``."""
    kwargs.setdefault("index", False)
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, **kwargs)
    return Path(path)


def strict_json_value(value: Any) -> Any:
    """``value`` with every non-finite float (NaN, ±inf) replaced by None, recursively through
    dicts, lists and tuples; numpy scalars and arrays become Python numbers and lists."""
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        value = value.tolist()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict_json_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json_value(v) for v in value]
    return value


def dumps_json(data: Any, indent: int | None = 2) -> str:
    """Strict JSON text of ``data`` (RFC 8259: no NaN or Infinity; those become null)."""
    return json.dumps(strict_json_value(data), indent=indent, allow_nan=False)


def write_json(path: str | Path, data: Any, indent: int | None = 2) -> Path:
    """Write ``data`` to ``path`` atomically as strict JSON (NaN and ±inf as null), ending in a newline."""
    return atomic_write_text(path, dumps_json(data, indent) + "\n")


def unwritable_reason(folder: str | Path) -> str | None:
    """Why files could not be created in ``folder`` (which need not exist yet), or None if they can:
    it, or its nearest existing ancestor, is a file or not writable. Nothing is left behind."""
    folder = Path(folder)
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        return f"{probe} is a file, not a folder" if probe.exists() else f"{probe} does not exist"
    if not os.access(probe, os.W_OK | os.X_OK):
        return f"{probe} is not writable"
    try:  # the permission bits do not tell for root, read-only mounts or /proc: try it
        with tempfile.TemporaryFile(prefix=TMP_PREFIX, dir=probe):
            pass
    except OSError as exc:
        return f"{probe} is not writable: {exc.strerror}"
    return None
