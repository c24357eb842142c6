"""A real (tiny) rsl-rl PPO run of suites/smoke.yaml: files, checkpoints, resume, determinism."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest
import torch
from conftest import ROOT, signal_at_startup, start_bench_run, wait_until_groups_end
from tensordict import TensorDict

from bench.cli import main
from bench.suite import load_suite
from bench.trainer import Trainer
from jailer.policy import LayerwiseMLPModel

SMOKE = ROOT / "suites" / "smoke.yaml"


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke") / "run"
    assert main(["run", str(SMOKE), "--out", str(out)]) == 0
    return out


def test_run_writes_the_run_folder(smoke_run):
    names = {p.name for p in smoke_run.iterdir()}
    assert {"suite.yaml", "best.pt", "train_log.csv", "curriculum_eval.csv", "curriculum.png", "policy.pt",
            "policy.onnx", "summary.json", "checkpoints"} <= names
    assert (smoke_run / "suite.yaml").read_text() == SMOKE.read_text()
    log = pd.read_csv(smoke_run / "train_log.csv")
    assert log["iteration"].tolist() == list(range(1, 11))
    assert log["env_steps"].iloc[-1] == 10 * 8 * 16
    curve = pd.read_csv(smoke_run / "curriculum_eval.csv")
    assert set(curve["eval_region"]) == {1, 2}
    summary = json.loads((smoke_run / "summary.json").read_text())
    assert summary["env_steps"] == 1280 and summary["final_evaluation"]["rollouts"] >= 4


def test_summary_is_strict_json_and_the_onnx_export_carries_its_contract(smoke_run):
    """No bare NaN in summary.json (a run's std of one rollout is NaN); policy.onnx takes any batch."""
    import onnx

    from bench.export import read_contract

    def refuse(name: str):
        raise ValueError(f"summary.json is not JSON: {name}")

    json.loads((smoke_run / "summary.json").read_text(), parse_constant=refuse)
    contract = read_contract(smoke_run / "policy.onnx")
    assert contract == json.loads((smoke_run / "policy.json").read_text()) and contract["suite"] == "smoke"
    dims = onnx.load(str(smoke_run / "policy.onnx")).graph.input[0].type.tensor_type.shape.dim
    assert dims[0].dim_param and dims[1].dim_value == 18


def test_run_logs_every_training_step_to_mcap(smoke_run):
    """Training logs hold robots × steps records, metadata reproduces the suite, files are complete."""
    from bench.logging import inspect, scan, to_dataframe

    files = sorted((smoke_run / "logs").glob("train_R*.mcap"))
    assert files
    robot_steps = 0
    for path in files:
        info = inspect(path)
        assert info["status"] == "complete" and info["robots"] == 8
        robot_steps += info["robots"] * info["steps"]
        assert scan(path).metadata["jailer_bench.suite"]["yaml"] == SMOKE.read_text()
    assert robot_steps == 10 * 8 * 16
    frame = pd.concat([to_dataframe(path) for path in files])
    assert len(frame) == robot_steps
    goal = frame[["goal_x", "goal_y", "goal_z"]].to_numpy()
    ee = frame[["end_effector_x", "end_effector_y", "end_effector_z"]].to_numpy()
    np.testing.assert_allclose(frame["error"], np.linalg.norm(goal - ee, axis=1), atol=1e-6)
    terms = frame[[c for c in frame.columns if c.startswith("reward/")]].sum(axis=1)
    np.testing.assert_allclose(frame["reward"], terms, atol=1e-5)
    log = pd.read_csv(smoke_run / "train_log.csv")
    assert int(frame["done"].sum()) == int(log["rollouts_ended"].sum())
    assert inspect(smoke_run / "logs" / "eval_final.mcap")["robots"] == 4


def test_logging_does_not_change_the_training_numbers(smoke_run, tmp_path):
    quiet = tmp_path / "smoke-nolog.yaml"
    quiet.write_text(SMOKE.read_text() + "logging: {enabled: false}\n")
    assert main(["run", str(quiet), "--out", str(tmp_path / "nolog")]) == 0
    assert not (tmp_path / "nolog" / "logs").exists()
    a = pd.read_csv(smoke_run / "train_log.csv").drop(columns=["wall_time_s"])
    b = pd.read_csv(tmp_path / "nolog" / "train_log.csv").drop(columns=["wall_time_s"])
    pd.testing.assert_frame_equal(a, b)


def test_checkpoint_and_export_load_and_agree(smoke_run):
    suite, text = load_suite(SMOKE)
    run = Trainer(suite, text, smoke_run, echo=lambda _: None)
    try:
        run.learner.load(smoke_run / "checkpoints" / "model_10.pt")
        policy = run.learner.inference_policy()
        obs = run.iterations.env.get_observations()
        with torch.inference_mode():
            actions = policy(obs)
        assert actions.shape == (8, 6) and torch.isfinite(actions).all()
        run.learner.load(smoke_run / "best.pt")
        with torch.inference_mode():
            best_actions = run.learner.inference_policy()(obs)
            exported = torch.jit.load(str(smoke_run / "policy.pt"))(obs["policy"])
        torch.testing.assert_close(exported, best_actions)
    finally:
        run.close()


def test_resume_continues_at_the_next_iteration(smoke_run, tmp_path, capsys):
    """A run killed after its checkpoint at iteration 5 resumes at iteration 6 and finishes the budget."""
    killed = tmp_path / "killed"
    shutil.copytree(smoke_run, killed)
    shutil.copyfile(killed / "checkpoints" / "model_5.pt", killed / "checkpoints" / "last.pt")
    (killed / "checkpoints" / "model_10.pt").unlink()
    capsys.readouterr()
    assert main(["run", str(SMOKE), "--out", str(killed), "--resume"]) == 0
    assert "at iteration 6" in capsys.readouterr().out
    log = pd.read_csv(killed / "train_log.csv")
    assert log["iteration"].tolist() == list(range(1, 11))
    original = pd.read_csv(smoke_run / "train_log.csv")
    pd.testing.assert_frame_equal(log.iloc[:5], original.iloc[:5])
    assert (killed / "checkpoints" / "model_10.pt").exists()


def test_resume_refuses_a_changed_suite(smoke_run, tmp_path, capsys):
    changed = tmp_path / "smoke.yaml"
    changed.write_text(SMOKE.read_text().replace("seed: 7", "seed: 8"))
    folder = tmp_path / "run"
    shutil.copytree(smoke_run, folder)
    capsys.readouterr()
    assert main(["run", str(changed), "--out", str(folder), "--resume"]) == 2
    assert "another version of the suite" in capsys.readouterr().err


def test_same_seed_same_numbers(smoke_run, tmp_path):
    assert main(["run", str(SMOKE), "--out", str(tmp_path / "again")]) == 0
    a = pd.read_csv(smoke_run / "train_log.csv").drop(columns=["wall_time_s"])
    b = pd.read_csv(tmp_path / "again" / "train_log.csv").drop(columns=["wall_time_s"])
    pd.testing.assert_frame_equal(a, b)
    ea = pd.read_csv(smoke_run / "curriculum_eval.csv")
    eb = pd.read_csv(tmp_path / "again" / "curriculum_eval.csv")
    pd.testing.assert_frame_equal(ea, eb)
    wa = torch.load(smoke_run / "best.pt", weights_only=False)["actor_state_dict"]
    wb = torch.load(tmp_path / "again" / "best.pt", weights_only=False)["actor_state_dict"]
    for key in wa:
        assert torch.equal(wa[key], wb[key]), key
    assert not np.isnan(a["window_mean_error_cm"].iloc[-1])


SMOKE_OBSTACLES = ROOT / "suites" / "smoke_obstacles.yaml"


@pytest.fixture(scope="module")
def obstacle_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke_obstacles") / "run"
    assert main(["run", str(SMOKE_OBSTACLES), "--out", str(out)]) == 0
    return out


def test_obstacle_run_starts_from_the_reaching_policy(obstacle_run):
    start = torch.load(ROOT / "results" / "policies" / "jaco_reach" / "best.pt", weights_only=False)["actor_state_dict"]
    first = torch.load(obstacle_run / "checkpoints" / "model_5.pt", weights_only=False)["actor_state_dict"]
    assert first["mlp.0.weight"].shape == (128, 36)
    # Five PPO updates moved the weights a little, from the reaching policy's, not from a fresh init.
    drift = (first["mlp.2.weight"] - start["mlp.2.weight"]).abs().max()
    assert 0 < drift < 0.1


def test_obstacle_run_writes_table2(obstacle_run):
    table = pd.read_csv(obstacle_run / "table2.csv")
    required = {"controller", "obstacles", "trials", "collision_free", "force_ratio_mean", "force_ratio_std",
                "avg_error_cm", "success_at_1cm", "paper_collision_free", "paper_force_ratio_mean",
                "paper_force_ratio_std"}
    assert required <= set(table.columns)
    # This run's policy, the committed obstacle-aware ones (ours renamed: it is another policy than this
    # run's; the paper setting's), the references.
    assert set(table["controller"]) == {"policy_obstacles", "policy_obstacles_committed", "policy_obstacles_paper",
                                        "policy", "osc_a", "avoid"}
    assert set(table["placement"]) == {"random"}        # the smoke suite has no blocking trials
    assert sorted(set(table["obstacles"])) == [1, 3]
    assert (table["trials"] == 4).all() and table["collision_free"].between(0, 1).all()
    paper = table.set_index(["controller", "obstacles"]).loc[("policy_obstacles", 3)]
    assert paper["paper_collision_free"] == pytest.approx(0.866)
    trials = pd.read_csv(obstacle_run / "eval" / "table2-policy_obstacles-1.csv")
    assert {"collided", "contact_steps", "final_error_cm"} <= set(trials.columns) and len(trials) == 4
    assert (obstacle_run / "table2.md").read_text().startswith("# Table II")


def test_obstacle_suite_of_main_gives_the_same_numbers(obstacle_run):
    """Every issue-14 option at its default: suites/smoke_obstacles.yaml trains and evaluates as with
    the code of main before those options (tests/data/smoke_obstacles_main: its training log without
    wall times, its Fig. 3 evaluations and its Table II per-trial and per-event CSVs; remade when the
    Jaco's link spheres came to cover its meshes, the run's only change, and its Table II CSVs when
    the collision meshes kept only their hull vertices: one contact force sum moved by 4e-14 of
    itself). Exact on the machine that made them; on another (2026-12-20, AMD EPYC with AVX-512, the
    same code and packages) the last digits of the floating point differ and the rollouts carry them:
    up to 9e-6 of itself in the training log and the per-trial errors, 1.7e-2 in one contact force
    sum. So every value is compared to 1e-3 of itself (contact sums 0.1); a changed default moves
    the training log by far more."""
    reference = ROOT / "tests" / "data" / "smoke_obstacles_main"
    log = pd.read_csv(obstacle_run / "train_log.csv").drop(columns=["wall_time_s"])
    pd.testing.assert_frame_equal(log, pd.read_csv(reference / "train_log.csv"), check_exact=False, rtol=1e-3)
    pd.testing.assert_frame_equal(pd.read_csv(obstacle_run / "curriculum_eval.csv"),
                                  pd.read_csv(reference / "curriculum_eval.csv"), check_exact=False, rtol=1e-3)
    files = sorted(reference.glob("table2-*.csv"))
    assert len(files) == 12
    for path in files:
        rtol = 0.1 if path.stem.endswith("-contacts") else 1e-3
        pd.testing.assert_frame_equal(pd.read_csv(obstacle_run / "eval" / path.name), pd.read_csv(path),
                                      check_exact=False, rtol=rtol, obj=path.name)


@pytest.mark.slow
def test_our_obstacle_options_train_overlapped_and_fill_table2(tmp_path):
    """suites/jaco_obstacles.yaml's options on the smoke scale, collection overlapped with the update:
    the run starts from the reaching policy with 60 inputs, logs the penetration term and the rollouts
    it ended, and its Table II has blocking rows for every controller."""
    import yaml

    ours = yaml.safe_load((ROOT / "suites" / "jaco_obstacles.yaml").read_text())
    text = SMOKE_OBSTACLES.read_text().replace("workers: 0, dt", "workers: 2, dt")
    text = text.replace("overlap: false}", "overlap: true, policy_lag: 1}")
    text = text.replace("obstacle_trials: 4, obstacle_counts: [1, 3]}",
                        "obstacle_trials: 2, obstacle_counts: [1], blocking_trials: 2}")
    names = ("blocking_share", "penetration_penalty", "end_rollout_on_penetration", "observe_centers")
    options = {k: ours["obstacles"][k] for k in names}
    section = {"count_min": 1, "count_max": 3, "radius": 0.08, "clearance": 0.05, **options}
    text = text.replace("obstacles: {count_min: 1, count_max: 3, radius: 0.08, clearance: 0.05}",
                        "obstacles: " + yaml.safe_dump(section, default_flow_style=True))
    suite_file = tmp_path / "ours.yaml"
    suite_file.write_text(text)
    out = tmp_path / "run"
    assert main(["run", str(suite_file), "--out", str(out)]) == 0
    first = torch.load(out / "checkpoints" / "model_5.pt", weights_only=False)["actor_state_dict"]
    assert first["mlp.0.weight"].shape == (128, 60)
    log = pd.read_csv(out / "train_log.csv")
    assert {"reward_penetration", "rollouts_penetrated", "reward_obstacle"} <= set(log.columns)
    table = pd.read_csv(out / "table2.csv")
    assert sorted(set(zip(table["placement"], table["obstacles"]))) == [("blocking", 1), ("random", 1)]
    assert set(table[table["placement"] == "blocking"]["controller"]) == set(table["controller"])


@pytest.mark.slow
def test_finetune_continues_from_a_checkpoint_in_the_deployment_setting(tmp_path, capsys):
    text = SMOKE.read_text().replace(
        "env: {num_robots: 8, workers: 0, dt: 0.01, substeps: 1, rollout_s: 0.5, reset_distance: 0.8}",
        "env: {num_robots: 8, workers: 0, dt: 0.01, substeps: 1, rollout_s: 0.5, reset_distance: 0.8,\n"
        "      interface: {reference: measured, position_gain_scale: 0.5, filter_beta: 0.5, latency_steps: 1}}",
    ) + "protocol: {trials: 3, max_time_s: 1.0, batch: 3, workers: 0, interface: {reference: measured}}\n"
    suite_file = tmp_path / "deploy.yaml"
    suite_file.write_text(text)
    out = tmp_path / "ft"
    best = ROOT / "results" / "policies" / "jaco_reach" / "best.pt"
    assert main(["finetune", str(suite_file), "--from", str(best), "--updates", "2", "--out", str(out)]) == 0
    # PPO continues with the checkpoint's Adam state: its iteration and final learning rate
    saved = torch.load(best, weights_only=False)
    assert (f"fine-tuning from {best} (iteration {saved['iter']}), learning rate "
            f"{saved['optimizer_state_dict']['param_groups'][0]['lr']:.2e}") in capsys.readouterr().out
    result = json.loads((out / "finetune.json").read_text())
    assert result["updates"] == 2 and result["env_steps"] == 2 * 8 * 16
    assert result["lambda_eff"] == pytest.approx(0.0005 / 2)
    assert set(result) >= {"before", "after"} and result["before"]["trials"] == 3
    before = torch.jit.load(str(out / "policy_before.pt"))
    start = torch.load(best, weights_only=False)["actor_state_dict"]
    obs = torch.randn(5, 18)
    # "before" is the checkpoint itself: its actor, rebuilt, acts like the export.
    actor = LayerwiseMLPModel(TensorDict({"policy": obs}, batch_size=[5]), {"actor": ["policy"]}, "actor", 6,
                              distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.5})
    actor.load_state_dict(start)
    actor.eval()
    torch.testing.assert_close(before(obs), actor(TensorDict({"policy": obs}, batch_size=[5])))


@pytest.mark.slow
@pytest.mark.parametrize("signum,overlap", [("SIGINT", False), ("SIGTERM", False), ("SIGTERM", True)])
def test_a_stop_signal_to_the_process_group_ends_after_the_iteration_and_still_exports(tmp_path, signum, overlap):
    """SIGINT (Ctrl-C) or SIGTERM (timeout, Slurm, Docker) to the whole process group, simulation
    workers and the MCAP writer included, ends training after the current iteration with
    checkpoint, exports, final evaluation and a complete log; every process exits cleanly."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from bench.logging import inspect

    text = SMOKE.read_text().replace("max_env_steps: 1280", "max_env_steps: 100000000").replace(
        "workers: 0", "workers: 2")
    if overlap:
        text = text.replace("overlap: false}", "overlap: true, policy_lag: 1}")
    suite = tmp_path / "long.yaml"
    suite.write_text(text)
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "bench", "run", str(suite), "--out", str(out)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    deadline = time.time() + 240
    for line in proc.stdout:
        if line.startswith("it ") or time.time() > deadline:
            break
    os.killpg(proc.pid, getattr(signal, signum))
    rest = proc.communicate(timeout=240)[0]
    assert proc.returncode == 0, rest
    assert f"{signum}: stopping after iteration" in rest and "Traceback" not in rest, rest
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped_early"] is True and 0 < summary["env_steps"] < 100000000
    assert (out / "policy.pt").exists() and (out / "checkpoints" / "last.pt").exists()
    assert summary["final_evaluation"]["rollouts"] > 0
    assert all(inspect(path)["status"] == "complete" for path in (out / "logs").glob("*.mcap"))
    assert not wait_until_groups_end([proc.pid]), "processes of the stopped run are still alive"


@pytest.mark.slow
def test_a_stop_that_hangs_is_aborted_after_the_grace_period(tmp_path):
    """A run stuck in one long piece of work (an initial evaluation of minutes: 100 substeps per
    control step and 60 s rollouts) ignores its SIGTERMs only for the grace period, then ends
    without a traceback."""
    import os
    import signal
    import subprocess
    import sys
    import time

    suite = tmp_path / "slow.yaml"
    suite.write_text(SMOKE.read_text().replace("substeps: 1", "substeps: 100").replace(
        "evaluation: {num_robots: 4, rollouts_per_robot: 1, rollout_s: 0.5",
        "evaluation: {num_robots: 16, rollouts_per_robot: 1, rollout_s: 15.0"))
    env = {**os.environ, "JAILER_BENCH_STOP_GRACE_S": "2"}
    proc = subprocess.Popen([sys.executable, "-m", "bench", "run", str(suite), "--out", str(tmp_path / "run")],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    for line in proc.stdout:
        if line.startswith("evaluating iteration 0"):
            break
    time.sleep(1.0)
    started = time.time()
    os.killpg(proc.pid, signal.SIGTERM)
    os.killpg(proc.pid, signal.SIGTERM)
    rest = proc.communicate(timeout=120)[0]
    assert proc.returncode == 130, rest
    assert "the stop took longer than 2 s: aborted" in rest and "Traceback" not in rest, rest
    assert time.time() - started < 30


@pytest.mark.slow
def test_the_work_after_a_stopped_loop_is_not_cut_by_the_grace_period(tmp_path):
    """The grace period times only the end of the training loop: a final evaluation of best.pt that
    takes longer than it (16 arms, 15 s rollouts: several times the 2 s grace) still runs to the end,
    and the run exits 0."""
    import os
    import signal
    import subprocess
    import sys
    import time

    suite = tmp_path / "long_final.yaml"
    suite.write_text(SMOKE.read_text().replace("max_env_steps: 1280", "max_env_steps: 100000000").replace(
        "eval_interval: 5", "eval_interval: 100000").replace(
        "evaluation: {num_robots: 4, rollouts_per_robot: 1, rollout_s: 0.5",
        "evaluation: {num_robots: 16, rollouts_per_robot: 1, rollout_s: 15.0"))
    out = tmp_path / "run"
    env = {**os.environ, "JAILER_BENCH_STOP_GRACE_S": "2"}
    proc = subprocess.Popen([sys.executable, "-m", "bench", "run", str(suite), "--out", str(out)], cwd=ROOT,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    for line in proc.stdout:
        if line.startswith("it "):
            break
    started = time.time()
    os.killpg(proc.pid, signal.SIGTERM)
    rest = proc.communicate(timeout=300)[0]
    assert proc.returncode == 0, rest
    assert time.time() - started > 2.0, "the final evaluation was shorter than the grace period: no test"
    assert "aborted" not in rest and "Traceback" not in rest, rest
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped_early"] is True and summary["final_evaluation"]["rollouts"] > 0


@pytest.mark.slow
def test_the_trainer_only_trains_and_checkpoints_and_schedules_its_hooks(tmp_path):
    """Trainer alone writes checkpoints and train_log.csv, nothing of evaluation or export; a hook
    runs before the first iteration, after each iteration it is due, once more at the end, and
    writes before each checkpoint."""
    suite, text = load_suite(SMOKE)
    calls: list[tuple[str, int]] = []

    class Recorder:
        def due(self, trainer):
            return trainer.state.iteration % 4 == 0

        def pending(self, trainer):
            return calls[-1] != ("run", trainer.state.iteration)

        def __call__(self, trainer):
            calls.append(("run", trainer.state.iteration))

        def write(self):
            calls.append(("write", -1))

        def resume(self, iteration):
            calls.append(("resume", iteration))

    out = tmp_path / "run"
    trainer = Trainer(suite, text, out, echo=lambda _: None)
    try:
        state = trainer.train(hooks=[Recorder()])
    finally:
        trainer.close()
    assert state.iteration == 10
    assert [c for c in calls if c[0] == "run"] == [("run", 0), ("run", 4), ("run", 8), ("run", 10)]
    assert calls.count(("write", -1)) == 3          # checkpoints at 5 and 10, and the final one
    assert {p.name for p in out.iterdir()} == {"suite.yaml", "checkpoints", "train_log.csv", "logs"}
    assert {p.name for p in (out / "checkpoints").iterdir()} == {"model_5.pt", "model_10.pt", "last.pt"}


def test_resume_accepts_a_comment_only_edit_of_the_suite(smoke_run, tmp_path, capsys):
    edited = tmp_path / "smoke.yaml"
    edited.write_text("# a comment added after training\n" + SMOKE.read_text().replace("seed: 7", "seed: 7   # same"))
    folder = tmp_path / "run"
    shutil.copytree(smoke_run, folder)
    shutil.copyfile(folder / "checkpoints" / "model_5.pt", folder / "checkpoints" / "last.pt")
    capsys.readouterr()
    assert main(["run", str(edited), "--out", str(folder), "--resume"]) == 0
    assert "at iteration 6" in capsys.readouterr().out


def test_resume_falls_back_to_the_newest_readable_checkpoint(smoke_run, tmp_path, capsys):
    """A last.pt cut short (a kill while an older version copied it) is skipped with a message."""
    folder = tmp_path / "run"
    shutil.copytree(smoke_run, folder)
    last = folder / "checkpoints" / "last.pt"
    last.write_bytes(last.read_bytes()[:1000])
    (folder / "checkpoints" / "model_10.pt").unlink()
    capsys.readouterr()
    assert main(["run", str(SMOKE), "--out", str(folder), "--resume"]) == 0
    out = capsys.readouterr().out
    assert "last.pt is not a readable checkpoint" in out and "at iteration 6" in out


@pytest.mark.slow
def test_a_stop_while_the_run_starts_is_held_and_still_exports(tmp_path):
    """SIGINT to the process group while ``python -m bench run`` is still importing its packages and
    starting its simulation workers (the signal is sent at once): no traceback; the run stops before
    its first iteration, exports and writes its summary, exit 0."""
    import signal

    text = SMOKE.read_text().replace("max_env_steps: 1280", "max_env_steps: 100000000").replace(
        "workers: 0", "workers: 2")
    suite = tmp_path / "long.yaml"
    suite.write_text(text)
    out = tmp_path / "run"
    proc = start_bench_run(suite, out)
    rest = signal_at_startup(proc, signal.SIGINT)   # the workers not yet started
    assert proc.returncode == 0, rest
    assert "Traceback" not in rest and "KeyboardInterrupt" not in rest, rest
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped_early"] is True and (out / "policy.pt").exists()


@pytest.mark.parametrize("loop", ["synchronous", "unlagged"])
def test_critic_warmup_trains_only_the_critic_then_ppo_goes_on(tmp_path, loop):
    """training.critic_warmup: in the first iterations the actor (mean and std) stays exactly as it
    started and the critic moves, at the warm-up's fixed learning rate; after them the actor trains
    and the rate restarts at ppo.learning_rate. So too in the unlagged overlapped loop, whose update
    runs the actor's and the critic's epochs apart (``ppo.policy_lag: 0``)."""
    from bench.suite import parse_suite

    text = SMOKE.read_text().replace("  max_env_steps: 1280\n", "  max_env_steps: 1280\n"
                                     "  critic_warmup: {iterations: 4, learning_rate: 0.002}\n")
    if loop == "unlagged":
        text = text.replace("overlap: false}", "overlap: true, policy_lag: 0, actor_update_threads: 1}"
                            ).replace("workers: 0", "workers: 2")
        assert "policy_lag: 0" in text
    suite = parse_suite(text)
    assert suite.training.critic_warmup.iterations == 4
    seen: list[tuple[int, dict, dict, float]] = []

    def parameters(module: torch.nn.Module) -> dict:
        return {k: v.clone() for k, v in module.state_dict().items() if not k.startswith("obs_normalizer")}

    class Snapshot:
        def due(self, trainer):
            return True

        def pending(self, trainer):
            return not seen or seen[-1][0] != trainer.state.iteration

        def __call__(self, trainer):
            alg = trainer.learner.alg
            seen.append((trainer.state.iteration, parameters(alg.actor), parameters(alg.critic), alg.learning_rate))

        def write(self):
            pass

        def resume(self, iteration):
            pass

    trainer = Trainer(suite, text, tmp_path / "run", echo=lambda _: None)
    try:
        trainer.train(hooks=[Snapshot()])
    finally:
        trainer.close()
    by_iteration = {it: (actor, critic, lr) for it, actor, critic, lr in seen}
    start_actor, start_critic, _ = by_iteration[0]
    for it in range(1, 5):
        actor, critic, lr = by_iteration[it]
        for key, value in start_actor.items():
            torch.testing.assert_close(actor[key], value, rtol=0, atol=0, msg=f"iteration {it}: {key}")
        assert any((critic[k] - v).abs().max() > 0 for k, v in start_critic.items())
        assert lr == (0.002 if it < 4 else suite.ppo.learning_rate)
    moved, _, _ = by_iteration[6]
    assert any((moved[k] - v).abs().max() > 0 for k, v in start_actor.items())


def test_finetuning_chains_goals_only_whatever_the_suite_restarts():
    """A real robot cannot be put back at a start: the fine-tuning suite zeroes every start share
    (home, IK, joint, branch and replay starts), so its rollouts chain as on the robot."""
    from bench.pipeline import finetune_settings
    from jailer.env.config import START_SHARE_FIELDS

    suite, _ = load_suite(ROOT / "suites" / "jaco_reach_distill.yaml")
    suite = suite.model_copy(update={"env": suite.env.model_copy(update={"start_replay_share": 0.2})})
    assert min(suite.env.start_shares[:2] + suite.env.start_shares[3:]) > 0.05
    tuned = finetune_settings(suite, ROOT / "results" / "policies" / "jaco_reach" / "best.pt", updates=4)
    assert all(getattr(tuned.env, name) == 0.0 for name in START_SHARE_FIELDS)
    assert len(tuned.env.start_shares) == len(START_SHARE_FIELDS) == 5
