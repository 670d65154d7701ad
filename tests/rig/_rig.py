"""Helpers of the rig tests: real emulator processes on 127.0.0.1, the real CLI."""

from __future__ import annotations

import os
import queue
import re
import subprocess
import sys
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class EmulatorProcess:
    """``tendonarm rig emulate ... --bind 127.0.0.1:0`` in a subprocess, on its ``port``.

    A thread reads its stderr line by line (``lines``); the constructor waits
    (bounded) for the line naming the port.
    """

    def __init__(self, *args: str, wait: float = 120.0):
        cmd = [sys.executable, "-m", "tendonarm", "rig", "emulate", *args, "--bind", "127.0.0.1:0"]
        self.proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        self.lines: list[str] = []
        self._q: queue.Queue = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        end = time.monotonic() + wait
        m = None
        while m is None and time.monotonic() < end:
            try:
                line = self._q.get(timeout=max(0.01, end - time.monotonic()))
            except queue.Empty:
                break
            if line is None:
                break
            m = re.search(r" on 127\.0\.0\.1:(\d+) ", line)
        if m is None:
            self.kill()
            raise RuntimeError(f"the emulator did not start: {self.lines}")
        self.port = int(m.group(1))
        self.address = f"127.0.0.1:{self.port}"

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.lines.append(line.rstrip("\n"))
            self._q.put(line)
        self._q.put(None)

    def finish(self, timeout: float = 30.0) -> tuple[int, str]:
        """Exit code and its whole stderr (the last line is the emulator's verdict)."""
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            raise
        self._reader.join(timeout=10)
        return self.proc.returncode, "\n".join(self.lines).strip()

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def run_cli(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """``tendonarm ARGS`` in a subprocess (text, captured)."""
    return subprocess.run(
        [sys.executable, "-m", "tendonarm", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=timeout,
    )


#: a failed real-time attempt is the host's, not the code's, when the hypervisor took at
#: least this share of the machine's CPU time during it (``HostTime``). Measured on this
#: project's 2-core VM (docs/develop.md, "Real-time tests on a shared virtual machine"):
#: 36 runs under 0.00-0.50 % steal all kept their success; every failure seen came under
#: 0.9-11.9 % (CI's clean clones of session 8: 97.2 % success at 2.2 %, link lost at 10.0 and
#: 10.8 %, 90.5 % at 11.9 %, the on-line estimate's run below 99.5 % at 0.9-2.4 %, while a
#: neighbour's guest took up to 38 % of this VM in 5 s windows; a hand run lost the link at
#: 10.9 %)
STARVED_STEAL_PERCENT = 0.75

#: real-time attempts a check makes: another only after one that failed
ATTEMPTS = 4


def realtime_attempts(once, attempts: int = ATTEMPTS) -> list[str]:
    """Run ``once()`` until it passes; fail, or skip if every failure was the host's.

    ``once()`` returns ``(passed, note)``. A test that needs a real-time link cannot
    pass on a machine whose hypervisor takes its CPUs from under it: when every
    attempt failed while the hypervisor stole at least :data:`STARVED_STEAL_PERCENT`
    of the CPU time, the test skips and says how much was stolen each time. One failure
    on a machine that was not robbed fails the test, with every attempt's note.

    Returns
    -------
    list of str
        The notes, the passing attempt's last.
    """
    import pytest

    from tendonarm.rig.timing import HostTime

    seen, robbed = [], 0
    for _ in range(attempts):
        host = HostTime().start()
        passed, note = once()
        steal = host.stop()["host_steal_percent"]
        seen.append(f"{note} [the hypervisor stole {steal:.1f} % of CPU time]")
        if passed:
            return seen
        robbed += steal >= STARVED_STEAL_PERCENT
    if robbed == attempts:
        pytest.skip(f"the host kept no real time: {attempts} attempts failed under steal; {seen}")
    raise AssertionError(f"{attempts} real-time attempts failed: {seen}")
