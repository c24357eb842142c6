"""Suite schema and the CLI's answers to bad input: one clear line, exit 2, nothing written."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from bench.cli import main
from bench.suite import SuiteError, load_suite, parse_suite
from conftest import ROOT, SUITES


@pytest.mark.parametrize("path", SUITES, ids=[p.stem for p in SUITES])
def test_every_shipped_suite_validates(path, capsys):
    assert main(["validate", str(path)]) == 0
    assert "valid suite" in capsys.readouterr().out


def _smoke() -> dict:
    return yaml.safe_load((ROOT / "suites" / "smoke.yaml").read_text())


def _broken(change) -> str:
    data = _smoke()
    change(data)
    return yaml.safe_dump(data)


BROKEN = {
    "missing-field": (_broken(lambda d: d.pop("training")), "field 'training': required but missing"),
    "wrong-type": (
        _broken(lambda d: d["ppo"].update(learning_rate="fast")),
        "field 'ppo.learning_rate': Input should be a valid number",
    ),
    "unknown-key": (_broken(lambda d: d["reward"].update(lambda_errr=3)), "field 'reward.lambda_errr': unknown key"),
    "non-nested": (
        _broken(lambda d: d["curriculum"].update(regions=d["curriculum"]["regions"][::-1])),
        "field 'curriculum': curriculum region 2 does not contain region 1",
    ),
    "unknown-shape": (
        _broken(lambda d: d["workspace"].update(shape="sphere")),
        "field 'workspace': Input tag 'sphere' found using 'shape' does not match any of the expected tags",
    ),
    "unknown-robot": (_broken(lambda d: d.update(robot="ur5")), "robot 'ur5' is not registered; allowed: ['baxter', 'gen3', 'jaco']"),
    "yaml-syntax": ("name: smoke\nrobot: [jaco\n", "not valid YAML at line"),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_broken_suites_get_one_clear_message(case, tmp_path, capsys):
    text, expected = BROKEN[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}: ")
    assert expected in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_run_of_a_broken_suite_writes_nothing(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(BROKEN["wrong-type"][0])
    out = tmp_path / "run"
    result = subprocess.run(
        [sys.executable, "-m", "bench", "run", str(path), "--out", str(out)],
        capture_output=True, text=True, cwd=ROOT,
    )
    assert result.returncode == 2
    assert "ppo.learning_rate" in result.stderr and "Traceback" not in result.stderr
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]


def test_missing_file_and_resume_without_checkpoint(tmp_path, capsys):
    assert main(["validate", str(tmp_path / "nope.yaml")]) == 2
    assert "cannot read the suite file" in capsys.readouterr().err
    assert main(["run", str(ROOT / "suites" / "smoke.yaml"), "--out", str(tmp_path / "r"), "--resume"]) == 2
    assert "--resume needs a checkpoint" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_suite_models_are_frozen():
    suite, _ = load_suite(ROOT / "suites" / "smoke.yaml")
    with pytest.raises(Exception):
        suite.seed = 3  # type: ignore[misc]


def test_parse_suite_names_its_source():
    with pytest.raises(SuiteError, match=r"^somewhere\.yaml: a suite must be a mapping"):
        parse_suite("- 1\n- 2\n", "somewhere.yaml")
