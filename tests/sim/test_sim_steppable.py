"""Controller and Plant stepped from Python against ``simulate``: the same trajectory."""

from __future__ import annotations

import numpy as np
import pytest

import tendonarm
from tendonarm.errors import NumericalError, ParameterError
from tendonarm.sim import simulate


def _scenario(name: str):
    """Sensor noise, white-noise excitation in a window, on-line estimation (arm1x2) and
    joint-encoder noise, from its own generator (arm2x6)."""
    changes = {
        "sensors.force_noise_std": 0.05,
        "reference.excitation_std": 0.02,
        "reference.excitation_start": 0.3,
        "reference.excitation_stop": 1.8,
    }
    if name == "arm1x2":
        changes |= {"controller.env_compensation": "online", "controller.estimator_start": 0.5}
    else:
        changes |= {"sensors.joint_encoder_noise": 1e-4}
    return tendonarm.make(name, **changes).replace(duration=2.0, seed=7)


def _stepped(p):
    plant, ctrl = tendonarm.Plant(p), tendonarm.Controller(p)
    prow, crow = [], []
    for _ in range(p.n_steps):
        plant.step(ctrl.step(plant.measure()))
        prow.append(plant.log_row)
        crow.append(ctrl.log_row)
    return plant, ctrl, np.array(prow), np.array(crow)


@pytest.mark.parametrize("name", ["arm1x2", "arm2x6"])
def test_controller_against_plant_equals_simulate(name):
    p = _scenario(name)
    res = simulate(p)
    plant, ctrl, prow, crow = _stepped(p)
    n_p = prow.shape[1]
    ref_p, ref_c = res.data[:, :n_p], res.data[:, n_p : n_p + crow.shape[1]]
    assert list(plant.signals) == list(res.channels[:n_p])
    assert list(ctrl.signals) == list(res.channels[n_p : n_p + crow.shape[1]])
    scale_p = np.maximum(1.0, np.abs(ref_p).max(axis=0))
    scale_c = np.maximum(1.0, np.abs(ref_c).max(axis=0))
    assert np.max(np.abs(prow - ref_p) / scale_p) <= 1e-9
    assert np.max(np.abs(crow - ref_c) / scale_c) <= 1e-9
    # the scenario exercises what it claims: noise, excitation, the estimator
    assert np.std(res["tau_ext_meas"] - res["tau_ext"]) > 0.005
    assert ctrl.n_infeasible == res.meta["n_infeasible"]
    if name == "arm1x2":
        assert res["rls_updating"].sum() > 100
    else:
        assert np.std(res["q_meas"] - res["q"]) > 5e-5  # the encoder noise, 1e-4 rad
    np.testing.assert_allclose(plant.state[: p.n_joints], res["q"][-1], atol=0.05)


def test_state_save_restore_and_reset_replay_the_same_steps():
    p = _scenario("arm1x2")
    plant, ctrl = tendonarm.Plant(p), tendonarm.Controller(p)
    for _ in range(600):
        plant.step(ctrl.step(plant.measure()))
    m = plant.measure()
    saved = ctrl.save_state()
    u1 = [ctrl.step(m) for _ in range(5)]
    ctrl.restore_state(saved)
    u2 = [ctrl.step(m) for _ in range(5)]
    np.testing.assert_array_equal(u1, u2)
    ctrl.reset()
    fresh = tendonarm.Controller(p)
    m0 = tendonarm.Plant(p).measure()
    np.testing.assert_array_equal(ctrl.step(m0), fresh.step(m0))
    assert ctrl.k == 1 and ctrl.signals == fresh.signals


def test_bad_input_is_refused_and_divergence_is_reported():
    p = tendonarm.make("arm1x2")
    plant, ctrl = tendonarm.Plant(p), tendonarm.Controller(p)
    with pytest.raises(ParameterError, match="2 motor torques"):
        plant.step(np.zeros(3))
    m = plant.measure()
    bad = tendonarm.Measurement(m.t, np.zeros(2), m.theta_m, m.tau_ext)
    with pytest.raises(ParameterError, match="wrong shape"):
        ctrl.step(bad)
    x = plant.state
    x[1] = np.nan  # a velocity sensor gone bad (no math range error uncompiled either)
    wild = tendonarm.Plant(p, x0=x)
    with pytest.raises(NumericalError, match="diverged"):
        for _ in range(10):
            wild.step(np.zeros(2))


def test_the_step_kernels_allocate_nothing():
    """The kernels the objects call are compiled without numba's runtime (``_nrt=False``),
    under which numba refuses any allocation (and does no reference counting)."""
    import numba

    from tendonarm._jit import is_compiled
    from tendonarm.control.controller import controller_step_packed
    from tendonarm.control.stack import controller_step_kernel
    from tendonarm.sim.steppable import (
        plant_measure_kernel,
        plant_measure_packed,
        plant_step_kernel,
        plant_step_packed,
    )

    if not is_compiled():
        pytest.skip("inspects compiled code")
    p = tendonarm.make("arm1x2")
    plant, ctrl = tendonarm.Plant(p), tendonarm.Controller(p)
    plant.step(ctrl.step(plant.measure()))
    called = (controller_step_packed, plant_measure_packed, plant_step_packed)
    for kernel in called:
        assert kernel.signatures, kernel  # compiled for the objects' arguments
    # and the kernels these call (linked into them, so compiled only without a cache)
    for kernel in (*called, controller_step_kernel, plant_measure_kernel, plant_step_kernel):
        assert kernel.targetoptions["_nrt"] is False, kernel

    @numba.njit(_nrt=False)
    def allocates(n):
        return np.empty(n).sum()

    with pytest.raises(numba.core.errors.TypingError):
        allocates(3)


def test_lists_and_strided_arrays_step_as_the_packed_float64_path():
    """A measurement of lists or strided views (the general path, converted in Python) gives
    the same steps, bit for bit, as the float64 vectors the packed kernels read directly; a
    plant stepped with lists likewise."""
    p = _scenario("arm1x2")
    plants = tendonarm.Plant(p), tendonarm.Plant(p)
    ctrls = tendonarm.Controller(p), tendonarm.Controller(p)
    for k in range(300):
        m, m1 = plants[0].measure(), plants[1].measure()
        wide = np.zeros((len(m1.theta_m), 2))
        wide[:, 0] = m1.theta_m  # a strided view
        if k % 4 == 1:  # lists: converted in Python
            m1 = tendonarm.Measurement(m1.t, m1.q.tolist(), m1.theta_m, m1.tau_ext, m1.f, m1.F_n)
        elif k % 4 == 2:  # a strided view: read through its strides by the packed kernel
            m1 = tendonarm.Measurement(m1.t, m1.q, wide[:, 0], m1.tau_ext, m1.f, m1.F_n)
        u_fast, u_general = ctrls[0].step(m), ctrls[1].step(m1)
        np.testing.assert_array_equal(u_fast, u_general)
        plants[0].step(u_fast)
        plants[1].step(u_general.tolist() if k % 3 else u_general)
        np.testing.assert_array_equal(plants[0].log_row, plants[1].log_row)
    np.testing.assert_array_equal(ctrls[0].log_row, ctrls[1].log_row)


def test_a_sampled_measurement_is_a_measurement_of_its_own_vector():
    """What Plant.measure gives: its fields views of one vector of its own (later periods do
    not change it), replace() gives a plain one the controller steps the same, and a vector of
    another arm is refused as any measurement of the wrong shape is."""
    import dataclasses

    p = tendonarm.make("arm1x2")
    plant, ctrl = tendonarm.Plant(p), tendonarm.Controller(p)
    m0 = plant.measure()
    assert isinstance(m0, tendonarm.Measurement) and m0.sample.shape == (3 + 2 * (1 + 2),)
    q0 = m0.q.copy()
    for _ in range(50):
        plant.step(ctrl.step(plant.measure()))
    m = plant.measure()
    np.testing.assert_array_equal(m0.q, q0)
    assert m.t == pytest.approx(0.05) and m.q.shape == (1,) and m.f.shape == (2,)
    assert np.shares_memory(m.q, m.sample) and "SampledMeasurement(t=0.05" in repr(m)
    plain = dataclasses.replace(m, F_n=m.F_n)
    assert plain.sample is None and plain.q is m.q
    twin = tendonarm.Controller(p)
    twin.restore_state(ctrl.save_state())
    np.testing.assert_array_equal(ctrl.step(m), twin.step(plain))
    np.testing.assert_array_equal(ctrl.log_row, twin.log_row)
    other = tendonarm.Plant(tendonarm.make("arm2x6")).measure()
    with pytest.raises(ParameterError, match="wrong shape"):
        ctrl.step(other)
    assert ctrl.k == 51 and plant.k == 50  # the refused step not counted


def test_the_sample_a_step_takes_for_measure_is_the_one_measure_would_take():
    """Plant.step samples the next period for the next measure(): a plant measured twice per
    period (each measurement a vector of its own) or never steps as one measured once, bit
    for bit, across the end of a noise block (1024 periods)."""
    p = _scenario("arm1x2").replace(duration=1.1)
    once, twice, never = tendonarm.Plant(p), tendonarm.Plant(p), tendonarm.Plant(p)
    ctrl = tendonarm.Controller(p)
    plants = (once, twice, never)
    rows: list = [[], [], []]
    diffs = []
    for k in range(p.n_steps):
        m = once.measure()
        if k % 2:
            m1, m2 = twice.measure(), twice.measure()
            assert m1.sample is not m2.sample
            diffs += [m1.sample - m.sample, m2.sample - m.sample]
        u = ctrl.step(m)
        for plant, log in zip(plants, rows, strict=True):
            plant.step(u)
            log.append(plant.log_row)
    np.testing.assert_array_equal(np.array(diffs), 0.0)
    np.testing.assert_array_equal(np.array(rows[1]), np.array(rows[0]))
    np.testing.assert_array_equal(np.array(rows[2]), np.array(rows[0]))
    assert never.k == p.n_steps > 1024
