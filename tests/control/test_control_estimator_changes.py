"""Change detection in the compiled loop's on-line estimator (issue 12, "and in the loop").

The loop's estimator runs the change test of :mod:`tendonarm.ident.recursive.changes` on its
a-priori error before each update (``controller.estimator_detect_changes``); its
twin is the streaming estimator ``ident.recursive.RecursiveLeastSquares`` with
the same detector, fed with the loop's own regressors.
"""

import numpy as np
import pytest
from test_control_estimator import fresh_estimator, svf_output  # the twin's set-up

import tendonarm
from tendonarm.control.stack import estimator_step
from tendonarm.errors import ParameterError
from tendonarm.ident.recursive.changes import ChangeDetector
from tendonarm.ident.recursive.rls import RecursiveLeastSquares
from tendonarm.sim.simulator import simulate

KE0, DE0, KE1, DE1 = 3.449, 3.612, 4.5, 2.0  # the environment before and after its step


def _online(**extra):
    return {
        "controller.env_compensation": "online",
        "controller.Ke_hat": 3.7819,
        "controller.De_hat": 3.8482,
        "controller.estimator_P0": 10.0,
        "controller.estimator_Tf": 1.0,
        "environment.Ke": KE0,
        "environment.De": DE0,
        **extra,
    }


def test_in_loop_detection_equals_the_streaming_estimator_on_the_same_regressors():
    p = tendonarm.make(
        "arm1x2", **_online(**{"controller.estimator_detect_changes": True,
                               "controller.estimator_start": 0.0})
    )  # fmt: skip
    spec, C, z, cs = fresh_estimator(p)
    rls = RecursiveLeastSquares(
        2, beta=C.est_beta, P0=C.est_P0, alpha0=[C.Ke_hat, C.De_hat], windup="conditional",
        detector=ChangeDetector(), T=C.T,
    )  # fmt: skip
    rng = np.random.default_rng(4)
    qc = p.environment.q_c
    n = 8000
    t = np.arange(n) * C.T
    d = 0.05 + 0.02 * np.sin(2 * np.pi * 1.3 * t) + 0.01 * np.sin(2 * np.pi * 3.7 * t)
    dd = np.gradient(d, C.T)
    step = t >= 4.0
    tau = np.where(step, KE1 * d + DE1 * dd, KE0 * d + DE0 * dd) + 2e-3 * rng.normal(size=n)
    alarms = []
    for k in range(n):
        zb = z.copy()
        before = cs[spec.memory["updates"]][0] + cs[spec.memory["skipped"]][0]
        q = qc + d[k]
        status = estimator_step(C, t[k], np.array([q]), np.array([tau[k]]), z, cs)
        if status == 2:
            alarms.append(k)
        g0 = svf_output(spec, zb, "svf_q", q - qc)  # the loop's own regression input
        g1 = svf_output(spec, zb, "svf_dq", q - qc)
        y = svf_output(spec, zb, "svf_tau", tau[k])
        if cs[spec.memory["updates"]][0] + cs[spec.memory["skipped"]][0] > before:
            rls.update([g0, g1], y)  # the loop processed this sample: so does its twin
    assert len(rls.changes) == len(alarms) == cs[spec.memory["changes"]][0] >= 1
    assert all(4.0 <= t[k] < 4.2 for k in alarms), t[alarms]  # the step, within 0.2 s
    np.testing.assert_array_equal(cs[spec.memory["alpha"]], rls.alpha)
    np.testing.assert_array_equal(cs[spec.memory["P"]].reshape(2, 2), rls.P)


def _run(changes, detect, duration, seed=None):
    p = (
        tendonarm.make("arm1x2")
        .with_changes(**_online(**{
            "environment.changes": changes,
            "controller.estimator_detect_changes": detect,
            "reference.excitation_std": 0.05,
        }))
        .replace(duration=duration)
    )  # fmt: skip
    if seed is not None:
        p = p.replace(seed=seed)
    return simulate(p)


def _settled_after(res, t0, t1, Ke, tol=0.05):
    """Time after t0 from which Ke_hat stays within tol of Ke until t1 [s]."""
    t = res.time
    window = (t >= t0) & (t < t1)
    bad = np.flatnonzero(window & ~(np.abs(res["Ke_hat"] / Ke - 1.0) < tol))
    return float(t[bad[-1]] + (t[1] - t[0]) - t0) if bad.size else 0.0


def test_a_step_of_the_environment_is_tracked_in_under_a_second_in_the_loop():
    """Ke 3.449 -> 4.5 at 6 s (within what the tendons can press: R1 f_max = 0.93 Nm).

    Measured: the alarm at 6.036 s, Ke_hat within 5 % from 0.919 s after the step
    (the restarted filters settle for 6 / estimator_svf_cut = 0.3 s of it); without
    detection, 4 s after the step it is still at 3.81 (Tf = 1 s). Over noise seeds
    0-7: alarm at 6.036-6.039 s, within 5 % after 0.919-0.937 s (median 0.930).
    Where the time goes (seed 0): 36 ms to the alarm; 300 ms without updates while
    the restarted filters settle (est_settle = 6 / estimator_svf_cut); Ke_hat then
    -14 %, -10 % at +0.5 s; no updates again for ~0.13 s around +0.6 s, in contact
    (shorter than a settle: presumably the conditional updating (6.12) skipping
    while gamma^T P gamma is small); within 5 % at +0.92 s. A third of the time is
    the settle wait; another reset covariance (now P0) or a shorter settle were not
    tried (not tuned here).
    """
    t_step, t_end = 6.0, 10.0
    det = _run([[t_step, KE1, DE1]], True, t_end)
    plain = _run([[t_step, KE1, DE1]], False, t_end)
    alarms = det.time[det["rls_updating"] == 2]
    print("alarms at", alarms)
    assert alarms.size == 1 and t_step < alarms[0] < t_step + 0.1
    assert _settled_after(det, 1.0, t_step, KE0) < 2.0  # converged well before the step
    tracked = _settled_after(det, t_step, t_end, KE1)
    slow = _settled_after(plain, t_step, t_end, KE1)
    print(f"within 5 % after {tracked:.3f} s with detection, {slow:.3f} s without")
    assert tracked < 1.0 and slow > 2.0
    assert not np.any(plain["rls_updating"] == 2)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_60_s_of_steady_noisy_contact_raise_no_alarm(seed):
    """60 s in contact with arm1x2's 0.02 N force-sensor noise, three noise seeds.

    Measured on seeds 0-7: no alarm on any; Ke_hat at 60 s 3.4495-3.4515 (KE0 3.449).
    """
    res = _run([], True, 60.0, seed)
    assert res.time[-1] > 59.9
    assert not np.any(res["rls_updating"] == 2), res.time[res["rls_updating"] == 2]
    assert abs(res["Ke_hat"][-1] / KE0 - 1.0) < 0.05


def test_the_switch_needs_the_online_estimator():
    with pytest.raises(ParameterError, match="estimator_detect_changes has no effect"):
        tendonarm.make("arm1x2", **{"controller.estimator_detect_changes": True})
