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
``rig_udp_floor_block_p50_us``, ``rig_udp_floor_spin_p50_us``
    The machine's floor: the median round trip of a bare 332-byte UDP
    ping-pong between two processes at 1 kHz (the same CPUs and scheduling as
    the rig's two ends, no protocol, no plant), both ends waiting blocking,
    then both with :func:`~tendonarm.rig.poll.receive_into`'s bounded busy-poll.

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
from tendonarm.rig.timing import machine_lock

__all__ = ["bench_rig"]

#: figure name -> (summary key, label, target)
_FIGURES = {
    "rig_deadline_miss_percent": ("deadline_miss_percent", "deadline misses", 0.1),
    "rig_period_error_p99_us": ("period_error_p99_us", "period error |period - T|, p99", 100.0),
    "rig_rtt_p50_us": ("rtt_p50_us", "round trip command -> state, p50", 100.0),
    "rig_exec_time_p99_us": ("exec_time_p99_us", "execution time state -> command, p99", 100.0),
}


#: a bare UDP ping-pong between two processes, 2000 round trips at 1 kHz, with the rig's CPUs,
#: SCHED_FIFO (if granted) and waits; argv: spin window [us] (0: blocking). Prints p50 p99 [us].
_PINGPONG = """
import os, socket, sys, time
import numpy as np
from tendonarm.rig.poll import receive_into
W, n, T = int(float(sys.argv[1]) * 1e3), 2000, 1_000_000
a, b = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
a.bind(("127.0.0.1", 0)); b.bind(("127.0.0.1", 0))
a.connect(b.getsockname()); b.connect(a.getsockname())
a.setblocking(False); b.setblocking(False)
def rt(cpu):
    try:
        os.sched_setaffinity(0, {min(cpu, max(os.sched_getaffinity(0)))})
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(80))
    except (OSError, AttributeError):
        pass
clock, buf, out = time.monotonic_ns, bytearray(2048), bytes(132)
if os.fork() == 0:
    rt(0)
    due = clock()
    for _ in range(n):
        if receive_into(b, buf, due - W, due + W, clock() + 1_000_000_000) < 0:
            break
        b.send(buf[:332])
        due = clock() + T
    os._exit(0)
rt(1)
rtt = np.empty(n)
t0 = clock() + 10 * T
for i in range(n):
    deadline = t0 + i * T
    rest = deadline - clock() - 300_000
    if rest > 0:
        time.sleep(rest * 1e-9)
    while clock() < deadline:
        pass
    sent = clock()
    a.send(out)
    receive_into(a, buf, 0, sent + W, sent + 900_000)
    rtt[i] = (clock() - sent) * 1e-3
os.wait()
print(np.percentile(rtt, 50), np.percentile(rtt, 99))
"""


def _pingpong(spin_us: float, env: dict[str, str]) -> tuple[float, float]:
    """The bare ping-pong's round trip (p50, p99) [us] with a spin window (0: blocking)."""
    r = subprocess.run([sys.executable, "-c", _PINGPONG, f"{spin_us:g}"], env=env,
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    if r.returncode != 0:
        raise RuntimeError(f"the UDP ping-pong failed: {r.stderr.strip()[-300:]}")
    p50, p99 = (float(x) for x in r.stdout.split())
    return p50, p99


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
        machine_lock(),  # not beside another rig pair (tests/rig, another bench)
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
    with machine_lock():
        floor = {w: _pingpong(w, full_env) for w in (0.0, 300.0)}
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
    figures = [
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
    for w, how, verb in ((0.0, "block", "blocking"), (300.0, "spin", "busy-polling")):
        p50, p99 = floor[w]
        figures.append(
            Figure(
                f"rig_udp_floor_{how}_p50_us",
                p50,
                "us",
                f"bare UDP ping-pong between two processes, 1 kHz, both ends {verb}",
                "p50 of 2000",
                note=f"p99 {p99:.0f} us; the machine's floor for rig_rtt_p50_us; load "
                f"average {load1:.1f}",
            )
        )
    return figures
