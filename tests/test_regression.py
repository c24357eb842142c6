"""CI regression of Table I: fixed-seed trials of the committed policy and both OSC baselines
against the committed figures in results/regression/table1.json.

Rewrite the committed figures on purpose with ``python -m bench tables --update-regression``.
"""

from __future__ import annotations

import copy
import json

import pytest

from bench.tables import REGRESSION_CONTROLLERS, REGRESSION_FILE, regression_drift, regression_figures


@pytest.fixture(scope="module")
def committed() -> dict:
    return json.loads(REGRESSION_FILE.read_text())


@pytest.fixture(scope="module")
def measured(committed) -> dict:
    return regression_figures(committed["trials"])


def test_committed_figures_cover_the_regression_controllers(committed):
    assert set(committed["figures"]) == set(REGRESSION_CONTROLLERS)
    assert committed["trials"] >= 100


def test_table1_figures_have_not_drifted(committed, measured):
    assert regression_drift(committed, measured) == []


def test_a_figure_changed_beyond_its_tolerance_is_caught(committed, measured):
    for key, tolerance in committed["tolerances"].items():
        changed = copy.deepcopy(committed)
        changed["figures"]["osc_a"][key] = measured["figures"]["osc_a"][key] + 2 * tolerance
        problems = regression_drift(changed, measured)
        assert len(problems) == 1 and problems[0].startswith(f"osc_a.{key}:")
        nudged = copy.deepcopy(committed)
        nudged["figures"]["osc_a"][key] = measured["figures"]["osc_a"][key] + 0.5 * tolerance
        assert regression_drift(nudged, measured) == []
