"""``tendonarm simulate`` of a force task: the example presses with 2 N, bad ones are refused."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tendonarm
from tendonarm.cli import cli

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "press_object.toml"


def _run(args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "tendonarm", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=900,
    )


def _mean_force(folder: Path, t0: float) -> float:
    res = tendonarm.load_result(folder)  # the log.parquet simulate wrote
    F = np.asarray(res["F_n"], dtype=float).ravel()
    return float(F[np.asarray(res.time) >= t0].mean())


@pytest.mark.parametrize(("estimate", "tolerance"), [("sensor", 0.05), ("observer", 0.10)])
def test_the_example_presses_with_its_reference(tmp_path, estimate, tolerance):
    text = EXAMPLE.read_text().replace(
        'force_estimate = "sensor"', f'force_estimate = "{estimate}"'
    )
    scenario = tmp_path / "press.toml"
    scenario.write_text(text)
    p = _run(["simulate", str(scenario), "--out", "out", "--no-figures", "--quiet"], tmp_path)
    assert p.returncode == 0, p.stderr
    # the last 2 s of the 8 s run: within 5 % (sensor) / 10 % (observer) of 2 N
    F = _mean_force(tmp_path / "out", 6.0)
    assert abs(F - 2.0) < tolerance * 2.0, F


def test_an_undetectable_force_task_is_refused_with_exit_code_2(tmp_path):
    scenario = tmp_path / "bad.toml"
    scenario.write_text(EXAMPLE.read_text().replace("threshold = 1.0", "threshold = 3.0"))
    p = _run(["simulate", str(scenario), "--out", "out"], tmp_path)
    assert p.returncode == 2
    assert "force.threshold" in p.stderr and "below reference" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_infeasible_commands_are_explained(tmp_path):
    from click.testing import CliRunner

    scenario = tmp_path / "tight.toml"
    scenario.write_text(
        EXAMPLE.read_text().replace("duration = 8.0", "duration = 3.0")
        # 1.7 times the default stiffness (cp.medisj): the press needs more than f_max
        + "stiffness_ref = [17.8, -0.11, 9.18]\n"
    )
    r = CliRunner().invoke(cli, ["simulate", str(scenario), "--out", str(tmp_path / "o"),
                                 "--no-figures"])  # fmt: skip
    assert r.exit_code == 0, r.output
    note = next(line for line in r.output.splitlines() if "infeasible tension commands (" in line)
    assert "above f_max" in note and "controller.stiffness_ref" in note and " s to " in note
