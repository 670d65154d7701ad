"""The hysteretic laws against their analytic solutions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tendonarm.ident.materials import material_force, stiffness_at

T = 5e-4


def test_sls_ramp_and_hold_follow_the_analytic_relaxation():
    # delta = v t for t < t1, then held: x = v tau (1 - e^{-t/tau}), then x(t1) e^{-(t-t1)/tau}
    k, k_m, tau, v, t1 = 2.0, 5.0, 0.08, 0.2, 0.15
    t = np.arange(round(0.6 / T)) * T
    delta = np.where(t < t1, v * t, v * t1)
    rate = np.where(t < t1, v, 0.0)
    F = material_force("sls", {"k": k, "k_m": k_m, "tau_r": tau}, delta + 1e-12, rate, 0.0, T=T)
    x = np.where(t < t1, v * tau * (1 - np.exp(-t / tau)),
                 v * tau * (1 - math.exp(-t1 / tau)) * np.exp(-(t - t1) / tau))  # fmt: skip
    exact = k * delta + k_m * x
    # the rate of the last ramp sample is held over the step into the hold: one sample's error
    err = np.abs(F - exact)
    assert np.max(err[t < t1 - T]) < 1e-9
    assert np.max(err[t > t1 + 2 * T]) < k_m * v * T
    # relaxing towards the equilibrium spring k delta: 0.4 % of the Maxwell force left
    assert 0 < F[-1] - k * v * t1 < 0.004 * k_m * v * tau


def test_sls_is_kelvin_voigt_for_a_short_relaxation_time():
    t = np.arange(4000) * T
    w = 2 * math.pi * 1.0
    delta = 0.02 * (1.2 + np.sin(w * t))
    rate = 0.02 * w * np.cos(w * t)
    k, k_m, tau = 3.0, 200.0, 1e-3
    F = material_force("sls", {"k": k, "k_m": k_m, "tau_r": tau}, delta, rate, 0.0, T=T)
    kv = k * delta + k_m * tau * rate
    tail = t > 0.05
    assert np.max(np.abs(F[tail] - kv[tail])) < 0.01 * np.max(kv)


def test_hcu_loads_on_hunt_crossley_and_unloads_to_its_permanent_set():
    k, n, rho, m = 20.0, 1.5, 0.4, 2.0
    up = np.linspace(0.0, 0.05, 500)
    down = np.linspace(0.05, 0.0, 500)[1:]
    again = np.linspace(0.0, 0.05, 500)[1:]
    delta = np.concatenate((up, down, again))
    params = {"k": k, "n": n, "lambda": 0.0, "rho": rho, "m": m}
    F = material_force("hcu", params, delta, np.zeros_like(delta), 0.0, T=T)
    assert np.allclose(F[:500], k * up**n)
    d_r = rho * 0.05
    unload = k * 0.05**n * np.clip((down - d_r) / (0.05 - d_r), 0, 1) ** m
    assert np.allclose(F[500:999], unload)
    assert np.all(F[500:999][down <= d_r] == 0.0)
    # reloading below the deepest penetration retraces the unloading branch
    assert np.allclose(F[999:], k * 0.05**n * np.clip((again - d_r) / (0.05 - d_r), 0, 1) ** m)


def test_stiffness_at_is_the_loading_secant():
    p = {"k": 20.0, "n": 1.5, "lambda": 0.0, "rho": 0.4, "m": 2.0}
    assert stiffness_at("hcu", p, 0.04) == pytest.approx(20.0 * 0.04**1.5 / 0.04)
    assert stiffness_at("sls", {"k": 3.0, "k_m": 1.0, "tau_r": 0.1}, 0.04) == 3.0


def test_zhc_is_a_power_law_zener_plus_the_sensors_inertia():
    # delta = v t, then held: F = k delta^n + k_m x (x as the standard linear solid's),
    # read with J_s times the acceleration, which a constant rate does not have
    k, n, k_m, tau, J_s, v, t1 = 8.0, 1.4, 5.0, 0.08, 4e-4, 0.2, 0.15
    t = np.arange(round(0.6 / T)) * T
    delta = np.where(t < t1, v * t, v * t1) + 1e-12
    rate = np.where(t < t1, v, 0.0)
    params = {"k": k, "n": n, "k_m": k_m, "tau_r": tau, "J_s": 0.0}
    F = material_force("zhc", params, delta, rate, 0.0, T=T)
    sls = material_force("sls", {"k": 0.0, "k_m": k_m, "tau_r": tau}, delta, rate, 0.0, T=T)
    assert np.allclose(F, k * delta**n + sls, rtol=1e-12, atol=1e-15)
    # the inertia term: a sinusoidal rate w A cos(w t) reads -J_s w^2 A sin(w t) on top
    w, A = 2 * math.pi * 3.0, 0.01
    delta = 0.03 + A * np.sin(w * t)
    rate = w * A * np.cos(w * t)
    F0 = material_force("zhc", params, delta, rate, 0.0, T=T)
    F1 = material_force("zhc", dict(params, J_s=J_s), delta, rate, 0.0, T=T)
    inner = slice(1, -1)  # np.gradient is one-sided at the ends
    exact = -J_s * w**2 * A * np.sin(w * t)
    assert np.max(np.abs((F1 - F0 - exact)[inner])) < 1e-3 * J_s * w**2 * A
    # out of contact the sensor still reads the inertia, and nothing else
    away = material_force("zhc", dict(params, J_s=J_s), delta - 1.0, rate, 0.0, T=T)
    assert np.max(np.abs((away - exact)[inner])) < 1e-3 * J_s * w**2 * A
    assert stiffness_at("zhc", params, 0.04) == pytest.approx(k * 0.04 ** (n - 1))
