"""Tendon routing (4.1), (4.2), (4.10), (4.13), (4.14).

The arm2x6 values are pinned to the thesis's own setup code run in GNU Octave:
tests/data/reference/seed_setup.json (from seed_setup.m).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import tendonarm
from tendonarm.model.routing import (
    elongation,
    extended_jacobian_T,
    joint_stiffness_matrix,
    joint_torque,
    stiffness_map,
    stiffness_vector,
)


@st.composite
def routing_case(draw):
    """A random (M, N) Jacobian of full column rank and positive stiffnesses."""
    n = draw(st.integers(1, 4))
    m = draw(st.integers(n + 1, 8))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    Jj = rng.uniform(-0.03, 0.03, size=(m, n))
    z = draw(arrays(np.float64, m, elements=st.floats(1.0, 5000.0)))
    return Jj, z


@settings(max_examples=60, deadline=None)
@given(routing_case())
def test_stiffness_matrix_is_spd_and_equals_H_z(case):
    Jj, z = case
    n = Jj.shape[1]
    if np.linalg.matrix_rank(Jj) < n or np.linalg.cond(Jj) > 1e6:
        return
    K = joint_stiffness_matrix(z, Jj)
    assert K.shape == (n, n)
    np.testing.assert_array_equal(K, K.T)
    # independent form of (4.10): sum over tendons of z_k outer(Jj_k, Jj_k)
    K_sum = sum(zk * np.outer(row, row) for zk, row in zip(z, Jj, strict=True))
    np.testing.assert_allclose(K, K_sum, rtol=1e-12, atol=1e-14 * np.abs(K_sum).max())
    assert np.linalg.eigvalsh(K).min() > 0.0
    H = stiffness_map(Jj)
    assert H.shape == (n * (n + 1) // 2, Jj.shape[0])
    s = stiffness_vector(K)
    np.testing.assert_allclose(s, H @ z, rtol=1e-12, atol=1e-14 * np.abs(s).max())


def test_stiffness_matrix_singular_when_rank_deficient():
    Jj = np.array([[0.01, 0.02], [-0.01, -0.02], [0.02, 0.04]])  # columns parallel: rank 1
    K = joint_stiffness_matrix(np.array([100.0, 200.0, 300.0]), Jj)
    assert abs(np.linalg.det(K)) < 1e-12 * np.abs(K).max() ** 2


def test_statics_and_elongation_by_hand():
    Jj = np.array([[0.017, 0.0], [-0.017, 0.0], [0.017, 0.015]])
    f = np.array([10.0, 4.0, 2.0])
    # tau_1 = -(0.017*10 - 0.017*4 + 0.017*2), tau_2 = -(0.015*2)   (4.2)
    np.testing.assert_allclose(joint_torque(f, Jj), [-0.017 * 8.0, -0.03], rtol=1e-15)
    # time-major stack
    stack = np.vstack([f, 2 * f])
    np.testing.assert_allclose(joint_torque(stack, Jj)[1], 2 * joint_torque(f, Jj), rtol=1e-15)
    q = np.array([0.3, -0.2])
    r_m = np.full(3, 0.055)
    theta = np.array([1.0, 2.0, -1.0])
    expected = 0.055 * theta + np.array([0.017 * 0.3, -0.017 * 0.3, 0.017 * 0.3 - 0.015 * 0.2])
    np.testing.assert_allclose(elongation(theta, q, r_m, Jj), expected, rtol=1e-15)


def test_statics_is_virtual_work():
    """tau_j = -Jj^T f is the adjoint of l = Jj q: tau . dq = -f . dl."""
    rng = np.random.default_rng(3)
    Jj = rng.normal(size=(6, 2)) * 0.02
    f = rng.uniform(0, 50, 6)
    dq = rng.normal(size=2)
    dl = elongation(np.zeros(6), dq, np.ones(6), Jj)
    assert joint_torque(f, Jj) @ dq == pytest.approx(-(f @ dl), rel=1e-12)


def test_initial_motor_angles_give_zero_elongation(seed_setup):
    p = tendonarm.make("arm2x6")
    l = elongation(p.theta_m0, np.array(p.arm.q0), np.array(p.motor.radius), p.Jj_array)
    np.testing.assert_allclose(l, 0.0, atol=1e-17)
    np.testing.assert_allclose(p.theta_m0, seed_setup["pretheta"], rtol=1e-12)


def test_H_and_JaT_equal_the_seed(seed_setup):
    p = tendonarm.make("arm2x6")
    H = stiffness_map(p.Jj_array)
    np.testing.assert_allclose(H, seed_setup["H"], rtol=1e-12, atol=1e-20)
    JaT = extended_jacobian_T(p.Jj_array, np.array(p.controller.spring.a2))
    assert JaT.shape == (5, 6)
    np.testing.assert_allclose(JaT, seed_setup["JaT"], rtol=1e-12, atol=1e-20)


def test_JaT_maps_tensions_to_torque_and_stiffness():
    """[tau_j; s_j - H d] = J_a^T f with z = c f + d  (4.14)."""
    rng = np.random.default_rng(7)
    Jj = rng.normal(size=(6, 2)) * 0.02
    c = rng.uniform(150, 200, 6)
    d = rng.uniform(800, 1100, 6)
    f = rng.uniform(0, 50, 6)
    z = c * f + d
    H = stiffness_map(Jj)
    s = stiffness_vector(joint_stiffness_matrix(z, Jj))
    lhs = np.concatenate([joint_torque(f, Jj), s - H @ d])
    np.testing.assert_allclose(extended_jacobian_T(Jj, c) @ f, lhs, rtol=1e-10)


def test_row_order_for_three_joints():
    Jj = np.arange(1.0, 13.0).reshape(4, 3)
    H = stiffness_map(Jj)
    pairs = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
    for t, (a, b) in enumerate(pairs):
        np.testing.assert_array_equal(H[t], Jj[:, a] * Jj[:, b])


def test_bad_shapes():
    with pytest.raises(ValueError, match="Jj"):
        stiffness_map(np.ones(3))
    with pytest.raises(ValueError, match="c must"):
        extended_jacobian_T(np.ones((3, 1)), np.ones(2))
    with pytest.raises(ValueError, match="K_j"):
        stiffness_vector(np.ones((2, 3)))
