"""Rig timing: ``tendonarm rig run`` against ``tendonarm rig emulate`` on localhost at 1 kHz.

Two real processes over real UDP sockets on 127.0.0.1, both with
``--realtime`` (SCHED_FIFO, a CPU each, locked memory, where the OS grants
them): 60 s of arm1x2 (``--quick``: 5 s). The figures come from the run's
``log.json`` (``meta.rig``):

``rig_deadline_miss_percent``
    Periods whose command left more than T/2 after its deadline, or skipped.
``rig_period_error_p99_us``
    99th percentile of ``|period - T|``.
``rig_rtt_p50_us``
    Median of command sent to answering state received (the emulator's plant
    step, about 100-200 us of Python and compiled code, included).
``rig_exec_time_p99_us``
    99th percentile of state taken to command sent (the controller's step).

The machine's load average and whether SCHED_FIFO was granted are in each
figure's note: timing measured on a shared machine says little about an idle one.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tendonarm.bench.harness import Figure

__all__ = ["bench_rig"]

#: figure name -> (summary key, label, target)
_FIGURES = {
    "rig_deadline_miss_percent": ("deadline_miss_percent", "deadline misses", 0.1),
    "rig_period_error_p99_us": ("period_error_p99_us", "period error |period - T|, p99", 100.0),
    "rig_rtt_p50_us": ("rtt_p50_us", "round trip command -> state, p50", 100.0),
    "rig_exec_time_p99_us": ("exec_time_p99_us", "execution time state -> command, p99", 100.0),
}


def _emulator(env: dict[str, str], cwd: str) -> tuple[subprocess.Popen, str]:
    cmd = [sys.executable, "-m", "tendonarm", "rig", "emulate", "arm1x2", "--realtime",
           "--bind", "127.0.0.1:0", "--wait", "900"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stderr=subprocess.PIPE, text=True)
    for line in proc.stderr:
        m = re.search(r" on (127\.0\.0\.1:\d+) ", line)
        if m:
            return proc, m.group(1)
    proc.wait()
    raise RuntimeError("the rig emulator did not start")


def bench_rig(
    quick: bool = False, progress: bool = False, env: dict[str, str] | None = None
) -> list[Figure]:
    """The rig timing figures of one run (60 s, ``quick``: 5 s) at 1 kHz on localhost.

    Parameters
    ----------
    quick : bool
        5 s instead of 60 s.
    progress : bool
        Report progress on stderr.
    env : dict, optional
        Environment of the two processes (a package snapshot); default this one's.

    Returns
    -------
    list of Figure
    """
    from tendonarm.bench._progress import step

    duration = 5.0 if quick else 60.0
    full_env = {**os.environ, **(env or {})}
    load0 = os.getloadavg()[0]
    with (
        step(f"rig: {duration:g} s of arm1x2 at 1 kHz against the emulator", progress),
        tempfile.TemporaryDirectory(prefix="tendonarm-bench-rig-") as tmp,
    ):
        emu, address = _emulator(full_env, tmp)
        try:
            cmd = [sys.executable, "-m", "tendonarm", "rig", "run", "arm1x2", "--rig", address,
                   "--realtime", "--duration", f"{duration:g}", "--no-figures",
                   "--out", "run"]  # fmt: skip
            t0 = time.perf_counter()
            r = subprocess.run(cmd, cwd=tmp, env=full_env, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            emu.wait(timeout=60)
        finally:
            if emu.poll() is None:
                emu.kill()
                emu.wait()
        log = Path(tmp) / "run" / "log.json"
        if not log.is_file():  # a safe stop still writes it: this is a failure to start
            raise RuntimeError(f"tendonarm rig run failed: {r.stderr.strip()[-300:]}")
        meta = json.loads(log.read_text())["meta"]["rig"]
    load1 = os.getloadavg()[0]
    fifo = "granted" if any("SCHED_FIFO priority" in x for x in meta["realtime"]) else "refused"
    note = (
        f"{meta['periods']} periods; success rate {meta['success_rate_percent']:.2f} %; "
        f"round trip without the rig's own time (its hold_ns), p50 "
        f"{meta['rtt_link_p50_us']:.0f} us; "
        f"SCHED_FIFO {fifo}; load average {load0:.1f} before, {load1:.1f} after "
        f"(2-core machine: remeasure idle); run wall {wall:.1f} s"
        + ("" if r.returncode == 0 else f"; the run ended in a safe stop: {meta['message']}")
    )
    return [
        Figure(
            name,
            float(meta[key]),
            "%" if name.endswith("percent") else "us",
            f"rig {label} ({duration:g} s at 1 kHz, localhost)",
            "one run",
            target=target,
            note=note,
        )
        for name, (key, label, target) in _FIGURES.items()
    ]
