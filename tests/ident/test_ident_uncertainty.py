"""What a contact fit determines (pipeline/uncertainty.py): intervals, undetermined, verdicts.

The issue-21 case: an intermittent Kelvin-Voigt contact (Ke = 8 Nm/rad, De = 2.5 Nm s/rad,
arm1x2's contact) fitted within 1 % was called "ill-posed, Ke is not determined (singular
information matrix)" with no standard deviations, because one segment's contact angle
moved nothing (the law never pushed in it) and made the whole information matrix singular.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tendonarm.ident import identify_contact
from tendonarm.ident.contact_models import ContactData, fit_hunt_crossley, fit_kelvin_voigt
from tendonarm.ident.contact_models.fitting import covariance
from tendonarm.ident.diagnostics.verdict import judge
from tendonarm.ident.materials.data import contact_data_of
from tendonarm.ident.pipeline.uncertainty import fit_uncertainty

KE, DE, QC, T = 8.0, 2.5, 0.2, 1e-3


def presses(seed: int = 0, noise: float = 0.005):
    """Eight presses into a Kelvin-Voigt contact that pulls as it is left (arm1x2's law),
    the encoder of the TU/e lever (2 pi / 40000) and ``noise`` [Nm] of torque noise, 12 s
    at 1 kHz."""
    g = np.random.default_rng(seed)
    t = np.arange(int(12 / T)) * T
    q = np.full(t.size, QC - 0.03) + 0.01 * np.sin(2 * np.pi * 0.7 * t)
    for k in range(8):  # 0.6 s presses every 1.4 s, smooth at both ends
        a, n = int((0.5 + 1.4 * k) / T), int(0.6 / T)
        q[a - 200 : a] = np.linspace(q[a - 200], QC, 200)
        q[a : a + n] = QC + (0.03 + 0.01 * (k % 3)) * np.sin(np.pi * np.arange(n) / n) ** 2
        q[a + n : a + n + 200] = np.linspace(QC, q[a + n + 200], 200)
    tau = np.where(q > QC, KE * (q - QC) + DE * np.gradient(q, T), 0.0)
    step = 2 * np.pi / 40000
    return t, np.round(q / step) * step, tau + g.normal(0, noise, t.size)


def with_a_dead_segment(data: ContactData, seed: int = 5) -> ContactData:
    """``data`` and one more segment in which the law never pushes: below the surface, a
    torque dip in the noise (a segmentation that kept it)."""
    g = np.random.default_rng(seed)
    m = 60
    t = data.t[-1] + 0.5 + np.arange(m) * T
    return ContactData(
        np.r_[data.t, t], np.r_[data.q, np.full(m, QC - 0.02)], np.r_[data.dq, np.zeros(m)],
        np.r_[data.y, -0.01 + g.normal(0, 0.005, m)], np.r_[data.sid, np.full(m, data.n_seg)],
        data.n_seg + 1,
    )  # fmt: skip


def test_a_zero_column_is_undetermined_alone():
    g = np.random.default_rng(0)
    J = np.c_[g.normal(size=200), g.normal(size=200), np.zeros(200)]
    C = covariance(J, 2.0, 200)
    assert np.all(np.isfinite(C[:2, :2])) and np.isinf(C[2, 2])
    ref = 2.0 / 198 * np.linalg.inv(J[:, :2].T @ J[:, :2])
    np.testing.assert_allclose(C[:2, :2], ref, rtol=1e-10)


def test_the_issue_case_is_determined_and_its_intervals_cover_the_truth():
    data = with_a_dead_segment(contact_data_of(identify_contact(*presses())))
    fit = fit_kelvin_voigt(data)
    assert fit.yhat[-60:].max() == 0.0  # the law never pushes in the last segment
    assert math.isinf(fit.stds["q_c"])  # whose contact angle is therefore undetermined
    assert fit.ill_posed is None, fit.ill_posed  # was "Ke is not determined (singular ...)"
    assert abs(fit.params["Ke"] / KE - 1) < 0.03 and abs(fit.params["De"] / DE - 1) < 0.03
    u = fit_uncertainty(fit, data)
    assert u["interval_method"] == "sandwich" and u["undetermined"] == []
    for name, true in (("Ke", KE), ("De", DE)):
        lo, hi = u["intervals"][name]
        assert lo <= true <= hi and hi - lo < 0.1 * true, (name, lo, hi)
    verdict = judge("kv", fit.fit_percent, ill_posed=fit.ill_posed)
    assert verdict.good, verdict


def test_identify_contact_reports_intervals_and_nothing_undetermined():
    d = identify_contact(*presses(1)).to_dict()
    assert d["interval_method"] == "sandwich" and d["undetermined"] == []
    assert d["intervals"]["Ke"][0] <= KE <= d["intervals"]["Ke"][1]
    assert d["intervals"]["De"][0] <= DE <= d["intervals"]["De"][1]
    assert d["verdict"] == "good" and d["Ke_std"] > 0  # today's white +- kept beside


def test_an_exponent_at_its_bound_is_undetermined_and_not_good():
    t, q, tau = presses(2)
    data = contact_data_of(identify_contact(t, q, tau))
    # a law a little stiffer at first touch than n >= 0.5 allows (not binding: n = 0.5 fits it)
    y = np.where(data.q > QC, 3.0 * np.maximum(data.q - QC, 0) ** 0.45, 0.0)
    y = y + np.random.default_rng(3).normal(0, 0.005, y.size)
    d = ContactData(data.t, data.q, data.dq, y, data.sid, data.n_seg)
    fit = fit_hunt_crossley(d, kv=fit_kelvin_voigt(d))
    assert fit.params["n"] == pytest.approx(0.5)
    u = fit_uncertainty(fit, d)
    assert "n: at its bound" in u["undetermined"]
    st = u["stiffness"]  # the determined combination, k delta^(n-1) at the median depth
    assert st is not None and 0 < st["std"] < 0.05 * st["value"], st
    assert st["value"] == pytest.approx(3.0 * st["delta"] ** -0.55, rel=0.05)
    res = identify_contact(t, q, np.where(q > QC, 3.0 * np.maximum(q - QC, 0) ** 0.45, 0.0)
                           + np.random.default_rng(3).normal(0, 0.005, t.size),
                           model="hc")  # fmt: skip
    out = res.to_dict()
    assert "n: at its bound" in out["undetermined"]
    # binding here (the data ask for n < 0.5); at a bound that does not bind, ill-posed
    assert not res.verdict.good, out["verdict"]
    assert out["verdict_code"] in ("binding_bound", "ill_posed"), out["verdict"]


def exact_segments(seed: int, n_seg: int = 10, noise: float = 0.01) -> ContactData:
    """Kelvin-Voigt presses with their exact rate and white torque noise, each of a random
    depth and length (contacts that differ independently, what a bootstrap resamples)."""
    g = np.random.default_rng(seed)
    t, q, dq, y, sid = [], [], [], [], []
    for i in range(n_seg):
        n = int(g.uniform(0.3, 0.8) / T)
        w = np.pi / (n * T)
        tt = np.arange(n) * T
        d = g.uniform(0.02, 0.05) * np.sin(w * tt) ** 2
        rate = d.max() / np.sin(w * tt).max() ** 2 * w * np.sin(2 * w * tt)
        keep = KE * d + DE * rate > 0.02  # the part a segmentation finds
        t.append(tt[keep] + 2.0 * i)
        q.append(QC + d[keep])
        dq.append(rate[keep])
        y.append(KE * d[keep] + DE * rate[keep] + g.normal(0, noise, keep.sum()))
        sid.append(np.full(keep.sum(), i))
    cat = np.concatenate
    return ContactData(cat(t), cat(q), cat(dq), cat(y), cat(sid).astype(np.int64), n_seg)


def test_the_segment_bootstrap_covers_the_truth_and_says_how_it_was_made():
    # on presses(0) through identify_contact the bootstrap, [8.044, 8.081], misses the
    # 0.6 % bias that the smoothed rate leaves in Ke (it sees only how the contacts
    # differ; the sandwich, [7.82, 8.28], covers it): here the rate is exact. Measured
    # over seeds 0-19 (60 draws): the bootstrap covers Ke in 17, De in 15 of 20, the
    # sandwich 17 and 16: with ten contacts both are a little narrow. Seed 1 misses De.
    data = exact_segments(0)
    fit = fit_kelvin_voigt(data)
    u = fit_uncertainty(fit, data, method="bootstrap", n_boot=60)
    assert u["interval_method"] == "segment bootstrap (60 of 60 draws of 10 contacts)"
    s = fit_uncertainty(fit, data)
    for name, true in (("Ke", KE), ("De", DE)):
        lo, hi = u["intervals"][name]
        assert lo <= true <= hi, (name, lo, hi)
        width, ref = hi - lo, s["intervals"][name][1] - s["intervals"][name][0]
        assert 0.2 < width / ref < 5, (name, width, ref)  # the same order as the sandwich
    few = data.subset([0, 1, 2, 3])
    assert fit_uncertainty(fit_kelvin_voigt(few), few, method="bootstrap")[
        "interval_method"
    ].startswith("sandwich (a segment bootstrap needs 5 contact segments")


def test_a_jacobian_too_large_keeps_the_white_covariance_and_says_so(monkeypatch):
    import tendonarm.ident.pipeline.uncertainty as unc

    data = exact_segments(0)
    fit = fit_kelvin_voigt(data)
    monkeypatch.setattr(unc, "MAX_JACOBIAN", 10)
    u = unc.fit_uncertainty(fit, data)
    assert u["interval_method"].startswith("white residuals (a sandwich needs a ")
    lo, hi = u["intervals"]["Ke"]
    assert hi - lo == pytest.approx(2 * 1.959964 * fit.stds["Ke"], rel=1e-5)
