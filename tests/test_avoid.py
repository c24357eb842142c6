"""The analytic avoidance controller (jailer/controllers/avoid.py), the world's Jacobians it uses and
its distillation into the policy (bench/distill.py)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import torch
from conftest import ROOT, signal_at_startup, start_bench_run, wait_until_groups_end
from tensordict import TensorDict

from bench.distill import distill, teacher_actions
from bench.evaluate import _simulate
from bench.suite import DistillConfig, ProtocolConfig, load_suite
from bench.training import EnvShape, Learner
from jailer.controllers import AvoidanceGains, make_controller
from jailer.controllers.avoid import avoidance_filter, avoidance_q_dot, law_jacobians
from jailer.env import ReachingEnv, observation_size
from jailer.obstacles import ObstacleConfig, nearest_obstacles
from jailer.sim import BulletWorld, ObstacleBodies, ParallelWorld
from jailer.workspaces import PartialTorus

R4 = PartialTorus(major_radius=0.45, minor_radius=0.30, angle_deg=180, center=(0, 0, 0.2755))


def test_jacobians_predict_the_motion_of_the_hand_and_of_every_link_sphere(jaco):
    """J(q) dq equals the change of the end-effector point and of each link sphere centre for a
    small dq (the spheres' offsets are in the link frame, pybullet's Jacobian point in the inertial
    frame: a wrong conversion fails this)."""
    world = BulletWorld(jaco, 2, link_spheres=True)
    try:
        rng = np.random.default_rng(0)
        q = np.asarray(jaco.home) + rng.uniform(-0.5, 0.5, (2, 6))
        before = world.reset(np.arange(2), q)
        jacobians = world.jacobians(q)
        assert jacobians.shape == (2, 1 + len(jaco.link_spheres), 3, 6)
        dq = rng.normal(size=(2, 6)) * 1e-4
        after = world.reset(np.arange(2), q + dq)
        points_before = np.concatenate([before.end_effector[:, None], before.link_spheres], axis=1)
        points_after = np.concatenate([after.end_effector[:, None], after.link_spheres], axis=1)
        predicted = np.einsum("nkij,nj->nki", jacobians, dq)
        np.testing.assert_allclose(points_after - points_before, predicted, atol=3e-7)  # float32 link positions
        assert np.abs(predicted).max() > 1e-5
    finally:
        world.close()


def test_parallel_world_gives_the_same_jacobians(jaco):
    q = np.asarray(jaco.home) + np.random.default_rng(1).uniform(-0.3, 0.3, (5, 6))
    one, split = BulletWorld(jaco, 5, link_spheres=True), ParallelWorld(jaco, 5, workers=2, link_spheres=True)
    try:
        one.reset(np.arange(5), q)
        split.reset(np.arange(5), q)
        np.testing.assert_allclose(split.jacobians(q), one.jacobians(q), atol=1e-9)
        mask = np.random.default_rng(1).random((5, len(jaco.link_spheres))) < 0.3
        np.testing.assert_allclose(split.jacobians(q, mask), one.jacobians(q, mask), atol=1e-9)   # NaN where masked
    finally:
        one.close()
        split.close()


def test_avoidance_controller_reaches_a_goal_without_obstacles(jaco):
    world = BulletWorld(jaco, 2)
    try:
        home = world.read()
        goals = home.end_effector + np.array([[0.0, 0.15, 0.05], [-0.1, -0.1, -0.1]])
        controller = make_controller("avoid", robot=jaco, gains=AvoidanceGains())
        result, _ = _simulate(world, controller, np.asarray(home.q), goals,
                              ProtocolConfig(trials=2, max_time_s=10.0, batch=2, workers=0), 0.01)
        assert result["settled"].all()
        assert (result["final_error_m"] < 0.01).all(), result["final_error_m"]
    finally:
        world.close()


def _reach_with_clamp(robot, clamp: float, start_q: np.ndarray, goal: np.ndarray) -> tuple[float, float]:
    """The final error (m) and the lowest joint-3 angle of one 10 s trial of the law with ``limit_clamp``."""
    world = BulletWorld(robot, 1)
    elbow = []
    try:
        controller = make_controller("avoid", robot=robot, gains=AvoidanceGains(limit_clamp=clamp))
        result, _ = _simulate(world, controller, start_q, goal,
                              ProtocolConfig(trials=1, max_time_s=10.0, batch=1, workers=0), 0.01,
                              on_step=lambda t, state, *_: elbow.append(state.q[0, 2]))
    finally:
        world.close()
    return float(result["final_error_m"][0]), min(elbow)


def test_limit_clamp_lets_the_law_reach_past_a_joint_at_its_limit(jaco):
    """A goal near the base axis from a start with the elbow bent back (trial 81 of the Jaco's
    validation trials): the law alone folds joint 3 into its lower limit, where the integrated q̇_d is
    clipped, and stops 30 cm away; clamped there, the other joints take the motion over and reach it."""
    start_q = np.array([[-0.31, 4.04, 1.26, 4.49, 3.18, -0.29]])
    goal = np.array([[0.157, 0.059, 0.275]])
    errors, lowest_elbow = {}, {}
    for clamp in (0.0, 0.02):
        errors[clamp], lowest_elbow[clamp] = _reach_with_clamp(jaco, clamp, start_q, goal)
    assert errors[0.0] > 0.2 and lowest_elbow[0.0] < jaco.joint_lower[2] + 0.01, (errors, lowest_elbow)
    assert errors[0.02] < 0.001, errors


def test_repulsion_moves_a_near_link_sphere_away_at_the_wanted_speed(jaco):
    """A hand sphere 2 cm from an obstacle that the reaching motion would drive it into: with the
    repulsion its velocity away from the obstacle is at least close to v_rep (1 − g/ρ); without the
    obstacle, the same command moves it towards the obstacle's place."""
    world = BulletWorld(jaco, 1, link_spheres=True)
    try:
        state = world.read()
        hand = state.link_spheres[0, -1]
        radius = 0.08
        direction = np.array([0.0, 1.0, 0.0])
        gap = 0.02
        center = hand + direction * (gap + radius + world.sphere_radii[-1])
        goal = (hand + 0.3 * direction)[None]
        jacobians = world.jacobians(state.q)
        gains = AvoidanceGains()
        nearest = nearest_obstacles(state.link_spheres, world.sphere_radii, center[None, None], radius,
                                    np.ones((1, 1), bool))
        avoiding = avoidance_q_dot(gains, jaco, state, goal, jacobians, nearest)
        blind = avoidance_q_dot(gains, jaco, state, goal, jacobians, None)
        toward = direction @ jacobians[0, -1] @ blind[0]
        away = -direction @ jacobians[0, -1] @ avoiding[0]
        wanted = gains.repulsion_speed * (1 - nearest.gap[0, -1] / gains.influence)
        assert toward > 0.1
        assert away > 0.8 * wanted
        # The safety filter of another command: unchanged without a near obstacle, else moved away.
        filtered = avoidance_filter(gains, blind, jacobians, nearest)
        assert -direction @ jacobians[0, -1] @ filtered[0] > 0.8 * wanted
        far = nearest._replace(gap=np.full_like(nearest.gap, 1.0))
        np.testing.assert_array_equal(avoidance_filter(gains, blind, jacobians, far), blind)
    finally:
        world.close()


def test_the_damper_caps_the_approach_and_lets_the_arm_rest_near_an_obstacle(jaco):
    """The velocity damper: a fingertip sphere 3 cm from an obstacle (ρ 5 cm, g_s 1 cm) that the reaching
    motion drives toward it approaches at about ξ (g − g_s)/(ρ − g_s), not at the reaching speed; an
    arm at rest at its goal there is left at rest, where the "push" law drives it off the goal."""
    world = BulletWorld(jaco, 1, link_spheres=True)
    try:
        state = world.read()
        hand = state.link_spheres[0, -1]
        radius, direction, gap = 0.08, np.array([0.0, -1.0, 0.0]), 0.03   # beside the outer fingertip
        center = hand + direction * (gap + radius + world.sphere_radii[-1])
        jacobians = world.jacobians(state.q)
        nearest = nearest_obstacles(state.link_spheres, world.sphere_radii, center[None, None], radius,
                                    np.ones((1, 1), bool))
        damper = AvoidanceGains(influence=0.05, repulsion="damper", safety_gap=0.01, approach_speed=0.2)
        push = AvoidanceGains(influence=0.05)
        toward_goal = (hand + 0.3 * direction)[None]
        blind = avoidance_q_dot(damper, jaco, state, toward_goal, jacobians, None)
        capped = avoidance_q_dot(damper, jaco, state, toward_goal, jacobians, nearest)
        allowed = damper.approach_speed * (nearest.gap[0, -1] - 0.01) / (0.05 - 0.01)
        assert direction @ jacobians[0, -1] @ blind[0] > 2 * allowed
        assert 0.0 < direction @ jacobians[0, -1] @ capped[0] < 1.3 * allowed
        at_goal = state.end_effector
        np.testing.assert_allclose(avoidance_q_dot(damper, jaco, state, at_goal, jacobians, nearest),
                                   avoidance_q_dot(damper, jaco, state, at_goal, jacobians, None))
        pushed = avoidance_q_dot(push, jaco, state, at_goal, jacobians, nearest)
        assert -direction @ jacobians[0, -1] @ pushed[0] > 0.05
    finally:
        world.close()


def test_the_damper_needs_its_safety_gap_inside_the_influence():
    with pytest.raises(ValueError, match="safety_gap"):
        AvoidanceGains(influence=0.05, repulsion="damper", safety_gap=0.05)


def test_avoidance_controller_touches_obstacles_less_than_osc_a_on_blocking_trials(jaco):
    """Four seeded trials whose goal lies behind an obstacle on the straight path: OSC-A drives into
    it in every one, the avoidance controller in fewer."""
    from bench.evaluate import make_trials
    from jailer.sim import TorqueWorld

    cfg = ObstacleConfig(count_min=1, count_max=1, blocking_share=1.0)
    trials = make_trials(jaco, R4, 8, 11, cfg, 1, R4, blocking=True)
    protocol = ProtocolConfig(trials=8, max_time_s=6.0, batch=8, workers=0)
    collided = {}
    for kind, world_class, params in (("avoid", BulletWorld, {"gains": AvoidanceGains()}),
                                      ("osc_a", TorqueWorld, {"gains": {"kappa_p": 16.0, "kappa_d": 8.0, "k_d": 4.0,
                                                                        "alpha": 1.0}})):
        world = world_class(jaco, 8, spacing=3.0, geometry="collision", link_spheres=True,
                            obstacles=ObstacleBodies(1, cfg.radius, cfg.friction))
        try:
            world.set_obstacles(np.arange(8), trials.obstacles, trials.obstacle_active)
            result, _ = _simulate(world, make_controller(kind, robot=jaco, **params), trials.start_q, trials.goals,
                                  protocol, 0.01)
            collided[kind] = int(result["collided"].sum())
        finally:
            world.close()
    assert collided["avoid"] < collided["osc_a"], collided


def test_distillation_fits_the_teacher_and_round_one_is_the_teachers_alone(jaco):
    suite, env = _training_env(jaco, 8, seed=3)
    try:
        size = observation_size(jaco, suite.obstacles)
        obs = TensorDict({"policy": torch.zeros(8, size)}, batch_size=[8])
        learner = Learner(obs, EnvShape(8, 6), _ppo_cfg(suite))
        actor = learner.alg.get_policy()
        cfg = DistillConfig(env_steps=8 * 300, rounds=2, epochs=20, batch_size=256, learning_rate=1e-3,
                            teacher="avoid", fit_threads=2)
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            rows = distill(actor, env, cfg, AvoidanceGains(), seed=0, echo=lambda _: None)
            assert torch.get_num_threads() == 1  # the fit's threads are the fit's only
        finally:
            torch.set_num_threads(threads)
        assert [r.beta for r in rows] == [1.0, 0.5]
        assert rows[0].policy_rollouts == 0
        assert rows[0].loss_after < 0.5 * rows[0].loss_before
        assert rows[1].dataset == 2 * rows[0].dataset == 8 * 300
        # The fitted actor acts like the teacher where it now stands.
        with torch.no_grad():
            own = actor(env.get_observations()).numpy()
        target = teacher_actions(env, AvoidanceGains())
        assert np.mean((own - target)**2) < rows[0].loss_before
    finally:
        env.close()


def test_teacher_near_obstacles_is_the_avoidance_controller_and_away_from_them_the_given_policy(jaco):
    _, env = _training_env(jaco, 16, seed=4)
    try:
        gains = AvoidanceGains()
        scene = env.scene
        for _ in range(40):
            nearest = nearest_obstacles(env.state.link_spheres, env.sphere_radii, scene.centers, scene.cfg.radius,
                                        scene.active)
            gap = nearest.gap.min(axis=-1)
            near, away = gap < 1.5 * gains.influence, gap >= 3.0 * gains.influence
            between = ~near & ~away
            if near.any() and away.any() and between.any():
                break
            env.step(torch.as_tensor(teacher_actions(env, gains), dtype=torch.float32))
        assert near.any() and away.any() and between.any()
        far = np.full((16, 6), 0.123)
        mixed, avoiding = teacher_actions(env, gains, far, (1.5, 3.0)), teacher_actions(env, gains)
        np.testing.assert_array_equal(mixed[away], far[away])
        np.testing.assert_allclose(mixed[near], avoiding[near], atol=1e-12)
        weight = (3.0 * gains.influence - gap[between]) / (1.5 * gains.influence)
        np.testing.assert_allclose(mixed[between], weight[:, None] * avoiding[between]
                                   + (1 - weight[:, None]) * far[between], atol=1e-12)
        labelled, share = teacher_actions(env, gains, far, (1.5, 3.0), with_weight=True)
        np.testing.assert_array_equal(labelled, mixed)
        np.testing.assert_array_equal(share[near], 1.0)
        np.testing.assert_array_equal(share[away], 0.0)
        np.testing.assert_allclose(share[between], weight, atol=1e-12)
    finally:
        env.close()


def test_near_a_joint_limit_the_teacher_is_the_avoidance_controller(jaco):
    """With ``limit_margin`` the controller's share of a label is max(share by obstacle gap,
    1 − d / margin), d the distance of the bounded joint nearest its limit: all of it at a limit,
    none from a continuous joint however far it has wound."""
    _, env = _training_env(jaco, 6, seed=5)
    try:
        upper = np.asarray(jaco.joint_upper)
        q = np.tile(np.asarray(jaco.home), (6, 1))
        q[0, 2] = upper[2]                  # the elbow at its upper limit: all the controller's
        q[1, 2] = upper[2] - 0.15           # 0.15 rad inside a 0.2 rad margin: a quarter
        q[2, 1] = jaco.joint_lower[1] + 0.1  # the shoulder 0.1 rad above its lower limit: half
        q[3, 0] += 40.0                      # a continuous joint wound far: nothing
        env.state = env.world.reset(np.arange(6), q)
        gains, far = AvoidanceGains(), np.full((6, 6), 0.123)
        avoiding = teacher_actions(env, gains)
        _, by_gap = teacher_actions(env, gains, far, with_weight=True)
        labelled, share = teacher_actions(env, gains, far, with_weight=True, limit_margin=0.2)
        np.testing.assert_allclose(share, np.maximum(by_gap, [1.0, 0.25, 0.5, 0.0, 0.0, 0.0]), atol=1e-9)
        assert share[0] == 1.0 and by_gap[0] < 1.0
        np.testing.assert_allclose(labelled, share[:, None] * avoiding + (1 - share[:, None]) * far, atol=1e-12)
    finally:
        env.close()


def test_near_the_goal_the_teacher_is_the_avoidance_controller(jaco):
    """With ``goal_margin`` the controller's share is at least clip(2 − ‖δx‖ / margin, 0, 1): all of
    it within the margin, half at 1.5 margins, none beyond two (arms far from any obstacle)."""
    _, env = _training_env(jaco, 4, seed=6)
    try:
        q = np.tile(np.asarray(jaco.home), (4, 1))
        env.state = env.world.reset(np.arange(4), q)
        env.scene.active[:] = False                      # no obstacle: the gap share is 0
        offsets = np.array([0.0, 0.04, 0.075, 0.2])
        env.goal = env.state.end_effector + offsets[:, None] * np.array([0.0, 0.0, 1.0])
        gains, far = AvoidanceGains(), np.full((4, 6), 0.123)
        _, by_gap = teacher_actions(env, gains, far, with_weight=True)
        labelled, share = teacher_actions(env, gains, far, with_weight=True, goal_margin=0.05)
        np.testing.assert_array_equal(by_gap, 0.0)
        np.testing.assert_allclose(share, [1.0, 1.0, 0.5, 0.0], atol=1e-6)
        avoiding = teacher_actions(env, gains)
        np.testing.assert_allclose(labelled, share[:, None] * avoiding + (1 - share[:, None]) * far, atol=1e-12)
    finally:
        env.close()


def test_away_from_the_goal_the_teacher_is_the_avoidance_controller(jaco):
    """With ``far_margin`` the controller's share is at least clip(‖δx‖ / margin − 1, 0, 1): none
    within the margin, half at 1.5 margins, all of it beyond two (arms far from any obstacle)."""
    _, env = _training_env(jaco, 4, seed=6)
    try:
        env.state = env.world.reset(np.arange(4), np.tile(np.asarray(jaco.home), (4, 1)))
        env.scene.active[:] = False
        env.goal = env.state.end_effector + np.array([0.0, 0.04, 0.075, 0.2])[:, None] * np.array([0.0, 0.0, 1.0])
        gains, far = AvoidanceGains(), np.full((4, 6), 0.123)
        labelled, share = teacher_actions(env, gains, far, with_weight=True, far_margin=0.05)
        np.testing.assert_allclose(share, [0.0, 0.0, 0.5, 1.0], atol=1e-6)
        avoiding = teacher_actions(env, gains)
        np.testing.assert_allclose(labelled, share[:, None] * avoiding + (1 - share[:, None]) * far, atol=1e-12)
        # far_retreat: beyond the margin a start policy that moves the hand away from the goal gives no
        # label (the 7.5 cm arm's share 0.5 -> 1); one that moves it toward the goal keeps its share.
        _, toward = teacher_actions(env, gains, avoiding, with_weight=True, far_margin=0.05, far_retreat=True)
        _, away = teacher_actions(env, gains, -avoiding, with_weight=True, far_margin=0.05, far_retreat=True)
        np.testing.assert_allclose(toward, [0.0, 0.0, 0.5, 1.0], atol=1e-6)
        np.testing.assert_allclose(away, [0.0, 0.0, 1.0, 1.0], atol=1e-6)
    finally:
        env.close()


def test_away_from_the_goal_a_far_policy_takes_the_controllers_place(jaco):
    """With ``far_policy`` the label beyond the far margin is that policy's, blended with the start
    policy's by the same clip(‖δx‖ / margin − 1, 0, 1), and the controller's share stays 0 where no
    obstacle or limit is near; near an obstacle the controller's share is what the gap gives."""
    _, env = _training_env(jaco, 4, seed=6)
    try:
        env.state = env.world.reset(np.arange(4), np.tile(np.asarray(jaco.home), (4, 1)))
        env.scene.active[:] = False
        env.goal = env.state.end_effector + np.array([0.0, 0.04, 0.075, 0.2])[:, None] * np.array([0.0, 0.0, 1.0])
        gains, far, distant = AvoidanceGains(), np.full((4, 6), 0.123), np.full((4, 6), -0.456)
        labelled, share = teacher_actions(env, gains, far, with_weight=True, far_margin=0.05, far_policy=distant)
        np.testing.assert_allclose(share, 0.0)
        s = np.array([0.0, 0.0, 0.5, 1.0])[:, None]
        np.testing.assert_allclose(labelled, s * distant + (1 - s) * far, atol=1e-6)
        # An obstacle touching the hand: the controller's label alone, whatever the goal distance.
        env.scene.active[:] = False
        env.scene.active[:, 0] = True
        env.scene.centers[:, 0] = env.state.end_effector
        labelled, share = teacher_actions(env, gains, far, with_weight=True, far_margin=0.05, far_policy=distant)
        np.testing.assert_allclose(share, 1.0)
        np.testing.assert_allclose(labelled, teacher_actions(env, gains), atol=1e-12)
    finally:
        env.close()


def test_the_fit_weights_each_pair_by_its_near_weight():
    """Two labels for the same input, one weighted 9 and one 1: the fitted output is their weighted
    mean (0.9 a + 0.1 b), not the plain mean the unweighted fit gives."""
    from bench.distill import _fit

    class Mean(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.bias = torch.nn.Parameter(torch.zeros(2))

        def forward(self, td):
            return self.bias.expand(len(td["policy"]), 2)

    x = torch.zeros(200, 2)
    y = torch.cat([torch.full((100, 2), 1.0), torch.full((100, 2), -1.0)])
    cfg = DistillConfig(env_steps=1, epochs=300, batch_size=200, learning_rate=0.02)
    for weights, expected in ((torch.cat([torch.full((100,), 9.0), torch.ones(100)]), 0.8), (torch.ones(200), 0.0)):
        actor = Mean()
        _fit(actor, torch.optim.Adam(actor.parameters(), lr=cfg.learning_rate), x, y, weights, cfg,
             torch.Generator().manual_seed(0))
        np.testing.assert_allclose(actor.bias.detach().numpy(), expected, atol=0.02)


def test_fit_pairs_draws_that_many_pairs_and_unset_gives_the_epochs_passes():
    """fit_pairs 2.5 times the data set: two whole passes and half of a third, in minibatches (13 of
    them for 40 pairs in batches of 8); fit_pairs equal to epochs passes fits exactly as epochs does."""
    from bench.distill import _fit

    class Linear(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.layer = torch.nn.Linear(3, 2)

        def forward(self, td):
            return self.layer(td["policy"])

    class CountingSGD(torch.optim.SGD):
        steps = 0

        def step(self, closure=None):
            self.steps += 1
            return super().step(closure)

    x, y, w = torch.randn(40, 3, generator=torch.Generator().manual_seed(1)), torch.zeros(40, 2), torch.ones(40)

    def fitted(cfg) -> tuple[torch.nn.Module, int]:
        torch.manual_seed(0)
        actor = Linear()
        optimizer = CountingSGD(actor.parameters(), lr=0.01)
        _fit(actor, optimizer, x, y, w, cfg, torch.Generator().manual_seed(0))
        return actor, optimizer.steps

    assert fitted(DistillConfig(env_steps=1, epochs=1, fit_pairs=100, batch_size=8))[1] == 5 + 5 + 3
    by_epochs, _ = fitted(DistillConfig(env_steps=1, epochs=3, batch_size=8))
    by_pairs, _ = fitted(DistillConfig(env_steps=1, epochs=1, fit_pairs=120, batch_size=8))
    for a, b in zip(by_epochs.parameters(), by_pairs.parameters()):
        assert torch.equal(a, b)


def test_distillation_settings_are_checked(tmp_path):
    from bench.suite import SuiteError

    text = (ROOT / "suites" / "jaco_obstacles.yaml").read_text()
    assert "  max_env_steps: 0\n" in text and "  distill: {" in text
    # The distillation without far labels and without the ensemble's members, each option added below.
    text, found = re.subn(r",\n +teacher_share_decay: 0\.25, far_margin: 0\.05, far_policy: "
                          r"results/policies/jaco_reach_distill/best\.pt,"
                          r"\n +members: \[[^\]]*\]\}", "}", text)
    assert found == 1
    path = tmp_path / "no_init.yaml"
    path.write_text(text.replace("  init_from: results/policies/jaco_reach/best.pt\n", ""))
    with pytest.raises(SuiteError, match="init_from"):
        load_suite(path)
    path.write_text(text.replace("teacher_blend: [0.5, 1.0]", "teacher_blend: [1.0, 0.5]"))
    with pytest.raises(SuiteError, match="teacher_blend"):
        load_suite(path)
    path.write_text(text.replace("teacher_blend: [0.5, 1.0]", "teacher_blend: [0.5, 1.0], far_retreat: true"))
    with pytest.raises(SuiteError, match="far_retreat"):
        load_suite(path)
    far_policy = "far_policy: results/policies/jaco_reach_distill/best.pt"
    path.write_text(text.replace("teacher_blend: [0.5, 1.0]", f"teacher_blend: [0.5, 1.0], {far_policy}"))
    with pytest.raises(SuiteError, match="far_policy.*far_margin"):
        load_suite(path)
    path.write_text(text.replace("teacher_blend: [0.5, 1.0]",
                                 f"teacher_blend: [0.5, 1.0], far_margin: 0.05, far_retreat: true, {far_policy}"))
    with pytest.raises(SuiteError, match="far_retreat.*far_policy"):
        load_suite(path)
    path.write_text(text.replace("teacher_blend: [0.5, 1.0]", f"teacher_blend: [0.5, 1.0], far_margin: 0.05, {far_policy}"))
    assert load_suite(path)[0].training.distill.far_policy == "results/policies/jaco_reach_distill/best.pt"
    damper = text.replace("  avoid: {influence: 0.05}", "  avoid: {influence: 0.05, repulsion: damper, safety_gap: 0.01}")
    path.write_text(damper.replace("teacher_blend: [0.5, 1.0]", "teacher_blend: [0.5, 1.0], teacher_influence: 0.005"))
    with pytest.raises(SuiteError, match="teacher_influence"):
        load_suite(path)
    path.write_text(damper.replace("teacher_blend: [0.5, 1.0]", "teacher_blend: [0.5, 1.0], teacher_influence: 0.07"))
    suite, _ = load_suite(path)
    teacher = suite.training.distill.teacher_gains(suite.baselines.avoid)
    assert teacher.influence == 0.07 and suite.baselines.avoid.influence == 0.05
    assert teacher.model_dump(exclude={"influence"}) == suite.baselines.avoid.model_dump(exclude={"influence"})
    path.write_text(text.replace("teacher_blend: [0.5, 1.0]", "teacher_blend: [0.5, 1.0], teacher_repulsion: damper, "
                                                          "teacher_safety_gap: 0.025"))
    suite, _ = load_suite(path)
    teacher = suite.training.distill.teacher_gains(suite.baselines.avoid)
    assert (teacher.repulsion, teacher.safety_gap, suite.baselines.avoid.repulsion) == ("damper", 0.025, "push")
    path.write_text(text.replace("teacher_blend: [0.5, 1.0]", "teacher_blend: [0.5, 1.0], teacher_safety_gap: 0.025"))
    with pytest.raises(SuiteError, match="teacher_safety_gap.*damper"):
        load_suite(path)
    path.write_text(text.replace("teacher_blend: [0.5, 1.0]", "teacher_blend: [0.5, 1.0], teacher_repulsion: damper, "
                                                          "teacher_safety_gap: 0.05"))
    with pytest.raises(SuiteError, match="teacher_safety_gap.*must exceed its safety gap"):
        load_suite(path)
    no_distill = "".join(line for line in text.splitlines(keepends=True) if not line.startswith("  distill: {"))
    path.write_text(no_distill)
    with pytest.raises(SuiteError, match="max_env_steps"):
        load_suite(path)


def test_the_law_reads_only_the_jacobians_of_spheres_near_an_obstacle(jaco):
    """Asking pybullet only for the spheres within ρ gives the same commands, to the last bit, as
    all Jacobians; the others come back NaN, so a law that read them would fail here."""
    _, env = _training_env(jaco, 16, seed=4)
    try:
        gains = AvoidanceGains()
        for _ in range(30):
            env.step(torch.as_tensor(teacher_actions(env, gains), dtype=torch.float32))
        state, scene = env.state, env.scene
        nearest = nearest_obstacles(state.link_spheres, env.sphere_radii, scene.centers, scene.cfg.radius, scene.active)
        mask = nearest.gap < gains.influence
        assert mask.any() and not mask.all()
        some = law_jacobians(env.world, state.q, gains, nearest)
        assert np.isnan(some[:, 1:][~mask]).all() and np.isfinite(some[:, 1:][mask]).all()
        every = env.world.jacobians(state.q)
        np.testing.assert_array_equal(some[:, 1:][mask], every[:, 1:][mask])
        np.testing.assert_array_equal(avoidance_q_dot(gains, jaco, state, env.goal, some, nearest),
                                      avoidance_q_dot(gains, jaco, state, env.goal, every, nearest))
        np.testing.assert_array_equal(avoidance_filter(gains, np.zeros((16, 6)), some, nearest),
                                      avoidance_filter(gains, np.zeros((16, 6)), every, nearest))
    finally:
        env.close()


def _training_env(jaco, num_robots: int, seed: int):
    """The jaco_obstacles suite and its training environment on R4 with ``num_robots`` arms in this process."""
    suite, _ = load_suite(ROOT / "suites" / "jaco_obstacles.yaml")
    env_cfg = suite.env.model_copy(update={"num_robots": num_robots, "workers": 0})
    return suite, ReachingEnv(jaco, env_cfg, suite.reward, suite.regions[-1], seed=seed, obstacles=suite.obstacles,
                              obstacle_region=suite.obstacle_region)


def _ppo_cfg(suite):
    from bench.trainer import ppo_train_cfg

    return ppo_train_cfg(suite)


def test_distillation_needs_an_obstacle_suite(tmp_path, capsys):
    from bench.cli import main

    text = (ROOT / "suites" / "jaco_reach.yaml").read_text().replace(
        "  max_env_steps: 28000000\n", "  max_env_steps: 28000000\n  distill: {env_steps: 1000}\n")
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert main(["validate", str(path)]) != 0
    err = capsys.readouterr().err
    assert "training.distill" in err and "obstacles" in err and "Traceback" not in err
    # Without obstacles the controller's labels near the joint limits or the goal are a teacher of their
    # own; with teacher: avoid every label is the controller's, so a margin would say nothing.
    for margin in ("limit_margin: 0.3", "goal_margin: 0.05", "far_margin: 0.05"):
        path.write_text(text.replace("distill: {env_steps: 1000}", f"distill: {{env_steps: 1000, {margin}}}\n"
                                     "  init_from: results/policies/jaco_reach/best.pt"))
        assert main(["validate", str(path)]) == 0
        path.write_text(text.replace("distill: {env_steps: 1000}", f"distill: {{env_steps: 1000, {margin}, "
                                     "teacher: avoid}"))
        capsys.readouterr()
        assert main(["validate", str(path)]) != 0
        err = capsys.readouterr().err
        assert margin.split(":")[0] in err and "avoid_near_obstacles" in err and "Traceback" not in err


@pytest.mark.parametrize("stop_at", [60, 108], ids=["while_collecting", "while_fitting"])
def test_a_stop_during_distillation_keeps_the_rounds_already_fitted(jaco, stop_at):
    """A stop in round 2, while its rollouts run or while its fit runs, leaves the actor as round 1's
    fit left it, and only round 1 is reported."""
    suite, env = _training_env(jaco, 4, seed=5)
    try:
        obs = TensorDict({"policy": torch.zeros(4, observation_size(jaco, suite.obstacles))}, batch_size=[4])
        actor = Learner(obs, EnvShape(4, 6), _ppo_cfg(suite)).alg.get_policy()
        polls = iter(range(10**6))
        cfg = DistillConfig(env_steps=4 * 50 * 3, rounds=3, epochs=1, batch_size=64, teacher="avoid")
        fitted = {}

        def stop():
            # Polls 0-49: round 1's steps, 50: before its fit, 51-54: its 4 minibatches (200 pairs),
            # 55-104: round 2's steps, 105: before its fit, 106-112: its 7 minibatches (400 pairs).
            n = next(polls)
            if n == 55:
                fitted.update({k: v.clone() for k, v in actor.state_dict().items()})
            return n >= stop_at
        rows = distill(actor, env, cfg, AvoidanceGains(), seed=0, stop=stop, echo=lambda _: None)
        assert [r.round for r in rows] == [0]
        for key, value in actor.state_dict().items():
            torch.testing.assert_close(value, fitted[key])
    finally:
        env.close()


@pytest.mark.slow
def _smoke_distill_suite(path, distill: str):
    """``suites/smoke_obstacles.yaml`` as a distill-only suite with ``distill`` (a flow mapping) and
    one obstacle count, written to ``path``."""
    text = (ROOT / "suites" / "smoke_obstacles.yaml").read_text()
    text = text.replace("  max_env_steps: 640\n", f"  max_env_steps: 0\n  distill: {distill}\n")
    path.write_text(text.replace("obstacle_counts: [1, 3]}", "obstacle_counts: [1]}"))
    return path


def test_a_distill_only_run_exports_and_evaluates_the_distilled_policy(tmp_path, monkeypatch):
    """``training.distill`` with ``max_env_steps: 0`` on the smoke scale: the run distils, writes
    distill.csv and checkpoints/distilled.pt, keeps the distilled policy as best.pt (iteration 0) and
    fills Table II; the export differs from the reaching policy it started from. The labels come from
    the controller with ``teacher_influence`` as its ρ, while the suite's own avoid baseline keeps its;
    the far labels are ``far_policy``'s, the distilled reaching stage widened: it computes what that
    checkpoint computes on the reaching inputs, whatever the obstacle inputs."""
    import json

    import pandas as pd

    import bench.trainer
    from bench.cli import main

    teachers, far_policies = [], []
    real_distill = bench.trainer.distill

    def recording_distill(actor, env, cfg, teacher, *args, **kwargs):
        teachers.append(teacher)
        far_policies.append(kwargs.get("far_policy"))
        return real_distill(actor, env, cfg, teacher, *args, **kwargs)

    monkeypatch.setattr(bench.trainer, "distill", recording_distill)
    suite_file = _smoke_distill_suite(tmp_path / "distill.yaml",
                                      "{env_steps: 640, rounds: 2, epochs: 2, batch_size: 64, teacher_influence: 0.083,\n"
                                      "            far_margin: 0.05, far_policy: results/policies/jaco_reach_distill/best.pt}")
    out = tmp_path / "run"
    assert main(["run", str(suite_file), "--out", str(out)]) == 0
    rounds = pd.read_csv(out / "distill.csv")
    assert list(rounds["round"]) == [0, 1] and rounds["dataset"].iloc[-1] == 640
    summary = json.loads((out / "summary.json").read_text())
    assert summary["env_steps"] == 0 and summary["distillation"]["env_steps"] == 640
    assert summary["distillation"]["rounds"] == 2 and summary["distillation"]["wall_time_s"] > 0
    assert (out / "checkpoints" / "distilled.pt").exists() and (out / "best.pt").exists()
    distilled = torch.load(out / "best.pt", weights_only=False)["actor_state_dict"]
    reaching = torch.load(ROOT / "results" / "policies" / "jaco_reach" / "best.pt", weights_only=False)["actor_state_dict"]
    assert distilled["mlp.0.weight"].shape[1] > reaching["mlp.0.weight"].shape[1]
    assert not torch.equal(distilled["mlp.6.weight"], reaching["mlp.6.weight"])
    assert (out / "table2.csv").exists()
    assert [t.influence for t in teachers] == [0.083]
    assert load_suite(suite_file)[0].baselines.avoid.influence != 0.083
    from jailer.policy import LayerwiseMLPModel

    far_policy, = far_policies
    checkpoints = ROOT / "results" / "policies"
    expected = {}
    for name in ("jaco_reach_distill", "jaco_reach"):
        reference = LayerwiseMLPModel(TensorDict({"policy": torch.zeros(1, 18)}, batch_size=[1]), {"actor": ["policy"]},
                                      "actor", 6, obs_normalization=True,
                                      distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.5})
        reference.load_state_dict(torch.load(checkpoints / name / "best.pt", weights_only=False)["actor_state_dict"])
        expected[name] = reference.eval()
    width = far_policy.mlp[0].in_features
    base = torch.randn(64, 18, generator=torch.Generator().manual_seed(3))
    with torch.no_grad():
        want = expected["jaco_reach_distill"](TensorDict({"policy": base}, batch_size=[64]))
        assert not torch.allclose(want, expected["jaco_reach"](TensorDict({"policy": base}, batch_size=[64])), atol=1e-3)
        for extra in (torch.zeros(64, width - 18), torch.full((64, width - 18), 0.2)):
            got = far_policy(TensorDict({"policy": torch.cat([base, extra], dim=1)}, batch_size=[64]))
            torch.testing.assert_close(got, want)


@pytest.mark.slow
def test_a_reaching_suite_distils_from_the_controller_near_joint_limits(tmp_path):
    """``training.distill.limit_margin`` without obstacles (suites/smoke.yaml from the committed
    reaching policy): the run distils, keeps the distilled policy as best.pt and changes it. With
    validation trials, best.pt is chosen by them, and the distilled policy is validated though the
    curriculum never left R1."""
    import pandas as pd

    from bench.cli import main

    text = (ROOT / "suites" / "smoke.yaml").read_text().replace(
        "  max_env_steps: 1280\n", "  max_env_steps: 0\n  init_from: results/policies/jaco_reach/best.pt\n"
        "  distill: {env_steps: 640, rounds: 2, epochs: 2, batch_size: 64, limit_margin: 3.0}\n"
        "  validation_trials: 2\n  validation_seed: 99\n"
    ) + "protocol: {trials: 2, seed: 5, max_time_s: 0.5, batch: 2, workers: 0}\n"
    suite_file = tmp_path / "distill.yaml"
    suite_file.write_text(text)
    out = tmp_path / "run"
    assert main(["run", str(suite_file), "--out", str(out), "--no-tables"]) == 0
    assert list(pd.read_csv(out / "distill.csv")["dataset"]) == [320, 640]
    assert list(pd.read_csv(out / "validation.csv")["iteration"]) == [0]
    distilled = torch.load(out / "best.pt", weights_only=False)["actor_state_dict"]
    reaching = torch.load(ROOT / "results" / "policies" / "jaco_reach" / "best.pt", weights_only=False)["actor_state_dict"]
    assert distilled["mlp.0.weight"].shape == reaching["mlp.0.weight"].shape
    assert not torch.equal(distilled["mlp.6.weight"], reaching["mlp.6.weight"])


def test_ensemble_members_are_checked_and_each_is_the_suite_with_its_settings_replaced(tmp_path):
    from bench.suite import SuiteError

    text, found = re.subn(r",\n +members: \[[^\]]*\]", "", (ROOT / "suites" / "jaco_obstacles.yaml").read_text())
    assert found == 1 and "teacher_blend: [0.5, 1.0]," in text
    assert len(load_suite(ROOT / "suites" / "jaco_obstacles.yaml")[0].member_suites()) == 2
    path = tmp_path / "members.yaml"
    path.write_text(text.replace("teacher_blend: [0.5, 1.0],", "teacher_blend: [0.5, 1.0], members: [{teacher_share_decay: "
                                                               "0.25}, {teacher_safety_gap: 0.025}],"))
    with pytest.raises(SuiteError, match=r"members\[1\]\.teacher_safety_gap.*damper"):
        load_suite(path)
    path.write_text(text.replace("teacher_blend: [0.5, 1.0],", "teacher_blend: [0.5, 1.0], members: [{teacher_share_decay: "
                                                               "0.125}, {teacher_repulsion: damper, teacher_safety_gap: "
                                                               "0.025}],"))
    suite, _ = load_suite(path)
    own, decay, damper = suite.member_suites()
    base = {**suite.training.distill.model_dump(exclude={"members"}), "concurrent_members": 1}   # each a run of one
    assert own.training.distill.model_dump(exclude={"members"}) == base and not own.training.distill.members
    assert decay.training.distill.model_dump(exclude={"members"}) == {**base, "teacher_share_decay": 0.125}
    assert damper.training.distill.teacher_gains(suite.baselines.avoid).repulsion == "damper"
    assert own.model_dump(exclude={"training"}) == suite.model_dump(exclude={"training"})
    path.write_text(path.read_text().replace("  max_env_steps: 0\n", "  max_env_steps: 1000\n"))
    with pytest.raises(SuiteError, match="members.*max_env_steps: 0"):
        load_suite(path)


def test_the_reaching_ensemble_is_the_distillation_suite_in_16_and_in_8_rounds():
    """suites/jaco_reach_ensemble.yaml: its students are suites/jaco_reach_distill.yaml's distillation
    as it is (16 rounds) and in 8 rounds, every other setting the same, and its committed first
    student is the ``policy_distilled`` row's."""
    ensemble, _ = load_suite(ROOT / "suites" / "jaco_reach_ensemble.yaml")
    distill, _ = load_suite(ROOT / "suites" / "jaco_reach_distill.yaml")
    sixteen, eight = ensemble.member_suites()
    assert [m.training.distill.rounds for m in (sixteen, eight)] == [16, 8]
    expected = distill.model_dump(mode="json", exclude={"name", "output"})
    assert sixteen.model_dump(mode="json", exclude={"name", "output"}) == expected
    expected["training"]["distill"]["rounds"] = 8
    assert eight.model_dump(mode="json", exclude={"name", "output"}) == expected
    committed = ROOT / "results" / "policies"
    first = torch.load(committed / "jaco_reach_ensemble" / "members" / "0" / "best.pt", weights_only=False)
    row = torch.load(committed / "jaco_reach_distill" / "best.pt", weights_only=False)
    assert all(torch.equal(first["actor_state_dict"][k], v) for k, v in row["actor_state_dict"].items())


def test_an_ensemble_run_distils_each_member_and_exports_the_mean_of_their_actions(tmp_path, capsys):
    """``training.distill.members`` on the smoke scale: each student is a run folder of its own,
    the run's policy.pt and policy.onnx give the mean of the students' actions, Table II is
    written, and ``--resume`` keeps the finished students."""
    import json

    import onnxruntime
    import pandas as pd

    from bench.cli import main

    suite_file = _smoke_distill_suite(tmp_path / "ensemble.yaml",
                                      "{env_steps: 320, rounds: 2, epochs: 1, batch_size: 64,\n"
                                      "            members: [{teacher_repulsion: damper, teacher_safety_gap: 0.03, rounds: 1}]}")
    text = suite_file.read_text()
    out = tmp_path / "run"
    assert main(["run", str(suite_file), "--out", str(out)]) == 0
    members = [torch.jit.load(str(out / "members" / str(i) / "policy.pt")) for i in (0, 1)]
    ensemble = torch.jit.load(str(out / "policy.pt"))
    obs = torch.randn(16, members[0].obs_normalizer._mean.shape[1], generator=torch.Generator().manual_seed(5))
    with torch.no_grad():
        one, two = members[0](obs), members[1](obs)
        assert not torch.allclose(one, two, atol=1e-3)
        torch.testing.assert_close(ensemble(obs), (one + two) / 2)
        session = onnxruntime.InferenceSession(str(out / "policy.onnx"), providers=["CPUExecutionProvider"])
        np.testing.assert_allclose(session.run(None, {"obs": obs.numpy()})[0], ensemble(obs).numpy(), atol=1e-5)
    summary = json.loads((out / "summary.json").read_text())
    assert [m["distill"]["teacher_repulsion"] for m in summary["ensemble"]] == [None, "damper"]
    assert json.loads((out / "policy.json").read_text())["ensemble"]["members"][1].endswith("members/1/policy.pt")
    assert (out / "table2.csv").exists()
    assert [len(pd.read_csv(out / "members" / str(i) / "distill.csv")) for i in (0, 1)] == [2, 1]   # its own rounds
    stamps = [(out / "members" / str(i) / "policy.pt").stat().st_mtime_ns for i in (0, 1)]
    capsys.readouterr()
    assert main(["run", str(suite_file), "--out", str(out), "--resume", "--no-tables"]) == 0
    assert capsys.readouterr().out.count("kept") == 2
    assert [(out / "members" / str(i) / "policy.pt").stat().st_mtime_ns for i in (0, 1)] == stamps
    suite_file.write_text(text.replace("teacher_safety_gap: 0.03,", "teacher_safety_gap: 0.02,"))
    assert main(["run", str(suite_file), "--out", str(out), "--resume", "--no-tables"]) == 2
    assert "members/1: this member was trained with other settings than training.distill.members[0]" in \
        capsys.readouterr().err


def test_members_distilled_two_at_a_time_are_the_same_to_the_bit(tmp_path, capsys):
    """``training.distill.concurrent_members: 2`` trains each student in a process of its own, both
    at once: every member's checkpoint and DAgger rounds are those of the one-at-a-time run to the
    bit, and so is the ensemble's export."""
    import pandas as pd

    from bench.cli import main

    distill = ("{env_steps: 320, rounds: 2, epochs: 1, batch_size: 64,\n"
               "            members: [{teacher_repulsion: damper, teacher_safety_gap: 0.03}]CONCURRENT}")
    runs = {}
    for at_once in (1, 2):
        suite_file = _smoke_distill_suite(tmp_path / f"ensemble{at_once}.yaml", distill.replace(
            "CONCURRENT", f", concurrent_members: {at_once}"))
        runs[at_once] = tmp_path / f"run{at_once}"
        assert main(["run", str(suite_file), "--out", str(runs[at_once]), "--no-tables"]) == 0
        printed = capsys.readouterr().out
        assert ("a group of its own, 2 at a time" in printed) == (at_once == 2)
    for i in (0, 1):
        one, two = (torch.load(runs[k] / "members" / str(i) / "best.pt", weights_only=False)["actor_state_dict"]
                    for k in (1, 2))
        assert one.keys() == two.keys() and all(torch.equal(one[name], two[name]) for name in one)
        rounds = [pd.read_csv(runs[k] / "members" / str(i) / "distill.csv") for k in (1, 2)]
        pd.testing.assert_frame_equal(rounds[0].drop(columns="wall_time_s"), rounds[1].drop(columns="wall_time_s"))
    members = [torch.load(runs[1] / "members" / str(i) / "best.pt", weights_only=False)["actor_state_dict"]
               for i in (0, 1)]
    assert not torch.equal(members[0]["mlp.6.weight"], members[1]["mlp.6.weight"])
    obs = torch.randn(8, members[0]["mlp.0.weight"].shape[1], generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        assert torch.equal(torch.jit.load(str(runs[1] / "policy.pt"))(obs), torch.jit.load(str(runs[2] / "policy.pt"))(obs))
    assert json.loads((runs[2] / "summary.json").read_text())["concurrent_members"] == 2


def test_a_stop_to_the_group_ends_every_member_in_training_and_no_process_is_left(tmp_path):
    """SIGINT (SIGTERM takes the same handler) to the process group of an ensemble run with two members distilling at once:
    the ensemble process passes the stop on to both member processes (each in a process group of its
    own), each stops, checkpoints and exports, no further member starts, the run ends without a
    traceback and no process of it is left."""
    import os
    import signal
    import time

    suite_file = _smoke_distill_suite(tmp_path / "long.yaml",
                                      "{env_steps: 100000000, rounds: 2, epochs: 1, batch_size: 64, concurrent_members: 2,\n"
                                      "            members: [{teacher_share_decay: 0.25}, {teacher_share_decay: 0.1}]}")
    out = tmp_path / "run"
    proc = start_bench_run(suite_file, out)
    seen, groups, deadline = set(), [proc.pid], time.time() + 240
    for line in proc.stdout:
        groups += [int(pid) for pid in re.findall(r"\(process (\d+), a group of its own", line)]
        if line.startswith("[member ") and "distilling" in line:
            seen.add(line.split("]")[0])
        if len(seen) == 2 or time.time() > deadline:
            break
    assert seen == {"[member 1", "[member 2"} and len(groups) == 3
    os.killpg(proc.pid, signal.SIGINT)
    rest = proc.communicate(timeout=240)[0]
    assert proc.returncode == 0, rest
    assert "Traceback" not in rest and "stopped early: the ensemble is left to" in rest, rest
    for i in (0, 1):
        summary = json.loads((out / "members" / str(i) / "summary.json").read_text())
        assert summary["stopped_early"] is True and (out / "members" / str(i) / "policy.pt").exists()
    assert not (out / "members" / "2").exists() and not (out / "policy.pt").exists()
    alive = wait_until_groups_end(groups)     # the run's group and each member's
    assert not alive, f"processes of the stopped run are still alive in groups {alive}"


def test_a_resumed_run_whose_distillation_was_stopped_distils_afresh(tmp_path, monkeypatch, capsys):
    """A stop during ``training.distill`` leaves the student as the rounds fitted so far left it;
    ``--resume`` neither keeps that student nor continues from a data set it no longer has: it
    distils afresh and gives the student of a run that was never stopped, to the bit."""
    import os
    import signal

    import pandas as pd

    import bench.trainer
    from bench.cli import main

    suite_file = _smoke_distill_suite(tmp_path / "distill.yaml", "{env_steps: 320, rounds: 2, epochs: 1, batch_size: 64}")
    straight, stopped = tmp_path / "straight", tmp_path / "stopped"
    assert main(["run", str(suite_file), "--out", str(straight), "--no-tables"]) == 0
    real_distill = bench.trainer.distill

    def stopped_after_the_first_round(actor, env, cfg, teacher, seed, stop, echo, **kwargs):
        def echo_then_stop(line: str) -> None:
            echo(line)
            if line.startswith("distill round 1/"):
                os.kill(os.getpid(), signal.SIGINT)     # a Ctrl-C: run_suite's handler sets the stop flag

        return real_distill(actor, env, cfg, teacher, seed, stop=stop, echo=echo_then_stop, **kwargs)

    monkeypatch.setattr(bench.trainer, "distill", stopped_after_the_first_round)
    assert main(["run", str(suite_file), "--out", str(stopped), "--no-tables"]) == 0
    assert len(pd.read_csv(stopped / "distill.csv")) == 1
    assert json.loads((stopped / "summary.json").read_text())["stopped_early"] is True
    monkeypatch.setattr(bench.trainer, "distill", real_distill)
    capsys.readouterr()
    assert main(["run", str(suite_file), "--out", str(stopped), "--resume", "--no-tables"]) == 0
    assert "the distillation was stopped after 1 of its 2 rounds; it starts afresh" in capsys.readouterr().out
    one, two = (torch.load(run / "best.pt", weights_only=False)["actor_state_dict"] for run in (straight, stopped))
    assert all(torch.equal(one[name], two[name]) for name in one)
    rounds = [pd.read_csv(run / "distill.csv").drop(columns="wall_time_s") for run in (straight, stopped)]
    pd.testing.assert_frame_equal(*rounds)
    assert json.loads((stopped / "summary.json").read_text())["stopped_early"] is False


def test_a_resumed_run_whose_distillation_had_finished_keeps_its_distillation_summary(tmp_path):
    """``--resume`` on a run whose distillation had finished (stopped in its final evaluation, say)
    keeps the distilled student and evaluates it again; its summary still reports the distillation
    (rounds, data set, wall time: an ensemble's wall time sums them), read back from ``distill.csv``."""
    from bench.cli import main

    suite_file = _smoke_distill_suite(tmp_path / "distill.yaml", "{env_steps: 320, rounds: 2, epochs: 1, batch_size: 64}")
    out = tmp_path / "run"
    assert main(["run", str(suite_file), "--out", str(out), "--no-tables"]) == 0
    first = json.loads((out / "summary.json").read_text())
    assert first["distillation"]["rounds"] == 2
    assert main(["run", str(suite_file), "--out", str(out), "--resume", "--no-tables"]) == 0
    assert json.loads((out / "summary.json").read_text())["distillation"] == first["distillation"]


@pytest.mark.parametrize("members,signame", [(True, "SIGINT"), (False, "SIGTERM")])
def test_a_stop_during_the_runs_table_ii_ends_it_and_leaves_the_table(tmp_path, members, signame):
    """A stop to the process group while ``python -m bench run`` fills Table II (an ensemble's, in a
    pool of two workers, or a lone run's, in its own process) ends the table at once: its workers
    end, nothing of the table is written, the policy stays exported, the summary says
    ``stopped_early`` and where the table went; exit 0, no traceback, no process left. (The
    ensemble's table used to run with the stop only held, a lone run's to ignore a SIGTERM.)"""
    import signal

    ensemble = ",\n            members: [{teacher_repulsion: damper}]" if members else ""
    suite_file = _smoke_distill_suite(tmp_path / "stop.yaml",
                                      "{env_steps: 320, rounds: 2, epochs: 1, batch_size: 64" + ensemble + "}")
    text = suite_file.read_text().replace("obstacle_trials: 4,", "obstacle_trials: 40,")
    suite_file.write_text(text.replace("workers: 0,", "workers: 2," if members else "workers: 0,"))
    out = tmp_path / "run"
    proc = start_bench_run(suite_file, out)
    rest = signal_at_startup(proc, getattr(signal, signame), line_start="Table II: ")
    assert proc.returncode == 0, rest
    assert "Traceback" not in rest and "KeyboardInterrupt" not in rest, rest
    assert "Table II stopped after" in rest and "stopped early: Table II is left to" in rest, rest
    assert wait_until_groups_end([proc.pid]) == []
    assert (out / "policy.pt").exists() and not (out / "table2.csv").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped_early"] is True and "table2" not in summary


def test_a_member_killed_stops_the_ensemble_with_one_line(tmp_path):
    """A member process that dies (here SIGKILL, as an out-of-memory kill would) while two train at
    once: the ensemble stops the other member, which keeps its checkpoints, and ends with exit 1 and
    one error line naming the member, without a traceback of its own."""
    import os
    import re
    import signal

    suite_file = _smoke_distill_suite(tmp_path / "long.yaml",
                                      "{env_steps: 100000000, rounds: 2, epochs: 1, batch_size: 64, concurrent_members: 2,\n"
                                      "            members: [{teacher_share_decay: 0.25}]}")
    out = tmp_path / "run"
    proc = start_bench_run(suite_file, out)
    seen, pids = [], {}
    for line in proc.stdout:
        seen.append(line)
        started = re.match(r"ensemble member (\d)/2 into .* \(process (\d+),", line)
        if started:
            pids[started.group(1)] = int(started.group(2))
        if "2" in pids and line.startswith("[member 2] distilling"):
            break
    os.kill(pids["2"], signal.SIGKILL)
    rest = "".join(seen) + proc.communicate(timeout=180)[0]
    assert proc.returncode == 1, rest
    assert "error: ensemble member 2/2 failed (exit code -9); the others were stopped" in rest, rest
    assert "Traceback" not in rest, rest
    assert wait_until_groups_end([proc.pid, pids["1"]]) == []
    assert json.loads((out / "members" / "0" / "summary.json").read_text())["stopped_early"] is True


def test_a_stop_while_an_ensemble_starts_ends_it_cleanly(tmp_path):
    """SIGINT to the process group while ``python -m bench run`` of an ensemble with two members at
    once is still starting (held by ``python -m bench`` until the ensemble's handlers take over, or
    passed on to the member processes if they have started): the first member stops before it
    trains and exports, no traceback, exit 0, no ensemble."""
    import signal

    suite_file = _smoke_distill_suite(tmp_path / "long.yaml",
                                      "{env_steps: 100000000, rounds: 2, epochs: 1, batch_size: 64, concurrent_members: 2,\n"
                                      "            members: [{teacher_share_decay: 0.25}]}")
    out = tmp_path / "run"
    proc = start_bench_run(suite_file, out)
    rest = signal_at_startup(proc, signal.SIGINT)   # the members not yet started
    assert proc.returncode == 0, rest
    assert "Traceback" not in rest and "KeyboardInterrupt" not in rest, rest
    assert "stopped early: the ensemble is left to" in rest, rest
    summary = json.loads((out / "members" / "0" / "summary.json").read_text())
    assert summary["stopped_early"] is True and (out / "members" / "0" / "policy.pt").exists()
    assert not (out / "policy.pt").exists()
