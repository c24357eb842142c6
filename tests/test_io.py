"""Atomic writers and strict JSON (bench/io.py), and the writers that use them."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pandas as pd
import pytest

from bench.io import atomic_path, atomic_write_text, dumps_json, unwritable_reason, write_csv, write_json


def _strict(text: str):
    def refuse(name: str):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "table.csv"
    target.write_text("old, complete\n")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half of the new")
        raise RuntimeError("killed mid-write")
    assert target.read_text() == "old, complete\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.csv"]
    atomic_write_text(target, "new\n")
    assert target.read_text() == "new\n" and sorted(p.name for p in tmp_path.iterdir()) == ["table.csv"]


def test_the_temporary_file_sits_beside_the_target_with_its_suffix_and_usual_permissions(tmp_path):
    with atomic_path(tmp_path / "sub" / "picture.png") as tmp:
        assert tmp.parent == tmp_path / "sub" and tmp.suffix == ".png" and tmp.name.startswith(".tmp-")
        tmp.write_bytes(b"png")
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "sub" / "picture.png").stat().st_mode & 0o777 == 0o666 & ~mask


def test_write_csv_of_a_frame_that_fails_half_way_keeps_the_committed_table(tmp_path, monkeypatch):
    target = tmp_path / "table1.csv"
    committed = pd.DataFrame({"controller": ["policy", "osc_a"], "trials": [1000, 1000]})
    write_csv(committed, target)

    monkeypatch.setattr(pd.DataFrame, "to_csv", _broken_to_csv)
    with pytest.raises(OSError):
        write_csv(committed.head(1), target)
    monkeypatch.undo()
    pd.testing.assert_frame_equal(pd.read_csv(target), committed)


def _broken_to_csv(self, path, **kwargs):
    with open(path, "w") as stream:
        stream.write("controller,tri")
    raise OSError("disk full")


def test_a_table_whose_write_fails_keeps_the_committed_one(tmp_path, monkeypatch):
    from conftest import ROOT

    from bench import tables
    from bench.project import Project

    project = Project.at(ROOT)
    row = {"controller": "osc_a", "trials": 1000, "success_at_1cm": 1.0, "success_ci95_low": 0.5,
           "success_ci95_high": 1.0, "avg_error_cm": 0.1, "completion_time_mean_s": 1.0,
           "completion_time_std_s": 0.1, "settled_fraction": 1.0, "suite_hash": "x"}
    tables.write_table1(project, [row], tmp_path)
    before = {p.name: p.read_text() for p in tmp_path.iterdir()}
    monkeypatch.setattr(pd.DataFrame, "to_csv", _broken_to_csv)
    with pytest.raises(OSError):
        tables.write_table1(project, [{**row, "trials": 2}], tmp_path)
    assert {p.name: p.read_text() for p in tmp_path.iterdir()} == before


def test_a_table1_row_kept_from_an_earlier_table_keeps_the_commit_it_was_evaluated_at(tmp_path):
    from conftest import ROOT

    from bench import tables
    from bench.project import Project

    project = Project.at(ROOT)
    row = {"controller": "osc_a", "trials": 1000, "success_at_1cm": 1.0, "success_ci95_low": 0.5,
           "success_ci95_high": 1.0, "avg_error_cm": 0.1, "completion_time_mean_s": 1.0,
           "completion_time_std_s": 0.1, "settled_fraction": 1.0, "suite_hash": "x"}
    kept = {**row, "controller": "osc_v", "git_commit": "0123456789ab"}
    frame = tables.write_table1(project, [row, kept], tmp_path)
    commits = dict(zip(frame["controller"], frame["git_commit"]))
    assert commits["osc_v"] == "0123456789ab" and commits["osc_a"] != "0123456789ab"
    assert "rows evaluated at git commits" in (tmp_path / "table1.md").read_text()


def test_strict_json_turns_nan_and_inf_into_null(tmp_path):
    data = {"mean": float("nan"), "std": np.float64("inf"), "list": [1.0, -math.inf, np.float32(2.5)],
            "nested": {"count": np.int64(3), "flag": np.bool_(True), "array": np.array([np.nan, 1.0])}}
    path = write_json(tmp_path / "summary.json", data)
    parsed = _strict(path.read_text())
    assert parsed == {"mean": None, "std": None, "list": [1.0, None, 2.5],
                      "nested": {"count": 3, "flag": True, "array": [None, 1.0]}}
    assert path.read_text().endswith("\n")
    with pytest.raises(ValueError, match="not JSON: NaN"):
        _strict(json.dumps({"mean": float("nan")}))  # what summary.json held before
    assert dumps_json({"a": 1}, indent=None) == '{"a": 1}'


def test_unwritable_folders_are_named_without_writing_anything(tmp_path):
    afile = tmp_path / "file"
    afile.write_text("x")
    assert unwritable_reason(tmp_path / "new" / "deeper") is None
    assert not (tmp_path / "new").exists()
    assert "is a file" in unwritable_reason(afile)
    assert "is a file" in unwritable_reason(afile / "below")
    if os.path.isdir("/proc"):
        assert "not writable" in unwritable_reason("/proc/no/such/folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]
