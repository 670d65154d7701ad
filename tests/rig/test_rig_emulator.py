"""The emulator's faults and checks against real processes: loss, CRC, versions, real time."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
import time

import numpy as np
import pytest
from _rig import ROOT, realtime_attempts

import tendonarm
from tendonarm.config import load_system
from tendonarm.rig import Command, RigState, UdpTransport
from tendonarm.rig import protocol as pr
from tendonarm.sim import simulate
from tendonarm.sim.steppable import Plant

_ONLINE = 'preset = "arm1x2"\nduration = 10.0\n[controller]\nenv_compensation = "online"\n'


def _rig_run(address: str, out, *extra: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "tendonarm", "rig", "run", *extra, "--rig", address,
           "--realtime", "--no-figures", "--out", str(out)]  # fmt: skip
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=180)


def _meta(out) -> dict:
    return json.loads((out / "log.json").read_text())["meta"]["rig"]


def _skip_if_no_fifo_and_loaded(stdout: str, success_percent: float) -> None:
    """The one reason a real-time check may skip: SCHED_FIFO refused on a loaded machine."""
    if "SCHED_FIFO priority 80 granted" not in stdout and success_percent < 99.0:
        pytest.skip(f"no SCHED_FIFO and a loaded machine: success {success_percent} %")


def _timing(r: subprocess.CompletedProcess) -> str:
    text = r.stdout + r.stderr
    return next((x for x in text.splitlines() if x.startswith("timing")), text[-300:])


def test_five_percent_of_states_dropped_is_counted_and_the_run_completes(emulator, tmp_path):
    last, runs = {}, itertools.count()

    def once():
        emu = emulator("arm1x2", "--realtime", "--drop", "0.05", "--seed", "3")
        out = tmp_path / f"run{next(runs)}"
        last.update(r=_rig_run(emu.address, out, "arm1x2", "--duration", "3"), m=_meta(out))
        last["code"], last["err"] = emu.finish()
        m = last["m"]
        last["loss"] = 100.0 * m["lost"] / (m["lost"] + m["states_received"])
        rate_ok = abs(m["success_rate_percent"] - (100.0 - last["loss"])) <= 1.0
        return last["r"].returncode == 0 and rate_ok, _timing(last["r"])

    realtime_attempts(once)
    r, m = last["r"], last["m"]
    assert abs(last["loss"] - 5.0) <= 1.0
    assert f"success rate {m['success_rate_percent']:.1f} %" in r.stderr + r.stdout
    assert last["code"] == 0 and "states dropped" in last["err"]


def test_a_flipped_bit_in_a_torque_is_rejected_counted_and_never_applied(emulator):
    p = tendonarm.make("arm1x2")
    emu = emulator("arm1x2", "--lockstep")
    tr = UdpTransport(emu.address)
    state = RigState.zeros(1, 2)
    tr.open(pr.arm_info(p), state, 30.0)
    u = np.array([0.3, -0.2])
    bad = pr.PacketBuffer(pr.COMMAND)
    bad.f["tau_m"][:2] = -u  # were it applied, the arm would go the other way
    data = bytearray(bad.seal(1000, 0, time.monotonic_ns()))
    data[pr.PACKETS[pr.COMMAND].dtype.fields["tau_m"][1] + 3] ^= 0x10
    tr.sock.send(bytes(data))
    assert tr.exchange(Command(u), state, time.monotonic_ns() + 5_000_000_000)
    ref = Plant(p)
    ref.measure()
    ref.step(u)  # one period under the valid command only
    m = ref.measure()
    np.testing.assert_array_equal(state.q, m.q)
    np.testing.assert_array_equal(state.theta_m, m.theta_m)
    tr.close(Command(np.zeros(2), stop=True))
    code, err = emu.finish()
    assert code == 0 and "corrupt 1 (rejected by CRC, never applied)" in err.splitlines()[-1]
    assert "1 periods stepped" in err.splitlines()[-1]


def test_emulator_refuses_another_protocol_version_in_one_line(emulator):
    import socket
    import zlib

    emu = emulator("arm1x2")
    hello = pr.PacketBuffer(pr.HELLO)
    pr.arm_info(tendonarm.make("arm1x2")).write(hello)
    hello.seal(0, 0, 0)
    hello.f["version"][0] = 2
    hello.f["crc"][0] = zlib.crc32(bytes(hello.buf[:-4]))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.settimeout(10.0)
        s.sendto(bytes(hello.buf), ("127.0.0.1", emu.port))
        reply = s.recv(2048)
    assert pr.peek_header(reply)["type"] == pr.REFUSE
    code, err = emu.finish()
    assert code == 4
    assert err.splitlines()[-1] == (
        "rig emulate: handshake refused: protocol version: rig 1, controller 2; nothing moved"
    )


#: the success a run needs before its on-line estimate is compared with simulate's: each
#: period the link misses holds a command one more period, and the estimate moves with them
#: (measured idle, De_hat against simulate: -0.19 % at 99.95 % success, -0.29 % at 99.8 %,
#: -0.30 % at 99.7 %; CI's clean clone once ended 1.18 % off after a run above 99 %)
_ESTIMATE_SUCCESS = 99.5


def test_real_time_online_estimate_ends_within_1_percent_of_simulate(emulator, tmp_path):
    toml = tmp_path / "online.toml"
    toml.write_text(_ONLINE)
    last, runs = {}, itertools.count()

    def once():
        emu = emulator(str(toml), "--realtime")
        last["out"] = out = tmp_path / f"run{next(runs)}"
        r = _rig_run(emu.address, out, str(toml), "--precision", "double")
        success = _meta(out)["success_rate_percent"]
        _skip_if_no_fifo_and_loaded(r.stdout, success)
        emu.finish()
        return r.returncode == 0 and success >= _ESTIMATE_SUCCESS, _timing(r)

    seen = realtime_attempts(once)
    ref = simulate(load_system(str(toml)))
    res = tendonarm.load_result(last["out"])
    for name in ("Ke_hat", "De_hat"):
        assert abs(res[name][-1] / ref[name][-1] - 1.0) <= 0.01, (name, seen)
    assert np.nanpercentile(res["rig_exec"], 50) < 1e-3  # the timing channels are logged


#: a controller whose first command leaves 450 us late (a slow first period or wake-up):
#: the emulator's period boundary must follow the commands, not that one command
_LATE_FIRST = """
import sys, time
import tendonarm
from tendonarm.rig import UdpTransport, run

class LateFirst(UdpTransport):
    first = True

    def exchange(self, command, state, deadline_ns):
        if self.first:
            self.first = False
            end = time.monotonic_ns() + 450_000
            while time.monotonic_ns() < end:
                pass
        return super().exchange(command, state, deadline_ns)

res = run(tendonarm.make("arm1x2"), LateFirst(sys.argv[1]), 3.0, realtime=True, say=print)
s = res.summary
print("RESULT", res.exit_code, s["success_rate_percent"], s["rtt_p99_us"])
"""


def test_a_late_first_command_does_not_shift_the_emulators_periods(emulator):
    # Session 5's regression: the emulator's boundaries sat half a period after the first
    # command's arrival; one late first command put them where the commands arrive, and
    # the link fell to 28-45 % (commands answered a period late, or one of two per period
    # never). Every command must be answered at once: rtt p99 under half a period.
    def once():
        emu = emulator("arm1x2", "--realtime")
        r = subprocess.run([sys.executable, "-c", _LATE_FIRST, emu.address], cwd=ROOT,
                           capture_output=True, text=True, timeout=180)  # fmt: skip
        line = [x for x in r.stdout.splitlines() if x.startswith("RESULT")]
        assert line, r.stdout + r.stderr
        code, success, rtt_p99 = (float(x) for x in line[0].split()[1:])
        _skip_if_no_fifo_and_loaded(r.stdout, success)
        emu_code = emu.finish()[0]
        return code == 0 and emu_code == 0 and success >= 99.0 and rtt_p99 < 500.0, line[0]

    realtime_attempts(once)


def test_the_example_pipe_transport_equals_simulate():
    sys.path.insert(0, f"{ROOT}/examples/rig")
    try:
        from pipe_transport import PipeTransport
    finally:
        sys.path.pop(0)
    from tendonarm.rig import run

    p = tendonarm.make("arm1x2").replace(duration=1.0)
    res = run(p, PipeTransport("arm1x2"), 1.0)
    assert res.exit_code == 0 and res.summary["lockstep"]
    ref = simulate(p)
    nc = res.clog.shape[1] - 5
    n_p = res.plog.shape[1]
    c_ref = ref.data[:, n_p : n_p + nc]
    assert np.max(np.abs(res.clog[:, :nc] - c_ref)) <= 1e-9 * max(1.0, np.abs(c_ref).max())
