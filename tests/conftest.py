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


TRAINING_FIXTURES = {"smoke_run", "obstacle_run", "sweep_folder", "overlap_run"}
"""Module fixtures that train a run: every test using one is marked ``slow``."""


def pytest_collection_modifyitems(config, items):
    """``-m "not slow"`` leaves out every test that trains, also those that only read a trained
    fixture's run (they would train it)."""
    for item in items:
        if TRAINING_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
