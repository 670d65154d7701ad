"""The residual a correct law leaves behind its sensors: a verdict's reference floor.

A contact law is fitted to the measured torque against regressors made from the
measured angle: the penetration ``q - q_c`` and the rate ``dq``, the angle's zero-phase
smoothed derivative (:func:`~tendonarm.ident.offline.context.smooth_derivative`).
Even the true law then leaves a residual: the torque sensor's noise, and the law's
sensitivity to each regressor times that regressor's error. The angle's error is
its quantization (``quantum^2 / 12``); the rate's error is the quantization's
staircase through the derivative and the smoothing filter, which is far from white:
while the joint moves at a speed ``v`` the reading steps every ``quantum / |v|``
seconds, a sawtooth whose harmonics fall inside the filter's band when ``|v|`` is
below about ``quantum`` times the band. Its variance at each speed is computed
here (:func:`rate_quantization_variance`) by passing a quantized ramp of that speed
through the very filter of the fit, and read at every contact sample's speed. The
speed comes from the angle smoothed at a quarter of the fit's band, where the
staircase no longer dominates it.

On the simulated arm1x2 contact of 5 s (Kelvin-Voigt, encoder step 1.57e-4 rad, the
rate smoothed at 32 Hz) the rate's quantization error against the true rate through
the same filter is 2.55 mrad/s RMS over the contact; this model predicts 2.51 from the
true speed and 2.52 from the measured one, where white quantization noise predicts
1.2. The smoothing's own bias of the true rate (1.37 mrad/s there, mostly at the
impact) is estimated as what the rate at twice the band adds, less the quantization's
share of that difference: 1.45 mrad/s from the log.

:func:`sensor_floor` propagates both errors through a fitted law
(``floor^2 = sigma_tau^2 + mean((d tau / d dq)^2 (var_dq + bias_dq^2) + (d tau / d q)^2
quantum^2 / 12)``)
and :func:`tendonarm.ident.diagnostics.verdict.judge` does not call a low fit poor when
the residual is within :data:`FLOOR_MARGIN` of it and the fit at least
:data:`FLOOR_MIN_FIT` %.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "FLOOR_MARGIN",
    "FLOOR_MIN_FIT",
    "SensorFloor",
    "rate_quantization_variance",
    "sensor_floor",
]

#: A low fit is what the sensors explain when the residual RMS is at most this many times
#: the floor (the smoothing's bias is estimated, not known, and a fitted
#: law's residual scatters by a few per cent about it).
FLOOR_MARGIN = 1.25

#: A low fit is excused by the floor only from this fit [%] up: below it the torque the law
#: explains is not well above what the sensors leave (a contact force within the noise).
FLOOR_MIN_FIT = 50.0

#: Speeds of the table, in encoder steps per sample (log-spaced).
_SPEEDS = np.geomspace(1e-3, 10.0, 41)

#: Samples of each ramp of the table, and the edge samples left out.
_RAMP, _EDGE = 4096, 512


@dataclass(frozen=True)
class SensorFloor:
    """The residual RMS a correct law leaves behind the sensors, and its parts.

    Attributes
    ----------
    rms : float
        The floor [Nm]: the RMS a correct law's residual reaches at best.
    torque_noise : float
        The torque sensor's noise [Nm] (sd of the free-motion torque).
    rate_error : float
        RMS over the contact samples of the rate's quantization error [rad/s].
    smoothing_error : float
        RMS over the contact samples of the smoothing's bias of the rate [rad/s],
        estimated from the rate at twice the band.
    angle_error : float
        The angle's quantization error [rad], ``quantum / sqrt(12)``.
    rate_band : float
        Cut-off of the rate's zero-phase smoothing [Hz].
    """

    rms: float
    torque_noise: float
    rate_error: float
    smoothing_error: float
    angle_error: float
    rate_band: float

    def ratio(self, rms: float) -> float:
        """A residual RMS [Nm] as a multiple of the floor."""
        return rms / self.rms if self.rms > 0 else math.inf

    def explains(self, rms: float, fit_percent: float = 100.0) -> bool:
        """Whether a residual RMS [Nm] is within :data:`FLOOR_MARGIN` of the floor, for a
        fit [%] of at least :data:`FLOOR_MIN_FIT`."""
        return (math.isfinite(rms) and self.ratio(rms) <= FLOOR_MARGIN
                and fit_percent >= FLOOR_MIN_FIT)  # fmt: skip

    def text(self, rms: float, units: Any = None) -> str:
        """One sentence for a note: the residual against the floor and its parts."""
        torque = "Nm" if units is None else units.torque
        angle = "rad" if units is None else units.angle
        return (
            f"the residual {rms:.3g} {torque} RMS is {self.ratio(rms):.2f}x what the sensors "
            f"explain ({self.rms:.3g} {torque}: the torque noise {self.torque_noise:.3g} "
            f"{torque}; the rate's error from the angle's quantization {self.rate_error:.3g} "
            f"{angle}/s and from its smoothing at {self.rate_band:.3g} Hz "
            f"{self.smoothing_error:.3g} {angle}/s, and the angle's {self.angle_error:.3g} "
            f"{angle}, through the fitted law)"
        )


@functools.lru_cache(maxsize=16)
def _table(quantum: float, T: float, f99: float) -> tuple[np.ndarray, np.ndarray]:
    """At each of :data:`_SPEEDS`, the variance [(rad/s)^2] of the rate's quantization
    error at ``f99``, and of its difference to the rate's at ``2 f99``."""
    from tendonarm.ident.offline.context import smooth_derivative

    t = np.arange(_RAMP)
    out = np.zeros((2, _SPEEDS.size))
    for i, v in enumerate(_SPEEDS):
        for phase in (0.13, 0.61):  # two grid phases: a ramp sweeps the rest
            x = quantum * (v * t + phase)
            e = np.round(x / quantum) * quantum - x
            d, _ = smooth_derivative(e, T, f99)
            wide, _ = smooth_derivative(e, T, 2.0 * f99)
            out[0, i] += 0.5 * float(np.mean(d[_EDGE:-_EDGE] ** 2))
            out[1, i] += 0.5 * float(np.mean((d - wide)[_EDGE:-_EDGE] ** 2))
    return out[0], out[1]


def rate_quantization_variance(
    speed: Any, quantum: float, T: float, f99: float, *, wide: bool = False
) -> np.ndarray:
    """Variance of the rate's quantization error at each speed [(rad/s)^2].

    The rate is :func:`~tendonarm.ident.offline.context.smooth_derivative` of the
    quantized angle (a central difference, then a zero-phase low-pass at ``4 f99``).
    For a joint moving at a constant speed the error is that filter's output for the
    staircase's sawtooth; tabulated at 41 speeds from 1e-3 to 10 steps per sample
    (two grid phases each), interpolated in log speed; below the table it falls in
    proportion to the speed (the sawtooth's steps come ever more rarely).

    Parameters
    ----------
    speed : array_like, shape (M,)
        The joint's speed at each sample [rad/s] (sign ignored).
    quantum : float
        The angle's quantization step [rad], > 0.
    T : float
        Sample time [s].
    f99 : float
        The rate's smoothing parameter [Hz] (the low-pass cut-off is ``4 f99``).
    wide : bool
        The variance of the difference between that rate's error and the error of
        the rate smoothed at ``2 f99`` instead.

    Returns
    -------
    ndarray, shape (M,)
    """
    table = _table(float(quantum), float(T), float(f99))[1 if wide else 0]
    s = np.abs(np.asarray(speed, dtype=float)) * T / quantum  # steps per sample
    low = s < _SPEEDS[0]
    out = np.interp(np.log(np.clip(s, _SPEEDS[0], _SPEEDS[-1])), np.log(_SPEEDS), table)
    out[low] *= s[low] / _SPEEDS[0]
    return out


def _sensitivities(fit, data) -> tuple[np.ndarray, np.ndarray]:
    """``d tau / d q`` and ``d tau / d dq`` of a fitted Kelvin-Voigt or Hunt-Crossley law
    at each contact sample (the law's own q_c per segment; zero out of contact)."""
    p = fit.params
    q_c = np.asarray(fit.q_c_segments, dtype=float)[data.sid]
    d = np.maximum(np.asarray(data.q, float) - q_c, 0.0)
    inside = d > 0
    if fit.model == "kv":
        return np.where(inside, p["Ke"], 0.0), np.where(inside, p["De"], 0.0)
    n, k, lam = p["n"], p["k"], p["lambda"]
    dn1 = np.zeros_like(d)
    dn1[inside] = d[inside] ** (n - 1.0)
    return n * dn1 * (k + lam * np.asarray(data.dq, float)), lam * dn1 * d


def sensor_floor(
    fit: Any,
    data: Any,
    speed: Any,
    wide_rate: Any,
    *,
    quantum: float,
    T: float,
    f99: float,
    noise_std: float,
) -> SensorFloor | None:
    """The residual RMS a correct law leaves behind these sensors (module docstring).

    Parameters
    ----------
    fit : ContactModelFit
        A Kelvin-Voigt or Hunt-Crossley fit of ``data`` (other laws: None is returned).
    data : ContactData
        Its contact samples (``dq`` the rate smoothed with ``f99``).
    speed : array_like, shape (M,)
        The joint's speed at the contact samples [rad/s], smoothed more than ``data.dq``
        (the log's angle through ``smooth_derivative`` at ``f99 / 4``, then indexed).
    wide_rate : array_like, shape (M,)
        The rate smoothed at ``2 f99`` at the contact samples [rad/s]: its difference to
        ``data.dq``, less the quantization's share of it, is the smoothing's bias.
    quantum : float
        The angle's quantization step [rad]; NaN or <= 0: None is returned.
    T : float
        Sample time [s].
    f99 : float
        The rate's smoothing parameter [Hz] (cut-off ``4 f99``).
    noise_std : float
        The torque sensor's noise [Nm]; not finite: None is returned.

    Returns
    -------
    SensorFloor or None
    """
    if getattr(fit, "model", None) not in ("kv", "hc") or data.y.size == 0:
        return None
    if not (math.isfinite(quantum) and quantum > 0 and math.isfinite(noise_std)):
        return None
    var_rate = rate_quantization_variance(speed, quantum, T, f99)
    # the smoothing's bias of the true rate: what the rate at twice the band adds, less
    # the quantization's share of that difference
    diff = (np.asarray(data.dq, float) - np.asarray(wide_rate, float)) ** 2
    bias = diff - rate_quantization_variance(speed, quantum, T, f99, wide=True)
    s_q, s_r = _sensitivities(fit, data)
    var_q = quantum**2 / 12.0
    law = float(np.mean(s_r**2 * var_rate + s_q**2 * var_q))
    law_bias = max(float(np.mean(s_r**2 * bias)), 0.0)
    return SensorFloor(
        rms=math.sqrt(noise_std**2 + law + law_bias),
        torque_noise=float(noise_std),
        rate_error=math.sqrt(float(np.mean(var_rate))),
        smoothing_error=math.sqrt(max(float(np.mean(bias)), 0.0)),
        angle_error=math.sqrt(var_q),
        rate_band=4.0 * f99,
    )
