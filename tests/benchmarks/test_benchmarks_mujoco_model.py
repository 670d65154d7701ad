"""benchmarks/mujoco_model.py: the MJCF of arm2x6 is tendonarm's plant (routing, springs)."""

import importlib.util

import numpy as np
import pytest

import tendonarm
from benchmarks.mujoco_model import mid_range_stiffness, mujoco_xml


def test_mujoco_model_is_the_arm2x6_plant():
    p = tendonarm.make("arm2x6")
    xml = mujoco_xml(p)
    assert xml.count("<fixed ") == 6 and xml.count('type="hinge"') == 8
    assert 'springlength="-1 0"' in xml and 'timestep="0.001"' in xml
    k = mid_range_stiffness(p)
    # the SAT stiffness z = a2 (f + a1) at f_max / 2 = 27.3 N: about 6 kN/m
    assert np.all((k > 5000) & (k < 7000))
    if importlib.util.find_spec("mujoco") is None:
        pytest.skip("mujoco not installed (optional: pip install mujoco)")
    import mujoco

    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    assert (m.nq, m.nu, m.ntendon) == (8, 6, 6)
    # tendon length = r theta + Jj q, the elongation of tendonarm's routing
    d.qpos[:] = [0.3, -0.2, 0.1, 0.2, -0.1, 0.05, 0.0, -0.3]
    mujoco.mj_forward(m, d)
    q, th = d.qpos[:2], d.qpos[2:]
    l_expected = np.asarray(p.motor.radius) * th + p.Jj_array @ q
    np.testing.assert_allclose(d.ten_length, l_expected, rtol=1e-12, atol=1e-15)
    # pull-only: a slack tendon carries no force, a stretched one k l
    f = -np.asarray(d.ten_length) * k
    passive = d.qfrc_passive[2:] + np.asarray(p.motor.damping) * d.qvel[2:]
    np.testing.assert_allclose(
        passive, np.where(d.ten_length > 0, f, 0.0) * p.motor.radius, rtol=1e-9, atol=1e-12
    )
