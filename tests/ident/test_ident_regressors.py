"""Regressors: SVF discretization, central differences, both regressions, conversions."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from tendonarm.errors import TendonarmError
from tendonarm.ident.signals import regressors as rg
from tendonarm.ident.signals import svf
from tendonarm.ident.synthetic import synthetic_contact_log

T = 1e-3


def test_central_difference_coefficients_known_orders():
    np.testing.assert_allclose(rg.central_difference_coefficients(2), [0.5])
    np.testing.assert_allclose(rg.central_difference_coefficients(4), [2 / 3, -1 / 12])
    np.testing.assert_allclose(
        rg.central_difference_coefficients(6), [3 / 4, -3 / 20, 1 / 60], rtol=1e-14
    )
    with pytest.raises(TendonarmError):
        rg.central_difference_coefficients(3)


def test_central_derivative_exact_for_polynomials_and_accurate_for_sines():
    t = np.arange(400) * T
    x = 3.0 + 2.0 * t - 5.0 * t**2 + 7.0 * t**5
    dx = 2.0 - 10.0 * t + 35.0 * t**4
    d = rg.central_derivative(x, T)
    np.testing.assert_allclose(d[8:-8], dx[8:-8], rtol=0, atol=1e-9)
    # the edges use shrinking stencils: still close
    assert np.max(np.abs(d - dx)) < 1e-3
    for f, tol in ((50.0, 1e-10), (150.0, 2e-6), (250.0, 2e-3)):
        w = 2 * math.pi * f
        tt = np.arange(2000) * T
        d = rg.central_derivative(np.sin(w * tt), T)
        err = np.max(np.abs(d[8:-8] - w * np.cos(w * tt[8:-8]))) / w
        assert err < tol, (f, err)


def test_svf_foh_is_exact_for_a_ramp():
    # F(s) = wf^2/(s+wf)^2 driven by u = t from rest: y = t - 2/wf + (2/wf + t) e^{-wf t}
    wf = 40.0
    t = np.arange(3000) * T
    out = svf.state_variable_filter(t, T, wf, "foh")  # steady state of u(0) = 0 is rest
    y = t - 2 / wf + (2 / wf + t) * np.exp(-wf * t)
    dy = 1 - np.exp(-wf * t) * (1 + wf * t)
    np.testing.assert_allclose(out[:, 0], y, atol=1e-13)
    np.testing.assert_allclose(out[:, 1], dy, atol=1e-12)


def test_svf_zoh_exact_for_a_step_and_tustin_matches_scipy_bilinear():
    wf = 25.0
    n = 2000
    u = np.ones(n)
    u[0] = 0.0  # a step held from sample 0 on (ZOH sees u[0] held over [0, T))
    out = svf.state_variable_filter(np.r_[np.ones(n)], T, wf, "zoh")
    np.testing.assert_allclose(out[:, 0], 1.0)  # steady state of a constant stays
    Phi, g0, _g1 = svf.svf_discretize(wf, T, "zoh")
    x = np.zeros(2)
    ys = [0.0]
    for _ in range(n - 1):
        x = Phi @ x + g0 * 1.0
        ys.append(x[0])
    t = np.arange(n) * T
    np.testing.assert_allclose(ys, 1 - np.exp(-wf * t) * (1 + wf * t), atol=1e-13)
    # Tustin against scipy's bilinear transform of the transfer function
    b, a = scipy.signal.bilinear([wf * wf], [1.0, 2 * wf, wf * wf], fs=1 / T)
    rng = np.random.default_rng(0)
    u = rng.normal(size=500)
    u[0] = 0.0
    ref = scipy.signal.lfilter(b, a, u)
    mine = svf.state_variable_filter(u, T, wf, "tustin")[:, 0]
    np.testing.assert_allclose(mine, ref, atol=1e-12)


def test_svf_regression_noise_free_is_exact_and_textbook_svf_is_biased_at_high_frequency():
    # noise-free, ideal encoder, excitation 100-200 Hz in a stiff environment
    Ke, De = 1000.0, 0.1
    _t, q, tau = synthetic_contact_log(
        Ke, De, snr_db=None, encoder_step=0.0, band=(100.0, 200.0), rng=1
    )
    errs = {}
    for derivative in ("central", "svf"):
        reg = rg.svf_regression(q, tau, T, 2 * math.pi * 250, derivative=derivative)
        G, y = reg.valid()
        a = np.linalg.lstsq(G, y, rcond=None)[0]
        errs[derivative] = (a[0] / Ke - 1, a[1] / De - 1)
    assert abs(errs["central"][0]) < 1e-7 and abs(errs["central"][1]) < 1e-4, errs
    # the textbook SVF derivative state: De error ~ (wT)^4, over 1 % at 200 Hz
    assert abs(errs["svf"][1]) > 0.01, errs


def test_svf_regression_with_offset_recovers_the_contact_angle():
    _t, q, tau = synthetic_contact_log(30.0, 3.8, q_c=0.2, snr_db=None, encoder_step=0.0, rng=2)
    reg = rg.svf_regression(q, tau, T, 2 * math.pi * 10, offset=True)
    G, y = reg.valid()
    a = np.linalg.lstsq(G, y, rcond=None)[0]
    Ke, De, qc = reg.to_physical(a)
    np.testing.assert_allclose([Ke, De, qc], [30.0, 3.8, 0.2], rtol=1e-6)
    assert reg.names == ("Ke", "De", "-Ke*q_c")


def test_discrete_model_is_the_exact_zoh_solution():
    """Pinned to scipy's ODE solution of De q' + Ke q = tau with tau held per sample."""
    Ke, De = 3.7819, 3.8482
    rng = np.random.default_rng(3)
    n = 60
    tau = rng.normal(1.0, 0.5, n)
    q = np.empty(n)
    q[0] = 0.1
    for k in range(n - 1):
        sol = scipy.integrate.solve_ivp(
            lambda _t, x, u=tau[k]: [(u - Ke * x[0]) / De],
            (0.0, T),
            [q[k]],
            rtol=1e-12,
            atol=1e-15,
        )
        q[k + 1] = sol.y[0, -1]
    reg = rg.discrete_regression(q, tau, T)
    a = np.linalg.lstsq(*reg.valid(), rcond=None)[0]
    np.testing.assert_allclose(a, rg.physical_to_discrete(Ke, De, T), rtol=1e-9)
    Ke_hat, De_hat, _ = reg.to_physical(a)
    np.testing.assert_allclose([Ke_hat, De_hat], [Ke, De], rtol=1e-5)


@settings(max_examples=60, deadline=None)
@given(
    Ke=st.floats(1.0, 1000.0),
    De=st.floats(0.1, 20.0),
    qc=st.floats(-1.0, 1.0),
    T_=st.sampled_from([1e-3, 5e-4, 1e-2]),
)
def test_conversions_round_trip(Ke, De, qc, T_):
    a0, b0, c = rg.physical_to_discrete(Ke, De, T_, qc)
    K2, D2, q2 = rg.discrete_to_physical(a0, b0, T_, c)
    np.testing.assert_allclose([K2, D2, q2], [Ke, De, qc], rtol=1e-8, atol=1e-12)
    alpha = rg.physical_to_svf(Ke, De, qc)
    K3, D3, q3 = rg.svf_to_physical(alpha, offset=True)
    np.testing.assert_allclose([K3, D3, q3], [Ke, De, qc], rtol=1e-12, atol=1e-15)


def test_discrete_to_physical_rejects_unphysical_parameters():
    Ke, De, _ = rg.discrete_to_physical([1.2, 0.5, -0.1, 0.9], [0.1, -0.1, 0.1, 0.1], T)
    assert np.isnan(Ke[:3]).all() and np.isnan(De[:3]).all()
    assert np.isfinite(Ke[3]) and np.isfinite(De[3])


def test_discrete_sensitivity_of_the_seed_environment():
    """docs/design.md, section 5.2: a0 = 0.99902, a 1e-5 error in a0 is a 1 % error in Ke."""
    Ke, De = 3.7819, 3.8482
    s = rg.discrete_sensitivity(Ke, De, T)
    assert round(s.a0, 5) == 0.99902
    assert s.cond_Ke_a0 == pytest.approx(s.a0 / (1 - s.a0), rel=1e-12)
    assert 1000 < s.cond_Ke_a0 < 1030
    # finite-difference check of the derivatives and of the 1 % claim
    h = 1e-9
    for da, db in ((h, 0.0), (0.0, h * s.b0)):
        K1, D1, _ = rg.discrete_to_physical(s.a0 + da, s.b0 + db, T)
        K0, D0, _ = rg.discrete_to_physical(s.a0 - da, s.b0 - db, T)
        dK = (K1 - K0) / 2
        dD = (D1 - D0) / 2
        if da:
            assert dK / da == pytest.approx(s.dKe_da0, rel=1e-5)
            assert dD / da == pytest.approx(s.dDe_da0, rel=1e-5)
        else:
            assert dK / db == pytest.approx(s.dKe_db0, rel=1e-5)
            assert dD / db == pytest.approx(s.dDe_db0, rel=1e-5)
    K, _, _ = rg.discrete_to_physical(s.a0 + 1e-5, s.b0, T)
    assert abs(K / Ke - 1) == pytest.approx(0.0102, abs=0.0005)
    assert s.a0_error_for_1pct_Ke == pytest.approx(0.01 * (1 - s.a0))


@pytest.mark.parametrize(
    ("Ke", "De", "factor"), [(3.7819, 3.8482, 3.0), (30.0, 3.8, 3.0), (1000.0, 0.1, 50.0)]
)
def test_discrete_regression_is_worse_conditioned_than_the_svf_regression(Ke, De, factor):
    """Column-scaled condition numbers of the regressor matrices (no offset).

    The discrete model's regressors q(t-1) and tau(t-1) are nearly proportional
    (tau ~ Ke q), worst for a stiff, weakly damped environment; the SVF regressors
    q_f and (s q)_f are nearly orthogonal. On top of this comes the amplification
    from a0 to Ke (test_discrete_sensitivity_of_the_seed_environment).
    """
    _t, q, tau = synthetic_contact_log(Ke, De, rng=4)
    c_disc = rg.regression_condition(rg.discrete_regression(q, tau, T).valid()[0])
    wf = 2 * math.pi * min(2 * max(Ke / De / math.pi, 1.0), 250.0)
    c_svf = rg.regression_condition(rg.svf_regression(q, tau, T, wf).valid()[0])
    print(f"Ke={Ke} De={De}: condition discrete {c_disc:.3g}, svf {c_svf:.3g}")
    assert c_svf < 1.2
    assert c_disc > factor * c_svf


@pytest.mark.parametrize("derivative", ["central", "svf"])
def test_streaming_svf_matches_the_batch_regression(derivative):
    _t, q, tau = synthetic_contact_log(30.0, 3.8, rng=5, duration=3.0)
    wf = 2 * math.pi * 20
    reg = rg.svf_regression(q, tau, T, wf, offset=True, derivative=derivative)
    s = svf.StreamingSVF(wf, T, offset=True, derivative=derivative)
    rows = []
    for qk, tk in zip(q, tau, strict=True):
        out = s.update(qk, tk)
        if out is not None:
            rows.append((*out[0], out[1]))
    rows = np.array(rows)
    d = s.delay
    assert d == (8 if derivative == "central" else 0)
    assert rows.shape[0] == q.size - 2 * d
    # row j of the stream is sample j + d of the batch; compare after both settled
    k = np.arange(600, rows.shape[0] - 10)
    np.testing.assert_allclose(rows[k, :3], reg.Gamma[k + d], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rows[k, 3], reg.y[k + d], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("method", ["foh", "zoh"])
def test_svf_discretize_closed_form_equals_the_augmented_exponential(method):
    """The written-out hold integrals against scipy's expm of the augmented matrix."""
    import scipy.linalg

    for x in np.logspace(-5, 1.2, 40):  # x = wf T
        wf = x / T
        A = np.array([[0.0, 1.0], [-wf * wf, -2.0 * wf]])
        M = np.zeros((4, 4))
        M[:2, :2] = A * T
        M[:2, 2] = [0.0, wf * wf * T]
        M[2, 3] = 1.0
        E = scipy.linalg.expm(M)
        G1, G2 = E[:2, 2], E[:2, 3]
        ref = (E[:2, :2], G1, np.zeros(2)) if method == "zoh" else (E[:2, :2], G1 - G2, G2)
        row_scale = np.array([1.0, wf])  # the second state is a derivative
        for mine, theirs in zip(svf.svf_discretize(wf, T, method), ref, strict=True):
            err = np.abs(mine - theirs) / (row_scale[:, None] if mine.ndim == 2 else row_scale)
            assert np.all(err < 1e-13), (x, mine, theirs)
        Phi, g0, g1 = svf.svf_discretize(wf, T, method)
        # a constant input keeps the steady state [u, 0]
        np.testing.assert_allclose(Phi[:, 0] + g0 + g1, [1.0, 0.0], atol=1e-13 * wf)


def test_exp_remainder_is_the_regularized_incomplete_gamma():
    import scipy.special

    for n in (1, 2, 3):
        for x in np.logspace(-8, 2, 200):
            ref = scipy.special.gammainc(n + 1, x)
            assert svf._exp_remainder(n, x) == pytest.approx(ref, rel=1e-13)


# -- the memory-lean kernels: SVF into a column, its adjoint, the blocked R factor ------------


def _svf_inputs(n=3001, seed=5):
    rng = np.random.default_rng(seed)
    Phi, g0, g1 = svf.svf_discretize(2 * math.pi * 20.0, T)
    return rng.standard_normal(n), Phi, g0, g1


def test_svf_lowpass_kernel_is_the_first_state_of_the_svf_kernel():
    u, Phi, g0, g1 = _svf_inputs()
    full = np.empty((u.size, 2))
    rg.svf_kernel(u, Phi, g0, g1, True, full)
    G = np.empty((u.size, 3))  # a strided column, as svf_regression fills it
    svf.svf_lowpass_kernel(u, Phi, g0, g1, True, G[:, 1])
    np.testing.assert_array_equal(G[:, 1], full[:, 0])
    one = np.empty(u.size)
    svf.svf_lowpass_kernel(u, Phi, g0, g1, False, one)
    rg.svf_kernel(u, Phi, g0, g1, False, full)
    np.testing.assert_array_equal(one, full[:, 0])


def test_svf_adjoint_kernel_is_the_transpose_of_the_filter():
    """Dot-product test <H z, w> = <z, H^T w> for w on the rows start:stop (as the
    covariance uses it), and H^T w equal to the reversed filter of the zero-padded w."""
    w, Phi, g0, g1 = _svf_inputs(seed=6)
    n, start, stop = w.size, 40, w.size - 17
    z = np.random.default_rng(7).standard_normal(n)
    z[0] = 0.0  # the filter from rest has no feed-through of its first sample
    Hz = np.empty((n, 2))
    rg.svf_kernel(z, Phi, g0, g1, False, Hz)
    HTw = np.empty(n)
    svf.svf_adjoint_kernel(w[start:stop], start, Phi, g0, g1, HTw)
    lhs = float(np.dot(Hz[start:stop, 0], w[start:stop]))
    assert lhs == pytest.approx(float(np.dot(z, HTw)), rel=1e-12)
    padded = np.zeros(n)
    padded[start:stop] = w[start:stop]
    buf = np.empty((n, 2))
    rg.svf_kernel(np.ascontiguousarray(padded[::-1]), Phi, g0, g1, False, buf)
    np.testing.assert_array_equal(HTw, buf[::-1, 0])


def test_r_factor_over_row_blocks_is_the_qr_of_the_whole_matrix(monkeypatch):
    rng = np.random.default_rng(8)
    G = rng.standard_normal((1003, 3)) * [1.0, 1e3, 1e-2]
    y = G @ [1.0, -2.0, 3.0] + rng.standard_normal(1003)
    scale = np.sqrt(np.sum(G**2, axis=0))
    monkeypatch.setattr(rg, "_R_BLOCK", 100)  # 11 blocks, the last of 3 rows
    R = rg.r_factor(G, scale, y)
    A = np.column_stack([G / scale, y])
    R_ref = np.linalg.qr(A, mode="r")
    np.testing.assert_allclose(np.abs(R), np.abs(R_ref), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(R.T @ R, A.T @ A, rtol=1e-10, atol=1e-10)
    # the least-squares solution from it is lstsq's
    a = np.linalg.solve(R[:3, :3], R[:3, 3]) / scale
    np.testing.assert_allclose(a, np.linalg.lstsq(G, y, rcond=None)[0], rtol=1e-10)
    assert rg.regression_condition(G) == pytest.approx(np.linalg.cond(G / scale), rel=1e-12)


def test_lean_kernels_compiled_equal_plain_python(tmp_path):
    """The same source uncompiled (NUMBA_DISABLE_JIT=1) gives the same numbers."""
    import json
    import os
    import subprocess
    import sys

    code = (
        "import json, math, numpy as np\n"
        "from tendonarm.ident.signals import svf\n"
        "u = np.random.default_rng(5).standard_normal(3001)\n"
        "Phi, g0, g1 = svf.svf_discretize(2 * math.pi * 20.0, 1e-3)\n"
        "a = np.empty(3001); svf.svf_lowpass_kernel(u, Phi, g0, g1, True, a)\n"
        "b = np.empty(3001); svf.svf_adjoint_kernel(u[40:-17], 40, Phi, g0, g1, b)\n"
        "print(json.dumps([a.tolist(), b.tolist()]))\n"
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    plain_a, plain_b = (np.array(v) for v in json.loads(done.stdout))
    u, Phi, g0, g1 = _svf_inputs()
    a, b = np.empty(u.size), np.empty(u.size)
    svf.svf_lowpass_kernel(u, Phi, g0, g1, True, a)
    svf.svf_adjoint_kernel(u[40:-17], 40, Phi, g0, g1, b)
    np.testing.assert_allclose(a, plain_a, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(b, plain_b, rtol=1e-13, atol=1e-15)
