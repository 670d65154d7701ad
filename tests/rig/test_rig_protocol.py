"""Protocol v1: the packet table, the CRC, sequence numbers, the handshake's refusal line."""

from __future__ import annotations

import re
import socket
import time
import zlib

import numpy as np
import pytest
from _rig import ROOT

import tendonarm
from tendonarm.rig import RigState, UdpTransport
from tendonarm.rig import protocol as pr


def test_packets_are_packed_little_endian_with_the_documented_sizes():
    sizes = {name: pr.PACKETS[t].size for name, t in (("hello", 1), ("state", 4), ("command", 5))}
    # header 24 + payload + crc 4: state 24 + 37 doubles + 2 uint32 + 4, command 24 + 12 + 2 + 4
    assert sizes == {"hello": 56, "state": 24 + 37 * 8 + 8 + 4, "command": 24 + 12 * 8 + 8 + 4}
    pkt = pr.PacketBuffer(pr.STATE)
    pkt.f["q"][0] = 0.25
    data = bytes(pkt.seal(7, 3, 123))
    assert data[:4] == b"TARG" and int.from_bytes(data[8:12], "little") == 7
    assert np.frombuffer(data, "<f8", 1, 24)[0] == 0.25  # q_1 right after the header
    assert int.from_bytes(data[-4:], "little") == zlib.crc32(data[:-4])


def test_docs_carry_the_table_generated_from_the_definition():
    text = open(f"{ROOT}/docs/rig.md", encoding="utf-8").read()
    assert pr.protocol_table() in text


def test_one_flipped_bit_in_a_torque_is_caught_by_the_crc():
    cmd = pr.PacketBuffer(pr.COMMAND)
    cmd.f["tau_m"][:2] = (0.5, -0.25)
    good = bytes(cmd.seal(1, 0, 0))
    off = pr.PACKETS[pr.COMMAND].dtype.fields["tau_m"][1]
    rx = pr.PacketBuffer(pr.COMMAND)
    for bit in range(64 * 2):  # every bit of both torques
        bad = bytearray(good)
        bad[off + bit // 8] ^= 1 << (bit % 8)
        rx.buf[:] = bad
        assert rx.check(len(bad)) == "crc"
    rx.buf[:] = good
    assert rx.check(len(good)) == "ok"


def test_sequence_numbers_discard_duplicates_and_late_packets():
    t = pr.SeqTracker()
    assert [t.accept(s) for s in (0, 1, 1, 3, 2, 4, 6)] == [1, 1, 0, 1, 0, 1, 1]
    assert (t.duplicated, t.out_of_order, t.lost) == (1, 1, 1)  # 2 came late, 5 never


def test_mismatch_names_both_sides_values():
    a = pr.arm_info(tendonarm.make("arm1x2"))
    b = pr.arm_info(tendonarm.make("arm2x6"))
    line = a.mismatch(b)
    assert "n_joints: controller 1, rig 2" in line and "n_tendons: controller 2, rig 6" in line
    assert re.search(r"arm_hash: controller 0x[0-9a-f]{8}, rig 0x[0-9a-f]{8}", line)
    assert a.mismatch(pr.arm_info(tendonarm.make("arm1x2"))) is None
    stiffer = tendonarm.make("arm1x2", **{"motor.torque_limit": 2.0})
    assert "tau_limit: controller 3, rig 2" in a.mismatch(pr.arm_info(stiffer))


class _FakeRig:
    """A rig written against the protocol module in the test: real UDP on 127.0.0.1."""

    def __init__(self, params, version=pr.VERSION):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(5.0)
        self.info = pr.arm_info(params)
        self.version = version
        self.state = pr.PacketBuffer(pr.STATE)

    def welcome(self):
        _, addr = self.sock.recvfrom(2048)
        self.sock.connect(addr)
        w = pr.PacketBuffer(pr.WELCOME)
        self.info.write(w)
        w.f["version"][0] = self.version  # another version: the CRC over it
        w.f["crc"][0] = zlib.crc32(bytes(w.buf[:-4]))
        self.sock.send(bytes(w.buf))

    def send_state(self, seq, q, flip=None):
        self.state.f["q"][0] = q
        data = bytearray(self.state.seal(seq, 0, time.monotonic_ns()))
        if flip is not None:
            data[flip // 8] ^= 1 << (flip % 8)
        self.sock.send(bytes(data))


def test_transport_discards_duplicated_reordered_and_corrupt_states():
    import threading

    p = tendonarm.make("arm1x2")
    rig = _FakeRig(p)
    tr = UdpTransport(("127.0.0.1", rig.sock.getsockname()[1]))
    state = RigState.zeros(1, 2)

    def serve():
        rig.welcome()
        rig.send_state(0, 0.0)

    th = threading.Thread(target=serve)
    th.start()
    tr.open(pr.arm_info(p), state, 5.0)
    th.join()
    # states 1, 1 (duplicate), 3, 2 (late), 4 with a flipped bit in q, then 5
    rig.send_state(1, 0.1)
    rig.send_state(1, 0.1)
    rig.send_state(3, 0.3)
    rig.send_state(2, 0.2)
    off = pr.PACKETS[pr.STATE].dtype.fields["q"][1]
    rig.send_state(4, 0.4, flip=8 * off + 5)
    rig.send_state(5, 0.5)
    seen = []
    cmd = tendonarm.rig.Command(np.zeros(2))
    for _ in range(6):
        if tr._receive(state, time.monotonic_ns() + 200_000_000, 0, False):
            seen.append(state.q[0])
    assert seen == [0.1, 0.3, 0.5]  # the duplicate, the late one and the corrupt one never
    s = tr.stats
    assert (s.duplicated, s.out_of_order, s.corrupt, s.lost) == (1, 1, 1, 1)  # 4 is lost
    tr.close(cmd)


def test_controller_refuses_a_rig_of_another_protocol_version():
    import threading

    p = tendonarm.make("arm1x2")
    rig = _FakeRig(p, version=2)
    tr = UdpTransport(("127.0.0.1", rig.sock.getsockname()[1]))
    th = threading.Thread(target=rig.welcome)
    th.start()
    with pytest.raises(pr.HandshakeError, match="protocol version: controller 1, rig 2"):
        tr.open(pr.arm_info(p), RigState.zeros(1, 2), 5.0)
    th.join()
