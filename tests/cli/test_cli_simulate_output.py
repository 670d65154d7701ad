"""``tendonarm simulate``: the figures it writes, and the imports its start-up does without."""

from __future__ import annotations

import subprocess
import sys

from click.testing import CliRunner

from tendonarm.cli import cli


def test_simulate_writes_the_log_and_every_figure(tmp_path):
    out = tmp_path / "run"
    r = CliRunner().invoke(cli, ["simulate", "arm1x2", "--duration", "0.2", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert (out / "log.parquet").is_file() and (out / "log.json").is_file()
    names = {p.stem for p in (out / "figures").glob("*.png")}
    assert names == {
        "overview",
        "environment",
        "joint_stiffness",
        "joint_tracking",
        "spring_hysteresis",
        "spring_stiffness",
        "tensions",
    }
    assert "figures/*.png" in r.output


def test_importing_the_identification_package_leaves_heavy_scipy_modules_unloaded():
    # simulate imports tendonarm.ident for its excitation; scipy.signal, .optimize and
    # .stats (about 0.6 s together) load only when a fit or a residual test runs
    code = (
        "import sys, tendonarm.ident; "
        "print(','.join(m for m in ('scipy.signal', 'scipy.optimize', 'scipy.stats') "
        "if m in sys.modules))"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert p.stdout.strip() == ""
