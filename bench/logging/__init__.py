"""Dataset logging: step records of every robot to MCAP (:mod:`.writer`) and back (:mod:`.reader`).

:mod:`.records` is the wire format of a step (schema, encoder, decoder, the stacked log),
:mod:`.writer` the logger a caller holds, :mod:`.backends` where its writer runs (a process or a
thread), :mod:`.recorder` what that writer does (the MCAP channels), :mod:`.derived` the fields a
reader computes, :mod:`.reader` reading, inspecting and exporting files.

This package is the only code that writes MCAP files. The reader (and pandas) is imported on
first use, so that the writer process starts quickly.
"""

from __future__ import annotations

from typing import Any

from bench.logging.records import StepLog, StepRecord
from bench.logging.writer import LogWriterError, RolloutLogger

_READER_NAMES = (
    "LogFileError",
    "export_log",
    "export_parquet",
    "inspect",
    "read_records",
    "read_steps",
    "scan",
    "to_dataframe",
)

__all__ = ["LogWriterError", "RolloutLogger", "StepLog", "StepRecord", *_READER_NAMES]  # noqa: PLE0604 (names loaded lazily)


def __getattr__(name: str) -> Any:
    if name in _READER_NAMES:
        from bench.logging import reader

        return getattr(reader, name)
    raise AttributeError(f"module 'bench.logging' has no attribute {name!r}")
