"""Detecting an abrupt change of the environment from the RLS prediction error.

Exponential forgetting alone tracks a step of the environment at the pace its
time constant sets: the estimate is within 5 % of the new value only after
about ``ln(|d theta| / (0.05 theta)) Tf`` (3.3 s for Ke 3.8 -> 9.2 with
Tf = 1 s). A detector that sees the step in the prediction error and then
resets the covariance lets the estimator start afresh on the new environment.

The test is a generalized likelihood ratio (GLR) test for an increase of the
variance of the a-priori prediction error. For a window of errors whose mean
square is ``rho`` times the noise variance the log-likelihood ratio of "the
variance rose" against "it did not" is ``n/2 (rho - 1 - ln rho)``, increasing
in ``rho`` for ``rho > 1``; so the test compares ``rho`` with a threshold.
Here the window is exponential, in scalars:

    v(t)   = eps(t)^2 / (1 + gamma^T P(t-1) gamma)    (eps of (6.4))
    m(t)   = m(t-1) + a_s (v(t) - m(t-1))             (short window, 20 ms)
    s2(t)  = s2(t-1) + a_l (min(v(t), 3 s2) - s2)     (noise variance, 5 s)
    rho(t) = m(t) / s2(t-1),  alarm when rho(t) > h

Why a window and not a sample-by-sample CUSUM: the error of the SVF
regression is strongly coloured (autocorrelation 0.73 at a lag of 100 samples
on the seeded logs of the tests), so single samples carry little evidence and a
CUSUM tuned for white errors raised an alarm every few seconds on steady
contact. Measured on 60 s of steady contact (30 dB, four seeds) the largest
``rho`` of a 20 ms window was 19-26; 40-60 ms after the step Ke 3.8 -> 9.2 it
passes 200. ``s2`` is clipped in its update so that a change cannot teach the
detector that large errors are normal. At the start and after each alarm the
test learns for ``learn`` seconds: the estimator converges in the first half,
``s2`` is the mean of ``v`` over the second (the new environment's own noise
level).

:func:`change_test_step` is the detector as one scalar step (numba-compilable, no
allocation), for the compiled RLS kernels of :mod:`tendonarm.ident.recursive`
and for a control loop's own estimator; :class:`ChangeDetector` holds its
settings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tendonarm._jit import jit_inline
from tendonarm.errors import TendonarmError

__all__ = ["ChangeDetector", "change_test_step", "change_test_step_py"]


@jit_inline
def change_test_step(m, s2, n, hold, e, r, h, a_s, a_l, learn):
    """One step of the change test on the a-priori error ``e``, ``r = gamma^T P(t-1) gamma``.

    State ``(m, s2, n, hold)`` (start from zeros) and settings ``(h, a_s, a_l,
    learn)`` are plain floats (module docstring); no allocation, so a compiled
    control loop can call it per sample.

    Returns ``(alarm, m, s2, n, hold)``. The caller resets (or inflates) its
    covariance on an alarm; the test then learns the new environment's noise
    level for ``learn`` samples before it can raise the next one.
    """
    v = e * e / (1.0 + r)
    m += a_s * (v - m)
    if s2 == 0.0 and n == 0.0 and hold == 0.0:  # first call
        hold = learn + 1.0
    if hold > 0.0:  # learning: the estimator converges, then the noise level
        hold -= 1.0
        if hold < 0.5 * learn:
            n += 1.0
            s2 += (v - s2) / n
        return False, m, s2, n, hold
    rho = m / s2 if s2 > 0.0 else 0.0
    s2 += a_l * (min(v, 3.0 * s2) - s2)
    if rho > h:
        return True, m, 0.0, 0.0, learn
    return False, m, s2, n, hold


change_test_step_py = getattr(change_test_step, "py_func", change_test_step)


@dataclass(frozen=True)
class ChangeDetector:
    """Settings of the change test (module docstring).

    Attributes
    ----------
    threshold : float
        ``h`` [-]: alarm when the short-window mean square error exceeds ``h`` times
        the noise variance.
    window : float
        Time constant of the short window [s].
    noise_time : float
        Time constant of the noise-variance estimate [s].
    learn : float
        At the start and after each alarm the test is off for this long [s]: in
        its first half the estimator converges, in its second half the noise
        variance is averaged.
    reset : float
        On an alarm the covariance becomes ``reset`` times its initial value P0.

    Notes
    -----
    The defaults are measured on seeded synthetic logs
    (tests/ident/test_ident_changes.py): no alarm on 60 s of steady contact at
    1 kHz with 30 dB of noise, and the step Ke 3.8 -> 9.2 detected within 0.1 s.
    """

    threshold: float = 200.0
    window: float = 0.02
    noise_time: float = 5.0
    learn: float = 1.0
    reset: float = 1.0

    def __post_init__(self):
        for name in ("threshold", "window", "noise_time", "learn", "reset"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise TendonarmError(f"ChangeDetector.{name} must be a positive number, got {v!r}")

    def settings(self, T: float) -> np.ndarray:
        """The step's settings for a given sample time.

        Parameters
        ----------
        T : float
            Sample time of the estimator [s].

        Returns
        -------
        ndarray, shape (4,)
            ``(h, a_s, a_l, learn)`` as :func:`change_test_step` takes them: the
            threshold [-], the short window's and the noise estimate's smoothing
            factors per sample [-] and the learning time in samples.
        """
        return np.array(
            [self.threshold, min(1.0, T / self.window), min(1.0, T / self.noise_time),
             math.ceil(self.learn / T)]
        )  # fmt: skip
