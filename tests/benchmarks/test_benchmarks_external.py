"""benchmarks/external.py from a checkout: tendonarm against MuJoCo and padasip in one run."""

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def test_padasip_baseline_agrees_with_tendonarm():
    from benchmarks.external import padasip_rls
    from tendonarm.bench.ident_bench import BETA, P0, compiled_rls_run, synthetic_regression

    if importlib.util.find_spec("padasip") is None:
        import pytest

        pytest.skip("padasip not installed (pip install padasip)")
    G, y = synthetic_regression(3000, rng=1)
    np.testing.assert_allclose(padasip_rls(G, y, BETA, P0), compiled_rls_run(G, y), rtol=1e-9)


def test_external_quick_json_from_a_checkout():
    """``python -m benchmarks.external --quick --json`` at the repository's root."""
    proc = subprocess.run(
        [sys.executable, "-m", "benchmarks.external", "--quick", "--json"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout)
    for key in ("closed_loop_realtime_factor", "rls_ns_per_sample", "rls_update_us"):
        assert math.isfinite(out[key]) and out[key] > 0, key
    wanted = {
        "mujoco": ("mujoco_rollout_realtime_factor", "mujoco_rollout_rk4_realtime_factor"),
        "padasip": ("rls_padasip_ns_per_sample", "rls_update_padasip_us"),
    }
    for package, names in wanted.items():
        for name in names[: 1 if importlib.util.find_spec(package) is None else None]:
            value = out["baselines"][name]
            assert (value is not None and value > 0) or "not installed" in out["unavailable"][name]


def test_profile_loop_imports_what_it_profiles():
    """The profiler reaches into the package's kernels (inside its functions): every name it
    imports, and every attribute of a module it imports as a name, must still exist."""
    import ast
    import importlib

    import benchmarks.profile_loop as prof

    assert callable(prof.main) and callable(prof.derivative_cost)
    tree = ast.parse(Path(prof.__file__).read_text())
    aliases = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module.startswith("tendonarm"):
            module = importlib.import_module(node.module)
            for a in node.names:
                assert hasattr(module, a.name), f"{node.module}.{a.name}"
        elif isinstance(node, ast.Import):
            aliases |= {a.asname: a.name for a in node.names if a.asname}
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in aliases
        ):
            module = importlib.import_module(aliases[node.value.id])
            assert hasattr(module, node.attr), f"{aliases[node.value.id]}.{node.attr}"
