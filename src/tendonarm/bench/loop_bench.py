"""Closed-loop speed, compile time and command-line start-up.

* :func:`bench_closed_loop`: arm2x6 (and arm1x2) under the full controller
  at 1 kHz, one core, compiled; against the same source uncompiled
  (``NUMBA_DISABLE_JIT=1`` in a subprocess, a shorter run scaled); and
  ``python_step_us``, one round of ``Plant`` and ``Controller`` stepped from
  Python. (MuJoCo's plant-only rollout is in the repository's
  ``benchmarks/external.py``, not in the package.)
* :func:`bench_compile`: every kernel's first call in a subprocess with a
  fresh ``NUMBA_CACHE_DIR`` (cold), then again with the same directory (cached).
* :func:`bench_startup`: ``tendonarm simulate arm1x2 --duration 1`` as a
  user runs it, warm cache, start-up included.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

from tendonarm.bench.harness import (
    Baseline,
    Figure,
    package_snapshot,
    repeat,
    run_probe,
    summarize,
)

__all__ = ["bench_closed_loop", "bench_compile", "bench_startup", "loop_walls"]


def loop_walls(preset: str, duration: float, repeats: int) -> list[float]:
    """Wall times of the compiled loop alone (``meta['wall_time_s']``), after a warm-up.

    Parameters
    ----------
    preset : str
        A registered preset.
    duration : float
        Simulated time per repeat [s].
    repeats : int
        How many timed runs.

    Returns
    -------
    list of float
        One wall time per repeat [s].
    """
    import tendonarm
    from tendonarm.sim import simulate

    p = tendonarm.make(preset)
    simulate(p, duration=0.01)  # compile or load from the cache, not timed
    return [simulate(p, duration=duration).meta["wall_time_s"] for _ in range(repeats)]


def _python_round_us(preset: str, n_rounds: int, repeats: int) -> list[float]:
    """Microseconds per ``plant.step(ctrl.step(plant.measure()))`` from a Python loop."""
    import tendonarm

    p = tendonarm.make(preset)
    out = []
    for _ in range(repeats):
        plant, ctrl = tendonarm.Plant(p), tendonarm.Controller(p)  # compiled on the first
        plant.step(ctrl.step(plant.measure()))
        started = time.perf_counter()
        for _ in range(n_rounds):
            plant.step(ctrl.step(plant.measure()))
        out.append((time.perf_counter() - started) / n_rounds * 1e6)
    return out


def _substeps(preset: str) -> int:
    import tendonarm

    return tendonarm.make(preset).substeps


def bench_closed_loop(quick: bool = False, progress: bool = False) -> list[Figure]:
    """Closed-loop real-time factors of arm2x6 and arm1x2 with their baselines."""
    from tendonarm.bench._progress import step

    duration, reps = (2.0, 3) if quick else (8.0, 5)
    with step("closed loop arm2x6", progress):
        walls = loop_walls("arm2x6", duration, reps)
    best, stat = summarize(walls)
    n_periods = round(duration / 0.001)
    with step("closed loop uncompiled (NUMBA_DISABLE_JIT=1)", progress):
        d_u = 0.02 if quick else 0.1
        u = run_probe("uncompiled", "arm2x6", str(d_u), env={"NUMBA_DISABLE_JIT": "1"})
    base = [
        Baseline(
            "closed_loop_uncompiled_realtime_factor",
            d_u / u["wall_s"],
            "the same source uncompiled (NUMBA_DISABLE_JIT=1)",
            f"{d_u:g} s simulated in {u['wall_s']:.2f} s in a subprocess, scaled",
        )
    ]
    arm2x6 = Figure(
        "closed_loop_realtime_factor",
        duration / best,
        "x real time",
        f"closed loop arm2x6 (plant + full controller, 1 kHz, {_substeps('arm2x6')} RK4 "
        "substeps per period), one core",
        f"{stat} x {duration:g} s",
        higher_is_better=True,
        target=1000.0,
        baselines=tuple(base),
        note=f"{best / n_periods * 1e6:.2f} us per control period (loop only, compiled)",
    )
    per_period = Figure(
        "closed_loop_us_per_period",
        best / n_periods * 1e6,
        "us",
        "closed loop arm2x6, time per control period",
        f"{stat} x {duration:g} s",
        target=1.0,
    )
    d1 = 2.0 if quick else 5.0
    with step("closed loop arm1x2", progress):
        w1 = loop_walls("arm1x2", d1, reps)
    b1, stat1 = summarize(w1)
    arm1x2 = Figure(
        "closed_loop_arm1x2_realtime_factor",
        d1 / b1,
        "x real time",
        "closed loop arm1x2, one core",
        f"{stat1} x {d1:g} s",
        higher_is_better=True,
        note=f"{b1 / round(d1 / 0.001) * 1e6:.2f} us per control period",
    )
    n_rounds = 1000 if quick else 4000
    with step("Controller + Plant stepped from Python", progress):
        rounds = _python_round_us("arm2x6", n_rounds, reps)
    r_best, r_stat = summarize(rounds)
    python_step = Figure(
        "python_step_us",
        r_best,
        "us",
        "one plant.measure() + ctrl.step(m) + plant.step(u) round from Python, arm2x6 "
        "(the budget of a user's 1 kHz loop on a rig: 1000 us)",
        f"{r_stat} x {n_rounds} rounds",
        target=5.0,
        baselines=(
            Baseline(
                "python_step_compiled_loop_us",
                best / n_periods * 1e6,
                "the same period inside the compiled loop (simulate)",
                "measured above in this run",
            ),
        ),
        note="the same compiled kernels, called through their entry points",
    )
    return [arm2x6, per_period, arm1x2, python_step]


def bench_compile(
    quick: bool = False, progress: bool = False, env: dict[str, str] | None = None
) -> list[Figure]:
    """Cold and cached compile times, each the first call of every kernel in a subprocess.

    ``env`` is a :func:`~tendonarm.bench.harness.package_snapshot` whose
    kernel cache is still empty; by default a new one.
    """
    if env is None:
        with package_snapshot() as snap:
            return bench_compile(quick, progress, snap)
    from tendonarm.bench._progress import step

    with step("compile, cold cache (subprocess)", progress):
        cold = run_probe("compile", env=env)
    with step("compile, from the cache (subprocess)", progress):
        warm = [run_probe("compile", env=env) for _ in range(1 if quick else 3)]
    parts = ", ".join(f"{k} {v:.2f} s" for k, v in cold["parts"].items())
    parts_warm = ", ".join(
        f"{k} {v:.2f} s" for k, v in min(warm, key=lambda w: w["total_s"])["parts"].items()
    )
    best_warm = min(w["total_s"] for w in warm)
    cold_fig = Figure(
        "compile_cold_s",
        cold["total_s"],
        "s",
        "compile time, cold (fresh NUMBA_CACHE_DIR, a frozen copy of the sources)",
        "1 run",
        note=f"first calls: {parts}; import tendonarm {cold['import_s']:.2f} s not included",
    )
    cached_fig = Figure(
        "compile_cached_s",
        best_warm,
        "s",
        "compile time, loaded from the on-disk cache (same NUMBA_CACHE_DIR)",
        f"min of {len(warm)}",
        baselines=(Baseline("compile_cold_s", cold["total_s"], "compiling cold"),),
        note=f"first calls in a new process: {parts_warm}",
    )
    return [cold_fig, cached_fig]


def _wall(cmd: list[str], cwd: str, env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run(
        cmd, cwd=cwd, capture_output=True, text=True, check=False, env={**os.environ, **env}
    )
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[2:])} failed: {proc.stderr.strip()[-300:]}")
    return wall


def _import_times(env: dict[str, str]) -> dict:
    import json

    from tendonarm.bench.probe import IMPORT_TIMER

    proc = subprocess.run(
        [sys.executable, "-c", IMPORT_TIMER],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, **env},
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


def bench_startup(
    quick: bool = False, progress: bool = False, env: dict[str, str] | None = None
) -> list[Figure]:
    """``tendonarm simulate arm1x2 --duration 1`` wall time, warm cache, start-up included.

    ``env``: a :func:`~tendonarm.bench.harness.package_snapshot` (ideally with
    its cache already filled by :func:`bench_compile`); by default a new one,
    warmed by an untimed first run.
    """
    if env is None:
        with package_snapshot() as snap:
            return bench_startup(quick, progress, snap)
    from tendonarm.bench._progress import step

    reps = 1 if quick else 5
    py = sys.executable
    with (
        step("start-up: tendonarm simulate arm1x2 --duration 1", progress),
        tempfile.TemporaryDirectory(prefix="tendonarm-bench-") as tmp,
    ):
        cmd = [py, "-m", "tendonarm", "simulate", "arm1x2", "--duration", "1", "--quiet"]
        # the kernel cache of env is warm (filled by the compile probe); one more warm-up
        # run only in a full benchmark
        warm = 0 if quick else 1
        full = repeat(lambda: _wall([*cmd, "--out", "run"], tmp, env), reps, warmup=warm)
        bare = repeat(
            lambda: _wall([*cmd, "--out", "run2", "--no-figures"], tmp, env), reps, warmup=warm
        )
        interp = repeat(lambda: _wall([py, "-c", "pass"], tmp, env), reps)
        imp = [_import_times(env) for _ in range(max(reps, 3))]
    v, stat = summarize(full)
    return [
        Figure(
            "startup_simulate_s",
            v,
            "s",
            "`tendonarm simulate arm1x2 --duration 1` (warm cache, log + figures written)",
            stat,
            target=2.0,
            baselines=(
                Baseline("startup_simulate_no_figures_s", min(bare), "the same with --no-figures"),
                Baseline("python_startup_s", min(interp), "a bare `python -c pass`"),
            ),
            note=(
                f"import tendonarm {min(i['import_tendonarm_s'] for i in imp):.2f} s, then "
                f"tendonarm.sim + config {min(i['import_sim_s'] for i in imp):.2f} s"
            ),
        )
    ]
