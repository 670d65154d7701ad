"""Sensors: quantising encoders and a noisy force sensor.

Noise is drawn before a run from a seeded generator (``rng=``), so a run is
reproducible bit for bit, compiled or not.
"""

from __future__ import annotations

import math

import numpy as np

from tendonarm._jit import jit_hot
from tendonarm.model.params import SensorParams

__all__ = ["draw_force_noise", "quantize", "sensor_noise"]


@jit_hot
def quantize_scalar(x, step):
    """Round ``x`` to the encoder grid ``step`` (0: ideal sensor)."""
    if step <= 0.0:
        return x
    return step * math.floor(x / step + 0.5)


def quantize(x, step: float) -> np.ndarray:
    """Encoder reading of angles ``x`` [rad] with resolution ``step`` [rad] (0: ideal)."""
    x = np.asarray(x, dtype=np.float64)
    if step <= 0.0:
        return x.copy()
    return step * np.floor(x / step + 0.5)


def draw_force_noise(
    sensors: SensorParams, n_steps: int, n_channels: int = 1, rng=None
) -> np.ndarray:
    """White force-sensor noise converted to torque, shape (n_steps, n_channels) [Nm].

    Parameters
    ----------
    sensors : SensorParams
        ``force_noise_std`` [N] and ``force_lever`` [m].
    rng : int, numpy.random.Generator or None
        Seed or generator.
    """
    gen = np.random.default_rng(rng)
    return (
        gen.standard_normal((n_steps, n_channels)) * sensors.force_noise_std * sensors.force_lever
    )


def sensor_noise(
    sensors: SensorParams, n_steps: int, N: int, rng=None, seed: int = 0
) -> np.ndarray:
    """Every sensor's noise of a run, shape (n_steps, 2N + 1), as the loop takes it.

    Columns: the force sensor's noise converted to torque [Nm] (N, drawn by
    :func:`draw_force_noise` from ``rng``), the same noise in newtons for
    the normal force ``F_n`` of a task-space contact (1) and the joint
    encoders' white noise [rad] (N; ``joint_encoder_noise``, drawn from its
    own generator seeded by ``seed`` so that switching it on leaves the other
    draws as they were).
    """
    torque = draw_force_noise(sensors, n_steps, N, rng=rng)
    out = np.zeros((n_steps, 2 * N + 1))
    out[:, :N] = torque
    out[:, N] = torque[:, 0] / sensors.force_lever
    if sensors.joint_encoder_noise > 0.0:
        gen = np.random.default_rng([seed, 1])
        out[:, N + 1 :] = gen.standard_normal((n_steps, N)) * sensors.joint_encoder_noise
    return out
