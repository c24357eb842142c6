"""The evaluation protocol and the OSC baselines (paper, Appendix)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT

from bench.evaluate import TrialJob, _simulate, make_trials, run_jobs, run_trials, table_row, wilson_interval
from bench.suite import Baselines, ProtocolConfig
from jailer.controllers import make_controller
from jailer.sim import BulletWorld, TorqueWorld, solve_inverse_kinematics
from jailer.workspaces import PartialTorus

ROOT_POLICY = ROOT / "results" / "policies" / "jaco_reach" / "policy.pt"

R4 = PartialTorus(major_radius=0.45, minor_radius=0.30, angle_deg=180, center=(0, 0, 0.2755))
PROTOCOL = ProtocolConfig(trials=6, max_time_s=12.0, batch=3, workers=0)


@pytest.mark.parametrize("kind", ["osc_v", "osc_a"])
def test_osc_reaches_a_reachable_goal(jaco, kind):
    world = TorqueWorld(jaco, 2)
    try:
        home = world.read()
        goals = home.end_effector + np.array([[0.0, 0.15, 0.05], [-0.1, -0.1, -0.1]])
        controller = make_controller(kind, robot=jaco, gains=getattr(Baselines(), kind))
        result, _ = _simulate(world, controller, np.asarray(home.q), goals, PROTOCOL, 0.01)
        assert result["settled"].all()
        assert (result["final_error_m"] < 0.01).all(), result["final_error_m"]
        assert (result["completion_time_s"] > 0.2).all()
    finally:
        world.close()


class _Hold:
    """Commands zero joint velocity: the arm is already at rest."""

    control_mode = "velocity"

    def reset(self, state, goal):
        pass

    def command(self, state, goal, world):
        return np.zeros_like(state.q)


class _Sway(_Hold):
    """Swings joint 1 back and forth forever: never at rest."""

    def reset(self, state, goal):
        self.t = 0

    def command(self, state, goal, world):
        self.t += 1
        command = np.zeros_like(state.q)
        command[:, 0] = 0.3 * np.sign(np.sin(self.t * 0.01 * 2 * np.pi / 2.0))
        return command


def test_settling_detector_accepts_rest_and_rejects_a_moving_arm(jaco):
    world = BulletWorld(jaco, 2)
    try:
        q = world.read().q
        goals = world.read().end_effector
        still, _ = _simulate(world, _Hold(), q, goals, PROTOCOL, 0.01)
        assert still["settled"].all()
        assert np.allclose(still["settle_time_s"], PROTOCOL.settle_hold_s, atol=0.02)
        assert (still["final_error_m"] < 1e-3).all() and np.allclose(still["completion_time_s"], 0.0)
        moving, _ = _simulate(world, _Sway(), q, goals, PROTOCOL, 0.01)
        assert not moving["settled"].any()
        assert np.allclose(moving["settle_time_s"], PROTOCOL.max_time_s)
    finally:
        world.close()


class _NeverRetires:
    """A world mixin whose robots stay in the simulation after their trial ended."""

    def retire(self, ids):
        pass


@pytest.mark.parametrize("kind", ["policy", "osc_a", "avoid"])
def test_retiring_settled_arms_leaves_every_trial_as_it_was(jaco, kind):
    """Arms whose trial settled leave the simulation; the others' trials, contacts included, come
    out the same to the bit as with every arm simulated to the end (the reaching policy in a
    position-controlled world, OSC-A in a torque-controlled one, both running into obstacles; and the
    avoidance controller: it and the policy compute their commands for the live arms only)."""
    from bench.suite import load_suite
    from jailer.sim import ObstacleBodies

    cfg = load_suite(ROOT / "suites" / "jaco_obstacles.yaml")[0].obstacles
    trials = make_trials(jaco, R4, 6, 12, cfg, 3, R4)
    protocol = ProtocolConfig(trials=6, max_time_s=6.0, batch=6, workers=0)
    base = TorqueWorld if kind == "osc_a" else BulletWorld
    params = {"policy": {"policy_file": str(ROOT_POLICY)}, "osc_a": {"gains": Baselines().osc_a},
              "avoid": {"gains": Baselines().avoid}}[kind]
    outcomes = []
    for world_class in (base, type("Kept", (_NeverRetires, base), {})):
        world = world_class(jaco, 6, spacing=3.0, geometry="collision", link_spheres=True,
                            obstacles=ObstacleBodies(3, cfg.radius, cfg.friction))
        try:
            world.set_obstacles(np.arange(6), trials.obstacles, trials.obstacle_active)
            outcomes.append(_simulate(world, make_controller(kind, robot=jaco, **params), trials.start_q,
                                      trials.goals, protocol, 0.01))
        finally:
            world.close()
    (retired, retired_events), (kept, kept_events) = outcomes
    settle = retired["settle_time_s"]
    assert retired["settled"].any() and settle.min() < settle.max(), settle
    if kind != "avoid":                                 # the avoidance controller keeps clear of them
        assert retired["collided"].any(), "no contact: the trials do not test the contact record"
    for name, column in kept.items():
        np.testing.assert_array_equal(retired[name], column, err_msg=name)
    np.testing.assert_array_equal(retired_events, kept_events)


def test_a_retired_arm_stands_still_until_it_is_reset(jaco):
    world = BulletWorld(jaco, 2)
    try:
        start = world.read()
        command = np.full((2, jaco.num_joints), 0.5)
        world.retire(np.array([0]))
        for _ in range(50):
            state = world.step(command)
        np.testing.assert_array_equal(state.q[0], start.q[0])
        assert np.abs(state.q[1] - start.q[1]).max() > 0.2
        world.reset(np.arange(2), start.q)
        for _ in range(50):
            state = world.step(command)
        assert not world.retired.any()
        np.testing.assert_allclose(state.q[0], state.q[1], atol=1e-9)
        assert np.abs(state.q[0] - start.q[0]).max() > 0.2
    finally:
        world.close()


def test_inverse_kinematics_places_r4_starts(jaco):
    rng = np.random.default_rng(11)
    targets = R4.sample(rng, 40)
    world = BulletWorld(jaco, 40)
    try:
        q, residual = solve_inverse_kinematics(world, targets, rng)
        assert (residual < 1e-3).all()
        np.testing.assert_allclose(world.read().end_effector, targets, atol=1e-3)
        lower, upper = np.asarray(jaco.joint_lower), np.asarray(jaco.joint_upper)
        assert np.all((q >= lower - 1e-9) & (q <= upper + 1e-9))
    finally:
        world.close()


def test_trials_are_paired_and_independent_of_batching(jaco):
    a = make_trials(jaco, R4, 6, seed=3)
    b = make_trials(jaco, R4, 6, seed=3)
    np.testing.assert_array_equal(a.goals, b.goals)
    np.testing.assert_array_equal(a.start_q, b.start_q)
    assert not np.array_equal(a.goals, make_trials(jaco, R4, 6, seed=4).goals)
    params = {"gains": Baselines().osc_a}
    serial = run_trials(jaco, "osc_a", params, a, PROTOCOL)
    parallel = run_trials(jaco, "osc_a", params, a, PROTOCOL.model_copy(update={"workers": 2, "batch": 2}))
    pd.testing.assert_frame_equal(serial.frame, parallel.frame)
    pd.testing.assert_frame_equal(serial.contact_events, parallel.contact_events)


def test_one_pool_for_several_rows_gives_each_rows_own_numbers(jaco):
    """Table rows run as jobs of one pool (their batches interleaved over the workers) give the
    frames that each row's own run_trials gives."""
    trials = make_trials(jaco, R4, 4, seed=5)
    protocol = PROTOCOL.model_copy(update={"batch": 2})
    jobs = [TrialJob(jaco, "osc_a", {"gains": Baselines().osc_a}, trials, protocol),
            TrialJob(jaco, "osc_v", {"gains": Baselines().osc_v}, trials, protocol)]
    calls = []
    pooled = run_jobs(jobs, workers=2, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(k, 4) for k in range(1, 5)]
    for job, result in zip(jobs, pooled):
        alone = run_trials(job.robot, job.kind, job.params, job.trials, protocol)
        pd.testing.assert_frame_equal(result.frame, alone.frame)
        assert result.worker_s > 0


def test_table_row_and_wilson_interval():
    frame = pd.DataFrame({"success": [True, True, False, True], "final_error_cm": [0.2, 0.4, 3.0, 0.6],
                          "completion_time_s": [10.0, 12.0, np.nan, 14.0], "settled": [True] * 4})
    row = table_row(frame)
    assert row["success_at_1cm"] == 0.75 and row["avg_error_cm"] == pytest.approx(1.05)
    assert row["completion_time_mean_s"] == 12.0 and row["completion_time_std_s"] == pytest.approx(2.0)
    low, high = wilson_interval(965, 1000)
    assert low == pytest.approx(0.9520, abs=5e-4) and high == pytest.approx(0.9749, abs=5e-4)


@pytest.mark.parametrize(("successes", "n", "low", "high"), [
    # Wilson score intervals without continuity correction (Newcombe 1998, Table I: 81/263, 15/148, 0/20,
    # 1/29).
    (81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605), (0, 20, 0.0, 0.1611), (1, 29, 0.0061, 0.1718),
    (10, 10, 0.7225, 1.0),
])
def test_wilson_interval_matches_published_values(successes, n, low, high):
    assert wilson_interval(successes, n) == pytest.approx((low, high), abs=1e-4)
    assert all(np.isnan(wilson_interval(0, 0)))


def test_evaluation_trials_are_logged_to_mcap(jaco, tmp_path):
    from bench.logging import inspect, to_dataframe

    trials = make_trials(jaco, R4, 4, seed=5)
    protocol = PROTOCOL.model_copy(update={"batch": 2, "max_time_s": 3.0})
    frame = run_trials(jaco, "osc_a", {"gains": Baselines().osc_a}, trials, protocol, log_dir=tmp_path,
                       suite_text="name: test\n", region=4).frame
    files = sorted(tmp_path.glob("osc_a-trials-*.mcap"))
    assert [f.name for f in files] == ["osc_a-trials-0000-0001.mcap", "osc_a-trials-0002-0003.mcap"]
    logged = to_dataframe(files[1])
    assert sorted(logged["rollout"].unique()) == [2, 3]
    assert inspect(files[1])["status"] == "complete"
    for trial in (2, 3):
        end_step = round(frame.loc[trial, "settle_time_s"] / 0.01)
        row = logged[(logged["rollout"] == trial) & (logged["step"] == end_step)]
        assert row["error"].iloc[0] * 100 == pytest.approx(frame.loc[trial, "final_error_cm"], abs=1e-4)
        assert row["done"].iloc[0]
    assert logged["done"].sum() == 2


def test_sequential_evaluation_scores_the_committed_policy_and_feels_the_mismatch(monkeypatch, tmp_path):
    """The robots table's protocol: sequential goals from home; the deployment interface changes
    the numbers; missing policies are skipped and the table names our rows as simulated."""
    from conftest import ROOT

    from bench import tables
    from bench.evaluate import sequential_evaluation
    from bench.project import Project
    from bench.suite import load_suite

    policy = ROOT / "results" / "policies" / "jaco_reach" / "policy.pt"
    ideal_suite, _ = load_suite(ROOT / "suites" / "jaco_reach.yaml")
    mismatch_suite, _ = load_suite(ROOT / "suites" / "jaco_reach_deployment.yaml")
    ideal = sequential_evaluation(ideal_suite, policy, 4, 2, seed=5)
    again = sequential_evaluation(ideal_suite, policy, 4, 2, seed=5)
    mismatch = sequential_evaluation(mismatch_suite, policy, 4, 2, seed=5)
    assert ideal["rollouts"] == mismatch["rollouts"] == 8
    assert ideal == again
    # The suite's training starts (10 % home, 30 % IK) play no part: each goal starts where the last ended.
    assert ideal_suite.env.start_home_share > 0
    chained = ideal_suite.model_copy(update={"env": ideal_suite.env.model_copy(
        update={"start_home_share": 0.0, "start_random_share": 0.0})})
    assert sequential_evaluation(chained, policy, 4, 2, seed=5) == ideal
    assert ideal["mean_error_cm"] < 3.0                        # the committed policy reaches R4 goals
    assert mismatch["mean_error_cm"] != ideal["mean_error_cm"]

    monkeypatch.setattr(tables, "SEQUENTIAL_ROBOTS", 2)
    monkeypatch.setattr(tables, "ROBOT_ROWS", (
        tables.RobotRow("Jaco, torus R4", "suites/jaco_reach.yaml", "results/policies/jaco_reach/policy.pt", "ideal",
                        0.4, None, "Table I"),
        tables.RobotRow("Baxter", "suites/baxter_box.yaml", "results/policies/no_such_run/policy.pt", "ideal",
                        0.9, 0.6, "real Baxter"),
    ))
    skipped = []
    project = Project.at(ROOT)
    rows = tables.robot_rows(project, 1, echo=skipped.append)
    assert len(rows) == 1 and rows[0]["goals"] == 2 and any("skipped: Baxter" in line for line in skipped)
    tables.write_robot_table(project, rows, tmp_path)
    frame = pd.read_csv(tmp_path / "table_robots.csv")
    assert frame.loc[0, "paper_error_cm"] == 0.4 and frame.loc[0, "setting"] == "ideal"
    assert "SIMULATED" in (tmp_path / "table_robots.md").read_text()
    # An unchanged suite and policy reuse their row, even when a reset added a goal to its count.
    lines = []
    again = tables.robot_rows(project, 1, echo=lines.append, previous=frame.assign(goals=frame["goals"] + 1))
    assert any("row reused" in line for line in lines) and again[0]["avg_error_cm"] == rows[0]["avg_error_cm"]
    # A position row's median and success are its position's; a table written before those columns is not reused.
    assert rows[0]["position_median_error_cm"] == rows[0]["median_error_cm"]
    assert np.isnan(rows[0]["orientation_median_error_deg"])
    lines = []
    tables.robot_rows(project, 1, echo=lines.append, previous=frame.drop(columns=["position_median_error_cm"]))
    assert not any("row reused" in line for line in lines)


def test_azimuth_offset_shows_the_policy_the_trial_turned_into_its_region(jaco):
    """The turned view equals what the policy would see of the arm really turned about z by −φ:
    the base joint's angle shifted and the goal turned (every other input unchanged)."""
    from jailer.controllers import PolicyController
    from jailer.env import ObservationInputs, observation_terms, observe

    policy = ROOT_POLICY
    world = BulletWorld(jaco, 2, spacing=0.0)
    try:
        q = np.tile(np.asarray(jaco.home), (2, 1))
        q[:, 0] += [2.6, -2.9]                              # the arms point far outside ±90°
        state = world.reset(np.arange(2), q)
        goal = np.array([[-0.40, 0.20, 0.30], [-0.35, -0.30, 0.25]])
        controller = PolicyController(jaco, policy, azimuth_offset=True)
        controller.reset(state, goal)
        seen_state, seen_goal = controller._turned(state, goal, controller.offset)
        turned = q.copy()
        turned[:, 0] -= jaco.base_yaw[1] * controller.offset
        real = world.reset(np.arange(2), turned)
        np.testing.assert_allclose(seen_state.end_effector, real.end_effector, atol=1e-6)
        terms = observation_terms(jaco)
        np.testing.assert_allclose(observe(terms, ObservationInputs(seen_state, seen_goal)),
                                   observe(terms, ObservationInputs(real, seen_goal)), atol=1e-6)
        azimuths = np.degrees(np.arctan2(np.stack([real.end_effector[:, 1], seen_goal[:, 1]]),
                                         np.stack([real.end_effector[:, 0], seen_goal[:, 0]])))
        assert (np.abs(azimuths) <= 90).all()               # start and goal inside the 180° region
    finally:
        world.close()


def test_azimuth_offset_lets_the_180_degree_policy_reach_behind_the_arm(jaco):
    """The Jaco's symmetry: trials centred at 180° of azimuth (starts turned postures of the
    region's centre) are the same trials as at 0°, rotated. With the offset the 180° policy ends
    them as it ends the 0° ones; without it they lie outside what it was trained on."""
    protocol = ProtocolConfig(trials=6, max_time_s=20.0, batch=6, workers=0)
    errors = {}
    for heading, offset in ((0, False), (180, True), (180, False)):
        region = PartialTorus(major_radius=0.45, minor_radius=0.2, angle_deg=40, center=(0, 0, 0.2755),
                              heading_deg=heading)
        trials = make_trials(jaco, region, 6, seed=5, turned_starts=True)
        params = {"policy_file": str(ROOT_POLICY), "azimuth_offset": offset}
        errors[heading, offset] = run_trials(jaco, "policy", params, trials, protocol).frame["final_error_cm"].to_numpy()
    np.testing.assert_allclose(errors[180, True], errors[0, False], atol=0.25)   # float32 rounding differs
    assert np.median(errors[0, False]) < 1.0 and np.median(errors[180, False]) > 20.0


def _worker_view(_: int) -> tuple[int, int, bool]:
    import os
    import signal

    return os.getpid(), os.getpgrp(), signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_protocol_workers_leave_the_group_signals_to_the_run_and_still_end_with_the_pool():
    """A SIGTERM to the run's process group must not reach the protocol workers (the run stops
    them), yet they must keep SIGTERM's default action, which the pool's exit uses to end them:
    workers that ignored it hung a training run at the pool's exit."""
    import multiprocessing as mp
    import os

    from jailer.processes import leave_stop_signals_to_parent

    with mp.get_context("spawn").Pool(2, initializer=leave_stop_signals_to_parent) as pool:
        seen = pool.map(_worker_view, range(8), chunksize=1)
    assert all(group == pid and group != os.getpgrp() for pid, group, _ in seen)
    assert all(default for _, _, default in seen)


def test_a_pool_ended_while_its_workers_start_ends_them():
    """A stop right after a protocol pool was made (a Ctrl-C in the first second of ``bench tables``, a
    stop during a run's Table II) ends it while its workers still start with the stop signals blocked:
    the pool's SIGTERM to them was dropped with the held ones, and its exit waited for them forever."""
    import threading

    from jailer.processes import stop_signal_pool

    for _ in range(3):
        ended = threading.Event()

        def end_at_once(ended=ended) -> None:
            with stop_signal_pool(2):
                pass
            ended.set()

        threading.Thread(target=end_at_once, daemon=True).start()
        assert ended.wait(60)


def test_stop_signals_are_only_recorded_in_the_block_and_the_handlers_come_back():
    """An ensemble's members and its Table II look at the recorded list; a signal held before the
    block comes first, and the caller's handlers are back after it."""
    import signal

    from jailer.processes import stop_signals_recorded

    seen: list[int] = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))
    try:
        with stop_signals_recorded([signal.SIGINT]) as stops:
            signal.raise_signal(signal.SIGTERM)
            assert stops == [signal.SIGINT, signal.SIGTERM] and not seen
        signal.raise_signal(signal.SIGTERM)
        assert seen == [signal.SIGTERM] and stops == [signal.SIGINT, signal.SIGTERM]
    finally:
        signal.signal(signal.SIGTERM, previous)

@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_bench_eval_stopped_through_its_group_ends_its_workers_and_writes_nothing(tmp_path, signame):
    """Ctrl-C or SIGTERM to the group of ``bench eval`` while its protocol pool works, twice (as
    ``timeout`` signals the command, then its group): it exits 130 with one line, its workers end
    with it and no CSV is written. A SIGTERM used to kill the command at once, its workers running
    on as orphans; a second stop while the pool ended left them so too."""
    import os
    import signal
    import subprocess
    import sys

    from conftest import wait_until_groups_end

    proc = subprocess.Popen([sys.executable, "-m", "bench", "eval", "suites/jaco_reach.yaml", "--controller", "osc_a",
                             "--trials", "100", "--out", str(tmp_path)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    seen, loaded = [], 0
    for line in proc.stdout:          # the command's own pybullet line, then each worker's
        seen.append(line)
        loaded += line.startswith("pybullet build time")
        if loaded == 3:
            break
    workers = [int(pid) for task in Path(f"/proc/{proc.pid}/task").iterdir()
               for pid in (task / "children").read_text().split()]
    for _ in range(2):
        os.killpg(proc.pid, getattr(signal, signame))
    out = "".join(seen) + proc.communicate(timeout=120)[0]
    assert proc.returncode == 130, out
    assert "interrupted" in out and "Traceback" not in out, out
    assert wait_until_groups_end([proc.pid, *workers]) == []
    assert not list(tmp_path.iterdir())


def test_sequential_command_on_a_position_suite_reports_the_tail(tmp_path, capsys):
    """``bench sequential`` on a position suite: one row per goal and the line's tail figures."""
    from bench.cli import main

    policy = ROOT / "results" / "policies" / "jaco_reach" / "policy.pt"
    assert main(["sequential", str(ROOT / "suites" / "jaco_reach.yaml"), "--policy", str(policy), "--robots", "3",
                 "--goals", "2", "--seed", "9", "--out", str(tmp_path)]) == 0
    frame = pd.read_csv(tmp_path / "jaco_reach-sequential-seed9.csv")
    assert list(frame.columns) == ["goal", "final_error_cm"] and len(frame) == 6
    errors = frame["final_error_cm"].to_numpy()
    line = capsys.readouterr().out
    assert f"p99 {np.percentile(errors, 99):.2f} cm, {int(np.sum(errors > 5))} above 5 cm" in line
    assert f"{np.mean(errors < 1):.1%} within 1 cm" in line and "orientation" not in line
