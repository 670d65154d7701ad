"""The contact figure draws each model where its fit is: offsets and contact angles included."""

from __future__ import annotations

import numpy as np
import pytest

from tendonarm.ident.diagnostics.contact_plot import plot_contact
from tendonarm.ident.pipeline.identify import identify_contact
from tendonarm.ident.synthetic import synthetic_hunt_crossley_log

NOISE = 0.002


@pytest.mark.parametrize("contact", ["held", "intermittent"])
def test_the_drawn_model_lies_on_the_measured_torque(contact):
    """A held contact has no free motion: Hunt-Crossley fits its own torque offset,
    which the figure must take off the model as it takes it off the data."""
    t, q, tau = synthetic_hunt_crossley_log(
        60.0, 1.5, 8.0, q_c=0.1, contact=contact, torque_offset=0.05, noise_std=NOISE, rng=1
    )
    res = identify_contact(t, q, tau, model="hc")
    assert res.segmentation.continuous == (contact == "held")
    fig = plot_contact(res)
    a1, a2 = fig.axes[:2]
    lines = {ln.get_label(): ln for ln in a2.get_lines()}
    measured = lines["measured"].get_ydata()
    model = np.asarray(lines["Hunt-Crossley in contact"].get_ydata(), float)
    inside = np.isfinite(model)
    assert inside.mean() > 0.3
    assert np.sqrt(np.mean((model[inside] - measured[inside]) ** 2)) < 3 * NOISE
    # the penetration panel: the model's quasi-static curve reaches the data's peak
    curve = next(ln for ln in a1.get_lines() if ln.get_label().startswith("Hunt-Crossley"))
    peak = np.quantile(measured[inside], 0.99)
    assert abs(np.max(curve.get_ydata()) / peak - 1) < 0.15
    assert a1.get_xlabel().startswith("penetration q - q_c [rad]")
    assert a2.get_ylabel() == "torque - sensor offset [Nm]"


def test_a_hysteretic_laws_branches_are_drawn_apart_over_the_measured_loops():
    """Each law's prediction at the in-contact samples: loading solid, unloading dashed,
    on the measured samples' baseline, broken between the contact segments."""
    from tendonarm.ident.materials.data import contact_data_of

    t, q, tau = synthetic_hunt_crossley_log(
        60.0, 1.5, 8.0, q_c=0.1, contact="intermittent", torque_offset=0.05, noise_std=NOISE,
        rng=1,
    )  # fmt: skip
    res = identify_contact(t, q, tau, model="hc")
    data = contact_data_of(res)
    loading = data.dq > 0
    fig = plot_contact(res, branches=[("law (fit 99 %)", data.y, loading, "tab:red")])
    a1 = fig.axes[0]
    lines = {ln.get_label(): ln for ln in a1.get_lines()}
    up, down = lines["law (fit 99 %), loading"], lines["law (fit 99 %), unloading"]
    assert up.get_linestyle() == "-" and down.get_linestyle() == "--"
    y_up = np.asarray(up.get_ydata(), float)
    y_down = np.asarray(down.get_ydata(), float)
    # each sample on exactly one branch (or a segment's end, where the line breaks)
    ends = np.r_[np.diff(data.sid) != 0, False]
    assert np.array_equal(np.isfinite(y_up), loading & ~ends)
    assert np.array_equal(np.isfinite(y_down), ~loading & ~ends)
    # drawn where the measured torque is drawn: the prediction here is the data itself
    measured = res.tau[res.segmentation.index()] - res.torque_offset
    assert np.allclose(y_up[loading & ~ends], measured[loading & ~ends])
    assert data.n_seg > 3


def test_a_hysteretic_law_is_drawn_with_its_branches():
    from tendonarm.ident.materials.synthetic import synthetic_material_log

    t, q, tau, _ = synthetic_material_log(
        "sls", {"k": 3.0, "k_m": 4.0, "tau_r": 0.1}, rng=7, duration=3.0, n_press=6
    )
    res = identify_contact(t, q, tau, model="sls")
    fig = plot_contact(res)
    lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines()}
    branch = lines[f"sls: loading and unloading (fit {res.fit_percent:.1f} %)"]
    np.testing.assert_allclose(
        branch.get_ydata(), res.fit.yhat[:: max(1, res.fit.yhat.size // 6000)]
    )
    assert "standard linear solid" in fig.axes[0].get_xlabel()
