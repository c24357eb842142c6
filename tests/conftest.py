from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")

pytest_plugins = ["pytester"]  # tests/test_bench_summary.py runs a small benchmark session

ROOT = Path(__file__).resolve().parents[1]


def start_bench_run(suite: Path, out: Path):
    """``python -m bench run suite --out out`` in a session (process group) of its own, its stdout and
    stderr one text stream: for the tests that signal a run's group as Ctrl-C or SIGTERM would."""
    import subprocess
    import sys

    return subprocess.Popen([sys.executable, "-m", "bench", "run", str(suite), "--out", str(out)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)


def wait_until_groups_end(groups: list[int], timeout_s: float = 60.0) -> list[int]:
    """Poll the process groups ``groups`` until none has a process left or ``timeout_s`` passes; returns
    those still alive (empty: every process of a stopped run has ended, the resource tracker last)."""
    import os
    import time

    alive, deadline = list(groups), time.time() + timeout_s
    while alive and time.time() < deadline:
        try:
            os.killpg(alive[0], 0)
            time.sleep(0.2)
        except ProcessLookupError:
            alive.pop(0)
    return alive


def signal_at_startup(proc, signum, line_start: str = "pybullet build time") -> str:
    """Send ``signum`` to the group of ``proc`` (:func:`start_bench_run`) once it prints a line that
    starts with ``line_start`` (by default once its packages are loaded: pybullet's build line), then
    wait for it; returns its whole output."""
    import os

    seen = []
    for line in proc.stdout:
        seen.append(line)
        if line.startswith(line_start):
            break
    os.killpg(proc.pid, signum)
    return "".join(seen) + proc.communicate(timeout=240)[0]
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


JACO_ONE_SPHERE_PER_LINK = (
    ("j2s6s200_link_1", (0.0, -0.002, -0.0605), 0.055),
    ("j2s6s200_link_2", (0.0, -0.2065, -0.01), 0.05),
    ("j2s6s200_link_3", (0.0, 0.081, -0.0086), 0.045),
    ("j2s6s200_link_4", (0.0, 0.0028848942, -0.0541932613), 0.04),
    ("j2s6s200_link_5", (0.0, 0.0497208855, -0.0028562765), 0.04),
    ("j2s6s200_link_6", (0.0, 0.0, -0.06), 0.05),
)
"""The Jaco's link spheres before they covered the meshes (one per link at its centre of mass): the
robot of the environment reference traces in tests/data, made before the change."""


def jaco_one_sphere_per_link():
    """The Jaco with :data:`JACO_ONE_SPHERE_PER_LINK` (the reference traces' robot)."""
    from dataclasses import replace

    from jailer.robots import LinkSphere, get_robot

    return replace(get_robot("jaco"), link_spheres=tuple(LinkSphere(*s) for s in JACO_ONE_SPHERE_PER_LINK))
