"""`tendonarm bench --quick --json` once; the harness and the baselines on small inputs.

The baselines that need MuJoCo or padasip are in the repository's benchmarks/
(tests/benchmarks); the package has none (checked here).

No timing assertions: only that every figure exists, is positive and finite,
and that the baselines compute the same estimates as tendonarm.
"""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

import tendonarm
from tendonarm.bench import baselines as bl
from tendonarm.bench.harness import (
    Baseline,
    BenchReport,
    Figure,
    format_value,
    package_snapshot,
    run_probe,
    summarize,
)
from tendonarm.bench.probe import COMPILE_PARTS
from tendonarm.bench.suite import PARTS
from tendonarm.cli import cli

#: every figure but the cold compile's (test_the_compile_probe_times_cold_then_cached)
REQUIRED = (
    "closed_loop_realtime_factor",
    "python_step_us",
    "batch_seconds",
    "rls_ns_per_sample",
    "rls_update_us",
    "oe_fit_ms",
    "ls_fit_ms",
    "sweep_overhead_ratio",
    "simulate_end_to_end_realtime_factor",
)


def _positive_finite(v):
    return isinstance(v, int | float) and math.isfinite(v) and v > 0


@pytest.mark.slow
def test_bench_quick_json_has_every_figure_positive_and_finite():
    # on the live tree and the suite's kernel cache: a cold compile of every kernel took
    # 138 s of the 377 s this test took on the frozen copy under load (2026-12-20)
    parts = [x for part in PARTS if part != "compile" for x in ("--only", part)]
    proc = subprocess.run(
        [sys.executable, "-m", "tendonarm", "bench", "--quick", "--json", "--no-progress",
         "--in-process", *parts],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )  # fmt: skip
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
    # the lab's baselines are not in the package: the report says where they are
    assert not any("mujoco" in n or "padasip" in n for n in out["baselines"])
    assert any("python -m benchmarks.external" in n for n in out["notes"])


def test_the_compile_probe_times_cold_then_cached():
    """The probe behind ``compile_cold_s`` on two of its parts: a cold cache, then a warm one."""
    from pathlib import Path

    with package_snapshot() as env:
        cache = Path(env["NUMBA_CACHE_DIR"])
        cold = run_probe("compile", "parts=rls,rls_update", env=env)
        written = sorted(cache.rglob("*.nbc"))
        warm = run_probe("compile", "parts=rls,rls_update", env=env)
        again = sorted(cache.rglob("*.nbc"))
        with pytest.raises(RuntimeError, match="unknown compile parts"):
            run_probe("compile", "parts=nonsense", env=env)
    assert set(cold["parts"]) == set(warm["parts"]) == {"rls", "rls_update"}
    assert set(COMPILE_PARTS) >= {"closed_loop", "python_step"}
    assert all(_positive_finite(v) for v in (*cold["parts"].values(), *warm["parts"].values()))
    # the cold run compiled into the empty cache; the second loaded and compiled nothing
    assert written and again == written
    print(cold["parts"], warm["parts"])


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


def test_the_package_holds_no_benchmark_lab():
    """No module of the installed package imports MuJoCo or padasip, or is the lab's."""
    import ast
    from pathlib import Path

    src = Path(tendonarm.__file__).parent
    assert not (src / "bench" / "mujoco_model.py").exists()
    assert not (src / "bench" / "profile_loop.py").exists()
    offenders = []
    for path in src.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            for name in names:
                if name.split(".")[0] in ("mujoco", "padasip", "benchmarks"):
                    offenders.append(f"{path.relative_to(src)}: {name}")
    assert not offenders, offenders


def test_sweep_part_without_dask_is_a_note_not_a_failure():
    """Without the sweep extra the suite leaves the sweep out and says how to install it."""
    code = (
        "import sys, json; sys.modules['distributed'] = None\n"
        "from tendonarm.bench.suite import measure\n"
        "figures, notes = measure(True, parts=('sweep',))\n"
        "print(json.dumps([len(figures), notes]))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    n, notes = json.loads(proc.stdout.strip().splitlines()[-1])
    assert n == 0 and notes == [
        "sweep not measured: tendonarm sweep needs dask.distributed, which is not installed: "
        'pip install "tendonarm[sweep]"'
    ]
