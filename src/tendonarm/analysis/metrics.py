"""Scalar metrics of simulated runs: RMS errors, steady states, relative errors."""

from __future__ import annotations

import numpy as np

from tendonarm.errors import TendonarmError

__all__ = ["relative_error", "rms", "rms_error", "steady_state", "window_mask"]


def rms(x) -> float:
    """Root mean square of every entry of ``x``.

    Parameters
    ----------
    x : array_like
        Any shape; not empty.

    Returns
    -------
    float
        ``sqrt(mean(x**2))`` [unit of x].

    See Also
    --------
    tendonarm.analysis.rms_error : Of a difference.
    """
    a = np.asarray(x, dtype=np.float64)
    if a.size == 0:
        raise TendonarmError("rms of an empty signal")
    return float(np.sqrt(np.mean(a * a)))


def rms_error(actual, reference) -> float:
    """``rms(actual - reference)`` over every sample and channel.

    Parameters
    ----------
    actual, reference : array_like
        Of the same shape, e.g. (n_steps, n_channels).

    Returns
    -------
    float
        The RMS of the difference [unit of the signals].

    See Also
    --------
    tendonarm.analysis.rms : Of one signal.
    tendonarm.analysis.window_mask : Select the samples first.
    """
    a = np.asarray(actual, dtype=np.float64)
    b = np.asarray(reference, dtype=np.float64)
    if a.shape != b.shape:
        raise TendonarmError(f"rms_error: shapes differ, {a.shape} vs {b.shape}")
    return rms(a - b)


def window_mask(t, t0: float, t1: float | None = None) -> np.ndarray:
    """Boolean mask of the samples in a time window.

    Parameters
    ----------
    t : array_like, shape (n_steps,)
        Time [s].
    t0 : float
        Start of the window, included [s].
    t1 : float, optional
        End of the window, excluded [s]; None: to the end.

    Returns
    -------
    ndarray of bool, shape (n_steps,)
        True where ``t0 <= t < t1``.

    See Also
    --------
    tendonarm.analysis.steady_state : The mean over a window.
    tendonarm.analysis.rms_error : An error over a window.
    """
    t = np.asarray(t, dtype=np.float64)
    mask = t >= t0
    if t1 is not None:
        mask &= t < t1
    return mask


def steady_state(t, x, t0: float) -> np.ndarray:
    """The settled value of a signal: its mean from ``t0`` on.

    Parameters
    ----------
    t : array_like, shape (n_steps,)
        Time [s].
    x : array_like, shape (n_steps,) or (n_steps, n)
        The signal, time-major.
    t0 : float
        Time from which the signal is taken as settled [s].

    Returns
    -------
    ndarray, shape () or (n,)
        Mean of ``x`` over ``t >= t0`` [unit of x].

    See Also
    --------
    tendonarm.analysis.window_mask : The samples it averages.
    """
    mask = window_mask(t, t0)
    if not mask.any():
        raise TendonarmError(f"steady_state: no samples after t0 = {t0}")
    return np.mean(np.asarray(x, dtype=np.float64)[mask], axis=0)


def relative_error(value: float, truth: float) -> float:
    """Relative error of an estimate.

    Parameters
    ----------
    value : float
        The estimate.
    truth : float
        The true value; not zero.

    Returns
    -------
    float
        ``|value - truth| / |truth|`` [-].

    See Also
    --------
    tendonarm.analysis.rms_error : An error between signals.
    """
    if truth == 0:
        raise TendonarmError("relative_error: the truth is zero")
    return abs(float(value) - float(truth)) / abs(float(truth))
