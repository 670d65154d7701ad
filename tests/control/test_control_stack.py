"""The layered controller in closed loop (issue: DOB, RFOB, stiffness, joint tracking)."""

import numpy as np
import pytest
from scipy.signal import lfilter

import tendonarm
from tendonarm.control.design import design_controller
from tendonarm.control.spec import controller_spec
from tendonarm.sim import simulate

SETTLE = 1.0  # [s] transients excluded from the RMS figures


def tracking_scenario(**changes):
    """arm2x6 in free space, joints on slow sines, stiffness command swinging +-40 % at 0.5 Hz."""
    p = tendonarm.make("arm2x6").with_changes(
        **{
            "environment.kind": "none",
            "reference.kind": "sine",
            "reference.amplitude": (0.3, 0.2),
            "reference.period": 4.0,
            "reference.stiffness_amplitude": 0.4,
            "reference.stiffness_period": 2.0,
            **changes,
        }
    )
    return p.replace(duration=6.0)


def promised_tension(res):
    """(4.16): the equivalent tension loop promises f = G_F f^d (l follows G_F l^d)."""
    b, a = controller_spec(res.params).tension_response()
    fd = res["f_ref"]
    return np.column_stack(
        [lfilter(b, a, fd[:, i] - fd[0, i]) + fd[0, i] for i in range(fd.shape[1])]
    )


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.fixture(scope="module")
def dob_runs():
    on = simulate(tracking_scenario(**{"controller.dob": True}))
    off = simulate(tracking_scenario(**{"controller.dob": False}))
    return on, off


def test_disturbance_observer_cancels_the_spring_approximation_error(dob_runs):
    on, off = dob_runs
    m = on.time >= SETTLE
    err_on = rms((on["f"] - promised_tension(on))[m])
    err_off = rms((off["f"] - promised_tension(off))[m])
    # the plant spring has other constants and a hysteresis loop: without the DOB the tension
    # carries f_dis (a few newtons); with it, only (1 - G_LF) f_dis is left
    assert err_off > 0.5
    assert err_on * 5 < err_off, (err_on, err_off)


def test_reaction_force_observer_estimates_the_tension(dob_runs):
    on, _ = dob_runs
    m = on.time >= SETTLE
    err = rms((on["f_hat"] - on["f"])[m])
    assert err < 0.05 * float(np.mean(on["f"][m]))


def test_joint_stiffness_follows_its_reference():
    """The thesis's Figure 5.6 scenario: constant stiffness command cp.medisj, joint 1 moving."""
    res = simulate(tendonarm.make("arm2x6").with_changes(**{"environment.kind": "none"}))
    m = res.time >= SETTLE
    s, sd = res["s"][m], res["s_ref"][m]
    rel = np.sqrt(np.mean(np.sum((s - sd) ** 2, axis=1)) / np.mean(np.sum(sd**2, axis=1)))
    assert rel < 0.05
    # and each spring follows its own stiffness reference z^d = c f^d + d
    z, zd = res["z"][m], res["z_ref"][m]
    assert np.all(np.sqrt(np.mean((z - zd) ** 2, axis=0)) < 0.1 * np.mean(zd, axis=0))
    assert res.meta["n_infeasible"] == 0


def test_joint_tracking_of_a_step_and_a_slow_sine():
    for kind, amp in (("step", (0.5, -0.3)), ("sine", (0.3, 0.2))):
        p = (
            tendonarm.make("arm2x6")
            .with_changes(
                **{
                    "environment.kind": "none",
                    "reference.kind": kind,
                    "reference.amplitude": amp,
                    "reference.period": 6.0,
                }
            )
            .replace(duration=6.0)
        )
        res = simulate(p)
        m = res.time >= SETTLE
        err = res["q"][m] - res["q_ref"][m]
        assert np.all(np.sqrt(np.mean(err**2, axis=0)) < 0.01 * np.abs(amp)), kind
        if kind == "step":
            np.testing.assert_allclose(res["q"][-1], np.array(p.arm.q0) + amp, atol=0.01 * 0.5)


@pytest.mark.parametrize("compensation", ["off", "fixed"])
def test_steady_state_error_against_a_kelvin_voigt_environment(compensation):
    """Without compensation a PD stops Ke/(Kp + Ke) short of the step; with it, < 2 %."""
    base = tendonarm.make("arm2x6")
    q0 = base.arm.q0
    Ke, De, step = 3.7819, 3.8482, 0.4
    p = base.with_changes(
        **{
            "environment.kind": "joint",
            "environment.joint": 0,
            "environment.Ke": Ke,
            "environment.De": De,
            "environment.q_c": q0[0],
            "reference.kind": "step",
            "reference.amplitude": (step, 0.0),
            "reference.start": 0.2,
            "controller.env_compensation": compensation,
            "controller.Ke_hat": Ke,
            "controller.De_hat": De,
        }
    ).replace(duration=8.0)
    res = simulate(p)
    Kp = design_controller(p).joint_Kp[0]
    error = (q0[0] + step) - res["q_1"][-1]
    if compensation == "off":
        predicted = Ke / (Kp + Ke) * step
        assert abs(error - predicted) < 0.02 * predicted, (error, predicted)
    else:
        assert abs(error) < 0.02 * step


def test_online_estimate_converges_in_the_loop():
    """Chapter 6: the estimate adapts from 0.5 s, from the off-line values to the truth."""
    p = (
        tendonarm.make("arm1x2")
        .with_changes(
            **{
                "environment.Ke": 3.4490,
                "environment.De": 3.6120,
                "controller.env_compensation": "online",
                "controller.Ke_hat": 3.7819,
                "controller.De_hat": 3.8482,
                "controller.estimator_P0": 10.0,
                "controller.estimator_stop": 10.0,
                "reference.excitation_std": 0.05,
            }
        )
        .replace(duration=12.0)
    )
    res = simulate(p)
    i10 = round(10.0 / p.controller.T) - 1
    assert abs(res["Ke_hat"][i10] / 3.4490 - 1) < 0.02
    assert abs(res["De_hat"][i10] / 3.6120 - 1) < 0.02
    assert np.all(res["Ke_hat"][res.time < 0.5] == 3.7819)  # off-line values until 0.5 s
    frozen = res.time >= 10.0
    assert np.ptp(res["Ke_hat"][frozen]) == 0.0 and np.ptp(res["De_hat"][frozen]) == 0.0
