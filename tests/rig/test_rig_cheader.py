"""The C header compiles with gcc -Wall -Werror; a C rig built on it is accepted by Python."""

from __future__ import annotations

import shutil
import subprocess
import time

import numpy as np
import pytest
from _rig import ROOT, run_cli

import tendonarm
from tendonarm.rig import Command, RigState, UdpTransport
from tendonarm.rig import protocol as pr

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")


def _free_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_c_rig_built_from_the_header_is_accepted(tmp_path):
    r = run_cli("rig", "header", "arm1x2")
    assert r.returncode == 0, r.stderr
    (tmp_path / "tendonarm_rig.h").write_text(r.stdout)
    exe = tmp_path / "firmware_sketch"
    src = f"{ROOT}/examples/rig/firmware_sketch.c"
    cc = ["gcc", "-std=c11", "-Wall", "-Wextra", "-Werror", f"-I{tmp_path}", src, "-o", str(exe)]
    build = subprocess.run(cc, capture_output=True, text=True, timeout=60)
    assert build.returncode == 0, build.stderr
    port = _free_port()
    rig = subprocess.Popen([str(exe), str(port), "3"], stdout=subprocess.PIPE, text=True)
    try:
        assert rig.stdout.readline().strip() == "listening"
        p = tendonarm.make("arm1x2")
        tr = UdpTransport(("127.0.0.1", port))
        state = RigState.zeros(1, 2)
        info = tr.open(pr.arm_info(p), state, 5.0)
        assert info.arm_hash == pr.arm_info(p).arm_hash and state.q[0] == 0.0
        cmd = Command(np.array([0.1, -0.1]))
        for k in (1, 2):
            assert tr.exchange(cmd, state, time.monotonic_ns() + 2_000_000_000)
            assert state.q[0] == pytest.approx(0.1 * k, abs=1e-15)
            assert state.theta_m[0] == -0.5 and state.rtt_ns > 0
        assert tr.stats.corrupt == 0 and tr.stats.lost == 0
        assert rig.wait(timeout=10) == 0  # the C side accepted our hello and commands
    finally:
        if rig.poll() is None:
            rig.kill()
        rig.communicate()


def test_c_rig_refuses_another_arm(tmp_path):
    from tendonarm.rig.cheader import c_header

    (tmp_path / "tendonarm_rig.h").write_text(c_header(tendonarm.make("arm2x6")))
    exe = tmp_path / "fw"
    src = f"{ROOT}/examples/rig/firmware_sketch.c"
    subprocess.run(["gcc", "-std=c11", "-Wall", "-Werror", f"-I{tmp_path}", src, "-o", str(exe)],
                   check=True, timeout=60)  # fmt: skip
    port = _free_port()
    rig = subprocess.Popen([str(exe), str(port), "1"], stdout=subprocess.PIPE, text=True)
    try:
        assert rig.stdout.readline().strip() == "listening"
        tr = UdpTransport(("127.0.0.1", port))
        with pytest.raises(pr.HandshakeError, match="n_joints: controller 1, rig 2"):
            tr.open(pr.arm_info(tendonarm.make("arm1x2")), RigState.zeros(1, 2), 5.0)
        assert rig.wait(timeout=10) == 3
    finally:
        if rig.poll() is None:
            rig.kill()
        rig.communicate()
