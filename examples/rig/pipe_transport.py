"""A custom transport: the rig is a subprocess spoken to over a pipe (stdin / stdout).

What a lab with an EtherCAT master or a serial line writes: one class with
``open``, ``exchange`` and ``close`` (:class:`tendonarm.rig.Transport`). This
one frames protocol v1's packets over the subprocess's pipes (the packets have
fixed sizes, so reading exactly one packet's bytes is the framing), and its
rig, ``pipe_rig.py``, steps the simulated plant once per command::

    python examples/rig/pipe_transport.py arm1x2 2.0

runs 2 s of arm1x2 through it and prints the run's last line.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from tendonarm.rig import Command, LinkStats, RigState
from tendonarm.rig import protocol as pr


class PipeTransport:
    """Protocol v1 over the pipes of ``python pipe_rig.py SCENARIO``."""

    def __init__(self, scenario: str):
        rig = Path(__file__).with_name("pipe_rig.py")
        self.proc = subprocess.Popen(
            [sys.executable, str(rig), scenario], stdin=subprocess.PIPE, stdout=subprocess.PIPE
        )
        self.stats = LinkStats()
        self.cmd = pr.PacketBuffer(pr.COMMAND)
        self.rx = pr.PacketBuffer(pr.STATE)
        self.seq = 0

    def _write(self, data) -> None:
        self.proc.stdin.write(data)
        self.proc.stdin.flush()
        self.seq += 1
        self.stats.sent += 1

    def _read_state(self, state: RigState) -> bool:
        n = self.proc.stdout.readinto(self.rx.buf)
        if self.rx.check(n) != "ok":
            self.stats.corrupt += 1
            return False
        f, N, M = self.rx.f, len(state.q), len(state.theta_m)
        state.q[:], state.theta_m[:] = f["q"][:N], f["theta_m"][:M]
        state.tau_ext[:], state.f[:] = f["tau_ext"][:N], f["f"][:M]
        state.F_n, state.status = float(f["F_n"][0]), int(f["status"][0])
        state.seq = int(f["seq"][0])
        self.stats.received += 1
        return True

    def open(self, arm: pr.ArmInfo, state: RigState, timeout_s: float = 5.0) -> pr.ArmInfo:
        """Hello out, welcome (or refuse) and the first state in."""
        hello = pr.PacketBuffer(pr.HELLO)
        arm.write(hello)
        self._write(hello.seal(self.seq, 0, time.monotonic_ns()))
        reply = pr.PacketBuffer(pr.WELCOME)
        n = self.proc.stdout.readinto(reply.buf)
        kind = pr.peek_header(bytes(reply.buf[:n]))["type"]
        rig = pr.ArmInfo.read(reply)
        diff = arm.mismatch(rig)
        if kind != pr.WELCOME or diff:
            raise pr.HandshakeError(f"handshake refused: {diff or 'the rig refused'}")
        if not self._read_state(state):
            raise pr.HandshakeError("the rig's first state is corrupt")
        return rig

    def exchange(self, command: Command, state: RigState, deadline_ns: int) -> bool:
        """Command out, the next state in (a pipe loses nothing: no deadline needed)."""
        f = self.cmd.f
        f["tau_m"][: len(command.tau_m)] = command.tau_m
        f["status"][0], f["stop"][0] = command.status, int(command.stop)
        t0 = time.monotonic_ns()
        self._write(self.cmd.seal(self.seq, max(state.seq, 0), t0))
        ok = self._read_state(state)
        state.rtt_ns = time.monotonic_ns() - t0 if ok else 0
        return ok

    def close(self, command: Command) -> None:
        """The stop command, then wait for the rig to exit."""
        f = self.cmd.f
        f["tau_m"][:] = 0.0
        f["stop"][0] = 1
        self._write(self.cmd.seal(self.seq, 0, time.monotonic_ns()))
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


if __name__ == "__main__":
    from tendonarm.config import load_system
    from tendonarm.rig import run

    scenario = sys.argv[1] if len(sys.argv) > 1 else "arm1x2"
    params = load_system(scenario)
    res = run(params, PipeTransport(scenario), float(sys.argv[2]) if len(sys.argv) > 2 else None)
    print(res.message)
