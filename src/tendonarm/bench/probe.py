"""Measurements that need a fresh interpreter: ``python -m tendonarm.bench.probe TASK [ARGS]``.

Each task prints one JSON object on its last line of stdout.

``compile [parts=a,b]``
    Import tendonarm, then call every compiled entry point once (closed loop,
    batch driver, RLS, off-line fits, the Controller and Plant stepped from
    Python) and time each first call; ``parts`` limits it to those of
    :data:`COMPILE_PARTS`. Run with a fresh ``NUMBA_CACHE_DIR`` this is the cold
    compile time; run again with the same directory, the time to load every
    kernel from the cache.
``measure [quick=1] [progress=1] [parts=a,b] [batch_runs=N] [n_jobs=N]``
    The in-process figures (:func:`tendonarm.bench.suite.measure`).
``uncompiled PRESET DURATION``
    The closed loop for ``DURATION`` seconds; meant to run with
    ``NUMBA_DISABLE_JIT=1`` (the same source as plain Python).

:data:`IMPORT_TIMER` is a ``python -c`` script (``-m`` would import tendonarm
before the timer starts) that times ``import tendonarm`` and then the imports
``tendonarm simulate`` needs.
"""

from __future__ import annotations

import json
import sys
import time

IMPORT_TIMER = """
import json, time
t0 = time.perf_counter()
import tendonarm
t1 = time.perf_counter()
import tendonarm.config, tendonarm.sim
t2 = time.perf_counter()
print(json.dumps({"import_tendonarm_s": t1 - t0, "import_sim_s": t2 - t1}))
"""


#: the entry points the ``compile`` task calls, in order
COMPILE_PARTS = ("closed_loop", "batch_driver", "rls", "rls_update", "fit_least_squares",
                 "fit_output_error", "python_step")  # fmt: skip


def _compile(*args: str) -> dict:
    opts = dict(a.split("=", 1) for a in args)
    wanted = opts.get("parts", ",".join(COMPILE_PARTS)).split(",")
    unknown = sorted(set(wanted) - set(COMPILE_PARTS))
    if unknown:
        raise SystemExit(f"unknown compile parts {unknown}; parts: {', '.join(COMPILE_PARTS)}")
    t0 = time.perf_counter()
    import numpy as np

    import tendonarm
    from tendonarm.sim import simulate

    t_import = time.perf_counter() - t0
    parts: dict[str, float] = {}

    def first(name, fn):
        if name not in wanted:
            return
        t = time.perf_counter()
        fn()
        parts[name] = time.perf_counter() - t

    first("closed_loop", lambda: simulate(tendonarm.make("arm2x6"), duration=0.01))

    def batch():
        from tendonarm.sim.batch import simulate_batch

        simulate_batch([tendonarm.make("arm1x2")], n_jobs=1, duration=0.01)

    first("batch_driver", batch)
    from tendonarm.bench import ident_bench

    if ident_bench.recursive_available() and {"rls", "rls_update"} & set(wanted):
        gamma, y = ident_bench.synthetic_regression(1000, rng=0)
        first("rls", lambda: ident_bench.compiled_rls_run(gamma, y))
        first("rls_update", lambda: ident_bench.compiled_rls_updates(gamma[:10], y[:10]))
    if ident_bench.offline_available() and {"fit_least_squares", "fit_output_error"} & set(wanted):
        log = ident_bench.contact_log(duration=2.0)
        first("fit_least_squares", lambda: ident_bench.fit_ls(log))
        first("fit_output_error", lambda: ident_bench.fit_oe(log))

    def python_step():
        # the kernels a user's own 1 kHz loop calls (python_step_us; a rig's controller)
        from tendonarm.control.controller import Controller
        from tendonarm.sim.steppable import Plant

        p = tendonarm.make("arm2x6")
        plant, ctrl = Plant(p), Controller(p)
        ctrl.step(plant.measure())
        plant.step(np.zeros(p.n_tendons))

    first("python_step", python_step)
    return {"import_s": t_import, "parts": parts, "total_s": sum(parts.values())}


def _uncompiled(preset: str, duration: str) -> dict:
    import tendonarm
    from tendonarm._jit import is_compiled
    from tendonarm.sim import simulate

    p = tendonarm.make(preset)
    simulate(p, duration=p.controller.T * 2)  # first-call overheads of plain Python
    res = simulate(p, duration=float(duration))
    return {
        "wall_s": res.meta["wall_time_s"],
        "duration": float(duration),
        "compiled": is_compiled(),
    }


def _measure(*args: str) -> dict:
    from tendonarm.bench.suite import IN_PROCESS, measure

    opts = dict(a.split("=", 1) for a in args)
    figures, notes = measure(
        quick=opts.get("quick", "0") == "1",
        progress=opts.get("progress", "0") == "1",
        parts=tuple(opts.get("parts", ",".join(IN_PROCESS)).split(",")),
        batch_runs=int(opts["batch_runs"]) if "batch_runs" in opts else None,
        n_jobs=int(opts["n_jobs"]) if "n_jobs" in opts else None,
    )
    return {"figures": [f.to_dict() for f in figures], "notes": notes}


def main(argv: list[str]) -> int:
    """Run one task; print its JSON."""
    if not argv:
        print(__doc__, file=sys.stderr)
        return 2
    task, args = argv[0], argv[1:]
    tasks = {"compile": _compile, "uncompiled": _uncompiled, "measure": _measure}
    if task not in tasks:
        print(f"unknown task {task!r}; tasks: {', '.join(tasks)}", file=sys.stderr)
        return 2
    out = tasks[task](*args)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
