"""``tendonarm reproduce``: the report folder, results.json, atomic replacement, user errors."""

from __future__ import annotations

import base64
import json
import re
import subprocess
import sys

import pytest
from click.testing import CliRunner

from tendonarm.cli import cli

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def full_quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "report"
    res = CliRunner().invoke(cli, ["reproduce", "--out", str(out), "--quick"])
    return out, res


def test_quick_run_writes_the_whole_report(full_quick):
    out, res = full_quick
    assert res.exit_code == 0, res.output
    assert (out / "report.html").is_file()
    data = json.loads((out / "results.json").read_text())
    assert {"T1", "E1", "E2", "E3", "E4", "E5", "meta"} <= set(data)
    assert set(data["T1"]["beta"]) == {"0.1", "1", "10"}
    for m in ("truth", "oe", "ls", "rls"):
        assert {"Ke", "De"} <= set(data["E1"][m])
    assert {
        "rms_stiffness_error_old",
        "rms_stiffness_error_new",
        "rms_joint_error_old",
        "rms_joint_error_new",
    } <= set(data["E2"])
    assert {"dc_gain_db_without", "dc_gain_db_with"} <= set(data["E3"])
    for g in ("lcg", "lfg"):
        assert {"statistic", "passed"} <= set(data["E4"][g])
    assert {
        "Ke_final",
        "De_final",
        "rms_error_none",
        "rms_error_conventional",
        "rms_error_proposed",
    } <= set(data["E5"])
    assert data["meta"]["quick"] is True
    assert set(data["meta"]["wall_time_s"]) == {"T1", "E1", "E2", "E3", "E4", "E5", "E6"}
    for rid in ("E1", "E2", "E3", "E4", "E5", "E6"):
        assert all(data[rid]["checks"].values()), (rid, data[rid]["checks"])
    assert "E5: 2/2 checks passed" in res.output


def test_figures_beside_and_embedded(full_quick):
    out, _ = full_quick
    pngs = sorted((out / "figures").glob("*.png"))
    names = {p.stem for p in pngs}
    for fig in (
        "fig_5_4_log",
        "fig_5_6_stiffness_old",
        "fig_5_6_stiffness_new",
        "fig_5_7_joints",
        "fig_5_8_bode",
        "fig_5_9_step",
        "fig_5_10_simulation",
        "fig_6_8_bartlett",
        "fig_6_9_joint_position",
        "fig_6_10_estimates",
        "fig_6_11_6_12_tracking",
        "fig_6_13_6_14_torque",
    ):
        assert fig in names, fig
    for p in pngs:
        assert p.read_bytes()[:8] == PNG
    page = (out / "report.html").read_text()
    embedded = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(embedded) == len(pngs)
    assert all(base64.b64decode(b)[:8] == PNG for b in embedded)
    assert 'src="figures/' not in page  # self-contained: nothing loaded from beside it
    # the seed's numbers beside ours
    for seed in ("3.821", "3.658", "70.106", "0.9999", "3.449"):
        assert seed in page, seed


def test_only_replaces_the_previous_report_atomically(full_quick, tmp_path):
    out = tmp_path / "r"
    runner = CliRunner()
    res = runner.invoke(cli, ["reproduce", "--out", str(out), "--only", "t1,E4", "--quiet"])
    assert res.exit_code == 0, res.output
    first = json.loads((out / "results.json").read_text())
    assert set(first) == {"T1", "E4", "meta"}
    assert res.output == ""
    # a run that fails half-way leaves the previous report untouched
    import tendonarm.experiments.e4 as e4

    def boom(*a, **k):
        raise KeyboardInterrupt

    original = e4.bartlett_test
    e4.bartlett_test = boom
    try:
        res = runner.invoke(cli, ["reproduce", "--out", str(out), "--only", "E4", "--quiet"])
    finally:
        e4.bartlett_test = original
    assert res.exit_code != 0
    assert json.loads((out / "results.json").read_text()) == first
    assert [p.name for p in tmp_path.iterdir()] == ["r"]  # no temporary folder left


def test_unknown_experiment_is_one_line_exit_2(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "tendonarm",
            "reproduce",
            "--out",
            str(tmp_path / "x"),
            "--only",
            "E1,E7",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: unknown experiment E7")
    assert not (tmp_path / "x").exists()


def test_negative_seed_refused():
    res = CliRunner().invoke(cli, ["reproduce", "--seed", "-1"])
    assert res.exit_code != 0
    assert "--seed must be >= 0" in str(res.exception) + res.output


def test_help_lists_the_options():
    res = CliRunner().invoke(cli, ["reproduce", "--help"])
    assert res.exit_code == 0
    for opt in ("--out", "--quick", "--only", "tendonarm-report"):
        assert opt in res.output
