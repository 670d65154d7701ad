"""The compiled in-loop estimator against its twin, ident.recursive.RecursiveLeastSquares.

Both run the same step, ``ident.recursive.rls2_step``: the controller's
estimator must give the streaming estimator's numbers bit for bit, on the
same regressors.
"""

import numpy as np
import pytest

import tendonarm
from tendonarm.control.spec import controller_spec
from tendonarm.control.stack import estimator_step
from tendonarm.ident.recursive.rls import RecursiveLeastSquares


@pytest.mark.parametrize(("windup", "conditional"), [("conditional", True), ("none", False)])
def test_in_loop_estimator_equals_the_streaming_estimator(windup, conditional):
    p = tendonarm.make(
        "arm1x2",
        **{
            "controller.env_compensation": "online",
            "controller.estimator_conditional": conditional,
            "controller.estimator_Tf": 1.0,
            "controller.estimator_P0": 10.0,
            "controller.Ke_hat": 3.7819,
            "controller.De_hat": 3.8482,
            "controller.estimator_start": 0.0,
        },
    )
    spec, C, z, cs = fresh_estimator(p)
    rls = RecursiveLeastSquares(
        2, beta=C.est_beta, P0=C.est_P0, alpha0=[C.Ke_hat, C.De_hat], windup=windup
    )
    rng = np.random.default_rng(3)
    truth = np.array([3.449, 3.612])
    qc = p.environment.q_c
    n_upd = 0
    for k in range(6000):
        t = k * C.T
        # in contact from the start, with an excitation that fades out for a while
        scale = 1e-3 if 3000 <= k < 4500 else 1.0
        q = qc + 0.05 + scale * 0.02 * np.sin(2 * np.pi * 1.3 * t) + scale * 1e-3 * rng.normal()
        tau = rng.normal()
        zb = z.copy()
        n_upd += estimator_step(C, t, np.array([q]), np.array([tau]), z, cs)
        # the same regression on the streaming estimator: the SVF outputs are the regressors
        g0 = svf_output(spec, zb, "svf_q", q - qc)
        g1 = svf_output(spec, zb, "svf_dq", q - qc)
        y = svf_output(spec, zb, "svf_tau", tau)
        if cs[spec.memory["contact_time"]][0] >= C.est_settle:
            rls.update([g0, g1], y)
    assert n_upd == rls.n_samples - rls.skipped > 0
    assert cs[spec.memory["skipped"]][0] == rls.skipped
    if conditional:
        assert rls.skipped > 100
    np.testing.assert_array_equal(cs[spec.memory["alpha"]], rls.alpha)
    np.testing.assert_array_equal(cs[spec.memory["P"]].reshape(2, 2), rls.P)
    del truth


def fresh_estimator(p):
    """The specification, arrays, filter state and memory of a just-started estimator."""
    spec = controller_spec(p)
    C = spec.arrays
    z = spec.bank.new_state()
    cs = np.zeros(spec.memory_size)
    # the estimator's initial state, as controller_init leaves it (arm at q_c, no contact)
    cs[spec.memory["alpha"]] = (C.Ke_hat, C.De_hat)
    cs[spec.memory["P"]] = (C.est_P0, 0.0, 0.0, C.est_P0)
    return spec, C, z, cs


def svf_output(spec, z, role, u):
    from tendonarm.control.filters import filter_step_n

    i = spec.role(role).first
    return filter_step_n(spec.bank.b, spec.bank.a, z, i, u, spec.bank.orders[i])
