"""Pieces every experiment shares: tables, the result protocol, progress, figure helpers."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure

__all__ = [
    "ArmMotion",
    "ExperimentResult",
    "Progress",
    "Table",
    "as_float",
    "new_figure",
    "report_progress",
    "seed_int",
    "spread",
]

#: ``progress(fraction)`` with the completed fraction of an experiment in [0, 1].
Progress = Callable[[float], None]


def report_progress(progress: Progress | None, fraction: float) -> None:
    """Call ``progress`` (if any) with ``fraction`` clipped to [0, 1]."""
    if progress is not None:
        progress(min(1.0, max(0.0, float(fraction))))


def seed_int(rng: Any) -> int:
    """An integer seed from ``rng``: an int as is, a Generator draws one, None gives 0."""
    if rng is None:
        return 0
    if isinstance(rng, int | np.integer) and not isinstance(rng, bool):
        if rng < 0:
            raise ValueError(f"seed must be >= 0, got {rng}")
        return int(rng)
    return int(np.random.default_rng(rng).integers(0, 2**31 - 1))


#: Extra noise and excitation seeds of the full (not quick) runs of E1 and E5.
N_REPEATS = 4


def spread(values) -> dict[str, float]:
    """Mean, standard deviation, min and max of a sequence of numbers."""
    a = np.asarray(list(values), dtype=np.float64)
    return {
        "mean": float(a.mean()),
        "std": float(a.std(ddof=1)) if a.size > 1 else 0.0,
        "min": float(a.min()),
        "max": float(a.max()),
    }


def as_float(x: Any) -> float | None:
    """A JSON-ready float (None for NaN or None)."""
    if x is None:
        return None
    v = float(x)
    return None if math.isnan(v) else v


@dataclass(frozen=True)
class Table:
    """A small table of a report: ours beside the thesis's where the thesis gives a number.

    Attributes
    ----------
    name : str
        File-system friendly identifier, e.g. ``"table_5_2"``.
    title : str
        Caption, naming the thesis's table it matches.
    columns : tuple of str
        Column headers.
    rows : tuple of tuple
        Cells: str, int, float or None (printed as an em dash).
    note : str
        One or two sentences under the table (units, choices, errata).
    """

    name: str
    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple[Any, ...], ...]
    note: str = ""

    def __post_init__(self) -> None:
        for row in self.rows:
            if len(row) != len(self.columns):
                raise ValueError(
                    f"table {self.name}: row {row!r} does not have {len(self.columns)} cells"
                )

    def to_dict(self) -> dict[str, Any]:
        """The table as JSON-ready content.

        Returns
        -------
        dict
            ``title``, ``columns``, ``rows`` (floats, NaN as None) and ``note``.
        """

        def cell(v: Any) -> Any:
            if isinstance(v, float | np.floating):
                return as_float(v)
            if isinstance(v, np.integer):
                return int(v)
            return v

        return {
            "title": self.title,
            "columns": list(self.columns),
            "rows": [[cell(v) for v in row] for row in self.rows],
            "note": self.note,
        }

    def to_text(self) -> str:
        """The table as plain text, for terminals and logs.

        Returns
        -------
        str
            Title, aligned columns under a rule, then the note.
        """
        cells = [list(self.columns)] + [[format_cell(v) for v in row] for row in self.rows]
        widths = [max(len(r[i]) for r in cells) for i in range(len(self.columns))]
        lines = [self.title]
        for k, r in enumerate(cells):
            lines.append("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
            if k == 0:
                lines.append("  ".join("-" * w for w in widths))
        if self.note:
            lines.append(self.note)
        return "\n".join(lines)


def format_cell(v: Any) -> str:
    """Format one table cell: floats with 4-5 significant digits, None as an em dash."""
    if v is None:
        return "—"
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, float | np.floating):
        x = float(v)
        if math.isnan(x):
            return "—"
        if x == 0:
            return "0"
        if abs(x) >= 1e4 or abs(x) < 1e-3:
            return f"{x:.4g}"
        return f"{x:.5g}"
    return str(v)


@dataclass(frozen=True, eq=False)
class ArmMotion:
    """A planar arm's motion for the report's animation (time-major, one row per frame).

    Attributes
    ----------
    title : str
        What the animation shows.
    t : ndarray, shape (n_frames,)
        Time [s].
    q : ndarray, shape (n_frames, N)
        Joint angles [rad].
    length : tuple of float
        Link lengths [m].
    Jj : tuple of tuple of float, shape (M, N)
        Tendon Jacobian [m]: which joints each tendon spans, on which side.
    tension : ndarray, shape (n_frames, M)
        Tendon tensions [N].
    f_max : float
        The tension drawn at full colour and width [N].
    force : ndarray, shape (n_frames,)
        Contact force [N] along ``-normal`` (arrow at the end point; zeros: none).
    surface : tuple of float or None
        A task-space surface: a point of it and its outward normal (x, y, nx, ny) [m].
    surface_shift : ndarray, shape (n_frames,) or None
        The movable object's displacement along ``-normal`` [m].
    contact_angle : tuple of float or None
        A joint-level contact: (joint index, contact angle [rad]).
    force_name, force_unit : str
        How the player labels ``force``.
    """

    title: str
    t: np.ndarray
    q: np.ndarray
    length: tuple[float, ...]
    Jj: tuple[tuple[float, ...], ...]
    tension: np.ndarray
    f_max: float
    force: np.ndarray
    surface: tuple[float, ...] | None = None
    surface_shift: np.ndarray | None = None
    contact_angle: tuple[float, float] | None = None
    force_name: str = "F"
    force_unit: str = "N"


class ExperimentResult:
    """Protocol of every experiment's frozen result dataclass.

    Subclasses define the class attributes ``id``, ``title``, ``thesis_ref`` and
    implement :meth:`to_dict`, :meth:`figures`, :meth:`tables`,
    :meth:`summary` and :meth:`checks`.
    """

    id: str = ""
    title: str = ""
    thesis_ref: str = ""

    def to_dict(self) -> dict[str, Any]:  # pragma: no cover - abstract
        """The experiment's numbers, as results.json holds them.

        Returns
        -------
        dict
            JSON-ready: floats (NaN as None), ints, str, lists and dicts.
        """
        raise NotImplementedError

    def figures(self) -> dict[str, Figure]:  # pragma: no cover - abstract
        """The experiment's figures.

        Returns
        -------
        dict of str to matplotlib.figure.Figure
            Name (a file stem) -> figure; made with :func:`new_figure`, never pyplot.
        """
        raise NotImplementedError

    def tables(self) -> dict[str, Table]:  # pragma: no cover - abstract
        """The experiment's tables, ours beside the thesis's.

        Returns
        -------
        dict of str to Table
            Name -> :class:`Table`.
        """
        raise NotImplementedError

    def summary(self) -> str:  # pragma: no cover - abstract
        """What the experiment shows, in a few sentences with its numbers.

        Returns
        -------
        str
            Plain text; says so where the data do not support a conclusion.
        """
        raise NotImplementedError

    def checks(self) -> dict[str, bool]:
        """The experiment's acceptance checks.

        Returns
        -------
        dict of str to bool
            Description -> passed.
        """
        return {}

    def animations(self) -> dict[str, ArmMotion]:
        """The arm's motion, animated in the report (:mod:`tendonarm.report.animation`).

        Returns
        -------
        dict of str to ArmMotion
            Name -> motion; none by default.
        """
        return {}


def new_figure(nrows: int = 1, ncols: int = 1, *, figsize=(7.5, 4.2), **kw):
    """A Figure (never pyplot) with constrained layout and its axes."""
    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, **kw)
    return fig, axes
