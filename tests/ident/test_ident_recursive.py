"""RecursiveLeastSquares: against lstsq and padasip, anti-wind-up, numerics over 1e7 samples."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import padasip
import pytest

from tendonarm.errors import NumericalError, TendonarmError
from tendonarm.ident.recursive.fit import fit_recursive
from tendonarm.ident.recursive.rls import WINDUP_SCHEMES, RecursiveLeastSquares, forgetting_factor
from tendonarm.ident.signals import regressors as rg
from tendonarm.ident.synthetic import synthetic_contact_log

T = 1e-3


def _data(n=3000, n_par=2, seed=0, noise=0.05):
    rng = np.random.default_rng(seed)
    G = rng.normal(size=(n, n_par)) * np.geomspace(0.05, 10.0, n_par)
    truth = np.linspace(1000.0, 0.1, n_par)
    y = G @ truth + rng.normal(0.0, noise, n)
    return G, y, truth


def test_table_5_1_forgetting_factors():
    """Seed Table 5.1: Tf = 0.1, 1, 10 s at T = 1 ms give beta = 0.99, 0.999, 0.9999."""
    betas = [forgetting_factor(Tf, 1e-3) for Tf in (0.1, 1.0, 10.0)]
    assert [round(b, 4) for b in betas] == [0.99, 0.999, 0.9999]
    np.testing.assert_allclose(betas, np.exp(-1e-3 / np.array([0.1, 1.0, 10.0])), rtol=1e-15)
    assert RecursiveLeastSquares(2, Tf=1.0, T=1e-3).beta == betas[1]
    assert forgetting_factor(math.inf, 1e-3) == 1.0


@pytest.mark.parametrize("n_par", [2, 3])
def test_no_forgetting_and_large_P0_equals_lstsq(n_par):
    G, y, _ = _data(n_par=n_par)
    ref = np.linalg.lstsq(G, y, rcond=None)[0]
    rls = RecursiveLeastSquares(n_par, beta=1.0, P0=1e12, windup="none")
    track = rls.run(G, y)
    np.testing.assert_allclose(track.alpha_final, ref, rtol=1e-8)
    # the streaming path (plain floats for n = 2) gives the same
    rls2 = RecursiveLeastSquares(n_par, beta=1.0, P0=1e12, windup="none")
    for g, yy in zip(G, y, strict=True):
        rls2.update(g, yy)
    np.testing.assert_allclose(rls2.alpha, ref, rtol=1e-8)
    # and P is the inverse information matrix
    np.testing.assert_allclose(rls.P, np.linalg.inv(G.T @ G), rtol=1e-6)


@pytest.mark.parametrize("beta", [1.0, 0.99])
def test_equals_padasip_filter_rls(beta):
    """padasip.filters.FilterRLS(n, mu=beta, eps=1/P0): R <- (R - R x x^T R/(mu + x^T R x))/mu,
    w <- w + R x e (its w_history[k] is the weight *before* sample k)."""
    G, y, _ = _data(n=800, seed=1)
    P0 = 100.0
    f = padasip.filters.FilterRLS(2, mu=beta, eps=1.0 / P0, w="zeros")
    _, e_pa, w_hist = f.run(y, G)
    rls = RecursiveLeastSquares(2, beta=beta, P0=P0, windup="none")
    track = rls.run(G, y)
    np.testing.assert_allclose(track.alpha[:-1], w_hist[1:], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(track.alpha_final, f.w, rtol=1e-9)
    np.testing.assert_allclose(track.eps, e_pa, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(track.P_final, f.R, rtol=1e-8, atol=1e-14)


@pytest.mark.parametrize("windup", WINDUP_SCHEMES)
def test_streaming_update_equals_compiled_run(windup):
    G, y, _ = _data(n=2000, seed=2)
    G[700:900] = 0.0  # a stretch without excitation
    a = RecursiveLeastSquares(2, Tf=0.2, T=T, P0=10.0, windup=windup, P_max=50.0)
    b = RecursiveLeastSquares(2, Tf=0.2, T=T, P0=10.0, windup=windup, P_max=50.0)
    track = a.run(G, y)
    eps = [b.update(tuple(g), yy) for g, yy in zip(G, y, strict=True)]
    np.testing.assert_allclose(b.alpha, track.alpha_final, rtol=1e-12)
    np.testing.assert_allclose(b.P, track.P_final, rtol=1e-12)
    np.testing.assert_allclose(eps, track.eps, rtol=1e-12, atol=1e-12)
    assert b.skipped == track.skipped == a.skipped
    assert b.max_trace == pytest.approx(track.max_trace, rel=1e-12)


def test_conditional_updating_skips_exactly_when_gamma_P_gamma_is_small():
    G, y, _ = _data(n=1500, seed=3)
    beta = 0.995
    rls = RecursiveLeastSquares(2, beta=beta, P0=1.0, windup="conditional")
    track = rls.run(G, y)
    # replay with an independent plain-numpy RLS (6.1)-(6.4), (6.12)
    alpha = np.zeros(2)
    P = np.eye(2)
    skipped = 0
    for g, yy in zip(G, y, strict=True):
        if not g @ P @ g > 2 * (1 - beta):
            skipped += 1
            continue
        k = P @ g / (beta + g @ P @ g)
        alpha = alpha + k * (yy - g @ alpha)
        P = (np.eye(2) - np.outer(k, g)) @ P / beta
    assert track.skipped == skipped > 0
    assert (~track.updated).sum() == skipped
    np.testing.assert_allclose(track.alpha_final, alpha, rtol=1e-9)
    np.testing.assert_allclose(track.P_final, P, rtol=1e-7)


def test_directional_forgetting_is_rls_without_forgetting_at_beta_one_and_keeps_P_bounded():
    G, y, _ = _data(n=1000, seed=4)
    a = RecursiveLeastSquares(2, beta=1.0, P0=1e6, windup="directional").run(G, y)
    b = RecursiveLeastSquares(2, beta=1.0, P0=1e6, windup="none").run(G, y)
    np.testing.assert_allclose(a.alpha_final, b.alpha_final, rtol=1e-10)
    # regressors along one direction only: exponential forgetting winds P up in the
    # other direction, directional forgetting does not
    G1 = np.column_stack([np.ones(3000), np.zeros(3000)])
    y1 = 2.0 * G1[:, 0]
    d = RecursiveLeastSquares(2, beta=0.99, P0=1.0, windup="directional")
    n = RecursiveLeastSquares(2, beta=0.99, P0=1.0, windup="none")
    td = d.run(G1, y1)
    tn = n.run(G1, y1)
    assert td.max_trace <= 2.0 + 1e-12
    assert tn.P_trace[-1] > 1e12
    np.testing.assert_allclose(td.alpha_final, [2.0, 0.0], atol=1e-9)


def test_bounded_keeps_the_trace_below_P_max():
    G, y, _ = _data(n=4000, seed=5)
    G[1000:3000] = 0.0
    r = RecursiveLeastSquares(2, beta=0.99, P0=1.0, windup="bounded", P_max=5.0)
    track = r.run(G, y)
    assert track.max_trace <= 5.0 * (1 + 1e-12)
    assert track.P_trace[2999] > 4.9  # forgetting ran up to the bound, then stopped


def test_wind_up_without_excitation_raises_instead_of_passing_garbage():
    """100 s of zero regressors at beta = 0.99: P grows like 0.99^-t/T, e^1005 overflows."""
    n = 100_000
    G = np.zeros((n, 2))
    y = np.zeros(n)
    rls = RecursiveLeastSquares(2, beta=0.99, P0=1.0, windup="none")
    with pytest.raises(NumericalError, match="non-finite") as info:
        rls.run(G, y, times=np.arange(n) * T)
    assert 70.0 < info.value.time < 71.0  # 0.99^-k overflows at k = 70 600
    # the state is left as it was
    np.testing.assert_array_equal(rls.P, np.eye(2))
    assert rls.n_samples == 0
    stream = RecursiveLeastSquares(2, beta=0.99, P0=1.0, windup="none")
    with pytest.raises(NumericalError):
        for _ in range(n):
            stream.update((0.0, 0.0), 0.0)
    assert np.all(np.isfinite(stream.P))
    # the anti-wind-up schemes stay finite through the same gap
    for windup in ("conditional", "directional", "bounded"):
        r = RecursiveLeastSquares(2, beta=0.99, P0=1.0, windup=windup)
        assert r.run(G, y).max_trace <= 2.0


def test_invalid_arguments_are_user_errors():
    with pytest.raises(TendonarmError):
        RecursiveLeastSquares(2, beta=0.99, Tf=1.0, T=T)
    with pytest.raises(TendonarmError):
        RecursiveLeastSquares(2, Tf=1.0)
    with pytest.raises(TendonarmError):
        RecursiveLeastSquares(2, beta=1.5)
    with pytest.raises(TendonarmError):
        RecursiveLeastSquares(2, P0=np.array([[1.0, 2.0], [2.0, 1.0]]))
    with pytest.raises(TendonarmError):
        RecursiveLeastSquares(2, windup="magic")
    with pytest.raises(TendonarmError):
        RecursiveLeastSquares(2).run(np.zeros((3, 3)), np.zeros(3))


# --------------------------------------------------------------------------- wind-up


@pytest.fixture(scope="module")
def windup_log():
    # 10 s excited, 60 s resting in the contact (no excitation), 15 s excited again
    return synthetic_contact_log(3.7819, 3.8482, duration=85.0, quiet=((10.0, 70.0),), rng=3)


def _windup_run(log, windup):
    t, q, tau = log
    r = fit_recursive(t, q, tau, "svf-rls", Tf=1.0, windup=windup)
    tr = r.track
    trace = tr.P_diag.sum(axis=1)
    dev = np.maximum(np.abs(tr.Ke / 3.7819 - 1), np.abs(tr.De / 3.8482 - 1))
    gap = (tr.time >= 10.0) & (tr.time < 70.0)
    after = tr.time >= 70.0
    before = (tr.time > 5.0) & (tr.time < 10.0)
    return tr, trace, dev, gap, after, before


def test_conditional_updating_prevents_wind_up(windup_log):
    tr, trace, dev, gap, after, before = _windup_run(windup_log, "conditional")
    largest = float(trace[gap | after].max())
    print(
        f"conditional: largest trace of P during and after the gap {largest:.3g} "
        f"(before {trace[before].max():.3g}); largest deviation after {dev[after].max():.2e}"
    )
    assert largest < 2.0 * trace[before].max()  # P stays bounded
    assert dev[gap | after].max() < 0.005  # no jump when the excitation returns
    assert (~tr.updated[gap]).mean() > 0.99  # the gap is skipped


def test_without_anti_wind_up_P_grows_and_the_estimate_jumps(windup_log):
    _tr, trace, dev, gap, after, _ = _windup_run(windup_log, "none")
    print(f"none: largest trace {trace.max():.3g}, largest deviation {dev.max():.3g}")
    assert trace[gap].max() > 1e20  # beta^-60000 = e^60
    assert dev[gap | after].max() > 10.0  # the estimate is thrown far away
    assert dev[-1] < 0.01  # and recovers once excited long enough


@pytest.mark.parametrize("windup", ["directional", "bounded"])
def test_stronger_schemes_prevent_wind_up_too(windup_log, windup):
    tr, trace, dev, gap, after, _before = _windup_run(windup_log, windup)
    print(f"{windup}: largest trace {trace[gap | after].max():.3g}, dev {dev[after].max():.2e}")
    assert trace[gap | after].max() < 1e3
    assert dev[gap | after].max() < 0.01
    assert tr.updated.all()  # neither skips a step


# --------------------------------------------------------------------------- numerics


@pytest.mark.slow
@pytest.mark.parametrize("windup", ["conditional", "directional", "bounded"])
def test_covariance_stays_spd_over_ten_million_samples(windup):
    """beta = 0.99 over 1e7 samples: 125 cycles of 20 s excited + 60 s resting in the contact."""
    _t, q, tau = synthetic_contact_log(30.0, 3.8, duration=80.0, quiet=((20.0, 80.0),), rng=6)
    reg = rg.svf_regression(q, tau, T, 2 * math.pi * 10)
    G = np.ascontiguousarray(reg.Gamma)
    y = np.ascontiguousarray(reg.y)
    rls = RecursiveLeastSquares(2, beta=0.99, P0=1e3, windup=windup, P_max=10.0)
    n_total = 0
    traces = []
    while n_total < 10_000_000:
        track = rls.run(G, y, record=False)
        n_total += G.shape[0]
        P = rls.P
        assert np.array_equal(P, P.T)
        assert np.linalg.eigvalsh(P).min() > 0
        traces.append(np.trace(P))
    assert n_total == 10_000_000
    assert np.all(np.isfinite(traces)) and max(traces) <= 10.0
    np.testing.assert_allclose(rls.alpha, [30.0, 3.8], rtol=0.02)
    print(f"{windup}: 1e7 samples, skipped {rls.skipped}, largest trace {rls.max_trace:.3g}")
    assert track.skipped >= 0


def test_compiled_and_uncompiled_kernels_agree(tmp_path):
    G, y, _ = _data(n=500, seed=7)
    G[200:260] = 0.0
    code = (
        "import json, numpy as np\n"
        "from tendonarm.ident.recursive import RecursiveLeastSquares\n"
        "rng = np.random.default_rng(7)\n"
        f"G = np.array({G.tolist()!r}); y = np.array({y.tolist()!r})\n"
        "out = {}\n"
        "for w in ('none', 'conditional', 'directional', 'bounded'):\n"
        "    r = RecursiveLeastSquares(2, beta=0.98, P0=5.0, windup=w, P_max=20.0)\n"
        "    tr = r.run(G, y)\n"
        "    out[w] = [tr.alpha_final.tolist(), tr.P_final.tolist(), tr.skipped]\n"
        "print(json.dumps(out))\n"
    )
    script = tmp_path / "k.py"
    script.write_text(code)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    res = subprocess.run(
        [sys.executable, str(script)], env=env, capture_output=True, text=True, check=True
    )
    plain = json.loads(res.stdout)
    for w, (alpha, P, skipped) in plain.items():
        r = RecursiveLeastSquares(2, beta=0.98, P0=5.0, windup=w, P_max=20.0)
        tr = r.run(G, y)
        np.testing.assert_allclose(tr.alpha_final, alpha, rtol=1e-12)
        np.testing.assert_allclose(tr.P_final, P, rtol=1e-12)
        assert tr.skipped == skipped


@pytest.mark.parametrize(
    ("windup", "mode"), [("none", 0), ("conditional", 1), ("directional", 2), ("bounded", 3)]
)
def test_two_parameter_kernel_equals_the_general_kernel(windup, mode):
    """The scalar n = 2 kernel that run() uses is the general kernel, written out."""
    from tendonarm.ident.recursive.rls_kernels import no_detection, rls_kernel

    rng = np.random.default_rng(4)
    n = 30000
    G = rng.standard_normal((n, 2))
    G[10000:15000] *= 1e-4  # a stretch without excitation: the anti-wind-up schemes act
    y = G @ [3.4, 3.6] + 0.01 * rng.standard_normal(n)
    rls = RecursiveLeastSquares(2, beta=0.999, P0=1.0, windup=windup)
    track = rls.run(G, y)
    alpha, P = np.zeros(2), np.eye(2)
    outs = [np.empty((n, 2)), np.empty((n, 2)), np.empty(n), np.empty(n), np.zeros(n, bool)]
    status = rls_kernel(
        G, y, alpha, P, rls.beta, mode, rls.threshold, rls.P_max, True, *outs, *no_detection(2)
    )
    assert status[0] == 0
    np.testing.assert_allclose(track.alpha, outs[0], rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(track.P_diag, outs[1], rtol=1e-7, atol=1e-14)
    assert rls.skipped == status[2]
    np.testing.assert_array_equal(track.updated, outs[4])
