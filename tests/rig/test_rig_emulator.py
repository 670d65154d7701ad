"""The emulator's faults and checks against real processes: loss, CRC, versions, real time."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest
from _rig import ROOT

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


#: real-time runs a check may make: another run only after one below its figure (or one
#: that ended in a safe stop). The CI suite's clean clone once measured 96.35 % success in
#: the 10 s on-line run (00:57 on 2026-12-19; the same tests passed 17 of 18 by hand just
#: after, and the 60 s bench idle gave 99.9 %): the VM is shared and not idle for certain,
#: so a low run is reported in the failure message of the next, and three in a row fail the
#: test. A systematic fault (session 5's regression failed every run) still fails it.
_ATTEMPTS = 3


def _timing(r: subprocess.CompletedProcess) -> str:
    text = r.stdout + r.stderr
    return next((x for x in text.splitlines() if x.startswith("timing")), text[-300:])


def test_five_percent_of_states_dropped_is_counted_and_the_run_completes(emulator, tmp_path):
    seen = []
    for attempt in range(_ATTEMPTS):
        emu = emulator("arm1x2", "--realtime", "--drop", "0.05", "--seed", "3")
        out = tmp_path / f"run{attempt}"
        r = _rig_run(emu.address, out, "arm1x2", "--duration", "3")
        m = _meta(out)
        loss = 100.0 * m["lost"] / (m["lost"] + m["states_received"])
        code, err = emu.finish()
        seen.append(f"exit {r.returncode}: {_timing(r)}")
        if r.returncode == 0 and abs(m["success_rate_percent"] - (100.0 - loss)) <= 1.0:
            break
    assert r.returncode == 0, seen
    assert abs(loss - 5.0) <= 1.0
    assert abs(m["success_rate_percent"] - (100.0 - loss)) <= 1.0, seen  # the rate says so
    assert f"success rate {m['success_rate_percent']:.1f} %" in r.stderr + r.stdout
    assert code == 0 and "states dropped" in err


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
    seen = []
    for attempt in range(_ATTEMPTS):
        emu = emulator(str(toml), "--realtime")
        out = tmp_path / f"run{attempt}"
        r = _rig_run(emu.address, out, str(toml), "--precision", "double")
        m = _meta(out)
        _skip_if_no_fifo_and_loaded(r.stdout, m["success_rate_percent"])
        emu.finish()
        seen.append(f"exit {r.returncode}: {_timing(r)}")
        if r.returncode == 0 and m["success_rate_percent"] >= _ESTIMATE_SUCCESS:
            break
    assert r.returncode == 0, seen
    assert m["success_rate_percent"] >= 99.0, seen
    ref = simulate(load_system(str(toml)))
    res = tendonarm.load_result(out)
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
    seen = []
    for _ in range(_ATTEMPTS):
        emu = emulator("arm1x2", "--realtime")
        r = subprocess.run([sys.executable, "-c", _LATE_FIRST, emu.address], cwd=ROOT,
                           capture_output=True, text=True, timeout=180)  # fmt: skip
        line = [x for x in r.stdout.splitlines() if x.startswith("RESULT")]
        assert line, r.stdout + r.stderr
        code, success, rtt_p99 = (float(x) for x in line[0].split()[1:])
        _skip_if_no_fifo_and_loaded(r.stdout, success)
        emu_code = emu.finish()[0]
        seen.append(line[0])
        if code == 0 and success >= 99.0 and rtt_p99 < 500.0:
            break
    assert code == 0 and emu_code == 0, seen
    assert success >= 99.0, seen
    assert rtt_p99 < 500.0, seen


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
