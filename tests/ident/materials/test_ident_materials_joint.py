"""Several seeded runs of one material fitted together, and of two materials told apart."""

from __future__ import annotations

import pytest

from tendonarm.ident.materials.data import contact_data
from tendonarm.ident.materials.joint import fit_runs
from tendonarm.ident.materials.synthetic import synthetic_material_log

TRUE = {"k": 3.0, "k_m": 4.0, "tau_r": 0.1}


def _runs(params_per_run):
    out = []
    for seed, params in enumerate(params_per_run):
        t, q, tau, _ = synthetic_material_log(
            "sls", params, rng=100 + seed, duration=3.0, n_press=6
        )
        out.append(contact_data(t, q, tau)[0])
    return out


@pytest.mark.slow
def test_three_runs_of_one_material_share_its_parameters():
    j = fit_runs(_runs([TRUE] * 3), "sls")
    d = j.to_dict()
    assert set(d) >= {"runs", "shared", "spread", "consistency"}
    assert len(d["runs"]) == 3
    for name, v in TRUE.items():
        assert j.shared.params[name] == pytest.approx(v, rel=0.05)
        lo, hi = j.shared.intervals[name]
        assert lo <= v <= hi
        assert j.spread[name]["min"] <= j.shared.params[name] <= j.spread[name]["max"]
    assert d["consistency"]["verdict"] == "good: same material", d["consistency"]
    assert d["consistency"]["verdict_code"] == "good"
    assert d["consistency"]["ratio"] < 1.1


@pytest.mark.slow
def test_a_stiffer_run_is_not_the_same_material():
    stiff = dict(TRUE, k=6.0)
    j = fit_runs(_runs([TRUE, TRUE, stiff]), "sls")
    assert j.consistency["verdict"].startswith("poor: not the same material"), j.consistency
    assert j.consistency["verdict_code"] == "not_same_material"
    assert len(j.consistency["verdict_reasons"]) == len(j.consistency["verdict_reason_codes"])
    assert j.consistency["ratio"] > 1.5
    assert j.consistency["p_value"] < 0.05
