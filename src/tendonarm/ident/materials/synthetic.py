"""Seeded logs of a lever pressing a hysteretic material, with the TU/e lever's noise.

:func:`synthetic_material_log` imitates the TU/e haptic lever on foam
(``../shared/real/tue-1dof-haptic``): 2 kHz, about ten presses in 5 s, each a
smooth rise into the material, a hold and a release back into free motion; the
surface moves a little from press to press (a foam does not recover between
touches). The torque is the law of :mod:`tendonarm.ident.materials.models` plus
the lever's force-sensor noise: white noise through the sensor's 40 Hz
first-order low-pass (so the residuals of a correct model are coloured, as on
the lever), scaled to a standard deviation of :data:`LEVER_NOISE_STD` (the
free-motion noise measured on the foam runs: 0.002-0.010 Nm), a constant
offset, and the angle quantized by the lever's encoder step
(:data:`LEVER_ENCODER_STEP`, 2 pi / (7500 * 4 * 10) rad).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tendonarm.ident.materials.models import MATERIAL_MODELS, material_force

__all__ = ["LEVER_ENCODER_STEP", "LEVER_NOISE_STD", "synthetic_material_log"]

#: Encoder step of the TU/e lever [rad] (its README: posAccuracy).
LEVER_ENCODER_STEP = 2.0 * math.pi / (7500 * 4 * 10)

#: Force-sensor noise of the TU/e lever [Nm] (free motion of the foam runs, median).
LEVER_NOISE_STD = 0.004

#: The lever's force-sensor low-pass [Hz].
LEVER_FORCE_FILTER = 40.0


def _press_profile(t: np.ndarray, gen: np.random.Generator, n_press: int, depth: tuple):
    """Angle relative to the surface [rad]: presses separated by free motion, and press times."""
    period = t[-1] / n_press
    q = np.full(t.size, -0.03)
    presses = []
    for i in range(n_press):
        t0 = (i + gen.uniform(0.05, 0.15)) * period
        rise, hold, fall = (gen.uniform(0.15, 0.25) * period, gen.uniform(0.1, 0.3) * period,
                            gen.uniform(0.15, 0.25) * period)  # fmt: skip
        a = gen.uniform(*depth)
        u = np.clip((t - t0) / rise, 0, 1)
        w = np.clip((t - t0 - rise - hold) / fall, 0, 1)
        shape = 0.5 * (1 - np.cos(math.pi * u)) - 0.5 * (1 - np.cos(math.pi * w))
        q += (a + 0.03) * shape
        presses.append((t0, t0 + rise + hold + fall))
    return q, presses


def synthetic_material_log(
    model: str,
    params: dict,
    *,
    duration: float = 5.0,
    T: float = 5e-4,
    n_press: int = 10,
    depth: tuple = (0.03, 0.06),
    surface_drift: float = 0.003,
    noise_std: float = LEVER_NOISE_STD,
    torque_offset: float = -0.02,
    rng: Any = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A log (t, q, tau) of a lever pressing a hysteretic material, and the true surfaces.

    Parameters
    ----------
    model : {"sls", "hcu"}
    params : dict
        The law's true parameters.
    duration : float
        Length [s].
    T : float
        Sample time [s].
    n_press : int
        Number of presses.
    depth : (float, float)
        Range of the presses' deepest penetration [rad].
    surface_drift : float
        Standard deviation of the surface angle from press to press [rad].
    noise_std : float
        Standard deviation of the coloured force noise [Nm].
    torque_offset : float
        Sensor reading without contact [Nm].
    rng : int or numpy.random.Generator, optional

    Returns
    -------
    t, q, tau : ndarray, shape (N,)
        Time [s], measured angle [rad], measured torque [Nm].
    q_c : ndarray, shape (n_press,)
        True surface angle of each press [rad].
    """
    from scipy.signal import butter, lfilter

    if model not in MATERIAL_MODELS:
        raise ValueError(f"model must be one of {', '.join(MATERIAL_MODELS)}")
    gen = np.random.default_rng(rng)
    t = np.arange(round(duration / T)) * T
    rel, presses = _press_profile(t, gen, n_press, depth)
    q_c = gen.normal(0.0, surface_drift, n_press)
    # each sample belongs to the press it is nearest to in time; its surface is that press's
    mids = np.array([0.5 * (a + b) for a, b in presses])
    sid = np.argmin(np.abs(t[:, None] - mids[None, :]), axis=1)
    q_true = rel + q_c[sid]
    rate = np.gradient(rel, T)  # the lever's own motion: q_true jumps with the surface
    force = material_force(model, params, q_true, rate, q_c, sid, T)
    b, a = butter(1, LEVER_FORCE_FILTER, fs=1.0 / T)
    noise = lfilter(b, a, gen.normal(0.0, 1.0, t.size + 2000))[2000:]
    noise *= noise_std / np.std(noise)
    tau = force + torque_offset + noise
    q = LEVER_ENCODER_STEP * np.round(q_true / LEVER_ENCODER_STEP)
    return t, q, tau, q_c
