"""Change detection on the RLS prediction error (ident.recursive.changes), wired into the RLS.

Targets of issue 12: with Tf = 1 s a step of the environment (Ke 3.8 -> 9.2) is
tracked within 5 % in under 1 s (exponential forgetting alone needs
ln(5.4 / 0.46) Tf = 2.5-5 s), and 60 s of steady noisy contact raise no alarm.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tendonarm.errors import TendonarmError
from tendonarm.ident.recursive.changes import ChangeDetector, change_test_step_py
from tendonarm.ident.recursive.fit import fit_recursive
from tendonarm.ident.recursive.rls import RecursiveLeastSquares
from tendonarm.ident.synthetic import synthetic_contact_log

K1, K2, DE = 3.8, 9.2, 3.85


def _settling_time(track, t_change, target, tol=0.05):
    """Time after the change from which Ke stays within tol of the target [s]."""
    after = track.time >= t_change
    bad = np.flatnonzero(after & (np.abs(track.Ke / target - 1.0) >= tol))
    return 0.0 if bad.size == 0 else float(track.time[bad[-1]] - t_change)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_step_is_tracked_within_5_percent_in_under_a_second(seed):
    t, q, tau = synthetic_contact_log(K1, DE, duration=20.0, changes=((10.0, K2, DE),), rng=seed)
    plain = fit_recursive(t, q, tau, "svf-rls", Tf=1.0)
    detected = fit_recursive(t, q, tau, "svf-rls", Tf=1.0, detect_changes=True)
    changes = detected.details["changes"]
    assert len(changes) == 1 and 10.0 < changes[0] < 10.1
    t_plain = _settling_time(plain.track, 10.0, K2)
    t_det = _settling_time(detected.track, 10.0, K2)
    print(f"seed {seed}: within 5 % after {t_det:.2f} s with detection, {t_plain:.2f} s without")
    assert t_det < 1.0 < t_plain  # seeds whose motion makes forgetting alone slow
    assert abs(detected.Ke / K2 - 1) < 0.01


@pytest.mark.parametrize("seed", [101, 102])
@pytest.mark.parametrize("offset", [False, True])
def test_no_false_alarm_on_a_minute_of_steady_noisy_contact(seed, offset):
    t, q, tau = synthetic_contact_log(K1, DE, q_c=0.01 * offset, duration=60.0, rng=seed)
    for method in ("svf-rls", "rls"):
        res = fit_recursive(t, q, tau, method, Tf=1.0, offset=offset, detect_changes=True)
        assert res.details["changes"] == [], (method, res.details["changes"])


def test_without_detection_the_track_is_unchanged():
    t, q, tau = synthetic_contact_log(K1, DE, duration=5.0, rng=5)
    a = fit_recursive(t, q, tau, "svf-rls", Tf=1.0)
    b = fit_recursive(t, q, tau, "svf-rls", Tf=1.0, detect_changes=ChangeDetector(threshold=1e12))
    np.testing.assert_array_equal(a.track.Ke, b.track.Ke)
    assert "changes" not in a.details and b.details["changes"] == []


def test_streaming_update_detects_like_the_compiled_run():
    """update() (plain Python step) and run() (compiled kernel) raise the same alarms."""
    rng = np.random.default_rng(3)
    n = 6000
    G = np.c_[np.sin(0.01 * np.arange(n)) + 2.0, np.cos(0.013 * np.arange(n))]
    theta = np.where(np.arange(n)[:, None] < 4000, [3.8, 1.0], [9.2, 1.0])
    y = np.einsum("ij,ij->i", G, theta) + 1e-3 * rng.standard_normal(n)
    kw = dict(Tf=1.0, T=1e-3, P0=1e3, windup="bounded", detector=ChangeDetector())
    a = RecursiveLeastSquares(2, **kw)
    tr = a.run(G, y)
    b = RecursiveLeastSquares(2, **kw)
    for k in range(n):
        b.update(G[k], y[k])
    assert a.changes == b.changes and len(a.changes) == 1 and 4000 <= a.changes[0] < 4050
    assert list(tr.changes) == a.changes
    np.testing.assert_allclose(a.alpha, b.alpha, rtol=1e-9)


def test_the_step_function_is_scalar_and_alarms_on_a_variance_jump():
    """Plain floats in and out (what a compiled loop needs); an alarm when the error grows."""
    h, a_s, a_l, learn = ChangeDetector().settings(1e-3)
    state = (0.0, 0.0, 0.0, 0.0)
    rng = np.random.default_rng(0)
    alarms = []
    for k in range(4000):
        e = rng.normal(0.0, 1.0 if k < 3000 else 30.0)
        alarm, *state = change_test_step_py(*state, e, 0.0, h, a_s, a_l, learn)
        assert all(isinstance(v, float) for v in state)
        if alarm:
            alarms.append(k)
    assert len(alarms) == 1 and 3000 <= alarms[0] < 3030


def test_bad_detector_settings_are_user_errors():
    with pytest.raises(TendonarmError, match="threshold"):
        ChangeDetector(threshold=-1.0)
    with pytest.raises(TendonarmError, match="needs the sample time"):
        RecursiveLeastSquares(2, detector=ChangeDetector())
    with pytest.raises(TendonarmError, match="detect_changes"):
        t, q, tau = synthetic_contact_log(K1, DE, duration=2.0, rng=1)
        fit_recursive(t, q, tau, "svf-rls", detect_changes="yes")
    assert math.isfinite(ChangeDetector().settings(1e-3)[0])
