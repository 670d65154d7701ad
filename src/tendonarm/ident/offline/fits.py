"""Identifying Ke, De (and the contact angle q_c) from a log of q and tau (seed 5.3, 5.4).

Three estimators, each returning an
:class:`~tendonarm.ident.result.IdentificationResult`:

- :func:`fit_output_error`: output-error (simulation-error) fit, what the seed
  did with MATLAB's ``ident`` on the inverse model ``q/tau = 1/(De s + Ke)``;
- :func:`fit_least_squares`: least squares on state-variable-filtered signals,
  ``tau_f = Ke q_f + De (s q)_f (- Ke q_c)`` (:mod:`tendonarm.ident.regressors`);
- :func:`fit_recursive`: recursive least squares run over the log, on the SVF
  regression (``"svf-rls"``) or on the thesis's discrete inverted model with its
  erratum corrected (``"rls"``).

The environment model is ``tau = Ke (q - q_c) + De dq``. With ``offset=False``
the contact angle is taken as ``q_c = 0`` (q measured from the contact); a real
log's zero is arbitrary, so estimate it with ``offset=True``.

Sampling must be uniform. An irregular log raises
:class:`~tendonarm.errors.LogFormatError` naming the spread of its time steps,
unless ``resample=True``: the signals are then interpolated linearly onto a
uniform grid at the median step (noted in ``result.details["notes"]``).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import weakref
from typing import Any

import numpy as np

from tendonarm._jit import jit
from tendonarm.errors import LogFormatError, TendonarmError
from tendonarm.ident import regressors as rg
from tendonarm.ident.changes import ChangeDetector
from tendonarm.ident.recursive import RecursiveLeastSquares, RLSTrack, forgetting_factor
from tendonarm.ident.result import (
    IdentificationResult,
    IdentificationTrack,
    _sum_of_products,
    nrmse_fit,
)
from tendonarm.io.logs import MIN_SAMPLES, check_uniform, resample_uniform

__all__ = [
    "default_svf_cut",
    "fit_least_squares",
    "fit_output_error",
    "fit_recursive",
    "identify",
    "motion_bandwidth",
]

METHODS = ("oe", "ls", "svf-rls", "rls")

#: After a detected change the covariance is that of this much data [s] (fit_recursive).
RESET_WINDOW = 0.0005


# --------------------------------------------------------------------------- inputs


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
    return _svf_cut_for(motion_bandwidth(q, T), T)


def _svf_cut_for(f99: float, T: float) -> float:
    """:func:`default_svf_cut` from the motion's 99 % bandwidth ``f99`` [Hz]."""
    return 2.0 * math.pi * float(np.clip(2.0 * f99, 1.0, 0.25 / T))


def _smooth_derivative(q: np.ndarray, T: float, f99: float):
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


class _Context:
    """What every estimator needs from a prepared log."""

    _last: Any = None  # weak reference to the newest one (see _context)

    def __init__(self, t, q, tau, resample):
        self.t, self.q, self.tau, self.T, self.notes = _prepare(t, q, tau, resample)
        self.f99 = motion_bandwidth(self.q, self.T)
        self.dq_s, self.trim = _smooth_derivative(self.q, self.T, self.f99)
        n = self.q.size
        self.sl = slice(self.trim, n - self.trim)
        _Context._last = weakref.ref(self)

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
        return _sum_of_products(e, e) / max(e.size - n_par, 1)


def _context(t, q, tau, resample) -> _Context:
    """The prepared log of t, q, tau: the newest :class:`_Context` when it was made of
    these very arrays (still alive), else a new one.

    The contact pipeline prepares a log and then runs an estimator on the
    prepared arrays: the motion bandwidth (FFTs over the log) and the smoothed
    derivative (a log-length array) are not computed twice. Sound because a
    context's arrays are read-only (:func:`_frozen`): the same arrays, the same
    values. The reused context has no notes: the arrays are already on a uniform
    grid, and a fresh context of them would note nothing.
    """
    last = _Context._last() if _Context._last is not None else None
    if last is None or not (t is last.t and q is last.q and tau is last.tau):
        return _Context(t, q, tau, resample)
    if last.notes:
        last = copy.copy(last)
        last.notes = []
    return last


def _result(ctx: _Context, method, Ke, De, q_c, stds, details, track=None):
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


# --------------------------------------------------------------------------- least squares


def _gram(X: np.ndarray, Y: np.ndarray | None = None) -> np.ndarray:
    """``X^T Y`` (``X^T X`` without Y) for tall, thin X and Y, shapes (N, n) -> (n, n).

    Column by column through :func:`_sum_of_products`: a matrix product of
    ~10^4 rows would go to (threaded) BLAS (see there). The columns are read in
    place (einsum buffers a strided column in small pieces): no copy of X or Y.
    """
    n, m = X.shape[1], (X if Y is None else Y).shape[1]
    out = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            if Y is None and j < i:
                out[i, j] = out[j, i]
            else:
                out[i, j] = _sum_of_products(X[:, i], (X if Y is None else Y)[:, j])
    return out


def _adjoint_filter(X: np.ndarray, reg: rg.Regression) -> np.ndarray:
    """``H^T X`` for the SVF ``H`` that filtered y (rows outside start:stop are zero).

    Shape (n, X.shape[1]), in Fortran order (each column contiguous, for :func:`_gram`).
    """
    Phi, g0, g1 = reg.filter
    out = np.empty((reg.Gamma.shape[0], X.shape[1]), order="F")
    for j in range(X.shape[1]):
        rg._svf_adjoint_kernel(X[:, j], reg.start, Phi, g0, g1, out[:, j])
    return out


def _weighted_cov(
    G: np.ndarray, w: np.ndarray | None, sigma2: float, reg: rg.Regression | None
) -> np.ndarray:
    """Sandwich covariance of the (weighted) LS estimate for white noise of variance sigma2.

    ``cov = sigma2 S^-1 M S^-1`` with ``S = G^T W G`` and ``M = (H^T W G)^T (H^T W G)``
    where H is the SVF that coloured the noise in y (identity for unfiltered y);
    ``w`` None: all rows weigh 1.
    """
    WG = G if w is None else G * w[:, None]
    scale = np.sqrt(np.diag(_gram(G)))
    scale[scale == 0] = 1.0
    outer = np.outer(scale, scale)
    S = _gram(WG, G) / outer
    if reg is not None and reg.filter is not None:
        M = _gram(_adjoint_filter(WG, reg)) / outer
    else:
        M = _gram(WG) / outer
    try:
        Si = np.linalg.inv(S)
    except np.linalg.LinAlgError:
        return np.full((G.shape[1], G.shape[1]), np.nan)
    return sigma2 * (Si @ M @ Si) / np.outer(scale, scale)


def _stds_physical(alpha, cov, offset):
    """Standard deviations of (Ke, De, q_c) from the SVF parameters [Ke, De, -Ke q_c]."""
    Ke_std = math.sqrt(max(cov[0, 0], 0.0))
    De_std = math.sqrt(max(cov[1, 1], 0.0))
    if not offset:
        return Ke_std, De_std, None
    Ke, c = alpha[0], alpha[2]
    J = np.array([c / Ke**2, 0.0, -1.0 / Ke])  # q_c = -c / Ke
    return Ke_std, De_std, math.sqrt(max(float(J @ cov @ J), 0.0))


def _ls(ctx: _Context, offset: bool, svf_cut, derivative: str):
    wf = _svf_cut_for(ctx.f99, ctx.T) if svf_cut is None else float(svf_cut)
    reg = rg.svf_regression(ctx.q, ctx.tau, ctx.T, wf, offset, derivative=derivative)
    G, y = reg.valid()
    if G.shape[0] < G.shape[1] + 2:
        raise LogFormatError(
            f"too few samples after the SVF settles ({G.shape[0]}); use a longer log or a "
            "larger --svf-cut"
        )
    scale = np.sqrt(np.diag(_gram(G)))
    scale[scale == 0] = 1.0
    # min |G a - y| from the R factor of [G / scale, y], accumulated over row blocks
    # (no (N, n) copy): R = [[R_11, r], [0, rho]] gives R_11 (scale a) = r. lstsq on R_11
    # with the rank cut-off lstsq would use on G (same singular values).
    k = G.shape[1]
    R = rg._r_factor(G, scale, y)
    rcond = np.finfo(float).eps * max(G.shape)
    sol, *_ = np.linalg.lstsq(R[:k, :k], R[:k, k], rcond=rcond)
    alpha = sol / scale
    return reg, alpha


def fit_least_squares(
    t: Any,
    q: Any,
    tau: Any,
    offset: bool = False,
    svf_cut: float | None = None,
    *,
    derivative: str = "central",
    resample: bool = False,
) -> IdentificationResult:
    """Least squares on state-variable-filtered signals: ``tau_f = Ke q_f + De (s q)_f``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time [s], uniformly sampled.
    q : array_like, shape (N,)
        Joint angle [rad].
    tau : array_like, shape (N,)
        External torque [Nm].
    offset : bool
        Estimate the contact angle q_c (regressor 1).
    svf_cut : float, optional
        SVF bandwidth ``wf`` [rad/s]; default :func:`default_svf_cut`.
    derivative : {"central", "svf"}
        How ``(s q)_f`` is formed (:func:`~tendonarm.ident.regressors.svf_regression`).
    resample : bool
        Accept an irregular log by interpolating it onto a uniform grid.

    Returns
    -------
    IdentificationResult
        Standard deviations from the sandwich covariance
        ``sigma^2 S^-1 (H^T G)^T (H^T G) S^-1`` (``S = G^T G``), which accounts for
        the SVF ``H`` colouring the white sensor noise in ``tau_f``; ``sigma^2``
        is the variance of the torque residual.
    """
    ctx = _context(t, q, tau, resample)
    reg, alpha = _ls(ctx, offset, svf_cut, derivative)
    reg = dataclasses.replace(reg, y=np.empty(0))  # free y_f (a log's length): not needed now
    Ke, De, q_c = rg.svf_to_physical(alpha, offset)
    Ke, De = float(Ke), float(De)
    q_c = None if q_c is None else float(q_c)
    G, _ = reg.valid()
    n_par = G.shape[1]
    cov = _weighted_cov(G, None, ctx.sigma2(Ke, De, q_c, n_par), reg)
    details = {
        "svf_cut": reg.svf_cut,
        "derivative": derivative,
        "condition_number": rg.regression_condition(G),
        "rows": int(G.shape[0]),
    }
    return _result(ctx, "ls", Ke, De, q_c, _stds_physical(alpha, cov, offset), details)


# --------------------------------------------------------------------------- output error


def _hermite_coefficients(Ke: float, De: float, T: float):
    """One step of ``De x' + Ke x = tau(t)`` with tau a cubic Hermite interpolant.

    ``x(k+1) = a x(k) + c0 tau(k) + c1 tau(k+1) + c2 m(k) + c3 m(k+1)``, m the slopes
    [Nm/s]. Exact for such an input. With ``mu = Ke T / De`` the integrals
    ``I_j = int_0^1 exp(-mu (1 - u)) u^j du`` come from a series for mu < 1 and
    from the stable upward recurrence ``J_j = 1 - j J_(j-1) / mu`` (``J_j = mu I_j``)
    otherwise, so both a slow (De/Ke = 20 s) and a stiff (1e-4 s << T) environment
    are accurate; De = 0 is the static limit ``x = tau/Ke``.
    """
    if De <= 0.0:
        g = np.full(4, 1.0 / Ke)
        a = 0.0
    else:
        mu = Ke * T / De
        a = math.exp(-mu)
        if mu < 1.0:
            I = np.zeros(4)
            for j in range(4):
                term = math.factorial(j) / math.factorial(j + 1)
                s = 0.0
                for n in range(40):
                    s += term
                    term *= -mu / (j + n + 2)
                I[j] = s
            g = T * I / De
        else:
            J = np.zeros(4)
            J[0] = -math.expm1(-mu)
            for j in range(1, 4):
                J[j] = 1.0 - j * J[j - 1] / mu
            g = J / Ke
    # Hermite basis on u = s/T: h00 = 1-3u^2+2u^3, h10 = u-2u^2+u^3, h01 = 3u^2-2u^3,
    # h11 = -u^2+u^3 (the slope terms carry a factor T).
    c0 = g[0] - 3.0 * g[2] + 2.0 * g[3]
    c1 = 3.0 * g[2] - 2.0 * g[3]
    c2 = T * (g[1] - 2.0 * g[2] + g[3])
    c3 = T * (-g[2] + g[3])
    return a, c0, c1, c2, c3


@jit
def _oe_simulate(tau, m, a, c0, c1, c2, c3, x0, out):
    """Simulate the inverse model over the samples (x = q - q_c)."""
    out[0] = x0
    x = x0
    for k in range(tau.shape[0] - 1):
        x = a * x + c0 * tau[k] + c1 * tau[k + 1] + c2 * m[k] + c3 * m[k + 1]
        out[k + 1] = x


def fit_output_error(
    t: Any,
    q: Any,
    tau: Any,
    offset: bool = False,
    *,
    domain: str = "auto",
    svf_cut: float | None = None,
    resample: bool = False,
) -> IdentificationResult:
    """Output-error fit of the environment, started from the least-squares estimate.

    ``domain="angle"`` is the thesis's method (MATLAB ``ident`` on the inverse
    model): the angle is simulated from the measured torque through
    ``q = q_c + 1/(De s + Ke) tau`` and ``sum (q - q_sim)^2`` is minimized with
    :func:`scipy.optimize.least_squares` over (Ke, De[, q_c]). The simulation
    is the exact solution for a torque interpolated by cubic Hermite polynomials
    between samples (slopes from a central difference of order 16), not the
    usual piecewise-constant or piecewise-linear hold: for a stiff environment
    (Ke = 1000, De = 0.1: time constant 1e-4 s, ten times faster than T = 1 ms)
    ``q ~ tau/Ke - De/Ke^2 dtau`` depends on the torque's slope at the sample
    itself, which a linear hold replaces by a backward difference (biasing Ke by
    ``De w^2 T / (2 Ke)``, 2 % at 100 Hz). The simulation starts from the
    measured first angle.

    ``domain="torque"``: the torque is simulated from the measured angle,
    ``tau_sim = Ke (q - q_c) + De dq``, and the error ``tau - tau_sim`` minimized
    after both went through the state-variable filter of
    :func:`fit_least_squares` (the derivative of a quantized angle must be
    filtered). The model is linear in (Ke, De, Ke q_c), so this converges to the
    least-squares estimate; its standard deviations are the same sandwich
    covariance.

    ``domain="auto"`` (default) uses the angle domain when the environment's time
    constant ``De/Ke`` (from the least-squares start) lies between one sample and
    a fifth of the log: then the inverse model has dynamics that the sampling
    resolves and the log covers. Otherwise the torque domain is used:

    - ``De/Ke < T`` (stiff, e.g. 1000 and 0.1): the inverse model is practically
      static and the noisy torque is its input, an errors-in-variables problem;
    - ``De/Ke > duration/5`` (e.g. Ke = 1, De = 20: 20 s in a 15 s log): the
      inverse model is an integrator over the log, the simulated angle integrates
      the torque noise into a random walk, and Ke only shows in a leak the log
      hardly sees (measured: errors up to 1.4 % in the angle domain, 0.3 % in the
      torque domain, over 8 seeds).

    Parameters
    ----------
    t, q, tau : array_like, shape (N,)
        Time [s] (uniform), angle [rad], torque [Nm].
    offset : bool
        Estimate the contact angle q_c.
    domain : {"auto", "angle", "torque"}
    svf_cut : float, optional
        SVF bandwidth of the least-squares start [rad/s].
    resample : bool
        Accept an irregular log by interpolating it onto a uniform grid.

    Returns
    -------
    IdentificationResult
        Standard deviations ``sigma^2 (J^T J)^-1`` from the Jacobian J of the
        residuals at the optimum (``sigma^2`` their variance). In the angle domain
        the simulation error is strongly correlated (it integrates the torque
        noise), so these are optimistic.
    """
    if domain not in ("auto", "angle", "torque"):
        raise TendonarmError(f"domain must be 'auto', 'angle' or 'torque', got {domain!r}")
    ctx = _context(t, q, tau, resample)
    reg, alpha = _ls(ctx, offset, svf_cut, "central")
    domain, start, theta0, lower, x_scale = _oe_start(ctx, alpha, offset, domain)
    residual, q_s = _oe_residual(ctx, reg, offset, domain)
    sol = _oe_minimize(residual, theta0, lower, x_scale)
    Ke, De, q_c, stds = _oe_estimate(ctx, reg, sol, offset, domain)
    details: dict[str, Any] = {
        "domain": domain,
        "start": start,
        "svf_cut": reg.svf_cut,
        "nfev": int(sol.nfev),
        "optimizer_status": int(sol.status),
        "time_constant": De / Ke if Ke > 0 else math.nan,
    }
    if domain == "angle":
        details["fit_percent_angle"] = nrmse_fit(q_s, q_s - sol.fun)  # q_sim = q - r
    return _result(ctx, "oe", Ke, De, q_c, stds, details)


def _oe_start(ctx: _Context, alpha: np.ndarray, offset: bool, domain: str):
    """The domain ``"auto"`` resolves to, and the optimizer's start from the LS estimate.

    Returns ``(domain, start, theta0, lower, x_scale)``: ``start`` the (Ke, De,
    q_c) reported in ``details["start"]``, the rest for :func:`_oe_minimize`.
    """
    Ke0, De0, qc0 = rg.svf_to_physical(alpha, offset)
    Ke0 = float(Ke0)
    De0 = float(De0)
    tau_c = De0 / Ke0 if Ke0 > 0 else -1.0
    duration = ctx.t[-1] - ctx.t[0]
    if domain == "auto":
        domain = "angle" if ctx.T <= tau_c <= duration / 5.0 else "torque"
    # a physically admissible start strictly inside the bounds
    Ke0 = abs(Ke0) if Ke0 != 0 else 1.0
    De_floor = 1e-3 * Ke0 * ctx.T
    De0 = max(De0, De_floor)
    theta0 = [Ke0, De0] + ([float(qc0)] if offset else [])
    lower = [1e-9 * Ke0, 0.0] + ([-np.inf] if offset else [])
    x_scale = np.array(
        [Ke0, max(De0, Ke0 * ctx.T)] + ([max(np.std(ctx.q), 1e-6)] if offset else [])
    )
    start = {"Ke": Ke0, "De": De0, "q_c": None if not offset else float(qc0)}
    return domain, start, theta0, lower, x_scale


def _oe_residual(ctx: _Context, reg: rg.Regression, offset: bool, domain: str):
    """The residual of (Ke, De[, q_c]) in ``domain``, and the compared angle (angle domain).

    Angle domain: measured minus simulated angle on the compared range, shape
    (n,) [rad]. Torque domain: the SVF-filtered torque minus its model, on the
    SVF's valid rows [Nm]; the angle returned is then None.
    """
    sl = ctx.sl
    if domain == "angle":
        m = rg.central_derivative(ctx.tau, ctx.T)
        tau_s = np.ascontiguousarray(ctx.tau[sl])
        m_s = np.ascontiguousarray(m[sl])
        q_s = ctx.q[sl]
        buf = np.empty(q_s.size)

        def residual(th):
            qc = th[2] if offset else 0.0
            a, c0, c1, c2, c3 = _hermite_coefficients(th[0], th[1], ctx.T)
            _oe_simulate(tau_s, m_s, a, c0, c1, c2, c3, q_s[0] - qc, buf)
            return q_s - qc - buf

        return residual, q_s
    G, y_f = reg.valid()

    def residual(th):
        r = y_f - th[0] * G[:, 0] - th[1] * G[:, 1]
        if offset:
            r += th[0] * th[2] * G[:, 2]  # alpha_2 = -Ke q_c
        return r

    return residual, None


def _oe_minimize(residual, theta0: list, lower: list, x_scale: np.ndarray):
    """:func:`scipy.optimize.least_squares` (trf, 3-point Jacobian) from theta0, bounded below."""
    import scipy.optimize  # here, not at the top: 0.25 s of every import

    return scipy.optimize.least_squares(
        residual,
        np.array(theta0),
        jac="3-point",
        bounds=(np.array(lower), np.full(len(theta0), np.inf)),
        x_scale=x_scale,
        method="trf",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=200,
    )


def _oe_estimate(ctx: _Context, reg: rg.Regression, sol, offset: bool, domain: str):
    """(Ke, De, q_c) at the optimum and their standard deviations (Ke, De, q_c or None)."""
    th = sol.x
    r = sol.fun
    n_par = th.size
    sigma2 = _sum_of_products(r, r) / max(r.size - n_par, 1)
    Ke, De = float(th[0]), float(th[1])
    q_c = float(th[2]) if offset else None
    if domain == "angle":
        J = sol.jac
        try:
            cov = sigma2 * np.linalg.inv(_gram(J))
            stds = [math.sqrt(max(v, 0.0)) for v in np.diag(cov)]
        except np.linalg.LinAlgError:
            stds = [math.nan] * n_par
    else:  # white sensor noise coloured by the SVF: the sandwich covariance
        G, _ = reg.valid()
        alpha_hat = rg.physical_to_svf(Ke, De, q_c)
        cov = _weighted_cov(G, None, ctx.sigma2(Ke, De, q_c, n_par), reg)
        stds = [v if v is not None else math.nan for v in _stds_physical(alpha_hat, cov, offset)]
    return Ke, De, q_c, (stds[0], stds[1], stds[2] if offset else None)


# --------------------------------------------------------------------------- recursive


def _update_weights(updated: np.ndarray, beta: float) -> np.ndarray:
    """Weight of each row in the final estimate: beta^(updates after it), 0 if skipped."""
    u = updated.astype(float)
    after = np.cumsum(u[::-1])[::-1] - u  # updates strictly after each row
    with np.errstate(under="ignore"):
        return np.where(updated, beta**after, 0.0)


def fit_recursive(
    t: Any,
    q: Any,
    tau: Any,
    method: str = "svf-rls",
    Tf: float | None = None,
    *,
    offset: bool = False,
    windup: str = "bounded",
    P0: Any = None,
    alpha0: Any = None,
    svf_cut: float | None = None,
    derivative: str = "central",
    P_max: float | None = None,
    resample: bool = False,
    detect_changes: bool | ChangeDetector = False,
) -> IdentificationResult:
    """Recursive least squares over the log; the result is the estimate at its end.

    Parameters
    ----------
    t, q, tau : array_like, shape (N,)
        Time [s] (uniform), angle [rad], torque [Nm].
    method : {"svf-rls", "rls"}
        ``"svf-rls"``: the continuous-time SVF regression (alpha = Ke, De directly).
        ``"rls"``: the thesis's discrete inverted model, erratum corrected,
        ``q(t) = a0 q(t-1) + b0 tau(t-1)``; Ke and De follow from
        :func:`~tendonarm.ident.regressors.discrete_to_physical` and are badly
        conditioned at 1 kHz (``details["sensitivity"]``).
    Tf : float, optional
        Forgetting time constant [s] (``beta = exp(-T/Tf)``); None: no forgetting.
    offset : bool
        Estimate the contact angle q_c.
    windup : {"bounded", "conditional", "directional", "none"}
        Anti-wind-up scheme of :class:`~tendonarm.ident.recursive.RecursiveLeastSquares`.
        The default ``"bounded"`` keeps exponential forgetting (so a change of the
        environment within the log is tracked at the pace Tf sets) and caps
        ``trace(P)``; the thesis's ``"conditional"`` updating skips about half of the
        steps for two parameters in steady state (``gamma^T P gamma`` averages
        ``n (1 - beta)``, its threshold is ``2 (1 - beta)``) and, since skipped steps
        forget nothing, tracks 2-3 times slower; ``"directional"`` forgets only
        along the regressor, about n times slower than exponential forgetting.
    P0 : float or array_like, optional
        Initial covariance; default ``diag(1e6 / mean(gamma_i^2))``, a negligible prior.
    alpha0 : array_like, optional
        Initial regression parameters (default zeros).
    svf_cut : float, optional
        SVF bandwidth [rad/s] (svf-rls).
    derivative : {"central", "svf"}
        Derivative of the SVF regression (svf-rls).
    P_max : float, optional
        Trace bound for ``windup="bounded"``; default 100 times the trace of the
        steady-state covariance ``(1 - beta) (mean gamma gamma^T)^-1``.
    resample : bool
        Accept an irregular log by interpolating it onto a uniform grid.
    detect_changes : bool or ChangeDetector
        Detect abrupt changes of the environment (:mod:`tendonarm.ident.changes`,
        default settings for True) and reset P on each; the detection times [s]
        are in ``details["changes"]``. The final estimate's standard deviations
        then cover the rows since the last change.

    Returns
    -------
    IdentificationResult
        With ``track`` (time, Ke, De, diag P per row); standard deviations from
        the exponentially weighted LS sandwich covariance that the final RLS
        estimate equals (skipped rows weigh zero).
    """
    if method not in ("svf-rls", "rls"):
        raise TendonarmError(f"recursive method must be 'svf-rls' or 'rls', got {method!r}")
    ctx = _context(t, q, tau, resample)
    reg, G, y, times = _recursive_regression(ctx, method, offset, svf_cut, derivative)
    beta = 1.0 if Tf is None else forgetting_factor(Tf, ctx.T)
    rls, detector = _make_rls(ctx, G, beta, windup, P0, alpha0, P_max, detect_changes)
    if detector is not None and method == "svf-rls":
        G, y, times, track = _run_restarting(rls, ctx, reg, G, y, times)
    else:
        track = rls.run(G, y, times=times)
    alpha = track.alpha_final
    w = _update_weights(track.updated, beta)
    if track.changes.size:  # the final estimate knows nothing before the last reset
        w[: int(track.changes[-1])] = 0.0
    details: dict[str, Any] = {
        "beta": beta,
        "Tf": Tf,
        "windup": windup,
        "skipped_updates": int(track.skipped),
        "max_trace_P": float(track.max_trace),
        "condition_number": rg.regression_condition(G),
        "parameters": dict(zip(reg.names, (float(a) for a in alpha), strict=True)),
    }
    if detector is not None:
        details["changes"] = [float(times[k]) for k in track.changes]
    Ke, De, q_c, stds = _recursive_final_estimate(
        ctx, method, reg, G, y, alpha, w, offset, derivative, details
    )
    res_track = _identification_track(reg, track, times)
    return _result(ctx, method, Ke, De, q_c, stds, details, track=res_track)


def _recursive_regression(ctx: _Context, method: str, offset: bool, svf_cut, derivative: str):
    """The regression of ``method`` over the log: (reg, G, y, times), enough rows checked.

    G has shape (n_rows, n_par), y shape (n_rows,), times [s] those of the rows.
    """
    if method == "svf-rls":
        wf = default_svf_cut(ctx.q, ctx.T) if svf_cut is None else float(svf_cut)
        reg = rg.svf_regression(ctx.q, ctx.tau, ctx.T, wf, offset, derivative=derivative)
        times = ctx.t[reg.start : reg.stop]
    else:
        reg = rg.discrete_regression(ctx.q, ctx.tau, ctx.T, offset)
        times = ctx.t[1:]
    G, y = reg.valid()
    if G.shape[0] < 2 * G.shape[1]:
        raise LogFormatError(f"too few regression rows ({G.shape[0]}) for the recursive fit")
    return reg, G, y, times


def _make_rls(ctx: _Context, G, beta, windup, P0, alpha0, P_max, detect_changes):
    """The RecursiveLeastSquares that :func:`fit_recursive` runs, and its change detector.

    Fills in the defaults that depend on the log (P0, P_max, the covariance
    reset after a change) and checks ``detect_changes``.
    """
    if P0 is None:
        ms = np.mean(G**2, axis=0)
        ms[ms == 0] = 1.0
        P0 = np.diag(1e6 / ms)
    if windup == "bounded" and P_max is None and beta < 1.0:
        # 100 times the trace of the covariance that forgetting settles at with the
        # log's mean information, P_ss = (1 - beta) (mean gamma gamma^T)^-1.
        info = _gram(G) / G.shape[0]
        try:
            P_max = 100.0 * (1.0 - beta) * float(np.trace(np.linalg.inv(info)))
        except np.linalg.LinAlgError:
            P_max = None
    detector = None
    if detect_changes is True:
        detector = ChangeDetector()
    elif isinstance(detect_changes, ChangeDetector):
        detector = detect_changes
    elif detect_changes is not False:
        raise TendonarmError(
            f"detect_changes must be a bool or a ChangeDetector, got {detect_changes!r}"
        )
    P_reset = None
    if detector is not None:
        # the old estimate is kept as a prior that weighs as RESET_WINDOW / reset seconds
        # of the log's mean information: a slow motion excites one direction of
        # (Ke, De) at a time, and the others must not start from nothing
        try:
            P_reset = detector.reset * np.linalg.inv(_gram(G) / G.shape[0]) * ctx.T / RESET_WINDOW
        except np.linalg.LinAlgError:
            P_reset = None
    rls = RecursiveLeastSquares(
        G.shape[1], beta=beta, P0=P0, alpha0=alpha0, windup=windup, P_max=P_max,
        T=ctx.T, detector=detector, P_reset=P_reset,
    )  # fmt: skip
    return rls, detector


def _recursive_final_estimate(ctx, method, reg, G, y, alpha, w, offset, derivative, details):
    """(Ke, De, q_c) from the final regression parameters, and their standard deviations.

    ``w`` is each row's weight in the final estimate (:func:`_update_weights`).
    Adds the method's entries to ``details`` (in place).
    """
    if method == "svf-rls":
        Ke, De, q_c = rg.svf_to_physical(alpha, offset)
        Ke, De = float(Ke), float(De)
        q_c = None if q_c is None else float(q_c)
        sigma2 = ctx.sigma2(Ke, De, q_c, G.shape[1])
        cov = _weighted_cov(G, w, sigma2, reg)
        stds = _stds_physical(alpha, cov, offset)
        details["svf_cut"] = reg.svf_cut
        details["derivative"] = derivative
        return Ke, De, q_c, stds
    Ke, De, q_c = rg.discrete_to_physical(alpha[0], alpha[1], ctx.T, alpha[2] if offset else None)
    Ke, De = float(Ke), float(De)
    q_c = None if q_c is None else float(q_c)
    e = y - G @ alpha
    sigma2 = _sum_of_products(e, e) / max(e.size - G.shape[1], 1)
    cov = _weighted_cov(G, w, sigma2, None)
    stds = _discrete_stds(alpha, cov, ctx.T, offset)
    if math.isfinite(Ke) and math.isfinite(De) and De > 0:
        details["sensitivity"] = rg.discrete_sensitivity(Ke, De, ctx.T).to_dict()
    else:
        details.setdefault("notes", []).append(
            "the discrete parameters have no physical (Ke, De): need 0 < a0 < 1, b0 > 0"
        )
    return Ke, De, q_c, stds


def _identification_track(reg: rg.Regression, track: RLSTrack, times: np.ndarray):
    """The result's IdentificationTrack: (Ke, De[, q_c]) per row from the RLS track."""
    Ke_t, De_t, qc_t = reg.to_physical(track.alpha)
    return IdentificationTrack(
        time=times.copy(),
        Ke=np.asarray(Ke_t, dtype=float),
        De=np.asarray(De_t, dtype=float),
        P_diag=track.P_diag,
        q_c=None if qc_t is None else np.asarray(qc_t, dtype=float),
        updated=track.updated,
        parameter_names=reg.names,
    )


def _svf_rows_from(ctx: _Context, reg: rg.Regression, k: int):
    """SVF regression rows of the samples from k on, the filters started afresh at k.

    Each filter starts in its steady state at the mean of its signal over the
    first 50 ms from k (that mean also replaces sample k). The same linear
    operation on every signal keeps a relation ``tau = Ke q + De dq + c`` that
    holds from k on exact for the filtered signals from the first row: no
    settling time, no memory of the samples before k (the environment before a
    change), and not one sample's noise (the noisy derivative of a quantized
    angle) held in the filters for their whole memory.
    """
    Phi, g0, g1 = reg.filter
    n = ctx.q.size
    p = reg.delay
    w = max(1, min(n - k, math.ceil(0.05 / ctx.T)))

    def start_filter(u):
        x = np.array(u[k:], dtype=np.float64)
        x[0] = x[:w].mean()
        out = np.empty((x.size, 2))
        rg._svf_kernel(x, Phi, g0, g1, True, out)
        return out

    Qf = start_filter(ctx.q)
    cols = [Qf[:, 0]]
    if reg.derivative == "central":
        cols.append(start_filter(rg.central_derivative(ctx.q, ctx.T))[:, 0])  # valid at k
    else:
        cols.append(Qf[:, 1])
    if reg.offset:
        cols.append(np.ones(n - k))
    Tf = start_filter(ctx.tau)
    stop = max(n - k - p, 0)
    return np.column_stack(cols)[:stop], Tf[:stop, 0].copy(), ctx.t[k : k + stop]


def _run_restarting(rls, ctx, reg, G, y, times):
    """RLS with change detection that restarts the SVF after each detected change.

    Without the restart the filtered regressors keep the old environment for a
    few filter time constants (0.8 s at the lowest SVF bandwidth, 2 pi rad/s),
    and a covariance reset on those rows gives wild estimates. Returns the rows
    actually used, their times and the joined track.
    """
    parts = []
    first = reg.start
    while True:
        tr = rls.run(G, y, times=times, stop_at_change=True)
        m = tr.P_trace.shape[0]
        parts.append((G[:m], y[:m], times[:m], tr))
        if m == G.shape[0] or not tr.changes.size:
            break
        k = first + m  # the next sample after the alarm
        if k >= ctx.q.size - reg.delay - 2:
            break
        G, y, times = _svf_rows_from(ctx, reg, k)
        first = k
        if G.shape[0] == 0:
            break
    offsets = np.cumsum([0] + [p[0].shape[0] for p in parts[:-1]])
    last = parts[-1][3]
    track = RLSTrack(
        alpha=np.concatenate([p[3].alpha for p in parts]),
        P_diag=np.concatenate([p[3].P_diag for p in parts]),
        P_trace=np.concatenate([p[3].P_trace for p in parts]),
        eps=np.concatenate([p[3].eps for p in parts]),
        updated=np.concatenate([p[3].updated for p in parts]),
        skipped=sum(p[3].skipped for p in parts),
        max_trace=max(p[3].max_trace for p in parts),
        alpha_final=last.alpha_final,
        P_final=last.P_final,
        n_updates=sum(p[3].n_updates for p in parts),
        changes=np.concatenate([o + p[3].changes for o, p in zip(offsets, parts, strict=True)]),
    )
    G = np.concatenate([p[0] for p in parts])
    y = np.concatenate([p[1] for p in parts])
    times = np.concatenate([p[2] for p in parts])
    return G, y, times, track


def _discrete_stds(alpha, cov, T, offset):
    """Delta method from (a0, b0[, c]) to (Ke, De[, q_c])."""
    a0, b0 = float(alpha[0]), float(alpha[1])
    if not (0.0 < a0 < 1.0 and b0 > 0.0):
        return math.nan, math.nan, (math.nan if offset else None)
    la = math.log(a0)
    om = 1.0 - a0
    n = alpha.size
    JK = np.zeros(n)
    JD = np.zeros(n)
    JK[0], JK[1] = -1.0 / b0, -om / b0**2
    JD[0] = (T / b0) * (1.0 / la + om / (a0 * la * la))
    JD[1] = om * T / (b0 * b0 * la)
    out = [math.sqrt(max(float(J @ cov @ J), 0.0)) for J in (JK, JD)]
    qc_std = None
    if offset:
        c = float(alpha[2])
        JQ = np.zeros(n)
        JQ[0], JQ[2] = c / om**2, 1.0 / om
        qc_std = math.sqrt(max(float(JQ @ cov @ JQ), 0.0))
    return out[0], out[1], qc_std


# --------------------------------------------------------------------------- dispatch


def identify(t: Any, q: Any, tau: Any, method: str = "ls", **options: Any) -> IdentificationResult:
    """Run one of the estimators by name ("oe", "ls", "svf-rls", "rls").

    Parameters
    ----------
    t, q, tau : array_like, shape (n,)
        Time [s], joint angle [rad] and external torque [Nm].
    method : str
        ``"oe"`` (:func:`fit_output_error`), ``"ls"`` (:func:`fit_least_squares`),
        ``"svf-rls"`` or ``"rls"`` (:func:`fit_recursive`).
    **options
        Passed on (``offset``, ``svf_cut``, ``resample``, and for the recursive
        methods ``Tf``, ``windup``, ...).

    Returns
    -------
    IdentificationResult
    """
    if method == "oe":
        return fit_output_error(t, q, tau, **options)
    if method == "ls":
        return fit_least_squares(t, q, tau, **options)
    if method in ("svf-rls", "rls"):
        return fit_recursive(t, q, tau, method=method, **options)
    raise TendonarmError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
