"""Where a result comes from: the installed versions of the packages that shape a run and the
project's git commit (written into every log and table)."""

from __future__ import annotations

import subprocess
import sys
from importlib import metadata as importlib_metadata
from pathlib import Path

VERSIONED_PACKAGES = ("torch", "rsl-rl-lib", "pybullet", "mcap", "numpy", "foxglove-sdk", "jailer-bench")


def package_versions() -> dict[str, str]:
    """Installed versions of the packages that shape a run (``missing`` when not installed)."""
    versions = {"python": sys.version.split()[0]}
    for name in VERSIONED_PACKAGES:
        try:
            versions[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            versions[name] = "missing"
    return versions


def git_commit(folder: Path | None = None) -> str:
    """``git rev-parse HEAD`` of the project checkout, or ``unknown``."""
    folder = folder or Path(__file__).resolve().parents[1]
    if not (folder / "pyproject.toml").is_file():
        return "unknown"
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=folder, capture_output=True, text=True, timeout=10, check=False
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else "unknown"
