"""Safe stops between real processes: kill -9 either end, a blackout, a refused arm."""

from __future__ import annotations

import json
import re
import select
import signal
import subprocess
import sys

import pytest
from _rig import ROOT, run_cli

import tendonarm
from tendonarm.rig.safety import EXIT_HANDSHAKE, EXIT_INTERRUPT, EXIT_RIG_STOP, EXIT_WATCHDOG


def _controller(address: str, out, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "tendonarm", "rig", "run", "arm1x2", "--rig", address,
           "--realtime", "--no-figures", "--out", str(out), *extra]  # fmt: skip
    return subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _wait_welcomed(proc: subprocess.Popen, timeout: float = 120.0) -> None:
    """Read the controller's stdout until it says the rig welcomed it."""
    while True:
        ready, _, _ = select.select([proc.stdout], [], [], timeout)
        line = proc.stdout.readline() if ready else ""
        if not line:
            proc.kill()
            pytest.fail(f"the controller did not start: {proc.communicate()[1]}")
        if "welcomed" in line:
            return


def test_killed_controller_leaves_the_emulator_in_safe_stop_within_25_ms(emulator, tmp_path):
    emu = emulator("arm1x2", "--realtime")
    ctl = _controller(emu.address, tmp_path / "run", "--duration", "30")
    _wait_welcomed(ctl)
    select.select([], [], [], 0.5)  # half a second of periods
    ctl.send_signal(signal.SIGKILL)
    ctl.communicate()
    code, err = emu.finish()
    line = err.splitlines()[-1]
    assert code == EXIT_WATCHDOG, err
    m = re.search(r"safe stop: watchdog: .* ([\d.]+) ms after the last command; zero torque", line)
    assert m is not None, line
    print(line)
    assert float(m.group(1)) <= 25.0
    assert re.search(r"last success rate \d+ %", line)


@pytest.mark.parametrize(
    "how", [(signal.SIGKILL, EXIT_WATCHDOG), (signal.SIGTERM, EXIT_RIG_STOP)], ids=["kill", "term"]
)
def test_stopped_emulator_stops_rig_run_within_25_ms_and_its_log_loads(emulator, tmp_path, how):
    sig, expected = how
    emu = emulator("arm1x2", "--realtime")
    ctl = _controller(emu.address, tmp_path / "run", "--duration", "30")
    _wait_welcomed(ctl)
    select.select([], [], [], 0.5)
    emu.proc.send_signal(sig)
    _, err = ctl.communicate(timeout=120)
    lines = [x for x in err.splitlines() if x.strip()]
    assert ctl.returncode == expected and len(lines) == 1, err
    m = re.search(
        r"^safe stop: .* at t = [\d.]+ s \(period \d+, ([\d.]+) ms after the last", lines[0]
    )
    assert m is not None, lines[0]
    print(lines[0])
    assert float(m.group(1)) <= 25.0
    assert "last success rate" in lines[0]
    res = tendonarm.load_result(tmp_path / "run")
    assert 0.3 < res.time[-1] < 29.0 and res["rig_exec"].shape == res.time.shape
    meta = json.loads((tmp_path / "run" / "log.json").read_text())["meta"]["rig"]
    assert meta["exit_code"] == expected and meta["message"] == lines[0]


def test_ctrl_c_on_rig_run_ends_in_a_safe_stop_with_exit_130(emulator, tmp_path):
    emu = emulator("arm1x2", "--realtime")
    ctl = _controller(emu.address, tmp_path / "run", "--duration", "30")
    _wait_welcomed(ctl)
    select.select([], [], [], 0.5)
    ctl.send_signal(signal.SIGINT)
    _, err = ctl.communicate(timeout=120)
    lines = [x for x in err.splitlines() if x.strip()]
    assert ctl.returncode == EXIT_INTERRUPT, err
    assert any(line.startswith("safe stop: ") for line in lines), err
    print(lines)
    meta = json.loads((tmp_path / "run" / "log.json").read_text())["meta"]["rig"]
    assert meta["exit_code"] == EXIT_INTERRUPT
    assert 0.3 < tendonarm.load_result(tmp_path / "run").time[-1] < 29.0
    emu.finish()


def test_thirty_states_lost_in_a_row_end_in_a_watchdog_stop(emulator, tmp_path):
    emu = emulator("arm1x2", "--realtime", "--blackout", "0.5:30")
    ctl = _controller(emu.address, tmp_path / "run", "--duration", "3")
    _, err = ctl.communicate(timeout=120)
    assert ctl.returncode == EXIT_WATCHDOG, err
    assert re.search(r"safe stop: watchdog: (20 periods in a row|no valid state for)", err)
    res = tendonarm.load_result(tmp_path / "run")
    assert 0.5 < res.time[-1] < 0.56  # stopped 20 periods into the blackout
    code, emu_err = emu.finish()  # then it got the stop flag, the blackout still on
    assert code == 0 and "stop flag" in emu_err.splitlines()[-1]
    assert re.search(r"states dropped 2\d,", emu_err)


def test_another_arm_is_refused_at_the_handshake_in_one_line(emulator, tmp_path):
    emu = emulator("arm2x6")
    r = run_cli("rig", "run", "arm1x2", "--rig", emu.address, "--out", str(tmp_path / "x"))
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert r.returncode == EXIT_HANDSHAKE and len(lines) == 1, r.stderr
    assert "n_joints: controller 1, rig 2" in lines[0] and "nothing moved" in lines[0]
    assert not (tmp_path / "x").exists()
    code, err = emu.finish()
    assert code == EXIT_HANDSHAKE
    assert "n_joints: rig 2, controller 1" in err.splitlines()[-1]


def test_readme_documents_every_exit_code():
    from tendonarm.rig.safety import EXIT_CODES

    text = open(f"{ROOT}/README.md", encoding="utf-8").read()
    for code in EXIT_CODES:
        assert re.search(rf"^\| {code} \| `rig", text, re.M), code


def test_commands_are_clamped_and_counted_and_a_non_finite_one_is_refused():
    import numpy as np

    from tendonarm.rig.safety import EXIT_FAULT, SafeStop, clamp_command

    out = np.zeros(3)
    assert clamp_command(np.array([3.5, -4.0, 1.0]), 3.0, out) == (2, 1.0)
    np.testing.assert_array_equal(out, [3.0, -3.0, 1.0])
    with pytest.raises(SafeStop) as e:
        clamp_command(np.array([0.5, np.nan, 0.0]), 3.0, out)
    assert e.value.code == EXIT_FAULT and "tau_m_2" in e.value.reason
    np.testing.assert_array_equal(out, [3.0, -3.0, 1.0])  # nothing written


def test_success_rate_is_over_the_last_100_with_the_minimum_over_windows():
    from tendonarm.rig.safety import SuccessRate

    r = SuccessRate(100)
    for k in range(1000):
        r.add(k % 20 != 0 and not 500 <= k < 530)  # 5 % lost, then 30 in a row
    assert r.mean == pytest.approx((1000 - 50 - 28) / 1000)
    assert r.min == pytest.approx(0.67)  # a window holding the 30 and 3 of the 5 %
    assert r.last == pytest.approx(0.95)
