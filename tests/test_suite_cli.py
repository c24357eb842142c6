"""Suite schema and the CLI's answers to bad input: one clear line, exit 2, nothing written."""

from __future__ import annotations

import csv
import math
import os
import shutil
import subprocess
import sys

import pandas as pd
import pydantic
import pytest
import yaml
from conftest import ROOT, SUITES

from bench.cli import main
from bench.project import Project
from bench.suite import SuiteError, load_suite, parse_suite

POLICIES = ROOT / "results" / "policies"


RESULT_SUITES = sorted((ROOT / "results").rglob("*.yaml"))
RESULT_TABLES = sorted((ROOT / "results").rglob("*.csv"))


@pytest.mark.parametrize("path", SUITES + RESULT_SUITES, ids=[str(p.relative_to(ROOT)) for p in SUITES + RESULT_SUITES])
def test_every_shipped_suite_validates(path, capsys):
    """The shipped suites, and the suites of committed runs (``results/``: the record of what was
    run, which ``bench run`` must still reproduce)."""
    assert main(["validate", str(path)]) == 0
    assert "valid suite" in capsys.readouterr().out


def test_every_committed_suite_still_describes_the_run_it_recorded():
    """A changed default must not change what a committed suite runs: each shipped, committed-run and
    test suite parses to the parsed hash it had when its runs were made (tests/data/
    committed_suite_hashes.csv, a suite added later gets its row there), e.g. the synchronous suites
    written before ``ppo.overlap`` defaulted to true, and the lagged ones before ``policy_lag`` 0."""
    from bench.suite import parsed_suite_hash

    recorded = pd.read_csv(ROOT / "tests" / "data" / "committed_suite_hashes.csv")
    on_disk = {str(p.relative_to(ROOT)) for p in [*SUITES, *RESULT_SUITES]}
    assert on_disk <= set(recorded["suite"])
    for name, digest in zip(recorded["suite"], recorded["parsed_suite_hash"]):
        assert parsed_suite_hash(load_suite(ROOT / name)[0]) == digest, name


@pytest.mark.parametrize(("ppo", "loop"), [
    ("{}", (True, 0, 2)),
    ("{overlap: true}", (True, 0, 2)),
    ("{overlap: true, policy_lag: 1}", (True, 1, 1)),
    ("{overlap: true, policy_lag: 0, actor_update_threads: 1}", (True, 0, 1)),
    ("{overlap: true, actor_update_threads: 3}", (True, 0, 3)),
    ("{overlap: false}", (False, 1, 1)),
])
def test_the_default_loop_is_the_unlagged_overlap(ppo, loop):
    """Left unset, ``ppo.overlap`` is true, ``policy_lag`` 0 and the actor's half on two threads;
    with the lag or without overlap the actor's threads default to one (rsl-rl's update to the bit)."""
    text = (ROOT / "suites" / "smoke.yaml").read_text()
    line = next(line for line in text.splitlines() if line.startswith("ppo: "))
    suite = parse_suite(text.replace(line, f"ppo: {ppo}"))
    assert (suite.ppo.overlap, suite.ppo.policy_lag, suite.ppo.actor_update_threads) == loop


def test_every_committed_table_has_one_field_per_column_on_every_row():
    """A committed CSV that pandas cannot read (an unquoted comma in a label) is a broken record."""
    assert RESULT_TABLES
    for path in RESULT_TABLES:
        with path.open(newline="") as f:
            header, *rows = list(csv.reader(f))
        assert all(len(row) == len(header) for row in rows), path
        assert pd.read_csv(path).shape == (len(rows), len(header)), path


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
    "behaviour-ratio-without-overlap": (_broken(lambda d: d["ppo"].update(overlap_ratio="behaviour")),
                                        "field 'ppo.overlap_ratio': needs overlap: true (got 'behaviour')"),
    "renormalize-with-behaviour-ratio": (
        _broken(lambda d: d["ppo"].update(overlap=True, overlap_ratio="behaviour", overlap_renormalize=True)),
        "field 'ppo.overlap_renormalize': needs overlap: true and overlap_ratio 'current'"),
    "trace-without-overlap": (_broken(lambda d: d["ppo"].update(overlap_trace=True)),
                              "field 'ppo.overlap_trace': needs overlap: true and overlap_ratio 'current'"),
    "lag-without-overlap": (_broken(lambda d: d["ppo"].update(policy_lag=0)),
                            "field 'ppo.policy_lag': needs overlap: true (got 0)"),
    "launch-epoch-without-overlap": (_broken(lambda d: d["ppo"].update(overlap_launch_epoch=1)),
                                     "field 'ppo.overlap_launch_epoch': needs overlap: true and policy_lag 1 (got 1)"),
    "actor-threads-without-overlap": (_broken(lambda d: d["ppo"].update(actor_update_threads=2)),
                                      "field 'ppo.actor_update_threads': needs overlap: true (got 2)"),
    "overlap-from-without-the-lag": (
        _broken(lambda d: d["ppo"].update(overlap=True, policy_lag=0, overlap_from="final_region")),
        "field 'ppo.overlap_from': needs overlap: true and policy_lag 1 (got 'final_region')"),
    "launch-after-the-last-epoch": (
        _broken(lambda d: d["ppo"].update(overlap=True, policy_lag=1, overlap_launch_epoch=5, num_learning_epochs=5)),
        "field 'ppo.overlap_launch_epoch': must be below num_learning_epochs (5) (got 5)"),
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
        capture_output=True, text=True, cwd=ROOT, check=False,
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
    with pytest.raises(pydantic.ValidationError):
        suite.seed = 3  # type: ignore[misc]


def test_parse_suite_names_its_source():
    with pytest.raises(SuiteError, match=r"^somewhere\.yaml: a suite must be a mapping"):
        parse_suite("- 1\n- 2\n", "somewhere.yaml")


def _one_line_error(text: str) -> str:
    assert "Traceback" not in text and len(text.strip().splitlines()) == 1, text
    return text


def test_inf_written_as_yaml_is_refused_before_the_curriculum_check(tmp_path, capsys):
    """``.inf`` and ``.nan`` in YAML text: the field is named, not 'region 2 does not contain region 1'."""
    last_region = "minor_radius: 0.10, angle_deg: 60, center: [0, 0, 0.2755]}\n"
    text = (ROOT / "suites" / "smoke.yaml").read_text()
    text = text.replace(last_region, last_region.replace("0, 0,", "0, .nan,"))
    path = tmp_path / "nan.yaml"
    path.write_text(text.replace("dt: 0.01", "dt: .inf"))
    assert main(["validate", str(path)]) == 2
    err = _one_line_error(capsys.readouterr().err)
    assert "finite number" in err and "does not contain" not in err


def test_an_output_that_is_a_file_or_not_writable_is_refused(tmp_path, capsys):
    blocker = tmp_path / "blocker"
    blocker.write_text("not a folder")
    suite = tmp_path / "smoke.yaml"
    text = (ROOT / "suites" / "smoke.yaml").read_text()
    suite.write_text(text.replace("output: runs/smoke", f"output: {blocker}/run"))
    assert main(["validate", str(suite)]) == 2
    err = _one_line_error(capsys.readouterr().err)
    assert f"{suite}: field 'output' {blocker}/run: cannot write there ({blocker} is a file" in err
    assert main(["run", str(ROOT / "suites" / "smoke.yaml"), "--out", str(blocker)]) == 2
    assert "--out" in _one_line_error(capsys.readouterr().err)
    if os.path.isdir("/proc"):  # not writable even for root
        assert main(["run", str(ROOT / "suites" / "smoke.yaml"), "--out", "/proc/jailer-run"]) == 2
        assert "not writable" in _one_line_error(capsys.readouterr().err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blocker", "smoke.yaml"]


@pytest.mark.parametrize("argv", [
    ["eval", "suites/jaco_reach.yaml", "--controller", "osc_a", "--trials", "0"],
    ["eval", "suites/jaco_reach.yaml", "--controller", "osc_a", "--trials", "-5"],
    ["eval", "suites/jaco_obstacles.yaml", "--controller", "osc_a", "--obstacles", "-1"],
    ["finetune", "suites/smoke.yaml", "--from", "results/policies/jaco_reach/best.pt", "--updates", "-3"],
    ["finetune", "suites/smoke.yaml", "--from", "results/policies/jaco_reach/best.pt", "--trials", "0"],
    ["tables", "--table", "1", "--trials", "0"],
    ["sweep", "suites/smoke.yaml", "--seeds", "0"],
    ["sweep", "suites/smoke.yaml", "--seeds", "2", "--trials", "-1"],
    ["run", "suites/smoke.yaml", "--resume", "--force"],
    ["replay", "x.mcap", "--robot", "-1"],
], ids=lambda argv: " ".join(argv[:1] + argv[-2:]))
def test_counts_below_their_minimum_are_one_line_usage_errors(argv, capsys, tmp_path, monkeypatch):
    """``--trials 0`` no longer means 'the default'; nothing runs and nothing is written."""
    monkeypatch.chdir(ROOT)
    assert main(argv) == 2
    err = _one_line_error(capsys.readouterr().err)
    assert err.startswith("error: argument ") and "--help" in err


@pytest.mark.parametrize(("suite", "policy", "expected"), [
    ("jaco_reach", "random bytes", "not a TorchScript policy export"),
    ("jaco_reach", "results/policies/jaco_reach/best.pt", "not a TorchScript policy export"),
    ("jaco_reach", "results/policies/baxter_box/policy.pt",
     "the policy takes 17 inputs, but suite 'jaco_reach' (jaco"),
    ("jaco_reach", "results/policies/jaco_obstacles_paper/policy.pt",
     "takes 36 inputs, but suite 'jaco_reach' (jaco, 6 joints, without obstacle inputs) gives 18"),
    ("jaco_obstacles_paper", "results/policies/jaco_reach/policy.pt",
     "takes 18 inputs, but suite 'jaco_obstacles_paper' (jaco, 6 joints, with obstacle inputs) gives 36"),
    ("jaco_obstacles", "results/policies/jaco_obstacles_paper/policy.pt",
     "takes 36 inputs, but suite 'jaco_obstacles' (jaco, 6 joints, with obstacle inputs) gives 60"),
], ids=["random-bytes", "checkpoint-not-export", "baxter-on-jaco", "obstacle-policy-on-reaching",
        "reaching-policy-on-obstacles", "paper-obstacle-policy-on-centre-inputs"])
def test_eval_checks_the_policy_before_any_trial(suite, policy, expected, tmp_path, capsys):
    if policy == "random bytes":
        (tmp_path / "random.pt").write_bytes(os.urandom(4096))
        policy = tmp_path / "random.pt"
    out = tmp_path / "out"
    argv = ["eval", str(ROOT / "suites" / f"{suite}.yaml"), "--controller", "policy", "--policy",
            str(ROOT / policy), "--trials", "1000", "--out", str(out), "--log", str(tmp_path / "logs")]
    if suite.startswith("jaco_obstacles"):
        argv += ["--obstacles", "1"]
    assert main(argv) == 2
    err = _one_line_error(capsys.readouterr().err)
    assert err.startswith("error: --policy ") and expected in err
    assert not out.exists() and not (tmp_path / "logs").exists()


def test_eval_checks_its_output_folders_before_any_trial(tmp_path, capsys):
    blocker = tmp_path / "file.csv"
    blocker.write_text("x")
    reach = str(ROOT / "suites" / "jaco_reach.yaml")
    policy = str(POLICIES / "jaco_reach" / "policy.pt")
    assert main(["eval", reach, "--controller", "policy", "--policy", policy, "--out", str(blocker)]) == 2
    assert "--out" in _one_line_error(capsys.readouterr().err)
    assert main(["eval", reach, "--controller", "osc_a", "--out", str(tmp_path / "out"), "--log",
                 str(blocker / "logs")]) == 2
    assert "--log" in _one_line_error(capsys.readouterr().err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.csv"]


def test_eval_of_an_obstacle_suite_without_obstacle_trials_asks_for_a_count(tmp_path, capsys):
    suite = tmp_path / "no_trials.yaml"
    suite.write_text((ROOT / "suites" / "smoke_obstacles.yaml").read_text().replace("obstacle_trials: 4",
                                                                                    "obstacle_trials: 0"))
    assert main(["eval", str(suite), "--controller", "osc_a", "--obstacles", "1", "--out",
                 str(tmp_path / "o")]) == 2
    err = _one_line_error(capsys.readouterr().err)
    assert "field 'protocol.obstacle_trials' is 0; give --trials N" in err


def test_seed_runs_need_a_policy_in_every_folder(tmp_path, capsys):
    project = Project.at(ROOT, tmp_path / "results")
    run = tmp_path / "seed1"
    run.mkdir()
    shutil.copyfile(POLICIES / "jaco_reach_seed1" / "suite.yaml", run / "suite.yaml")
    assert main(["tables", "--seed-runs", str(POLICIES / "jaco_reach"), str(run), "--trials", "2"],
                project=project) == 2
    assert f"--seed-runs {run}: no policy.pt" in _one_line_error(capsys.readouterr().err)
    assert main(["tables", "--seed-runs", str(tmp_path / "missing")], project=project) == 2
    assert "no such run folder" in _one_line_error(capsys.readouterr().err)
    assert not (tmp_path / "results").exists()


def test_seed_runs_of_two_suites_get_a_group_each_beside_their_own_paper_row(tmp_path):
    """The curriculum policy and its no-curriculum ablation, both seed 0, in one seed table: one
    group of rows per suite, each with the paper's figures of the row it stands for, and a per-trial
    CSV per suite and seed (the same seed of two suites must not overwrite one another)."""
    project = Project.at(ROOT, tmp_path / "results")
    assert main(["tables", "--seed-runs", str(POLICIES / "jaco_reach"), str(POLICIES / "jaco_no_curriculum"),
                 "--trials", "2"], project=project) == 0
    table = pd.read_csv(tmp_path / "results" / "table1_seeds.csv")
    assert list(table["suite"].unique()) == ["jaco_no_curriculum", "jaco_reach"]
    paper = table.groupby("suite")["paper_success_at_1cm"].unique()
    assert list(paper["jaco_reach"]) == [0.965] and list(paper["jaco_no_curriculum"]) == [0.066]
    markdown = (tmp_path / "results" / "table1_seeds.md").read_text()
    assert "for suite jaco_no_curriculum: success_at_1cm 0.066, avg_error_cm 2.9\n" in markdown
    assert "for suite jaco_reach: success_at_1cm 0.965, avg_error_cm 0.4," in markdown
    assert table.query("row == 'mean'").set_index("suite")["seeds"].to_dict() == {"jaco_no_curriculum": 1,
                                                                                   "jaco_reach": 1}
    written = sorted(p.name for p in (tmp_path / "results" / "eval").iterdir())
    assert written == ["table1-jaco_no_curriculum-seed-0.csv", "table1-jaco_reach-seed-0.csv"]
    assert all(len(pd.read_csv(tmp_path / "results" / "eval" / name)) == 2 for name in written)


def test_parsed_suite_hash_ignores_comments_layout_and_spelled_out_defaults():
    from bench.suite import parsed_suite_hash, suite_hash

    text = (ROOT / "suites" / "smoke.yaml").read_text()
    base = parse_suite(text)
    commented = text.replace("name: smoke\n", "# a comment added later\nname: smoke   # the name\n")
    first = [line for line in text.splitlines() if line.startswith(("name:", "robot:"))]
    rest = [line for line in text.splitlines() if not line.startswith(("name:", "robot:"))]
    reordered = "\n".join([*reversed(first), *rest]) + "\n"
    defaults = text + "logging: {enabled: true, transform_every: 10}\n"
    for variant in (commented, reordered, defaults):
        assert suite_hash(variant) != suite_hash(text)
        assert parsed_suite_hash(parse_suite(variant)) == parsed_suite_hash(base)
    assert parsed_suite_hash(parse_suite(text.replace("seed: 7", "seed: 8"))) != parsed_suite_hash(base)
    finer = text.replace("dt: 0.01", "dt: 0.010000001")
    assert parsed_suite_hash(parse_suite(finer)) != parsed_suite_hash(base)


def test_a_new_member_setting_left_unset_keeps_the_committed_table2_keys():
    """``training.distill.members[i].rounds`` came after Table II was evaluated: left unset it must
    not change the parsed hash of suites/jaco_obstacles.yaml, or every kept Table II row of its
    policy would be evaluated again; set, it does change it."""
    from bench.suite import parsed_suite_hash

    table2 = pd.read_csv(ROOT / "results" / "table2.csv")
    committed = set(table2.loc[table2["suite"] == "suites/jaco_obstacles.yaml", "suite_config_hash"])
    suite, text = load_suite(ROOT / "suites" / "jaco_obstacles.yaml")
    assert committed == {parsed_suite_hash(suite)}
    with_rounds = text.replace("members: [{", "members: [{rounds: 4, ", 1)
    assert with_rounds != text and parsed_suite_hash(parse_suite(with_rounds)) != parsed_suite_hash(suite)


def test_the_later_overlap_settings_change_the_parsed_hash_only_when_set():
    """``ppo.overlap_ratio``, ``ppo.overlap_renormalize``, ``ppo.overlap_trace``, ``ppo.policy_lag``,
    ``ppo.overlap_launch_epoch``, ``ppo.overlap_from`` and ``ppo.actor_update_threads`` at the values its
    committed run had (``policy_lag: 1`` spelled out, the rest their defaults) leave the parsed hash of
    suites/jaco_obstacles.yaml as its committed Table II rows have it; set otherwise, or the lag left to its
    default of 0, they change it."""
    from bench.suite import parsed_suite_hash

    table2 = pd.read_csv(ROOT / "results" / "table2.csv")
    suite, text = load_suite(ROOT / "suites" / "jaco_obstacles.yaml")
    assert parsed_suite_hash(suite) in set(table2["suite_config_hash"])
    lag_line = next(line for line in text.splitlines(keepends=True) if line.startswith("  policy_lag: 1"))
    spelled = text.replace(lag_line, "  policy_lag: 1\n  overlap_ratio: current\n  overlap_renormalize: false\n"
                                     "  overlap_trace: false\n  overlap_launch_epoch: 0\n  overlap_from: start\n"
                                     "  actor_update_threads: 1\n")
    assert spelled != text and parsed_suite_hash(parse_suite(spelled)) == parsed_suite_hash(suite)
    for setting in ("overlap_ratio: behaviour", "overlap_renormalize: true", "overlap_trace: true",
                    "overlap_launch_epoch: 2", "overlap_from: final_region", "actor_update_threads: 2"):
        changed = text.replace(lag_line, f"  policy_lag: 1\n  {setting}\n")
        assert parsed_suite_hash(parse_suite(changed)) != parsed_suite_hash(suite)
    for lag in ("  policy_lag: 0\n", ""):   # spelled out, or left to the default: the unlagged overlap
        changed = text.replace(lag_line, lag)
        assert parse_suite(changed).ppo.policy_lag == 0
        assert parsed_suite_hash(parse_suite(changed)) != parsed_suite_hash(suite)


def _planted_run(folder):
    """A run folder as a finished (or interrupted) run leaves it."""
    (folder / "checkpoints").mkdir(parents=True)
    (folder / "checkpoints" / "model_100.pt").write_bytes(b"weights")
    (folder / "suite.yaml").write_text("the previous run's suite\n")
    (folder / "summary.json").write_text("{}\n")
    (folder / "notes.txt").write_text("mine\n")
    return {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_run_into_an_existing_run_folder_is_refused_without_resume_or_force(tmp_path, capsys):
    folder = tmp_path / "run"
    before = _planted_run(folder)
    assert main(["run", str(ROOT / "suites" / "smoke.yaml"), "--out", str(folder)]) == 2
    err = _one_line_error(capsys.readouterr().err)
    assert f"{folder}: already holds a run (suite.yaml, checkpoints, summary.json)" in err
    assert "--resume continues it, --force replaces it" in err
    after = {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*")
             if p.is_file() and p.name != ".lock"}
    assert after == before


def test_force_removes_only_the_previous_runs_outputs(tmp_path):
    from bench.runfolder import claim_run_folder

    folder = tmp_path / "run"
    _planted_run(folder)
    lines = []
    with claim_run_folder(folder, force=True, echo=lines.append):
        remaining = sorted(p.name for p in folder.iterdir())
    assert remaining == [".lock", "notes.txt"]
    removed = "suite.yaml, checkpoints, summary.json"
    assert lines == [f"--force: removed the previous run's {removed} from {folder}"]
    with claim_run_folder(tmp_path / "fresh"):  # an empty or new folder needs neither
        pass


def test_a_run_folder_in_use_is_refused_by_a_second_run(tmp_path, capsys):
    """Two runs with the same --out: the second one stops at once with one line, the first one's
    folder untouched; the lock goes with the holder."""
    from bench.runfolder import RunFolderBusy, run_folder_lock

    folder = tmp_path / "run"
    script = ("import time\nfrom bench.runfolder import run_folder_lock\n"
              f"with run_folder_lock({str(folder)!r}):\n"
              "    print('locked', flush=True)\n    time.sleep(60)\n")
    holder = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        assert holder.stdout.readline().strip() == "locked"
        for argv in (["run", str(ROOT / "suites" / "smoke.yaml"), "--out", str(folder)],
                     ["run", str(ROOT / "suites" / "smoke.yaml"), "--out", str(folder), "--force"],
                     ["finetune", str(ROOT / "suites" / "smoke.yaml"), "--from",
                      str(POLICIES / "jaco_reach" / "best.pt"), "--out", str(folder)]):
            assert main(argv) == 2
            err = _one_line_error(capsys.readouterr().err)
            assert f"{folder}: another run is using this run folder (pid {holder.pid} on " in err
        assert sorted(p.name for p in folder.iterdir()) == [".lock"]
    finally:
        holder.kill()
        holder.wait()
    with run_folder_lock(folder), pytest.raises(RunFolderBusy), run_folder_lock(folder):
        pass


@pytest.fixture
def committed_results(tmp_path):
    """A copy of the committed tables and per-trial CSVs, standing in for results/ (suites and
    policies stay the project's: pass ``project=Project.at(ROOT, committed_results)`` to ``main``)."""
    results = tmp_path / "results"
    shutil.copytree(ROOT / "results", results,
                    ignore=shutil.ignore_patterns("policies", "regression", "*contacts.csv"))
    return results


@pytest.mark.parametrize(("argv", "expected"), [
    (["--table", "1", "--trials", "2"], "table1.csv: holds 1000 trials per row, more than the 2 this would"),
    (["--table", "2", "--trials", "2"], "table2.csv: holds 350 trials per row, more than the 2 this would"),
    (["--table", "robots", "--trials", "64"],
     "table_robots.csv: holds 8 goals_per_robot per row, more than the 2"),
    (["--seed-runs", str(POLICIES / "jaco_reach"), str(POLICIES / "jaco_reach_seed1"), "--trials", "2"],
     "table1_seeds.csv: holds 3 seeds per row, more than the 2 this would write"),
    (["--seed-runs", str(POLICIES / "jaco_reach"), str(POLICIES / "jaco_reach_seed1"),
      str(POLICIES / "jaco_reach_seed2"), "--trials", "2"],
     "table1-jaco_reach-seed-0.csv: holds 1000 rows, more than the 2"),
], ids=["table1", "table2", "robots", "fewer-seeds", "seed-trials"])
def test_tables_refuse_to_replace_a_larger_table(argv, expected, committed_results, capsys):
    before = {p: p.read_bytes() for p in committed_results.rglob("*") if p.is_file()}
    assert main(["tables", *argv], project=Project.at(ROOT, committed_results)) == 2
    err = _one_line_error(capsys.readouterr().err)
    assert expected in err and "--force replaces it anyway" in err
    assert {p: p.read_bytes() for p in committed_results.rglob("*") if p.is_file()} == before


def test_tables_use_the_project_of_the_folder_the_command_runs_in(tmp_path, monkeypatch, capsys):
    """The project's root is taken when ``bench tables`` runs, not when bench.tables was imported:
    in a folder without the project's suites the command names the missing suite there."""
    from bench import tables

    assert not hasattr(tables, "ROOT") and not hasattr(tables, "RESULTS")
    monkeypatch.chdir(tmp_path)
    assert main(["tables", "--table", "1", "--trials", "3"]) == 2
    err = _one_line_error(capsys.readouterr().err)
    assert str(tmp_path / "suites" / "jaco_reach.yaml") in err, err
    assert list(tmp_path.iterdir()) == []


def test_check_replace_allows_more_trials_or_force(tmp_path):
    import pandas as pd

    from bench.tables import check_replace

    path = tmp_path / "table1.csv"
    pd.DataFrame({"controller": ["a", "b"], "trials": [100, 100]}).to_csv(path, index=False)
    check_replace(path, 2, 100)
    check_replace(path, 3, 1000)
    check_replace(path, 1, 2, force=True)
    check_replace(tmp_path / "missing.csv", 1, 1)
    with pytest.raises(SuiteError, match="holds 2 rows, more than the 1"):
        check_replace(path, 1, 100)


@pytest.mark.parametrize("command", [["eval", "--controller", "policy"], ["sequential", "--seed", "4711"]])
def test_a_missing_default_policy_names_the_option_that_gives_one(command, tmp_path, capsys):
    """``bench eval`` and ``bench sequential`` without --policy run the suite output's policy.pt;
    where there is none, both say so and name --policy, and nothing is written."""
    suite = tmp_path / "smoke.yaml"
    suite.write_text((ROOT / "suites" / "smoke.yaml").read_text().replace("output: runs/smoke",
                                                                          f"output: {tmp_path}/none"))
    out = tmp_path / "out"
    assert main([command[0], str(suite), *command[1:], "--out", str(out)]) == 2
    err = _one_line_error(capsys.readouterr().err)
    assert f"{tmp_path}/none/policy.pt: no policy export; give --policy FILE" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["smoke.yaml"]
