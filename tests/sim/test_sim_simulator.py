"""The compiled closed loop: energy, power balance, contact logging, determinism, divergence."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import tendonarm
from tendonarm.errors import NumericalError
from tendonarm.sim import initial_state, simulate, state_names
from tendonarm.sim.plant import mechanical_energy, plant_arrays


def conservative_arm2x6():
    return tendonarm.make("arm2x6").with_changes(
        **{
            "arm.friction": (0.0, 0.0),
            "motor.damping": (0.0,) * 6,
            "hysteresis.enabled": False,
            "environment.kind": "none",
        }
    )


def test_energy_is_conserved_without_friction_environment_and_motor_torque():
    p = conservative_arm2x6()
    x0 = initial_state(p)
    x0[2:4] = [0.8, -1.5]  # joint velocities [rad/s]
    # 4 RK4 sub-steps of 0.25 ms: the drift measures the integrator, not the physics
    res = simulate(p.replace(substeps=4), duration=10.0, open_loop_torque=np.zeros(6), x0=x0)
    E = res["energy"]
    assert np.ptp(res["q_1"]) > 0.1  # it really moves
    assert np.all(res["work"] == 0.0)
    drift = np.max(np.abs(E - E[0])) / E[0]
    assert drift < 1e-6


def test_logged_energy_is_the_energy_of_the_logged_state():
    # the loop takes the energy from the derivative evaluation at t_k (one exp per spring)
    for name in ("arm2x6", "arm1x2"):
        p = tendonarm.make(name).replace(duration=2.0)
        res = simulate(p)
        P = plant_arrays(p)
        N, M = p.n_joints, p.n_tendons
        groups = ("q", "dq", "theta_m", "dtheta_m", "h")
        X = np.column_stack([res[g].reshape(res.n_steps, -1) for g in groups])
        for k in range(0, res.n_steps, 97):
            x = np.append(X[k], 0.0)
            assert x.size == 2 * N + 3 * M + 1
            E = mechanical_energy(P, x)
            assert abs(res["energy"][k] - E) <= 1e-12 * max(1.0, abs(E))


def test_power_balance_with_everything_on():
    # 2 sub-steps of 0.5 ms: the residual measures the bookkeeping, RK4 at 1 ms adds 2e-5
    p = tendonarm.make("arm1x2").replace(duration=3.0, substeps=2)
    res = simulate(p)
    balance = (res["energy"] - res["energy"][0]) - res["work"]
    flux = np.sum(np.abs(np.diff(res["work"])))  # how much work went in and out
    assert flux > 0.05
    # the contact onset is a kink that costs RK4 its order; 1e-5 still catches any missing term
    assert np.max(np.abs(balance)) < 1e-5 * flux


def test_contact_torque_logged_while_in_contact_and_parameter_change_at_time():
    p = (
        tendonarm.make("arm1x2")
        .with_changes(
            **{"environment.changes": ((2.0, 10.0, 1.0),), "sensors.force_noise_std": 0.0}
        )
        .replace(duration=4.0)
    )
    res = simulate(p)
    q, dq, tau = res["q_1"], res["dq_1"], res["tau_ext_1"]
    Ke, De = res["Ke"], res["De"]
    inside = q > p.environment.q_c
    assert inside.any() and (~inside).any()
    np.testing.assert_allclose(
        tau[inside], (Ke * (q - p.environment.q_c) + De * dq)[inside], rtol=1e-12, atol=1e-12
    )
    assert np.all(tau[~inside] == 0.0)
    assert np.all(Ke[res.time < 2.0] == 3.7819) and np.all(Ke[res.time >= 2.0] == 10.0)
    assert np.all(De[res.time >= 2.0] == 1.0)
    np.testing.assert_array_equal(res["tau_ext_meas_1"], tau)


def test_statics_and_state_layout():
    p = tendonarm.make("arm2x6")
    names = state_names(p)
    assert len(names) == len(initial_state(p)) == 2 * 2 + 3 * 6 + 1
    P = plant_arrays(p)
    assert (
        abs(mechanical_energy(P, initial_state(p, pretension=False))) < 1e-15
    )  # all slack, at rest


def test_same_seed_same_log_different_seed_different_log():
    p = tendonarm.make("arm1x2").replace(duration=0.5)
    a, b, c = simulate(p, rng=1), simulate(p, rng=1), simulate(p, rng=2)
    assert np.array_equal(a.data, b.data)
    assert not np.array_equal(a["tau_ext_meas_1"], c["tau_ext_meas_1"])


SCRIPT = """
import numpy as np, tendonarm
from tendonarm.sim import simulate
from tendonarm._jit import is_compiled
assert not is_compiled()
res = simulate(tendonarm.make("arm1x2"), duration=1.0, rng=5)
np.save({path!r}, res.data)
"""


def test_compiled_and_uncompiled_runs_agree(tmp_path):
    """The same source, once through numba and once as plain Python (NUMBA_DISABLE_JIT=1)."""
    compiled = simulate(tendonarm.make("arm1x2"), duration=1.0, rng=5).data
    path = tmp_path / "plain.npy"
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    subprocess.run(
        [sys.executable, "-c", SCRIPT.format(path=str(path))], env=env, check=True, timeout=600
    )
    plain = np.load(path)
    np.testing.assert_allclose(plain, compiled, rtol=1e-9, atol=1e-9)


def test_divergence_is_reported_with_time_and_state():
    # springs ten times stiffer than the controller believes: the exponential overflows
    p = tendonarm.make("arm1x2").with_changes(**{"plant_spring.a2": (2000.0, 2000.0)})
    p = p.replace(substeps=1)
    with pytest.raises(NumericalError) as info:
        simulate(p, duration=2.0)
    err = info.value
    assert err.channel in state_names(p)
    assert 0.0 < err.time < 2.0
    assert "diverged" in str(err) and "t = " in str(err)


def test_save_writes_csv_json_and_figures(tmp_path):
    res = simulate(tendonarm.make("arm1x2"), duration=0.5)
    out = res.save(tmp_path / "run")
    header = (out / "log.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "q_1" in header and "tau_ext_meas_1" in header
    meta = json.loads((out / "log.json").read_text())
    assert meta["channels"]["q_1"] == "rad" and meta["params"]["name"] == "arm1x2"
    assert sorted(p.name for p in (out / "figures").glob("*.png"))
    df = res.to_pandas()
    assert df.index.name == "time" and df.shape == (500, len(res.channels))
