"""One measurement of one checkout, in a fresh process (run by ``benchmarks/compare.py``).

It imports whichever ``tendonarm`` is first on ``PYTHONPATH`` (the checkout under test)
and uses only the API that every revision since 29cb5e4 has: ``tendonarm.make``,
``tendonarm.sim.simulate`` and its ``meta["wall_time_s"]`` (the compiled loop's wall
time), so the same file measures old and new sources alike. It prints one JSON object
on stdout.

Modes::

    python compare_probe.py cold                 # first simulate of arm2x6, fresh cache
    python compare_probe.py wall PRESET D R      # R runs of D seconds after a warm-up
    python compare_probe.py instr PRESET N1 N2   # under callgrind, see below
    python compare_probe.py steps PRESET N R     # the Python round, update(), R x N calls
    python compare_probe.py batch N D L J        # simulate_batch of N x D s arm1x2 runs on
                                                 # J threads; a loop of simulate() over L
    python compare_probe.py mujoco D R           # MuJoCo's plant-only rollouts of arm2x6

``instr`` runs under ``valgrind --tool=callgrind --instr-atstart=no`` and switches
instrumentation on only around the measured calls, through callgrind's client requests
in the small C library named by ``$TA_CALLGRIND_LIB`` (compare.py builds it with gcc):
the compiled loop alone (the dispatcher call of ``run_loop`` that ``simulate`` makes,
one call per run) and the whole ``simulate()``, each for ``N1`` and ``N2`` periods.
compare.py divides the differences by ``N2 - N1``, so that start-up and per-call costs
cancel. Where the revision has them, the same for one ``Controller``/``Plant`` round from
Python, one ``RecursiveLeastSquares.update()`` and the plain-Python step it is compared
with (``_steppers``); for arm1x2 also ``simulate_batch`` of 2 and of 6 runs of 2 s on one
thread and a loop of ``simulate()`` over the same runs (``_count_batch``).
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import resource
import sys
import time

_T0 = time.perf_counter()


def _peak_rss_mb() -> float:
    """Peak resident set size of this process [MB] (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _cpu_s() -> float:
    """CPU time of this process so far [s], user and system."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _origin() -> str:
    import tendonarm

    return os.path.dirname(os.path.abspath(tendonarm.__file__))


def cold() -> dict:
    """Import, then the first ``simulate`` of arm2x6 for 10 ms: compile (or load) included."""
    import tendonarm
    from tendonarm.sim import simulate

    t_import = time.perf_counter() - _T0
    p = tendonarm.make("arm2x6")
    started = time.perf_counter()
    simulate(p, duration=0.01)
    first = time.perf_counter() - started
    return {"import_s": t_import, "first_simulate_s": first, "cpu_s": _cpu_s(),
            "peak_rss_mb": _peak_rss_mb()}  # fmt: skip


def _steppers(preset: str):
    """``(round, update, python_update)`` callables of one step each, or None where the
    revision lacks ``Controller``/``Plant`` or ``RecursiveLeastSquares``.

    ``round``: ``plant.step(ctrl.step(plant.measure()))`` from Python (``python_step_us`` of
    ``tendonarm bench``); ``update``: ``RecursiveLeastSquares(2, windup="none").update`` with
    a list and a float (``rls_update_us``); ``python_update``: the plain-Python two-parameter
    step on floats it is measured against (the bench's ``python_rls_update``).
    """
    import itertools

    import tendonarm

    rnd = upd = py = None
    if hasattr(tendonarm, "Controller") and hasattr(tendonarm, "Plant"):
        p = tendonarm.make(preset).replace(duration=60.0)
        plant, ctrl = tendonarm.Plant(p), tendonarm.Controller(p)

        def rnd():
            plant.step(ctrl.step(plant.measure()))

    try:
        from tendonarm.ident import RecursiveLeastSquares
    except ImportError:
        return rnd, upd, py
    rls = RecursiveLeastSquares(2, beta=0.9999, P0=1e3, windup="none")
    k = itertools.count()
    sample = [[0.05 + 0.02 * math.sin(0.001 * i), 0.02 * math.cos(0.003 * i)] for i in range(997)]
    ys = [3.7819 * g[0] + 3.8482 * g[1] for g in sample]
    s = [0.0, 0.0, 1e3, 0.0, 1e3]

    def upd():
        i = next(k) % 997
        rls.update(sample[i], ys[i])

    def py():
        i = next(k) % 997
        g = sample[i]
        _python_rls_update(s, g[0], g[1], ys[i], 0.9999)

    return rnd, upd, py


def _python_rls_update(s: list, g0: float, g1: float, y: float, beta: float) -> float:
    """The bench's plain-Python two-parameter step (tendonarm.bench.baselines), copied so
    that every revision is measured against the same code."""
    a0, a1, p00, p01, p11 = s
    v0 = p00 * g0 + p01 * g1
    v1 = p01 * g0 + p11 * g1
    c = 1.0 / (beta + g0 * v0 + g1 * v1)
    e = y - (g0 * a0 + g1 * a1)
    k0 = c * v0
    k1 = c * v1
    s[0] = a0 + k0 * e
    s[1] = a1 + k1 * e
    s[2] = (p00 - k0 * v0) / beta
    s[3] = (p01 - k0 * v1) / beta
    s[4] = (p11 - k1 * v1) / beta
    return e


def steps(preset: str, n: int, repeats: int) -> dict:
    """Microseconds per call of the Python round and of update() beside the plain-Python
    step, interleaved: the best of ``repeats`` blocks of ``n`` calls each."""
    fns = dict(zip(("round", "update", "python_update"), _steppers(preset), strict=True))
    out: dict = {}
    for fn in fns.values():
        if fn is not None:
            for _ in range(200):
                fn()
    for _ in range(repeats):
        for name, fn in fns.items():
            if fn is None:
                continue
            started = time.perf_counter()
            for _ in range(n):
                fn()
            out.setdefault(f"{name}_us", []).append((time.perf_counter() - started) / n * 1e6)
    return out


def wall(preset: str, duration: float, repeats: int) -> dict:
    """Loop-only and whole-``simulate`` microseconds per period, ``repeats`` runs after a warm-up.

    Beside the wall times (``meta["wall_time_s"]`` for the loop), the same spans in this
    thread's CPU time (``time.thread_time``), which a neighbour's load does not stretch by
    descheduling the process (it still shares caches and cores).
    """
    import tendonarm
    from tendonarm.sim import simulate, simulator

    p = tendonarm.make(preset)
    simulate(p, duration=0.01)
    n = round(duration / p.controller.T)
    inner = simulator.run_loop
    spent = [0.0]

    def timed(*args, **kwargs):
        started = time.thread_time()
        out = inner(*args, **kwargs)
        spent[0] += time.thread_time() - started
        return out

    simulator.run_loop = timed
    out: dict = {"loop_us": [], "simulate_us": [], "loop_cpu_us": [], "simulate_cpu_us": []}
    for _ in range(repeats):
        spent[0] = 0.0
        started, cpu = time.perf_counter(), time.thread_time()
        r = simulate(p, duration=duration, chunk_seconds=duration)
        out["simulate_cpu_us"].append((time.thread_time() - cpu) / n * 1e6)
        out["simulate_us"].append((time.perf_counter() - started) / n * 1e6)
        out["loop_us"].append(r.meta["wall_time_s"] / n * 1e6)
        out["loop_cpu_us"].append(spent[0] / n * 1e6)
    out["peak_rss_mb"] = _peak_rss_mb()
    return out


def instr(preset: str, n1: int, n2: int) -> dict:
    """Instructions of the loop call and of ``simulate`` for n1 and n2 periods.

    Each count is a callgrind dump labelled ``PRESET:loop-N`` or ``PRESET:simulate-N``.
    """
    import tendonarm
    from tendonarm.sim import simulate, simulator

    cg = ctypes.CDLL(os.environ["TA_CALLGRIND_LIB"])
    cg.ta_dump.argtypes = [ctypes.c_char_p]
    p = tendonarm.make(preset)
    T = p.controller.T
    simulate(p, duration=0.01)  # load from the cache, outside instrumentation
    inner = simulator.run_loop
    label = {"loop": None}

    def counted(*args, **kwargs):
        if label["loop"] is None:
            return inner(*args, **kwargs)
        cg.ta_start()
        out = inner(*args, **kwargs)
        cg.ta_dump(label["loop"].encode())
        cg.ta_stop()
        return out

    simulator.run_loop = counted
    for n in (n1, n2):
        d = n * T
        label["loop"] = f"{preset}:loop-{n}"
        simulate(p, duration=d, chunk_seconds=d)
        label["loop"] = None
        cg.ta_start()
        simulate(p, duration=d, chunk_seconds=d)
        cg.ta_dump(f"{preset}:simulate-{n}".encode())
        cg.ta_stop()
    for name, fn in zip(("round", "update", "python_update"), _steppers(preset), strict=True):
        if fn is None:
            continue
        for _ in range(200):
            fn()
        for n in (n1, n2):
            cg.ta_start()
            for _ in range(n):
                fn()
            cg.ta_dump(f"{preset}:{name}-{n}".encode())
            cg.ta_stop()
    if preset == "arm1x2":
        _count_batch(cg)
    return {"preset": preset, "n1": n1, "n2": n2}


def _batch_runs(n_runs: int, duration: float) -> list:
    """The bench's sweep: arm1x2, Ke uniform in [1, 10], De in [0.5, 5], seed = index."""
    import numpy as np

    import tendonarm

    gen = np.random.default_rng(0)
    base = tendonarm.make("arm1x2").replace(duration=duration)
    Ke, De = gen.uniform(1.0, 10.0, n_runs), gen.uniform(0.5, 5.0, n_runs)
    return [
        base.with_changes(**{"environment.Ke": float(k), "environment.De": float(d)}).replace(
            seed=i
        )
        for i, (k, d) in enumerate(zip(Ke, De, strict=True))
    ]


def batch(n_runs: int, duration: float, n_loop: int, n_jobs: int) -> dict:
    """``simulate_batch`` of the bench's sweep (``batch_seconds``) and a loop of ``simulate()``.

    The sweep is ``tendonarm bench``'s (:func:`_batch_runs`), built here with the API every
    revision has; ``batch_s`` is the batch's wall time scaled to 1000 runs, ``loop_s`` the
    mean ``simulate()`` of the first ``n_loop`` runs times 1000 (``batch_python_loop_s``).
    """
    from tendonarm.sim import simulate
    from tendonarm.sim.batch import simulate_batch

    runs = _batch_runs(n_runs, duration)
    simulate_batch(runs[:1], n_jobs=1, duration=0.01)
    simulate(runs[0], duration=0.01)
    res = simulate_batch(runs, n_jobs=n_jobs)
    started = time.perf_counter()
    for p in runs[:n_loop]:
        simulate(p)
    per_run = (time.perf_counter() - started) / n_loop
    return {"batch_s": [res.wall_time_s * 1000 / n_runs], "loop_s": [per_run * 1000],
            "n_runs": n_runs, "n_loop": n_loop, "n_jobs": n_jobs}  # fmt: skip


def _count_batch(cg, n_runs=(2, 6), duration: float = 2.0) -> None:
    """Callgrind dumps ``arm1x2:batchrun-P`` and ``arm1x2:looprun-P`` (P the periods of all
    runs), for each number of runs in ``n_runs``: ``simulate_batch`` of the sweep's first
    runs on one thread, and a loop of ``simulate()`` over the same runs. compare.py divides
    the difference by the difference of periods: what a run costs, its set-up included,
    without what a batch pays once (its controllers' build)."""
    from tendonarm.sim import simulate
    from tendonarm.sim.batch import simulate_batch

    runs = _batch_runs(max(n_runs), duration)
    simulate_batch(runs[:1], n_jobs=1, duration=0.01)
    for n in n_runs:
        some = runs[:n]
        periods = sum(round(p.duration / p.controller.T) for p in some)
        for what, fn in (("batchrun", lambda s=some: simulate_batch(s, n_jobs=1)),
                         ("looprun", lambda s=some: [simulate(p) for p in s])):  # fmt: skip
            cg.ta_start()
            fn()
            cg.ta_dump(f"arm1x2:{what}-{periods}".encode())
            cg.ta_stop()


def mujoco(duration: float, repeats: int) -> dict:
    """MuJoCo's plant-only rollout of arm2x6, Euler and RK4: microseconds per 1 ms step.

    ``benchmarks/mujoco_model.py`` (copied beside this file by compare.py) builds the model;
    the anchor of ``closed_loop_realtime_factor`` (``benchmarks/external.py``).
    """
    import mujoco_model

    import tendonarm

    p = tendonarm.make("arm2x6")
    out: dict = {}
    for integ in ("Euler", "RK4"):
        _, _, info = mujoco_model.rollout_realtime_factor(p, duration, repeats, integrator=integ)
        out[f"mujoco_{integ.lower()}_us"] = [info["us_per_step"]]
        out["mujoco"] = info["mujoco"]
    return out


def main(argv: list[str]) -> None:
    mode = argv[0]
    if mode == "cold":
        out = cold()
    elif mode == "wall":
        out = wall(argv[1], float(argv[2]), int(argv[3]))
    elif mode == "steps":
        out = steps(argv[1], int(argv[2]), int(argv[3]))
    elif mode == "batch":
        out = batch(int(argv[1]), float(argv[2]), int(argv[3]), int(argv[4]))
    elif mode == "mujoco":
        out = mujoco(float(argv[1]), int(argv[2]))
    elif mode == "instr":
        out = {"runs": [instr(pr, int(argv[2]), int(argv[3])) for pr in argv[1].split(",")]}
    else:
        raise SystemExit(f"compare_probe.py: unknown mode {mode!r}; see the docstring")
    out["tendonarm"] = _origin()
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1:])
