"""Start-up honesty: say so when the kernels are about to be compiled.

The first run of a version compiles the closed loop (about 45 s) into the
on-disk cache (:func:`tendonarm._jit.cache_dir`, one folder per version of the
kernel sources); later runs load it in a fraction of a second. Whether the
cache is cold is read from the cache itself: numba writes one index file
(``*.nbi``) per cached kernel, so a missing index of an entry kernel means it
will be compiled.
"""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["announce_compilation", "cold_kernels"]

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
