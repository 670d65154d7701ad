"""Tests of tendonarm.ident.signals.excitation: LFG, C rand() LCG, white noise, PRBS, multisine."""

from __future__ import annotations

import ctypes
import ctypes.util
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from tendonarm.errors import TendonarmError
from tendonarm.ident.signals.excitation import PRBS_TAPS, multisine, prbs, white_noise
from tendonarm.ident.signals.generators import CRandLCG, LaggedFibonacciGenerator

# --------------------------------------------------------------------------- LFG


def test_lfg_hand_computed_small_case():
    # lags (j, k) = (2, 5), m = 16, F_{-5..-1} = 1, 2, 3, 4, 5; F_n = F_{n-2} + F_{n-5} mod 16:
    # 4+1=5, 5+2=7, 5+3=8, 7+4=11, 8+5=13, 11+5=16->0, 13+7=20->4, 0+8=8, 4+11=15, 8+13=21->5
    g = LaggedFibonacciGenerator(state=[1, 2, 3, 4, 5], lags=(2, 5), modulus=16)
    assert g.integers(10).tolist() == [5, 7, 8, 11, 13, 0, 4, 8, 15, 5]
    assert g.state.tolist() == [0, 4, 8, 15, 5]


def test_lfg_recurrence_holds_on_outputs_across_calls():
    g = LaggedFibonacciGenerator(7)
    s0 = g.state
    out = np.concatenate([g.integers(100), g.integers(1), g.integers(3000)])
    F = np.concatenate([s0, out]).astype(object)  # Python ints: no overflow question
    j, k, m = 24, 55, 2**32
    assert all(F[n] == (F[n - j] + F[n - k]) % m for n in range(k, F.size))
    assert out.min() >= 0 and out.max() < m


@pytest.mark.parametrize(("modulus", "period"), [(16, 31 * 8), (2, 31), (8, 31 * 4)])
def test_lfg_period_matches_theory(modulus, period):
    # x^5 + x^2 + 1 is primitive mod 2: period 2^(e-1) (2^k - 1) for m = 2^e, one odd word.
    g = LaggedFibonacciGenerator(state=[1, 0, 0, 0, 0], lags=(2, 5), modulus=modulus)
    x = g.integers(3 * period)
    assert np.array_equal(x[period : 2 * period], x[:period])
    divisors = [d for d in range(1, period) if period % d == 0]
    assert all(not np.array_equal(x[d : d + period], x[:period]) for d in divisors)


def test_lfg_determinism_and_seeds():
    a = LaggedFibonacciGenerator(42).integers(1000)
    b = LaggedFibonacciGenerator(42).integers(1000)
    c = LaggedFibonacciGenerator(43).integers(1000)
    d = LaggedFibonacciGenerator(np.random.default_rng(42)).integers(1000)
    assert np.array_equal(a, b)
    assert np.array_equal(a, d)
    assert np.mean(a == c) < 0.01
    g = LaggedFibonacciGenerator(5)
    g.integers(123)
    twin = LaggedFibonacciGenerator(state=g.state)
    assert np.array_equal(g.integers(500), twin.integers(500))


def test_lfg_uniform_and_normal_moments():
    n = 200_000
    g = LaggedFibonacciGenerator(2024)
    u = g.uniform(n)
    assert u.min() >= 0.0 and u.max() < 1.0
    # mean 1/2 +- 4 sigma, sigma^2 = 1/(12 n); var(s^2) = (mu4 - sigma^4)/n, mu4 = 1/80
    assert abs(u.mean() - 0.5) < 4 * np.sqrt(1 / 12 / n)
    assert abs(u.var() - 1 / 12) < 4 * np.sqrt((1 / 80 - 1 / 144) / n)
    assert stats.kstest(u, "uniform").pvalue > 1e-3
    z = g.normal(n)
    assert abs(z.mean()) < 4 / np.sqrt(n)
    assert abs(z.var() - 1) < 4 * np.sqrt(2 / n)
    assert stats.kstest(z, "norm").pvalue > 1e-3
    assert g.normal(7).shape == (7,)


def test_lfg_rejects_bad_parameters():
    with pytest.raises(TendonarmError, match="0 < j < k"):
        LaggedFibonacciGenerator(lags=(5, 5))
    with pytest.raises(TendonarmError, match="odd"):
        LaggedFibonacciGenerator(state=[2, 4, 6, 8, 0], lags=(2, 5), modulus=16)
    with pytest.raises(TendonarmError, match="k = 5"):
        LaggedFibonacciGenerator(state=[1, 2], lags=(2, 5), modulus=16)
    with pytest.raises(TendonarmError):
        LaggedFibonacciGenerator(1).integers(-1)


# --------------------------------------------------------------------------- C rand()


def _ansi_rand(seed: int, n: int) -> list[int]:
    """The C standard's example rand(), with a 32-bit unsigned long, in Python ints."""
    nxt = seed % 2**32
    out = []
    for _ in range(n):
        nxt = (nxt * 1103515245 + 12345) % 2**32
        out.append((nxt // 65536) % 32768)
    return out


def _type0_states(seed: int, n: int) -> list[int]:
    """glibc TYPE_0: state = (state * 1103515245 + 12345) & 0x7fffffff."""
    s = seed % 2**32
    out = []
    for _ in range(n):
        s = (s * 1103515245 + 12345) & 0x7FFFFFFF
        out.append(s)
    return out


@pytest.mark.parametrize("seed", [1, 12345, 2**32 - 1, 0])
def test_crand_matches_ansi_c_example(seed):
    assert CRandLCG(seed).integers(50).tolist() == _ansi_rand(seed, 50)


def test_crand_known_first_outputs_after_srand_1():
    c = CRandLCG(1)
    assert [c.rand() for _ in range(5)] == [16838, 5758, 10113, 17515, 31051]
    c.srand(1)
    assert c.rand() == 16838
    assert c.rand_max == 32767
    u = CRandLCG(1).uniform(3)
    assert np.allclose(u, np.array(_ansi_rand(1, 3)) / 32768.0)


@pytest.mark.parametrize("bits", [1, 4, 8, 31])
def test_crand_lowbits_are_the_low_bits_of_type0_state(bits):
    states = _type0_states(99, 300)
    got = CRandLCG(99, lowbits=bits).integers(300).tolist()
    assert got == [s & ((1 << bits) - 1) for s in states]


@pytest.mark.parametrize("bits", [1, 2, 3, 5, 8])
def test_crand_lowbits_period_is_2_to_the_bits(bits):
    P = 2**bits
    x = CRandLCG(3, lowbits=bits).integers(3 * P)
    assert np.array_equal(x[P : 2 * P], x[:P])
    assert not np.array_equal(x[P // 2 : P // 2 + P], x[:P])  # not a divisor period
    assert sorted(x[:P].tolist()) == list(range(P))  # full-period LCG mod 2^bits
    if bits == 1:
        assert x[:6].tolist() in ([0, 1, 0, 1, 0, 1], [1, 0, 1, 0, 1, 0])


def test_crand_lowbits_true_is_rand_mod_16():
    assert CRandLCG(5, lowbits=True).rand_max == 15
    with pytest.raises(TendonarmError):
        CRandLCG(1, lowbits=40)
    with pytest.raises(TendonarmError):
        CRandLCG(1.5)


def _glibc():
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    try:
        libc = ctypes.CDLL(name)
        libc.initstate.restype = ctypes.c_void_p
        libc.initstate.argtypes = [ctypes.c_uint, ctypes.c_char_p, ctypes.c_size_t]
        libc.setstate.restype = ctypes.c_void_p
        libc.setstate.argtypes = [ctypes.c_void_p]
        libc.random.restype = ctypes.c_long
    except (OSError, AttributeError):
        return None
    return libc


def test_crand_type0_against_the_real_glibc():
    libc = _glibc()
    if libc is None or not sys.platform.startswith("linux"):
        pytest.skip("glibc's initstate/random not available (optional independent reference)")
    buf = ctypes.create_string_buffer(8)  # 8 bytes of state select glibc's TYPE_0 LCG
    old = libc.initstate(1, buf, 8)
    try:
        ref = [libc.random() for _ in range(20)]
    finally:
        libc.setstate(old)  # give the process its previous random() state back
    if ref[0] != 1103527590:
        pytest.skip("this libc's random() is not glibc's TYPE_0")
    assert CRandLCG(1, lowbits=31).integers(20).tolist() == ref
    assert CRandLCG(1, lowbits=4).integers(20).tolist() == [r % 16 for r in ref]


# --------------------------------------------------------------------------- white noise


@pytest.mark.parametrize("generator", ["lfg", "lcg", "numpy"])
@pytest.mark.parametrize("kind", ["uniform", "gaussian"])
def test_white_noise_zero_mean_unit_variance(generator, kind):
    n = 100_000
    x = white_noise(n, kind, generator, rng=11)
    assert x.shape == (n,)
    kurt = 1.8 if kind == "uniform" else 3.0  # var(s^2) = (kurt - 1)/n
    assert abs(x.mean()) < 4 / np.sqrt(n)
    assert abs(x.var() - 1) < 4 * np.sqrt((kurt - 1) / n)
    y = white_noise(n, kind, generator, std=2.5, rng=11)
    assert np.allclose(y, 2.5 * x)
    assert np.array_equal(x, white_noise(n, kind, generator, rng=11))
    assert not np.array_equal(x, white_noise(n, kind, generator, rng=12))


def test_white_noise_uniform_standardization_is_exact_for_the_grid():
    # lowbits=2: levels {0,1,2,3}/4 -> standardized to (k - 1.5)/sqrt(1.25), exactly
    g = CRandLCG(1, lowbits=2)
    k = CRandLCG(1, lowbits=2).integers(8)
    x = white_noise(8, "uniform", g)
    assert np.allclose(x, (k - 1.5) / np.sqrt(1.25))
    assert np.isclose(np.mean((np.arange(4) - 1.5) / np.sqrt(1.25)), 0.0)


def test_white_noise_lcg_seed_is_the_srand_argument():
    x = white_noise(10, "uniform", "lcg", rng=1)
    u = np.array(_ansi_rand(1, 10)) / 32768.0
    assert np.allclose(x, (u - 32767 / 65536) / np.sqrt((32768**2 - 1) / (12 * 32768**2)))


def test_white_noise_uses_and_advances_a_given_generator():
    g = LaggedFibonacciGenerator(3)
    a = white_noise(100, "gaussian", g)
    b = white_noise(100, "gaussian", g)
    ref = LaggedFibonacciGenerator(3)
    assert np.allclose(a, ref.normal(100))
    assert np.allclose(b, ref.normal(100))


def test_white_noise_rejects_bad_arguments():
    with pytest.raises(TendonarmError, match="generator"):
        white_noise(10, generator="mersenne")
    with pytest.raises(TendonarmError, match="kind"):
        white_noise(10, kind="pink")
    with pytest.raises(TendonarmError, match="std"):
        white_noise(10, std=0.0)


# --------------------------------------------------------------------------- PRBS


def _gf2_mulmod(a: int, b: int, p: int, n: int) -> int:
    r = 0
    while b:
        if b & 1:
            r ^= a
        b >>= 1
        a <<= 1
        if a >> n & 1:
            a ^= p
    return r


def _gf2_powmod(e: int, p: int, n: int) -> int:
    result, base = 1, 2  # the polynomial "x"
    while e:
        if e & 1:
            result = _gf2_mulmod(result, base, p, n)
        base = _gf2_mulmod(base, base, p, n)
        e >>= 1
    return result


def _prime_factors(v: int) -> set[int]:
    out, d = set(), 2
    while d * d <= v:
        while v % d == 0:
            out.add(d)
            v //= d
        d += 1
    if v > 1:
        out.add(v)
    return out


@pytest.mark.parametrize("order", sorted(PRBS_TAPS))
def test_prbs_taps_are_primitive_polynomials(order):
    # x has multiplicative order 2^n - 1 modulo p(x) = x^n + sum x^t + 1 over GF(2)
    p = 1
    for t in PRBS_TAPS[order]:
        p |= 1 << t
    P = 2**order - 1
    assert _gf2_powmod(P, p, order) == 1
    assert all(_gf2_powmod(P // q, p, order) != 1 for q in _prime_factors(P))


@pytest.mark.parametrize("order", [2, 3, 4, 5, 7, 8, 10, 12, 16])
def test_prbs_is_an_m_sequence(order):
    P = 2**order - 1
    x = prbs(2 * P, order=order, amplitude=1.0, rng=order)
    assert set(np.unique(x).tolist()) == {-1.0, 1.0}
    assert np.array_equal(x[P:], x[:P])
    assert np.sum(x[:P] > 0) == 2 ** (order - 1)  # balance: one more +1 than -1
    # circular autocorrelation: P at lag 0, -1 at every other lag (implies period P exactly)
    X = np.fft.fft(x[:P])
    acf = np.real(np.fft.ifft(X * np.conj(X)))
    assert np.isclose(acf[0], P)
    assert np.allclose(acf[1:], -1.0, atol=1e-6)


def test_prbs_hold_amplitude_and_seed():
    x = prbs(40, order=5, amplitude=0.3, hold=4, state=1)
    bits = prbs(10, order=5, amplitude=0.3, state=1)
    assert np.allclose(x, np.repeat(bits, 4))
    assert set(np.abs(x).round(12).tolist()) == {0.3}
    assert np.array_equal(prbs(100, order=9, rng=1), prbs(100, order=9, rng=1))
    with pytest.raises(TendonarmError):
        prbs(10, order=40)
    with pytest.raises(TendonarmError):
        prbs(10, order=4, state=0)


# --------------------------------------------------------------------------- multisine


def test_multisine_energy_only_at_the_given_frequencies():
    n, T = 1000, 1e-3
    bins = [3, 17, 50, 123]
    f = np.array(bins) / (n * T)  # on the DFT grid of the n samples
    u = multisine(n, T, f, amplitudes=[1.0, 0.5, 2.0, 0.1], rng=4)
    X = np.abs(np.fft.rfft(u)) / (n / 2)
    assert np.allclose(X[bins], [1.0, 0.5, 2.0, 0.1])
    others = np.delete(X, bins)
    assert np.max(others) < 1e-10


def test_multisine_phases_and_crest_factor():
    n, T, K = 4096, 1e-3, 32
    f = np.arange(1, K + 1) / (n * T)
    crest = {}
    for ph in ("zero", "schroeder"):
        u = multisine(n, T, f, phases=ph)
        crest[ph] = np.max(np.abs(u)) / np.sqrt(np.mean(u**2))
    assert np.isclose(crest["zero"], np.sqrt(2 * K))  # all cosines peak together at t = 0
    assert crest["schroeder"] < 2.0
    a = multisine(n, T, f, rng=1)
    assert np.array_equal(a, multisine(n, T, f, rng=1))
    assert not np.allclose(a, multisine(n, T, f, rng=2))
    assert np.isclose(np.sqrt(np.mean(multisine(n, T, f, rms=0.2, rng=1) ** 2)), 0.2)
    with pytest.raises(TendonarmError, match="Nyquist"):
        multisine(n, T, [600.0])


# --------------------------------------------------------------------------- compiled vs plain


_SNIPPET = """
import json, numpy as np
from tendonarm.ident.signals import LaggedFibonacciGenerator, CRandLCG, prbs
print(json.dumps({
    "lfg": LaggedFibonacciGenerator(9).integers(400).tolist(),
    "lcg": CRandLCG(9).integers(400).tolist(),
    "low": CRandLCG(9, lowbits=5).integers(50).tolist(),
    "prbs": prbs(300, order=11, rng=9).tolist(),
}))
"""


def test_kernels_give_the_same_numbers_uncompiled():
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run(
        [sys.executable, "-c", _SNIPPET], env=env, capture_output=True, text=True, check=True
    )
    plain = json.loads(out.stdout)
    assert plain["lfg"] == LaggedFibonacciGenerator(9).integers(400).tolist()
    assert plain["lcg"] == CRandLCG(9).integers(400).tolist()
    assert plain["low"] == CRandLCG(9, lowbits=5).integers(50).tolist()
    assert plain["prbs"] == prbs(300, order=11, rng=9).tolist()
