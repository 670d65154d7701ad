"""`tendonarm bench --quick --json` once; the harness and the baselines on small inputs.

No timing assertions: only that every figure exists, is positive and finite,
and that the baselines compute the same estimates as tendonarm.
"""

import importlib.util
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

import tendonarm
from tendonarm.bench import baselines as bl
from tendonarm.bench.harness import Baseline, BenchReport, Figure, format_value, summarize
from tendonarm.bench.mujoco_model import mid_range_stiffness, mujoco_xml
from tendonarm.cli import cli

REQUIRED = (
    "closed_loop_realtime_factor",
    "python_step_us",
    "batch_seconds",
    "rls_ns_per_sample",
    "rls_update_us",
    "oe_fit_ms",
    "ls_fit_ms",
    "compile_cold_s",
    "compile_cached_s",
)


def _positive_finite(v):
    return isinstance(v, int | float) and math.isfinite(v) and v > 0


@pytest.mark.slow
def test_bench_quick_json_has_every_figure_positive_and_finite():
    proc = subprocess.run(
        [sys.executable, "-m", "tendonarm", "bench", "--quick", "--json", "--no-progress"],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout)
    for key in REQUIRED:
        assert _positive_finite(out[key]), (key, out.get(key))
    assert out["quick"] is True
    assert isinstance(out["baselines"], dict) and out["baselines"]
    for name, value in out["baselines"].items():
        # a baseline is measured, or says why not (mujoco, padasip are optional)
        assert _positive_finite(value) or name in out["unavailable"], name
    for name in (
        "closed_loop_uncompiled_realtime_factor",
        "batch_python_loop_s",
        "rls_numpy_ns_per_sample",
        "rls_python_ns_per_sample",
    ):
        assert _positive_finite(out["baselines"][name]), name
    for fig in out["figures"]:
        assert fig["statistic"] and fig["unit"]
        for b in fig["baselines"]:
            assert (b["speedup"] is None) == (b["value"] is None)
    if importlib.util.find_spec("mujoco") is None:
        assert "not installed" in out["unavailable"]["mujoco_rollout_realtime_factor"]


def test_cli_rejects_bad_options_with_one_line():
    r = CliRunner().invoke(cli, ["bench", "--only", "nonsense"], standalone_mode=False)
    assert r.exception is not None and "unknown part" in str(r.exception)
    proc = subprocess.run(
        [sys.executable, "-m", "tendonarm", "bench", "--batch-runs", "0"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and proc.stderr.startswith("error:")


def test_cli_text_report_of_one_part():
    r = CliRunner().invoke(
        cli, ["bench", "--quick", "--only", "offline", "--in-process", "--no-progress"]
    )
    assert r.exit_code == 0, r.output
    assert "QUICK mode" in r.output
    assert "output-error" in r.output and "vs scipy" in r.output and "faster" in r.output


def test_speedup_direction_targets_and_report_layout():
    base = Baseline("b", 2.0, "other")
    rate = Figure(
        "r",
        8.0,
        "x",
        "rate",
        "min of 3",
        higher_is_better=True,
        target=10.0,
        baselines=(base, Baseline("m", None, "missing", "not installed")),
    )
    time_ = Figure("t", 0.5, "s", "time", "min of 3", target=1.0, baselines=(base,))
    assert rate.speedup(base) == 4.0 and time_.speedup(base) == 4.0
    assert rate.meets_target is False and time_.meets_target is True
    assert rate.speedup(rate.baselines[1]) is None
    rep = BenchReport(quick=True)
    rep.add(rate, time_)
    d = rep.to_dict()
    json.dumps(d)
    assert d["r"] == 8.0 and d["baselines"] == {"b": 2.0, "m": None}
    assert d["unavailable"] == {"m": "not installed"} and d["speedups"]["t/b"] == 4.0
    text = rep.format_text()
    assert "4x faster" in text and "not installed" in text and "NOT met" in text
    assert summarize([3.0, 1.0, 2.0]) == (1.0, "min of 3")
    assert summarize([3.0, 1.0, 2.0], "median") == (2.0, "median of 3")
    assert format_value(1234.4, "ns") == "1,234 ns" and format_value(None, "s") == "n/a"


def test_rls_baselines_agree_with_tendonarm_and_an_exact_solution():
    from tendonarm.bench.ident_bench import BETA, P0, compiled_rls_run, synthetic_regression

    G, y = synthetic_regression(3000, rng=1)
    ref = compiled_rls_run(G, y)
    np.testing.assert_allclose(bl.numpy_rls(G, y, BETA, P0), ref, rtol=1e-9)
    py = bl.python_rls(G[:, 0].tolist(), G[:, 1].tolist(), y.tolist(), BETA, P0)
    np.testing.assert_allclose(py, ref, rtol=1e-9)
    if importlib.util.find_spec("padasip") is not None:
        np.testing.assert_allclose(bl.padasip_rls(G, y, BETA, P0), ref, rtol=1e-9)
    # without noise and forgetting, RLS from a large P0 is the least-squares solution
    Gn = G[:500]
    yn = Gn @ np.array([2.5, -0.75])
    np.testing.assert_allclose(bl.numpy_rls(Gn, yn, 1.0, 1e8), [2.5, -0.75], rtol=1e-6)


def test_scipy_fit_baselines_recover_a_known_environment():
    T, Ke, De = 1e-3, 4.0, 2.0
    t = np.arange(4000) * T
    tau = 0.2 + 0.1 * np.sin(2 * np.pi * 1.3 * t) + 0.05 * np.sin(2 * np.pi * 4.1 * t)
    # exact ZOH response of De q' + Ke q = tau from rest at the static deflection
    a = np.exp(-Ke / De * T)
    q = np.empty_like(t)
    q[0] = tau[0] / Ke
    for k in range(t.size - 1):
        q[k + 1] = a * q[k] + (1 - a) / Ke * tau[k]
    Ke_oe, De_oe, _ = bl.scipy_output_error(q, tau, T, (3.0, 3.0))
    assert Ke_oe == pytest.approx(Ke, rel=1e-6) and De_oe == pytest.approx(De, rel=1e-6)
    Ke_ls, De_ls = bl.scipy_svf_ls(q, tau, T, wf=20.0, skip=300)
    assert Ke_ls == pytest.approx(Ke, rel=2e-2) and De_ls == pytest.approx(De, rel=5e-2)


def test_mujoco_model_is_the_arm2x6_plant():
    p = tendonarm.make("arm2x6")
    xml = mujoco_xml(p)
    assert xml.count("<fixed ") == 6 and xml.count('type="hinge"') == 8
    assert 'springlength="-1 0"' in xml and 'timestep="0.001"' in xml
    k = mid_range_stiffness(p)
    # the SAT stiffness z = a2 (f + a1) at f_max / 2 = 27.3 N: about 6 kN/m
    assert np.all((k > 5000) & (k < 7000))
    if importlib.util.find_spec("mujoco") is None:
        pytest.skip("mujoco not installed (optional: pip install 'tendonarm[bench]')")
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
