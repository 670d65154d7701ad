"""Every experiment in quick mode: the acceptance criteria, the results.json keys, the figures.

The numbers are pinned to independent facts: beta = exp(-T/Tf) (Table 5.1), the
simulated truth of each scenario (E1, E5), the PD's static balance
Kp / (Kp + Ke) (E3), the generators' known periods (E4).
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from tendonarm.errors import TendonarmError
from tendonarm.experiments import EXPERIMENTS, Table, experiment_table, select
from tendonarm.experiments._common import format_cell

ROOT = Path(__file__).resolve().parents[2]

REQUIRED = {
    "T1": {"beta"},
    "E1": {"truth", "oe", "ls", "rls"},
    "E2": {
        "rms_stiffness_error_old",
        "rms_stiffness_error_new",
        "rms_joint_error_old",
        "rms_joint_error_new",
    },
    "E3": {"dc_gain_db_without", "dc_gain_db_with"},
    "E4": {"lcg", "lfg"},
    "E5": {
        "Ke_final",
        "De_final",
        "rms_error_none",
        "rms_error_conventional",
        "rms_error_proposed",
    },
    "E6": {
        "force_error_percent",
        "observer_rms_error_percent",
        "Ke_hat_final",
        "Ke_true",
        "peak_force_at_impact_N",
        "impact_peak_N",
        "settling_time_s",
        "noisy",
        "plant_mismatch",
        "controller_model_error",
        "linear_prediction_error_percent",
    },
}


@pytest.fixture(scope="module")
def results():
    fractions = {}
    out = {}
    for key, spec in EXPERIMENTS.items():
        seen = []
        out[key] = spec.run(quick=True, rng=0, progress=seen.append)
        fractions[key] = seen
    out["_progress"] = fractions
    return out


def test_registry_order_and_selection():
    assert list(EXPERIMENTS) == ["T1", "E1", "E2", "E3", "E4", "E5", "E6"]
    assert [s.id for s in select("e5, E1")] == ["E1", "E5"]
    assert [s.id for s in select(None)] == list(EXPERIMENTS)
    with pytest.raises(TendonarmError, match="unknown experiment E9"):
        select("E1,E9")


def test_design_md_experiment_table_is_the_registry():
    text = (ROOT / "docs" / "design.md").read_text(encoding="utf-8")
    begin = text.index("<!-- experiment table:")
    block = text[text.index("\n", begin) + 1 : text.index("<!-- end of the experiment table -->")]
    assert block == experiment_table(), (
        "docs/design.md's experiment table differs from tendonarm.experiments.EXPERIMENTS: "
        "paste experiment_table() between its markers"
    )
    ids = [line.split("|")[1].strip() for line in block.splitlines()[2:]]
    assert ids == list(EXPERIMENTS)


def test_e6_results_json_has_the_issues_keys(results):
    d = results["E6"].to_dict()
    controllers = {
        "old", "conventional", "proposed", "proposed_integral", "old_integral",
        "conventional_integral",
    }  # fmt: skip
    assert set(d["force_error_percent"]) == controllers
    assert set(d["impact_peak_N"]) == controllers | {"proposed_limited"}
    assert set(d["settling_time_s"]) == controllers | {"proposed_limited"}
    noisy = d["noisy"]
    assert set(noisy["force_error_percent"]) == controllers
    assert {"observer_rms_error_percent", "Ke_hat_final", "Ke_true"} <= set(noisy)
    assert noisy["noise"]["sensors.motor_encoder_noise"] > 0.0
    assert len(d["plant_mismatch"]["force_error_percent"]) == 5
    assert set(d["linear_prediction_error_percent"]) == {"old", "conventional"}
    # the noisy runs are noisy: their observer error differs from the noise-free one
    assert noisy["observer_rms_error_percent"] != d["observer_rms_error_percent"]
    # the guarded approach is the lower impact, the thesis's direct one stays as it was
    assert d["impact_peak_N"]["proposed_limited"] < 0.5 * d["impact_peak_N"]["proposed"]


def test_progress_is_monotonic_and_completes(results):
    for key, seen in results["_progress"].items():
        assert seen, key
        assert all(0.0 <= a <= b <= 1.0 for a, b in itertools.pairwise(seen)), key
        assert seen[-1] == 1.0, key


@pytest.mark.parametrize("key", list(REQUIRED))
def test_results_json_keys_and_serialisable(results, key):
    d = results[key].to_dict()
    assert REQUIRED[key] <= set(d)
    json.dumps(d, allow_nan=False)
    for sub in ("truth", "oe", "ls", "rls"):
        if key == "E1":
            assert {"Ke", "De"} <= set(d[sub])
    if key == "E4":
        assert {"statistic", "passed"} <= set(d["lcg"]) and {"statistic", "passed"} <= set(
            d["lfg"]
        )


@pytest.mark.parametrize("key", list(REQUIRED))
def test_acceptance_checks_pass(results, key):
    checks = results[key].checks()
    assert checks, key
    assert all(checks.values()), {k: v for k, v in checks.items() if not v}


def test_t1_beta_is_exp_minus_T_over_Tf(results):
    beta = results["T1"].to_dict()["beta"]
    assert set(beta) == {"0.1", "1", "10"}
    for tf, b in beta.items():
        assert b == pytest.approx(math.exp(-0.001 / float(tf)), rel=1e-15)
    assert round(beta["0.1"], 2) == 0.99 and round(beta["10"], 4) == 0.9999


def test_e1_every_method_within_5_percent(results):
    d = results["E1"].to_dict()
    for m in ("oe", "ls", "rls"):
        assert d[m]["Ke"] == pytest.approx(3.7819, rel=0.05)
        assert d[m]["De"] == pytest.approx(3.8482, rel=0.05)
    assert d["thesis"]["RLS algorithm"] == {"Ke": 3.821, "De": 3.658}


def test_e3_dc_gains(results):
    r = results["E3"]
    Kp, Ke = r.loop.Kp, r.loop.Ke
    assert r.dc_gain_db_without == pytest.approx(20 * math.log10(Kp / (Kp + Ke)), abs=0.01)
    assert abs(r.dc_gain_db_with) < 0.01
    # the non-linear simulation stops Ke/(Kp+Ke) short without the feedback
    assert r.sim_error_fraction["without"] == pytest.approx(Ke / (Kp + Ke), abs=0.02)
    assert abs(r.sim_error_fraction["with"]) < 0.02
    # the linear loop predicts the simulated step (both start from rest on the contact)
    for key in ("without", "with"):
        err = np.max(np.abs(r.sim_q[key] - r.sim_q_lin[key]))
        assert err < 0.1 * 0.1, key


def test_e4_verdicts(results):
    d = results["E4"].to_dict()
    assert not d["lcg"]["passed"] and d["lcg"]["statistic"] > 10 * d["lcg"]["bound"]
    assert d["lfg"]["passed"] and d["lcg_faithful"]["passed"]
    # the low-bits LCG has period 16: its first 16 samples repeat
    x = results["E4"].signals["lcg"]
    np.testing.assert_array_equal(x[:16], x[16:32])


def test_e5_ordering_and_convergence(results):
    d = results["E5"].to_dict()
    assert d["rms_error_proposed"] < d["rms_error_conventional"] < d["rms_error_none"]
    assert d["Ke_final"] == pytest.approx(3.4490, rel=0.02)
    assert d["De_final"] == pytest.approx(3.6120, rel=0.02)
    assert d["rls_updates"] > 0


def test_e2_identified_beat_old_in_joints(results):
    d = results["E2"].to_dict()
    assert d["rms_joint_error_new"] < d["rms_joint_error_old"]
    assert d["rms_stiffness_error_new"] < d["rms_stiffness_error_old"]
    assert d["n_infeasible"]["old"] > 0 == d["n_infeasible"]["new"]


@pytest.mark.parametrize("key", list(REQUIRED))
def test_figures_are_labelled(results, key):
    figs = results[key].figures()
    assert figs
    for name, fig in figs.items():
        axes = [a for a in fig.axes if a.has_data()]
        assert axes, name
        assert any(a.get_xlabel() for a in axes), name
        assert any(a.get_ylabel() for a in axes), name
        for a in axes:
            if a.get_ylabel():
                assert "[" in a.get_ylabel(), (name, a.get_ylabel())  # a unit
        assert any(a.get_legend() is not None for a in axes), name


@pytest.mark.parametrize("key", list(REQUIRED))
def test_tables_and_summary(results, key):
    r = results[key]
    tables = r.tables()
    assert tables
    for t in tables.values():
        assert isinstance(t, Table)
        json.dumps(t.to_dict(), allow_nan=False)
        assert t.title in t.to_text()
    assert len(r.summary()) > 80


def test_tables_carry_the_seeds_numbers(results):
    text = "\n".join(
        t.to_text() for r in results.values() if hasattr(r, "tables") for t in r.tables().values()
    )
    for seed_number in ("3.821", "3.658", "70.106", "0.9999", "3.449", "3.612", "1000"):
        assert seed_number in text, seed_number


def test_table_cells():
    assert format_cell(None) == "—" and format_cell(float("nan")) == "—"
    assert format_cell(True) == "yes" and format_cell(3.78190001) == "3.7819"
    assert format_cell(1.5e-5) == "1.5e-05"
    with pytest.raises(ValueError, match="cells"):
        Table("t", "T", ("a", "b"), ((1,),))


def test_full_mode_repeats_over_seeds(monkeypatch):
    import tendonarm.experiments.e1 as e1
    import tendonarm.experiments.e5 as e5

    monkeypatch.setattr(e1, "N_REPEATS", 1)
    monkeypatch.setattr(e5, "N_REPEATS", 1)
    r5 = e5.run_e5(quick=False, rng=3)
    rep = r5.to_dict()["repeats"]
    assert rep["n_seeds"] == 2 and rep["ordering_holds"] == 2
    assert rep["max_relative_estimate_error"] < 0.02
    # another seed gives another excitation, so another estimate
    assert r5.repeat_final[0] != (r5.Ke_final, r5.De_final)
    r1 = e1.run_e1(quick=False, rng=3)
    rep1 = r1.to_dict()["repeats"]
    assert rep1["n_seeds"] == 2
    assert all(rep1[m]["max_relative_error"] < 0.05 for m in ("oe", "ls", "rls"))
    assert all(r1.checks().values()) and all(r5.checks().values())
