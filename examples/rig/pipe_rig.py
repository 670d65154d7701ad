"""The rig side of ``pipe_transport.py``: the simulated plant, protocol v1 on stdin / stdout.

Answers the hello, sends the first state, then steps the plant once per command
(lockstep: a pipe has no clock) until the stop flag or the end of stdin.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from tendonarm.config import load_system
from tendonarm.rig import protocol as pr
from tendonarm.sim.steppable import Plant


def main(scenario: str) -> None:
    params = load_system(scenario)
    plant = Plant(params)
    ours = pr.arm_info(params, flags=pr.FLAG_LOCKSTEP)
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    hello, cmd = pr.PacketBuffer(pr.HELLO), pr.PacketBuffer(pr.COMMAND)
    state = pr.PacketBuffer(pr.STATE)
    seq = 0
    if hello.check(inp.readinto(hello.buf)) != "ok":
        return
    diff = ours.mismatch(pr.ArmInfo.read(hello), "rig", "controller")
    reply = pr.PacketBuffer(pr.REFUSE if diff else pr.WELCOME)
    ours.write(reply)
    out.write(reply.seal(seq, int(hello.f["seq"][0]), time.monotonic_ns()))
    out.flush()
    if diff:
        print(f"pipe rig: handshake refused: {diff}", file=sys.stderr)
        return
    N, M = params.n_joints, params.n_tendons
    tau = np.zeros(M)
    while True:
        m = plant.measure()
        f = state.f
        f["q"][:N], f["theta_m"][:M], f["tau_ext"][:N] = m.q, m.theta_m, m.tau_ext
        f["f"][:M], f["F_n"][0], f["status"][0] = m.f, m.F_n, pr.RIG_RUNNING
        seq += 1
        out.write(state.seal(seq, int(cmd.f["seq"][0]), time.monotonic_ns()))
        out.flush()
        n = inp.readinto(cmd.buf)
        if n == 0 or cmd.check(n) != "ok" or cmd.f["stop"][0]:
            return
        tau[:] = cmd.f["tau_m"][:M]
        plant.step(tau)


if __name__ == "__main__":
    main(sys.argv[1])
