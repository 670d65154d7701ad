"""Keeping time on a rig: absolute deadlines, the OS's real-time requests, the timing summary.

:class:`Ticker` waits for absolute deadlines on the monotonic clock: it
sleeps until shortly before the deadline, then spins on the clock (a sleep
alone wakes 50-100 us late, and on an idle VM at p99 120-740 us late:
measured with SCHED_FIFO on this project's 2-core VM). :func:`request_realtime`
asks for SCHED_FIFO, a CPU, locked memory and a 0 us CPU wake-up latency and says
what was granted.
:func:`timing_summary` reduces the per-period channels of a run.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import fcntl
import os
import struct
import time
from collections.abc import Iterator

import numpy as np

from tendonarm.rig.poll import yield_if_realtime

__all__ = ["RIG_LOCK_PATH", "TIMING_CHANNELS", "HostTime", "Ticker", "machine_lock",
           "request_realtime", "timing_summary"]  # fmt: skip

#: the lock that ``tests/rig`` and ``tendonarm bench --only rig`` hold on this machine: two
#: real-time rig pairs pinned to the same CPUs at the same SCHED_FIFO priority starve each
#: other (two overlapping 5 s runs: 5 % and 77 % success)
RIG_LOCK_PATH = "/tmp/tendonarm-rig-realtime.lock"

#: per-period timing channels of a rig log: (name, unit, meaning)
TIMING_CHANNELS = (
    ("rig_period", "s", "time since the previous period started"),
    ("rig_exec", "s", "period start (state taken) to command sent"),
    ("rig_rtt", "s", "command sent to the rig's answering state received (NaN: none)"),
    ("rig_late", "-", "1: the command left more than T/2 after its deadline, or periods skipped"),
    ("rig_fresh", "-", "1: the period had a new state from the rig; 0: the last one was held"),
)


class Ticker:
    """Absolute deadlines ``t0 + k T`` on ``time.monotonic_ns``.

    Parameters
    ----------
    period_ns : int
        T [ns].
    spin_ns : int
        How long before a deadline the sleep ends and the spin begins [ns].
    """

    def __init__(self, period_ns: int, spin_ns: int = 300_000):
        self.period_ns = period_ns
        self.spin_ns = spin_ns
        self.t0 = time.monotonic_ns()

    def deadline(self, k: int) -> int:
        """Deadline of period ``k`` [ns]."""
        return self.t0 + k * self.period_ns

    def wait(self, deadline_ns: int) -> int:
        """Sleep, then spin until ``deadline_ns``; return the time woken [ns].

        Parameters
        ----------
        deadline_ns : int

        Returns
        -------
        int
            ``time.monotonic_ns()`` at the end of the wait (>= ``deadline_ns``).
        """
        clock = time.monotonic_ns
        rest = deadline_ns - clock() - self.spin_ns
        if rest > 0:
            time.sleep(rest * 1e-9)
        give = yield_if_realtime()  # a peer of the same priority may run while we spin
        now = clock()
        while now < deadline_ns:
            if give is not None:
                give()
            now = clock()
        return now


@contextlib.contextmanager
def machine_lock(timeout_s: float = 900.0, path: str = RIG_LOCK_PATH) -> Iterator[None]:
    """Hold the machine's rig lock, waiting for another holder up to ``timeout_s``.

    Parameters
    ----------
    timeout_s : float
        [s]
    path : str
        The lock file.

    Raises
    ------
    TimeoutError
        Still held by another process after ``timeout_s``.
    """
    with open(path, "a+") as fh:
        end = time.monotonic() + timeout_s
        while True:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > end:
                    raise TimeoutError(f"{path} held for more than {timeout_s:g} s") from None
                time.sleep(0.2)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def request_realtime(priority: int = 80, cpu: int | None = None) -> list[str]:
    """Ask the OS for SCHED_FIFO, one CPU, locked memory and awake CPUs; say what was granted.

    A refusal is a line, not an error (an unprivileged user gets none of it).

    Parameters
    ----------
    priority : int
        SCHED_FIFO priority (1-99).
    cpu : int, optional
        The CPU to run on; default the last one allowed.

    Returns
    -------
    list of str
        One line per request: granted or refused, and why.
    """
    lines = []
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        lines.append(f"realtime: SCHED_FIFO priority {priority} granted")
    except (OSError, AttributeError) as exc:
        lines.append(f"realtime: SCHED_FIFO refused ({_why(exc)}); running SCHED_OTHER")
    try:
        allowed = sorted(os.sched_getaffinity(0))
        chosen = allowed[-1] if cpu is None else cpu
        os.sched_setaffinity(0, {chosen})
        lines.append(f"realtime: pinned to CPU {chosen} (of {len(allowed)} allowed)")
    except (OSError, AttributeError, ValueError) as exc:
        lines.append(f"realtime: CPU affinity refused ({_why(exc)})")
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        if libc.mlockall(1 | 2) == 0:  # MCL_CURRENT | MCL_FUTURE
            lines.append("realtime: memory locked (mlockall)")
        else:
            lines.append(f"realtime: mlockall refused ({os.strerror(ctypes.get_errno())})")
    except (OSError, AttributeError, TypeError) as exc:
        lines.append(f"realtime: mlockall unavailable ({_why(exc)})")
    lines.append(_hold_cpu_awake())
    return lines


#: the open PM QoS request of :func:`_hold_cpu_awake` (released when the process ends)
_LATENCY_REQUEST: list[int] = []


def _hold_cpu_awake() -> str:
    """Ask the kernel for a 0 us CPU wake-up latency while this process lives.

    An idle CPU halts between periods, and on a VM a halted vCPU takes from 0.1 to
    several ms to run again: on this project's idle 2-core VM a 3 s real-time run
    had a 74 % success rate and a round-trip median of 613 us, and 99.7 % and 73 us
    with this request held (the same run under load needs none: busy CPUs never
    halt). The PM QoS interface holds the request as long as the file stays open,
    as ``cyclictest`` does.
    """
    if _LATENCY_REQUEST:
        return "realtime: CPU wake-up latency already held at 0 us"
    fd = -1
    try:
        fd = os.open("/dev/cpu_dma_latency", os.O_WRONLY)
        os.write(fd, struct.pack("i", 0))  # a native s32, in us
    except OSError as exc:
        if fd >= 0:
            os.close(fd)
        return f"realtime: CPU wake-up latency request refused ({_why(exc)}); idle CPUs may halt"
    _LATENCY_REQUEST.append(fd)
    return "realtime: CPU wake-up latency held at 0 us (/dev/cpu_dma_latency)"


def _why(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or str(exc) or type(exc).__name__


class HostTime:
    """What the machine took from a run: the hypervisor's steal and this process's waits.

    On a virtual machine the hypervisor runs other guests on the same physical CPUs;
    the time it takes from this one (the ``steal`` column of ``/proc/stat``) is time in
    which no process here runs, SCHED_FIFO or not, and a 1 kHz loop misses its
    periods whatever its code does. ``/proc/self/schedstat`` gives the time this
    process was runnable but waited for a CPU (another process of this machine had
    it). Both are read at :meth:`start` and at :meth:`stop`; where a file does not
    exist (not Linux) its figure is NaN.

    References
    ----------
    .. [1] proc(5), ``/proc/stat`` (steal, since Linux 2.6.11) and
       ``/proc/[pid]/schedstat`` (run delay).
    """

    #: the kernel's USER_HZ: /proc/stat counts in ticks of 1/USER_HZ s
    _TICK_S = 1.0 / os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 0.01

    def __init__(self) -> None:
        self._steal0 = self._wait0 = self._t0 = float("nan")

    @classmethod
    def steal_s(cls) -> float:
        """The hypervisor's steal from every CPU of this machine since boot [s] (NaN: unknown)."""
        try:
            with open("/proc/stat") as fh:  # cpu user nice system idle iowait irq softirq steal
                fields = fh.readline().split()
            return int(fields[8]) * cls._TICK_S
        except (OSError, IndexError, ValueError):
            return float("nan")

    @staticmethod
    def run_delay_s() -> float:
        """Time this process was runnable and waited for a CPU, since it started [s]."""
        try:
            with open("/proc/self/schedstat") as fh:
                return int(fh.read().split()[1]) * 1e-9
        except (OSError, IndexError, ValueError):
            return float("nan")

    def start(self) -> HostTime:
        """Take the readings the run's figures start from; return ``self``."""
        self._steal0, self._wait0 = self.steal_s(), self.run_delay_s()
        self._t0 = time.monotonic()
        return self

    def stop(self) -> dict[str, float]:
        """The figures since :meth:`start`.

        Returns
        -------
        dict
            ``host_steal_ms`` (summed over the CPUs), ``host_steal_percent`` (of the
            CPU time the machine had in the interval), ``run_delay_ms`` (this process).
        """
        wall = max(time.monotonic() - self._t0, 1e-9)
        steal = self.steal_s() - self._steal0
        return {
            "host_steal_ms": 1e3 * steal,
            "host_steal_percent": 100.0 * steal / (wall * (os.cpu_count() or 1)),
            "run_delay_ms": 1e3 * (self.run_delay_s() - self._wait0),
        }


def _pct(x: np.ndarray, q: float) -> float:
    x = x[np.isfinite(x)]
    return float(np.percentile(x, q)) if x.size else float("nan")


def timing_summary(timing: np.ndarray, T: float, rate_min: float) -> dict[str, float]:
    """The timing figures of a run from its per-period channels.

    Parameters
    ----------
    timing : ndarray, shape (n_steps, 5)
        The columns of :data:`TIMING_CHANNELS` [s] and flags.
    T : float
        Control period [s].
    rate_min : float
        The smallest success rate over windows of 100 periods.

    Returns
    -------
    dict
        ``period_error_{p50,p99,max}_us`` (|period - T|), ``exec_time_*_us``,
        ``rtt_*_us`` (over the periods with a reply), ``deadline_miss_percent``,
        ``success_rate_percent``, ``success_rate_min100_percent``, ``periods``.
    """
    period, exe, rtt, late, fresh = (timing[:, i] for i in range(5))
    err = np.abs(period[1:] - T) * 1e6
    exe = exe * 1e6
    rtt = rtt[np.isfinite(rtt)] * 1e6
    out: dict[str, float] = {"periods": int(timing.shape[0])}
    for name, x in (("period_error", err), ("exec_time", exe), ("rtt", rtt)):
        out[f"{name}_p50_us"] = _pct(x, 50)
        out[f"{name}_p99_us"] = _pct(x, 99)
        out[f"{name}_max_us"] = float(np.nanmax(x)) if np.isfinite(x).any() else float("nan")
    n = max(1, timing.shape[0])
    out["deadline_miss_percent"] = 100.0 * float(late.sum()) / n
    out["success_rate_percent"] = 100.0 * float(fresh.sum()) / n
    out["success_rate_min100_percent"] = 100.0 * rate_min
    return out
