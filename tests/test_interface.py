"""The robot interface of the deployment mode (paper, Sec. III-D): reference, filter, latency, noise."""

from __future__ import annotations

import numpy as np
import pytest

from jailer.sim import BulletWorld, InterfaceConfig, RobotInterface, SimState


def _state(q: np.ndarray) -> SimState:
    return SimState(q=np.asarray(q, float), q_dot=np.zeros_like(q, dtype=float), end_effector=np.zeros((len(q), 3)),
                    end_effector_orientation=np.tile([0.0, 0.0, 0.0, 1.0], (len(q), 1)))


def test_deployment_reference_is_the_filtered_measurement_plus_lambda_dt_q_dot():
    cfg = InterfaceConfig(reference="measured", lambda_1=0.5, filter_beta=0.8)
    interface = RobotInterface(cfg, np.random.default_rng(0))
    interface.reset(_state(np.zeros((1, 2))))
    q_filtered = np.zeros((1, 2))
    for q in ([1.0, -1.0], [2.0, 0.0], [2.0, 4.0]):
        measured = interface.measure(_state(np.array([q])))
        q_filtered = 0.8 * q_filtered + 0.2 * np.array([q])
        np.testing.assert_allclose(measured.q, q_filtered)
        q_dot_desired = np.array([[0.3, -0.6]])
        np.testing.assert_allclose(interface.reference(q_dot_desired, 0.01), q_filtered + 0.5 * 0.01 * q_dot_desired)
    assert RobotInterface(InterfaceConfig(), np.random.default_rng(0)).reference(q_dot_desired, 0.01) is None


def test_latency_delays_measurements_by_whole_periods():
    interface = RobotInterface(InterfaceConfig(latency_steps=2), np.random.default_rng(0))
    interface.reset(_state(np.zeros((1, 1))))
    seen = [interface.measure(_state(np.array([[float(t)]]))).q[0, 0] for t in range(1, 6)]
    assert seen == [0.0, 0.0, 1.0, 2.0, 3.0]


def test_sensor_noise_has_the_configured_spread_and_is_seeded():
    cfg = InterfaceConfig(q_noise_std=0.01, q_dot_noise_std=0.1)
    draws = []
    for _ in range(2):
        interface = RobotInterface(cfg, np.random.default_rng(4))
        interface.reset(_state(np.zeros((2000, 3))))
        draws.append(interface.measure(_state(np.zeros((2000, 3)))))
    assert np.std(draws[0].q) == pytest.approx(0.01, rel=0.05)
    assert np.std(draws[0].q_dot) == pytest.approx(0.1, rel=0.05)
    np.testing.assert_array_equal(draws[0].q, draws[1].q)


def test_the_ideal_interface_passes_the_true_state_through():
    interface = RobotInterface(InterfaceConfig(), np.random.default_rng(0))
    truth = _state(np.random.default_rng(1).normal(size=(4, 6)))
    interface.reset(truth)
    np.testing.assert_array_equal(interface.measure(truth).q, truth.q)


def test_world_tracks_a_given_reference_with_the_scaled_gain(jaco):
    stiff = BulletWorld(jaco, 1, position_gain_scale=1.0)
    soft = BulletWorld(jaco, 1, position_gain_scale=0.2)
    try:
        target = np.asarray(jaco.home)[None] + 0.1
        for world in (stiff, soft):
            for _ in range(5):
                world.step(np.zeros((1, 6)), target)
            np.testing.assert_allclose(world.q_desired, target)
        # The lower proportional gain closes less of the gap in the same time.
        lag = {k: np.abs(w.read().q - target).sum() for k, w in (("stiff", stiff), ("soft", soft))}
        assert lag["soft"] > lag["stiff"]
    finally:
        stiff.close()
        soft.close()
