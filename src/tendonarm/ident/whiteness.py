"""Whiteness tests for residuals and excitation signals.

Bartlett's cumulative-periodogram test (seed 6.2.4, Figure 6.8; Box & Jenkins,
*Time Series Analysis*, 8.2.4; Brockwell & Davis, *Time Series: Theory and
Methods*, 10.2), the Ljung-Box portmanteau test, and MATLAB-``resid``-style
auto- and cross-correlation of residuals with their confidence bounds.

Every test returns a frozen dataclass with ``.to_dict()`` (JSON-ready) and
``.plot(ax=None)`` (returns the matplotlib Figure; never calls ``plt.show()``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendonarm.errors import TendonarmError
from tendonarm.ident.result import _sum_of_products

__all__ = [
    "BartlettResult",
    "CorrelationResult",
    "LjungBoxResult",
    "ResidualAnalysis",
    "autocorrelation",
    "bartlett_test",
    "cross_correlation",
    "ljung_box",
    "plot_bartlett_comparison",
    "residual_analysis",
]

#: Shortest signal the tests accept [samples]; below this m < 3 Fourier frequencies.
MIN_SAMPLES = 8

# Share of the signal's energy that must lie at Fourier frequencies 1..m (not only at
# 0 and the Nyquist frequency) for the cumulative periodogram to mean anything.
_MIN_IN_BAND_ENERGY = 1e-12


def _as_signal(x: Any, name: str = "x") -> np.ndarray:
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


def _stats():
    """``scipy.stats``, imported on first use (0.2 s that ``import tendonarm.ident`` saves)."""
    from scipy import stats

    return stats


def _centered(a: np.ndarray, overwrite: bool = False) -> np.ndarray:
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


def _fig_ax(ax: Any):
    """Return (figure, axes): a new pyplot-free Figure when ``ax`` is None."""
    if ax is None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(6.4, 4.4), layout="constrained")
        ax = fig.add_subplot()
        return fig, ax
    return ax.figure, ax


def _tolist(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


# --------------------------------------------------------------------------- Bartlett


@dataclass(frozen=True, eq=False)
class BartlettResult:
    """Outcome of Bartlett's cumulative-periodogram whiteness test.

    Attributes
    ----------
    statistic : float
        Kolmogorov-Smirnov distance ``max_k |C_k - k/m|`` [-], in [0, 1].
    bound : float
        Acceptance bound ``K_alpha / sqrt(m)`` [-]; 1.358/sqrt(m) at alpha = 0.05.
    passed : bool
        ``statistic <= bound``: whiteness is not rejected at level ``alpha``.
    p_value : float
        Asymptotic p-value ``P(K > statistic sqrt(m))`` of the Kolmogorov distribution.
    frequencies : ndarray, shape (m,)
        Fourier frequencies ``k/N``, k = 1..m [cycles/sample].
    cumulative : ndarray, shape (m,)
        Normalized cumulative periodogram ``C_k`` [-]; ``C_m = 1``.
    expected : ndarray, shape (m,)
        The white-noise line ``k/m`` [-].
    n_frequencies : int
        m = floor((N - 1)/2).
    alpha : float
        Significance level of the test.
    n_samples : int
        Length N of the tested signal.
    """

    statistic: float
    bound: float
    passed: bool
    p_value: float
    frequencies: np.ndarray = field(repr=False)
    cumulative: np.ndarray = field(repr=False)
    expected: np.ndarray = field(repr=False)
    n_frequencies: int = 0
    alpha: float = 0.05
    n_samples: int = 0

    def to_dict(self) -> dict[str, Any]:
        """All fields as JSON-ready Python scalars and lists."""
        return {
            "test": "bartlett",
            "statistic": float(self.statistic),
            "bound": float(self.bound),
            "passed": bool(self.passed),
            "p_value": float(self.p_value),
            "alpha": float(self.alpha),
            "n_samples": int(self.n_samples),
            "n_frequencies": int(self.n_frequencies),
            "frequencies": _tolist(self.frequencies),
            "cumulative": _tolist(self.cumulative),
            "expected": _tolist(self.expected),
        }

    def plot(self, ax: Any = None, *, angular: bool = False, label: str | None = None):
        """Cumulative periodogram against frequency, with the white line and its band.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Axes to draw into; a new Figure is made when omitted.
        angular : bool
            Frequency axis in rad/sample (theta_k = 2 pi k/N, as in (6.14)) instead of
            cycles/sample.
        label : str, optional
            Legend entry of the cumulative periodogram.

        Returns
        -------
        matplotlib.figure.Figure
        """
        fig, ax = _fig_ax(ax)
        _draw_band(ax, self, angular)
        f = self.frequencies * (2 * np.pi if angular else 1.0)
        verdict = "passed" if self.passed else "failed"
        text = label or "cumulative periodogram"
        ax.step(
            f,
            self.cumulative,
            where="post",
            lw=1.2,
            label=f"{text} (D = {self.statistic:.3f}, {verdict})",
        )
        _finish_axes(ax, angular, f"Bartlett test, N = {self.n_samples}, m = {self.n_frequencies}")
        return fig


def _draw_band(ax: Any, r: BartlettResult, angular: bool, color: str = "0.35") -> None:
    f = r.frequencies * (2 * np.pi if angular else 1.0)
    level = 100 * (1 - r.alpha)
    ax.plot(f, r.expected, color=color, lw=1.0, ls="--", label="white noise k/m")
    ax.fill_between(
        f,
        r.expected - r.bound,
        r.expected + r.bound,
        color=color,
        alpha=0.15,
        lw=0,
        label=f"{level:g} % bounds ±{r.bound:.3f}",
    )


def _finish_axes(ax: Any, angular: bool, title: str) -> None:
    xlabel = "frequency θ [rad/sample]" if angular else "normalized frequency [cycles/sample]"
    ax.set_xlabel(xlabel)
    ax.set_ylabel("cumulative periodogram [-]")
    ax.set_xlim(0, np.pi if angular else 0.5)
    ax.set_ylim(-0.05, 1.05)
    ax.grid(True, alpha=0.3)
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize="small")


def bartlett_test(x: Any, alpha: float = 0.05, *, overwrite: bool = False) -> BartlettResult:
    """Bartlett's cumulative-periodogram (Kolmogorov-Smirnov) whiteness test.

    The periodogram (6.14) ``I_k = |sum_h x_h exp(-j theta_k h)|^2 / N`` at the
    Fourier frequencies ``theta_k = 2 pi k / N``, k = 1..m, m = floor((N-1)/2)
    (0 and the Nyquist frequency excluded), is accumulated and normalized,
    ``C_k = sum_{i<=k} I_i / sum_{i<=m} I_i``.  For white noise the ``C_k`` follow
    the line ``k/m`` with Kolmogorov-Smirnov fluctuations, so whiteness is rejected
    when ``D = max_k |C_k - k/m|`` exceeds ``K_alpha / sqrt(m)``, where ``K_alpha``
    is the (1 - alpha) quantile of the Kolmogorov distribution
    (``scipy.stats.kstwobign``): 1.358 at alpha = 0.05, the "1.36" of Box & Jenkins
    and of the design notes; 1.628 at alpha = 0.01.

    Parameters
    ----------
    x : array_like, shape (N,) or (N, 1)
        Signal (residual, innovation or excitation), N >= 8, finite, not constant.
        Its mean is removed (it only affects k = 0 anyway).
    alpha : float
        Significance level, 0 < alpha < 1.
    overwrite : bool
        ``x`` (a float array) may be overwritten: it is centred in place, not copied.

    Returns
    -------
    BartlettResult

    Raises
    ------
    TendonarmError
        For a constant signal ("no excitation: the signal is constant"), non-finite
        values, fewer than 8 samples, or a signal with no energy between 0 and the
        Nyquist frequency (e.g. a pure +-1 alternation).
    """
    if not 0.0 < alpha < 1.0:
        raise TendonarmError(f"alpha must lie in (0, 1), got {alpha}")
    return _bartlett(_centered(_as_signal(x), overwrite), alpha)


def _bartlett(a: np.ndarray, alpha: float) -> BartlettResult:
    """:func:`bartlett_test` of the centred signal ``a``."""
    N = a.size
    m = (N - 1) // 2
    energy = _sum_of_products(a, a)
    I = np.abs(np.fft.rfft(a)[1 : m + 1])  # (6.14), k = 1..m
    I **= 2  # in place from here on: a long signal is not held several times over
    I /= N
    total = I.sum()
    # Parseval: sum over all N bins equals sum a^2; bins 1..m are counted twice.
    if not 2.0 * total > _MIN_IN_BAND_ENERGY * energy:
        raise TendonarmError(
            "no excitation between 0 and the Nyquist frequency: the periodogram is zero at "
            "all Fourier frequencies 1..m (the signal only alternates sign)"
        )
    C = np.cumsum(I, out=I)
    C /= total
    C[-1] = 1.0  # exact by construction; remove rounding
    k = np.arange(1, m + 1)
    expected = k / m
    dev = C - expected
    D = float(np.max(np.abs(dev, out=dev)))
    del dev
    D = min(max(D, 0.0), 1.0)
    sqrt_m = np.sqrt(m)
    bound = float(_stats().kstwobign.ppf(1.0 - alpha) / sqrt_m)
    p_value = float(_stats().kstwobign.sf(D * sqrt_m))
    return BartlettResult(
        statistic=D,
        bound=bound,
        passed=bool(D <= bound),
        p_value=p_value,
        frequencies=k / N,
        cumulative=C,
        expected=expected,
        n_frequencies=int(m),
        alpha=float(alpha),
        n_samples=int(N),
    )


def plot_bartlett_comparison(results: dict[str, BartlettResult], ax: Any = None, *, angular=False):
    """Overlay several cumulative periodograms (e.g. C ``rand()`` against the LFG, Fig. 6.8).

    Parameters
    ----------
    results : dict of str to BartlettResult
        Legend label -> result.  The white line and the bound band are drawn once when
        all results share N and alpha, else once per result in its colour.
    ax : matplotlib Axes, optional
        Axes to draw into; a new Figure is made when omitted.
    angular : bool
        Frequency axis in rad/sample instead of cycles/sample.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not results:
        raise TendonarmError("plot_bartlett_comparison needs at least one BartlettResult")
    fig, ax = _fig_ax(ax)
    items = list(results.items())
    same = len({(r.n_samples, r.alpha) for _, r in items}) == 1
    if same:
        _draw_band(ax, items[0][1], angular)
    scale = 2 * np.pi if angular else 1.0
    for label, r in items:
        verdict = "passed" if r.passed else "failed"
        (line,) = ax.step(
            r.frequencies * scale,
            r.cumulative,
            where="post",
            lw=1.3,
            label=f"{label}: D = {r.statistic:.3f}, p = {r.p_value:.2g} ({verdict})",
        )
        if not same:
            f = r.frequencies * scale
            for sign in (-1, 1):
                ax.plot(f, r.expected + sign * r.bound, color=line.get_color(), lw=0.7, ls=":")
    if same:
        r0 = items[0][1]
        title = f"Bartlett whiteness test, N = {r0.n_samples}, m = {r0.n_frequencies}"
    else:
        ax.plot([0, 0.5 * scale], [0, 1], color="0.35", lw=1.0, ls="--", label="white noise")
        title = "Bartlett whiteness test"
    _finish_axes(ax, angular, title)
    return fig


# --------------------------------------------------------------------------- Ljung-Box


@dataclass(frozen=True, eq=False)
class LjungBoxResult:
    """Outcome of the Ljung-Box portmanteau test.

    Attributes
    ----------
    statistic : float
        ``Q = N (N + 2) sum_{k=1}^{h} r_k^2 / (N - k)`` [-].
    p_value : float
        ``P(chi2(h - dof) > Q)``.
    lags : int
        Number h of autocorrelation lags summed.
    passed : bool
        ``p_value > alpha``: whiteness is not rejected.
    dof : int
        Degrees of freedom removed for fitted model parameters.
    alpha : float
        Significance level.
    n_samples : int
        Length N of the signal.
    autocorrelation : ndarray, shape (h,)
        ``r_1 .. r_h`` used in Q [-].
    """

    statistic: float
    p_value: float
    lags: int
    passed: bool
    dof: int = 0
    alpha: float = 0.05
    n_samples: int = 0
    autocorrelation: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)

    def to_dict(self) -> dict[str, Any]:
        """All fields as JSON-ready Python scalars and lists."""
        return {
            "test": "ljung_box",
            "statistic": float(self.statistic),
            "p_value": float(self.p_value),
            "lags": int(self.lags),
            "passed": bool(self.passed),
            "dof": int(self.dof),
            "alpha": float(self.alpha),
            "n_samples": int(self.n_samples),
            "autocorrelation": _tolist(self.autocorrelation),
        }

    def plot(self, ax: Any = None):
        """Bar plot of the autocorrelations entering Q, with the 1 - alpha bound.

        Returns
        -------
        matplotlib.figure.Figure
        """
        fig, ax = _fig_ax(ax)
        k = np.arange(1, self.lags + 1)
        ax.bar(k, self.autocorrelation, width=0.6, label="r_k")
        b = _stats().norm.ppf(1 - self.alpha / 2) / np.sqrt(self.n_samples)
        ax.axhline(
            b, color="0.35", ls="--", lw=1, label=f"±{b:.3f} ({100 * (1 - self.alpha):g} %)"
        )
        ax.axhline(-b, color="0.35", ls="--", lw=1)
        ax.set_xlabel("lag k [samples]")
        ax.set_ylabel("autocorrelation r_k [-]")
        verdict = "passed" if self.passed else "failed"
        ax.set_title(f"Ljung-Box: Q = {self.statistic:.2f}, p = {self.p_value:.3g} ({verdict})")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
        return fig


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
            [_sum_of_products(a[k:], b[: N - k]) if k >= 0 else
             _sum_of_products(a[: N + k], b[-k:]) for k in lags]
        )  # fmt: skip
    nfft = 1 << int(np.ceil(np.log2(2 * N - 1)))
    A = np.fft.rfft(a, nfft)
    A *= np.conj(A if b is a else np.fft.rfft(b, nfft))
    c = np.fft.irfft(A, nfft)
    return c[np.asarray(lags) % nfft]  # c[tau] for tau >= 0; negative lags wrap to the end


def _acf(a: np.ndarray, max_lag: int) -> np.ndarray:
    """Biased autocorrelation r_0..r_max_lag of a centred signal (r_0 = 1)."""
    c = _lagged_products(a, a, range(max_lag + 1))
    return c / c[0]


def _check_lag(max_lag: Any, N: int, name: str = "max_lag") -> int:
    if isinstance(max_lag, bool) or not isinstance(max_lag, int | np.integer):
        raise TendonarmError(f"{name} must be an integer, got {max_lag!r}")
    max_lag = int(max_lag)
    if not 1 <= max_lag <= N - 1:
        raise TendonarmError(f"{name} must lie in 1..{N - 1} for {N} samples, got {max_lag}")
    return max_lag


def ljung_box(x: Any, lags: int = 20, alpha: float = 0.05, *, dof: int = 0) -> LjungBoxResult:
    """Ljung-Box portmanteau test of whiteness.

    ``Q = N (N + 2) sum_{k=1}^{h} r_k^2 / (N - k)``, with the biased sample
    autocorrelation ``r_k = sum_{t>k} x'_t x'_{t-k} / sum_t x'^2_t`` of the centred
    signal ``x'`` (the formula of statsmodels' ``acorr_ljungbox``); under
    whiteness Q is asymptotically chi-square with ``h - dof`` degrees of freedom.

    Parameters
    ----------
    x : array_like, shape (N,) or (N, 1)
        Signal, finite and not constant, N >= 8.
    lags : int
        Number h of lags, 1 <= h <= N - 1.
    alpha : float
        Significance level.
    dof : int
        Number of fitted model parameters to subtract from the degrees of freedom
        (``0 <= dof < lags``).

    Returns
    -------
    LjungBoxResult
    """
    if not 0.0 < alpha < 1.0:
        raise TendonarmError(f"alpha must lie in (0, 1), got {alpha}")
    return _ljung_box(_centered(_as_signal(x)), lags, alpha, dof)


def _ljung_box(a: np.ndarray, lags: int, alpha: float, dof: int) -> LjungBoxResult:
    """:func:`ljung_box` of the centred signal ``a``."""
    N = a.size
    h = _check_lag(lags, N, "lags")
    if not 0 <= dof < h:
        raise TendonarmError(f"dof must lie in 0..{h - 1} for {h} lags, got {dof}")
    r = _acf(a, h)[1:]
    k = np.arange(1, h + 1)
    Q = float(N * (N + 2) * np.sum(r**2 / (N - k)))
    p = float(_stats().chi2.sf(Q, h - dof))
    return LjungBoxResult(
        statistic=Q,
        p_value=p,
        lags=h,
        passed=bool(p > alpha),
        dof=int(dof),
        alpha=float(alpha),
        n_samples=int(N),
        autocorrelation=r,
    )


# --------------------------------------------------------------------------- correlations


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
            "lags": _tolist(self.lags),
            "values": _tolist(self.values),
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
        fig, ax = _fig_ax(ax)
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


def _z(alpha: float) -> float:
    if not 0.0 < alpha < 1.0:
        raise TendonarmError(f"alpha must lie in (0, 1), got {alpha}")
    return float(_stats().norm.ppf(1.0 - alpha / 2.0))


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
    z = _z(alpha)
    return _autocorrelation(_centered(_as_signal(x)), max_lag, alpha, z)


def _autocorrelation(a: np.ndarray, max_lag: int, alpha: float, z: float) -> CorrelationResult:
    """:func:`autocorrelation` of the centred signal ``a`` (z: the band's normal quantile)."""
    N = a.size
    M = _check_lag(max_lag, N)
    r = _acf(a, M)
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
    z = _z(alpha)
    return _cross_correlation(
        _centered(_as_signal(e, "e")), _centered(_as_signal(u, "u")), max_lag, alpha, z
    )


def _cross_correlation(
    a: np.ndarray, b: np.ndarray, max_lag: int, alpha: float, z: float
) -> CorrelationResult:
    """:func:`cross_correlation` of the centred signals ``a`` and ``b``."""
    N = a.size
    if b.size != N:
        raise TendonarmError(f"e and u must have the same length, got {N} and {b.size}")
    M = _check_lag(max_lag, N)
    values = _lagged_products(a, b, range(-M, M + 1)) / np.sqrt(
        _sum_of_products(a, a) * _sum_of_products(b, b)
    )
    ra, rb = _acf(a, M), _acf(b, M)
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


# --------------------------------------------------------------------------- resid bundle


@dataclass(frozen=True, eq=False)
class ResidualAnalysis:
    """MATLAB-``resid``-like residual analysis: whiteness and independence of the input.

    Attributes
    ----------
    autocorrelation : CorrelationResult
        Autocorrelation of the residuals, lags 0..max_lag.
    cross_correlation : tuple of CorrelationResult
        One per input channel, lags -max_lag..max_lag (empty without input).
    bartlett : BartlettResult
        Cumulative-periodogram test of the residuals (alpha = 0.05).
    ljung_box : LjungBoxResult
        Portmanteau test of the residuals over ``max_lag`` lags (alpha = 0.05).
    """

    autocorrelation: CorrelationResult
    cross_correlation: tuple[CorrelationResult, ...]
    bartlett: BartlettResult
    ljung_box: LjungBoxResult

    @property
    def white(self) -> bool:
        """Residual autocorrelation inside its band at every lag 1..max_lag."""
        return self.autocorrelation.passed

    @property
    def independent(self) -> bool:
        """Residual-input cross-correlation inside its band at every lag (True without u)."""
        return all(c.passed for c in self.cross_correlation)

    @property
    def passed(self) -> bool:
        """Both ``white`` and ``independent``."""
        return self.white and self.independent

    def to_dict(self) -> dict[str, Any]:
        """Nested JSON-ready dictionary of all four analyses and the verdicts."""
        return {
            "white": bool(self.white),
            "independent": bool(self.independent),
            "passed": bool(self.passed),
            "autocorrelation": self.autocorrelation.to_dict(),
            "cross_correlation": [c.to_dict() for c in self.cross_correlation],
            "bartlett": self.bartlett.to_dict(),
            "ljung_box": self.ljung_box.to_dict(),
        }

    def plot(self, ax: Any = None, *, fig: Any = None):
        """Stacked panels like MATLAB's ``resid``: autocorrelation, then cross-correlation(s).

        Parameters
        ----------
        ax : sequence of matplotlib Axes, optional
            One Axes per panel (1 + number of inputs).  A Figure passed here is
            treated as ``fig``.
        fig : matplotlib Figure, optional
            Figure to add the panels to; a new one is made when neither is given.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from matplotlib.figure import Figure

        if isinstance(ax, Figure):
            fig, ax = ax, None
        n_panels = 1 + len(self.cross_correlation)
        if ax is None:
            if fig is None:
                fig = Figure(figsize=(6.4, 2.6 * n_panels + 0.4), layout="constrained")
            axes = fig.subplots(n_panels, 1, squeeze=False)[:, 0]
        else:
            axes = np.atleast_1d(np.asarray(ax, dtype=object)).ravel()
            if axes.size != n_panels:
                raise TendonarmError(
                    f"ResidualAnalysis.plot needs {n_panels} axes, got {axes.size}"
                )
            fig = axes[0].figure
        self.autocorrelation.plot(axes[0])
        for i, (c, a) in enumerate(zip(self.cross_correlation, axes[1:], strict=True)):
            name = "u" if len(self.cross_correlation) == 1 else f"u_{i}"
            c.plot(a, title=f"Cross-correlation of e(t) with input {name}(t - τ)")
        return fig


def residual_analysis(
    e: Any,
    u: Any = None,
    max_lag: int = 25,
    alpha: float = 0.01,
    *,
    bartlett: Any = None,
    overwrite: bool = False,
) -> ResidualAnalysis:
    """Residual analysis of an identified model, as MATLAB's ``resid``.

    Parameters
    ----------
    e : array_like, shape (N,) or (N, 1)
        Residuals (prediction or simulation errors).
    u : array_like, shape (N,) or (N, n_u), optional
        Input(s), time-major; omit for a pure whiteness check.
    max_lag : int
        Largest lag of the correlations and the Ljung-Box sum.
    alpha : float
        Per-lag significance of the correlation bands (0.01: 99 %, MATLAB's default).
        Bartlett and Ljung-Box use 0.05.
    bartlett : BartlettResult, optional
        :func:`bartlett_test` of ``e``, when it has been run already (not run again).
    overwrite : bool
        ``e`` and ``u`` (float arrays) may be overwritten: they are centred in place,
        not copied (each is centred once for all the tests).

    Returns
    -------
    ResidualAnalysis
    """
    z = _z(alpha)
    a = _centered(_as_signal(e), overwrite)
    acf = _autocorrelation(a, max_lag, alpha, z)
    cross: list[CorrelationResult] = []
    if u is not None:
        U = np.asarray(u, dtype=float)
        if U.ndim == 1:
            U = U[:, None]
        if U.ndim != 2:
            raise TendonarmError(f"u must have shape (N,) or (N, n_u), got {U.shape}")
        for i in range(U.shape[1]):
            b = _centered(_as_signal(U[:, i], "u"), overwrite)
            cross.append(_cross_correlation(a, b, max_lag, alpha, z))
            del b
    return ResidualAnalysis(
        autocorrelation=acf,
        cross_correlation=tuple(cross),
        bartlett=_bartlett(a, 0.05) if bartlett is None else bartlett,
        ljung_box=_ljung_box(a, max_lag, 0.05, 0),
    )
