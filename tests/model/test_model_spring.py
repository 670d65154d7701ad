"""SAT spring: approximation, inverse, stiffness, slack, and the plant's hysteresis loop."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import tendonarm
from tendonarm.model.spring import (
    ExponentialSpring,
    HystereticSpring,
    backbone_energy,
    hysteresis_loop,
    hysteresis_rate_at,
    sat_force,
    sat_force_energy,
)

P = tendonarm.make("arm2x6")
APPROX = ExponentialSpring(P.controller.spring)
PLANT = HystereticSpring(P.plant_spring, P.hysteresis)


def test_stiffness_is_derivative_of_force():
    l = np.linspace(1e-4, 0.02, 50)[:, None] * np.ones(6)
    eps = 1e-8
    fd = (APPROX.force(l + eps) - APPROX.force(l - eps)) / (2 * eps)
    np.testing.assert_allclose(APPROX.stiffness(l), fd, rtol=1e-6)


def test_stiffness_affine_in_force_4_8():
    l = np.linspace(1e-4, 0.02, 20)[:, None] * np.ones(6)
    np.testing.assert_allclose(
        APPROX.stiffness(l), APPROX.stiffness_from_force(APPROX.force(l)), rtol=1e-12
    )
    # c = a2 and d = a1 a2 for a3 = -a1 (the thesis's cp.Hd relies on it)
    np.testing.assert_allclose(APPROX.d, np.array(P.controller.spring.a1) * P.controller.spring.a2)


@settings(max_examples=100, deadline=None)
@given(st.floats(0.0, 54.5))
def test_inverse_round_trips(f):
    ff = np.full(6, f)
    np.testing.assert_allclose(APPROX.force(APPROX.inverse(ff)), ff, rtol=1e-12, atol=1e-12)


def test_slack_tendon_carries_no_force():
    l = -np.linspace(0, 0.05, 11)[:, None] * np.ones(6)
    assert np.all(APPROX.force(l) == 0.0)
    assert np.all(APPROX.stiffness(l) == 0.0)
    assert np.all(PLANT.force(l, np.full(6, 3.0)) == 0.0)
    assert sat_force(-1e-3, 5.0, 187.0, -5.0) == 0.0


def test_hysteresis_loop_has_positive_area_and_differs_by_a_few_newtons():
    l_max = APPROX.inverse(np.full(6, P.f_max))
    l, f = hysteresis_loop(PLANT, l_max, n=2000, cycles=2)
    n = 2000
    # second cycle (the first starts from h = 0)
    up_l, up_f = l[2 * n : 3 * n], f[2 * n : 3 * n]
    dn_l, dn_f = l[3 * n :][::-1], f[3 * n :][::-1]
    for i in range(6):
        area = np.trapezoid(up_f[:, i] - dn_f[:, i], up_l[:, i])  # work lost per cycle [J]
        assert area > 0
    # at mid-range the plant differs from the controller's approximation by a few newtons
    mid = APPROX.inverse(np.full(6, P.f_max / 2))
    for i in range(6):
        f_up = np.interp(mid[i], up_l[:, i], up_f[:, i])
        f_dn = np.interp(mid[i], dn_l[:, i], dn_f[:, i])
        assert 2.0 < f_up - f_dn < 8.0  # loop width at mid-range [N]
        assert 1.0 < max(abs(f_up - P.f_max / 2), abs(f_dn - P.f_max / 2)) < 6.0


def test_hysteresis_disabled_gives_backbone():
    p = P.with_changes(**{"hysteresis.enabled": False})
    s = HystereticSpring(p.plant_spring, p.hysteresis)
    l, f = hysteresis_loop(s, 0.01, n=200, cycles=1)
    np.testing.assert_allclose(f, s.backbone.force(l))


@settings(deadline=None)  # the first example compiles the kernels
@given(st.floats(-0.05, 0.05))
def test_force_and_energy_from_one_exp_equal_the_separate_kernels(l):
    a1, a2, a3 = 5.0, 187.0, -5.0
    f, e = sat_force_energy(l, a1, a2, a3)
    assert f == sat_force(l, a1, a2, a3)
    assert abs(e - backbone_energy(l, a1, a2, a3)) <= 1e-15 * max(1.0, abs(e))


@settings(deadline=None)  # the first example compiles the kernels
@given(st.floats(0.0, 200.0), st.floats(-1.0, 1.0), st.floats(-10.0, 10.0))
def test_hysteresis_rate_uses_tanh_of_the_backbone_force(fb, dl, h):
    width, ratio, rate = 4.0, 0.08, 600.0
    hmax = width * np.tanh(ratio * fb / width)
    expected = rate * abs(dl) * (np.sign(dl) * hmax - h) if dl > 0 else rate * -dl * (-hmax - h)
    got = hysteresis_rate_at(fb, dl, h, width, ratio, rate)
    assert abs(got - expected) <= 1e-12 * max(1.0, abs(expected))


def test_classes_and_kernels_share_the_law():
    """The NumPy classes and the scalar kernels give the same numbers (one formula, sat_law);
    only numpy's and libm's exp may differ, by an ulp."""
    from tendonarm.model.spring import hysteresis_hmax, sat_inverse, sat_stiffness

    l = np.linspace(-0.01, 0.03, 41)
    a1, a2, a3 = P.plant_spring.a1[0], P.plant_spring.a2[0], P.plant_spring.a3[0]
    s = ExponentialSpring(P.plant_spring)
    for k, li in enumerate(l):
        assert abs(s.force(np.full(6, li))[0] - sat_force(li, a1, a2, a3)) <= 1e-13 * (1 + k)
        assert abs(s.stiffness(np.full(6, li))[0] - sat_stiffness(li, a1, a2, a3)) <= 1e-12 * (
            1 + s.stiffness(np.full(6, li))[0]
        )
        e = s.energy(np.full(6, li))[0]
        assert abs(e - backbone_energy(li, a1, a2, a3)) <= 1e-15 * max(1.0, abs(e))
    f = np.linspace(0.0, 50.0, 11)
    np.testing.assert_allclose(
        s.inverse(f[:, None] * np.ones(6))[:, 0],
        [sat_inverse(v, a1, a2, a3) for v in f],
        rtol=1e-14,
        atol=0.0,
    )
    width, ratio = PLANT.width[0], P.hysteresis.ratio
    for li in l[l > 0]:
        fb = sat_force(li, a1, a2, a3)
        got = PLANT.h_max(np.full(6, li))[0]
        assert abs(got - hysteresis_hmax(np.exp(-2 * ratio * fb / width), width)) <= 1e-15 * width
