"""IdentificationResult computes its residual tests on first access, equal to the eager ones."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

from tendonarm.ident.diagnostics.result import IdentificationResult
from tendonarm.ident.offline.least_squares import fit_least_squares, gram
from tendonarm.ident.recursive.fit import fit_recursive
from tendonarm.ident.signals import residuals, whiteness
from tendonarm.ident.synthetic import synthetic_contact_log


@pytest.fixture(scope="module")
def log():
    return synthetic_contact_log(30.0, 3.8, duration=4.0, rng=21)


def _angle_on_compared_samples(t, q, r):
    return q[np.searchsorted(t, r.t)]


def test_lazy_tests_equal_the_eager_ones(log):
    t, q, tau = log
    r = fit_least_squares(t, q, tau, offset=True)
    u = _angle_on_compared_samples(t, q, r)
    w = whiteness.bartlett_test(r.residual)
    a = residuals.residual_analysis(r.residual, u - u.mean(), max_lag=25)
    assert r.whiteness.to_dict() == w.to_dict()
    assert r.residuals.to_dict() == a.to_dict()
    assert r.residuals.independent == a.independent and r.residuals.white == a.white
    assert r.whiteness is r.whiteness  # computed once, then kept


def test_fit_runs_no_residual_test_until_one_is_read(log, monkeypatch):
    t, q, tau = log
    calls = []
    real_bartlett, real_analysis = whiteness.bartlett_test, residuals.residual_analysis
    monkeypatch.setattr(
        whiteness, "bartlett_test", lambda *a, **k: calls.append("b") or real_bartlett(*a, **k)
    )
    monkeypatch.setattr(
        residuals, "residual_analysis", lambda *a, **k: calls.append("r") or real_analysis(*a, **k)
    )
    r = fit_least_squares(t, q, tau)
    assert calls == []
    d = r.to_dict()
    assert calls.count("r") == 1 and "b" in calls  # (the analysis runs a Bartlett test too)
    done = list(calls)
    assert d["whiteness"]["passed"] == r.whiteness.passed
    assert d["residuals_white"] == r.residuals.white
    assert "Bartlett" in r.summary()
    assert r.to_dict() == d
    assert calls == done  # not again


def test_to_dict_is_the_same_whatever_was_read_first(log):
    t, q, tau = log
    a = fit_recursive(t, q, tau, "svf-rls")
    b = fit_recursive(t, q, tau, "svf-rls")
    _ = b.residuals, b.whiteness
    assert a.to_dict() == b.to_dict()
    assert {"whiteness", "residuals_white", "residuals_independent"} <= set(a.to_dict())


def test_result_stays_a_frozen_dataclass_with_its_fields(log):
    t, q, tau = log
    r = fit_least_squares(t, q, tau)
    names = [f.name for f in dataclasses.fields(IdentificationResult)]
    for name in ("method", "Ke", "De", "whiteness", "residuals", "t", "y", "yhat", "details"):
        assert name in names
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.whiteness = None
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.Ke = 1.0
    r2 = pickle.loads(pickle.dumps(r))  # pickled before the tests ran
    assert r2.whiteness.statistic == r.whiteness.statistic
    r3 = pickle.loads(pickle.dumps(r))  # and after
    assert r3.residuals.to_dict() == r.residuals.to_dict()


def test_given_tests_are_kept_and_a_result_without_data_has_none():
    bare = IdentificationResult("ls", 1.0, 2.0, None, 0.1, 0.2, None, 99.0, 10)
    assert bare.whiteness is None and bare.residuals is None
    given = IdentificationResult("ls", 1.0, 2.0, None, 0.1, 0.2, None, 99.0, 10, whiteness="w")
    assert given.whiteness == "w"


def test_non_finite_estimate_has_no_tests():
    y = np.random.default_rng(4).normal(size=500)
    nan = np.full(500, np.nan)
    args = ("ls", np.nan, np.nan, None, np.nan, np.nan, None, np.nan, 500)
    r = IdentificationResult(*args, t=np.arange(500) * 1e-3, y=y, yhat=nan, _angle=y)
    assert r.whiteness is None and r.residuals is None
    assert r.to_dict()["whiteness"] is None


def test_gram_is_the_matrix_product():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(20001, 3))
    Y = rng.normal(size=(20001, 3))
    np.testing.assert_allclose(gram(X), X.T @ X, rtol=1e-12)
    np.testing.assert_allclose(gram(X, Y), X.T @ Y, rtol=1e-10, atol=1e-10)
