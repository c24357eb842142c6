from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")

pytest_plugins = ["pytester"]  # tests/test_bench_summary.py runs a small benchmark session

ROOT = Path(__file__).resolve().parents[1]
SUITES = sorted((ROOT / "suites").glob("*.yaml"))


@pytest.fixture(scope="session")
def jaco():
    from jailer.robots import get_robot

    return get_robot("jaco")
