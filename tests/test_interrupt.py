"""A Ctrl-C that lands where Python cannot raise it (a weakref callback) still interrupts."""

from __future__ import annotations

import gc
import sys
import weakref

import pytest

import tendonarm
from tendonarm import _interrupt
from tendonarm.sim import simulate


class _Dropped:
    pass


def _drop_an_interrupt(monkeypatch):
    """Raise KeyboardInterrupt inside a weakref callback, as SIGINT can during a collection."""
    monkeypatch.setattr(sys, "unraisablehook", _interrupt.unraisable_hook)

    def callback(_ref):
        raise KeyboardInterrupt

    obj = _Dropped()
    ref = weakref.ref(obj, callback)
    del obj
    gc.collect()
    return ref


def test_a_dropped_interrupt_is_raised_at_the_next_check(monkeypatch):
    _drop_an_interrupt(monkeypatch)  # Python swallows it here: nothing propagates
    with pytest.raises(KeyboardInterrupt):
        _interrupt.raise_if_interrupted()
    _interrupt.raise_if_interrupted()  # once only


def test_simulate_stops_at_the_chunk_after_a_dropped_interrupt(monkeypatch):
    _drop_an_interrupt(monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        simulate(tendonarm.make("arm1x2"), duration=0.5, chunk_seconds=0.1)


def test_other_unraisable_errors_go_to_the_default_hook(monkeypatch):
    seen = []
    monkeypatch.setattr(sys, "__unraisablehook__", seen.append)
    monkeypatch.setattr(sys, "unraisablehook", _interrupt.unraisable_hook)

    def callback(_ref):
        raise ValueError("not an interrupt")

    obj = _Dropped()
    ref = weakref.ref(obj, callback)  # noqa: F841
    del obj
    gc.collect()
    assert len(seen) == 1 and seen[0].exc_type is ValueError
    _interrupt.raise_if_interrupted()  # nothing kept
