"""Sensors: quantising encoders and a noisy force sensor.

Noise is drawn before a run from a seeded generator (``rng=``), so a run is
reproducible bit for bit, compiled or not.
"""

from __future__ import annotations

import math

import numpy as np

from tendonarm._jit import jit_hot
from tendonarm.model.params import SensorParams

__all__ = ["THESIS_NOISE", "SensorNoiseStream", "draw_force_noise", "quantize", "sensor_noise"]

#: The sensor noise of the thesis's ``sp.noise = 1`` as dotted parameter changes (SI). The
#: listing (Appendix B) seeds each sensor (``sp.qnoise``, ``sp.mnoise``) but leaves the
#: magnitudes in its Simulink blocks, so each is derived from the sensor it stands for:
#:
#: - ``sensors.joint_encoder_noise`` = 1e-4 rad: the joint-encoder noise of the steering
#:   prototype (design notes, section 8), 0.64 of one count of the 40000-count joint
#:   encoder (``joint_encoder_step`` = 1.571e-4 rad);
#: - ``sensors.motor_encoder_noise`` = 9.587e-5 rad: one count of the 16-bit motor
#:   encoder (``motor_encoder_step`` = 2 pi / 65536);
#: - ``sensors.force_noise_std`` = 0.02 N: the force sensor of chapters 5-6 as the arm1x2
#:   preset and E1-E5 have it (1 % of E6's 2 N reference).
THESIS_NOISE = {
    "sensors.joint_encoder_noise": 1e-4,
    "sensors.motor_encoder_noise": 2.0 * math.pi / 65536.0,
    "sensors.force_noise_std": 0.02,
}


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


class SensorNoiseStream:
    """Every sensor's noise of a run, drawn a block at a time (:func:`sensor_noise`'s rows).

    A generator's stream does not depend on how its draws are split, so
    ``draw(n1)`` then ``draw(n2)`` gives the rows ``sensor_noise(..., n1 + n2)``
    gives: a streamed run then needs no noise array of its whole duration.

    Parameters
    ----------
    sensors : SensorParams
    N : int
        Number of joints.
    rng : int, numpy.random.Generator or None
        Seed or generator of the force sensor's noise.
    seed : int
        Seed of the encoders' noise: the joint encoders' and the motor encoders'
        own generators (``[seed, 1]``, ``[seed, 2]``).
    M : int
        Number of motors (0: no motor-encoder columns, the rows of a caller
        that has none).
    """

    def __init__(self, sensors: SensorParams, N: int, rng=None, seed: int = 0, M: int = 0):
        self.sensors = sensors
        self.N = N
        self.M = M
        self._gen = np.random.default_rng(rng)
        enc = sensors.joint_encoder_noise > 0.0
        self._enc_gen = np.random.default_rng([seed, 1]) if enc else None
        mot = sensors.motor_encoder_noise > 0.0 and M > 0
        self._mot_gen = np.random.default_rng([seed, 2]) if mot else None

    def draw(self, n_steps: int) -> np.ndarray:
        """The next ``n_steps`` rows, shape (n_steps, 2N + 1 + M) (see :func:`sensor_noise`).

        Parameters
        ----------
        n_steps : int
            Number of control periods.

        Returns
        -------
        ndarray, shape (n_steps, 2N + 1 + M)
            Force noise as torque [Nm] (N), as normal force [N] (1), joint-encoder
            noise [rad] (N), motor-encoder noise [rad] (M).
        """
        N, M, s = self.N, self.M, self.sensors
        torque = draw_force_noise(s, n_steps, N, rng=self._gen)
        out = np.zeros((n_steps, 2 * N + 1 + M))
        out[:, :N] = torque
        out[:, N] = torque[:, 0] / s.force_lever
        if self._enc_gen is not None:
            enc = self._enc_gen.standard_normal((n_steps, N)) * s.joint_encoder_noise
            out[:, N + 1 : 2 * N + 1] = enc
        if self._mot_gen is not None:
            mot = self._mot_gen.standard_normal((n_steps, M)) * s.motor_encoder_noise
            out[:, 2 * N + 1 :] = mot
        return out


def sensor_noise(
    sensors: SensorParams, n_steps: int, N: int, rng=None, seed: int = 0, M: int = 0
) -> np.ndarray:
    """Every sensor's noise of a run, shape (n_steps, 2N + 1 + M), as the loop takes it.

    Columns: the force sensor's noise converted to torque [Nm] (N, drawn by
    :func:`draw_force_noise` from ``rng``), the same noise in newtons for
    the normal force ``F_n`` of a task-space contact (1) and the joint
    encoders' white noise [rad] (N; ``joint_encoder_noise``, drawn from its
    own generator seeded by ``seed`` so that switching it on leaves the other
    draws as they were) and the motor encoders' [rad] (M;
    ``motor_encoder_noise``, a third generator, the thesis's ``sp.mnoise``).
    :class:`SensorNoiseStream` draws the same rows a block at a time.

    Parameters
    ----------
    sensors : SensorParams
    n_steps : int
    N : int
        Number of joints.
    rng : int, numpy.random.Generator or None
        Seed or generator of the force sensor's noise.
    seed : int
        Seed of the encoders' noise.
    M : int
        Number of motors.

    Returns
    -------
    ndarray, shape (n_steps, 2N + 1 + M)
    """
    return SensorNoiseStream(sensors, N, rng=rng, seed=seed, M=M).draw(n_steps)
