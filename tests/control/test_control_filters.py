"""Discrete filters: Tustin design against scipy / python-control / Octave, and the kernels.

The thesis's coefficients are pinned to tests/data/reference/seed_setup.json (its
Appendix B setup run in GNU Octave, c2d(..., 'tustin')).
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

import control
from tendonarm.control.filters import (
    FilterBank,
    dc_gain,
    filter_block,
    filter_chain,
    filter_chain_init,
    filter_chain_n,
    filter_init,
    filter_step,
    filter_step_all,
    filter_step_n,
    filtered_derivative,
    lowpass,
    lowpass_s,
    lowpass_sections,
    motor_loop_inverse,
    motor_loop_inverse_sections,
    motor_position_model,
    motor_velocity_model,
    pd_with_filter,
    pseudo_derivative,
    tustin,
)

T = 0.001


def assert_tf(b, a, b_ref, a_ref, tol=1e-12):
    """(b, a) agree with (b_ref, a_ref) to ``tol`` relative to the largest coefficient.

    That is the backward error of the rational function: the state-space route of
    scipy.signal.cont2discrete / python-control rounds each coefficient at the scale
    of the denominator, so a small numerator (a slow low-pass) is only accurate to
    eps * max|a| absolutely.
    """
    b, a, b_ref, a_ref = (np.asarray(v, dtype=float).ravel() for v in (b, a, b_ref, a_ref))
    assert b.shape == b_ref.shape and a.shape == a_ref.shape
    scale = max(np.abs(a_ref).max(), np.abs(b_ref).max())
    err = max(np.abs(b - b_ref).max(), np.abs(a - a_ref).max())
    assert err <= tol * scale, f"max error {err:.3g} vs scale {scale:.3g}"


def freq_response(b, a, w):
    """H(e^{j w T}) from coefficients in powers of z^-1."""
    zi = np.exp(-1j * w * T)
    return np.polyval(np.asarray(b)[::-1], zi) / np.polyval(np.asarray(a)[::-1], zi)


# continuous (num, den) used in several tests: well-conditioned for the state-space route
CASES = {
    "lowpass 2 x 500": lowpass_s(500.0, 2),
    "lowpass 3 x 300": lowpass_s(300.0, 3),
    "lowpass 4 x 150": lowpass_s(150.0, 4),
    "motor 1/(Js+D)": ([1.0], [0.00581, 0.00448]),
    "pd with filter": ([0.35 * 29.86, 1.18 * 29.86], [1.0, 29.86]),
    "lead-lag": ([2.0, 30.0, 100.0], [1.0, 70.0, 900.0]),
}


@pytest.mark.parametrize("name", list(CASES))
def test_tustin_matches_scipy_and_python_control(name):
    num, den = CASES[name]
    b, a = tustin(num, den, T)
    assert a[0] == 1.0
    bs, as_ = signal.bilinear(num, den, fs=1.0 / T)
    np.testing.assert_allclose(b, bs, rtol=1e-12)
    np.testing.assert_allclose(a, as_, rtol=1e-12)
    bc, ac, _ = signal.cont2discrete((num, den), T, method="bilinear")
    assert_tf(b, a, bc, ac)
    sysd = control.sample_system(control.tf(num, den), T, method="tustin")
    assert_tf(b, a, sysd.num[0][0], sysd.den[0][0])


def test_slow_lowpass_against_polynomial_bilinear():
    """qref: 4 x 5 rad/s at 1 kHz. scipy's cont2discrete and python-control go through a
    state-space realization and lose ~1e-5 of the tiny numerator (coefficients ~4e-11);
    scipy.signal.bilinear works on the polynomials like Octave and agrees to 1e-12."""
    num, den = lowpass_s(5.0, 4)
    b, a = lowpass(5.0, 4, T)
    bs, as_ = signal.bilinear(num, den, fs=1.0 / T)
    np.testing.assert_allclose(b, bs, rtol=1e-12)
    np.testing.assert_allclose(a, as_, rtol=1e-12)
    bt, at = tustin(num, den, T)
    np.testing.assert_allclose(bt, b, rtol=1e-12)
    np.testing.assert_allclose(at, a, rtol=1e-12)


@st.composite
def proper_tf(draw):
    n = draw(st.integers(1, 4))
    m = draw(st.integers(0, n))
    # poles above 50 rad/s: slower ones make the float64 direct form itself
    # ill-conditioned at T = 1 ms (see test_cascade_of_sections_...)
    poles = draw(st.lists(st.floats(50.0, 2000.0), min_size=n, max_size=n))
    zeros = draw(st.lists(st.floats(-2000.0, 2000.0), min_size=m, max_size=m))
    gain = draw(st.floats(0.1, 100.0))
    return gain * np.poly(zeros) if m else np.array([gain]), np.poly([-p for p in poles])


@settings(max_examples=80, deadline=None)
@given(proper_tf())
def test_tustin_is_the_warped_frequency_map(tf):
    """H_d(e^{jwT}) = H_c(j (2/T) tan(wT/2)) for the bilinear map (no prewarp).

    The slack is the forward error bound of evaluating the direct form in float64
    (Higham, *Accuracy and Stability of Numerical Algorithms*, 5.1: Horner's rule errs by
    at most gamma_n sum |c_k| |z|^k), for numerator and denominator, divided by |A(z)|:
    near a multiple zero at s = 0 (z = 1) the numerator cancels, and a fixed fraction of the
    peak gain is not a bound there (s^4/(s + 50)^4 misses 1e-10 of it by 36 %).
    """
    num, den = tf
    b, a = tustin(num, den, T)
    assert a[0] == 1.0 and b.size == a.size == den.size
    w = np.array([0.0, 1.0, 10.0, 100.0, 1000.0, 2500.0])
    s = 1j * (2.0 / T) * np.tan(w * T / 2.0)
    hc = np.polyval(num, s) / np.polyval(den, s)
    hd = freq_response(b, a, w)
    A = np.abs(np.polyval(a[::-1], np.exp(-1j * w * T)))
    gamma = a.size * np.finfo(float).eps
    bound = gamma * (np.abs(b).sum() + np.abs(hc) * np.abs(a).sum()) / A
    err = np.abs(hd - hc)
    assert np.all(err <= 1e-9 * np.abs(hc) + bound), (err, bound)


def test_tustin_frequency_map_near_a_quadruple_zero_at_dc():
    """The example hypothesis found: s^4/(s + 50)^4, the numerator cancelling at z = 1."""
    test_tustin_is_the_warped_frequency_map.hypothesis.inner_test(
        (np.poly([0.0] * 4), np.poly([-50.0] * 4))
    )


def test_seed_tustin_coefficients(seed_setup):
    """dob, rfob, qref and motor1 of seed_setup.json (Octave c2d 'tustin')."""
    ref = seed_setup
    got = {
        "dob": lowpass(500.0, 2, T),
        "rfob": lowpass(100.0, 2, T),
        "qref": lowpass(5.0, 4, T),
        "motor1": motor_velocity_model(0.00581, 0.00448, T),
    }
    for key, (b, a) in got.items():
        # Octave's own round-off on qref's 4e-11 numerator is ~4e-11 relative
        np.testing.assert_allclose(b, ref[f"{key}_num"], rtol=1e-9, err_msg=key)
        np.testing.assert_allclose(a, ref[f"{key}_den"], rtol=1e-12, err_msg=key)


def test_dc_gains():
    J, D = 0.00581, 0.00448
    assert dc_gain(*lowpass(150.0, 4, T)) == pytest.approx(1.0, rel=1e-12)
    assert dc_gain(*motor_velocity_model(J, D, T)) == pytest.approx(1.0 / D, rel=1e-12)
    assert dc_gain(*motor_loop_inverse(400.0, 150.0, T)) == pytest.approx(1.0, rel=1e-12)
    assert dc_gain(*pd_with_filter(1.18, 0.35, 29.86, T)) == pytest.approx(1.18, rel=1e-12)
    assert dc_gain(*pseudo_derivative(20.0, T)) == pytest.approx(0.0, abs=1e-12)
    assert dc_gain(*filtered_derivative(100.0, 2, T, 2)) == pytest.approx(0.0, abs=1e-9)
    assert np.isinf(dc_gain(*motor_position_model(J, D, T)))


def test_motor_models_match_python_control():
    J, D = 0.00453, 0.00350
    for (b, a), (num, den) in (
        (motor_velocity_model(J, D, T), ([1.0], [J, D])),
        (motor_position_model(J, D, T), ([1.0], [J, D, 0.0])),
    ):
        sysd = control.sample_system(control.tf(num, den), T, method="tustin")
        assert_tf(b, a, sysd.num[0][0], sysd.den[0][0])
        np.testing.assert_allclose(b, signal.bilinear(num, den, fs=1 / T)[0], rtol=1e-12)
    # the position model is the velocity model times the Tustin integrator T/2 (1+w)/(1-w)
    bv, av = motor_velocity_model(J, D, T)
    bp, ap = motor_position_model(J, D, T)
    np.testing.assert_allclose(bp, np.convolve(bv, [T / 2, T / 2]), rtol=1e-12)
    np.testing.assert_allclose(ap, np.convolve(av, [1.0, -1.0]), rtol=1e-12)


def test_motor_loop_inverse_times_loop_is_G_F():
    """(G_F / G_m) G_m = G_F: Tustin is a substitution, so it holds in discrete time too."""
    w = np.logspace(-1, np.log10(3000.0), 40)
    h = freq_response(*motor_loop_inverse(400.0, 150.0, T), w) * freq_response(
        *lowpass(400.0, 3, T), w
    )
    np.testing.assert_allclose(h, freq_response(*lowpass(150.0, 4, T), w), rtol=1e-11)
    num = 150.0**4 / 400.0**3 * np.poly([-400.0] * 3)
    b, a = motor_loop_inverse(400.0, 150.0, T)
    bs, as_ = signal.bilinear(num, lowpass_s(150.0, 4)[1], fs=1.0 / T)
    np.testing.assert_allclose(b, bs, rtol=1e-12)
    np.testing.assert_allclose(a, as_, rtol=1e-12)


def test_pd_and_derivatives_against_scipy():
    b, a = pd_with_filter(1.18, 0.35, 29.86, T)
    bs, as_ = signal.bilinear([0.35 * 29.86, 1.18 * 29.86], [1.0, 29.86], fs=1 / T)
    np.testing.assert_allclose(b, bs, rtol=1e-12)
    np.testing.assert_allclose(a, as_, rtol=1e-12)
    b, a = pseudo_derivative(20.0, T)
    # s c/(s+c): b = 2c/(2+cT) [1, -1], a = [1, -(2-cT)/(2+cT)]
    np.testing.assert_allclose(b, 40.0 / 2.02 * np.array([1.0, -1.0]), rtol=1e-14)
    np.testing.assert_allclose(a, [1.0, -1.98 / 2.02], rtol=1e-14)
    b, a = filtered_derivative(100.0, 2, T, 2)
    bs, as_ = signal.bilinear([1e4, 0.0, 0.0], [1.0, 200.0, 1e4], fs=1 / T)
    np.testing.assert_allclose(b, bs, rtol=1e-12)
    np.testing.assert_allclose(a, as_, rtol=1e-12)


def _bank():
    return FilterBank(
        [
            lowpass(5.0, 4, T),
            lowpass(100.0, 2, T),
            motor_velocity_model(0.00581, 0.00448, T),
            pd_with_filter(1.18, 0.35, 29.86, T),
            motor_loop_inverse(400.0, 150.0, T),
            (np.array([2.0, 1.0]), np.array([2.0])),  # FIR, a[0] != 1
        ],
        names=["qref", "rfob", "motor", "pd", "inverse", "fir"],
    )


def test_bank_pads_and_normalizes():
    bank = _bank()
    assert bank.b.shape == bank.a.shape == (6, 5)
    assert bank.new_state().shape == (6, 4)
    assert bank.order == 4 and len(bank) == 6
    np.testing.assert_array_equal(bank.a[:, 0], 1.0)
    np.testing.assert_array_equal(bank.b[5], [1.0, 0.5, 0, 0, 0])
    assert bank.index("pd") == 3
    with pytest.raises(KeyError, match="no filter"):
        bank.index("nope")
    np.testing.assert_allclose(bank.dc_gains()[[1, 2, 4]], [1.0, 1 / 0.00448, 1.0], rtol=1e-12)


def test_filter_step_equals_lfilter():
    bank = _bank()
    rng = np.random.default_rng(1)
    u = np.concatenate([np.ones(300), rng.normal(size=700)])
    for i in range(len(bank)):
        z = bank.new_state()
        y = np.array([filter_step(bank.b, bank.a, z, i, x) for x in u[:50]])
        y = np.concatenate([y, filter_block(bank.b, bank.a, z, i, u[50:])])
        ys = signal.lfilter(bank.b[i], bank.a[i], u)
        np.testing.assert_allclose(y, ys, rtol=1e-12, atol=1e-12 * np.abs(ys).max())
        # the state after the run is lfilter's final condition
        _, zf = signal.lfilter(bank.b[i], bank.a[i], u, zi=np.zeros(bank.order))
        np.testing.assert_allclose(z[i], zf, rtol=1e-12, atol=1e-12 * np.abs(zf).max())
    # other rows untouched by stepping row 0
    z = bank.new_state()
    filter_block(bank.b, bank.a, z, 0, u)
    assert np.all(z[1:] == 0.0)


def test_filter_step_all_equals_individual_steps():
    bank = _bank()
    rng = np.random.default_rng(2)
    z1, z2 = bank.new_state(), bank.new_state()
    out = np.empty(len(bank))
    for _ in range(20):
        u = rng.normal(size=len(bank))
        y = filter_step_all(bank.b, bank.a, z1, u, out)
        y_ref = [filter_step(bank.b, bank.a, z2, i, u[i]) for i in range(len(bank))]
        np.testing.assert_array_equal(y, y_ref)


def test_each_filter_at_its_own_order_equals_the_padded_step():
    """filter_step_n skips only exact zeros: outputs and states equal filter_step's bit for bit."""
    bank = _bank()
    assert list(bank.orders) == [
        max(np.trim_zeros(r, "b").size for r in (b, a)) - 1
        for b, a in zip(bank.b, bank.a, strict=True)
    ]
    assert bank.orders.max() == bank.order and bank.orders.min() < bank.order
    rng = np.random.default_rng(3)
    z1, z2 = bank.new_state(), bank.new_state()
    for _ in range(200):
        u = rng.normal(size=len(bank))
        for i in range(len(bank)):
            y1 = filter_step(bank.b, bank.a, z1, i, u[i])
            y2 = filter_step_n(bank.b, bank.a, z2, i, u[i], bank.orders[i])
            assert y1 == y2
        y1 = filter_chain(bank.b, bank.a, z1, 0, len(bank), u[0])
        y2 = filter_chain_n(bank.b, bank.a, z2, bank.orders, 0, len(bank), u[0])
        assert y1 == y2
    np.testing.assert_array_equal(z1, z2)


def test_filter_init_is_the_steady_state():
    bank = _bank()
    u0 = -1.5707963
    for i in range(len(bank)):
        z = bank.new_state()
        y0 = filter_init(bank.b, bank.a, z, i, u0)
        gain = dc_gain(bank.b[i], bank.a[i])
        assert y0 == pytest.approx(gain * u0, rel=1e-12)
        # scipy's lfilter_zi is the same steady state for a unit step; it solves
        # (I - A) zi = B, which for qref (row 0, sum(a) = 6e-10) is too ill-conditioned
        # to compare beyond 1e-5
        np.testing.assert_allclose(
            z[i],
            signal.lfilter_zi(bank.b[i], bank.a[i]) * u0,
            rtol=1e-5 if i == 0 else 1e-9,
            atol=1e-12 * max(1.0, np.abs(z[i]).max()),
        )
        y = filter_block(bank.b, bank.a, z, i, np.full(200, u0))
        # qref's direct form amplifies the state's round-off (drifts ~3e-9 in 200 steps);
        # lowpass_sections avoids that, see test_cascade_of_sections_...
        np.testing.assert_allclose(y, gain * u0, rtol=1e-8 if i == 0 else 1e-12)


def test_cascade_of_sections_is_the_filter_and_settles_exactly():
    """(5/(s+5))^4 as four sections equals the direct form's response, but its DC gain is
    1 to round-off where the direct form's is 1 + 4.7e-7 (ill-conditioned sum(a))."""
    b, a = lowpass(5.0, 4, T)
    assert abs(dc_gain(b, a) - 1.0) > 1e-8  # the float64 direct form is measurably off
    sections = lowpass_sections(5.0, 4, T)
    inverse = motor_loop_inverse_sections(400.0, 150.0, T)
    bank = FilterBank(sections + inverse)
    np.testing.assert_allclose(bank.dc_gains(), 1.0, rtol=0, atol=1e-13)
    u = np.ones(20000)
    z = bank.new_state()
    y = np.array([filter_chain(bank.b, bank.a, z, 0, 4, x) for x in u])
    assert abs(y[-1] - 1.0) < 1e-13
    np.testing.assert_allclose(y, signal.lfilter(b, a, u), rtol=0, atol=2e-6)
    # the inverse's sections multiply to motor_loop_inverse (compare the responses)
    w = np.logspace(0, np.log10(3000.0), 30)
    h = np.prod([freq_response(bb, aa, w) for bb, aa in inverse], axis=0)
    np.testing.assert_allclose(
        h, freq_response(*motor_loop_inverse(400.0, 150.0, T), w), rtol=1e-11
    )
    v = np.random.default_rng(4).normal(size=500)
    z = bank.new_state()
    y = np.array([filter_chain(bank.b, bank.a, z, 4, 4, x) for x in v])
    np.testing.assert_allclose(
        y,
        signal.lfilter(*motor_loop_inverse(400.0, 150.0, T), v),
        rtol=0,
        atol=1e-10 * np.abs(y).max(),
    )
    z = bank.new_state()
    assert filter_chain_init(bank.b, bank.a, z, 0, 4, 0.7) == pytest.approx(0.7, abs=1e-13)
    y = [filter_chain(bank.b, bank.a, z, 0, 4, 0.7) for _ in range(50)]
    np.testing.assert_allclose(y, 0.7, rtol=0, atol=1e-13)


def test_filter_init_refuses_an_integrator():
    bank = FilterBank([motor_position_model(0.005, 0.004, T)])
    with pytest.raises(ValueError, match="pole at z = 1"):
        filter_init(bank.b, bank.a, bank.new_state(), 0, 1.0)


def test_bad_inputs():
    with pytest.raises(ValueError, match="improper"):
        tustin([1.0, 0.0, 0.0], [1.0, 1.0], T)
    with pytest.raises(ValueError, match="sample time"):
        tustin([1.0], [1.0, 1.0], 0.0)
    with pytest.raises(ValueError, match="positive frequency"):
        lowpass(-1.0, 2, T)
    with pytest.raises(ValueError, match="order"):
        lowpass(10.0, 1.5, T)
    with pytest.raises(ValueError, match="proper"):
        motor_loop_inverse(400.0, 150.0, T, loop_order=5)
    with pytest.raises(ValueError, match="improper"):
        filtered_derivative(10.0, 1, T, 2)
    with pytest.raises(ValueError, match="non-causal"):
        FilterBank([([1.0, 1.0], [0.0, 1.0])])
    with pytest.raises(ValueError, match="unique"):
        FilterBank([lowpass(1.0, 1, T)] * 2, names=["x", "x"])


_SCRIPT = textwrap.dedent(
    """
    import sys
    import numpy as np
    from tendonarm._jit import is_compiled
    from tendonarm.control import filters as F
    assert is_compiled() == (sys.argv[2] == "1"), "NUMBA_DISABLE_JIT not honoured"
    bank = F.FilterBank([F.lowpass(5.0, 4, 1e-3), F.motor_loop_inverse(400.0, 150.0, 1e-3),
                         F.pd_with_filter(1.18, 0.35, 29.86, 1e-3)])
    u = np.random.default_rng(5).normal(size=2000)
    z = bank.new_state()
    out = [F.filter_init(bank.b, bank.a, z, 0, 0.3)]
    for i in range(len(bank)):
        out.extend(F.filter_block(bank.b, bank.a, z, i, u))
    out.extend(F.filter_step_all(bank.b, bank.a, z, u[:3], np.empty(3)))
    np.save(sys.argv[1], np.array(out))
    """
)


def test_compiled_and_plain_python_agree(tmp_path):
    """Same source, compiled (this process) and with NUMBA_DISABLE_JIT=1 (a subprocess)."""
    results = {}
    for flag, compiled in (("0", "1"), ("1", "0")):
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
        if flag == "1":
            env["NUMBA_DISABLE_JIT"] = "1"
        path = tmp_path / f"out{flag}.npy"
        proc = subprocess.run(
            [sys.executable, "-c", _SCRIPT, str(path), compiled],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 0, proc.stderr
        results[flag] = np.load(path)
    assert results["0"].shape == (1 + 3 * 2000 + 3,)
    np.testing.assert_allclose(results["0"], results["1"], rtol=1e-12, atol=1e-13)
