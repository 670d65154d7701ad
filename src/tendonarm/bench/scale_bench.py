"""Scale: the command line end to end on long runs, and sweeps on dask against simulate_batch.

``simulate_end_to_end_realtime_factor``
    ``tendonarm simulate arm2x6`` (log and figures written, warm cache) for a
    duration ``D`` and for ``D + 60`` s: 60 simulated seconds over what they
    add to the wall time. The full benchmark also runs ``--duration 600`` and
    notes its wall time, peak resident memory (``wait4``'s ``ru_maxrss`` of that
    process) and log size.
``sweep_overhead_ratio``
    The wall time of ``tendonarm.sweep`` (cluster start-up included) of arm1x2
    x 15 s runs on a LocalCluster of 2 worker processes, over the wall time of
    :func:`~tendonarm.sim.batch.simulate_batch` of the same runs on 2 threads.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tendonarm.bench.harness import Baseline, Figure, package_snapshot

__all__ = ["bench_end_to_end", "bench_sweep", "sweep_missing"]


def sweep_missing() -> str | None:
    """Why ``tendonarm.sweep`` cannot run here (the sweep extra is missing), or None.

    Returns
    -------
    str or None
    """
    from tendonarm.sweeps import missing_dependency

    return missing_dependency()


def _run(cmd: list[str], cwd: str, env: dict[str, str]) -> tuple[float, float, float]:
    """Wall time [s], peak resident memory [MB] and CPU time [s] of one process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        cmd,
        cwd=cwd,
        env={**os.environ, **env},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[2:])} failed: {err.strip()[-300:]}")
    return wall, usage.ru_maxrss / 1024.0, usage.ru_utime + usage.ru_stime


def bench_end_to_end(
    quick: bool = False, progress: bool = False, env: dict[str, str] | None = None
) -> list[Figure]:
    """Cost of 60 extra simulated seconds of ``tendonarm simulate arm2x6``, end to end."""
    if env is None:
        with package_snapshot() as snap:
            return bench_end_to_end(quick, progress, snap)
    from tendonarm.bench._progress import step

    short = 5.0 if quick else 60.0
    reps = 1 if quick else 3
    cmd = [sys.executable, "-m", "tendonarm", "simulate", "arm2x6", "--quiet"]
    note = ""
    with (
        step(f"end to end: tendonarm simulate arm2x6, {short:g} s and {short + 60:g} s", progress),
        tempfile.TemporaryDirectory(prefix="tendonarm-bench-") as tmp,
    ):
        _run([*cmd, "--duration", "1", "--out", "warm"], tmp, env)  # loads the kernels once
        a, b = [], []
        for _ in range(reps):
            a.append(_run([*cmd, "--duration", f"{short:g}", "--out", "a"], tmp, env))
            b.append(_run([*cmd, "--duration", f"{short + 60:g}", "--out", "b"], tmp, env))
        if not quick:
            wall, rss, _ = _run([*cmd, "--duration", "600", "--out", "long"], tmp, env)
            size = (Path(tmp) / "long" / "log.parquet").stat().st_size / 1e6
            note = (
                f"; --duration 600: {wall:.1f} s wall, peak RSS {rss:.0f} MB, "
                f"log.parquet {size:.0f} MB (targets 20 s, 300 MB, 150 MB)"
            )
    extra = max(min(r[0] for r in b) - min(r[0] for r in a), 1e-3)
    # on a shared machine the wall times carry the other users' load; the CPU time does not
    extra_cpu = min(r[2] for r in b) - min(r[2] for r in a)
    return [
        Figure(
            "simulate_end_to_end_realtime_factor",
            60.0 / extra,
            "x real time",
            "60 extra simulated seconds of `tendonarm simulate arm2x6` (log.parquet and "
            "figures written, warm cache), end to end",
            f"min of {reps} at {short:g} s and at {short + 60:g} s",
            higher_is_better=True,
            target=60.0,
            baselines=(
                Baseline(
                    "simulate_short_s", min(r[0] for r in a), f"`--duration {short:g}` wall time"
                ),
                Baseline(
                    "simulate_long_s",
                    min(r[0] for r in b),
                    f"`--duration {short + 60:g}` wall time",
                ),
            ),
            note=f"60 s more cost {extra:.2f} s wall, {extra_cpu:.2f} s CPU" + note,
        )
    ]


def bench_sweep(quick: bool = False, progress: bool = False) -> list[Figure]:
    """``tendonarm.sweep`` on a LocalCluster of 2 processes against simulate_batch on 2 threads."""
    import numpy as np

    import tendonarm
    from tendonarm.bench._progress import step
    from tendonarm.sim.batch import simulate_batch
    from tendonarm.sweeps import parse_grid, plan_runs

    n_ke, seeds = (50, 2) if quick else (1000, 2)
    duration = 15.0
    base = tendonarm.make("arm1x2")
    grid = {"environment.Ke": [float(k) for k in np.linspace(1.0, 10.0, n_ke)]}
    runs = plan_runs(base, parse_grid(base, grid), seeds, duration)
    params = [r.params(base, duration) for r in runs]
    simulate_batch(params[:1], n_jobs=1, duration=0.01)  # loads the driver outside the timing
    n = len(runs)
    with step(f"sweep baseline: simulate_batch of {n} x {duration:g} s on 2 threads", progress):
        batch = simulate_batch(params, n_jobs=2).wall_time_s
    with (
        step(f"sweep: {n} x {duration:g} s on a LocalCluster of 2 processes", progress),
        tempfile.TemporaryDirectory(prefix="tendonarm-bench-sweep-") as tmp,
    ):
        t0 = time.perf_counter()
        df = tendonarm.sweep(
            base, grid, seeds=seeds, duration=duration, workers=2, out=tmp, figure=False
        )
        wall = time.perf_counter() - t0
    if len(df) != n:
        raise RuntimeError(f"the sweep returned {len(df)} rows for {n} runs")
    return [
        Figure(
            "sweep_overhead_ratio",
            wall / batch,
            "x simulate_batch",
            f"`tendonarm.sweep` of {n} arm1x2 runs x {duration:g} s on a LocalCluster of 2 "
            "processes (start-up and results.parquet included) over simulate_batch on 2 threads",
            "one sweep" + (" (quick: start-up not amortized)" if quick else ""),
            target=1.5,
            baselines=(Baseline("sweep_simulate_batch_s", batch, "simulate_batch, 2 threads"),),
            note=f"sweep {wall:.1f} s, simulate_batch {batch:.1f} s",
        )
    ]
