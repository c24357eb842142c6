"""CI regression of Tables I and II and of the robots table: fixed-seed trials of the committed
policies and baselines against the committed figures in results/regression/table1.json,
table2.json and table_robots.json.

Rewrite the committed figures on purpose with ``python -m bench tables --update-regression``.
"""

from __future__ import annotations

import copy
import json
import math

import pytest
from conftest import ROOT

from bench.project import Project
from bench.tables import (
    REGRESSION2_CONTROLLERS,
    REGRESSION_CONTROLLERS,
    ROBOT_ROWS,
    regression2_figures,
    regression_drift,
    regression_figures,
    robot_regression_figures,
)

PROJECT = Project.at(ROOT)
COMMITTED_ROBOT_ROWS = tuple(f"{r.label} / {r.setting}" for r in ROBOT_ROWS if PROJECT.path(r.policy_file).exists())
TABLES = {
    "table1": (PROJECT.regression_file, lambda c: regression_figures(PROJECT, c["trials"]), REGRESSION_CONTROLLERS,
               100),
    "table2": (PROJECT.regression2_file, lambda c: regression2_figures(PROJECT, c["trials"]),
               REGRESSION2_CONTROLLERS, 50),
    "robots": (PROJECT.regression_robots_file,
               lambda c: robot_regression_figures(PROJECT, c["robots"], c["goals_per_robot"]), COMMITTED_ROBOT_ROWS,
               16),
}


@pytest.fixture(scope="module", params=sorted(TABLES))
def table(request) -> tuple[dict, dict, tuple, int]:
    path, measure, controllers, min_trials = TABLES[request.param]
    committed = json.loads(path.read_text())
    return committed, measure(committed), controllers, min_trials


def test_committed_figures_cover_the_regression_controllers(table):
    committed, _, controllers, min_trials = table
    if "robots" in committed:
        assert set(committed["figures"]) == set(controllers)
        assert committed["robots"] * committed["goals_per_robot"] >= min_trials
        return
    assert {key.split("/")[0] for key in committed["figures"]} == set(controllers)
    assert committed["trials"] >= min_trials


def test_figures_have_not_drifted(table):
    committed, measured, _, _ = table
    assert regression_drift(committed, measured) == []


def test_a_figure_changed_beyond_its_tolerance_is_caught(table):
    committed, measured, _, _ = table
    key0 = min(committed["figures"])
    for key, tolerance in committed["tolerances"].items():
        value = measured["figures"][key0][key]
        if math.isnan(value):  # NaN (no contact event in these trials): nothing to perturb
            continue
        changed = copy.deepcopy(committed)
        changed["figures"][key0][key] = value + 2 * tolerance
        problems = regression_drift(changed, measured)
        assert len(problems) == 1 and problems[0].startswith(f"{key0}.{key}:")
        nudged = copy.deepcopy(committed)
        nudged["figures"][key0][key] = value + 0.5 * tolerance
        assert regression_drift(nudged, measured) == []


def test_a_contact_mean_without_events_is_not_compared_but_the_collision_free_rate_is():
    from bench.tables import regression_drift

    committed = {"tolerances": {"collision_free": 0.06, "force_ratio_mean": 1.0},
                 "figures": {"policy_obstacles/1": {"collision_free": 1.0, "force_ratio_mean": float("nan")}}}
    one_contact = {"figures": {"policy_obstacles/1": {"collision_free": 0.98, "force_ratio_mean": 3.5}}}
    assert regression_drift(committed, one_contact) == []
    many = {"figures": {"policy_obstacles/1": {"collision_free": 0.9, "force_ratio_mean": 3.5}}}
    assert [p.split(":")[0] for p in regression_drift(committed, many)] == ["policy_obstacles/1.collision_free"]
    assert len(regression_drift(committed, {"figures": {}})) == 1
