"""ForceParams' docstring against what the force task does (E6's scenario, the old controller).

Each claim the docstring makes is found in it and then checked on a simulation, so that the
text cannot drift from the code again: pressing begins at ``start`` without waiting for the
contact detection; the threshold gates only the integral; the integral adds a force to the
feed-forward and leaves the position reference where it is.
"""

from __future__ import annotations

import numpy as np
import pytest

from tendonarm.experiments.e6 import e6_params
from tendonarm.model.params import ForceParams
from tendonarm.sim import simulate

DOC = " ".join(ForceParams.__doc__.split())


@pytest.fixture(scope="module")
def runs():
    # the old controller: Ke_hat = 1000 N/m, so the contact comes well after the start
    return {ki: simulate(e6_params("old", **{"force.integral_gain": ki})) for ki in (0.0, 5.0)}


def test_pressing_begins_at_start_without_waiting_for_the_detection(runs):
    assert "pressing begins at ``start`` whether or not a contact is detected" in DOC
    res = runs[0.0]
    t = res.time
    contact = res["contact"].ravel() > 0.5
    first = t[contact][0]
    start = res.params.force.start
    assert first > start + 0.5  # the contact is detected long after the start
    between = (t > start + 0.05) & (t < first)
    assert np.all(res["d_ref"].ravel()[between] > 0.0)  # the reference is already pressing
    q_ref = res["q_ref"]
    np.testing.assert_allclose(
        q_ref[t <= start], np.broadcast_to(q_ref[0], q_ref[t <= start].shape), atol=1e-9
    )
    assert np.abs(q_ref[between][-1] - q_ref[0]).max() > 0.1  # and has moved towards the object


def test_the_integral_adds_a_force_and_leaves_the_position_reference(runs):
    assert "is added to the force fed forward" in DOC
    assert "the position reference itself does not move" in DOC
    assert "the force integral runs only while it does" in DOC
    a, b = runs[0.0], runs[5.0]
    np.testing.assert_array_equal(a["d_ref"], b["d_ref"])  # the same depth beyond the surface
    t = a.time
    first = t[b["contact"].ravel() > 0.5][0]
    before = t < first
    # before the detection the two runs are the same run: the integral waits for the contact
    np.testing.assert_array_equal(a["tau_env_hat"][before], b["tau_env_hat"][before])
    after = t > first + 1.0
    assert np.abs(a["tau_env_hat"][after] - b["tau_env_hat"][after]).max() > 1e-3
    # and what it adds removes the error the wrong Ke_hat leaves
    w = t >= 5.0
    err_a = abs(a["F_n"].ravel()[w].mean() - 2.0)
    err_b = abs(b["F_n"].ravel()[w].mean() - 2.0)
    assert err_b < 0.05 * err_a
