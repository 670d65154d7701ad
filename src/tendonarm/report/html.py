"""The reproduction report: one self-contained HTML page, its PNG figures and results.json.

:func:`write_report` renders experiment results into a folder::

    DIR/report.html     tables (ours beside the thesis's), a few sentences per
                        experiment, acceptance checks, every figure embedded
                        as a base64 PNG, the arm's animations as inline SVG
                        (:mod:`tendonarm.report.animation`; the page needs
                        nothing beside it)
    DIR/figures/*.png   the same figures as files
    DIR/results.json    the numbers, keyed by experiment id

Every file goes through :mod:`tendonarm.io.atomic`; the caller makes the
folder itself atomic (``atomic_dir``) so an interrupted run never leaves half
a report.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import io
import json
import math
import platform
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tendonarm._version import __version__
from tendonarm.experiments._common import ExperimentResult, Table, format_cell
from tendonarm.io.atomic import atomic_file, write_text_atomic
from tendonarm.report.animation import animation_html
from tendonarm.report.render import render_figures

__all__ = ["default_meta", "figure_png", "render_html", "results_json", "write_report"]

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 0 auto;
       max-width: 1180px; padding: 1.2em 2em 4em; color: #1d1d1f; line-height: 1.45; }
h1 { margin-bottom: 0.2em; } h2 { margin-top: 2.2em; border-bottom: 1px solid #ccc; }
.meta, .thesis-ref { color: #555; font-size: 0.92em; }
table { border-collapse: collapse; margin: 0.8em 0 0.3em; font-size: 0.88em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f2f2f4; } td:first-child, th:first-child { text-align: left; }
caption { caption-side: top; text-align: left; font-weight: 600; padding-bottom: 0.3em; }
.note { font-size: 0.85em; color: #555; max-width: 60em; margin-top: 0; }
figure { margin: 1.2em 0; } figure img { max-width: 100%; border: 1px solid #e3e3e3; }
figcaption { font-size: 0.85em; color: #555; }
ul.checks { list-style: none; padding-left: 0.3em; }
.pass { color: #1a7f37; } .fail { color: #b3261e; font-weight: 600; }
nav a { margin-right: 1em; }
"""


def figure_png(fig, dpi: int = 100) -> bytes:
    """The Figure as PNG bytes.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (not shown, not closed).
    dpi : int
        Resolution [dots per inch].

    Returns
    -------
    bytes
        The PNG file's content.

    See Also
    --------
    tendonarm.report.render_html : Embeds them.
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def _jsonable(obj: Any) -> Any:
    """Plain JSON types; NaN and inf become None."""
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    return obj


def results_json(results: Sequence[ExperimentResult], meta: Mapping[str, Any]) -> str:
    """results.json: ``{id: result.to_dict() + checks, ..., "meta": meta}`` as text.

    Parameters
    ----------
    results : sequence of ExperimentResult
        The experiments run.
    meta : mapping
        Run facts (see :func:`default_meta`).

    Returns
    -------
    str
        Indented JSON; NaN and inf written as null.

    See Also
    --------
    tendonarm.report.write_report : Writes it beside the page.
    """
    data: dict[str, Any] = {}
    for r in results:
        d = dict(r.to_dict())
        d["checks"] = r.checks()
        d["thesis_ref"] = r.thesis_ref
        data[r.id] = d
    data["meta"] = dict(meta)
    return json.dumps(_jsonable(data), indent=2, ensure_ascii=False) + "\n"


def _table_html(t: Table) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in t.columns)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(format_cell(v))}</td>" for v in row) + "</tr>"
        for row in t.rows
    )
    note = f'<p class="note">{html.escape(t.note)}</p>' if t.note else ""
    return (
        f'<table id="{html.escape(t.name)}"><caption>{html.escape(t.title)}</caption>'
        f"<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>{note}"
    )


def render_html(
    results: Sequence[ExperimentResult],
    figures: Mapping[str, Mapping[str, bytes]],
    meta: Mapping[str, Any],
) -> str:
    """The report page.

    Parameters
    ----------
    results : sequence of ExperimentResult
        The experiments, one section each.
    figures : mapping id -> (figure name -> PNG bytes)
        Embedded as ``data:`` URIs, so the page is self-contained.
    meta : mapping
        Run facts shown in the header (version, date, wall times, quick mode).

    Returns
    -------
    str
        The HTML page.

    See Also
    --------
    tendonarm.report.write_report : Writes it with the figures and the JSON.
    """
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        "<title>tendonarm: reproduction of the thesis's experiments</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>tendonarm — the thesis's experiments, reproduced in simulation</h1>",
    ]
    walls = meta.get("wall_time_s", {})
    total = sum(walls.values()) if walls else None
    facts = [
        f"tendonarm {html.escape(str(meta.get('version', __version__)))}",
        f"generated {html.escape(str(meta.get('generated', '')))}",
        "quick mode" if meta.get("quick") else "full mode",
        f"seed {html.escape(str(meta.get('rng')))}",
    ]
    if total is not None:
        facts.append(f"experiments took {total:.1f} s")
    parts.append(f'<p class="meta">{" · ".join(facts)}</p>')
    parts.append(
        "<p>Each section below runs one experiment of the thesis on the simulated "
        "tendon arm and sets our numbers beside the thesis's wherever the thesis gives one. "
        "Checks marked ✓ are the acceptance criteria; a ✗ is reported, not hidden.</p>"
    )
    parts.append(
        "<nav>"
        + "".join(f'<a href="#{html.escape(r.id)}">{html.escape(r.id)}</a>' for r in results)
        + "</nav>"
    )
    for r in results:
        parts.append(f'<section id="{html.escape(r.id)}">')
        parts.append(f"<h2>{html.escape(r.id)}: {html.escape(r.title)}</h2>")
        wall = walls.get(r.id)
        extra = f" · ran in {wall:.1f} s" if wall is not None else ""
        parts.append(f'<p class="thesis-ref">Thesis: {html.escape(r.thesis_ref)}{extra}</p>')
        parts.append(f"<p>{html.escape(r.summary())}</p>")
        checks = r.checks()
        if checks:
            items = "".join(
                f'<li class="{"pass" if ok else "fail"}">{"✓" if ok else "✗"} '
                f"{html.escape(name)}</li>"
                for name, ok in checks.items()
            )
            parts.append(f'<ul class="checks">{items}</ul>')
        for t in r.tables().values():
            parts.append(_table_html(t))
        for name, png in figures.get(r.id, {}).items():
            b64 = base64.b64encode(png).decode("ascii")
            parts.append(
                f'<figure><img src="data:image/png;base64,{b64}" alt="{html.escape(name)}">'
                f"<figcaption>figures/{html.escape(name)}.png</figcaption></figure>"
            )
        for name, motion in r.animations().items():
            parts.append(animation_html(name, motion))
        parts.append("</section>")
    parts.append(f'<p class="meta">{html.escape(_environment_line(meta))}</p>')
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def _environment_line(meta: Mapping[str, Any]) -> str:
    v = meta.get("versions", {})
    return " · ".join(f"{k} {val}" for k, val in v.items()) if v else ""


def default_meta(*, quick: bool, rng: Any, wall_time_s: Mapping[str, float]) -> dict[str, Any]:
    """Run facts for results.json and the report header.

    Parameters
    ----------
    quick : bool
        Whether the experiments ran in quick mode.
    rng : int or None
        The seed the experiments were run with.
    wall_time_s : mapping of str to float
        Experiment id -> wall time [s].

    Returns
    -------
    dict
        Version, UTC date, quick, rng, wall times and the versions of Python and the
        numerical libraries.

    See Also
    --------
    tendonarm.report.write_report : Takes it.
    """
    import matplotlib
    import numba
    import scipy

    return {
        "version": __version__,
        "generated": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "quick": bool(quick),
        "rng": rng,
        "wall_time_s": {k: round(float(v), 3) for k, v in wall_time_s.items()},
        "versions": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "numba": numba.__version__,
            "matplotlib": matplotlib.__version__,
        },
    }


def write_report(
    directory: str | Path,
    results: Sequence[ExperimentResult],
    meta: Mapping[str, Any],
    *,
    dpi: int = 100,
    pngs: Mapping[str, Mapping[str, bytes]] | None = None,
) -> Path:
    """Write report.html, ``figures/*.png`` and results.json into ``directory``.

    Parameters
    ----------
    directory : path
        Target folder (created); usually the temporary folder of ``atomic_dir``.
    results : sequence of ExperimentResult
    meta : mapping
        See :func:`default_meta`.
    dpi : int
        Resolution of the PNGs.
    pngs : mapping, optional
        ``{result id: {figure name: PNG bytes}}`` already drawn (by a
        :class:`~tendonarm.report.render.FigureRenderer`); a result not in it is
        drawn here.

    Returns
    -------
    Path
        ``directory / "report.html"``.

    See Also
    --------
    tendonarm.report.render_html : The page alone.
    tendonarm.report.results_json : The JSON alone.
    tendonarm.experiments.select : The experiments to run.
    """
    directory = Path(directory)
    fig_dir = directory / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    drawn: dict[str, dict[str, bytes]] = {}
    for r in results:
        given = None if pngs is None else pngs.get(r.id)
        drawn[r.id] = render_figures(r, dpi) if given is None else dict(given)
        for name, png in drawn[r.id].items():
            with atomic_file(fig_dir / f"{name}.png", "wb") as fh:
                fh.write(png)
    write_text_atomic(directory / "results.json", results_json(results, meta))
    page = directory / "report.html"
    write_text_atomic(page, render_html(results, drawn, meta))
    return page
