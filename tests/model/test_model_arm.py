"""Arm dynamics against the seed's (A.10) and against pinocchio, an independent library."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tendonarm
from tendonarm.model import arm as A

pin = pytest.importorskip("pinocchio")

ARM2 = tendonarm.make("arm2x6").arm
GRAVITY_ARM2 = tendonarm.ArmParams(**{**ARM2.__dict__, "gravity": True})


def pinocchio_model(arm):
    """The planar chain as a pinocchio model: revolute-z joints, links along x, gravity -y."""
    model = pin.Model()
    parent = 0
    placement = pin.SE3.Identity()
    for i in range(arm.n_joints):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"j{i}")
        inertia = pin.Inertia(
            arm.mass[i],
            np.array([arm.com[i], 0.0, 0.0]),
            np.diag([1e-6, 1e-6, arm.inertia[i]]),
        )
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        parent = jid
        placement = pin.SE3(np.eye(3), np.array([arm.length[i], 0.0, 0.0]))
    model.gravity.linear = np.array([0.0, -arm.g if arm.gravity else 0.0, 0.0])
    return model


def test_mass_matrix_matches_seed_nominal_inertia():
    # Appendix B's cp.Mn is M(q) at cos(q2) = 1/sqrt(2)
    # numbers from tests/data/reference/seed_setup.json
    Mn = np.array(
        [
            [0.03536877089779413, 0.007999629250980399],
            [0.007999629250980399, 0.0034861666666666675],
        ]
    )
    np.testing.assert_allclose(A.mass_matrix(ARM2, [0.3, np.pi / 4]), Mn, rtol=1e-12)


def test_two_link_matches_appendix_a():
    """(A.10) with the errata fixed, written out by hand."""
    m1, m2 = ARM2.mass
    L1 = ARM2.length[0]
    lg1, lg2 = ARM2.com
    I1, I2 = ARM2.inertia
    q = np.array([0.4, -1.1])
    dq = np.array([0.7, 2.0])
    c2 = np.cos(q[1])
    M = np.array(
        [
            [
                m1 * lg1**2 + m2 * L1**2 + m2 * lg2**2 + I1 + I2 + 2 * m2 * L1 * lg2 * c2,
                m2 * lg2**2 + I2 + m2 * L1 * lg2 * c2,
            ],
            [m2 * lg2**2 + I2 + m2 * L1 * lg2 * c2, m2 * lg2**2 + I2],
        ]
    )
    h = np.array(
        [
            -m2 * L1 * lg2 * (2 * dq[0] + dq[1]) * dq[1] * np.sin(q[1]),
            m2 * L1 * lg2 * dq[0] ** 2 * np.sin(q[1]),
        ]
    )
    g = 9.81
    grav = np.array(
        [
            (m1 * g * lg1 + m2 * g * L1) * np.cos(q[0]) + m2 * g * lg2 * np.cos(q.sum()),
            m2 * g * lg2 * np.cos(q.sum()),
        ]
    )
    np.testing.assert_allclose(A.mass_matrix(ARM2, q), M, rtol=1e-13)
    np.testing.assert_allclose(A.bias_forces(ARM2, q, dq), h, rtol=1e-12)
    np.testing.assert_allclose(A.gravity_torque(GRAVITY_ARM2, q), grav, rtol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-np.pi, np.pi), min_size=2, max_size=2))
def test_mass_matrix_symmetric_positive_definite(q):
    M = A.mass_matrix(ARM2, q)
    np.testing.assert_allclose(M, M.T, atol=0)
    assert np.all(np.linalg.eigvalsh(M) > 0)


@pytest.mark.parametrize("n_joints", [2, 3])
def test_dynamics_match_pinocchio(n_joints):
    rng = np.random.default_rng(7)
    if n_joints == 2:
        arm = GRAVITY_ARM2
    else:
        arm = tendonarm.ArmParams(
            mass=(0.4, 0.3, 0.2),
            length=(0.3, 0.25, 0.2),
            com=(0.15, 0.1, 0.08),
            inertia=(3e-3, 2e-3, 1e-3),
            friction=(0.0, 0.0, 0.0),
            q0=(0, 0, 0),
            gravity=True,
        )
    model = pinocchio_model(arm)
    data = model.createData()
    for _ in range(20):
        q, dq, ddq = rng.uniform(-3, 3, (3, n_joints))
        M_pin = pin.crba(model, data, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        tau_pin = pin.rnea(model, data, q, dq, ddq)
        g_pin = pin.computeGeneralizedGravity(model, data, q)
        np.testing.assert_allclose(A.mass_matrix(arm, q), M_pin, atol=1e-10)
        np.testing.assert_allclose(A.gravity_torque(arm, q), g_pin, atol=1e-10)
        h_pin = tau_pin - M_pin @ ddq - g_pin
        np.testing.assert_allclose(A.bias_forces(arm, q, dq), h_pin, atol=1e-10)
        np.testing.assert_allclose(
            A.inverse_dynamics(arm, q, dq, ddq) - arm.friction * dq, tau_pin, atol=1e-10
        )


def test_end_point_jacobian_is_derivative_of_end_point():
    q = np.array([-0.6, 0.9])
    J = A.end_point_jacobian(ARM2, q)
    eps = 1e-6
    for j in range(2):
        dq = np.zeros(2)
        dq[j] = eps
        fd = (A.end_point(ARM2, q + dq) - A.end_point(ARM2, q - dq)) / (2 * eps)
        np.testing.assert_allclose(J[:, j], fd, atol=1e-9)


def test_seed_initial_end_point():
    # mp.prexy of tests/data/reference/seed_setup.json at sp.preq = (-90, 10) deg
    q0 = tendonarm.make("arm2x6").arm.q0
    np.testing.assert_allclose(
        A.end_point(ARM2, q0), [0.0347296355333861, -0.44246155060244166], rtol=1e-12
    )
