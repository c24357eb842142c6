"""Obstacles: the vectors d_i against hand-computed geometry, the penalty, placement, transfer by
widening, and contact measured in pybullet."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest
import torch
from conftest import ROOT, jaco_one_sphere_per_link
from tensordict import TensorDict

from bench.cli import main
from bench.evaluate import ContactEvents, contact_event_frame
from jailer.obstacles import (
    ObstacleConfig,
    ObstaclePlacementError,
    crosses_segment,
    link_obstacle_vectors,
    nearest_obstacles,
    observed_centers,
    observed_vectors,
    obstacle_penalty,
    place_obstacles,
    proximity_vectors,
    segment_distance,
)
from jailer.policy import LayerwiseMLPModel, hidden_widths, widen_hidden, widen_inputs
from jailer.sim import BulletWorld, ObstacleBodies
from jailer.workspaces import PartialTorus

R4 = PartialTorus(major_radius=0.45, minor_radius=0.30, angle_deg=180, center=(0, 0, 0.2755))


def _vectors(link_center, link_radius, obstacle_centers, obstacle_radius=0.08, active=None):
    centers = np.asarray(obstacle_centers, dtype=float).reshape(1, -1, 3)
    active = np.ones(centers.shape[:2], bool) if active is None else np.asarray(active).reshape(1, -1)
    d, gap = link_obstacle_vectors(np.asarray(link_center, float).reshape(1, 1, 3), np.array([link_radius]),
                                   centers, obstacle_radius, active)
    return d[0, 0], gap[0, 0]


def test_link_obstacle_vector_far_touching_and_inside():
    # Link sphere r = 5 cm at the origin, obstacle r = 8 cm on +x: surfaces at x = 0.05 and x = c − 0.08.
    d, gap = _vectors((0, 0, 0), 0.05, [(0.20, 0, 0)])
    np.testing.assert_allclose(d, [0.07, 0, 0], atol=1e-12)
    assert gap == pytest.approx(0.07)
    d, gap = _vectors((0, 0, 0), 0.05, [(0.13, 0, 0)])
    np.testing.assert_allclose(d, [0, 0, 0], atol=1e-12)
    assert gap == pytest.approx(0.0, abs=1e-12)
    d, gap = _vectors((0, 0, 0), 0.05, [(0.10, 0, 0)])  # 3 cm of overlap: d points away, length = depth
    np.testing.assert_allclose(d, [-0.03, 0, 0], atol=1e-12)
    assert gap == pytest.approx(-0.03)
    # Off-axis: obstacle at (0.3, 0.4, 0) is 0.5 m away; gap 0.37 along (0.6, 0.8, 0).
    d, gap = _vectors((0, 0, 0), 0.05, [(0.3, 0.4, 0)])
    np.testing.assert_allclose(d, [0.37 * 0.6, 0.37 * 0.8, 0], atol=1e-12)


def test_nearest_active_obstacle_is_chosen_and_inactive_ones_ignored():
    d, gap = _vectors((0, 0, 0), 0.05, [(0.5, 0, 0), (0, 0.2, 0)])
    np.testing.assert_allclose(d, [0, 0.07, 0], atol=1e-12)
    d, gap = _vectors((0, 0, 0), 0.05, [(0.5, 0, 0), (0, 0.2, 0)], active=[True, False])
    np.testing.assert_allclose(d, [0.37, 0, 0], atol=1e-12)
    d, gap = _vectors((0, 0, 0), 0.05, [(0.5, 0, 0)], active=[False])
    assert np.isinf(gap)


def test_observed_vectors_are_clamped_with_their_direction_and_padded_without_obstacles():
    d = np.array([[[0.6, 0.8, 0.0], [0.01, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    gap = np.array([[1.0, 0.01, np.inf]])
    seen = observed_vectors(d, gap, 0.3)
    np.testing.assert_allclose(seen[0, 0], [0.18, 0.24, 0.0])
    np.testing.assert_allclose(seen[0, 1], [0.01, 0.0, 0.0])
    np.testing.assert_allclose(seen[0, 2], [0.0, 0.0, 0.3])


def test_penalty_is_the_papers_outside_and_grows_inside():
    gap = np.array([0.10, 0.05, 0.025, 0.0, -0.02])
    np.testing.assert_allclose(obstacle_penalty(gap, 0.05), [0.0, 0.0, 0.5, 1.0, 1.4])


def test_placement_keeps_the_clearance_from_start_goal_and_arm():
    cfg = ObstacleConfig()
    rng = np.random.default_rng(0)
    n = 2000
    starts, goals = R4.sample(rng, n), R4.sample(rng, n)
    spheres = R4.sample(rng, n * 2).reshape(n, 2, 3)
    radii = np.array([0.05, 0.04])
    counts = rng.integers(1, 4, size=n)
    centers, active = place_obstacles(rng, cfg, R4, counts, starts, goals, spheres, radii)
    assert active.sum(axis=1).tolist() == counts.tolist()
    c = centers[active]
    owner = np.repeat(np.arange(n), counts)
    reach = cfg.radius + cfg.clearance
    assert (np.linalg.norm(c - starts[owner], axis=-1) >= reach).all()
    assert (np.linalg.norm(c - goals[owner], axis=-1) >= reach).all()
    gaps = np.linalg.norm(c[:, None] - spheres[owner], axis=-1) - radii
    assert (gaps >= reach).all()
    assert R4.contains(c).all()
    # Without the rule some draws would have been too close: the rule did something.
    unchecked = R4.sample(np.random.default_rng(1), n)
    assert (np.linalg.norm(unchecked - goals, axis=-1) < reach).any()


def test_impossible_placement_raises_instead_of_looping():
    cfg = ObstacleConfig(clearance=2.0, max_attempts=20)
    rng = np.random.default_rng(0)
    with pytest.raises(ObstaclePlacementError, match="clearance"):
        place_obstacles(rng, cfg, R4, np.full(4, 1), R4.sample(rng, 4), R4.sample(rng, 4))


def test_suite_with_unmeetable_clearance_is_rejected(tmp_path, capsys):
    text = (ROOT / "suites" / "jaco_obstacles.yaml").read_text().replace("clearance: 0.05", "clearance: 1.5")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "obstacles" in err and str(bad) in err


def _actor(obs_dim: int, hidden_dims=(128, 128, 128)) -> LayerwiseMLPModel:
    obs = TensorDict({"policy": torch.zeros(1, obs_dim)}, batch_size=[1])
    return LayerwiseMLPModel(obs, {"actor": ["policy"]}, "actor", 6, hidden_dims=hidden_dims, obs_normalization=True,
                             distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.5})


def test_widened_policy_acts_like_the_reaching_policy():
    state = torch.load(ROOT / "results" / "policies" / "jaco_reach" / "best.pt", weights_only=False)["actor_state_dict"]
    original, widened = _actor(18), _actor(36)
    original.load_state_dict(state)
    widened.load_state_dict(widen_inputs(state, 18, 0.1))
    original.eval(), widened.eval()
    base = torch.randn(64, 18)
    for extra in (torch.full((64, 18), 0.3), torch.randn(64, 18) * 0.1):
        with torch.no_grad():
            a = original(TensorDict({"policy": base}, batch_size=[64]))
            b = widened(TensorDict({"policy": torch.cat([base, extra], dim=1)}, batch_size=[64]))
        torch.testing.assert_close(a, b)
    # The widened layer is not frozen at zero: a gradient reaches the new weights.
    out = widened(TensorDict({"policy": torch.cat([base, torch.randn(64, 18)], dim=1)}, batch_size=[64]))
    out.sum().backward()
    assert widened.mlp[0].weight.grad[:, 18:].abs().sum() > 0


def test_wider_hidden_layers_start_as_the_reaching_policy_and_train():
    state = torch.load(ROOT / "results" / "policies" / "jaco_reach" / "best.pt", weights_only=False)["actor_state_dict"]
    state = widen_inputs(state, 18, 0.1)
    original, wider = _actor(36), _actor(36, (256, 192, 256))
    original.load_state_dict(state)
    wide_state = widen_hidden(state, (256, 192, 256), torch.Generator().manual_seed(0))
    assert hidden_widths(wide_state) == (256, 192, 256)
    wider.load_state_dict(wide_state)
    original.eval(), wider.eval()
    x = TensorDict({"policy": torch.randn(64, 36)}, batch_size=[64])
    with torch.no_grad():
        torch.testing.assert_close(original(x), wider(x))
    # The new units are active, so their outgoing weights learn; all of the first layer's new rows differ.
    wider(x).sum().backward()
    assert wider.mlp[6].weight.grad[:, 128:].abs().min(dim=0).values.gt(0).all()
    assert (wide_state["mlp.0.weight"][128:].abs().sum(dim=1) > 0).all()
    with pytest.raises(ValueError, match="do not widen"):
        widen_hidden(state, (64, 128, 128), torch.Generator())


def test_contact_events_aggregate_known_forces():
    events = ContactEvents(2)
    touching = [[False, True], [True, True], [True, False], [False, False], [True, False]]
    normal = [[0, 4.0], [2.0, 6.0], [3.0, 0], [0, 0], [1.0, 0]]
    tangential = [[0, 1.0], [1.0, 2.0], [4.0, 0], [0, 0], [1.0, 0]]
    for t, (on, fn, ft) in enumerate(zip(touching, normal, tangential), start=1):
        events.update(t, np.array(on), np.array(fn), np.array(ft))
    events.finish()
    frame = contact_event_frame(events.table(), dt=0.01).sort_values(["trial", "start_s"]).reset_index(drop=True)
    assert frame["trial"].tolist() == [0, 0, 1]
    assert frame["periods"].tolist() == [2, 1, 2]
    np.testing.assert_allclose(frame["normal_force_sum_n"], [5.0, 1.0, 10.0])
    np.testing.assert_allclose(frame["force_ratio"], [5.0 / 5.0, 1.0, 10.0 / 3.0])
    np.testing.assert_allclose(frame["start_s"], [0.02, 0.05, 0.01])
    assert events.contact_steps.tolist() == [3, 2]


def test_contact_with_a_static_obstacle_is_measured_and_obeys_coulomb(jaco):
    ratios = {}
    for friction in (1.0, 0.5):
        world = BulletWorld(jaco, 2, geometry="collision", spacing=3.0, link_spheres=True,
                            obstacles=ObstacleBodies(slots=1, radius=0.08, friction=friction))
        try:
            spheres = world.read().link_spheres
            centers = np.zeros((2, 1, 3))
            centers[0, 0] = spheres[0, 2] + [0.0, 0.0, 0.11]   # overlapping the forearm of robot 0
            world.set_obstacles(np.arange(2), centers, np.array([[True], [False]]))
            normal = tangential = 0.0
            touched = np.zeros(2, bool)
            for _ in range(100):
                world.step(np.tile([0.0, 0.0, 0.3, 0.0, 0.0, 0.0], (2, 1)))
                touched |= world.contact.touching
                normal += world.contact.normal[0]
                tangential += world.contact.tangential[0]
                assert world.contact.normal[1] == 0.0
        finally:
            world.close()
        assert touched.tolist() == [True, False]
        assert normal > 0 and tangential > 0
        ratios[friction] = normal / tangential
    # |F_t| ≤ μ F_n at every contact point, and Bullet's μ is the product of the two bodies' (1 · friction).
    assert ratios[1.0] >= 1.0 - 1e-6
    assert ratios[0.5] >= 2.0 - 1e-6


def test_eval_with_obstacles_needs_an_obstacle_suite(capsys):
    assert main(["eval", str(ROOT / "suites" / "jaco_reach.yaml"), "--controller", "osc_a", "--obstacles", "1"]) == 2
    assert "obstacles" in capsys.readouterr().err


def test_logged_obstacle_trials_replay_with_spheres_vectors_and_contacts(tmp_path):
    from bench.evaluate import obstacle_trials, run_trials
    from bench.logging.reader import read_log
    from bench.replay import replay, rrd_entities
    from bench.suite import load_suite
    from jailer.robots import get_robot

    suite, text = load_suite(ROOT / "suites" / "jaco_obstacles.yaml")
    trials = obstacle_trials(suite, 3, 4)
    protocol = suite.protocol.model_copy(update={"workers": 0, "batch": 4, "max_time_s": 2.0})
    frame = run_trials(get_robot("jaco"), "policy", {"policy_file": str(ROOT / "results/policies/jaco_reach/policy.pt")},
                       trials, protocol, log_dir=tmp_path, suite_text=text, region=4).frame
    path = next(tmp_path.glob("*.mcap"))
    log = read_log(path)[0]
    assert log.obstacles.shape[1:] == (4, 3, 4) and np.allclose(log.obstacles[0, :, :, :3], trials.obstacles)
    spheres = len(get_robot("jaco").link_spheres)
    assert log.link_spheres.shape[1:] == (4, spheres, 4) and log.link_obstacle_vectors.shape[1:] == (4, spheres, 3)
    touching = np.isfinite(log.contact_points).all(axis=-1)
    assert touching.any(axis=0).tolist() == frame["collided"].tolist()
    robot = int(np.argmax(frame["collided"])) if frame["collided"].any() else 0
    entities = rrd_entities(replay(path, robot_index=robot, save=tmp_path / "out.rrd"))
    for name in ("obstacles", "link_spheres", "link_obstacle_vectors", "contacts"):
        assert f"/robot_{robot}/{name}" in entities


def test_an_obstacle_policy_runs_the_obstacle_free_protocol(tmp_path, capsys):
    """``bench eval`` of an obstacle suite without ``--obstacles``, and the sweep's evaluation of an
    obstacle suite's run (Table I trials, then Table II): the policy's d_i read 'no obstacle'."""
    import shutil

    import pandas as pd

    from bench.sweep import eval_task

    suite = str(ROOT / "suites" / "smoke_obstacles.yaml")
    # The paper-setting policy: the smoke suite gives the d_i inputs only (36), as it was trained with.
    policy = ROOT / "results" / "policies" / "jaco_obstacles_paper" / "policy.pt"
    assert main(["eval", suite, "--controller", "policy", "--policy", str(policy), "--trials", "2",
                 "--out", str(tmp_path / "eval")]) == 0
    assert "policy on 2 trials of R2" in capsys.readouterr().out
    frame = pd.read_csv(tmp_path / "eval" / "smoke_obstacles-policy.csv")
    assert len(frame) == 2 and frame["final_error_cm"].notna().all() and not frame["collided"].any()
    run = tmp_path / "run"
    run.mkdir()
    shutil.copyfile(policy, run / "policy.pt")
    result = eval_task(suite, str(run), str(tmp_path / "sweep" / "smoke_obstacles-s7.csv"), 2)
    assert result["table1"]["trials"] == 2
    assert [row["obstacles"] for row in result["table2"]] == [1, 3]


# --- issue 14: blocking placement, penetration, nearest-obstacle inputs ---------------------------

def test_blocking_placement_crosses_the_segment_and_keeps_the_clearance():
    """Many seeded draws: every obstacle keeps the clearance from start, goal and arm; a blocking
    obstacle lies within blocking_offset of the segment, at a fraction in blocking_t, so its sphere
    crosses it; where every candidate keeps the clearance (segments of 0.52 m and more, no arm), every
    blocking slot is one; and without a blocking slot the placement is the paper's, draw for draw."""
    cfg = ObstacleConfig(blocking_share=1.0)
    rng = np.random.default_rng(3)
    n = 3000
    starts, goals = R4.sample(rng, n), R4.sample(rng, n)
    counts = rng.integers(1, 4, size=n)
    reach = cfg.radius + cfg.clearance
    centers, active = place_obstacles(np.random.default_rng(4), cfg, R4, counts, starts, goals)
    c = centers[active]
    owner = np.repeat(np.arange(n), counts)
    assert (np.linalg.norm(c - starts[owner], axis=-1) >= reach).all()
    assert (np.linalg.norm(c - goals[owner], axis=-1) >= reach).all()
    long = np.linalg.norm(goals - starts, axis=-1) >= 2 * reach / (1 - 2 * cfg.blocking_t[0])
    assert long.sum() > 1000
    sel = active & long[:, None]
    distance = segment_distance(centers, starts, goals)
    assert (distance[sel] <= cfg.blocking_offset + 1e-12).all()
    assert crosses_segment(centers, cfg.radius, starts, goals)[sel].all()
    axis = goals - starts
    t = np.sum((centers - starts[:, None]) * axis[:, None], axis=-1) / np.sum(axis * axis, axis=-1)[:, None]
    assert (t[sel] >= cfg.blocking_t[0] - 1e-9).all() and (t[sel] <= cfg.blocking_t[1] + 1e-9).all()
    # With the arm's link spheres some candidates fail the clearance; those slots fall back, but
    # most long segments are still blocked and the clearance from every link sphere holds.
    spheres = R4.sample(rng, n * 2).reshape(n, 2, 3)
    radii = np.array([0.05, 0.04])
    centers, active = place_obstacles(np.random.default_rng(5), cfg, R4, counts, starts, goals, spheres,
                                      radii)
    gaps = np.linalg.norm(centers[active][:, None] - spheres[owner], axis=-1) - radii
    assert (gaps >= reach).all()
    assert crosses_segment(centers, cfg.radius, starts, goals)[active & long[:, None]].mean() > 0.9
    # Half the slots blocking: about half of the long segments' obstacles cross them.
    half, _ = place_obstacles(np.random.default_rng(6), ObstacleConfig(blocking_share=0.5), R4, counts,
                              starts, goals)
    assert 0.45 < crosses_segment(half, cfg.radius, starts, goals)[active & long[:, None]].mean() < 0.65
    # No blocking slot (share 0, or an explicit mask without one): the paper's placement exactly.
    paper = place_obstacles(np.random.default_rng(7), ObstacleConfig(), R4, counts, starts, goals)
    masked = place_obstacles(np.random.default_rng(7), cfg, R4, counts, starts, goals,
                             blocking=np.zeros((n, 3), bool))
    np.testing.assert_array_equal(paper[0], masked[0])


def test_blocking_settings_are_checked():
    with pytest.raises(ValueError, match="blocking_offset"):
        ObstacleConfig(blocking_offset=0.08)
    with pytest.raises(ValueError, match="blocking_t"):
        ObstacleConfig(blocking_t=(0.8, 0.2))


def _nearest_to_origin_sphere(centers, active=None):
    """(offset, gap) of :func:`nearest_obstacles` for one link sphere of 5 cm at the origin and
    obstacles of 8 cm at ``centers`` (``active`` marks the slots in use; default all)."""
    centers = np.asarray(centers, float).reshape(1, -1, 3)
    active = np.ones(centers.shape[:2], bool) if active is None else np.asarray(active).reshape(1, -1)
    _, gap, offset = nearest_obstacles(np.zeros((1, 1, 3)), np.array([0.05]), centers, 0.08, active)
    return offset, gap


def test_nearest_obstacle_inputs_match_hand_geometry():
    """Link sphere r = 5 cm at the origin, obstacles of 8 cm: the input is o − c, clamped to
    r_l + r_o + clip = 0.43 m with its direction kept, then r_o; without an obstacle (0, 0, 0.43)."""
    def seen(centers, active=None):
        offset, gap = _nearest_to_origin_sphere(centers, active)
        return observed_centers(offset, gap, np.array([0.05]), 0.08, 0.3)[0, 0]

    np.testing.assert_allclose(seen([(0.2, 0.0, 0.0)]), [0.2, 0.0, 0.0, 0.08], atol=1e-12)
    np.testing.assert_allclose(seen([(0.0, 0.3, 0.4)]), [0.0, 0.3 * 0.86, 0.4 * 0.86, 0.08], atol=1e-12)
    np.testing.assert_allclose(seen([(0.06, 0.0, 0.0)]), [0.06, 0.0, 0.0, 0.08], atol=1e-12)  # inside
    np.testing.assert_allclose(seen([(0.5, 0, 0), (0, -0.2, 0)]), [0.0, -0.2, 0.0, 0.08], atol=1e-12)
    np.testing.assert_allclose(seen([(0.5, 0, 0), (0, -0.2, 0)], [True, False]), [0.43, 0, 0, 0.08],
                               atol=1e-12)
    np.testing.assert_allclose(seen([(0.5, 0, 0)], [False]), [0.0, 0.0, 0.43, 0.08], atol=1e-12)


def test_proximity_vectors_match_hand_geometry():
    """Link sphere r = 5 cm at the origin, obstacles of 8 cm, range 15 cm: the input is
    min(2, max(0, 1 − g/0.15)) along the unit vector towards the nearest centre; zero beyond the
    range and without an obstacle, 1 at contact, growing inside."""
    def seen(centers, active=None):
        offset, gap = _nearest_to_origin_sphere(centers, active)
        return proximity_vectors(offset, gap, 0.15)[0, 0]

    np.testing.assert_allclose(seen([(0.2, 0.0, 0.0)]), [1 - 0.07 / 0.15, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(seen([(0.0, -0.13, 0.0)]), [0.0, -1.0, 0.0], atol=1e-12)          # contact
    np.testing.assert_allclose(seen([(0.0, 0.06, 0.08)]), np.array([0.0, 0.6, 0.8]) * (1 + 0.03 / 0.15),
                               atol=1e-12)                                                     # inside
    np.testing.assert_allclose(seen([(0.0, 0.0, 0.01)]), [0.0, 0.0, 1.8], atol=1e-12)           # g = −12 cm
    np.testing.assert_array_equal(seen([(0.3, 0.0, 0.0)]), [0.0, 0.0, 0.0])                     # g = 17 cm
    np.testing.assert_array_equal(seen([(0.2, 0.0, 0.0)], [False]), [0.0, 0.0, 0.0])
    np.testing.assert_allclose(seen([(0.3, 0, 0), (0, 0, -0.2)]), [0, 0, -(1 - 0.07 / 0.15)], atol=1e-12)


def test_training_only_the_new_inputs_moves_nothing_else(tmp_path):
    """transfer_trainable: new_inputs (the transfer path of ``bench run``): after optimiser steps
    of the run's own PPO optimiser, only the actor's first-layer weights on the 18 proximity inputs
    have changed (the critic trains as usual), so where no obstacle is near (proximity vectors
    zero) the actor still computes exactly what the reaching policy does."""
    from bench.suite import parse_suite
    from bench.trainer import Trainer

    text = (ROOT / "suites" / "smoke_obstacles.yaml").read_text().replace(
        "obstacles: {count_min: 1, count_max: 3, radius: 0.08, clearance: 0.05}",
        "obstacles: {count_min: 1, count_max: 3, radius: 0.08, clearance: 0.05, observation: proximity}"
    ).replace("  init_from: results/policies/jaco_reach/best.pt",
              "  init_from: results/policies/jaco_reach/best.pt\n  transfer_trainable: new_inputs")
    suite = parse_suite(text)
    assert suite.training.transfer_trainable == "new_inputs"
    run = Trainer(suite, text, tmp_path / "run", echo=lambda _: None)
    try:
        alg = run.learner.alg
        actor, critic = alg.actor, alg.critic
        before_actor = {k: v.clone() for k, v in actor.state_dict().items()}
        before_critic = {k: v.clone() for k, v in critic.state_dict().items()}
        near = torch.randn(256, 36)
        far = near.clone()
        far[:, 18:] = 0.0
        for _ in range(3):
            batch = TensorDict({"policy": near}, batch_size=[256])
            actor(batch, stochastic_output=True)
            loss = actor.get_output_log_prob(torch.randn(256, 6)).mean() + critic(batch).pow(2).mean()
            alg.optimizer.zero_grad()
            loss.backward()
            alg.optimizer.step()
        after = actor.state_dict()
        for key, value in before_actor.items():
            if key == "mlp.0.weight":
                torch.testing.assert_close(after[key][:, :18], value[:, :18], rtol=0, atol=0)
                assert (after[key][:, 18:] - value[:, 18:]).abs().max() > 1e-4
            elif not key.startswith("obs_normalizer"):
                torch.testing.assert_close(after[key], value, rtol=0, atol=0, msg=key)
        assert any((critic.state_dict()[k] - v).abs().max() > 0 for k, v in before_critic.items()
                   if not k.startswith("obs_normalizer"))
        reaching = _actor(18)
        reaching.load_state_dict(torch.load(ROOT / "results" / "policies" / "jaco_reach" / "best.pt",
                                            weights_only=False)["actor_state_dict"])
        reaching.eval()
        actor.eval()
        with torch.no_grad():
            a = reaching(TensorDict({"policy": far[:, :18]}, batch_size=[256]))
            b = actor(TensorDict({"policy": far}, batch_size=[256]))
            c = actor(TensorDict({"policy": near}, batch_size=[256]))
        torch.testing.assert_close(a, b)
        assert (a - c).abs().max() > 1e-4
    finally:
        run.close()


def _first_step_kl(tmp_path, text: str, name: str) -> tuple[float, object]:
    """KL(before || after) of the actor's action distribution over 512 observations of the reaching
    inputs after one step of the run's own optimiser on a PPO-like surrogate."""
    from bench.suite import parse_suite
    from bench.trainer import Trainer

    run = Trainer(parse_suite(text), text, tmp_path / name, echo=lambda _: None)
    try:
        alg = run.learner.alg
        generator = torch.Generator().manual_seed(3)
        obs = torch.cat([0.05 * torch.randn(512, 18, generator=generator), torch.zeros(512, 18)], dim=1)
        batch = TensorDict({"policy": obs}, batch_size=[512])
        alg.actor(batch, stochastic_output=True)
        before = tuple(p.detach().clone() for p in alg.actor.output_distribution_params)
        loss = -alg.actor.get_output_log_prob(torch.randn(512, 6, generator=generator)).mean()
        alg.optimizer.zero_grad()
        loss.backward()
        alg.optimizer.step()
        with torch.no_grad():
            alg.actor(batch, stochastic_output=True)
            kl = alg.actor.get_kl_divergence(before, alg.actor.output_distribution_params)
        return float(kl.median()), alg
    finally:
        run.close()


def test_transfer_optimizer_continues_adam_from_the_checkpoint(tmp_path):
    """training.transfer_optimizer: the widened run's Adam holds the checkpoint's moments, zero on the
    new input columns, its step counts and its final learning rate; its first step moves the
    transferred policy by a KL some 80 times below that of a fresh Adam's lr·sign(g) step."""
    base = (ROOT / "suites" / "smoke_obstacles.yaml").read_text()
    carried = base.replace("  init_from: results/policies/jaco_reach/best.pt",
                           "  init_from: results/policies/jaco_reach/best.pt\n  transfer_optimizer: true")
    assert carried != base
    saved = torch.load(ROOT / "results" / "policies" / "jaco_reach" / "best.pt", weights_only=False)
    saved_state = saved["optimizer_state_dict"]
    fresh_kl, _ = _first_step_kl(tmp_path, base, "fresh")
    carried_kl, alg = _first_step_kl(tmp_path, carried, "carried")
    assert alg.learning_rate == pytest.approx(saved_state["param_groups"][0]["lr"])
    first_layer = saved_state["state"][1]
    state = alg.optimizer.state_dict()["state"][1]
    assert state["exp_avg_sq"].shape == (128, 36)
    assert float(state["step"]) == float(first_layer["step"]) + 1
    # v ← 0.999 v + 0.001 g²: never below the carried moments; the new columns saw no gradient (their
    # inputs are zero), so they keep the zeros they were widened with.
    assert bool((state["exp_avg_sq"][:, :18] >= 0.999 * first_layer["exp_avg_sq"] * (1 - 1e-6)).all())
    assert float(first_layer["exp_avg_sq"].max()) > 0
    assert float(state["exp_avg_sq"][:, 18:].abs().max()) == 0.0
    assert carried_kl < fresh_kl / 20, (carried_kl, fresh_kl)


def test_widened_optimizer_state_refuses_a_state_of_another_network():
    """An optimiser state that does not widen to the parameters (fewer rows) is refused."""
    from jailer.policy import widen_optimizer_state

    state = {"state": {0: {"step": torch.tensor(3.0), "exp_avg": torch.zeros(4, 2)}}, "param_groups": [{}]}
    assert widen_optimizer_state(state, [torch.zeros(4, 5)])["state"][0]["exp_avg"].shape == (4, 5)
    with pytest.raises(ValueError, match="does not widen"):
        widen_optimizer_state(state, [torch.zeros(3, 5)])


def test_training_only_the_new_inputs_needs_a_widened_policy(tmp_path, capsys):
    """new_inputs with a policy that already has the suite's inputs is refused with one line."""
    text = (ROOT / "suites" / "smoke_obstacles.yaml").read_text().replace(
        "  init_from: results/policies/jaco_reach/best.pt",
        "  init_from: results/policies/jaco_obstacles_paper/best.pt\n  transfer_trainable: new_inputs")
    path = tmp_path / "suite.yaml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "transfer_trainable" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_observation_with_centers_matches_a_sphere_placed_at_a_known_position():
    """In the environment, an obstacle 20 cm above the hand's link sphere is what the hand sees:
    d along +z of length 0.2 − r_hand − 0.08 and the centre input (0, 0, 0.2, 0.08) (one sphere
    per link; several per link: the next test)."""
    from jailer.env import EnvConfig, ReachingEnv, RewardConfig, observation_size

    jaco = jaco_one_sphere_per_link()
    cfg = ObstacleConfig(count_min=1, count_max=1, observe_centers=True)
    env = ReachingEnv(jaco, EnvConfig(num_robots=2, workers=0, rollout_s=1.0), RewardConfig(), R4, seed=0,
                      obstacles=cfg, obstacle_region=R4)
    try:
        links = len(jaco.link_spheres)
        assert observation_size(jaco, cfg) == 18 + 7 * links == 60
        hand = links - 1
        r_hand = jaco.link_spheres[hand].radius
        env.scene.centers[0, 0] = env.state.link_spheres[0, hand] + [0.0, 0.0, 0.2]
        env.scene.update(env.state, env.sphere_radii)
        obs = env.get_observations()["policy"].numpy()
        assert obs.shape == (2, 60)
        d = obs[0, 18:18 + 3 * links].reshape(links, 3)
        centers = obs[0, 18 + 3 * links:].reshape(links, 4)
        np.testing.assert_allclose(d[hand], [0.0, 0.0, 0.2 - r_hand - 0.08], atol=1e-6)
        np.testing.assert_allclose(centers[hand], [0.0, 0.0, 0.2, 0.08], atol=1e-6)
        # One obstacle: every link sees it, its offset clamped to r_l + 0.08 + 0.3 m.
        offset = env.scene.centers[0, 0] - env.state.link_spheres[0]
        reach = env.sphere_radii + 0.08 + 0.3
        length = np.linalg.norm(offset, axis=-1)
        assert (length > reach).any() and (length < reach).any()
        expected = offset * np.minimum(1.0, reach / length)[:, None]
        np.testing.assert_allclose(centers[:, :3], expected, atol=1e-6)
        np.testing.assert_allclose(centers[:, 3], 0.08)
    finally:
        env.close()


@contextlib.contextmanager
def _resting_scene(robot, cfg: ObstacleConfig):
    """Eight arms with ``cfg``'s obstacles in R4 (seed 2) after five steps at rest: yields the
    environment, every link sphere's d and gap (:func:`link_obstacle_vectors`) and the observation."""
    from jailer.env import EnvConfig, ReachingEnv, RewardConfig

    env = ReachingEnv(robot, EnvConfig(num_robots=8, workers=0, rollout_s=1.0), RewardConfig(), R4, seed=2,
                      obstacles=cfg, obstacle_region=R4)
    try:
        for _ in range(5):
            env.step(torch.zeros(8, robot.num_joints))
        scene = env.scene
        d, gap = link_obstacle_vectors(env.state.link_spheres, env.sphere_radii, scene.centers, cfg.radius,
                                       scene.active)
        yield env, d, gap, env.get_observations()["policy"].numpy()
    finally:
        env.close()


def _seen_center(env, arm: int, sphere: int, cfg: ObstacleConfig) -> np.ndarray:
    """The centre input of link sphere ``sphere`` of arm ``arm``: the offset to its nearest
    obstacle's centre, clamped to the sphere's radius + the obstacle's + observe_clip."""
    offset = env.scene.centers[arm] - env.state.link_spheres[arm, sphere]
    nearest = offset[np.argmin(np.where(env.scene.active[arm], np.linalg.norm(offset, axis=-1), np.inf))]
    reach = env.sphere_radii[sphere] + cfg.radius + cfg.observe_clip
    return nearest * min(1.0, reach / np.linalg.norm(nearest))


def test_each_link_sees_its_sphere_nearest_to_an_obstacle(jaco):
    """With several spheres per link (the Jaco's cover its meshes), d_i, the centre inputs and the
    obstacle penalty are those of the link's sphere nearest to an obstacle: the paper's d_i from
    the link's point set L_i (Sec. II-A); the penetration rule watches every sphere."""
    assert len(jaco.link_spheres) > len(jaco.sphere_links) == 6
    cfg = ObstacleConfig(count_min=1, count_max=3, observe_centers=True)
    with _resting_scene(jaco, cfg) as (env, d, gap, obs):
        links, index = len(jaco.sphere_links), jaco.sphere_link_index
        seen_d = obs[:, 18:18 + 3 * links].reshape(8, links, 3)
        seen_centers = obs[:, 18 + 3 * links:].reshape(8, links, 4)
        for arm in range(8):
            for link in range(links):
                spheres = np.flatnonzero(index == link)
                best = spheres[np.argmin(gap[arm, spheres])]
                np.testing.assert_allclose(seen_d[arm, link], observed_vectors(d, gap, cfg.observe_clip)[arm, best],
                                           atol=1e-6)
                np.testing.assert_allclose(seen_centers[arm, link, :3], _seen_center(env, arm, best, cfg), atol=1e-6)
        env.step(torch.zeros(8, 6))
        d, gap = link_obstacle_vectors(env.state.link_spheres, env.sphere_radii, env.scene.centers, cfg.radius,
                                       env.scene.active)
        link_gap = np.stack([gap[:, index == link].min(axis=1) for link in range(links)], axis=1)
        np.testing.assert_allclose(env.last_terms["obstacle"],
                                   -cfg.lambda_obs * obstacle_penalty(link_gap, cfg.d_max).sum(axis=-1))


def test_with_observe_spheres_every_link_sphere_sees_its_nearest_obstacle(jaco):
    """observe_spheres: d and the centre inputs of every one of the Jaco's 15 link spheres, in the
    spheres' order, each that sphere's own nearest obstacle (what the avoidance controller's
    repulsion acts on), not only each link's sphere nearest to an obstacle."""
    from jailer.env import observation_size

    spheres = len(jaco.link_spheres)
    cfg = ObstacleConfig(count_min=1, count_max=3, observe_centers=True, observe_spheres=True)
    per_link = ObstacleConfig(count_min=1, count_max=3, observe_centers=True)
    assert observation_size(jaco, cfg) == 18 + 7 * spheres == 123 and observation_size(jaco, per_link) == 60
    with _resting_scene(jaco, cfg) as (env, d, gap, obs):
        assert obs.shape == (8, 123)
        np.testing.assert_allclose(obs[:, 18:18 + 3 * spheres].reshape(8, spheres, 3),
                                   observed_vectors(d, gap, cfg.observe_clip), atol=1e-6)
        centers = obs[:, 18 + 3 * spheres:].reshape(8, spheres, 4)
        for arm in range(8):
            for sphere in range(spheres):
                np.testing.assert_allclose(centers[arm, sphere, :3], _seen_center(env, arm, sphere, cfg), atol=1e-6)
        assert (gap.min(axis=1)[:, None] < gap).any()          # spheres of one arm see different gaps


def test_link_spheres_cover_the_jacos_collision_meshes(jaco):
    """Where the link spheres say an 8 cm obstacle is 2 cm or more away, the arm's collision meshes
    do not touch it (random postures, obstacles around the arm; the fixed base, which no motion can
    move away, left out). One sphere per link, the set before, fails this: it left the ends of the
    upper arm and the open fingers uncovered."""
    rng = np.random.default_rng(0)
    n = 40
    radii = np.array([s.radius for s in jaco.link_spheres])
    world = BulletWorld(jaco, n, spacing=3.0, geometry="collision", link_spheres=True,
                        obstacles=ObstacleBodies(1, 0.08))
    try:
        placed = touched = 0
        for _ in range(15):
            q = np.clip(np.asarray(jaco.home) + rng.uniform(-1.0, 1.0, (n, 6)), jaco.joint_lower, jaco.joint_upper)
            state = world.reset(np.arange(n), q)
            sphere = rng.integers(len(radii), size=n)
            direction = rng.normal(size=(n, 3))
            direction /= np.linalg.norm(direction, axis=1, keepdims=True)
            centers = state.link_spheres[np.arange(n), sphere] + direction * (radii[sphere] + 0.08 + rng.uniform(0.02, 0.06, n))[:, None]
            _, gap = link_obstacle_vectors(state.link_spheres, radii, centers[:, None], 0.08, np.ones((n, 1), bool))
            clear = (gap.min(axis=1) >= 0.02) & (np.hypot(centers[:, 0], centers[:, 1]) > 0.16)
            world.set_obstacles(np.arange(n), centers[:, None], clear[:, None])
            world.step(np.zeros((n, 6)))
            placed += int(clear.sum())
            touched += int((world.contact.touching & clear).sum())
        assert placed > 150 and touched == 0, (placed, touched)
    finally:
        world.close()


def _penetration_env(jaco, **options):
    from jailer.env import EnvConfig, ReachingEnv, RewardConfig

    cfg = ObstacleConfig(count_min=1, count_max=1, **options)
    env = ReachingEnv(jaco, EnvConfig(num_robots=3, workers=0, rollout_s=1.0), RewardConfig(), R4, seed=1,
                      obstacles=cfg, obstacle_region=R4)
    return cfg, env


def _put_obstacles(env, jaco, gaps):
    """Obstacle of robot i beyond its hand's link sphere, away from the rest of the arm, at the given
    gap (m) from the hand sphere; checks that the hand is the link nearest to it."""
    hand = len(jaco.link_spheres) - 1
    spheres = env.state.link_spheres
    for i, gap in enumerate(gaps):
        out = spheres[i, hand] - spheres[i, :hand].mean(axis=0)
        out /= np.linalg.norm(out)
        distance = jaco.link_spheres[hand].radius + env.scene.cfg.radius + gap
        env.scene.centers[i, 0] = spheres[i, hand] + out * distance
    env.scene.update(env.state, env.sphere_radii)
    np.testing.assert_allclose(env.scene.gap.min(axis=-1), gaps, atol=1e-9)


def test_penetration_ends_the_rollout_exactly_when_a_link_sphere_enters(jaco):
    """Robot 0's hand sphere is 2 cm inside its obstacle, robot 1's 2 cm clear of it, robot 2's far:
    only robot 0's rollout ends, as a termination (no time-out), with the one-off penalty; its new
    obstacle keeps the clearance, so the next steps are free again. The cut-short rollout stays out
    of the curriculum's errors."""
    cfg, env = _penetration_env(jaco, penetration_penalty=2.0, end_rollout_on_penetration=True)
    try:
        _put_obstacles(env, jaco, [-0.02, 0.02, 0.5])
        goal = env.goal.copy()
        _, reward, done, extras = env.step(torch.zeros(3, 6))
        assert done.tolist() == [1, 0, 0] and extras["time_outs"].tolist() == [0.0, 0.0, 0.0]
        assert env.last_ended.tolist() == [False, False, False]
        assert env.last_terms["penetration"].tolist() == [-2.0, 0.0, 0.0]
        np.testing.assert_allclose(reward.numpy(), sum(env.last_terms.values()), rtol=1e-6)
        assert env.rollout.tolist() == [1, 0, 0] and env.episode_length_buf.tolist() == [0, 1, 1]
        assert not np.allclose(env.goal[0], goal[0]) and np.allclose(env.goal[1:], goal[1:])
        assert (env.scene.gap[0] >= cfg.clearance - 1e-9).all()
        # The cut-short rollout is counted, not put in the curriculum's window of end-of-rollout errors.
        rollouts = env.drain_ended()
        assert rollouts.penetrations == 1 and env.drain_ended().penetrations == 0
        assert len(rollouts.error) == len(rollouts.touched) == 0
        for _ in range(5):
            _, _, done, _ = env.step(torch.zeros(3, 6))
            assert not done.any() and not env.last_terms["penetration"].any()
    finally:
        env.close()


def test_the_overlapped_collection_counts_the_penetrations(jaco):
    """A collection worker's block reports the rollouts a penetration ended (a termination)."""
    from bench.training import _collect, _in_step_order

    _, env = _penetration_env(jaco, end_rollout_on_penetration=True)
    try:
        _put_obstacles(env, jaco, [-0.02, 0.5, 0.5])
        block = _collect(env, _actor(36), 1)
        assert block.penetrations == 1 and block.dones[0].tolist() == [True, False, False]
        assert block.time_outs[0].tolist() == [0.0, 0.0, 0.0] and len(block.errors) == 0
        assert block.ended[0].tolist() == [False, False, False]
        assert len(_in_step_order([(0, block)], [block.errors])) == 0
    finally:
        env.close()


def test_penetration_penalty_is_paid_once_per_entry(jaco):
    """Without the termination the penalty is paid on the step of entry only; staying inside costs
    only the obstacle term, and leaving and entering again pays it again."""
    _, env = _penetration_env(jaco, penetration_penalty=1.0)
    try:
        _put_obstacles(env, jaco, [-0.02, 0.5, 0.5])
        paid = []
        for _ in range(3):
            _, _, done, _ = env.step(torch.zeros(3, 6))
            assert not done.any()
            paid.append(env.last_terms["penetration"].tolist())
        assert paid == [[-1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        assert (env.last_terms["obstacle"][0] < -0.1).all()
        _put_obstacles(env, jaco, [0.5, 0.5, 0.5])
        env.step(torch.zeros(3, 6))
        _put_obstacles(env, jaco, [-0.01, 0.5, 0.5])
        env.step(torch.zeros(3, 6))
        assert env.last_terms["penetration"].tolist() == [-1.0, 0.0, 0.0]
    finally:
        env.close()


def test_default_obstacle_environment_is_unchanged():
    """The paper's obstacle setting (every issue-14 option at its default) steps exactly as it did
    before them: observations, rewards, dones, time-outs and obstacle draws of 60 steps against a
    reference made with the code of main before issue 14 (tests/data/obstacle_env_reference.npz), with
    the Jaco's spheres of then (one per link)."""
    from jailer.env import EnvConfig, ReachingEnv, RewardConfig

    reference = np.load(ROOT / "tests" / "data" / "obstacle_env_reference.npz")
    env = ReachingEnv(jaco_one_sphere_per_link(), EnvConfig(num_robots=6, workers=0, rollout_s=0.25), RewardConfig(),
                      R4, seed=3, obstacles=ObstacleConfig(), obstacle_region=R4)
    gen = torch.Generator().manual_seed(5)
    try:
        observations = [env.get_observations()["policy"].numpy()]
        rewards, dones, time_outs, centers = [], [], [], []
        for _ in range(60):
            obs, reward, done, extras = env.step(torch.randn(6, 6, generator=gen))
            observations.append(obs["policy"].numpy())
            rewards.append(reward.numpy())
            dones.append(done.numpy())
            time_outs.append(extras["time_outs"].numpy())
            centers.append(env.scene.centers.copy())
    finally:
        env.close()
    for name, values in (("observations", observations), ("rewards", rewards), ("dones", dones),
                         ("time_outs", time_outs), ("centers", centers)):
        np.testing.assert_array_equal(np.stack(values), reference[name], err_msg=name)


@pytest.mark.parametrize(("options", "width"), [("observe_centers: true", 60),
                                               ("observe_centers: true, observe_spheres: true", 18 + 7 * 15)])
def test_widened_network_with_centre_inputs_starts_as_the_reaching_policy(tmp_path, options, width):
    """The transfer path of ``bench run`` (Trainer._transfer) for a suite with observe_centers: the
    reaching policy's actor and critic get 42 new input columns (d_i and the centres and radii of
    six links; with observe_spheres of the Jaco's 15 link spheres, 105), all zero, so the widened
    networks compute what the reaching ones do whatever the obstacle inputs; the export takes the
    suite's inputs and runs the obstacle protocol."""
    from bench.evaluate import check_policy_export, controller_params, obstacle_trials, run_trials
    from bench.suite import parse_suite
    from bench.trainer import Trainer
    from jailer.robots import get_robot

    text = (ROOT / "suites" / "smoke_obstacles.yaml").read_text().replace(
        "obstacles: {count_min: 1, count_max: 3, radius: 0.08, clearance: 0.05}",
        f"obstacles: {{count_min: 1, count_max: 3, radius: 0.08, clearance: 0.05, {options}}}")
    suite = parse_suite(text)
    assert suite.obstacles.observe_centers
    run = Trainer(suite, text, tmp_path / "run", echo=lambda _: None)
    try:
        checkpoint = torch.load(ROOT / "results" / "policies" / "jaco_reach" / "best.pt", weights_only=False)
        alg = run.learner.alg
        alg.eval_mode()
        obs = torch.randn(64, width)
        obs[:, 18:] *= 0.3
        for key, widened in (("actor_state_dict", alg.actor), ("critic_state_dict", alg.critic)):
            weight = widened.state_dict()["mlp.0.weight"]
            assert weight.shape == (128, width) and not weight[:, 18:].any()
            original = _actor(18) if key == "actor_state_dict" else _critic(18)
            original.load_state_dict(checkpoint[key])
            original.eval()
            with torch.no_grad():
                a = original(TensorDict({"policy": obs[:, :18]}, batch_size=[64]))
                b = widened(TensorDict({"policy": obs}, batch_size=[64]))
            torch.testing.assert_close(a, b)
        policy = tmp_path / "policy.pt"
        run.learner.export_jit(policy)
    finally:
        run.close()
    check_policy_export(policy, suite)
    protocol = suite.protocol.model_copy(update={"max_time_s": 0.3})
    frame = run_trials(get_robot("jaco"), "policy", controller_params(suite, "policy", policy),
                       obstacle_trials(suite, 2, 2), protocol).frame
    assert len(frame) == 2 and np.isfinite(frame["final_error_cm"]).all()


def _critic(obs_dim: int) -> LayerwiseMLPModel:
    obs = TensorDict({"policy": torch.zeros(1, obs_dim)}, batch_size=[1])
    return LayerwiseMLPModel(obs, {"critic": ["policy"]}, "critic", 1, obs_normalization=True)


def test_blocking_trials_cross_the_segment_and_keep_the_clearance(jaco):
    """Table II's blocking trials: every trial's first obstacle crosses the straight start–goal
    segment, every obstacle keeps the clearance from start, goal and the start configuration's link
    spheres; the uniform trials (the main rows) are the same for our suite and the paper's."""
    from bench.evaluate import obstacle_trials
    from bench.suite import load_suite

    suite, _ = load_suite(ROOT / "suites" / "jaco_obstacles.yaml")
    paper, _ = load_suite(ROOT / "suites" / "jaco_obstacles_paper.yaml")
    cfg = suite.obstacles
    trials = obstacle_trials(suite, 2, 24, blocking=True)
    assert len(trials) == 24 and trials.obstacle_active.all()
    assert crosses_segment(trials.obstacles[:, :1], cfg.radius, trials.start_points, trials.goals).all()
    world = BulletWorld(jaco, len(trials), spacing=0.0, link_spheres=True)
    try:
        spheres = world.reset(np.arange(len(trials)), trials.start_q).link_spheres
    finally:
        world.close()
    reach = cfg.radius + cfg.clearance
    c = trials.obstacles
    assert (np.linalg.norm(c - trials.start_points[:, None], axis=-1) >= reach).all()
    assert (np.linalg.norm(c - trials.goals[:, None], axis=-1) >= reach).all()
    radii = np.array([s.radius for s in jaco.link_spheres])
    gaps = np.linalg.norm(c[:, :, None] - spheres[:, None], axis=-1) - radii
    assert (gaps >= reach - 1e-6).all()
    uniform, theirs = obstacle_trials(suite, 2, 8), obstacle_trials(paper, 2, 8)
    np.testing.assert_array_equal(uniform.obstacles, theirs.obstacles)
    np.testing.assert_array_equal(uniform.start_q, theirs.start_q)
    assert not crosses_segment(uniform.obstacles, cfg.radius, uniform.start_points, uniform.goals).all()


def test_table2_has_blocking_rows_beside_the_main_rows(tmp_path):
    """With blocking trials, Table II gets a row per controller and count on them, marked by the
    placement column, with their own per-trial CSVs and a section of their own in table2.md."""
    import pandas as pd

    from bench.project import Project
    from bench.suite import load_suite
    from bench.tables import Entry, table2_rows, write_table2

    project = Project.at(ROOT)
    suite, _ = load_suite(ROOT / "suites" / "smoke_obstacles.yaml")
    suite = suite.model_copy(update={"protocol": suite.protocol.model_copy(update={"max_time_s": 0.5})})
    entries = [Entry("osc_a", "suites/jaco_reach.yaml", "osc_a")]
    rows = table2_rows(project, suite, entries, 2, (1, 3), tmp_path / "eval", echo=lambda _: None, blocking_n=2)
    assert [(r["placement"], r["obstacles"]) for r in rows] == [("random", 1), ("random", 3), ("blocking", 1),
                                                                 ("blocking", 3)]
    write_table2(project, rows, tmp_path)
    table = pd.read_csv(tmp_path / "table2.csv")
    assert table["placement"].tolist() == ["random", "random", "blocking", "blocking"]
    assert table["paper_collision_free"].notna().tolist() == [True, True, False, False]
    assert {"avg_error_free_cm", "success_at_1cm_free"} <= set(table.columns)
    assert (tmp_path / "eval" / "table2-osc_a-3-blocking.csv").exists()
    assert (tmp_path / "eval" / "table2-osc_a-3.csv").exists()
    text = (tmp_path / "table2.md").read_text()
    assert text.index("| osc_a | 3 |") < text.index("## Blocking trials") < text.rindex("| osc_a | 3 |")


def test_table2_keeps_a_row_whose_controller_suite_policy_and_trials_are_unchanged(tmp_path, monkeypatch):
    """A row of an earlier table2.csv with the same key is kept under the entry's name with its per-trial
    CSVs, and only the other rows are evaluated; another protocol gives other trials' key, so the row is
    evaluated again."""
    from bench import tables
    from bench.project import Project
    from bench.suite import load_suite
    from bench.tables import Entry, read_table2, table2_rows, write_table2

    project = Project.at(ROOT)
    suite, _ = load_suite(ROOT / "suites" / "smoke_obstacles.yaml")
    suite = suite.model_copy(update={"protocol": suite.protocol.model_copy(update={"max_time_s": 0.5})})
    osc_a = Entry("osc_a", "suites/jaco_reach.yaml", "osc_a")
    first = table2_rows(project, suite, [osc_a], 2, (1,), tmp_path / "eval1", echo=lambda _: None)
    write_table2(project, first, tmp_path / "t1")
    evaluated: list[str] = []
    real_run_jobs = tables.run_jobs

    def recording_run_jobs(jobs, *args, **kwargs):
        evaluated.extend(job.kind for job in jobs)
        return real_run_jobs(jobs, *args, **kwargs)

    monkeypatch.setattr(tables, "run_jobs", recording_run_jobs)
    previous = read_table2(tmp_path / "t1" / "table2.csv")
    entries = [Entry("osc_a_again", "suites/jaco_reach.yaml", "osc_a"), Entry("osc_v", "suites/jaco_reach.yaml", "osc_v")]
    second = table2_rows(project, suite, entries, 2, (1,), tmp_path / "eval2", echo=lambda _: None,
                         previous=previous, previous_eval_dir=tmp_path / "eval1")
    assert evaluated == ["osc_v"]
    assert [r["controller"] for r in second] == ["osc_a_again", "osc_v"]
    assert second[0]["collision_free"] == first[0]["collision_free"]
    assert second[0]["avg_error_cm"] == pytest.approx(first[0]["avg_error_cm"])
    for end in (".csv", "-contacts.csv"):
        assert ((tmp_path / "eval2" / f"table2-osc_a_again-1{end}").read_text()
                == (tmp_path / "eval1" / f"table2-osc_a-1{end}").read_text())
    other = suite.model_copy(update={"protocol": suite.protocol.model_copy(update={"settle_speed": 0.05})})
    evaluated.clear()
    table2_rows(project, other, [osc_a], 2, (1,), tmp_path / "eval3", echo=lambda _: None, previous=previous,
                previous_eval_dir=tmp_path / "eval1")
    assert evaluated == ["osc_a"]
