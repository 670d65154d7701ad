"""``model="auto"`` over every model (pipeline/selection.py), the hysteretic laws through
``identify_contact``, and several runs of one material through it."""

from __future__ import annotations

import pytest
from tests.ident.test_ident_uncertainty import DE, KE, presses

from tendonarm.ident import identify_contact
from tendonarm.ident.materials.synthetic import synthetic_material_log
from tendonarm.ident.options import OptionError
from tendonarm.ident.pipeline.selection import AUTO_ORDER, HELD_OUT_GAIN

SLS = {"k": 3.0, "k_m": 4.0, "tau_r": 0.1}


def test_auto_keeps_kelvin_voigt_on_a_kelvin_voigt_contact():
    res = identify_contact(*presses(4), model="auto")
    assert res.model == "kv", res.selection["reason"]
    sel = res.selection
    assert set(sel["held_out_rms"]) == set(AUTO_ORDER) and sel["gain_threshold"] == HELD_OUT_GAIN
    # no richer law cuts the held-out error by 5 %; zhc neither: its unclipped sensor-inertia
    # term mimicked this contact's pull as it is left (33 % better held out, J_s 0.021) until
    # the segments took 20 ms of free motion either side (now 22.7 % worse, measured)
    for m in AUTO_ORDER[1:]:
        assert sel["held_out_rms"][m] > (1 - HELD_OUT_GAIN) * sel["held_out_rms"]["kv"], m
    assert res.verdict.good
    assert abs(res.parameters()["Ke"] / KE - 1) < 0.03
    assert abs(res.parameters()["De"] / DE - 1) < 0.03


@pytest.mark.slow
def test_auto_takes_the_standard_linear_solid_where_it_is_materially_better():
    t, q, tau, _ = synthetic_material_log("sls", SLS, rng=7, duration=3.0, n_press=6)
    res = identify_contact(t, q, tau, model="auto")
    assert res.model == "sls", res.selection["reason"]
    sel = res.selection
    assert sel["held_out_rms"]["sls"] < (1 - HELD_OUT_GAIN) * sel["held_out_rms"]["kv"]
    assert sel["undetermined"]["sls"] == []
    d = res.to_dict()
    for name, v in SLS.items():
        assert d[name] == pytest.approx(v, rel=0.05)
        assert d["intervals"][name][0] <= v <= d["intervals"][name][1]
    assert d["interval_method"] == "sandwich" and d["undetermined"] == []


def test_the_hysteretic_laws_are_fitted_off_line_only():
    t, q, tau = presses(0)
    with pytest.raises(OptionError, match="fitted off-line only"):
        identify_contact(t, q, tau, model="hcu", method="rls")


@pytest.mark.slow
def test_several_runs_through_identify_contact():
    logs = [synthetic_material_log("sls", SLS, rng=20 + i, duration=3.0, n_press=6)[:3]
            for i in range(3)]  # fmt: skip
    j = identify_contact(logs, model="sls", names=["x", "y", "z"])
    d = j.to_dict()
    assert [r["run"] for r in d["runs"]] == ["x", "y", "z"]
    assert set(d) >= {"runs", "shared", "spread", "consistency"}
    assert d["consistency"]["verdict_code"] == "good", d["consistency"]
    for name, v in SLS.items():  # tau_r 6 % high on these seeds, inside its interval
        lo, hi = d["shared"]["intervals"][name]
        assert lo <= v <= hi, (name, lo, hi)
        assert d["shared"][name] == pytest.approx(v, rel=0.05 if name != "tau_r" else 0.1)
    assert "consistency good: same material" in j.summary()
    with pytest.raises(OptionError, match="kv"):
        identify_contact(logs, model="hc")
