"""The interaction layer's pure pieces (tendonarm.control.force) against independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

import tendonarm
from tendonarm.control.filters import FilterBank, filtered_derivative, lowpass
from tendonarm.control.force import (
    PRESS_DEPTH_MARGIN,
    contact_state,
    controller_model,
    default_press_point,
    guarded_reference,
    joint_disturbance_observer,
    normal_force_from_torque,
    plant_model,
    reach_limit,
    two_link_ik,
)
from tendonarm.model.arm import end_point, end_point_jacobian, rnea_kernel
from tendonarm.model.params import as_array

ARM = tendonarm.make("arm2x6").arm
L = as_array(ARM.length)


def test_ik_round_trip_through_forward_kinematics():
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = np.array([rng.uniform(-math.pi, math.pi), rng.uniform(0.2, 2.8)])
        x, y = end_point(ARM, q)
        q1, q2 = two_link_ik(x, y, L[0], L[1], 1.0, 0.08)
        np.testing.assert_allclose(end_point(ARM, np.array([q1, q2])), (x, y), atol=1e-12)
        assert q2 > 0.0


def test_ik_holds_an_unreachable_target_at_the_margin():
    q1, q2 = two_link_ik(1.0, 0.0, L[0], L[1], 1.0, 0.08)
    assert q2 == pytest.approx(0.08)
    p = end_point(ARM, np.array([q1, q2]))
    assert np.hypot(*p) == pytest.approx(reach_limit(L, 0.08))
    assert math.atan2(p[1], p[0]) == pytest.approx(0.0, abs=1e-12)


def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = rng.uniform(-2, 2, 2)
        J = end_point_jacobian(ARM, q)
        h = 1e-6
        Jfd = np.column_stack(
            [(end_point(ARM, q + h * e) - end_point(ARM, q - h * e)) / (2 * h) for e in np.eye(2)]
        )
        np.testing.assert_allclose(J, Jfd, atol=1e-8)


def test_normal_force_is_recovered_from_its_joint_torque():
    q = np.array([-1.5, 1.3])
    J = end_point_jacobian(ARM, q)
    n = np.array([-1.0, 0.0])
    for F in (0.0, 0.3, 2.0, -1.0):
        tau_ext = -(J.T @ n) * F  # the arm presses along -n
        assert normal_force_from_torque(tau_ext, J, n[0], n[1]) == pytest.approx(F, abs=1e-12)


def test_contact_detection_has_hysteresis():
    forces = [0.0, 0.9, 1.1, 0.8, 0.6, 0.4, 0.7, 1.2]
    state, seen = 0, []
    for F in forces:
        state = contact_state(state, F, 1.0, 0.5)
        seen.append(state)
    assert seen == [0, 0, 1, 1, 1, 0, 0, 1]


def test_press_point_is_the_surface_point_nearest_the_thesiss_within_reach_of_its_depth():
    wall = np.array([0.2, -0.4, -1.0, 0.0])
    r = reach_limit(L, 0.08)
    # the thesis's (0.2, -0.4) is out of reach: the x = 0.2 surface ends at y = -0.398
    assert np.hypot(0.2, -0.4) > r and math.sqrt(r * r - 0.04) == pytest.approx(0.3977, abs=1e-4)
    for depth in (0.0, 0.002, 2.0 / 62.75):
        p = default_press_point(wall, L, 0.08, depth)
        assert p[0] == pytest.approx(0.2) and p[1] < 0.0
        deep = 0.2 + PRESS_DEPTH_MARGIN * depth  # the deepest reference, along -n = +x
        assert np.hypot(deep, p[1]) == pytest.approx(r)  # as near to y = -0.4 as that allows
    assert default_press_point(wall, L, 0.08, 2.0 / 62.75)[1] == pytest.approx(-0.3698, abs=1e-4)
    # a reachable surface point is kept as it is
    inside = default_press_point(np.array([0.2, -0.2, -1.0, 0.0]), L, 0.08, 0.03)
    np.testing.assert_allclose(inside, (0.2, -0.2))
    with pytest.raises(ValueError, match="beyond its reach"):
        default_press_point(np.array([0.5, 0.0, -1.0, 0.0]), L, 0.08, 0.0)


def test_guarded_reference_limits_the_speed_into_the_surface_then_lags_in_contact():
    wall = np.array([0.2, -0.4, -1.0, 0.0])  # penetration d = x - 0.2
    # far outside: untouched
    assert guarded_reference(wall, 0.10, -0.3, -0.2, 0, 2e-5, 0.01, 0.1) == (0.10, -0.3)
    # within the standoff, out of contact: d may grow by one step only; y is not held back
    x, y = guarded_reference(wall, 0.25, -0.3, -0.005, 0, 2e-5, 0.01, 0.1)
    assert x - 0.2 == pytest.approx(-0.005 + 2e-5) and y == -0.3
    # entering the standoff zone from far away: held at its edge
    x, _ = guarded_reference(wall, 0.25, -0.3, -0.05, 0, 2e-5, 0.01, 0.1)
    assert x - 0.2 == pytest.approx(-0.01)
    # in contact: a first-order lag, a share of the distance per period
    x, _ = guarded_reference(wall, 0.23, -0.3, 0.01, 1, 2e-5, 0.01, 0.1)
    assert x - 0.2 == pytest.approx(0.01 + 0.1 * 0.02)
    # a withdrawing reference is never held back
    assert guarded_reference(wall, 0.19, -0.3, 0.01, 1, 2e-5, 0.01, 0.1) == (0.19, -0.3)
    assert guarded_reference(wall, 0.19, -0.3, 0.01, 0, 2e-5, 0.01, 0.1) == (0.19, -0.3)


def _observer(q, f_hat, Jj, arm, cut=200.0, T=1e-3):
    """Run joint_disturbance_observer over a trajectory q (n, N), tensions f_hat (n, M)."""
    N = q.shape[1]
    bank = FilterBank(
        [filtered_derivative(cut, 3, T, 2)] * N
        + [filtered_derivative(cut, 3, T, 1)] * N
        + [lowpass(cut, 3, T)] * N,
        [f"f{i}" for i in range(3 * N)],
    )
    z = np.zeros((bank.b.shape[0], bank.b.shape[1] - 1))
    from tendonarm.control.filters import filter_init

    for j in range(N):
        filter_init(bank.b, bank.a, z, j, q[0, j])
        filter_init(bank.b, bank.a, z, N + j, q[0, j])
        filter_init(bank.b, bank.a, z, 2 * N + j, float(Jj[:, j] @ f_hat[0]))
    out = np.zeros_like(q)
    work = np.zeros((7, N))
    a, b_ = np.zeros(N), np.zeros(N)
    args = [as_array(x) for x in (arm.mass, arm.length, arm.com, arm.inertia, arm.friction)]
    for k in range(q.shape[0]):
        tau = np.zeros(N)
        joint_disturbance_observer(
            bank.b, bank.a, bank.order, z, 0, N, 2 * N, q[k], f_hat[k], Jj, *args, 0.0,
            work, a, b_, tau,
        )  # fmt: skip
        out[k] = tau
    return out


def test_observer_sees_no_disturbance_in_free_motion_and_the_contact_torque_otherwise():
    p = tendonarm.make("arm2x6")
    arm = p.arm
    Jj = p.Jj_array
    T = 1e-3
    t = np.arange(3000) * T
    w = 2 * np.pi * 0.7
    q = np.column_stack((-1.5 + 0.3 * np.sin(w * t), 1.2 + 0.2 * np.cos(w * t)))
    dq = np.column_stack((0.3 * w * np.cos(w * t), -0.2 * w * np.sin(w * t)))
    ddq = np.column_stack((-0.3 * w**2 * np.sin(w * t), -0.2 * w**2 * np.cos(w * t)))
    args = [as_array(x) for x in (arm.mass, arm.length, arm.com, arm.inertia)]
    b = as_array(arm.friction)
    tau_ext = np.column_stack((0.3 * np.ones_like(t), -0.1 * np.ones_like(t)))
    # tendon tensions that drive this motion against tau_ext (4.2, the arm's dynamics):
    # -Jj^T f = M ddq + h + b dq + tau_ext, taken with the minimum-norm f (plus a pretension)
    need = (
        np.array([rnea_kernel(q[k], dq[k], ddq[k], *args, 0.0) for k in range(t.size)])
        + b * dq
        + tau_ext
    )
    f = -need @ np.linalg.pinv(Jj) + 20.0
    assert np.allclose(-f @ Jj, need)
    tau_dis = _observer(q, f, Jj, arm)
    settled = t > 0.2
    # tau_dis = -tau_ext through the 3rd-order 200 rad/s filter: 15 ms delay on a 0.7 Hz motion
    err = tau_dis[settled] + tau_ext[settled]
    assert np.max(np.abs(err)) < 0.02 * np.max(np.abs(need))
    assert np.mean(tau_dis[settled], axis=0) == pytest.approx(-tau_ext[0], abs=2e-3)


def test_controller_model_error_is_seeded_and_scales_every_group():
    p = tendonarm.make("arm2x6")
    assert controller_model(p) is p
    a = controller_model(p.with_changes(**{"controller.model_error": 0.05}))
    b = controller_model(p.with_changes(**{"controller.model_error": 0.05}))
    c = controller_model(p.with_changes(**{"controller.model_error": 0.05}).replace(seed=7))
    assert a == b and a != c
    for group, name in (("arm", "mass"), ("arm", "inertia"), ("arm", "friction"),
                        ("motor", "inertia"), ("motor", "damping")):  # fmt: skip
        ratio = np.asarray(getattr(getattr(a, group), name)) / np.asarray(
            getattr(getattr(p, group), name)
        )
        assert np.allclose(ratio, ratio[0])  # one draw per group, as the seed's randn
        assert ratio[0] != 1.0 and abs(ratio[0] - 1.0) < 0.05 * 5
    assert a.arm.length == p.arm.length  # geometry is not perturbed (mp.La = cp.La)


def test_plant_error_perturbs_the_plant_with_its_own_draws_and_leaves_the_controller_nominal():
    from tendonarm.control.spec import controller_spec
    from tendonarm.sim.plant import plant_arrays

    p = tendonarm.make("arm2x6")
    assert plant_model(p) is p
    q = p.replace(plant_error=0.05)
    a, b = plant_model(q), plant_model(q)
    assert a == b and a != plant_model(q.replace(seed=7))
    other = controller_model(p.with_changes(**{"controller.model_error": 0.05}))
    assert a.arm.mass != other.arm.mass  # a generator of its own, not the controller's draws
    P = plant_arrays(q)
    np.testing.assert_array_equal(P.mass, np.asarray(a.arm.mass))
    np.testing.assert_array_equal(P.Jm, np.asarray(a.motor.inertia))
    for group, name in (("arm", "mass"), ("arm", "inertia"), ("arm", "friction"),
                        ("motor", "inertia"), ("motor", "damping")):  # fmt: skip
        ratio = np.asarray(getattr(getattr(a, group), name)) / np.asarray(
            getattr(getattr(p, group), name)
        )
        assert np.allclose(ratio, ratio[0]) and ratio[0] != 1.0
    # the controller is designed on the nominal values
    C, C0 = controller_spec(q).arrays, controller_spec(p).arrays
    np.testing.assert_array_equal(C.mass, C0.mass)
    np.testing.assert_array_equal(C.friction, C0.friction)
    with pytest.raises(tendonarm.ParameterError, match="plant_error"):
        p.replace(plant_error=0.6)


def test_force_reference_prefilter_is_the_seeds_4th_order_100_rads():
    from tendonarm.sim import simulate

    p = tendonarm.make(
        "arm2x6",
        **{
            "reference.kind": "hold",
            "reference.amplitude": (),
            "force.reference": 2.0,
            "force.start": 0.1,
            "controller.env_compensation": "fixed",
            "controller.Ke_hat": 1000.0,
            "controller.De_hat": 10.0,
            "duration": 0.2,
        },
    )
    with pytest.warns(RuntimeWarning, match="never detected its contact"):
        res = simulate(p)  # 0.1 s of approach: no contact yet, which the run says
    F_ref = res["F_ref"].ravel()
    k0 = 100
    sys = signal.cont2discrete(([1e8], np.poly([-100.0] * 4)), 1e-3, method="bilinear")
    _, y = signal.dlsim((sys[0].ravel(), sys[1], 1e-3), 2.0 * np.ones(100))
    np.testing.assert_allclose(F_ref[k0:], y.ravel(), atol=1e-9)
    assert np.all(F_ref[:k0] == 0.0)
