"""Sample auto- and cross-correlations of residuals, with their confidence bands.

:func:`autocorrelation`, :func:`cross_correlation` and the helpers the whiteness tests
share (:func:`as_signal`, :func:`centered`, :func:`acf`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tendonarm.errors import TendonarmError
from tendonarm.ident.numerics import sum_of_products

__all__ = [
    "MIN_SAMPLES",
    "CorrelationResult",
    "acf",
    "as_signal",
    "autocorrelation",
    "autocorrelation_of",
    "centered",
    "check_lag",
    "cross_correlation",
    "cross_correlation_of",
    "fig_ax",
    "normal_quantile",
    "scipy_stats",
    "tolist",
]

#: Shortest signal the tests accept [samples]; below this m < 3 Fourier frequencies.
MIN_SAMPLES = 8


def as_signal(x: Any, name: str = "x") -> np.ndarray:
    """Return ``x`` as a finite 1-D float array, or raise TendonarmError.

    Accepts shape (n,) or the time-major single channel (n, 1).
    """
    a = np.asarray(x, dtype=float)
    if a.ndim == 2 and a.shape[1] == 1:
        a = a[:, 0]
    if a.ndim != 1:
        raise TendonarmError(
            f"{name} must be one signal of shape (n,) or (n, 1), got shape {a.shape}"
        )
    if a.size < MIN_SAMPLES:
        raise TendonarmError(f"{name} needs at least {MIN_SAMPLES} samples, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise TendonarmError(f"{name} contains NaN or infinite values")
    if np.all(a == a[0]):
        raise TendonarmError(f"no excitation: the signal is constant ({name} = {a[0]:g})")
    return a


def scipy_stats():
    """``scipy.stats``, imported on first use (0.2 s that ``import tendonarm.ident`` saves)."""
    from scipy import stats

    return stats


def centered(a: np.ndarray, overwrite: bool = False) -> np.ndarray:
    """Scale to max |a| = 1, then remove the mean (scale first: no overflow near 1e308).

    ``overwrite``: in a itself (the same numbers, no copy).
    """
    s = max(a.max(), -a.min())  # max |a|, without an |a| array
    if overwrite:
        a /= s
        b = a
    else:
        b = a / s
    b -= np.mean(b)
    return b


def fig_ax(ax: Any):
    """Return (figure, axes): a new pyplot-free Figure when ``ax`` is None."""
    if ax is None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(6.4, 4.4), layout="constrained")
        ax = fig.add_subplot()
        return fig, ax
    return ax.figure, ax


def tolist(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


#: Up to this many lags the correlations are sums of lagged products, beyond it FFTs.
_DIRECT_LAGS = 128


def _lagged_products(a: np.ndarray, b: np.ndarray, lags: range) -> np.ndarray:
    """``c[tau] = sum_t a(t) b(t - tau)`` for the given lags (negative ones too).

    Few lags (the 25 of a residual analysis): one pass over the signals per lag,
    no array of the signals' length (an FFT needs several of twice it). Many lags:
    zero-padded FFTs.
    """
    N = a.size
    if len(lags) <= _DIRECT_LAGS:
        return np.array(
            [sum_of_products(a[k:], b[: N - k]) if k >= 0 else
             sum_of_products(a[: N + k], b[-k:]) for k in lags]
        )  # fmt: skip
    nfft = 1 << int(np.ceil(np.log2(2 * N - 1)))
    A = np.fft.rfft(a, nfft)
    A *= np.conj(A if b is a else np.fft.rfft(b, nfft))
    c = np.fft.irfft(A, nfft)
    return c[np.asarray(lags) % nfft]  # c[tau] for tau >= 0; negative lags wrap to the end


def acf(a: np.ndarray, max_lag: int) -> np.ndarray:
    """Biased autocorrelation r_0..r_max_lag of a centred signal (r_0 = 1)."""
    c = _lagged_products(a, a, range(max_lag + 1))
    return c / c[0]


def check_lag(max_lag: Any, N: int, name: str = "max_lag") -> int:
    if isinstance(max_lag, bool) or not isinstance(max_lag, int | np.integer):
        raise TendonarmError(f"{name} must be an integer, got {max_lag!r}")
    max_lag = int(max_lag)
    if not 1 <= max_lag <= N - 1:
        raise TendonarmError(f"{name} must lie in 1..{N - 1} for {N} samples, got {max_lag}")
    return max_lag


@dataclass(frozen=True, eq=False)
class CorrelationResult:
    """Normalized auto- or cross-correlation with its confidence bound.

    Attributes
    ----------
    lags : ndarray of int, shape (L,)
        Lags [samples]: 0..max_lag (auto) or -max_lag..max_lag (cross).
    values : ndarray, shape (L,)
        Normalized correlation [-]; 1 at lag 0 for the autocorrelation.
    bound : float
        Half-width of the ``1 - alpha`` confidence band under the null hypothesis [-].
    passed : bool
        Every tested lag (lag 0 excluded for the autocorrelation) lies inside the band.
    kind : str
        "auto" or "cross".
    alpha : float
        Significance level per lag (0.01 -> the 99 % band of MATLAB's ``resid``).
    n_samples : int
        Signal length N.
    n_outside : int
        Number of tested lags outside the band.
    """

    lags: np.ndarray
    values: np.ndarray
    bound: float
    passed: bool
    kind: str = "auto"
    alpha: float = 0.01
    n_samples: int = 0
    n_outside: int = 0

    def _tested(self) -> np.ndarray:
        return self.lags != 0 if self.kind == "auto" else np.ones(self.lags.shape, dtype=bool)

    def to_dict(self) -> dict[str, Any]:
        """All fields as JSON-ready Python scalars and lists."""
        return {
            "kind": self.kind,
            "lags": tolist(self.lags),
            "values": tolist(self.values),
            "bound": float(self.bound),
            "passed": bool(self.passed),
            "alpha": float(self.alpha),
            "n_samples": int(self.n_samples),
            "n_outside": int(self.n_outside),
        }

    def plot(self, ax: Any = None, *, title: str | None = None):
        """Stem plot of the correlation with the shaded confidence band.

        Returns
        -------
        matplotlib.figure.Figure
        """
        fig, ax = fig_ax(ax)
        level = 100 * (1 - self.alpha)
        lo, hi = self.lags[0] - 0.5, self.lags[-1] + 0.5
        ax.fill_between(
            [lo, hi],
            -self.bound,
            self.bound,
            color="tab:blue",
            alpha=0.15,
            lw=0,
            label=f"{level:g} % band ±{self.bound:.3f}",
        )
        out = self._tested() & (np.abs(self.values) > self.bound)
        ax.vlines(self.lags, 0, self.values, color="k", lw=1)
        ax.plot(self.lags[~out], self.values[~out], "o", color="k", ms=3, label="inside")
        if np.any(out):
            ax.plot(self.lags[out], self.values[out], "o", color="tab:red", ms=4, label="outside")
        ax.axhline(0, color="0.5", lw=0.6)
        ax.set_xlim(lo, hi)
        ax.set_xlabel("lag τ [samples]")
        if self.kind == "auto":
            ax.set_ylabel("autocorrelation R_e(τ) [-]")
            default = "Autocorrelation of residuals e"
        else:
            ax.set_ylabel("cross-correlation R_eu(τ) [-]")
            default = "Cross-correlation of e(t) with input u(t - τ)"
        ax.set_title(title or default)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small", loc="upper right")
        return fig


def normal_quantile(alpha: float) -> float:
    if not 0.0 < alpha < 1.0:
        raise TendonarmError(f"alpha must lie in (0, 1), got {alpha}")
    return float(scipy_stats().norm.ppf(1.0 - alpha / 2.0))


def autocorrelation(x: Any, max_lag: int = 25, alpha: float = 0.01) -> CorrelationResult:
    """Normalized sample autocorrelation with the white-noise confidence band.

    ``R(tau) = sum_{t>tau} x'_t x'_{t-tau} / sum_t x'^2_t`` (biased estimator of the
    centred signal, as MATLAB's ``resid``), tau = 0..max_lag.  Under whiteness each
    ``R(tau)``, tau >= 1, is approximately N(0, 1/N): the band is
    ``z_{1-alpha/2} / sqrt(N)``, 2.576/sqrt(N) at the default 99 %.

    Parameters
    ----------
    x : array_like, shape (N,) or (N, 1)
        Signal (residuals), finite, not constant, N >= 8.
    max_lag : int
        Largest lag, 1 <= max_lag <= N - 1.
    alpha : float
        Per-lag significance level.  ``passed`` asks all max_lag lags to be inside,
        so the family-wise false-alarm rate is about ``1 - (1 - alpha)^max_lag``
        (22 % for 25 lags at 99 %); use ``ljung_box`` for one overall test.

    Returns
    -------
    CorrelationResult
    """
    z = normal_quantile(alpha)
    return autocorrelation_of(centered(as_signal(x)), max_lag, alpha, z)


def autocorrelation_of(a: np.ndarray, max_lag: int, alpha: float, z: float) -> CorrelationResult:
    """:func:`autocorrelation` of the centred signal ``a`` (z: the band's normal quantile)."""
    N = a.size
    M = check_lag(max_lag, N)
    r = acf(a, M)
    bound = z / np.sqrt(N)
    n_out = int(np.sum(np.abs(r[1:]) > bound))
    return CorrelationResult(
        lags=np.arange(M + 1),
        values=r,
        bound=float(bound),
        passed=n_out == 0,
        kind="auto",
        alpha=float(alpha),
        n_samples=int(N),
        n_outside=n_out,
    )


def cross_correlation(e: Any, u: Any, max_lag: int = 25, alpha: float = 0.01) -> CorrelationResult:
    """Normalized cross-correlation of residuals with an input, lags -max_lag..max_lag.

    ``R_eu(tau) = sum_t e'(t) u'(t - tau) / sqrt(sum e'^2 sum u'^2)`` of the centred
    signals: a positive lag pairs the residual with *past* input (MATLAB ``resid``
    convention), so ``e(t) = u(t - 3)`` peaks at tau = +3.  For e white and
    independent of u, ``var R_eu(tau) ~ (1/N) sum_k R_e(k) R_u(k)`` (Bartlett's
    formula, Ljung, *System Identification*, 16.6), summed over
    ``|k| <= max_lag``; the band is ``z_{1-alpha/2}`` times its square root, which
    reduces to 2.576/sqrt(N) for a white input.

    Parameters
    ----------
    e : array_like, shape (N,) or (N, 1)
        Residuals.
    u : array_like, shape (N,) or (N, 1)
        Input, same length.
    max_lag : int
        Largest ``|lag|``, 1 <= max_lag <= N - 1.
    alpha : float
        Per-lag significance level (0.01: 99 %).

    Returns
    -------
    CorrelationResult
    """
    z = normal_quantile(alpha)
    return cross_correlation_of(
        centered(as_signal(e, "e")), centered(as_signal(u, "u")), max_lag, alpha, z
    )


def cross_correlation_of(
    a: np.ndarray, b: np.ndarray, max_lag: int, alpha: float, z: float
) -> CorrelationResult:
    """:func:`cross_correlation` of the centred signals ``a`` and ``b``."""
    N = a.size
    if b.size != N:
        raise TendonarmError(f"e and u must have the same length, got {N} and {b.size}")
    M = check_lag(max_lag, N)
    values = _lagged_products(a, b, range(-M, M + 1)) / np.sqrt(
        sum_of_products(a, a) * sum_of_products(b, b)
    )
    ra, rb = acf(a, M), acf(b, M)
    P1 = ra[0] * rb[0] + 2.0 * np.dot(ra[1:], rb[1:])
    bound = z * np.sqrt(max(P1, 0.0) / N)
    n_out = int(np.sum(np.abs(values) > bound))
    return CorrelationResult(
        lags=np.arange(-M, M + 1),
        values=values,
        bound=float(bound),
        passed=n_out == 0,
        kind="cross",
        alpha=float(alpha),
        n_samples=int(N),
        n_outside=n_out,
    )
