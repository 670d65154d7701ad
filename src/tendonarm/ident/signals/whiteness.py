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
from tendonarm.ident.numerics import sum_of_products
from tendonarm.ident.signals.correlation import (
    acf,
    as_signal,
    centered,
    check_lag,
    fig_ax,
    scipy_stats,
    tolist,
)

__all__ = [
    "BartlettResult",
    "LjungBoxResult",
    "bartlett_of",
    "bartlett_test",
    "ljung_box",
    "ljung_box_of",
    "plot_bartlett_comparison",
]


# Share of the signal's energy that must lie at Fourier frequencies 1..m (not only at
# 0 and the Nyquist frequency) for the cumulative periodogram to mean anything.
_MIN_IN_BAND_ENERGY = 1e-12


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
            "frequencies": tolist(self.frequencies),
            "cumulative": tolist(self.cumulative),
            "expected": tolist(self.expected),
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
        fig, ax = fig_ax(ax)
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

    See Also
    --------
    ljung_box : the portmanteau test.
    residual_analysis : every residual test at once.

    References
    ----------
    .. [1] The thesis (docs/design.md), 6.2.4 (Figure 6.8).
    .. [2] Box, Jenkins & Reinsel, Time Series Analysis, 4th ed., 2008, 8.2.4.
    """
    if not 0.0 < alpha < 1.0:
        raise TendonarmError(f"alpha must lie in (0, 1), got {alpha}")
    return bartlett_of(centered(as_signal(x), overwrite), alpha)


def bartlett_of(a: np.ndarray, alpha: float) -> BartlettResult:
    """:func:`bartlett_test` of the centred signal ``a``."""
    N = a.size
    m = (N - 1) // 2
    energy = sum_of_products(a, a)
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
    bound = float(scipy_stats().kstwobign.ppf(1.0 - alpha) / sqrt_m)
    p_value = float(scipy_stats().kstwobign.sf(D * sqrt_m))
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
    fig, ax = fig_ax(ax)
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
            "autocorrelation": tolist(self.autocorrelation),
        }

    def plot(self, ax: Any = None):
        """Bar plot of the autocorrelations entering Q, with the 1 - alpha bound.

        Returns
        -------
        matplotlib.figure.Figure
        """
        fig, ax = fig_ax(ax)
        k = np.arange(1, self.lags + 1)
        ax.bar(k, self.autocorrelation, width=0.6, label="r_k")
        b = scipy_stats().norm.ppf(1 - self.alpha / 2) / np.sqrt(self.n_samples)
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
    return ljung_box_of(centered(as_signal(x)), lags, alpha, dof)


def ljung_box_of(a: np.ndarray, lags: int, alpha: float, dof: int) -> LjungBoxResult:
    """:func:`ljung_box` of the centred signal ``a``."""
    N = a.size
    h = check_lag(lags, N, "lags")
    if not 0 <= dof < h:
        raise TendonarmError(f"dof must lie in 0..{h - 1} for {h} lags, got {dof}")
    r = acf(a, h)[1:]
    k = np.arange(1, h + 1)
    Q = float(N * (N + 2) * np.sum(r**2 / (N - k)))
    p = float(scipy_stats().chi2.sf(Q, h - dof))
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
