"""The two-branch bound (materials/bound.py) and the data-limit note of ``identify_contact``."""

from __future__ import annotations

from tendonarm.ident import identify_contact
from tendonarm.ident.materials.bound import two_branch_bound
from tendonarm.ident.materials.data import contact_data_of
from tendonarm.ident.materials.synthetic import synthetic_material_log

ZHC = {"k": 8.0, "n": 1.4, "k_m": 2.0, "tau_r": 0.1, "J_s": 4e-4}


def _notes(result):
    return [n for n in result.notes if n.startswith("data limit: ")]


def test_a_relaxing_material_read_through_the_sensors_inertia_is_beyond_a_two_branch_law():
    # the zhc law relaxes (tau_r 0.1 s) and the gauge reads J_s times the acceleration: no
    # force of the penetration alone on two branches explains 90 % of it, zhc does
    t, q, tau, _ = synthetic_material_log("zhc", ZHC, rng=0, duration=2.0, n_press=4)
    hcu = identify_contact(t, q, tau, model="hcu")
    bound = two_branch_bound(contact_data_of(hcu), hcu.fit.q_c_segments)
    assert 70.0 < bound < 88.0 and hcu.fit_percent < bound + 2.0  # measured 81.3, 81.3
    (note,) = _notes(hcu)
    assert f"explains {bound:.1f} % of the contact torque" in note
    assert "no such law reaches 90 %" in note
    zhc = identify_contact(t, q, tau, model="zhc")
    assert zhc.fit_percent > 90.0 and _notes(zhc) == []  # measured 94.2: no note
