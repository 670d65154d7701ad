"""The in-loop estimate judged, on a real RLS run over a seeded Kelvin-Voigt contact.

``ident.recursive.RecursiveLeastSquares`` (the step the controller's estimator
runs) estimates (Ke, De) from the state-variable filtered signals; its logged
trajectory is what ``judge_inloop`` judges: a settled estimate, one held back by
its start, one biased by a noisy angle, one that never updated.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.signal import lfilter, lfilter_zi

from tendonarm.ident.diagnostics import VerdictCode
from tendonarm.ident.materials.inloop import judge_inloop, svf_filters
from tendonarm.ident.recursive.rls import RecursiveLeastSquares

T, KE, DE, QC, CUT, TF = 1e-3, 8.0, 2.5, 0.2, 20.0, 10.0


def _contact(seed=0, depth=0.03, angle_noise=0.0, n=20000):
    """A held contact: angle [rad] (measured, with ``angle_noise``) and torque [Nm]."""
    gen = np.random.default_rng(seed)
    t = np.arange(n) * T
    q = QC + depth * (1.2 + np.sin(2 * np.pi * 0.5 * t) + 0.3 * np.sin(2 * np.pi * 2.1 * t))
    tau = KE * (q - QC) + DE * np.gradient(q, T) + gen.normal(0, 0.01, t.size)
    return q + gen.normal(0, angle_noise, t.size), tau


def _rls_log(q, tau, P0=1.0, start=(0.0, 0.0)):
    """The estimator's log channels of an RLS over the filtered regression, updating always."""
    (bq, aq), (bd, ad) = svf_filters(CUT, T)
    x = q - QC  # the filters start at rest at the first sample, as the controller's
    g0 = lfilter(bq, aq, x, zi=lfilter_zi(bq, aq) * x[0])[0]
    g1 = lfilter(bd, ad, x, zi=lfilter_zi(bd, ad) * x[0])[0]
    y = lfilter(bq, aq, tau)
    rls = RecursiveLeastSquares(2, Tf=TF, T=T, P0=P0, alpha0=start, windup="none")
    out = np.zeros((q.size, 4))
    for k in range(q.size):
        rls.update((g0[k], g1[k]), y[k])
        out[k] = rls.alpha[0], rls.alpha[1], rls.P[0, 0], rls.P[1, 1]
    return out


def _judge(q, tau, log, updating=None, **kw):
    up = np.ones(q.size) if updating is None else updating
    return judge_inloop(T, *log.T, up, q, tau, q_c=QC, svf_cut=CUT, Tf=TF, **kw)


def test_a_settled_estimate_is_good_and_its_p_is_rebuilt():
    q, tau = _contact()
    out = _judge(q, tau, _rls_log(q, tau, P0=1e3), P0=1e3)
    assert out["verdict"] == "good", out
    assert out["verdict_code"] == "good" and "verdict_reasons" not in out
    assert out["converged"]
    assert out["Ke"] == pytest.approx(KE, rel=0.01) and out["De"] == pytest.approx(DE, rel=0.02)
    # the P rebuilt from the regressors is the RLS's own
    assert out["details"]["P_rebuilt"][0] == pytest.approx(_rls_log(q, tau, 1e3)[-1, 2], rel=1e-6)
    assert 0 < out["Ke_std"] < 0.01
    assert out["details"]["fit_percent"] > 90  # the torque filter starts at 0 (as in the loop)


def test_an_estimate_held_back_by_its_start_is_not_converged_and_says_by_how_much():
    q, tau = _contact()
    log = _rls_log(q, tau, P0=0.05)  # a confident prior at zero: the estimate lags
    out = _judge(q, tau, log, P0=0.05)
    assert not out["converged"]
    assert out["Ke"] < 0.9 * KE  # far off, and far outside its own sd
    assert abs(out["Ke"] - KE) > 10 * out["Ke_std"]
    assert out["verdict"].startswith("poor: not converged: the start")
    assert out["verdict_code"] == VerdictCode.ONLINE_NOT_CONVERGED.value
    # the pull accounts for the error: what the data alone say is the truth
    assert out["details"]["data_only"][0] == pytest.approx(KE, rel=0.01)
    assert out["details"]["data_only"][1] == pytest.approx(DE, rel=0.03)


def test_a_regressor_too_noisy_for_its_penetration_biases_the_estimate_and_says_so():
    sd = 0.01  # rad of white angle noise, against a penetration swinging by +-0.007 rad
    q, tau = _contact(depth=0.005, angle_noise=sd, n=40000)
    log = _rls_log(q, tau, P0=1e3)
    out = _judge(q, tau, log, P0=1e3, regressor_noise=sd)
    bias = out["details"]["noise_bias"]
    assert out["De"] < 0.7 * DE  # errors in variables: the rate regressor is noisiest
    assert out["verdict_reason_codes"][0] == VerdictCode.ONLINE_NOISY_REGRESSOR.value
    assert out["verdict"].startswith("poor: the regressor is too noisy")
    # the predicted bias is the error made
    assert bias[1] == pytest.approx(out["De"] - DE, rel=0.2)
    assert abs(out["De"] - DE) > 10 * out["De_std"]  # which the sd from P does not cover
    # without the noise's figure the same log is not flagged for it
    quiet = _judge(q, tau, log, P0=1e3)
    assert VerdictCode.ONLINE_NOISY_REGRESSOR.value not in quiet.get("verdict_reason_codes", [])


def test_an_estimator_that_never_updated_found_no_contact():
    q, tau = _contact(n=2000)
    n = q.size
    log = np.column_stack([np.zeros(n), np.zeros(n), np.ones(n), np.ones(n)])
    out = _judge(q, tau, log, updating=np.zeros(n))
    assert out["Ke"] is None and out["details"]["updates"] == 0
    assert out["verdict_code"] == VerdictCode.NO_CONTACT.value
    assert out["verdict"].startswith("poor: the on-line estimator never updated")
    assert out["Ke_std"] is None and out["De_std"] is None


def test_a_torque_that_never_varies_gives_no_fit_and_no_nan():
    """A constant filtered torque has no spread: the fit is None, as JSON can hold it."""
    q, _ = _contact(n=3000)
    tau = np.zeros(q.size)
    out = _judge(q, tau, _rls_log(q, tau, P0=1e3), P0=1e3)
    assert out["details"]["fit_percent"] is None
    assert out["verdict_code"] != "good"
    json.dumps(out, allow_nan=False)
