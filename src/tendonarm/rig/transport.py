"""How the controller talks to a rig: the :class:`Transport` protocol and :class:`UdpTransport`.

A transport does three things: :meth:`~Transport.open` (the handshake: the
controller's :class:`~tendonarm.rig.protocol.ArmInfo` out, the rig's back),
:meth:`~Transport.exchange` (a command out, the next state in, in place) and
:meth:`~Transport.close` (a last command with the stop flag). A lab whose rig
speaks EtherCAT or a serial line writes one small class with these methods;
``examples/rig/pipe_transport.py`` is one, over a pipe to a subprocess.
"""

from __future__ import annotations

import socket
import time
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from tendonarm.errors import TendonarmError
from tendonarm.rig import protocol as pr
from tendonarm.rig.poll import receive_into

__all__ = ["Command", "LinkStats", "RigState", "Transport", "UdpTransport", "parse_address"]


@dataclass
class RigState:
    """The newest state from the rig, filled in place by :meth:`Transport.exchange`.

    Attributes
    ----------
    q : ndarray, shape (N,)
        Joint encoders [rad].
    theta_m : ndarray, shape (M,)
        Motor encoders [rad].
    tau_ext : ndarray, shape (N,)
        Force sensor [Nm].
    f : ndarray, shape (M,)
        Tension sensors [N] (zeros without them).
    F_n : float
        Normal force [N].
    status : int
        Bits ``RIG_*`` of :mod:`tendonarm.rig.protocol`.
    rtt_ns : int
        Command sent to this state received [ns] (0 if unknown).
    hold_ns : int
        The rig's own time from that command received to this state sent [ns].
    seq : int
        The state's sequence number.
    """

    q: np.ndarray
    theta_m: np.ndarray
    tau_ext: np.ndarray
    f: np.ndarray
    F_n: float = 0.0
    status: int = 0
    rtt_ns: int = 0
    hold_ns: int = 0
    seq: int = -1

    @classmethod
    def zeros(cls, N: int, M: int) -> RigState:
        """An empty state of ``N`` joints and ``M`` tendons.

        Parameters
        ----------
        N : int
            Joints.
        M : int
            Tendons (and motors).

        Returns
        -------
        RigState
            Every reading zero.
        """
        return cls(np.zeros(N), np.zeros(M), np.zeros(N), np.zeros(M))


@dataclass
class Command:
    """What the controller sends once per period.

    Attributes
    ----------
    tau_m : ndarray, shape (M,)
        Motor torques [Nm], already clamped to the limit.
    status : int
        Bits ``CTRL_*`` of :mod:`tendonarm.rig.protocol`.
    stop : bool
        Stop now.
    """

    tau_m: np.ndarray
    status: int = pr.CTRL_RUNNING
    stop: bool = False


@dataclass
class LinkStats:
    """What a transport counted (the run's summary and log.json show them).

    Attributes
    ----------
    sent, received : int
        Packets sent, valid new states received.
    lost, duplicated, out_of_order : int
        From the states' sequence numbers.
    corrupt : int
        Rejected: wrong size, magic, CRC, version or type.
    corrupt_kinds : dict of str to int
        The rejected packets by the check that failed (e.g. ``"crc"``).
    """

    sent: int = 0
    received: int = 0
    lost: int = 0
    duplicated: int = 0
    out_of_order: int = 0
    corrupt: int = 0
    corrupt_kinds: dict = field(default_factory=dict)


@runtime_checkable
class Transport(Protocol):
    """The three calls :func:`tendonarm.rig.run` makes of a rig connection."""

    stats: LinkStats

    def open(self, arm: pr.ArmInfo, state: RigState, timeout_s: float) -> pr.ArmInfo:
        """Handshake: state the controller's arm, take the rig's and its first state.

        Parameters
        ----------
        arm : ArmInfo
            The controller's protocol version, arm, period, channels and limits.
        state : RigState
            Receives the rig's first state.
        timeout_s : float
            How long to wait for the rig's answer [s].

        Returns
        -------
        ArmInfo
            The rig's.

        Raises
        ------
        HandshakeError
            The rig refused (the message names both sides' values) or did not answer.
        """

    def exchange(self, command: Command, state: RigState, deadline_ns: int) -> bool:
        """Send one command; take the next state if it comes in time.

        Parameters
        ----------
        command : Command
            This period's command.
        state : RigState
            Receives the next state.
        deadline_ns : int
            Until when to wait, on the ``time.monotonic_ns`` clock [ns].

        Returns
        -------
        bool
            Whether a valid state came by ``deadline_ns``.
        """

    def close(self, command: Command) -> None:
        """Send the last command (its stop flag set) and release the connection.

        Parameters
        ----------
        command : Command
            The safe-stop command.
        """


def parse_address(text: str) -> tuple[str, int]:
    """``"HOST:PORT"`` as ``(host, port)``.

    Raises
    ------
    TendonarmError
        Not of that form.
    """
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) < 65536:
        raise TendonarmError(f"expected HOST:PORT (e.g. 127.0.0.1:47000), got {text!r}")
    return host, int(port)


class UdpTransport:
    """Protocol v1 over UDP: the default transport.

    Parameters
    ----------
    address : str or tuple
        The rig's ``"HOST:PORT"``.
    spin_us : float
        After each command, how long to busy-poll for the rig's answer before
        a blocking wait [us] (:func:`~tendonarm.rig.poll.receive_into`); 0: wait
        blocking only.
    """

    def __init__(self, address, spin_us: float = 300.0):
        self.address = parse_address(address) if isinstance(address, str) else tuple(address)
        self.spin_ns = int(spin_us * 1e3)
        self.stats = LinkStats()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect(self.address)
        self._cmd = pr.PacketBuffer(pr.COMMAND)
        self._rx = pr.PacketBuffer(pr.STATE)
        self._seq = 0
        self._track = pr.SeqTracker()
        self.N = self.M = 0
        self._views: tuple = ()
        self._tau_view = self._cmd.f["tau_m"][:0]

    def open(self, arm: pr.ArmInfo, state: RigState, timeout_s: float = 5.0) -> pr.ArmInfo:
        """Send hello until the rig answers (every 0.2 s, up to ``timeout_s``), then take
        the rig's first state (it sends it after its welcome).

        Parameters
        ----------
        arm : ArmInfo
            The controller's.
        state : RigState
            Receives the first state.
        timeout_s : float
            [s]

        Returns
        -------
        ArmInfo
            The rig's.

        Raises
        ------
        HandshakeError
            The rig refused, disagrees, or did not answer.
        """
        hello = pr.PacketBuffer(pr.HELLO)
        arm.write(hello)
        reply = bytearray(2048)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            try:
                self.sock.send(hello.seal(self._seq, 0, time.monotonic_ns()))
            except ConnectionRefusedError:
                pass  # the rig is not up yet
            self._seq += 1
            self.sock.settimeout(0.2)
            try:
                n = self.sock.recv_into(reply)
            except (TimeoutError, ConnectionRefusedError):
                continue
            rig = self._handshake_reply(bytes(reply[:n]), arm)
            if rig is not None:
                self.N, self.M = N, M = arm.n_joints, arm.n_tendons
                f = self._rx.f  # the state's fields in use, as views made once
                self._views = (f["q"][:N], f["theta_m"][:M], f["tau_ext"][:N], f["f"][:M])
                self._tau_view = self._cmd.f["tau_m"][:M]
                self.sock.setblocking(False)  # from here on: receive_into's bounded busy-poll
                if not self._receive(state, time.monotonic_ns() + int(timeout_s * 1e9), 0, False):
                    raise pr.HandshakeError("the rig welcomed but sent no first state")
                state.rtt_ns = 0
                return rig
        raise pr.HandshakeError(
            f"no answer from the rig at {self.address[0]}:{self.address[1]} in {timeout_s:g} s"
        )

    def _handshake_reply(self, data: bytes, arm: pr.ArmInfo) -> pr.ArmInfo | None:
        h = pr.peek_header(data)
        if h is None or h["type"] not in (pr.WELCOME, pr.REFUSE):
            return None
        if h["version"] != pr.VERSION:
            raise pr.HandshakeError(
                f"handshake refused: protocol version: controller {pr.VERSION}, rig {h['version']}"
            )
        pkt = pr.PacketBuffer(h["type"])
        pkt.buf[:] = data[: pkt.size].ljust(pkt.size, b"\0")
        if pkt.check(len(data)) != "ok":
            return None
        rig = pr.ArmInfo.read(pkt)
        diff = arm.mismatch(rig)
        if h["type"] == pr.REFUSE or diff:
            raise pr.HandshakeError(f"handshake refused: {diff or 'the rig refused'}")
        return rig

    def exchange(self, command: Command, state: RigState, deadline_ns: int) -> bool:
        """Send ``command``; wait until ``deadline_ns`` for a new valid state, fill ``state``.

        Parameters
        ----------
        command : Command
        state : RigState
            Filled in place when a new state comes.
        deadline_ns : int
            ``time.monotonic_ns()`` by which the state must come.

        Returns
        -------
        bool
            Whether a new state came (duplicates, late and corrupt packets are
            counted and dropped).
        """
        self._send(command)
        sent = self._sent_ns
        return self._receive(state, deadline_ns, sent)

    def _send(self, command: Command) -> None:
        f = self._cmd.f
        self._tau_view[:] = command.tau_m
        f["status"][0] = command.status
        f["stop"][0] = 1 if command.stop else 0
        self._sent_ns = time.monotonic_ns()
        try:
            self.sock.send(self._cmd.seal(self._seq, max(self._track.last, 0), self._sent_ns))
        except ConnectionRefusedError:
            pass  # the rig is gone: the watchdog will say so
        except BlockingIOError:
            pass  # the socket's buffer is full: counted as lost by the rig
        self._seq += 1
        self.stats.sent += 1

    def _receive(self, state: RigState, deadline_ns: int, sent_ns: int, answer_only=True) -> bool:
        """Take every valid new state until the one answering the last command (any one
        without ``answer_only``) or the deadline; ``state`` holds the newest. Whether any came."""
        rx, stats, sock, clock = self._rx, self.stats, self.sock, time.monotonic_ns
        spin_until = clock() + self.spin_ns
        got = False
        while True:
            try:
                n = receive_into(sock, rx.buf, 0, spin_until, deadline_ns)
            except ConnectionRefusedError:
                continue  # an ICMP error of a command sent after the rig left; its states stay
            if n < 0:
                return got
            now = time.monotonic_ns()
            why = rx.check(n)
            if why == "type":
                continue  # a repeated welcome of the handshake
            if why != "ok":
                stats.corrupt += 1
                stats.corrupt_kinds[why] = stats.corrupt_kinds.get(why, 0) + 1
                continue
            f = rx.f
            if not self._track.accept(rx.seq):
                self._copy_counts()
                continue
            q, th, te, tf = self._views
            state.q[:] = q
            state.theta_m[:] = th
            state.tau_ext[:] = te
            state.f[:] = tf
            state.F_n = float(f["F_n"][0])
            state.status = int(f["status"][0])
            state.hold_ns = int(f["hold_ns"][0])
            state.seq = self._track.last
            answer = rx.ack == self._seq - 1
            state.rtt_ns = now - sent_ns if answer else 0
            stats.received += 1
            self._copy_counts()
            got = True
            if answer or not answer_only or state.status & pr.RIG_SAFE_STOP:
                return True

    def _copy_counts(self) -> None:
        t, s = self._track, self.stats
        s.lost, s.duplicated, s.out_of_order = t.lost, t.duplicated, t.out_of_order

    def close(self, command: Command) -> None:
        """Send ``command`` three times (a lost packet must not keep the arm moving), close.

        Parameters
        ----------
        command : Command
            Normally zero torque with ``stop`` set.
        """
        for _ in range(3):
            self._send(command)
        self.sock.close()
