"""Tests of ident.signals: Bartlett, Ljung-Box, correlations, residual analysis."""

from __future__ import annotations

import cmath
import json
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from matplotlib.figure import Figure
from scipy import stats

from tendonarm.errors import TendonarmError
from tendonarm.ident.signals.correlation import autocorrelation, cross_correlation
from tendonarm.ident.signals.excitation import white_noise
from tendonarm.ident.signals.generators import CRandLCG, LaggedFibonacciGenerator
from tendonarm.ident.signals.residuals import residual_analysis
from tendonarm.ident.signals.whiteness import (
    BartlettResult,
    bartlett_test,
    ljung_box,
    plot_bartlett_comparison,
)


def _ar1(n: int, a: float, seed: int) -> np.ndarray:
    e = np.random.default_rng(seed).standard_normal(n)
    x = np.empty(n)
    x[0] = e[0]
    for t in range(1, n):
        x[t] = a * x[t - 1] + e[t]
    return x


# --------------------------------------------------------------------------- Bartlett


def test_bartlett_passes_lfg_white_noise_for_most_seeds():
    passed = [bartlett_test(white_noise(2000, "uniform", "lfg", rng=s)).passed for s in range(100)]
    assert np.mean(passed) >= 0.90


def test_bartlett_rejects_ar1_and_low_bits_of_an_lcg():
    for seed in range(5):
        r = bartlett_test(_ar1(2000, 0.5, seed))
        assert not r.passed
        assert r.p_value < 1e-6
    # rand() % 16 from a whole-state LCG has period 16: a line spectrum, rejected
    r = bartlett_test(white_noise(2000, "uniform", "lcg_lowbits", rng=1))
    assert not r.passed and r.statistic > 0.2


def test_bartlett_bound_is_kolmogorov_quantile_over_sqrt_m():
    for N in (2000, 2001, 100):
        m = (N - 1) // 2
        r = bartlett_test(white_noise(N, "gaussian", "lfg", rng=0))
        assert r.n_frequencies == m and r.cumulative.shape == (m,)
        assert abs(r.bound / (1.36 / np.sqrt(m)) - 1) < 0.002  # 1.3581 vs the tables' 1.36
        r99 = bartlett_test(white_noise(N, "gaussian", "lfg", rng=0), alpha=0.01)
        assert abs(r99.bound / (1.63 / np.sqrt(m)) - 1) < 0.002


def test_bartlett_direct_dft_on_a_short_sequence():
    x = [0.3, -1.2, 2.0, 0.7, -0.4, 1.1, -2.2, 0.5, 0.9]
    N = len(x)
    m = (N - 1) // 2
    I = [abs(sum(x[h] * cmath.exp(-2j * math.pi * k * h / N) for h in range(N))) ** 2 / N
         for k in range(1, m + 1)]  # fmt: skip
    C = np.cumsum(I) / sum(I)
    D = max(abs(C[i] - (i + 1) / m) for i in range(m))
    r = bartlett_test(x)
    assert np.allclose(r.cumulative, C)
    assert np.isclose(r.statistic, D)
    assert np.isclose(r.p_value, stats.kstwobign.sf(D * np.sqrt(m)))
    assert np.allclose(r.frequencies, np.arange(1, m + 1) / N)


def test_bartlett_pure_sinusoid_is_a_single_step():
    N, k0 = 101, 5
    m = 50
    t = np.arange(N)
    r = bartlett_test(3.0 + np.cos(2 * np.pi * k0 * t / N + 0.4))
    assert np.allclose(r.cumulative[: k0 - 1], 0.0, atol=1e-12)
    assert np.allclose(r.cumulative[k0 - 1 :], 1.0)
    assert np.isclose(r.statistic, 1 - k0 / m)  # = 0.9
    assert not r.passed


def test_bartlett_verdict_agrees_with_p_value():
    for s in range(30):
        r = bartlett_test(_ar1(500, 0.1, s))
        assert r.passed == (r.p_value >= r.alpha - 1e-12)


@settings(max_examples=150, deadline=None)
@given(
    arrays(
        np.float64,
        st.integers(8, 300),
        elements=st.floats(-1e300, 1e300, allow_nan=False, allow_infinity=False),
    )
)
def test_bartlett_statistic_in_unit_interval(x):
    assume(not np.all(x == x[0]))
    try:
        r = bartlett_test(x)
    except TendonarmError as err:
        # the only legitimate refusal for a non-constant signal: no in-band energy
        assert "Nyquist" in str(err)
        return
    assert 0.0 <= r.statistic <= 1.0
    assert 0.0 <= r.p_value <= 1.0
    assert np.all(np.diff(r.cumulative) >= -1e-12) and r.cumulative[-1] == 1.0


@given(st.floats(-1e300, 1e300, allow_nan=False), st.integers(8, 200))
def test_constant_signal_raises_no_excitation(c, n):
    with pytest.raises(TendonarmError, match="no excitation: the signal is constant"):
        bartlett_test(np.full(n, c))


def test_bartlett_rejects_bad_input():
    with pytest.raises(TendonarmError, match="Nyquist"):
        bartlett_test(np.tile([1.0, -1.0], 50))
    with pytest.raises(TendonarmError, match="NaN"):
        bartlett_test([1.0, 2.0, np.nan, 3, 4, 5, 6, 7])
    with pytest.raises(TendonarmError, match="at least 8"):
        bartlett_test([1.0, 2.0, 3.0])
    with pytest.raises(TendonarmError, match="shape"):
        bartlett_test(np.ones((10, 2)))
    with pytest.raises(TendonarmError, match="alpha"):
        bartlett_test(np.arange(10.0), alpha=1.5)
    r = bartlett_test(np.arange(20.0)[:, None])  # time-major single channel is accepted
    assert r.n_samples == 20


def test_bartlett_result_dict_and_plots():
    r = bartlett_test(white_noise(500, "gaussian", "lfg", rng=3))
    assert isinstance(r, BartlettResult)
    d = json.loads(json.dumps(r.to_dict()))
    assert d["n_frequencies"] == 249 and len(d["cumulative"]) == 249
    assert d["passed"] == r.passed
    fig = r.plot()
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    assert "cycles/sample" in ax.get_xlabel() and "[-]" in ax.get_ylabel()
    assert ax.get_legend() is not None
    assert "rad/sample" in r.plot(angular=True).axes[0].get_xlabel()
    results = {
        "C rand() % 16": bartlett_test(white_noise(500, "uniform", "lcg_lowbits", rng=3)),
        "C rand()": bartlett_test(white_noise(500, "uniform", "lcg", rng=3)),
        "LFG": r,
    }
    fig = plot_bartlett_comparison(results)
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert sum(any(k in t for t in texts) for k in results) == 3
    mixed = {"a": r, "b": bartlett_test(white_noise(301, "gaussian", "lfg", rng=4))}
    assert isinstance(plot_bartlett_comparison(mixed), Figure)
    with pytest.raises(TendonarmError):
        plot_bartlett_comparison({})


# --------------------------------------------------------------------------- Ljung-Box


def test_ljung_box_hand_computed():
    x = [1, 2, 3, 4, 5, 6, 7, 8]
    # centred: -3.5..3.5; sum sq = 42; lag-1 products sum 26.25, lag-2 sum 11.5
    r1, r2 = Fraction(2625, 4200), Fraction(1150, 4200)
    Q = 8 * 10 * (r1**2 / 7 + r2**2 / 6)
    res = ljung_box(x, lags=2)
    assert np.isclose(res.statistic, float(Q), rtol=1e-12)
    assert np.isclose(res.p_value, math.exp(-float(Q) / 2), rtol=1e-12)  # chi2(2): exp(-Q/2)
    assert np.allclose(res.autocorrelation, [float(r1), float(r2)])
    res1 = ljung_box(x, lags=2, dof=1)
    assert np.isclose(res1.p_value, stats.chi2.sf(float(Q), 1))


def test_ljung_box_white_and_ar1():
    p = [
        ljung_box(white_noise(2000, "gaussian", "lfg", rng=s), lags=20).p_value for s in range(40)
    ]
    assert np.mean(np.array(p) > 0.05) >= 0.85
    assert min(p) > 1e-4
    r = ljung_box(_ar1(2000, 0.5, 1), lags=20)
    assert r.p_value < 1e-12 and not r.passed
    assert json.loads(json.dumps(r.to_dict()))["lags"] == 20
    assert isinstance(r.plot(), Figure)
    with pytest.raises(TendonarmError, match="lags"):
        ljung_box(np.arange(10.0), lags=10)


# --------------------------------------------------------------------------- correlations


def test_autocorrelation_matches_numpy_correlate():
    x = _ar1(300, 0.5, 2)
    xc = x - x.mean()
    full = np.correlate(xc, xc, mode="full")[x.size - 1 :]
    r = autocorrelation(x, max_lag=10)
    assert np.allclose(r.values, full[:11] / full[0])
    assert r.values[0] == pytest.approx(1.0)
    assert np.isclose(r.bound, stats.norm.ppf(0.995) / np.sqrt(300))  # 2.576/sqrt(N)
    assert abs(r.values[1] - 0.5) < 3 / np.sqrt(300)
    assert not r.passed and r.n_outside >= 1


def test_cross_correlation_sign_convention_and_delay():
    rng = np.random.default_rng(5)
    u = rng.standard_normal(3000)
    e = np.concatenate([np.zeros(3), u[:-3]])  # e(t) = u(t - 3)
    c = cross_correlation(e, u, max_lag=10)
    assert c.lags.tolist() == list(range(-10, 11))
    assert c.lags[np.argmax(c.values)] == 3
    assert c.values[c.lags == 3][0] > 0.99
    c2 = cross_correlation(u[3:], u[:-3], max_lag=10)  # e(t) = u(t + 3): peak at -3
    assert c2.lags[np.argmax(c2.values)] == -3


def test_cross_correlation_matches_direct_sum():
    rng = np.random.default_rng(8)
    e, u = rng.standard_normal(50), rng.standard_normal(50)
    ec, uc = e - e.mean(), u - u.mean()
    c = cross_correlation(e, u, max_lag=4)
    norm = np.sqrt(ec @ ec * (uc @ uc))
    for tau, v in zip(c.lags, c.values, strict=True):
        ref = sum(ec[t] * uc[t - tau] for t in range(50) if 0 <= t - tau < 50) / norm
        assert np.isclose(v, ref)


def test_cross_correlation_of_independent_signals_within_bounds():
    out_white, out_col, out_naive = [], [], []
    for s in range(20):
        e = white_noise(2000, "gaussian", "lfg", rng=s)
        u = white_noise(2000, "gaussian", "lfg", rng=1000 + s)
        c = cross_correlation(e, u, max_lag=25)
        out_white.append(c.n_outside / c.lags.size)
        # two independent coloured signals: Bartlett's formula widens the band
        a, b = _ar1(2000, 0.9, s), _ar1(2000, 0.9, 1000 + s)
        cc = cross_correlation(a, b, max_lag=25)
        out_col.append(cc.n_outside / cc.lags.size)
        out_naive.append(np.mean(np.abs(cc.values) > 2.576 / np.sqrt(2000)))
    assert np.mean(out_white) < 0.03
    assert np.isclose(c.bound, 2.576 / np.sqrt(2000), rtol=0.05)
    assert np.mean(out_col) < 0.05
    assert np.mean(out_naive) > 0.15  # the white-input band would cry wolf


def test_residual_analysis_bundle():
    rng = np.random.default_rng(0)
    e = rng.standard_normal(1500)
    u = rng.standard_normal(1500)
    ra = residual_analysis(e, u, max_lag=25)
    d = json.loads(json.dumps(ra.to_dict()))
    assert set(d) >= {"autocorrelation", "cross_correlation", "bartlett", "ljung_box", "passed"}
    assert ra.bartlett.n_samples == 1500 and ra.ljung_box.lags == 25
    fig = ra.plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    assert "lag" in fig.axes[1].get_xlabel() and fig.axes[1].get_legend() is not None
    f2 = Figure()
    assert ra.plot(fig=f2) is f2 and len(f2.axes) == 2
    assert ra.plot(Figure()).axes  # a Figure given positionally is accepted too
    two = residual_analysis(e, np.column_stack([u, e[::-1]]), max_lag=10)
    assert len(two.cross_correlation) == 2 and len(two.plot().axes) == 3
    alone = residual_analysis(e)
    assert alone.independent and len(alone.plot().axes) == 1
    bad = residual_analysis(_ar1(1500, 0.7, 0), u)
    assert not bad.white and not bad.passed
    delayed = residual_analysis(np.concatenate([np.zeros(2), u[:-2]]) + 0.1 * e, u)
    assert not delayed.independent
    with pytest.raises(TendonarmError, match="same length"):
        residual_analysis(e, u[:-1])


def test_lcg_variants_against_bartlett():
    # the faithful C rand() is white for Bartlett at N = 2000; its low bits are not
    g = [bartlett_test(white_noise(2000, "uniform", CRandLCG(s))).passed for s in range(40)]
    bad = [
        bartlett_test(white_noise(2000, "uniform", CRandLCG(s, lowbits=4))).passed
        for s in range(40)
    ]
    assert np.mean(g) >= 0.85
    assert not any(bad)
    lfg = LaggedFibonacciGenerator(0)
    assert bartlett_test(white_noise(2000, "gaussian", lfg)).statistic < 0.1
