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
