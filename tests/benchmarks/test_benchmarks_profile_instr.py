"""benchmarks/profile_instr.py: the per-function breakdown of a real callgrind dump."""

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from benchmarks.profile_instr import CALLGRIND_FLAGS, _short, breakdown

_PROGRAM = r"""
#include <valgrind/callgrind.h>
volatile double x = 1.0;
__attribute__((noinline)) void hot(int n) { for (int i = 0; i < n; i++) x = x * 1.0000001 + 1.0; }
__attribute__((noinline)) void cold(int n) { for (int i = 0; i < n; i++) x = x * 1.0000001 + 1.0; }
int main(void) {
    CALLGRIND_START_INSTRUMENTATION;
    CALLGRIND_ZERO_STATS;
    hot(3000);
    cold(1000);
    CALLGRIND_DUMP_STATS_AT("loop");
    CALLGRIND_STOP_INSTRUMENTATION;
    return 0;
}
"""


@pytest.mark.skipif(
    shutil.which("valgrind") is None or shutil.which("gcc") is None,
    reason="needs valgrind and gcc",
)
def test_breakdown_counts_each_function_once(tmp_path: Path):
    """Two identical loops of 3000 and 1000 iterations: self costs 3:1, calls not counted twice."""
    src, exe = tmp_path / "work.c", tmp_path / "work"
    src.write_text(_PROGRAM)
    subprocess.run(["gcc", "-O1", "-no-pie", "-o", str(exe), str(src)], check=True)
    nm = subprocess.run(["nm", "-S", str(exe)], capture_output=True, text=True, check=True)
    fields = [line.split() for line in nm.stdout.splitlines()]
    symbols = [
        (int(f[0], 16), int(f[1], 16), f[3])
        for f in fields
        if len(f) == 4 and f[3] in ("hot", "cold", "main")
    ]
    (tmp_path / "symbols.json").write_text(json.dumps(symbols))
    out = tmp_path / "callgrind.out"
    subprocess.run(
        ["valgrind", *CALLGRIND_FLAGS, f"--callgrind-out-file={out}", str(exe)],
        check=True,
        capture_output=True,
    )
    total, rows, _ = breakdown(out.with_name("callgrind.out.1"), tmp_path / "symbols.json", 1)
    cost = dict(rows)
    assert cost["hot"] == pytest.approx(3 * cost["cold"], rel=0.01)
    assert cost["main"] < 50  # the calls' inclusive costs stay with hot and cold
    assert total == pytest.approx(sum(cost.values()))


def test_short_names_a_numba_symbol():
    mangled = "_ZN9tendonarm3sim6kernel8run_loopB3v35B52c8tJTIeFIjxB2IKSgI4CrvSCKg"
    assert _short(mangled) == "sim.kernel.run_loop"
    assert _short("__sincos_fma") == "__sincos_fma"
