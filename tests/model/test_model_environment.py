"""Kelvin-Voigt environments and sensors."""

import numpy as np

import tendonarm
from tendonarm.model.environment import environment_torque
from tendonarm.model.sensors import draw_force_noise, quantize


def test_joint_contact_only_while_in_contact():
    p = tendonarm.make("arm1x2")
    env, arm = p.environment, p.arm
    assert environment_torque(env, arm, [env.q_c - 0.01], [1.0])[0] == 0.0
    q, dq = env.q_c + 0.05, -0.3
    assert np.isclose(
        environment_torque(env, arm, [q], [dq])[0], env.Ke * (q - env.q_c) + env.De * dq
    )


def test_parameter_change_at_given_time():
    env = tendonarm.EnvironmentParams(kind="joint", Ke=3.0, De=1.0, changes=((2.0, 10.0, 0.5),))
    assert env.parameters_at(1.999) == (3.0, 1.0)
    assert env.parameters_at(2.0) == (10.0, 0.5)


def test_wall_pushes_out_along_normal():
    p = tendonarm.make("arm2x6")
    env = p.environment.with_changes if False else p.environment
    arm = p.arm
    # a configuration whose end point is 1 cm inside the wall x >= 0.2
    from scipy.optimize import brentq

    from tendonarm.model.arm import end_point, end_point_jacobian

    q2 = 0.3
    q1 = brentq(lambda a: end_point(arm, [a, q2])[0] - 0.21, -1.5, 0.5)
    tau = environment_torque(env, arm, [q1, q2], [0.0, 0.0])
    J = end_point_jacobian(arm, [q1, q2])
    F_on_wall = np.array([env.Ke * 0.01, 0.0])  # the arm pushes the wall towards +x
    np.testing.assert_allclose(tau, J.T @ F_on_wall, rtol=1e-9)


def test_quantize_and_noise_are_reproducible():
    s = tendonarm.SensorParams(joint_encoder_step=1e-3, force_noise_std=0.1, force_lever=0.5)
    assert quantize(0.00149, 1e-3) == 1e-3
    a = draw_force_noise(s, 1000, 1, rng=3)
    b = draw_force_noise(s, 1000, 1, rng=3)
    c = draw_force_noise(s, 1000, 1, rng=4)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert abs(a.std() - 0.05) < 0.005


def test_compiled_kernel_equals_the_numpy_formulation():
    from tendonarm.model.arm import link_angles
    from tendonarm.model.environment import ENV_KIND_CODES, environment_torque_kernel

    rng = np.random.default_rng(0)
    for name in ("arm2x6", "arm1x2"):
        p = tendonarm.make(name)
        env, arm = p.environment, p.arm
        wall = np.array([*env.wall_point, *env.wall_normal])
        for _ in range(50):
            q = np.array(arm.q0) + rng.uniform(-1.5, 1.5, arm.n_joints)
            dq = rng.uniform(-2, 2, arm.n_joints)
            out = np.empty(arm.n_joints)
            sn, cn = np.empty(arm.n_joints), np.empty(arm.n_joints)
            link_angles(q, sn, cn)
            environment_torque_kernel(
                ENV_KIND_CODES[env.kind],
                env.joint,
                float(env.side),
                env.q_c,
                wall,
                np.array(arm.length),
                sn,
                cn,
                q,
                dq,
                env.Ke,
                env.De,
                out,
                np.empty((2, arm.n_joints)),
                0.0,
                0.0,
            )
            np.testing.assert_allclose(
                out, environment_torque(env, arm, q, dq), rtol=1e-12, atol=1e-12
            )
