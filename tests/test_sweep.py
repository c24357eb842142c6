"""``bench sweep`` on a local Ray instance: manifest, seed-level table, resume, a failing run."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT

from bench.sweep import seeded_text
from bench.tables import seed_statistics, t_quantile

SMOKE = ROOT / "suites" / "smoke.yaml"


def test_seeded_text_replaces_only_the_top_level_seed():
    text = SMOKE.read_text()
    changed = seeded_text(text, 5)
    assert "seed: 5" in changed and changed.count("\nseed:") == 1
    assert "seed: 3" in changed  # the evaluation's own seed is untouched
    assert seeded_text("name: x\n", 2).endswith("seed: 2\n")


def test_seed_statistics_mean_std_and_t_interval():
    per_seed = pd.DataFrame({"suite": ["a"] * 3, "seed": [0, 1, 2], "x": [1.0, 2.0, 3.0]})
    stats = seed_statistics(per_seed, ("x",), ["suite"]).set_index("row")["x"]
    assert stats["mean"] == pytest.approx(2.0) and stats["std"] == pytest.approx(1.0)
    assert stats["ci95_high"] - stats["mean"] == pytest.approx(4.302653 / np.sqrt(3))


# Two-sided 95 % Student t quantiles (t_{0.975, dof}) from published tables, e.g. NIST/SEMATECH
# e-Handbook 1.4.7.2.
T_975 = {1: 12.706, 2: 4.303, 3: 3.182, 5: 2.571, 11: 2.201, 13: 2.160, 17: 2.110, 25: 2.060, 31: 2.040,
         40: 2.021, 60: 2.000, 100: 1.984}


@pytest.mark.parametrize("dof", sorted(T_975))
def test_t_quantile_matches_the_table_for_any_dof(dof):
    """Between the old table's entries and beyond 30 the quantile was the next larger entry or 1.96."""
    assert t_quantile(dof) == pytest.approx(T_975[dof], abs=6e-4)


def test_seed_interval_of_twelve_seeds_uses_t_of_eleven_dof():
    per_seed = pd.DataFrame({"suite": ["a"] * 12, "seed": range(12), "x": np.arange(12.0)})
    stats = seed_statistics(per_seed, ("x",), ["suite"]).set_index("row")["x"]
    assert stats["ci95_high"] - stats["mean"] == pytest.approx(2.200985 * stats["std"] / np.sqrt(12))
    with pytest.raises(ValueError, match="at least one degree of freedom"):
        t_quantile(0)


@pytest.fixture(scope="module")
def sweep_folder(tmp_path_factory):
    pytest.importorskip("ray")
    from bench.cli import main

    folder = tmp_path_factory.mktemp("sweep")
    broken = folder / "smoke_broken.yaml"
    broken.write_text(SMOKE.read_text().replace("name: smoke\n", "name: smoke_broken\n").replace(
        "  progress_interval: 2\n", "  progress_interval: 2\n  init_from: no/such/checkpoint.pt\n"))
    code = main(["sweep", str(SMOKE), str(broken), "--seeds", "2", "--out", str(folder / "out"), "--trials", "2"])
    return folder, code


def _manifest(folder) -> dict:
    return {t["key"]: t for t in json.loads((folder / "out" / "manifest.json").read_text())["tasks"]}


def test_sweep_runs_every_seed_and_writes_the_seed_table(sweep_folder):
    folder, code = sweep_folder
    assert code == 1  # the broken suite failed
    tasks = _manifest(folder)
    good = [t for t in tasks.values() if t["suite"] == "smoke"]
    assert len(good) == 4 and all(t["status"] == "done" and t["completions"] == 1 for t in good)
    for seed in (0, 1):
        summary = json.loads((folder / "out" / "runs" / f"smoke-s{seed}" / "summary.json").read_text())
        assert summary["seed"] == seed
    table = pd.read_csv(folder / "out" / "table1_seeds.csv")
    assert table["row"].tolist() == ["seed 0", "seed 1", "mean", "std", "ci95_low", "ci95_high"]
    per_seed = table.set_index("row")["avg_error_cm"]
    assert per_seed["mean"] == pytest.approx((per_seed["seed 0"] + per_seed["seed 1"]) / 2)


def test_a_failing_run_is_reported_and_its_evaluation_skipped(sweep_folder):
    folder, _ = sweep_folder
    broken = [t for t in _manifest(folder).values() if t["suite"] == "smoke_broken"]
    train = [t for t in broken if t["kind"] == "train"]
    assert all(t["status"] == "failed" and "init_from" in t["error"] for t in train)
    assert all("init_from" in Path(t["log"]).read_text() for t in train)
    assert all(t["status"] == "failed" for t in broken if t["kind"] == "eval")


def test_restarted_sweep_skips_finished_runs(sweep_folder):
    from bench.cli import main

    folder, _ = sweep_folder
    before = _manifest(folder)
    shutil.rmtree(folder / "out" / "runs" / "smoke-s1" / "checkpoints")  # finished runs need no checkpoints
    assert main(["sweep", str(SMOKE), "--seeds", "3", "--out", str(folder / "out"), "--trials", "2"]) == 0
    after = _manifest(folder)
    for key, task in before.items():
        if task["suite"] == "smoke":
            assert after[key]["attempts"] == task["attempts"] and after[key]["completions"] == 1
    new = [t for t in after.values() if t["suite"] == "smoke" and t["seed"] == 2]
    assert len(new) == 2 and all(t["status"] == "done" and t["completions"] == 1 for t in new)


def test_tasks_never_ask_for_more_cpus_than_the_largest_node_has():
    """A 2-worker evaluation on 1-CPU nodes would stay pending for ever."""
    from bench.sweep import largest_node_cpus

    nodes = [{"Alive": True, "Resources": {"CPU": 1.0}},
             {"Alive": True, "Resources": {"CPU": 4.0, "GPU": 1.0}},
             {"Alive": False, "Resources": {"CPU": 64.0}}]
    assert largest_node_cpus(nodes) == 4
    assert largest_node_cpus([{"Alive": True, "Resources": {}}]) is None
    assert largest_node_cpus([]) is None
