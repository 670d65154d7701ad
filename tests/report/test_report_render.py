"""Figures drawn in a worker process: the same bytes, and every failure drawn here instead."""

from __future__ import annotations

import os
import signal

import pytest

from tendonarm.experiments import run_e4, run_t1
from tendonarm.report import FigureRenderer, render_figures


@pytest.fixture(scope="module")
def results():
    return [run_t1(), run_e4()]


def test_the_worker_draws_the_bytes_this_process_draws(results):
    with FigureRenderer(dpi=60, parallel=True) as renderer:
        assert renderer.pid is not None
        for r in results:
            renderer.submit(r)
        pngs = renderer.pngs(results)
    assert renderer.fallbacks == []
    for r in results:
        here = render_figures(r, dpi=60)
        assert set(pngs[r.id]) == set(here) and len(here) >= 1
        assert all(pngs[r.id][name] == here[name] for name in here)  # byte for byte


class _Unpicklable:
    """A result the worker cannot receive (a lambda inside)."""

    def __init__(self, inner):
        self.id, self.inner, self.why = inner.id, inner, lambda: None

    def figures(self):
        return self.inner.figures()


def test_a_result_that_cannot_be_sent_is_drawn_here(results):
    odd = _Unpicklable(results[0])
    with FigureRenderer(dpi=60, parallel=True) as renderer:
        renderer.submit(odd)
        pngs = renderer.pngs([odd])
    assert pngs[odd.id] == render_figures(results[0], dpi=60)
    assert len(renderer.fallbacks) == 1 and renderer.fallbacks[0].startswith("T1: ")


def test_a_worker_that_dies_leaves_its_figures_to_this_process(results):
    with FigureRenderer(dpi=60, parallel=True) as renderer:
        os.kill(renderer.pid, signal.SIGKILL)
        for r in results:
            renderer.submit(r)
        pngs = renderer.pngs(results)
    assert renderer.fallbacks == []  # the caller drew what the dead worker never claimed
    assert all(pngs[r.id] == render_figures(r, dpi=60) for r in results)


def test_without_a_worker_the_figures_are_drawn_at_submit(results):
    with FigureRenderer(dpi=60, parallel=False) as renderer:
        assert renderer.pid is None
        renderer.submit(results[0])
        assert renderer.pngs(results[:1])[results[0].id] == render_figures(results[0], dpi=60)
