"""Batch: 1000 runs of arm1x2, 15 s each, different environments and seeds, on all cores.

The figure is the wall time of :func:`tendonarm.sim.batch.simulate_batch`
over the whole sweep (building the parameter sets is not timed, in neither
case); the baseline a Python loop of :func:`tendonarm.sim.simulate` calls
over the first runs of the same sweep, scaled to the full count. ``quick``
runs fewer runs of the same length and scales both to 1000 runs.
"""

from __future__ import annotations

import time

import numpy as np

from tendonarm.bench.harness import Baseline, Figure

__all__ = ["bench_batch", "sweep"]


def sweep(n_runs: int, duration: float = 15.0, rng=0) -> list:
    """``n_runs`` arm1x2 scenarios: Ke in [1, 10] Nm/rad, De in [0.5, 5] Nm s/rad, seed = index."""
    import tendonarm

    gen = np.random.default_rng(rng)
    base = tendonarm.make("arm1x2").replace(duration=duration)
    Ke = gen.uniform(1.0, 10.0, n_runs)
    De = gen.uniform(0.5, 5.0, n_runs)
    return [
        base.with_changes(**{"environment.Ke": float(k), "environment.De": float(d)}).replace(
            seed=i
        )
        for i, (k, d) in enumerate(zip(Ke, De, strict=True))
    ]


def bench_batch(
    quick: bool = False,
    progress: bool = False,
    n_runs: int | None = None,
    n_jobs: int | None = None,
) -> list[Figure]:
    """Wall time of 1000 x 15 s arm1x2 runs with ``simulate_batch``; baseline simulate() calls."""
    from tendonarm.bench._progress import bar, step
    from tendonarm.sim import simulate
    from tendonarm.sim.batch import default_jobs, simulate_batch

    target_runs = 1000
    duration = 15.0
    if n_runs is None:
        n_runs = 8 if quick else target_runs
    n_loop = 1 if quick else 10
    jobs = n_jobs or default_jobs()
    params = sweep(n_runs, duration)
    # compile or load the driver outside the timing
    simulate_batch(params[:1], n_jobs=1, duration=0.01)
    simulate(params[0], duration=0.01)
    with step(f"batch: {n_runs} x {duration:g} s arm1x2 on {jobs} threads", progress):
        res = simulate_batch(params, n_jobs=jobs, progress=progress)
    wall = res.wall_time_s
    scale = target_runs / n_runs
    with step(f"batch baseline: a Python loop of simulate(), {n_loop} runs", progress):
        pb = bar(n_loop, "simulate() loop", progress, unit="run")
        loop_walls = []
        for p in params[:n_loop]:
            t0 = time.perf_counter()
            simulate(p)
            loop_walls.append(time.perf_counter() - t0)
            pb.update(1)
        pb.close()
    per_run = float(np.mean(loop_walls))
    periods = n_runs * round(duration / 0.001)
    failed = int(res.failed.sum())
    scaled = f" (measured on {n_runs} runs, scaled x{scale:g})" if scale != 1 else ""
    return [
        Figure(
            "batch_seconds",
            wall * scale,
            "s",
            f"batch: {target_runs} runs of arm1x2 x {duration:g} s, different Ke, De and seeds, "
            f"simulate_batch on {jobs} threads",
            f"one batch{scaled}",
            target=10.0,
            baselines=(
                Baseline(
                    "batch_python_loop_s",
                    per_run * target_runs,
                    "a Python loop of simulate() calls",
                    f"mean of {n_loop} runs x {target_runs}, one core, full logs",
                ),
            ),
            note=(
                f"{per_run * n_runs / wall:.2f} x the Python loop (the goal: >= 5); "
                f"{wall / periods * jobs * 1e6:.2f} us per control period per thread, "
                f"{failed} failed runs"
            ),
        )
    ]
