"""The residual the sensors explain (tendonarm.ident.diagnostics.sensor_floor), on seeded
synthetic logs with a known truth: a Kelvin-Voigt press whose low fit is the angle
sensor's, a Hunt-Crossley contact that Kelvin-Voigt does not describe, a force within
the noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tendonarm.ident import identify_contact
from tendonarm.ident.diagnostics.sensor_floor import FLOOR_MARGIN
from tendonarm.ident.offline.context import smooth_derivative
from tendonarm.ident.synthetic import synthetic_hunt_crossley_log, synthetic_press_log

STEP = 2.0 * math.pi / 40000.0  # the arm1x2 joint encoder's step [rad]
KE, DE, Q_C, NOISE = 3.78, 3.85, 0.2, 0.0049  # arm1x2's contact and torque noise


def _press(seed: int):
    return synthetic_press_log(lambda d, dd: KE * d + DE * dd, Q_C, noise_std=NOISE, rng=seed)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_kelvin_voigt_press_limited_by_the_angle_sensor_is_not_poor(seed):
    # the true law, fitted 63-79 % (100 seeds): the force hardly changes over a slow press,
    # and the rate from the quantized angle is 3 mrad/s off, times De. Before the floor
    # 100 of 100 seeds were "poor: fit < 80 %" and the least squares' Ke, De 3.6 and 4.0 %
    # low (intervals covering 56 and 47); now good, corrected for the rate's error
    # (scripts/materials_sensor_floor.py: 100 good, covering 100 and 99)
    t, q, tau, dq_true = _press(seed)
    r = identify_contact(t, q, tau, contact_angle=Q_C)
    floor = r.uncertainty["sensor_floor"]
    assert r.fit.fit_percent < 80.0
    assert r.verdict.good, r.verdict.text
    assert floor.ratio(r.fit.rms) <= FLOOR_MARGIN
    assert any(n.startswith("sensor limit: fit") for n in r.notes)
    assert any(n.startswith("Ke, De corrected for the rate's error") for n in r.notes)
    for name, true in (("Ke", KE), ("De", DE)):
        lo, hi = r.uncertainty["intervals"][name]
        assert lo <= true <= hi, (name, lo, hi)
        assert abs(r.fit.params[name] / true - 1.0) < 0.05
    # the floor's rate error against the truth: the read rate's error from the quantization
    # alone (the true rate through the same filter), over the contact
    idx = r.segmentation.index()
    f99 = floor.rate_band / 4.0
    true_filtered, _ = smooth_derivative(np.cumsum(dq_true) * 1e-3, 1e-3, f99)
    read, _ = smooth_derivative(q, 1e-3, f99)
    quant = math.sqrt(np.mean((read - true_filtered)[idx] ** 2))
    assert floor.rate_error == pytest.approx(quant, rel=0.25)
    assert floor.torque_noise == pytest.approx(NOISE, rel=0.15)


@pytest.mark.parametrize("seed", [0, 2])
def test_hunt_crossley_fitted_by_kelvin_voigt_is_still_poor(seed):
    # k 1000, n 2, lambda 1e4: Kelvin-Voigt fits 44-62 % (100 seeds), its residual 5-31x
    # the floor; all 100 poor
    t, q, tau = synthetic_hunt_crossley_log(1000.0, 2.0, 1e4, Q_C, duration=5.0,
                                            noise_std=NOISE, rng=seed)[:3]  # fmt: skip
    r = identify_contact(t, q, tau, model="kv", contact_angle=Q_C)
    floor = r.uncertainty["sensor_floor"]
    assert r.fit.fit_percent < 80.0
    assert floor.ratio(r.fit.rms) > 2 * FLOOR_MARGIN
    assert r.verdict.code.value == "low_fit", r.verdict.text
    assert any("the sensors do not excuse" in n for n in r.notes)


def test_a_force_within_the_noise_is_not_excused():
    # k 8, n 2: the contact torque is below the noise; the residual is the noise (1.03x
    # the floor) but a 5 % fit is not "what the sensors explain"
    t, q, tau = synthetic_hunt_crossley_log(8.0, 2.0, 300.0, Q_C, duration=5.0,
                                            noise_std=NOISE, rng=2)[:3]  # fmt: skip
    r = identify_contact(t, q, tau, model="kv", contact_angle=Q_C)
    assert r.fit.fit_percent < 50.0
    assert r.uncertainty["sensor_floor"].ratio(r.fit.rms) <= FLOOR_MARGIN
    assert not r.verdict.good
