"""The in-loop estimate judged: a settled estimate of a Kelvin-Voigt contact, a drifting one."""

from __future__ import annotations

import numpy as np
import pytest

from tendonarm.ident.diagnostics import VerdictCode
from tendonarm.ident.materials.inloop import judge_inloop

T, KE, DE, QC = 1e-3, 8.0, 2.5, 0.2


def _contact(seed=0):
    gen = np.random.default_rng(seed)
    t = np.arange(20000) * T
    q = QC + 0.03 * (1.2 + np.sin(2 * np.pi * 0.5 * t) + 0.3 * np.sin(2 * np.pi * 2.1 * t))
    dq = np.gradient(q, T)
    tau = KE * (q - QC) + DE * dq + gen.normal(0, 0.01, t.size)
    return t, q, tau


def test_a_settled_estimate_is_good_with_its_sd_from_p():
    t, q, tau = _contact()
    n = t.size
    out = judge_inloop(T, np.full(n, KE), np.full(n, DE), np.full(n, 1e-3), np.full(n, 1e-2),
                       np.ones(n), q, tau, q_c=QC, svf_cut=20.0, Tf=10.0)  # fmt: skip
    assert out["verdict"] == "good", out
    assert out["verdict_code"] == "good" and "verdict_reasons" not in out
    assert out["converged"]
    # sigma^2 is the filtered noise's variance: below the raw 0.01^2
    assert 0 < out["Ke_std"] < np.sqrt(1e-4 * 1e-3)
    assert out["fit_percent"] > 95


def test_a_drifting_estimate_is_not_converged():
    t, q, tau = _contact()
    n = t.size
    ke = np.linspace(2.0, 6.5, n)  # still rising at the end, as the arm1x2 Ke = 8 run
    out = judge_inloop(T, ke, np.full(n, DE), np.full(n, 0.29), np.full(n, 0.12), np.ones(n),
                       q, tau, q_c=QC, svf_cut=20.0, Tf=10.0)  # fmt: skip
    assert not out["converged"]
    assert out["verdict"].startswith("poor: not converged")
    assert out["verdict_code"] == VerdictCode.ONLINE_NOT_CONVERGED.value
    assert out["verdict_reason_codes"][0] == "online_not_converged"
    assert len(out["verdict_reasons"]) == len(out["verdict_reason_codes"])
    assert out["Ke"] == pytest.approx(6.5)


def test_an_estimator_that_never_updated_found_no_contact():
    t, q, tau = _contact()
    n = t.size
    out = judge_inloop(T, np.zeros(n), np.zeros(n), np.ones(n), np.ones(n), np.zeros(n),
                       q, tau, q_c=QC, svf_cut=20.0, Tf=10.0)  # fmt: skip
    assert out["Ke"] is None and out["updates"] == 0
    assert out["verdict_code"] == VerdictCode.NO_CONTACT.value
    assert out["verdict"].startswith("poor: the on-line estimator never updated")
