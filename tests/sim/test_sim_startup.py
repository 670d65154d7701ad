"""tendonarm.sim.startup: the cold-loop warm-up compiles what the loop then loads."""

from __future__ import annotations

import pytest

from tendonarm import make
from tendonarm._jit import is_compiled
from tendonarm.sim import simulate
from tendonarm.sim.startup import _loop_calls, warm_loop_cache

pytestmark = pytest.mark.skipif(not is_compiled(), reason="needs compiled kernels")


def _cached_signatures(dispatcher) -> set:
    """The signatures of ``dispatcher``'s cache entries for this machine's code."""
    index = dispatcher._cache._cache_file._load_index()
    magic = dispatcher.targetctx.codegen().magic_tuple()
    return {key[0] for key in index if key[1] == magic}


def test_warm_up_signatures_are_the_loops():
    """The child's and this process's compilations are cache entries the loop loads.

    ``simulate`` compiles (or loads) ``run_loop``, whose compilation saved one cache
    entry per called kernel for the argument types it passes; the warm-up's types must
    be those, else the loop would compile the kernel again (a second entry).
    """
    import numba

    simulate(make("arm1x2"), duration=0.002)
    for name, (dispatcher, args) in _loop_calls().items():
        sig = tuple(numba.typeof(a) for a in args)
        assert _cached_signatures(dispatcher) == {sig}, name


def test_warm_up_does_nothing_on_a_cached_loop():
    simulate(make("arm1x2"), duration=0.002)
    assert warm_loop_cache(say=False) is False
