"""Every controller key acts or is refused; the force task keeps tensions and torques in range."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import tendonarm
from tendonarm.errors import ParameterError
from tendonarm.model.params import ControllerParams
from tendonarm.sim import simulate

# a short force task on the seed's object: approach, contact at about 1.7 s, press
PRESS = {
    "environment.kind": "object",
    "environment.Ke": 200.0,
    "environment.De": 20.0,
    "reference.kind": "hold",
    "reference.amplitude": (),
    "force.reference": 2.0,
    "controller.env_compensation": "online",
    "controller.Ke_hat": 220.0,
    "controller.De_hat": 22.0,
    "controller.estimator_P0": 1e4,
    "duration": 3.0,
}
JOINT = {"duration": 1.5}  # arm1x2 pressing its joint-level obstacle

# controller key -> (changed value, base scenario's extra keys, preset); None: refused
CHANGES = {
    "spring": (None, {}, "arm2x6"),  # a nested section: its keys below
    "spring.a1": ((5.1, 5.3, 5.5, 5.7, 5.7, 5.1), {}, "arm2x6"),
    "T": (0.002, {}, "arm2x6"),
    "f_min": (24.0, {}, "arm2x6"),  # binds: the run commands tensions down to 20.5 N
    "f_max": (35.0, {}, "arm2x6"),  # binds at the impact
    "nominal_q": ((0.0, 1.0), {}, "arm2x6"),
    "mTC": (350.0, {}, "arm2x6"),
    "fCcut": (140.0, {}, "arm2x6"),
    "RFOBcut": (90.0, {}, "arm2x6"),
    "qTC": (9.0, {}, "arm2x6"),
    "WRFOBcut": (150.0, {}, "arm2x6"),
    "Sfilcut": (300.0, {}, "arm2x6"),
    "frefcut": (60.0, {}, "arm2x6"),
    "qrefcut": (4.0, {}, "arm2x6"),
    "srefcut": (15.0, {}, "arm2x6"),
    "velocity_cut": (15.0, {}, "arm2x6"),
    "dob": (False, {}, "arm2x6"),
    "tension_feedback": ("ideal", {}, "arm2x6"),
    "env_compensation": ("fixed", {}, "arm2x6"),
    "Ke_hat": (250.0, {}, "arm2x6"),
    "De_hat": (40.0, {}, "arm2x6"),
    "q_c_hat": (
        0.25,
        {"controller.env_compensation": "fixed", "controller.Ke_hat": 3.8},
        "arm1x2",
    ),
    "feedforward": (False, {}, "arm2x6"),
    "stiffness_ref": ((0.06, 0.02, 0.03), {}, "arm2x6"),
    "estimator_Tf": (2.0, {}, "arm2x6"),
    "estimator_P0": (1e2, {}, "arm2x6"),
    "estimator_start": (2.5, {}, "arm2x6"),
    "estimator_stop": (2.2, {}, "arm2x6"),
    "estimator_svf_cut": (15.0, {}, "arm2x6"),
    # with a small prior P0 the conditional test (6.12) skips updates
    "estimator_conditional": (False, {"controller.estimator_P0": 1e-3}, "arm2x6"),
    # the obstacle stiffens at 2.5 s: an alarm (at 2.737 s) restarts the estimate
    "estimator_detect_changes": (
        True,
        {
            "controller.env_compensation": "online",
            "controller.Ke_hat": 3.7819,
            "controller.De_hat": 3.8482,
            "controller.estimator_P0": 10.0,
            "controller.estimator_Tf": 1.0,
            "reference.excitation_std": 0.05,
            "environment.changes": [[2.5, 4.5, 2.0]],
            "duration": 3.0,
        },
        "arm1x2",
    ),
    "ftaucut": (30.0, {"force.integral_gain": 5.0}, "arm2x6"),
    "force_estimate": ("observer", {}, "arm2x6"),
    "model_error": (0.05, {}, "arm2x6"),
}
OTHER = {
    "force.reference": (2.5, {}),
    "force.start": (0.3, {}),
    "force.threshold": (1.5, {}),
    # the object vanishes at 2.5 s: the filtered force falls through 0.5 N, then 0.2 N
    "force.release": (0.2, {"environment.changes": ((2.5, 0.0, 0.0),)}),
    "force.integral_gain": (5.0, {}),
    "force.qmargin": (0.5, {}),  # the reach, so the press point, moves
    "environment.object_mass": (1.0, {"environment.object_damping": 50.0}),
    "environment.object_damping": (50.0, {}),
    "sensors.joint_encoder_noise": (1e-4, {}),
    "sensors.motor_encoder_noise": (1e-4, {}),
    "plant_error": (0.05, {}),
    "force.approach": ("guarded", {}),
    "force.approach_speed": (0.01, {"force.approach": "guarded"}),
    "force.approach_standoff": (0.02, {"force.approach": "guarded"}),
    "force.press_point": ((0.2, -0.3), {}),
}


def _base(preset: str, extra: dict) -> dict:
    return {**(PRESS if preset == "arm2x6" else JOINT), **extra}


def test_every_controller_key_has_a_case():
    assert {f.name for f in dataclasses.fields(ControllerParams)} <= set(CHANGES)


def _log(preset, changes):
    return simulate(tendonarm.make(preset, **changes)).data


@pytest.mark.parametrize("key", [k for k in CHANGES if k != "spring"])
def test_controller_key_changes_the_log_or_is_refused(key):
    value, extra, preset = CHANGES[key]
    base = _base(preset, extra)
    if value == "refused":
        with pytest.raises(ParameterError, match=key):
            tendonarm.make(preset, **{**base, f"controller.{key}": 1.0})
        return
    a = _log(preset, base)
    b = _log(preset, {**base, f"controller.{key}": value})
    assert a.shape != b.shape or not np.array_equal(a, b)


@pytest.mark.parametrize("key", list(OTHER))
def test_interaction_key_changes_the_log(key):
    value, extra = OTHER[key]
    base = _base("arm2x6", extra)
    a = _log("arm2x6", base)
    b = _log("arm2x6", {**base, key: value})
    assert not np.array_equal(a, b)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        (
            {
                "controller.WRFOBcut": 150.0,
                "environment.kind": "none",
                "force.reference": 0.0,
                "controller.env_compensation": "off",
            },
            "WRFOBcut",
        ),
        ({"environment.object_mass": 1e-3}, "too fast for the integrator"),
        ({"controller.Sfilcut": 300.0, "controller.force_estimate": "observer"}, "Sfilcut"),
        ({"controller.frefcut": 60.0, "force.reference": 0.0}, "frefcut"),
        ({"controller.ftaucut": 30.0, "force.reference": 0.0}, "ftaucut"),
        ({"controller.q_c_hat": 0.1}, "q_c_hat"),
        ({"force.threshold": 3.0}, "threshold"),
        ({"force.release": 1.5}, "release"),
        ({"reference.kind": "square"}, "reference"),
        ({"environment.kind": "joint", "environment.joint": 0}, "task-space"),
        ({"controller.Ke_hat": 0.0}, "Ke_hat"),
        ({"force.start": 3.0}, "force.start"),
        ({"environment.wall_point": (0.5, 0.0)}, "reach"),
        ({"force.approach_speed": 0.01}, "approach_speed"),
        ({"force.approach_standoff": 0.05}, "approach_standoff"),
    ],
)
def test_impossible_force_scenarios_are_refused_with_the_key(changes, match):
    with pytest.raises(ParameterError, match=match):
        p = tendonarm.make("arm2x6", **{**PRESS, **changes})
        simulate(p)


@pytest.mark.parametrize("key", ["DOBcut", "Grcut"])
def test_the_thesis_only_cut_offs_are_not_parameters(key):
    """Appendix B's cp.DOB_fil and cp.Gr have no place in the controller: no such key."""
    from tendonarm.config import system_from_dict

    with pytest.raises(ParameterError, match=f"unknown key 'controller.{key}'"):
        system_from_dict({"preset": "arm2x6", "controller": {key: 500.0}})


def test_an_idle_filter_is_refused_against_its_declared_default():
    """The idle-filter check compares with the dataclass's default, not a copy of it."""
    from tendonarm.model import params as params_module

    p = tendonarm.make("arm1x2")  # a joint-level contact: the workspace observer idles
    default = params_module.field_default(ControllerParams, "WRFOBcut")
    assert default == ControllerParams.__dataclass_fields__["WRFOBcut"].default
    with pytest.raises(ParameterError, match="WRFOBcut"):
        p.with_changes(**{"controller.WRFOBcut": default * 0.5})
    assert p.with_changes(**{"controller.WRFOBcut": default}) == p


def test_online_estimate_without_an_environment_is_refused():
    with pytest.raises(ParameterError, match="no contact to estimate"):
        tendonarm.make(
            "arm2x6", **{"environment.kind": "none", "controller.env_compensation": "online"}
        )


@settings(max_examples=6, deadline=None)
@example(F_ref=4.0, Ke=50.0, De=32.0)  # found by hypothesis: the impact clips 162 commands
@given(
    F_ref=st.floats(1.5, 4.0),
    Ke=st.floats(50.0, 3000.0),
    De=st.floats(1.0, 60.0),
)
def test_tensions_and_motor_torques_stay_within_their_limits(F_ref, Ke, De):
    p = tendonarm.make(
        "arm2x6",
        **{
            **PRESS,
            "environment.Ke": Ke,
            "environment.De": De,
            "controller.env_compensation": "fixed",
            "controller.Ke_hat": Ke,
            "controller.De_hat": De,
            "force.reference": F_ref,
            "duration": 5.0,
        },
    )
    res = simulate(p)
    f_ref, f = res["f_ref"], res["f"]
    assert f_ref.min() >= p.f_min and f_ref.max() <= p.f_max  # commands: always, by allocation
    # the true tensions follow the commands through the tension loop: at F_ref = 4 N on a
    # 50 N/m object the impact clips 162 commands and the tension passes f_max by 58 mN
    # (0.11 %; at the former press point, 80 % of the reach at y = -0.295 m against
    # -0.309 m now, 93 commands and 6 mN)
    assert f.min() >= p.f_min - 1e-9
    assert f.max() <= 1.002 * p.f_max, (f.max(), p.f_max)
    assert np.abs(res["tau_m"]).max() <= p.motor.torque_limit
    n_inf = res.meta["n_infeasible"]
    if n_inf:  # clipped commands are explained, with their count
        assert res.meta["notes"][0].startswith(f"{n_inf} infeasible tension commands")
    F = res["F_n"][res.time >= 4.0]
    assert abs(F.mean() - F_ref) < 0.05 * F_ref  # and it presses as asked


def test_the_online_estimate_sees_the_wall_in_task_space_or_says_why_not():
    # the preset's square reference drives the end point into its wall (Ke = 1000 N/m)
    p = tendonarm.make("arm2x6", **{"controller.env_compensation": "online", "duration": 6.0})
    with pytest.warns(RuntimeWarning, match="raise controller.estimator_P0"):
        res = simulate(p)  # P0 = 1 (N/m)^2: the conditional update (6.12) never fires
    assert res["Ke_hat"][-1] == 0.0
    res = simulate(p.with_changes(**{"controller.estimator_P0": 1e6}))
    assert res["rls_updating"].sum() > 500
    assert res["Ke_hat"][-1] == pytest.approx(1000.0, rel=0.02)
    assert res["De_hat"][-1] == pytest.approx(10.0, rel=0.3)  # 12.5 by 6 s, 10.7 by 10 s
