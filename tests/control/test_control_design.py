"""Controller design: pinned to the thesis's set-up code run in GNU Octave.

Reference: tests/data/reference/seed_setup.json (output of seed_setup.m, the set-up
part of the thesis's Appendix B), through the fixtures of tests/conftest.py.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from matplotlib.figure import Figure

import control
import tendonarm
from conftest import SEED_SHARED_KEYS
from tendonarm.control.design import design_controller, triple_pole_gains
from tendonarm.control.filters import dc_gain, filter_chain, tustin
from tendonarm.control.thesis import LOWPASS_ROLES, thesis_filters
from tendonarm.errors import ParameterError
from tendonarm.model.routing import joint_stiffness_matrix, stiffness_vector


@pytest.fixture(scope="module")
def arm2x6():
    return tendonarm.make("arm2x6")


@pytest.fixture(scope="module")
def design2x6(arm2x6):
    return design_controller(arm2x6)


@pytest.fixture(scope="module")
def thesis2x6(arm2x6, design2x6):
    return thesis_filters(arm2x6, design2x6)


def test_design_equals_the_thesis(design2x6, thesis2x6, assert_matches_seed):
    """The acceptance test of the design: seed_setup.json, quantity by quantity."""
    assert_matches_seed({**design2x6.to_dict(), **thesis2x6.to_dict()})


def test_to_dict_is_json_and_round_trips(design2x6, thesis2x6, assert_matches_seed):
    text = json.dumps({**design2x6.to_dict(), **thesis2x6.to_dict()}, allow_nan=False)
    back = json.loads(text)
    assert_matches_seed(back)
    assert {name for name, _ in SEED_SHARED_KEYS.values()} - set(LOWPASS_ROLES) - {
        "motor_model"
    } <= set(back)
    assert "filters" in back
    assert set(back["filters"]["qref"]) == {"num", "den"}


def test_nominal_inertia_is_the_seeds_closed_form(arm2x6, design2x6):
    """cp.Mn of Appendix B: (A.10) with cos q2 = 1/sqrt(2)."""
    m1, m2 = arm2x6.arm.mass
    I1, I2 = arm2x6.arm.inertia
    lg1, lg2 = arm2x6.arm.com
    L1 = arm2x6.arm.length[0]
    c2 = 1.0 / math.sqrt(2.0)
    M11 = I1 + I2 + m1 * lg1**2 + m2 * (L1**2 + lg2**2) + 2 * m2 * L1 * lg2 * c2
    M12 = I2 + m2 * lg2**2 + m2 * L1 * lg2 * c2
    M22 = I2 + m2 * lg2**2
    np.testing.assert_allclose(design2x6.Mn, [[M11, M12], [M12, M22]], rtol=1e-14)


def test_nominal_q_defaults_to_q0():
    p = tendonarm.make("arm2x6", **{"controller.nominal_q": None, "arm.q0": (0.3, 1.1)})
    d = design_controller(p)
    np.testing.assert_array_equal(d.nominal_q, [0.3, 1.1])
    p2 = tendonarm.make("arm2x6", **{"controller.nominal_q": (0.3, 1.1)})
    np.testing.assert_allclose(d.Mn, design_controller(p2).Mn, rtol=1e-15)
    assert not np.allclose(d.Mn, design_controller(tendonarm.make("arm2x6")).Mn)


def _closed_loop_den(J, b, Kp, Kd, wc):
    """Denominator of the unity feedback of (Kp + Kd s) wc/(s+wc) and 1/(J s^2 + b s)."""
    C = control.tf([Kd * wc, Kp * wc], [1.0, wc])
    G = control.tf([1.0], [J, b, 0.0])
    cl = control.feedback(C * G, 1)
    den = np.asarray(cl.den[0][0], dtype=float)
    return den / den[0]


def test_joint_gains_place_a_triple_pole(arm2x6, design2x6):
    p = arm2x6.controller.qTC
    for j in range(2):
        den = _closed_loop_den(
            design2x6.Mn[j, j],
            arm2x6.arm.friction[j],
            design2x6.joint_Kp[j],
            design2x6.joint_Kd[j],
            design2x6.joint_cut[j],
        )
        np.testing.assert_allclose(den, np.poly([-p] * 3), rtol=1e-12)


def test_motor_gains_seed_vs_exact(arm2x6, design2x6):
    """The seed's motor Kd lacks '- D': its loop is only near the triple pole at -mTC;
    exact_motor_kd=True places it exactly (docs/design.md, section 5.8)."""
    p = arm2x6.controller.mTC
    exact = design_controller(arm2x6, exact_motor_kd=True)
    assert exact.exact_motor_kd and not design2x6.exact_motor_kd
    D = np.array(arm2x6.motor.damping)
    J = np.array(arm2x6.motor.inertia)
    np.testing.assert_allclose(exact.motor_Kd, design2x6.motor_Kd - D, rtol=1e-14)
    np.testing.assert_array_equal(exact.motor_Kp, design2x6.motor_Kp)
    np.testing.assert_array_equal(exact.motor_cut, design2x6.motor_cut)
    target = np.poly([-p] * 3)
    for k in range(6):
        den = _closed_loop_den(
            J[k], D[k], exact.motor_Kp[k], exact.motor_Kd[k], exact.motor_cut[k]
        )
        np.testing.assert_allclose(den, target, rtol=1e-12)
        den_seed = _closed_loop_den(
            J[k], D[k], design2x6.motor_Kp[k], design2x6.motor_Kd[k], design2x6.motor_cut[k]
        )
        # the s^1 coefficient is off by wc D / J, about 0.2 % of 3 p^2
        rel = abs(den_seed[2] - target[2]) / target[2]
        assert rel == pytest.approx(design2x6.motor_cut[k] * D[k] / J[k] / target[2], rel=1e-9)
        assert rel > 1e-3
    _, Kd, _ = triple_pole_gains(J, D, p, exact=False)
    np.testing.assert_array_equal(Kd, design2x6.motor_Kd)


def test_stiffness_offsets_are_the_spring_law(arm2x6, design2x6):
    """z = df/dl = c f + d for f = a1 exp(a2 l) + a3; medisj is K_j at f = fmax/2."""
    sp = arm2x6.controller.spring
    a1, a2, a3 = (np.array(v) for v in (sp.a1, sp.a2, sp.a3))
    l = 0.01
    f = a1 * np.exp(a2 * l) + a3
    z = a1 * a2 * np.exp(a2 * l)  # analytic derivative
    np.testing.assert_allclose(design2x6.c * f + design2x6.d, z, rtol=1e-13)
    np.testing.assert_allclose(design2x6.d, a1 * a2, rtol=1e-15)  # a3 = -a1
    z_half = design2x6.c * design2x6.fmax / 2 + design2x6.d
    K = joint_stiffness_matrix(z_half, arm2x6.Jj_array)
    np.testing.assert_allclose(
        design2x6.medisj,
        stiffness_vector(K),
        rtol=1e-12,
        atol=1e-12 * np.abs(design2x6.medisj).max(),
    )
    np.testing.assert_array_equal(design2x6.stiffness_ref, design2x6.medisj)
    # the allocation reproduces torque and stiffness: J_a^T pinv(J_a^T) = I (full row rank)
    assert design2x6.allocation_rank == 5
    np.testing.assert_allclose(design2x6.JaT @ design2x6.pinvJaT, np.eye(5), atol=1e-12)
    np.testing.assert_allclose(design2x6.pinvJaT, np.linalg.pinv(design2x6.JaT), rtol=1e-13)


def test_general_offset_a3():
    p = tendonarm.make("arm1x2", **{"controller.spring.a3": (-4.0, -6.0)})
    d = design_controller(p)
    np.testing.assert_allclose(d.d, np.array(p.controller.spring.a2) * [4.0, 6.0], rtol=1e-15)
    assert d.fmax == pytest.approx(3.0 / 0.055)


def test_filters_roles_gains_and_continuous_forms(arm2x6, design2x6, thesis2x6):
    f = thesis2x6.filters
    roles = {*LOWPASS_ROLES, "gm_inverse", "motor_model", "velocity"}
    roles |= {f"motor_model_{k}" for k in range(1, 7)} | {f"motor_pd_{k}" for k in range(1, 7)}
    roles |= {"joint_pd_1", "joint_pd_2"}
    assert set(f) == roles == set(thesis2x6.filters_s)
    orders = {role: order for role, (_, order) in LOWPASS_ROLES.items()}
    for role, (b, a) in f.items():
        assert a[0] == 1.0 and b.shape == a.shape
        if role in orders:
            assert a.size == orders[role] + 1
            assert dc_gain(b, a) == pytest.approx(1.0, rel=1e-6)  # qref: direct form round-off
        # every discrete filter is the Tustin image of its continuous form
        bt, at = tustin(*thesis2x6.filters_s[role], arm2x6.controller.T)
        scale = max(np.abs(at).max(), np.abs(bt).max())
        assert np.abs(b - bt).max() <= 1e-12 * scale, role
        assert np.abs(a - at).max() <= 1e-12 * scale, role
    assert dc_gain(*f["gm_inverse"]) == pytest.approx(1.0, rel=1e-12)
    assert dc_gain(*f["velocity"]) == pytest.approx(0.0, abs=1e-12)
    assert dc_gain(*f["joint_pd_1"]) == pytest.approx(design2x6.joint_Kp[0], rel=1e-12)
    assert dc_gain(*f["motor_model_4"]) == pytest.approx(1 / arm2x6.motor.damping[3], rel=1e-12)
    np.testing.assert_array_equal(f["motor_model"][0], f["motor_model_1"][0])


def test_filter_sections_and_bank(thesis2x6):
    T = thesis2x6.T
    w = np.array([1.0, 10.0, 100.0, 1000.0])
    zi = np.exp(-1j * w * T)
    for role in ("qref", "gm_inverse", "velocity"):
        sections = thesis2x6.filter_sections(role)
        h = np.prod(
            [np.polyval(b[::-1], zi) / np.polyval(a[::-1], zi) for b, a in sections], axis=0
        )
        # the truth is the continuous filter at the warped frequency (2/T) tan(wT/2);
        # the sections hit it to round-off (qref's direct form only to ~5e-7)
        num, den = thesis2x6.filters_s[role]
        s = 1j * 2.0 / T * np.tan(w * T / 2.0)
        np.testing.assert_allclose(h, np.polyval(num, s) / np.polyval(den, s), rtol=1e-11)
    assert len(thesis2x6.filter_sections("qref")) == 4
    assert len(thesis2x6.filter_sections("velocity")) == 1
    bank = thesis2x6.filter_bank(["qref", "dob"])
    assert bank.names == ("qref", "dob") and bank.order == 4
    from tendonarm.control.filters import FilterBank

    chain = FilterBank(thesis2x6.filter_sections("qref"))
    z = chain.new_state()
    y = [filter_chain(chain.b, chain.a, z, 0, 4, 1.0) for _ in range(15000)]
    assert y[-1] == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(KeyError, match="no filter"):
        thesis2x6.filter_sections("nope")
    with pytest.raises(KeyError, match="no filter"):
        thesis2x6.filter_bank(["nope"])


def test_one_joint_preset():
    p = tendonarm.make("arm1x2")
    d = design_controller(p)
    f = thesis_filters(p, d)
    assert d.Mn.shape == (1, 1) and d.H.shape == (1, 2) and d.JaT.shape == (2, 2)
    assert d.Mn[0, 0] == pytest.approx(0.03536877089779413, rel=1e-12)  # = cp.Mn(1,1)
    assert d.allocation_rank == 2
    assert set(k for k in f.filters if k.startswith("joint_pd")) == {"joint_pd_1"}


def test_too_slow_triple_pole_is_refused():
    p = tendonarm.make("arm2x6", **{"controller.mTC": 0.2})  # 3 mTC < D/J ~ 0.77 rad/s
    with pytest.raises(ParameterError, match=r"mTC = 0\.2 rad/s is too slow for motor 1"):
        design_controller(p)


def test_design_is_frozen_and_readable(design2x6):
    with pytest.raises(dataclasses.FrozenInstanceError):
        design2x6.fmax = 1.0
    text = str(design2x6)
    assert text == design2x6.to_table()
    for needle in (
        "nominal inertia Mn",
        "J_a^T",
        "medisj",
        "motor PD",
        "joint PD",
        "thesis's Kd",
    ):
        assert needle in text
    assert "-0 " not in text and " -0\n" not in text


def test_plot_returns_a_labelled_figure(thesis2x6):
    fig = thesis2x6.plot()
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    assert "rad/s" in ax.get_xlabel() and ax.get_legend() is not None
    assert len(ax.lines) == len(LOWPASS_ROLES) + 1
