"""A log made ready for the Kelvin-Voigt estimators: :class:`LogContext`.

Uniform sampling checked (or interpolated, ``resample=True``), the motion's bandwidth
(:func:`motion_bandwidth`), the default SVF bandwidth (:func:`default_svf_cut`), the
zero-phase derivative every result is judged with (:func:`smooth_derivative`) and the
:class:`~tendonarm.ident.diagnostics.result.IdentificationResult` built from them
(:func:`make_result`).
"""

from __future__ import annotations

import copy
import math
import weakref
from typing import Any

import numpy as np

from tendonarm.errors import LogFormatError, TendonarmError
from tendonarm.ident.diagnostics.result import IdentificationResult
from tendonarm.ident.numerics import nrmse_fit, sum_of_products
from tendonarm.ident.signals import regressors as rg
from tendonarm.io.logs import MIN_SAMPLES, check_uniform, resample_uniform

__all__ = [
    "LogContext",
    "default_svf_cut",
    "log_context",
    "make_result",
    "motion_bandwidth",
    "smooth_derivative",
    "svf_cut_for",
]


def _unchangeable(a: np.ndarray) -> bool:
    """True when nobody can write ``a``'s data: it and every array it views are read-only."""
    while isinstance(a, np.ndarray):
        if a.flags.writeable:
            return False
        a = a.base
    return a is None or isinstance(a, bytes)


def _frozen(a: np.ndarray) -> np.ndarray:
    """``a`` itself when nobody can change it (:func:`~tendonarm.io.logs.read_log`'s arrays),
    else a read-only copy.

    A result keeps views of the log (its ``t``, ``y`` and angle, read again by the
    residual tests it computes on first access): they must not change behind its
    back, and a 10^6-sample log must not be held twice.
    """
    if _unchangeable(a):
        return a
    a = a.copy()
    a.flags.writeable = False
    return a


def _prepare(t: Any, q: Any, tau: Any, resample: bool):
    """Validated read-only float arrays on a uniform grid: (t, q, tau, T, notes)."""
    arrays = []
    for name, x in (("t", t), ("q", q), ("tau", tau)):
        try:
            a = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            raise TendonarmError(f"{name} must be an array of numbers") from None
        if a.ndim != 1:
            raise TendonarmError(f"{name} must be one-dimensional, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            i = int(np.argmax(~np.isfinite(a)))
            raise LogFormatError(f"{name} is not finite at sample {i} ({a[i]})")
        arrays.append(_frozen(a))
    t, q, tau = arrays
    if not (t.size == q.size == tau.size):
        raise TendonarmError(f"t, q and tau differ in length ({t.size}, {q.size}, {tau.size})")
    if t.size < MIN_SAMPLES:
        raise LogFormatError(f"only {t.size} samples; at least {MIN_SAMPLES} are needed")
    notes = []
    try:
        T = check_uniform(t)
    except LogFormatError:
        if not resample:
            raise
        dt_med = float(np.median(np.diff(t)))
        t, q, tau = (_frozen(a) for a in resample_uniform(t, q, tau))
        T = float((t[-1] - t[0]) / (t.size - 1))
        notes.append(
            f"irregular samples interpolated linearly onto a uniform grid at the median "
            f"step {dt_med * 1e3:.4g} ms ({t.size} samples)"
        )
    for name, x in (("q", q), ("tau", tau)):
        if float(np.ptp(x)) == 0.0:
            raise LogFormatError(
                f"{name} is constant: no excitation, Ke and De cannot be identified"
            )
    return t, q, tau, T, notes


def motion_bandwidth(q: Any, T: float, fraction: float = 0.99) -> float:
    """Frequency below which ``fraction`` of the angle's power lies [Hz].

    Hann-windowed periodogram of ``q - mean(q)``; used to choose the SVF
    bandwidth and the smoothing of the derivative.

    Parameters
    ----------
    q : array_like, shape (N,)
    T : float
        Sample time [s].
    fraction : float
        Share of the (non-DC) power, 0 < fraction < 1.

    Returns
    -------
    float
    """
    x = np.asarray(q, dtype=float)
    n = x.size
    x = x - x.mean()
    x *= np.hanning(n)
    P = np.abs(np.fft.rfft(x))
    del x  # (in place and freed early: at most two arrays of the log's length at once)
    P **= 2
    c = np.cumsum(P[1:])
    del P
    if not c[-1] > 0:
        raise LogFormatError("q is constant: no excitation, Ke and De cannot be identified")
    k = int(np.searchsorted(c, fraction * c[-1]))
    return float((1 + min(k, c.size - 1)) * (1.0 / (n * T)))  # np.fft.rfftfreq(n, T)[...]


def default_svf_cut(q: Any, T: float) -> float:
    """Default SVF bandwidth ``wf`` [rad/s]: twice the motion's 99 % bandwidth.

    Clipped to [2 pi 1 Hz, 2 pi 0.25/T]: the filter must pass the motion (a
    narrower one discards information), and a wider one lets the encoder's
    quantization noise into ``(s q)_f`` (an errors-in-variables bias of De).
    """
    return svf_cut_for(motion_bandwidth(q, T), T)


def svf_cut_for(f99: float, T: float) -> float:
    """:func:`default_svf_cut` from the motion's 99 % bandwidth ``f99`` [Hz]."""
    return 2.0 * math.pi * float(np.clip(2.0 * f99, 1.0, 0.25 / T))


def smooth_derivative(q: np.ndarray, T: float, f99: float):
    """Zero-phase derivative for the residual, and the number of edge samples to trim."""
    p = rg.DERIVATIVE_ORDER // 2
    dq = rg.central_derivative(q, T)
    f_lp = 4.0 * f99
    trim = p
    if f_lp < 0.25 / T:  # low-pass (zero phase) only when it is far below Nyquist
        import scipy.signal  # here, not at the top: it costs 0.35 s of every import

        sos = scipy.signal.butter(4, f_lp, fs=1.0 / T, output="sos")
        dq = scipy.signal.sosfiltfilt(sos, dq)
        trim = max(p, math.ceil(1.0 / (f_lp * T)))
    trim = min(trim, q.size // 4)
    return dq, trim


class LogContext:
    """What every estimator needs from a prepared log."""

    _last: Any = None  # weak reference to the newest one (see log_context)

    def __init__(self, t, q, tau, resample):
        self.t, self.q, self.tau, self.T, self.notes = _prepare(t, q, tau, resample)
        self.f99 = motion_bandwidth(self.q, self.T)
        self.dq_s, self.trim = smooth_derivative(self.q, self.T, self.f99)
        self.rate_f99 = self.f99  # dq_s's smoothing parameter (a caller may choose another)
        n = self.q.size
        self.sl = slice(self.trim, n - self.trim)
        LogContext._last = weakref.ref(self)

    def predict(self, Ke, De, q_c):
        """Predicted torque on the compared range."""
        qc = 0.0 if q_c is None else q_c
        out = self.q[self.sl] - qc  # Ke (q - q_c) + De dq_s, in place
        out *= Ke
        out += De * self.dq_s[self.sl]
        return out

    def sigma2(self, Ke, De, q_c, n_par):
        """Noise variance of the torque from the residual [Nm^2]."""
        e = self.predict(Ke, De, q_c)
        np.subtract(self.tau[self.sl], e, out=e)
        return sum_of_products(e, e) / max(e.size - n_par, 1)


def log_context(t, q, tau, resample) -> LogContext:
    """The prepared log of t, q, tau: the newest :class:`LogContext` when it was made of
    these very arrays (still alive), else a new one.

    The contact pipeline prepares a log and then runs an estimator on the
    prepared arrays: the motion bandwidth (FFTs over the log) and the smoothed
    derivative (a log-length array) are not computed twice. Sound because a
    context's arrays are read-only (:func:`_frozen`): the same arrays, the same
    values. The reused context has no notes: the arrays are already on a uniform
    grid, and a fresh context of them would note nothing.
    """
    last = LogContext._last() if LogContext._last is not None else None
    if last is None or not (t is last.t and q is last.q and tau is last.tau):
        return LogContext(t, q, tau, resample)
    if last.notes:
        last = copy.copy(last)
        last.notes = []
    return last


def make_result(ctx: LogContext, method, Ke, De, q_c, stds, details, track=None):
    Ke_std, De_std, qc_std = stds
    ok = all(math.isfinite(v) for v in (Ke, De)) and (q_c is None or math.isfinite(q_c))
    y = ctx.tau[ctx.sl]
    # the residual tests (whiteness, residuals) and the prediction yhat are computed by
    # the result when first read (a log-length array each)
    yhat = ctx.predict(Ke, De, q_c) if ok else np.full(y.size, np.nan)
    fit_percent = nrmse_fit(y, yhat)
    del yhat
    details = dict(details)
    if ctx.notes:
        details["notes"] = list(ctx.notes) + list(details.get("notes", []))
    details.setdefault("T", ctx.T)
    details.setdefault("motion_bandwidth_hz", ctx.f99)
    return IdentificationResult(
        method=method,
        Ke=float(Ke),
        De=float(De),
        q_c=None if q_c is None else float(q_c),
        Ke_std=float(Ke_std),
        De_std=float(De_std),
        q_c_std=None if q_c is None else float(qc_std),
        fit_percent=fit_percent,
        n_samples=int(ctx.q.size),
        t=ctx.t[ctx.sl],  # views: the log's arrays are read-only (_frozen)
        y=y,
        track=track,
        details=details,
        _angle=ctx.q[ctx.sl],
        _rate=ctx.dq_s[ctx.sl],
    )
