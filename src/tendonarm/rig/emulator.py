"""A rig emulator: the simulated :class:`~tendonarm.sim.steppable.Plant` behind protocol v1.

The rig's side of the protocol as firmware would do it: it answers the
handshake, sends its first state, then for each valid command holds the
torques for one period, steps the plant and answers with the new state.
With ``lockstep`` that is all (one period per command, for exact
comparisons with ``simulate``). In real time the emulator also keeps the
clock: a period (its boundaries half a period away from the commands'
arrival) that passes without a command steps the plant under the held
torques, as a real arm keeps moving, and counts a miss. Its watchdog is the
controller's: no valid command for the timeout, or ``max_misses`` periods in
a row without one, is a safe stop (zero torque).

Faults to rehearse with, drawn from one seeded generator
(:class:`Faults`): states dropped, delayed with jitter, duplicated,
reordered, a bit flipped in either direction (the CRC rejects it), and a
blackout of consecutive states.
"""

from __future__ import annotations

import heapq
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tendonarm.rig import protocol as pr
from tendonarm.rig.poll import receive_into
from tendonarm.rig.safety import (
    EXIT_FAULT,
    EXIT_HANDSHAKE,
    EXIT_INTERRUPT,
    EXIT_WATCHDOG,
    SafeStop,
    SuccessRate,
    Watchdog,
)

__all__ = ["Emulator", "Faults"]

_GRACE_NS = 1_000_000_000  # the controller's first command may take this long [ns]


@dataclass(frozen=True)
class Faults:
    """Seeded faults of the emulator's link.

    Attributes
    ----------
    drop : float
        Probability that a state is not sent.
    delay_ms, jitter_ms : float
        States leave ``delay + U(-jitter, jitter)`` ms late (not before their time).
    duplicate : float
        Probability that a state is sent twice.
    reorder : float
        Probability that a state is held back and sent after the next one.
    corrupt : float
        Probability that one bit is flipped, in a state sent or in a command
        received (in its torques).
    blackout : tuple of (float, int)
        From time [s] on, drop this many states in a row; ``(0, 0)`` for none.
    seed : int
    """

    drop: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    corrupt: float = 0.0
    blackout: tuple = (0.0, 0)
    seed: int = 0


class _Link:
    """The emulator's socket with the faults: a queue of states to send at their times."""

    def __init__(self, sock: socket.socket, faults: Faults, T: float):
        self.sock, self.fx = sock, faults
        self.rng = np.random.default_rng(faults.seed)
        self.queue: list = []  # (due_ns, order, bytes)
        self.order = 0
        self.held: bytes | None = None
        self.blackout_k = round(faults.blackout[0] / T) if faults.blackout[1] else -1
        self.counts = {"dropped": 0, "duplicated": 0, "reordered": 0, "corrupted": 0}
        # no fault to inject: every state leaves at once, without a copy or the queue
        self.plain = faults == Faults(seed=faults.seed)

    def send(self, data, k: int) -> None:
        if self.plain:
            try:
                self.sock.send(data)
            except OSError:
                pass  # the controller is gone: the watchdog says so
            return
        fx, rng, c = self.fx, self.rng, self.counts
        if 0 <= self.blackout_k <= k < self.blackout_k + self.fx.blackout[1]:
            c["dropped"] += 1
            return
        if fx.drop and rng.random() < fx.drop:
            c["dropped"] += 1
            return
        data = bytes(data)
        if fx.corrupt and rng.random() < fx.corrupt:
            data = _flip(data, rng, pr.HEADER_SIZE, len(data) - 4)
            c["corrupted"] += 1
        copies = [data]
        if fx.duplicate and rng.random() < fx.duplicate:
            copies.append(data)
            c["duplicated"] += 1
        if self.held is not None:
            copies.append(self.held)  # the held one after this one: out of order
            self.held = None
        elif fx.reorder and rng.random() < fx.reorder:
            self.held = copies.pop(0)
            c["reordered"] += 1
        for d in copies:
            self._queue(d)
        self.flush(time.monotonic_ns())

    def _queue(self, data: bytes) -> None:
        fx = self.fx
        delay = fx.delay_ms + (self.rng.uniform(-1, 1) * fx.jitter_ms if fx.jitter_ms else 0.0)
        due = time.monotonic_ns() + int(max(0.0, delay) * 1e6)
        self.order += 1
        heapq.heappush(self.queue, (due, self.order, data))

    def flush(self, now_ns: int) -> None:
        while self.queue and self.queue[0][0] <= now_ns:
            _, _, d = heapq.heappop(self.queue)
            try:
                self.sock.send(d)
            except (ConnectionRefusedError, OSError):
                pass  # the controller is gone: the watchdog says so

    def next_due(self) -> int | None:
        return self.queue[0][0] if self.queue else None

    def damage(self, buf: bytearray, lo: int, hi: int) -> bool:
        """Flip a bit of a received command in ``[lo, hi)`` with probability ``corrupt``."""
        if self.fx.corrupt and self.rng.random() < self.fx.corrupt:
            buf[lo:hi] = _flip(bytes(buf[lo:hi]), self.rng, 0, hi - lo)
            self.counts["corrupted"] += 1
            return True
        return False


def _flip(data: bytes, rng, lo: int, hi: int) -> bytes:
    b = bytearray(data)
    i = int(rng.integers(lo, hi))
    b[i] ^= 1 << int(rng.integers(8))
    return bytes(b)


class Emulator:
    """The rig of ``params`` on a UDP port, for one controller session.

    Parameters
    ----------
    params : SystemParams
        The arm and its world (environment, sensors, seed of the noise).
    bind : tuple of (str, int)
        Address to listen on; port 0 takes a free one (:attr:`port`).
    lockstep : bool
        One period per command, no clock.
    faults : Faults
    timeout_s : float
        Watchdog receive timeout [s].
    max_misses : int
        Watchdog: periods in a row without a command (real time only).
    say : callable
        Where the emulator's lines go (default print).
    spin_us : float
        Busy-poll from this long before a command is expected until this long
        after [us] (:func:`~tendonarm.rig.poll.receive_into`); 0: block only.
    """

    def __init__(
        self,
        params,
        bind=("127.0.0.1", 0),
        *,
        lockstep: bool = False,
        faults: Faults | None = None,
        timeout_s: float = 0.02,
        max_misses: int = 20,
        say: Callable[[str], None] = print,
        spin_us: float = 250.0,
    ):
        from tendonarm.sim.steppable import Plant

        self.p, self.lockstep, self.say = params, lockstep, say
        warm = Plant(params)  # every kernel compiled (or loaded) before the controller comes
        warm.step(np.zeros(params.n_tendons))
        warm.measure()
        self.plant = Plant(params)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind)
        self.port = self.sock.getsockname()[1]
        self.link = _Link(self.sock, faults or Faults(), params.controller.T)
        self.wd = Watchdog(timeout_s, max_misses)
        self.info = pr.arm_info(params, flags=pr.FLAG_LOCKSTEP if lockstep else 0)
        self.state = pr.PacketBuffer(pr.STATE)
        self.rx = pr.PacketBuffer(pr.COMMAND)
        self.track = pr.SeqTracker()
        self.rate = SuccessRate(100)
        self.tau = np.zeros(params.n_tendons)
        self.seq = 0
        self.corrupt = 0
        self.applied = 0
        self.last_cmd_ns = 0
        self.got_ns = 0
        self.sent_ns = 0  # the last state's sending time [ns]
        self.T_ns = round(params.controller.T * 1e9)
        self.spin_ns = int(spin_us * 1e3)
        N, M = params.n_joints, params.n_tendons
        f = self.state.f  # the fields in use, as views made once
        self._state_views = (f["q"][:N], f["theta_m"][:M], f["tau_ext"][:N], f["f"][:M],
                             f["F_n"], f["status"], f["hold_ns"])  # fmt: skip
        self._rx_tau, self._rx_stop = self.rx.f["tau_m"][:M], self.rx.f["stop"]
        at = self.rx.spec.dtype.fields["tau_m"][1]
        self._tau_bytes = (at, at + 8 * M)  # the torques' bytes, where --corrupt flips a bit

    # -- the handshake --------------------------------------------------------------------
    def handshake(self, wait_s: float) -> bool:
        """Wait for a hello; welcome it and send the first state, or refuse it.

        Returns
        -------
        bool
            Whether the controller was welcomed.
        """
        self.sock.settimeout(wait_s)
        buf = bytearray(2048)
        while True:
            try:
                n, addr = self.sock.recvfrom_into(buf)
            except TimeoutError:
                raise SafeStop(f"no controller came in {wait_s:g} s", EXIT_HANDSHAKE) from None
            h = pr.peek_header(bytes(buf[:n]))
            if h is not None and h["type"] == pr.HELLO:
                break
        self.sock.connect(addr)
        hello = pr.PacketBuffer(pr.HELLO)
        if h["version"] == pr.VERSION and n == hello.size:
            hello.buf[:] = buf[:n]
        theirs = pr.ArmInfo.read(hello) if h["version"] == pr.VERSION else None
        diff = (
            f"protocol version: rig {pr.VERSION}, controller {h['version']}"
            if theirs is None
            else self.info.mismatch(theirs, "rig", "controller")
        )
        reply = pr.PacketBuffer(pr.REFUSE if diff else pr.WELCOME)
        self.info.write(reply)
        self.sock.send(reply.seal(self.seq, h["seq"], time.monotonic_ns()))
        self.seq += 1
        if diff:
            raise SafeStop(f"handshake refused: {diff}; nothing moved", EXIT_HANDSHAKE)
        self.sock.setblocking(False)  # from here on: receive_into's bounded busy-poll
        self._send_state(0, pr.RIG_RUNNING)
        return True

    # -- one period -----------------------------------------------------------------------
    def _send_state(self, hold_ns: int, status: int) -> None:
        m = self.plant.measure()
        q, th, te, tf, F_n, st, hold = self._state_views
        q[:] = m.q
        th[:] = m.theta_m
        te[:] = m.tau_ext
        tf[:] = m.f
        F_n[0] = m.F_n
        st[0] = status
        hold[0] = min(hold_ns, 2**32 - 1)
        self.sent_ns = time.monotonic_ns()
        pkt = self.state.seal(self.seq, max(self.track.last, 0), self.sent_ns)
        self.link.send(pkt, self.plant.k)
        self.seq += 1

    def _receive(self, until_ns: int) -> int:
        """Wait for a valid new command until ``until_ns``: 1 stepped-for, 2 stop, 0 none.

        Busy-polls within ``spin_ns`` of the next command's expected arrival
        (one period after the last one's; at once in lockstep), blocks outside it."""
        rx, sock, clock = self.rx, self.sock, time.monotonic_ns
        T_ns, W = self.T_ns, self.spin_ns
        while True:
            now = clock()
            due = self.link.next_due()
            self.link.flush(now)
            if now >= until_ns:
                return 0
            end = until_ns if due is None else min(until_ns, due)
            if self.lockstep or not self.got_ns:
                expect = self.sent_ns  # the answer to the state just sent
            else:  # the first of got + j T (j >= 1) whose window is not yet over
                expect = self.got_ns + T_ns * max(1, (now - W - self.got_ns) // T_ns + 1)
            try:
                n = receive_into(sock, rx.buf, expect - W, expect + W, end)
            except ConnectionRefusedError:
                continue  # the controller's port is closed: the watchdog says so
            if n < 0:
                continue
            self.got_ns = time.monotonic_ns()
            if self.link.fx.corrupt:
                self.link.damage(rx.buf, *self._tau_bytes)
            why = rx.check(n)
            if why == "type":
                continue  # a repeated hello of the handshake
            if why != "ok":
                self.corrupt += 1  # rejected, never applied
                continue
            if not self.track.accept(rx.seq):
                continue
            self.wd.feed(self.got_ns)
            self.last_cmd_ns = self.got_ns
            if self._rx_stop[0]:
                return 2
            self.tau[:] = self._rx_tau
            return 1

    def _step(self, status: int) -> None:
        self.plant.step(self.tau)
        self.applied += 1
        self._send_state(time.monotonic_ns() - self.got_ns, status)

    def _serve_lockstep(self) -> str:
        while True:
            got = self._receive(time.monotonic_ns() + self.wd.timeout_ns)
            if got == 2:
                return "the controller sent the stop flag"
            if got == 0:
                self.wd.check(time.monotonic_ns(), "command")
                continue
            self._step(pr.RIG_RUNNING)
            self.rate.add(True)

    def _serve_realtime(self) -> str:
        T_ns = self.T_ns
        # a start-up grace period for the first command (as Simulink Real-Time's)
        got = self._receive(time.monotonic_ns() + max(self.wd.timeout_ns, _GRACE_NS))
        if got == 0:
            raise SafeStop(f"no first command in {_GRACE_NS * 1e-9:g} s", EXIT_WATCHDOG)
        if got == 2:
            return "the controller sent the stop flag"
        # Period j ends at `boundary`, kept half a period after the commands' arrival: each
        # command nudges it by 1/8 of its offset, so one late first command (a slow first
        # period, a slow wake-up) does not put the boundary where the commands arrive.
        # A command is stepped at once unless the plant is already a period ahead of the
        # clock (k = j + 2); a period that ends with the plant behind (k < j + 1) is
        # stepped under the held torques.
        boundary = self.got_ns + T_ns // 2
        j, pending, commanded = 0, True, True
        while True:
            if pending:  # one command more than the plant could take last period
                self._step(pr.RIG_RUNNING)
                self.rate.add(True)
                pending, commanded = False, True
            while True:
                got = self._receive(boundary)
                if got == 2:
                    return "the controller sent the stop flag"
                if got == 1:
                    commanded = True
                    boundary += (self.got_ns + T_ns // 2 - boundary) // 8
                    if self.plant.k <= j + 1:
                        self._step(pr.RIG_RUNNING)
                        self.rate.add(True)
                    else:
                        pending = True  # stepped at the start of the next period
                if time.monotonic_ns() >= boundary:
                    break
            if not commanded:  # the period passed without a command: counted, a miss
                self.wd.miss()
                self.rate.add(False)
            if self.plant.k < j + 1:  # and the arm keeps moving under the held torques
                self._step(pr.RIG_RUNNING | pr.RIG_HELD)
            j += 1
            boundary += T_ns
            commanded = False
            self.wd.check(time.monotonic_ns(), "command")

    def serve(self, wait_s: float = 60.0) -> tuple[int, str]:
        """One controller session: handshake, periods until the stop flag or a safe stop.

        Parameters
        ----------
        wait_s : float
            How long to wait for the controller's hello [s].

        Returns
        -------
        (int, str)
            Exit code (0, or :data:`~tendonarm.rig.safety.EXIT_CODES`) and the line said.
        """
        try:
            self.handshake(wait_s)
            self.wd.feed(time.monotonic_ns())
            why = self._serve_lockstep() if self.lockstep else self._serve_realtime()
            code, line = 0, f"rig emulate: {why} at t = {self.plant.t:.3f} s; {self._counts()}"
        except SafeStop as stop:
            code, line = stop.code, self._stop_line(stop.reason)
        except KeyboardInterrupt:
            code, line = EXIT_INTERRUPT, self._stop_line("interrupted (SIGINT or SIGTERM)")
        except Exception as exc:  # a fault of the emulated rig stops it too
            code, line = EXIT_FAULT, self._stop_line(f"{type(exc).__name__}: {exc}")
        self.sock.close()
        self.say(line)
        return code, line

    def _stop_line(self, reason: str) -> str:
        since = (time.monotonic_ns() - self.last_cmd_ns) * 1e-6 if self.last_cmd_ns else None
        self.tau[:] = 0.0
        if self.applied or self.seq > 1:  # tell a live controller (lost if it is gone)
            self.sock.settimeout(0.1)
            try:
                for _ in range(3):
                    self._send_state(0, pr.RIG_SAFE_STOP)
                self.link.flush(time.monotonic_ns() + 10**12)
            except OSError:
                pass
        if "handshake" in reason or "no controller" in reason:
            return f"rig emulate: {reason}"
        return (
            f"rig emulate: safe stop: {reason} at t = {self.plant.t:.3f} s, "
            + ("before any command" if since is None else f"{since:.1f} ms after the last command")
            + f"; zero torque; last success rate {100 * self.rate.last:.0f} "
            f"%; {self._counts()}"
        )

    def _counts(self) -> str:
        c = self.link.counts
        return (
            f"{self.applied} periods stepped, commands lost {self.track.lost}, corrupt "
            f"{self.corrupt} (rejected by CRC, never applied), duplicated "
            f"{self.track.duplicated}, out of order {self.track.out_of_order}; states dropped "
            f"{c['dropped']}, duplicated {c['duplicated']}, reordered {c['reordered']}, "
            f"corrupted {c['corrupted']}"
        )
