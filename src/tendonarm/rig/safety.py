"""Safety on both ends of a rig: the watchdog, the command clamp, the safe stop and its codes.

A safe stop sends zero motor torque with the stop flag, closes the log so
that it loads, prints one line (what happened, when, the last success rate)
and exits with its own code (:data:`EXIT_CODES`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "EXIT_CODES",
    "EXIT_FAULT",
    "EXIT_HANDSHAKE",
    "EXIT_INTERRUPT",
    "EXIT_RIG_STOP",
    "EXIT_WATCHDOG",
    "SafeStop",
    "SuccessRate",
    "Watchdog",
    "clamp_command",
]

EXIT_HANDSHAKE = 4  # refused at the handshake: nothing moved
EXIT_WATCHDOG = 5  # the peer fell silent: receive timeout or too many misses in a row
EXIT_FAULT = 6  # a non-finite command or an exception inside the loop
EXIT_RIG_STOP = 7  # the rig reported a safe stop of its own
EXIT_INTERRUPT = 130  # Ctrl-C (SIGINT) or SIGTERM
#: exit code -> what it means (the README's table is checked against it)
EXIT_CODES = {
    EXIT_HANDSHAKE: "rig: handshake refused (protocol version or arm differ); nothing moved",
    EXIT_WATCHDOG: "rig: watchdog stop (no valid packet for the timeout, or N in a row missed)",
    EXIT_FAULT: "rig: safe stop on a fault in the loop (non-finite command, exception)",
    EXIT_RIG_STOP: "rig run: the rig reported a safe stop of its own",
}


class SafeStop(Exception):
    """A reason to stop the arm now.

    Parameters
    ----------
    reason : str
        What happened, one clause.
    code : int
        Exit code (:data:`EXIT_CODES`).
    """

    def __init__(self, reason: str, code: int):
        super().__init__(reason)
        self.reason = reason
        self.code = code


class Watchdog:
    """No valid packet for ``timeout_ns``, or ``max_misses`` periods in a row without one.

    Parameters
    ----------
    timeout_s : float
        Receive timeout [s] (default 20 ms, as UR RTDE's).
    max_misses : int
        Periods in a row without a valid packet (default 20, as libfranka's).
    """

    def __init__(self, timeout_s: float = 0.02, max_misses: int = 20):
        self.timeout_ns = int(timeout_s * 1e9)
        self.max_misses = max_misses
        self.last_ns = 0
        self.misses = 0

    def feed(self, now_ns: int) -> None:
        """A valid packet came at ``now_ns`` [ns]."""
        self.last_ns = now_ns
        self.misses = 0

    def miss(self) -> None:
        """A period passed without one."""
        self.misses += 1

    def check(self, now_ns: int, what: str = "state") -> None:
        """Raise :class:`SafeStop` if the peer is silent for too long.

        Parameters
        ----------
        now_ns : int
            ``time.monotonic_ns()``.
        what : str
            The packets awaited, for the message.

        Raises
        ------
        SafeStop
            With :data:`EXIT_WATCHDOG`.
        """
        silent = now_ns - self.last_ns
        if silent > self.timeout_ns:
            raise SafeStop(
                f"watchdog: no valid {what} for {silent * 1e-6:.1f} ms "
                f"(timeout {self.timeout_ns * 1e-6:g} ms)",
                EXIT_WATCHDOG,
            )
        if self.misses >= self.max_misses:
            raise SafeStop(
                f"watchdog: {self.misses} periods in a row without a valid {what} "
                f"(limit {self.max_misses}), last one {silent * 1e-6:.1f} ms ago",
                EXIT_WATCHDOG,
            )


class SuccessRate:
    """Share of the last ``window`` periods that received their packet (libfranka's
    ``control_command_success_rate``), with the run's mean and the minimum over windows.

    Parameters
    ----------
    window : int
    """

    def __init__(self, window: int = 100):
        self.ring = np.ones(window, dtype=np.int8)
        self.window = window
        self.sum = window
        self.k = 0
        self.got = 0
        self.min = 1.0

    def add(self, ok: bool) -> None:
        """One period: whether its packet came."""
        i = self.k % self.window
        v = 1 if ok else 0
        self.sum += v - self.ring[i]
        self.ring[i] = v
        self.k += 1
        self.got += v
        if self.k >= self.window:
            r = self.sum / self.window
            if r < self.min:
                self.min = r

    @property
    def last(self) -> float:
        """Over the last ``window`` periods (fewer at the start)."""
        n = min(self.k, self.window)
        if n == 0:
            return 1.0
        return (self.sum - (self.window - n)) / n

    @property
    def mean(self) -> float:
        """Over the whole run."""
        return self.got / self.k if self.k else 1.0


def clamp_command(u: np.ndarray, limit: float, out: np.ndarray) -> tuple[int, float]:
    """Clamp ``u`` to ``|u| <= limit`` into ``out``; refuse a non-finite command.

    Parameters
    ----------
    u : ndarray, shape (M,)
        Motor torques [Nm].
    limit : float
        [Nm]
    out : ndarray, shape (M,)
        Receives the clamped torques.

    Returns
    -------
    n_clamped : int
        How many entries were clamped.
    excess : float
        The largest ``|u| - limit`` clamped away [Nm] (0 if none).

    Raises
    ------
    SafeStop
        A non-finite entry (:data:`EXIT_FAULT`); nothing is written to ``out``.
    """
    n, excess = 0, 0.0
    for i in range(u.shape[0]):
        v = float(u[i])
        if not math.isfinite(v):
            raise SafeStop(f"non-finite motor torque command tau_m_{i + 1} = {v}", EXIT_FAULT)
    for i in range(u.shape[0]):
        v = float(u[i])
        if abs(v) > limit:
            n += 1
            excess = max(excess, abs(v) - limit)
            v = math.copysign(limit, v)
        out[i] = v
    return n, excess
