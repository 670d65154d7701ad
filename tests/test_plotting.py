"""The simulation figures: all written, labelled with units, nothing cut off or overlapping."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import tendonarm
from tendonarm import plotting
from tendonarm.sim import simulate

NAMES = {
    "overview.png",
    "joint_tracking.png",
    "tensions.png",
    "spring_stiffness.png",
    "joint_stiffness.png",
    "environment.png",
    "spring_hysteresis.png",
}


@pytest.fixture(scope="module", params=["arm1x2", "arm2x6"])
def res(request):
    return simulate(tendonarm.make(request.param), duration=0.3)


def _figures(res):
    return {
        "overview": plotting.plot_simulation(res),
        "tracking": plotting.plot_tracking(res),
        "tensions": plotting.plot_tensions(res),
        "springs": plotting.plot_stiffness(res),
        "joints": plotting.plot_stiffness(res, springs=False),
        "environment": plotting.plot_environment(res),
        "hysteresis": plotting.plot_hysteresis_loop(res.params),
    }


def test_every_figure_is_written_as_png(res, tmp_path):
    paths = plotting.save_simulation_figures(res, tmp_path)
    assert {p.name for p in paths} == NAMES
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_axes_have_unit_labels_and_legends(res):
    for name, fig in _figures(res).items():
        assert isinstance(fig, Figure)
        assert fig.get_layout_engine() is None  # placed by fixed margins, see plotting
        axes = [a for a in fig.axes if a.has_data()]
        assert axes, name
        for a in axes:
            assert "[" in a.get_ylabel() and "]" in a.get_ylabel(), (name, a.get_ylabel())
        assert any(a.get_legend() is not None for a in axes), name
        bottom = [a for a in axes if a.get_xlabel()]
        assert bottom and all("[" in a.get_xlabel() for a in bottom), name


def test_simulation_figures_need_no_mathtext(res):
    # `tendonarm simulate` writes these at every run: mathtext's set-up would cost its start-up
    from matplotlib.text import Text

    for name, fig in _figures(res).items():
        for t in fig.findobj(Text):
            assert "$" not in t.get_text(), (name, t.get_text())


def test_labels_stay_inside_the_figure_and_clear_of_the_next_column(res):
    for name, fig in _figures(res).items():
        renderer = FigureCanvasAgg(fig).get_renderer()
        fig.draw(renderer)
        page = fig.bbox
        for a in fig.axes:
            box = a.get_tightbbox(renderer)  # axes with tick labels, axis labels, title
            assert box.x0 >= page.x0 - 0.5 and box.x1 <= page.x1 + 0.5, (name, box, page)
            assert box.y0 >= page.y0 - 0.5 and box.y1 <= page.y1 + 0.5, (name, box, page)
            # the y label and tick labels of a right-hand column clear the axes to their left
            label = a.yaxis.get_tightbbox(renderer)
            for other in fig.axes:
                frame = other.get_window_extent(renderer)
                if other is not a and frame.x1 < a.get_window_extent(renderer).x0:
                    overlap_y = min(frame.y1, label.y1) > max(frame.y0, label.y0)
                    assert not overlap_y or label.x0 >= frame.x1, (name, label, frame)
        title = fig._suptitle or fig.axes[0].title
        assert title.get_window_extent(renderer).y1 <= page.y1 + 0.5, name


def test_margins_follow_the_widest_tick_label():
    narrow, _ = plotting._new_axes(None)
    narrow.axes[0].plot([0.0, 1.0], [0.0, 1.0])
    wide, _ = plotting._new_axes(None)
    wide.axes[0].plot([0.0, 1.0], [-150000.0, 0.0])
    for fig in (narrow, wide):
        plotting._place_axes(fig, 1, 1)
    assert plotting._ytick_label_width(wide) > plotting._ytick_label_width(narrow) + 0.2
    assert wide.subplotpars.left > narrow.subplotpars.left
    renderer = FigureCanvasAgg(wide).get_renderer()
    assert wide.axes[0].get_tightbbox(renderer).x0 >= 0.0


def test_a_given_axes_is_drawn_on_and_not_moved(res):
    fig = Figure()
    ax = fig.add_subplot()
    before = ax.get_position().bounds
    assert plotting.plot_environment(res, ax=ax) is fig
    np.testing.assert_allclose(ax.get_position().bounds, before)
