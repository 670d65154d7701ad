"""Off-line estimators on synthetic logs with a known truth, and their result objects."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from matplotlib.figure import Figure

from tendonarm.errors import LogFormatError, TendonarmError
from tendonarm.ident.numerics import nrmse_fit
from tendonarm.ident.offline.context import motion_bandwidth
from tendonarm.ident.offline.fits import identify
from tendonarm.ident.offline.least_squares import fit_least_squares
from tendonarm.ident.offline.output_error import fit_output_error
from tendonarm.ident.recursive.fit import fit_recursive
from tendonarm.ident.synthetic import default_band, synthetic_contact_log

# The thesis's ranges: Ke 1..1000 Nm/rad, De 0.1..20 Nm s/rad (docs/design.md, section 4).
GRID = [(Ke, De) for Ke in (1.0, 30.0, 1000.0) for De in (0.1, 3.8, 20.0)]


def _rel(x, truth):
    return abs(x / truth - 1.0)


@pytest.mark.parametrize(("Ke", "De"), GRID)
def test_acceptance_over_the_seed_ranges(Ke, De):
    """SNR 30 dB, 15 s at 1 kHz, encoder 2 pi/40000: oe, ls within 1 %, svf-rls within 2 %."""
    t, q, tau = synthetic_contact_log(Ke, De, rng=GRID.index((Ke, De)))
    oe = fit_output_error(t, q, tau)
    ls = fit_least_squares(t, q, tau)
    srls = fit_recursive(t, q, tau, "svf-rls")
    errs = {r.method: (_rel(r.Ke, Ke), _rel(r.De, De)) for r in (oe, ls, srls)}
    print(f"Ke={Ke:g} De={De:g} domain={oe.details['domain']} " + " ".join(
        f"{m}: {e[0]:.1e}/{e[1]:.1e}" for m, e in errs.items()
    ))  # fmt: skip
    assert max(errs["oe"]) < 0.01
    assert max(errs["ls"]) < 0.01
    # the recursive estimate at the end of the log
    assert _rel(srls.track.Ke[-1], Ke) < 0.02 and _rel(srls.track.De[-1], De) < 0.02
    for r in (oe, ls, srls):
        assert 95.0 < r.fit_percent < 98.0  # 30 dB: about 100 (1 - 10^-1.5) = 96.8 %
        assert r.Ke_std > 0 and r.De_std > 0


@pytest.mark.parametrize(("Ke", "De"), [(1.0, 20.0), (30.0, 3.8), (1000.0, 0.1)])
def test_contact_offset_is_estimated(Ke, De):
    q_c = 0.05
    t, q, tau = synthetic_contact_log(Ke, De, q_c=q_c, rng=100 + GRID.index((Ke, De)))
    for r in (fit_least_squares(t, q, tau, offset=True), fit_recursive(t, q, tau, offset=True)):
        assert _rel(r.Ke, Ke) < 0.01 and _rel(r.De, De) < 0.01
        assert abs(r.q_c - q_c) < 1e-3
        assert r.q_c_std is not None and r.q_c_std > 0
    oe = fit_output_error(t, q, tau, offset=True)
    assert _rel(oe.Ke, Ke) < 0.01 and _rel(oe.De, De) < 0.01
    assert abs(oe.q_c - q_c) < 1e-3


def test_without_offset_a_shifted_log_is_biased():
    t, q, tau = synthetic_contact_log(30.0, 3.8, q_c=0.05, rng=9)
    assert _rel(fit_least_squares(t, q, tau).Ke, 30.0) > 0.05
    assert _rel(fit_least_squares(t, q, tau, offset=True).Ke, 30.0) < 0.01


@pytest.mark.parametrize(("Ke", "De"), [(3.7819, 3.8482), (30.0, 3.8), (1000.0, 20.0)])
def test_the_seeds_discrete_rls_is_worse_than_svf_rls(Ke, De):
    """Documents that the (corrected) discrete model is worse, in accuracy and in std."""
    t, q, tau = synthetic_contact_log(Ke, De, rng=11)
    d = fit_recursive(t, q, tau, "rls")
    s = fit_recursive(t, q, tau, "svf-rls")
    err_d = max(_rel(d.Ke, Ke), _rel(d.De, De))
    err_s = max(_rel(s.Ke, Ke), _rel(s.De, De))
    cond = d.details["sensitivity"]["cond_Ke_a0"]
    print(
        f"Ke={Ke} De={De}: rls error {err_d:.2e} (Ke std {d.Ke_std / Ke:.1e}), "
        f"svf-rls error {err_s:.2e} (Ke std {s.Ke_std / Ke:.1e}); a0 -> Ke amplification "
        f"{cond:.3g}, regressor condition {d.details['condition_number']:.3g} vs "
        f"{s.details['condition_number']:.3g}"
    )

    # worse either in precision (its std, the a0 -> Ke amplification) or in accuracy
    # (a bias: the ZOH model holds the torque constant over each sample, which it is not)
    def worst(r):
        return max(_rel(r.Ke, Ke), _rel(r.De, De), r.Ke_std / Ke, r.De_std / De)

    assert worst(d) > 3 * worst(s)
    assert err_s < 0.002


def test_the_discrete_model_has_no_physical_answer_for_a_stiff_weakly_damped_contact():
    # a0 = exp(-Ke T/De) = exp(-10) = 4.5e-5: indistinguishable from 0 in the noise
    t, q, tau = synthetic_contact_log(1000.0, 0.1, rng=12)
    d = fit_recursive(t, q, tau, "rls")
    s = fit_recursive(t, q, tau, "svf-rls")
    assert not (math.isfinite(d.De) and _rel(d.De, 0.1) < 0.5)
    assert _rel(s.De, 0.1) < 0.02


def test_tracking_a_step_change_with_Tf_1s():
    """E5's environment change (3.7819, 3.8482) -> (3.4490, 3.6120) at 7.5 s."""
    K2, D2 = 3.4490, 3.6120
    t, q, tau = synthetic_contact_log(
        3.7819, 3.8482, duration=15.0, changes=((7.5, K2, D2),), rng=7
    )
    times = {}
    for windup in ("bounded", "none", "directional", "conditional"):
        tr = fit_recursive(t, q, tau, "svf-rls", Tf=1.0, windup=windup).track
        ok = (np.abs(tr.Ke / K2 - 1) < 0.05) & (np.abs(tr.De / D2 - 1) < 0.05)
        bad = np.flatnonzero((tr.time >= 7.5) & ~ok)
        settled = bad.size == 0 or bad[-1] + 1 < tr.time.size
        times[windup] = (tr.time[bad[-1] + 1] - 7.5 if bad.size else 0.0) if settled else math.inf
    print("time to within 5 % of the new values [s]:", {k: round(v, 3) for k, v in times.items()})
    assert times["bounded"] < 3.0  # the default of fit_recursive
    assert times["none"] < 3.0
    assert times["directional"] < 3.0
    assert times["conditional"] > times["bounded"]  # skipped steps forget nothing


def test_reported_std_matches_the_spread_over_seeds():
    """The sandwich covariance of the SVF least squares against 16 noise realizations."""
    est = []
    std = []
    for seed in range(16):
        t, q, tau = synthetic_contact_log(30.0, 3.8, duration=4.0, rng=500 + seed)
        r = fit_least_squares(t, q, tau)
        est.append((r.Ke, r.De))
        std.append((r.Ke_std, r.De_std))
    spread = np.std(est, axis=0, ddof=1)
    reported = np.mean(std, axis=0)
    print("spread", spread, "reported", reported)
    assert np.all(spread / reported > 0.5) and np.all(spread / reported < 2.0)


def test_residual_tests_and_fit_of_a_correct_model():
    t, q, tau = synthetic_contact_log(30.0, 3.8, encoder_step=0.0, rng=13)
    r = fit_least_squares(t, q, tau)
    assert r.whiteness is not None and r.whiteness.passed  # the residual is the sensor noise
    assert r.residuals is not None and r.residuals.independent
    assert r.fit_percent == pytest.approx(nrmse_fit(r.y, r.yhat))
    np.testing.assert_allclose(r.residual, r.y - r.yhat)
    # the residual of a wrong model (the damping dropped) is not white
    from tendonarm.ident.signals.whiteness import bartlett_test

    idx = np.searchsorted(t, r.t)
    assert not bartlett_test(r.y - r.Ke * q[idx]).passed


def test_nrmse_fit_definition():
    y = np.array([1.0, 2.0, 4.0, 3.0])
    assert nrmse_fit(y, y) == 100.0
    assert nrmse_fit(y, np.full(4, y.mean())) == pytest.approx(0.0)
    yhat = y + np.array([0.1, -0.2, 0.0, 0.3])
    ref = 100 * (1 - np.sqrt(0.14) / np.sqrt(np.sum((y - 2.5) ** 2)))
    assert nrmse_fit(y, yhat) == pytest.approx(ref, rel=1e-12)
    assert math.isnan(nrmse_fit(np.ones(4), y))


def test_result_to_dict_is_json_and_plot_returns_a_figure():
    t, q, tau = synthetic_contact_log(30.0, 3.8, duration=5.0, rng=14)
    for method in ("oe", "ls", "svf-rls", "rls"):
        r = identify(t, q, tau, method, offset=True)
        d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
        for key in ("method", "Ke", "De", "Ke_std", "De_std", "q_c", "fit_percent", "n_samples"):
            assert key in d
        assert set(d["whiteness"]) >= {"statistic", "bound", "passed", "p_value"}
        assert d["method"] == method and d["n_samples"] == t.size
        fig = r.plot()
        assert isinstance(fig, Figure)
        axes = fig.get_axes()
        assert len(axes) == (4 if method in ("svf-rls", "rls") else 2)
        assert "[Nm]" in axes[0].get_ylabel()
        assert axes[0].get_legend() is not None
        assert "Ke" in r.summary()


def test_irregular_sampling_is_rejected_unless_resampled():
    t, q, tau = synthetic_contact_log(30.0, 3.8, duration=5.0, rng=15)
    rng = np.random.default_rng(0)
    t_irr = t + rng.uniform(-3e-4, 3e-4, t.size)
    with pytest.raises(LogFormatError, match=r"irregular.*resample"):
        fit_least_squares(t_irr, q, tau)
    r = fit_least_squares(t_irr, q, tau, resample=True)
    assert any("interpolated" in n for n in r.details["notes"])
    assert _rel(r.Ke, 30.0) < 0.02


def test_bad_inputs():
    t, q, tau = synthetic_contact_log(30.0, 3.8, duration=1.0, rng=16)
    with pytest.raises(LogFormatError, match="at least 50"):
        fit_least_squares(t[:20], q[:20], tau[:20])
    with pytest.raises(LogFormatError, match="constant"):
        fit_least_squares(t, np.full(t.size, 0.1), tau)
    with pytest.raises(LogFormatError, match="not increasing"):
        fit_least_squares(t[::-1], q, tau)
    with pytest.raises(LogFormatError, match="repeats"):
        fit_least_squares(np.r_[t[:10], t[9:-1]], q, tau)
    bad = q.copy()
    bad[5] = np.nan
    with pytest.raises(LogFormatError, match="not finite"):
        fit_output_error(t, bad, tau)
    with pytest.raises(TendonarmError):
        identify(t, q, tau, "magic")
    with pytest.raises(TendonarmError):
        fit_output_error(t, q, tau, domain="frequency")


def test_generator_and_bandwidth_helpers():
    assert default_band(1000.0, 0.1, 15.0, 1e-3) == (125.0, 250.0)
    lo, hi = default_band(1.0, 20.0, 15.0, 1e-3)
    assert lo == pytest.approx(1 / 15) and hi == pytest.approx(2 / 15)
    _t, q, tau = synthetic_contact_log(30.0, 3.8, snr_db=None, encoder_step=0.0, rng=17)
    assert np.all(q > 0)  # the contact never opens
    np.testing.assert_allclose(np.std(q), 0.02, rtol=0.05)
    assert default_band(30.0, 3.8, 15.0, 1e-3)[1] * 0.5 < motion_bandwidth(q, 1e-3) < 3.0
    _t2, q2, tau2 = synthetic_contact_log(30.0, 3.8, snr_db=20.0, rng=17)
    noise = tau2 - tau
    np.testing.assert_allclose(np.var(noise) / np.var(tau), 0.01, rtol=0.1)
    assert np.allclose(q2 / (2 * np.pi / 40000), np.round(q2 / (2 * np.pi / 40000)))


# -- memory: views of a read-only log, copies of a writable one, one prepared log -------------


def test_result_is_independent_of_the_writable_arrays_it_was_given():
    t, q, tau = synthetic_contact_log(30.0, 3.8, duration=3.0, rng=31)
    ref = fit_least_squares(t, q, tau, offset=True)
    ref_dict = ref.to_dict()
    r = fit_least_squares(t, q, tau, offset=True)
    q += 1.0  # the caller changes its arrays after the call, before the lazy tests run
    tau *= -1.0
    assert r.to_dict() == ref_dict
    np.testing.assert_array_equal(r.yhat, ref.yhat)
    assert not (np.shares_memory(r.y, tau) or np.shares_memory(r._angle, q))


def test_result_keeps_views_of_a_read_only_log_and_computes_yhat_on_demand(tmp_path):
    from tendonarm.io.logs import read_log, write_log

    t, q, tau = synthetic_contact_log(30.0, 3.8, duration=3.0, rng=32)
    write_log(tmp_path / "log.csv", t, q, tau)
    log = read_log(tmp_path / "log.csv")
    assert not (log.t.flags.writeable or log.q.flags.writeable or log.tau.flags.writeable)
    r = fit_least_squares(log.t, log.q, log.tau)
    assert np.shares_memory(r.y, log.tau) and np.shares_memory(r.t, log.t)
    assert np.shares_memory(r._angle, log.q)
    copied = fit_least_squares(log.t.copy(), log.q.copy(), log.tau.copy())
    assert (r.Ke, r.De, r.fit_percent) == (copied.Ke, copied.De, copied.fit_percent)
    assert "_yhat_value" not in r.__dict__
    e = r.residual  # the prediction is computed for it, not kept
    assert "_yhat_value" not in r.__dict__
    np.testing.assert_array_equal(e, r.y - r.yhat)
    assert r.fit_percent == nrmse_fit(r.y, r.yhat)


def test_an_estimator_on_a_prepared_log_reuses_it():
    from tendonarm.ident.offline import context as offline

    t, q, tau = synthetic_contact_log(30.0, 3.8, duration=3.0, rng=33)
    ctx = offline.LogContext(t, q, tau, False)
    assert offline.log_context(ctx.t, ctx.q, ctx.tau, False) is ctx
    a = fit_least_squares(ctx.t, ctx.q, ctx.tau)
    assert np.shares_memory(a._rate, ctx.dq_s)
    assert offline.log_context(t, q, tau, False) is not ctx  # the caller's (writable) arrays
    del ctx
    b = fit_least_squares(t, q, tau)
    assert (a.Ke, a.De, a.Ke_std, a.fit_percent) == (b.Ke, b.De, b.Ke_std, b.fit_percent)
