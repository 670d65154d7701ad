"""benchmarks/profile_host.py's report: percentiles, correlation and windows of its rows."""

from __future__ import annotations

import numpy as np

from benchmarks.profile_host import chain, summary


def test_the_chain_is_the_recurrence_it_times():
    x = 1.0
    for _ in range(1000):
        x = x * 1.0000001 + 1e-9
    assert chain(1000) == x


def test_two_speeds_show_in_the_windows_and_the_histogram():
    rows = np.column_stack([np.full(200, 3e-3), np.r_[np.full(100, 2.9e-6), np.full(100, 3.8e-6)]])
    rows[:, 0] += np.linspace(0, 1e-6, 200)  # the chain must vary for a correlation
    lines = summary(rows, windows=4)
    assert lines[0] == "200 pairs"
    assert lines[2].endswith("2.900 2.900 3.350 3.800 3.800")
    assert lines[4] == "loop median by window: 2.90 2.90 3.80 3.80"
    assert "2.90:100" in lines[5] and lines[5].endswith(":100")
