"""What the machine takes from a run: the hypervisor's steal and the process's waits."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from tendonarm.rig.timing import HostTime

pytestmark = pytest.mark.skipif(not os.path.exists("/proc/self/schedstat"), reason="no procfs")


def test_steal_is_the_eighth_column_of_proc_stat_in_clock_ticks():
    before = HostTime.steal_s()
    with open("/proc/stat") as fh:
        cpu = fh.readline().split()
    after = HostTime.steal_s()
    assert cpu[0] == "cpu"
    independent = int(cpu[8]) / os.sysconf("SC_CLK_TCK")
    assert before <= independent <= after


def test_a_competitor_on_the_same_cpu_shows_as_run_delay():
    cpu = min(os.sched_getaffinity(0))
    spin = f"import os, time\nos.sched_setaffinity(0, {{{cpu}}})\nt = time.time()\n"
    spin += "while time.time() - t < 5: pass"
    kept = os.sched_getaffinity(0)
    rival = subprocess.Popen([sys.executable, "-c", spin])
    try:
        os.sched_setaffinity(0, {cpu})
        time.sleep(0.3)  # the rival is pinned and spinning
        host = HostTime().start()
        end = time.monotonic() + 0.4
        while time.monotonic() < end:
            pass
        figures = host.stop()
    finally:
        os.sched_setaffinity(0, kept)
        rival.kill()
        rival.wait()
    # two runnable processes on one CPU: each waits about half of the time (CFS)
    assert 100.0 <= figures["run_delay_ms"] <= 400.0, figures
    assert figures["host_steal_ms"] >= 0.0
    assert 0.0 <= figures["host_steal_percent"] <= 100.0
