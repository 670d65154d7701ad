"""The in-loop estimate of a simulated run, judged: the issue's arm1x2 Ke = 8 run, E5.

Issue #21's case: arm1x2 pressing a joint obstacle of Ke = 8 Nm/rad, De = 2.5 Nm s/rad
at q_c = 0.2 rad with a 0.4 rad / 4 s sine from q0 = 0 (in contact 31 % of the time,
intermittently), on-line RLS from the preset's start (0, 0) with P0 = 1. It ends well
below 8; the judgement must say so, and say why, consistently with its own sd.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import tendonarm
from tendonarm.experiments.e5 import DE_TRUE, KE_TRUE, e5_params
from tendonarm.experiments.e6 import e6_params
from tendonarm.ident.diagnostics import VerdictCode
from tendonarm.sim import simulate
from tendonarm.sim.online_estimate import OnlineEstimate, OnlineJudge

KE, DE = 8.0, 2.5
ISSUE = {
    "environment.Ke": KE, "environment.De": DE, "reference.kind": "sine",
    "reference.amplitude": (0.4,), "reference.period": 4.0,
    "controller.env_compensation": "online",
}  # fmt: skip
KEYS = {"Ke", "Ke_std", "De", "De_std", "converged", "verdict", "verdict_code"}


@pytest.fixture(scope="module")
def issue_run():
    return simulate(tendonarm.make("arm1x2", **ISSUE, duration=24.0))


@pytest.mark.parametrize("end", [20.0, 22.5, 24.0])
def test_the_issue_run_is_poor_and_says_that_its_start_holds_it_back(issue_run, end):
    res = issue_run.window(0.0, end)
    est = OnlineEstimate.from_dict(OnlineJudge(res.params).add(res).result())
    # 19 % low at 20 s, 10.5 % at 22.5 s (the issue's 7.12 was 11 %), 8 % at 24 s
    assert est.Ke < 0.93 * KE
    # the sd from P does not cover the truth ...
    assert abs(est.Ke - KE) > 10 * est.Ke_std
    # ... so the verdict is poor, and its reason accounts for the error
    assert not est.converged and not est.good
    assert est.verdict_code == VerdictCode.ONLINE_NOT_CONVERGED.value
    assert est.verdict.startswith("poor: not converged: the start (Ke 0 Nm/rad")
    pull = est.details["pull"]
    assert est.Ke - pull[0] == pytest.approx(KE, rel=0.01)
    assert est.De - pull[1] == pytest.approx(DE, rel=0.02)
    # the information matrix rebuilt from the logged regressors is the kernel's P
    assert est.details["P_rebuilt"][0] == pytest.approx(res["P_Ke"][-1], rel=1e-6)
    assert est.details["P_rebuilt"][1] == pytest.approx(res["P_De"][-1], rel=1e-6)


def test_simulate_puts_the_judgement_into_meta_and_the_result(issue_run):
    d = issue_run.meta["online_estimate"]
    assert KEYS <= set(d) <= KEYS | {"verdict_reasons", "verdict_reason_codes", "details"}
    assert d["Ke"] == issue_run["Ke_hat"][-1] and d["De"] == issue_run["De_hat"][-1]
    est = issue_run.online_estimate
    assert isinstance(est, OnlineEstimate) and est.to_dict() == d
    json.dumps(issue_run.sidecar()["meta"]["online_estimate"])  # it reaches log.json


def test_the_same_run_from_the_off_line_start_converges_and_is_good():
    start = {"controller.Ke_hat": 3.7819, "controller.De_hat": 3.8482}  # Table 5.2
    res = simulate(tendonarm.make("arm1x2", **ISSUE, **start, duration=20.0))
    est = res.online_estimate
    assert est.good and est.converged, est.verdict
    assert est.Ke == pytest.approx(KE, rel=0.02) and est.De == pytest.approx(DE, rel=0.02)


def test_e5s_on_line_estimate_is_good():
    est = simulate(e5_params("proposed")).online_estimate
    assert est.good and est.converged, est.verdict
    assert est.Ke == pytest.approx(KE_TRUE, rel=0.005)
    assert est.De == pytest.approx(DE_TRUE, rel=0.005)
    assert est.Ke_std > 0 and est.De_std > 0


def test_e6s_task_space_estimate_is_good_and_its_p_is_the_kernels():
    res = simulate(e6_params("proposed"))  # a wall in N/m from the force sensor
    est = res.online_estimate
    assert est.good and est.converged, est.verdict
    assert est.Ke == pytest.approx(res.params.environment.Ke, rel=0.005)
    assert est.De == pytest.approx(res.params.environment.De, rel=0.02)
    assert est.details["P_rebuilt"][0] == pytest.approx(res["P_Ke"][-1], rel=1e-6)
    assert est.details["P_rebuilt"][1] == pytest.approx(res["P_De"][-1], rel=1e-6)


def test_a_run_without_on_line_estimation_has_none():
    res = simulate(tendonarm.make("arm1x2"), duration=0.5)
    assert res.meta["online_estimate"] is None and res.online_estimate is None
    assert res.sidecar()["meta"]["online_estimate"] is None


def test_the_cli_prints_it_and_its_log_json_holds_what_simulate_gives(
    issue_run, tmp_path, issue21_toml
):
    toml = issue21_toml(tmp_path / "issue.toml", 20.0)
    out = tmp_path / "run"
    run = subprocess.run(
        [sys.executable, "-m", "tendonarm", "simulate", str(toml), "--out", str(out),
         "--no-figures"], capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    line = [s for s in run.stdout.splitlines() if s.startswith("on-line estimate:")]
    assert len(line) == 1
    assert line[0].startswith("on-line estimate: Ke 6.478 +- 0.022 Nm/rad, De 2.125 +- 0.014")
    assert "not converged; poor: not converged" in line[0]
    streamed = json.loads((out / "log.json").read_text())["meta"]["online_estimate"]
    memory = OnlineJudge(issue_run.params).add(issue_run.window(0.0, 20.0)).result()
    assert streamed["verdict"] == memory["verdict"]
    for key in ("Ke", "Ke_std", "De", "De_std"):
        assert streamed[key] == pytest.approx(memory[key], rel=1e-9)
