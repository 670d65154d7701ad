"""Helpers of the rig tests: real emulator processes on 127.0.0.1, the real CLI."""

from __future__ import annotations

import os
import re
import select
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class EmulatorProcess:
    """``tendonarm rig emulate ... --bind 127.0.0.1:0`` in a subprocess, on its ``port``."""

    def __init__(self, *args: str, wait: float = 120.0):
        cmd = [sys.executable, "-m", "tendonarm", "rig", "emulate", *args, "--bind", "127.0.0.1:0"]
        self.proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        self.head = []
        end = time.monotonic() + wait
        m = None
        while m is None and time.monotonic() < end:
            line = self._line(end - time.monotonic())
            if not line:
                break
            self.head.append(line.strip())
            m = re.search(r" on 127\.0\.0\.1:(\d+) ", line)
        if m is None:
            self.proc.kill()
            raise RuntimeError(f"the emulator did not start: {line!r}")
        self.port = int(m.group(1))
        self.address = f"127.0.0.1:{self.port}"

    def _line(self, wait: float) -> str:
        ready, _, _ = select.select([self.proc.stderr], [], [], wait)
        return self.proc.stderr.readline() if ready else ""

    def finish(self, timeout: float = 30.0) -> tuple[int, str]:
        """Exit code and the rest of stderr (its last line is the emulator's verdict)."""
        try:
            _, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
            raise
        return self.proc.returncode, err.strip()

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate()


def run_cli(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """``tendonarm ARGS`` in a subprocess (text, captured)."""
    t0 = time.monotonic()
    r = subprocess.run(
        [sys.executable, "-m", "tendonarm", *args],
        capture_output=True, text=True, cwd=ROOT, timeout=timeout,
    )  # fmt: skip
    r.wall = time.monotonic() - t0
    return r
