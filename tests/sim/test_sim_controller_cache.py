"""Controller arrays shared between runs that differ only in what the controller does not see."""

from __future__ import annotations

import numpy as np
import pytest

import tendonarm
from tendonarm.control.stack import controller_arrays
from tendonarm.sim import controller_cache, simulator
from tendonarm.sim.controller_cache import ControllerCache


def _equal(a, b) -> bool:
    return all(
        np.array_equal(u, v) if isinstance(u, np.ndarray) else u == v
        for u, v in zip(a, b, strict=True)
    )


@pytest.fixture(scope="module")
def base():
    return tendonarm.make("arm2x6")


def test_runs_over_seeds_and_environments_share_one_checked_controller(base):
    cache = ControllerCache()
    runs = [
        base,
        base.replace(seed=7, duration=0.5),
        base.with_changes(**{"environment.Ke": 3.0 * base.environment.Ke}),
    ]
    got = [cache.get(p) for p in runs]
    assert cache.built == 2  # built for the first, checked against the second, then shared
    assert got[0] is got[1] is got[2]
    for p, C in zip(runs, got, strict=True):
        assert _equal(C, controller_arrays(p))


def test_a_different_controller_is_built_and_the_oldest_leaves_first(base):
    cache = ControllerCache(max_entries=1)
    slow = base.with_changes(**{"controller.qrefcut": 8.0})
    a, b = cache.get(base), cache.get(slow)
    assert cache.built == 2 and not _equal(a, b)
    assert _equal(b, controller_arrays(slow))
    cache.get(base)  # evicted by slow: built again
    assert cache.built == 3


def test_a_controller_that_depends_on_the_true_environment_is_never_shared(base, monkeypatch):
    # nothing in tendonarm's controller reads the true Ke; a stand-in that does shows that
    # the check, not an assumption, decides what is shared
    def arrays_that_read_ke(p):
        C = controller_arrays(p)
        return C._replace(fb=C.fb + p.environment.Ke)

    monkeypatch.setattr(controller_cache, "controller_arrays", arrays_that_read_ke)
    cache = ControllerCache()
    stiff = base.with_changes(**{"environment.Ke": 2.0 * base.environment.Ke})
    assert _equal(cache.get(base), arrays_that_read_ke(base))
    assert _equal(cache.get(stiff), arrays_that_read_ke(stiff))
    assert _equal(cache.get(base), arrays_that_read_ke(base))  # the run it was built for
    assert cache.built == 2
    assert _equal(cache.get(stiff), arrays_that_read_ke(stiff))  # built for every other run
    assert cache.built == 3


def test_simulate_from_the_shared_cache_equals_a_run_that_built_its_own(base, monkeypatch):
    p = base.replace(seed=11, duration=0.05)
    tendonarm.simulate(p.replace(seed=12))  # the controller is now in the shared cache, checked
    tendonarm.simulate(p.replace(seed=13))
    shared = tendonarm.simulate(p)
    monkeypatch.setattr(simulator, "shared_controllers", ControllerCache())
    own = tendonarm.simulate(p)
    np.testing.assert_array_equal(shared.data, own.data)
