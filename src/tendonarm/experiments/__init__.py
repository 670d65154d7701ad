"""tendonarm.experiments: the thesis's experiments, each a function returning a result.

====  =================================================  ===========================
id    what                                               thesis
====  =================================================  ===========================
T1    forgetting factor beta = exp(-T/Tf)                Table 5.1
E1    off-line identification (OE, LS, RLS)              5.3-5.4, Fig. 5.4, Table 5.2
E2    2x6 arm, old vs identified compensation            5.5, Table 5.3, Fig. 5.6-5.7
E3    q^d -> q with and without feedback of tau_env      5.6, Table 5.4, Fig. 5.8-5.10
E4    Bartlett test: C rand() vs Lagged Fibonacci        6.2.3-6.2.4, Fig. 6.8
E5    on-line RLS: none vs conventional vs proposed      6.2.5, Fig. 6.9-6.14
E6    2x6 arm pressing an object with a force            Appendix B, 3.5
====  =================================================  ===========================

Every ``run_*(quick=False, rng=None, progress=None)`` returns a frozen result
with ``to_dict()``, ``figures()``, ``tables()``, ``summary()`` and ``checks()``.

>>> from tendonarm.experiments import run_t1
>>> run_t1().to_dict()["beta"]["10"]  # doctest: +ELLIPSIS
0.99990...
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from tendonarm.experiments._common import ExperimentResult, Progress, Table
from tendonarm.experiments.e1 import E1Result, run_e1
from tendonarm.experiments.e2 import E2Result, run_e2
from tendonarm.experiments.e3 import E3Result, run_e3
from tendonarm.experiments.e4 import E4Result, run_e4
from tendonarm.experiments.e5 import E5Result, run_e5
from tendonarm.experiments.e6 import E6Result, run_e6
from tendonarm.experiments.t1 import T1Result, run_t1

__all__ = [
    "EXPERIMENTS",
    "E1Result",
    "E2Result",
    "E3Result",
    "E4Result",
    "E5Result",
    "E6Result",
    "ExperimentResult",
    "ExperimentSpec",
    "Progress",
    "T1Result",
    "Table",
    "experiment_table",
    "run_e1",
    "run_e2",
    "run_e3",
    "run_e4",
    "run_e5",
    "run_e6",
    "run_t1",
    "select",
]


@dataclass(frozen=True)
class ExperimentSpec:
    """A registered experiment: id, title, its place in the thesis, its runner.

    Attributes
    ----------
    id : str
        ``T1``, ``E1`` ... ``E5``.
    title : str
        One line, as the report's section heading.
    thesis_ref : str
        Sections, figures and tables of the thesis that the experiment reproduces.
    run : callable
        ``run(quick=False, rng=None, progress=None)`` -> :class:`ExperimentResult`.
    """

    id: str
    title: str
    thesis_ref: str
    run: Callable[..., ExperimentResult]


EXPERIMENTS: dict[str, ExperimentSpec] = {
    spec.id: spec
    for spec in (
        ExperimentSpec("T1", T1Result.title, T1Result.thesis_ref, run_t1),
        ExperimentSpec("E1", E1Result.title, E1Result.thesis_ref, run_e1),
        ExperimentSpec("E2", E2Result.title, E2Result.thesis_ref, run_e2),
        ExperimentSpec("E3", E3Result.title, E3Result.thesis_ref, run_e3),
        ExperimentSpec("E4", E4Result.title, E4Result.thesis_ref, run_e4),
        ExperimentSpec("E5", E5Result.title, E5Result.thesis_ref, run_e5),
        ExperimentSpec("E6", E6Result.title, E6Result.thesis_ref, run_e6),
    )
}


def experiment_table() -> str:
    """The Markdown table of :data:`EXPERIMENTS` that docs/design.md holds (id, thesis, title).

    Returns
    -------
    str
        Header, separator and one row per experiment, newline-terminated.
    """
    rows = ["| id | thesis | what it shows |", "| --- | --- | --- |"]
    rows += [f"| {s.id} | {s.thesis_ref} | {s.title} |" for s in EXPERIMENTS.values()]
    return "\n".join(rows) + "\n"


def select(only: str | None) -> list[ExperimentSpec]:
    """The experiments named in ``only`` ("E1,E5", case-insensitive), all when None or empty.

    Parameters
    ----------
    only : str or None
        Comma-separated experiment ids.

    Returns
    -------
    list of ExperimentSpec
        In the order of :data:`EXPERIMENTS`.

    Raises
    ------
    TendonarmError
        For an unknown id (the message lists the known ones).

    See Also
    --------
    tendonarm.experiments.EXPERIMENTS : The registry.
    tendonarm.report.write_report : The report of their results.
    """
    from tendonarm.errors import TendonarmError

    if not only or not only.strip():
        return list(EXPERIMENTS.values())
    wanted = [w.strip().upper() for w in only.split(",") if w.strip()]
    unknown = [w for w in wanted if w not in EXPERIMENTS]
    if unknown:
        raise TendonarmError(
            f"unknown experiment {', '.join(unknown)}; choose from {', '.join(EXPERIMENTS)}"
        )
    return [spec for key, spec in EXPERIMENTS.items() if key in wanted]
