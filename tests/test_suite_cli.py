"""Suite schema and the CLI's answers to bad input: one clear line, exit 2, nothing written."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys

import pytest
import yaml

from bench.cli import main
from bench.suite import SuiteError, load_suite, parse_suite
from conftest import ROOT, SUITES

POLICIES = ROOT / "results" / "policies"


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
    # Non-finite numbers, named where they are read (issue 15, item 10).
    "inf-dt": (_broken(lambda d: d["env"].update(dt=math.inf)),
               "field 'env.dt': Input should be a finite number"),
    "inf-rollout": (_broken(lambda d: d["env"].update(rollout_s=math.inf)),
                    "field 'env.rollout_s': Input should be a finite number"),
    "inf-learning-rate": (_broken(lambda d: d["ppo"].update(learning_rate=math.inf)),
                          "field 'ppo.learning_rate': Input should be a finite number"),
    "inf-threshold": (_broken(lambda d: d["curriculum"].update(threshold_cm=math.inf)),
                      "field 'curriculum.threshold_cm': Input should be a finite number"),
    "inf-radius": (_broken(lambda d: d["workspace"].update(minor_radius=math.inf)),
                   "field 'workspace.partial_torus.minor_radius': Input should be a finite number"),
    "inf-lambda-err": (_broken(lambda d: d["reward"].update(lambda_err=math.inf)),
                       "field 'reward.lambda_err': Input should be a finite number"),
    "inf-max-time": (_broken(lambda d: d.update(protocol={"max_time_s": math.inf})),
                     "field 'protocol.max_time_s': Input should be a finite number"),
    "inf-as-text": (_broken(lambda d: d["env"].update(dt="inf")),
                    "field 'env.dt': Input should be a finite number"),
    "nan-centre": (_broken(lambda d: d["curriculum"]["regions"][1].update(center=[0, math.nan, 0.2755])),
                   ("field 'curriculum.regions.1.partial_torus.center.1': "
                    "Input should be a finite number (got nan)")),
    # Values that make a run meaningless or absurd.
    "rollout-below-dt": (_broken(lambda d: d["env"].update(rollout_s=0.005)),
                         "field 'env.rollout_s': must be at least 10 control periods (10 × env.dt = 0.1 s)"),
    "eval-rollout-below-dt": (_broken(lambda d: d["evaluation"].update(rollout_s=0.005)),
                              "field 'evaluation.rollout_s': must be at least 10 control periods"),
    "protocol-shorter-than-dt": (_broken(lambda d: d.update(protocol={"max_time_s": 0.001,
                                                                      "settle_hold_s": 0.001})),
                                 "field 'protocol.max_time_s': must be at least env.dt = 0.01 s"),
    "settling-longer-than-the-cap": (_broken(lambda d: d.update(protocol={"max_time_s": 1.0,
                                                                          "settle_hold_s": 2.0})),
                                     "field 'protocol.settle_hold_s': must not exceed protocol.max_time_s"),
    "hidden-width-0": (_broken(lambda d: d["ppo"].update(hidden_dims=[128, 0, 128])),
                       "field 'ppo.hidden_dims.1': Input should be greater than or equal to 1 (got 0)"),
    "more-mini-batches-than-samples": (_broken(lambda d: d["ppo"].update(num_mini_batches=129)),
                                       ("field 'ppo.num_mini_batches': must not exceed the samples of an "
                                        "iteration, env.num_robots × ppo.num_steps_per_env = 128 (got 129)")),
    "min-std-above-init-std": (_broken(lambda d: d["ppo"].update(min_std=0.9, init_std=0.5)),
                               "field 'ppo.min_std': must not exceed init_std (0.5) (got 0.9)"),
    "negative-seed": (_broken(lambda d: d.update(seed=-1)),
                      "field 'seed': Input should be greater than or equal to 0"),
    "negative-eval-seed": (_broken(lambda d: d["evaluation"].update(seed=-3)),
                           "field 'evaluation.seed': Input should be greater than or equal to 0"),
    "100000-robots": (_broken(lambda d: d["env"].update(num_robots=100_000)),
                      "field 'env.num_robots': Input should be less than or equal to 4096 (got 100000)"),
    "huge-substeps": (_broken(lambda d: d["env"].update(substeps=100_000)),
                      "field 'env.substeps': Input should be less than or equal to 100 (got 100000)"),
    "huge-dt": (_broken(lambda d: d["env"].update(dt=5.0)),
                "field 'env.dt': Input should be less than or equal to 0.1"),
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
