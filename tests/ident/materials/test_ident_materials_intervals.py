"""Sandwich intervals on a regression with coloured (AR(1)) errors: analytic truth, seeded."""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from tendonarm.ident.materials.intervals import (
    correlation_time,
    normal_intervals,
    sandwich_covariance,
    white_covariance,
)


def _coverage(seeds: int, phi: float) -> tuple[int, int]:
    """Seeds whose 95 % interval of the slope covers the truth: (sandwich, white)."""
    m = 4000
    sid = np.repeat(np.arange(8), m // 8)
    covered_s = covered_w = 0
    for seed in range(seeds):
        gen = np.random.default_rng(seed)
        x = lfilter([1.0], [1.0, -0.99], gen.normal(size=m))  # a slowly varying regressor
        e = lfilter([1.0], [1.0, -phi], gen.normal(size=m))
        J = np.c_[x, np.ones(m)]
        y = 2.0 * x + 1.0 + e
        theta = np.linalg.lstsq(J, y, rcond=None)[0]
        r = y - J @ theta
        for cov, key in ((sandwich_covariance(J, r, sid)[0], "s"), (white_covariance(J, r), "w")):
            lo, hi = normal_intervals({"a": theta[0]}, {"a": float(np.sqrt(cov[0, 0]))})["a"]
            if lo <= 2.0 <= hi:
                if key == "s":
                    covered_s += 1
                else:
                    covered_w += 1
    return covered_s, covered_w


def test_sandwich_covers_where_the_white_interval_does_not():
    s, w = _coverage(100, 0.95)
    # white residuals' interval is sqrt(1+phi)/(1-phi)-ish too narrow: it misses often
    assert s >= 88, s
    assert w <= 60, w


def test_sandwich_agrees_with_the_white_one_on_white_errors():
    s, w = _coverage(60, 0.0)
    assert s >= 53 and w >= 53


def test_correlation_time_of_an_ar1_process():
    gen = np.random.default_rng(1)
    phi = 0.9
    e = lfilter([1.0], [1.0, -phi], gen.normal(size=200_000))
    # 1 + 2 sum phi^l up to phi^l < 0.05 (l = 28): close to (1 + phi)/(1 - phi) = 19
    expected = 1 + 2 * sum(phi**lag for lag in range(1, 29))
    assert abs(correlation_time(e, np.zeros(e.size, int)) - expected) < 0.1 * expected
