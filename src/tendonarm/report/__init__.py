"""tendonarm.report: the HTML reproduction report, its figures and results.json."""

from tendonarm.report.html import (
    default_meta,
    figure_png,
    render_html,
    results_json,
    write_report,
)
from tendonarm.report.render import FigureRenderer, render_figures

__all__ = [
    "FigureRenderer",
    "default_meta",
    "figure_png",
    "render_figures",
    "render_html",
    "results_json",
    "write_report",
]
