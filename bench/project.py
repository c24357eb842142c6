"""The project a command works on: its suites and committed policies, and the folder of its tables."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Project:
    """The tables are about the project's files (``suites/``, ``results/``): relative names such as
    a row's suite file resolve under ``root``; the tables, per-trial CSVs and regression figures
    live under ``results``. Built when a command runs (:meth:`here`), never at import."""

    root: Path
    results: Path

    @classmethod
    def at(cls, root: str | Path, results: str | Path | None = None) -> Project:
        """The project rooted at ``root``, its tables in ``results`` (default ``root/results``)."""
        root = Path(root)
        return cls(root, Path(results) if results is not None else root / "results")

    @classmethod
    def here(cls) -> Project:
        """The project of the folder the command runs in, also when the package is installed
        rather than editable."""
        return cls.at(Path.cwd())

    def path(self, relative: str | Path) -> Path:
        """A project file named relative to the root (an absolute path stays as it is)."""
        return self.root / relative

    @property
    def eval_dir(self) -> Path:
        """Per-trial CSVs of the tables' rows."""
        return self.results / "eval"

    @property
    def regression_file(self) -> Path:
        """Table I's fixed-seed figures that CI checks."""
        return self.results / "regression" / "table1.json"

    @property
    def regression2_file(self) -> Path:
        """Table II's fixed-seed figures that CI checks."""
        return self.results / "regression" / "table2.json"

    @property
    def regression_robots_file(self) -> Path:
        """The robots table's fixed-seed figures that CI checks."""
        return self.results / "regression" / "table_robots.json"
