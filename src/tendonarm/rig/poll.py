"""Receiving a datagram on time: a bounded busy-poll, then a blocking wait.

A blocking ``recv`` (or ``poll``) that sleeps until the packet comes pays the
wake-up latency of the machine on every packet: on the 2-core VM this was
measured on, a two-process UDP ping-pong on localhost took 70-120 us per round
trip with both ends blocking and 10-30 us with both ends spinning on a
non-blocking ``recv`` (``docs/rig.md``, "Timing"). Real-time stacks therefore
spin when a packet is due soon. :func:`receive_into` spins only inside a
bounded window ``[spin_from_ns, spin_until_ns)`` and sleeps in ``select``
outside it, so a process never spins longer than the window per call: under
SCHED_FIFO the rest of the period is left to the machine (and the kernel's
real-time throttling, 95 % of each second by default, bounds it anyway).
Under a real-time policy each turn of the spin yields (``sched_yield``): a
process of the same priority on the same CPU (another rig pair, as when two
test suites run at once) then gets the CPU when it needs it instead of waiting
for the spin to end; alone on its CPU the yield returns at once.

The socket must be non-blocking (``sock.setblocking(False)``).
"""

from __future__ import annotations

import os
import select
import socket
import time

__all__ = ["receive_into", "yield_if_realtime"]

_RT_POLICIES = frozenset(
    getattr(os, name) for name in ("SCHED_FIFO", "SCHED_RR") if hasattr(os, name)
)


def yield_if_realtime():
    """``os.sched_yield`` if this process runs under a real-time policy, else None.

    Returns
    -------
    callable or None
        What a spin loop calls each turn (None: nothing to call).
    """
    try:
        return os.sched_yield if os.sched_getscheduler(0) in _RT_POLICIES else None
    except (OSError, AttributeError):
        return None


def receive_into(
    sock: socket.socket,
    buf: bytearray,
    spin_from_ns: int,
    spin_until_ns: int,
    deadline_ns: int,
) -> int:
    """One datagram into ``buf``: block before the window, spin inside it, block after it.

    Parameters
    ----------
    sock : socket.socket
        A non-blocking datagram socket.
    buf : bytearray
        Receives the datagram.
    spin_from_ns, spin_until_ns : int
        The busy-poll window on the ``time.monotonic_ns`` clock [ns]; an
        empty window (``spin_until_ns <= spin_from_ns``) never spins.
    deadline_ns : int
        Give up at this time [ns].

    Returns
    -------
    int
        The datagram's size [bytes], or -1 if none came by ``deadline_ns``.

    Raises
    ------
    ConnectionRefusedError
        An ICMP error of a datagram sent to a closed port (the caller decides).
    """
    clock = time.monotonic_ns
    give = yield_if_realtime() if spin_until_ns > spin_from_ns else None
    while True:
        try:
            return sock.recv_into(buf)
        except BlockingIOError:
            pass
        now = clock()
        if now >= deadline_ns:
            return -1
        if give is not None and spin_from_ns <= now < spin_until_ns:
            give()
        elif now >= spin_until_ns or now < spin_from_ns:
            end = deadline_ns if now >= spin_until_ns else min(spin_from_ns, deadline_ns)
            select.select((sock,), (), (), (end - now) * 1e-9)
