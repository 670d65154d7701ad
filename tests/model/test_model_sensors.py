"""Sensor noise (tendonarm.model.sensors): the motor encoders' beside the joint encoders' and
the force sensor's, each from its own seeded generator; the thesis's magnitudes."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tendonarm
from tendonarm.model.params import SensorParams
from tendonarm.model.sensors import THESIS_NOISE, SensorNoiseStream, sensor_noise

N, M = 2, 6


def test_columns_and_magnitudes():
    s = SensorParams(force_noise_std=0.02, joint_encoder_noise=1e-4, motor_encoder_noise=2e-4)
    x = sensor_noise(s, 200_000, N, rng=3, seed=5, M=M)
    assert x.shape == (200_000, 2 * N + 1 + M)
    np.testing.assert_allclose(x[:, :N].std(axis=0), 0.02 * s.force_lever, rtol=0.01)
    np.testing.assert_allclose(x[:, N], x[:, 0] / s.force_lever)
    np.testing.assert_allclose(x[:, N + 1 : 2 * N + 1].std(axis=0), 1e-4, rtol=0.01)
    np.testing.assert_allclose(x[:, 2 * N + 1 :].std(axis=0), 2e-4, rtol=0.01)
    assert abs(np.corrcoef(x[:, N + 1], x[:, 2 * N + 1])[0, 1]) < 0.01
    assert sensor_noise(s, 10, N, rng=3, seed=5).shape == (10, 2 * N + 1)  # no motors: none


def test_switching_motor_noise_on_leaves_the_other_draws_and_is_seeded():
    base = SensorParams(force_noise_std=0.02, joint_encoder_noise=1e-4)
    on = SensorParams(force_noise_std=0.02, joint_encoder_noise=1e-4, motor_encoder_noise=1e-4)
    a = sensor_noise(base, 500, N, rng=1, seed=2, M=M)
    b = sensor_noise(on, 500, N, rng=1, seed=2, M=M)
    np.testing.assert_array_equal(a[:, : 2 * N + 1], b[:, : 2 * N + 1])
    assert np.all(a[:, 2 * N + 1 :] == 0.0) and np.all(b[:, 2 * N + 1 :] != 0.0)
    np.testing.assert_array_equal(b, sensor_noise(on, 500, N, rng=1, seed=2, M=M))
    assert not np.array_equal(
        b[:, 2 * N + 1 :], sensor_noise(on, 500, N, rng=1, seed=3, M=M)[:, 2 * N + 1 :]
    )
    # streamed in blocks: the same rows
    st = SensorNoiseStream(on, N, rng=1, seed=2, M=M)
    np.testing.assert_array_equal(np.vstack([st.draw(123), st.draw(377)]), b)


def test_thesis_noise_is_what_its_sensors_give():
    s = SensorParams()
    assert THESIS_NOISE["sensors.motor_encoder_noise"] == pytest.approx(s.motor_encoder_step)
    assert THESIS_NOISE["sensors.motor_encoder_noise"] == pytest.approx(2 * math.pi / 65536)
    assert THESIS_NOISE["sensors.joint_encoder_noise"] / s.joint_encoder_step == pytest.approx(
        0.6366, abs=1e-4
    )
    assert (
        THESIS_NOISE["sensors.force_noise_std"] == tendonarm.make("arm1x2").sensors.force_noise_std
    )


def test_the_motor_encoders_read_the_noise_in_the_loop():
    from tendonarm.sim import simulate

    p = tendonarm.make("arm1x2", duration=0.5)
    quiet = simulate(p)
    noisy = simulate(p.with_changes(**{"sensors.motor_encoder_noise": 5e-4}))
    e0 = quiet["theta_m_meas"] - quiet["theta_m"]
    e1 = noisy["theta_m_meas"] - noisy["theta_m"]
    step = p.sensors.motor_encoder_step
    assert np.abs(e0).max() <= step / 2 + 1e-12  # quantisation only
    # noise of 5e-4 rad through the quantiser: std sqrt(sigma^2 + step^2 / 12)
    assert e1[100:].std() == pytest.approx(math.sqrt(5e-4**2 + step**2 / 12), rel=0.1)
    np.testing.assert_array_equal(quiet["q_meas"][:1], noisy["q_meas"][:1])
