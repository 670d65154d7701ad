"""The object in task space: a Kelvin-Voigt contact on a movable body (the seed's mp.object)."""

from __future__ import annotations

import numpy as np
import pytest

import tendonarm
from tendonarm.errors import ParameterError
from tendonarm.model.arm import end_point
from tendonarm.model.environment import environment_torque, object_acceleration, wall_force
from tendonarm.sim import initial_state, simulate, state_names

PRESS = {
    "reference.kind": "hold",
    "reference.amplitude": (),
    "force.reference": 2.0,
    "controller.env_compensation": "fixed",
    "controller.Ke_hat": 500.0,
    "controller.De_hat": 5.0,
    "environment.Ke": 500.0,
    "environment.De": 5.0,
}


def test_object_force_and_acceleration_formulas():
    # surface x = 0.2 (normal -x), displaced by s = 1 mm: the point at x = 0.204 is 3 mm in
    F, d = wall_force(0.204, 0.0, 0.1, 0.0, 500.0, 5.0, 0.2, 0.0, -1.0, 0.0, 0.001, 0.02)
    assert d == pytest.approx(0.003)
    assert F == pytest.approx(500.0 * 0.003 + 5.0 * (0.1 - 0.02))
    assert object_acceleration(2.0, 0.1, 4.0, 10.0) == pytest.approx((2.0 - 1.0) / 4.0)
    # the numpy path and the kernel agree, and the arm feels F along n
    p = tendonarm.make("arm2x6", **{"environment.kind": "object"})
    q = np.array([-1.54, 1.29])
    x = end_point(p.arm, q)[0]
    env = p.environment.__class__(**{**p.environment.__dict__, "wall_point": (x - 0.004, -0.4)})
    tau = environment_torque(env, p.arm, q, np.zeros(2), s=0.001)
    assert np.linalg.norm(tau) > 0
    tau_moved = environment_torque(env, p.arm, q, np.zeros(2), s=0.0045)
    assert np.all(tau_moved == 0.0)  # the object has moved away from the point


def test_object_states_in_the_layout():
    p = tendonarm.make("arm2x6", **{"environment.kind": "object"})
    names = state_names(p)
    assert names[-3:] == ["object_s", "object_v", "work"]
    assert initial_state(p).shape == (len(names),)
    assert "object_s" not in state_names(tendonarm.make("arm2x6"))


def test_spring_mass_on_the_object_matches_the_analytic_response():
    # an arm too heavy to move, its end point d0 inside the surface at t = 0: the object is
    # Me s'' + (De + Dg) s' + Ke s = Ke d0, critically damped (omega = 20 rad/s)
    base = tendonarm.make("arm2x6")
    q0 = np.asarray(base.arm.q0)
    x0 = end_point(base.arm, q0)[0]
    d0 = 0.002
    Me, Ke, De, Dg = 1.0, 400.0, 10.0, 30.0
    p = base.with_changes(
        **{
            "arm.mass": (1e7, 1e7),
            "arm.inertia": (1e7, 1e7),
            "environment.kind": "object",
            "environment.wall_point": (x0 - d0, -0.4),
            "environment.Ke": Ke,
            "environment.De": De,
            "environment.object_mass": Me,
            "environment.object_damping": Dg,
            "sensors.joint_encoder_step": 0.0,
        }
    )
    res = simulate(p, duration=1.0, open_loop_torque=np.zeros(6))
    t = res.time
    w = np.sqrt(Ke / Me)
    assert (De + Dg) == pytest.approx(2 * w * Me)  # critical damping
    s = d0 * (1.0 - (1.0 + w * t) * np.exp(-w * t))
    v = d0 * w * w * t * np.exp(-w * t)
    assert np.ptp(res["q_1"]) < 1e-8  # 2 nm at the end point against d0 = 2 mm
    np.testing.assert_allclose(res["object_s"].ravel(), s, atol=1e-7 * d0 * 100)
    np.testing.assert_allclose(res["F_n"].ravel(), Ke * (d0 - s) - De * v, atol=1e-4)


def test_power_balance_with_a_light_object_pressed_by_the_arm():
    p = tendonarm.make(
        "arm2x6",
        **{
            **PRESS,
            "environment.kind": "object",
            "environment.object_mass": 0.5,
            "environment.object_damping": 40.0,
            "duration": 4.0,
            "substeps": 2,
        },
    )
    res = simulate(p)
    assert np.ptp(res["object_s"]) > 1e-3  # the object really moves
    balance = (res["energy"] - res["energy"][0]) - res["work"]
    flux = np.sum(np.abs(np.diff(res["work"])))
    assert flux > 0.05
    assert np.max(np.abs(balance)) < 1e-5 * flux


def test_the_seeds_heavy_object_is_the_wall():
    wall = simulate(tendonarm.make("arm2x6", **{**PRESS, "duration": 4.0}))
    obj = simulate(
        tendonarm.make("arm2x6", **{**PRESS, "duration": 4.0, "environment.kind": "object"})
    )
    assert np.max(np.abs(obj["object_s"])) < 2e-5  # 1e6 kg and 1e6 N s/m: F t / D_g
    assert wall["F_n"].max() > 1.0
    np.testing.assert_allclose(obj["F_n"], wall["F_n"], atol=0.03)


def test_object_parameters_are_validated():
    with pytest.raises(ParameterError, match="object_mass"):
        tendonarm.make("arm2x6", **{"environment.kind": "object", "environment.object_mass": 0})
    with pytest.raises(ParameterError, match="object_damping"):
        tendonarm.make("arm2x6", **{"environment.object_damping": -1.0})
