"""``tendonarm design``: the acceptance test against the thesis's set-up run in Octave.

Reference: tests/data/reference/seed_setup.json (from seed_setup.m, the set-up part of the
thesis's Appendix B), through the ``assert_matches_seed`` fixture of tests/conftest.py.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from tendonarm.cli import cli
from tendonarm.errors import TendonarmError


def test_design_json_equals_seed_setup(assert_matches_seed):
    """`tendonarm design arm2x6 --json` == seed_setup.json (the acceptance test)."""
    result = CliRunner().invoke(cli, ["design", "arm2x6", "--json"])
    assert result.exit_code == 0, result.output
    got = json.loads(result.output)
    # the thesis's filters are their own, labelled section; the design quantities are shared
    assert_matches_seed({**got, "filters": got["thesis"]["filters"]})
    assert "filters" not in got


def test_default_preset_is_arm2x6_and_table_is_readable():
    runner = CliRunner()
    default = runner.invoke(cli, ["design"])
    explicit = runner.invoke(cli, ["design", "arm2x6"])
    assert default.exit_code == 0 and explicit.exit_code == 0
    assert default.output == explicit.output
    assert "controller design of 'arm2x6'" in default.output
    assert "0.0353688" in default.output  # Mn(1,1)
    assert "motor PD with filter (thesis's Kd, no - D)" in default.output
    assert "running controller filters" in default.output
    # the thesis's filters the running controller does not use say so
    thesis = default.output[default.output.index("the thesis's set-up filters") :]
    for role in ("dob", "gr", "gm", "gm_inverse", "motor_model"):
        line = next(ln for ln in thesis.splitlines() if ln.split()[:1] == [role])
        assert line.rstrip().endswith("[NOT RUN]"), line
    line = next(ln for ln in thesis.splitlines() if ln.split()[:1] == ["rfob"])
    assert "runs as rfob_tau, rfob_th, dob" in line


def test_exact_motor_kd_flag():
    out = CliRunner().invoke(cli, ["design", "arm2x6", "--json", "--exact-motor-kd"])
    assert out.exit_code == 0, out.output
    got = json.loads(out.output)
    base = json.loads(CliRunner().invoke(cli, ["design", "--json"]).output)
    D = np.array([0.00448, 0.00350, 0.00403, 0.00374, 0.00498, 0.00351])  # cp.Dp
    np.testing.assert_allclose(got["motor_Kd"], np.array(base["motor_Kd"]) - D, rtol=1e-13)
    assert got["exact_motor_kd"] is True


def test_toml_scenario(tmp_path):
    path = tmp_path / "slow.toml"
    path.write_text('preset = "arm1x2"\n[controller]\nqTC = 8.0\n')
    out = CliRunner().invoke(cli, ["design", str(path), "--json"])
    assert out.exit_code == 0, out.output
    got = json.loads(out.output)
    Mn, b, p = got["Mn"][0][0], 0.0051, 8.0
    wc = 3 * p - b / Mn
    assert got["joint_cut"] == pytest.approx([wc], rel=1e-12)
    assert got["joint_Kp"] == pytest.approx([Mn * p**3 / wc], rel=1e-12)
    assert got["joint_Kd"] == pytest.approx([3 * Mn * p**2 / wc - b], rel=1e-12)


@pytest.mark.parametrize(
    "content", [None, 'preset = "arm1x2"\n[controller]\nqTC = "fast"\n', "x = \n"]
)
def test_bad_input_is_a_tendonarm_error(tmp_path, content):
    arg = "no-such-preset"
    if content is not None:
        arg = str(tmp_path / "bad.toml")
        Path(arg).write_text(content)
    result = CliRunner().invoke(cli, ["design", arg])
    assert isinstance(result.exception, TendonarmError), result.exception


def test_subprocess_exit_codes_and_one_line_error(assert_matches_seed):
    bad = subprocess.run(
        [sys.executable, "-m", "tendonarm", "design", "no-such-preset"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "no-such-preset" in lines[0]
    assert bad.stdout == ""
    good = subprocess.run(
        [sys.executable, "-m", "tendonarm", "design", "arm2x6", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert good.returncode == 0, good.stderr
    got = json.loads(good.stdout)
    assert_matches_seed({**got, "filters": got["thesis"]["filters"]})
