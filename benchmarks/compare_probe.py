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

``instr`` runs under ``valgrind --tool=callgrind --instr-atstart=no`` and switches
instrumentation on only around the measured calls, through callgrind's client requests
in the small C library named by ``$TA_CALLGRIND_LIB`` (compare.py builds it with gcc):
the compiled loop alone (the dispatcher call of ``run_loop`` that ``simulate`` makes,
one call per run) and the whole ``simulate()``, each for ``N1`` and ``N2`` periods.
compare.py divides the differences by ``N2 - N1``, so that start-up and per-call costs
cancel.
"""

from __future__ import annotations

import ctypes
import json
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
    return {"preset": preset, "n1": n1, "n2": n2}


def main(argv: list[str]) -> None:
    mode = argv[0]
    if mode == "cold":
        out = cold()
    elif mode == "wall":
        out = wall(argv[1], float(argv[2]), int(argv[3]))
    elif mode == "instr":
        out = {"runs": [instr(pr, int(argv[2]), int(argv[3])) for pr in argv[1].split(",")]}
    else:
        raise SystemExit(f"compare_probe.py: unknown mode {mode!r}; use cold, wall or instr")
    out["tendonarm"] = _origin()
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1:])
