"""Start-up honesty: say so when the kernels are about to be compiled.

The first run of a version compiles the closed loop (about 45 s) into the
on-disk cache (:func:`tendonarm._jit.cache_dir`, one folder per version of the
kernel sources); later runs load it in a fraction of a second. Whether the
cache is cold is read from the cache itself: numba writes one index file
(``*.nbi``) per cached kernel, so a missing index of an entry kernel means it
will be compiled.

:func:`warm_loop_cache` (``tendonarm reproduce`` calls it) compiles a cold loop
on two cores: the controller step, half of the compile, in a child process
(``python -m tendonarm.sim.startup controller_step``) while this process
compiles the plant and the controller's set-up; :func:`compile_for` compiles
the loop's called kernels for the argument types the loop gives them.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

__all__ = ["announce_compilation", "cold_kernels", "compile_for", "warm_loop_cache"]

MESSAGE = "compiling kernels, first run only (about a minute; later runs start at once)"


def _entry_kernels(kind: str) -> list:
    from tendonarm.sim.kernel import run_loop

    kernels = [run_loop]
    if kind == "sweep":
        from tendonarm.sim.batch import accumulate, run_summarized

        kernels += [run_summarized, accumulate]
    return kernels


def cold_kernels(kind: str = "simulate") -> list[str]:
    """Names of the entry kernels of ``kind`` ("simulate", "reproduce" or "sweep") not cached.

    Empty when kernels are not compiled at all (``NUMBA_DISABLE_JIT=1``) or are
    already loaded in this process.
    """
    from tendonarm._jit import is_compiled

    if not is_compiled():
        return []
    cold = []
    for k in _entry_kernels(kind):
        if k.overloads:  # compiled or loaded already in this process
            continue
        cache = getattr(k, "_cache", None)
        index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
        if index is None or not Path(index).is_file():
            cold.append(k.__name__)
    return cold


def announce_compilation(kind: str = "simulate", stream=None) -> bool:
    """Print :data:`MESSAGE` on stderr if ``kind``'s kernels will be compiled; return whether."""
    if not cold_kernels(kind):
        return False
    print(MESSAGE, file=stream or sys.stderr, flush=True)
    return True


def _loop_calls(preset: str = "arm2x6") -> dict:
    """The closed loop's called kernels with arguments of the types :func:`run_loop` gives them.

    ``{name: (dispatcher, args)}`` for ``controller_step``, ``sample_plant`` and
    ``rk4_step``, built from a real run set-up of ``preset`` (views of its buffers, as the
    loop makes them), so that compiling each for ``numba.typeof`` of its arguments fills the
    cache entry the loop's own compilation then loads.
    """
    from tendonarm.control.stack import controller_arrays, controller_buffers
    from tendonarm.presets import make
    from tendonarm.sim import kernel
    from tendonarm.sim.kernel import plant_buffers
    from tendonarm.sim.plant import plant_arrays, rk4_step

    p = make(preset)
    N, M = p.n_joints, p.n_tendons
    C = controller_arrays(p)
    Z = controller_buffers(C, bind=False)  # compile_for compiles the step itself
    P = plant_arrays(p)
    n = 2 * N + 3 * M + 1 + (2 if P.env_kind == kernel.ENV_OBJECT else 0)
    B = plant_buffers(p, np.zeros(n))
    V = B.V
    vec = tuple(V[i, :w] for i, w in enumerate((n, n, n, n, n, M, N, N, N, N, M, M, N, 1)))
    row = np.zeros((2, 2 * N + 1 + M))[0]  # a row of the noise, the excitation, the log
    k = kernel
    step = (C, Z, 0.0, vec[k.Q_M], vec[k.TH_M], vec[k.TAU_EXT_M], 0.0, vec[k.F])
    stages = tuple(vec[i] for i in (k.K1, k.K2, k.K3, k.K4, k.XT, k.F, k.TAU_EXT))
    tail = (B.Mq, B.Jw, vec[k.RHS], vec[k.DDQ], B.W, True)
    return {
        "controller_step": (kernel.controller_step, (*step, row, vec[k.TAU_M], row)),
        "sample_plant": (kernel.sample_plant, (P, B, 0.0, row, vec)),
        "rk4_step": (
            rk4_step,
            (P, B.x, vec[k.TAU_M], 0.0, 0.0, B.dt, *stages, *tail),
        ),
    }


def compile_for(names: list[str]) -> None:
    """Compile the loop's kernels ``names`` (of :func:`_loop_calls`) into the cache.

    Parameters
    ----------
    names : list of str
        Any of ``"controller_step"``, ``"sample_plant"``, ``"rk4_step"``.
    """
    import numba

    calls = _loop_calls()
    for name in names:
        dispatcher, args = calls[name]
        dispatcher.compile(tuple(numba.typeof(a) for a in args))


def warm_loop_cache(say: bool = True) -> bool:
    """Compile a cold closed loop on two cores: the controller step in a second process.

    The controller step is half of the loop's compile time; a child process compiles it
    into the shared cache while this one compiles the plant's kernels and the controller's
    set-up, then waits for it. Compiling the loop afterwards loads both from the cache
    (what numba would compile one after the other). Does nothing when the loop is cached
    or kernels are not compiled; a failed child costs only its time (the loop then
    compiles the step itself).

    Parameters
    ----------
    say : bool
        Say on stderr what is compiled where, and how long it took.

    Returns
    -------
    bool
        Whether the child process was started.
    """
    import os
    import subprocess
    import time

    if not cold_kernels("simulate"):
        return False
    from tendonarm.control.stack import controller_step

    index = getattr(getattr(controller_step._cache, "_cache_file", None), "_index_path", None)
    child = None
    started = time.perf_counter()
    if index is None or not Path(index).is_file():
        if say:
            print(
                "tendonarm: compiling the controller step in a second process, "
                "the plant and the set-up in this one",
                file=sys.stderr,
                flush=True,
            )
        child = subprocess.Popen(
            [sys.executable, "-m", "tendonarm.sim.startup", "controller_step"],
            env={**os.environ, "TENDONARM_COMPILE_NOTICE": "0"},
            stdout=subprocess.DEVNULL,
        )
    try:
        from tendonarm.presets import make
        from tendonarm.sim.simulator import prepare_run

        # controller_init and the arm's kernels; the step is the child's
        prepare_run(make("arm2x6"), bind_step=False)
        compile_for(["sample_plant", "rk4_step"])
    finally:
        if child is not None:
            child.wait()
    if say:
        took = time.perf_counter() - started
        print(f"tendonarm: compiled the loop's parts in {took:.1f} s", file=sys.stderr, flush=True)
    return child is not None


if __name__ == "__main__":
    compile_for(sys.argv[1:])
