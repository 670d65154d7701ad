"""The controller's specification: roles, layouts and channels, tied to what the step does."""

from __future__ import annotations

import numpy as np
import pytest

import tendonarm
from tendonarm.control.filters import tustin
from tendonarm.control.spec import (
    CONTROLLER_CHANNELS,
    LAYERS,
    MEMORY,
    ROLE_ORDERS,
    ROLES,
    controller_channels,
    controller_spec,
    memory_size,
)
from tendonarm.control.stack import controller_buffers, controller_init, controller_step
from tendonarm.control.thesis import thesis_filters
from tendonarm.sim.plant import PLANT_CHANNELS, plant_arrays
from tendonarm.sim.simulator import plant_channels


@pytest.fixture(scope="module", params=["arm1x2", "arm2x6"])
def params(request):
    return tendonarm.make(request.param)


@pytest.fixture(scope="module")
def spec(params):
    return controller_spec(params)


def _response(filters, w, T):
    zi = np.exp(-1j * w * T)
    return np.prod([np.polyval(b[::-1], zi) / np.polyval(a[::-1], zi) for b, a in filters], axis=0)


def test_every_role_is_the_tustin_image_of_its_continuous_form(spec, params):
    """Each instance (a chain's sections in series) equals its continuous form at the
    warped frequency: the coefficients and the declared origin describe the same filter."""
    T = params.controller.T
    w = np.array([0.3, 3.0, 30.0, 300.0, 2000.0])
    s = 1j * 2.0 / T * np.tan(w * T / 2.0)
    for role in spec.roles:
        assert len(role.filters) == role.count * role.sections, role.name
        for k in range(role.count):
            num, den = role.continuous[k]
            h = _response(role.instance(k), w, T)
            np.testing.assert_allclose(
                h,
                np.polyval(num, s) / np.polyval(den, s),
                rtol=1e-9,
                atol=1e-12,
                err_msg=role.name,
            )
            order = max(max(len(a), len(b)) - 1 for b, a in role.instance(k)) * role.sections
            assert order == role.order, role.name
        assert role.cut == getattr(params.controller, role.cut_field)


def test_bank_rows_and_indices_follow_the_roles(spec):
    C = spec.arrays
    row = 0
    for role in spec.roles:
        assert role.first == row == getattr(C, f"i_{role.name}")
        for k, (b, a) in enumerate(role.filters):
            n = max(b.size, a.size)
            np.testing.assert_array_equal(C.fb[row + k, :n], np.pad(b, (0, n - b.size)))
            assert spec.bank.names[row + k] == f"{role.name}_{k + 1}"
        row += len(role.filters)
    assert row == len(spec.bank) == C.fb.shape[0]


def test_log_offsets_name_the_columns(spec, params):
    N, M = params.n_joints, params.n_tendons
    names = [c for c, _ in controller_channels(N, M)]
    for name, size, _ in CONTROLLER_CHANNELS:
        o = getattr(spec.arrays, f"o_{name}")
        assert names[o] == (name if size == "1" else f"{name}_1")
    P = plant_arrays(params)
    pnames = [c for c, _ in plant_channels(params)]
    for name, size, _ in PLANT_CHANNELS:
        assert pnames[getattr(P, f"o_{name}")] == (name if size == "1" else f"{name}_1")


def test_memory_slots_tile_the_memory_vector(spec, params):
    covered = np.zeros(memory_size(params.n_joints, params.n_tendons), dtype=int)
    for name, _ in MEMORY:
        sl = spec.memory[name]
        assert getattr(spec.arrays, f"m_{name}") == sl.start
        covered[sl] += 1
    assert np.all(covered == 1)


def test_one_step_writes_every_log_column_and_memory_slot(spec, params):
    """A NaN-filled log row and memory: after init and one step nothing is left unwritten,
    so every declared channel and slot is one the kernel fills."""
    N, M = params.n_joints, params.n_tendons
    C = spec.arrays
    z = spec.bank.new_state()
    cs = np.full(spec.memory_size, np.nan)
    l0 = np.zeros(M)
    q0 = np.asarray(params.arm.q0, dtype=float)
    controller_init(C, q0, z, cs, l0)
    assert np.all(np.isfinite(cs))
    log = np.full(len(spec.channels), np.nan)
    th = (l0 - params.Jj_array @ q0) / np.asarray(params.motor.radius)
    tau = np.zeros(M)
    Z = controller_buffers(C, z, cs)
    controller_step(C, Z, 0.0, q0, th, np.zeros(N), 0.0, np.zeros(M), np.zeros(N), tau, log)
    assert np.all(np.isfinite(log)), [
        c for (c, _), v in zip(spec.channels, log, strict=True) if np.isnan(v)
    ]
    assert np.all(np.isfinite(tau))


def test_layers_declare_each_name_once():
    roles = [r.name for r in ROLES]
    channels = [c[0] for c in CONTROLLER_CHANNELS]
    memory = [m[0] for m in MEMORY]
    for names in (roles, channels, memory):
        assert len(set(names)) == len(names)
    assert roles == [r.name for layer in LAYERS for r in layer.roles]


def test_thesis_filters_are_labelled_with_what_runs_them(params, spec):
    thesis = thesis_filters(params, spec.design)
    families = {thesis_family for r in ROLES for thesis_family in r.thesis}
    assert families <= {k.rstrip("_0123456789") for k in thesis.filters} | {"motor_pd"}
    not_run = {"dob", "gr", "gm", "gm_inverse", "motor_model"}  # fref, wrfob, sfil: force layer
    for role in thesis.filters:
        assert (thesis.running_as(role) == []) == (role.rstrip("_0123456789") in not_run), role
    # the running "dob" role is the RFOB's G_L on f_a, not the thesis's DOBcut filter
    b, _ = spec.role("dob").filters[0]
    np.testing.assert_array_equal(b, thesis.filters["rfob"][0])
    assert not np.allclose(b, thesis.filters["dob"][0])
    # the running pre-filter is not the thesis's gm_inverse (it inverts the exact motor loop)
    w, T = np.array([30.0, 100.0]), params.controller.T
    h_run = _response([spec.role("pref").filters[0]], w, T)
    h_thesis = _response([thesis.filters["gm_inverse"]], w, T)
    assert np.all(np.abs(h_run / h_thesis - 1.0) > 1e-2)


def test_joint_pd_parts_sum_to_the_thesis_pd(spec, params):
    """C_P + C_D = the thesis's PD with filter (joint_pd_j), joint by joint."""
    T = params.controller.T
    thesis = thesis_filters(params, spec.design)
    w = np.array([0.5, 5.0, 50.0, 500.0])
    _, p_parts, d_parts = spec.joint_pd()
    for j in range(params.n_joints):
        h = _response([p_parts[j]], w, T) + _response([d_parts[j]], w, T)
        np.testing.assert_allclose(h, _response([thesis.filters[f"joint_pd_{j + 1}"]], w, T))
    # a qTC override re-places the triple pole with the same split
    (Kp, _, wc), p2, _ = spec.joint_pd(qTC=7.0)
    np.testing.assert_allclose(p2[0][0], tustin([Kp[0] * wc[0]], [1.0, wc[0]], T)[0])


def test_each_role_runs_at_its_declared_order_and_a_wrong_declaration_is_refused(
    spec, params, monkeypatch
):
    """The compiled step runs each role at ``ROLE_ORDERS`` (a constant): the bank must agree."""
    for role in spec.roles:
        rows = slice(role.first, role.first + role.count * role.sections)
        assert set(spec.bank.orders[rows]) == {ROLE_ORDERS[role.name]}, role.name
    monkeypatch.setitem(ROLE_ORDERS, "mpd", 2)
    with pytest.raises(ValueError, match="'mpd' is declared of order 2 per filter"):
        controller_spec(params)
