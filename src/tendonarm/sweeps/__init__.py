"""Parameter sweeps on dask.distributed: ``tendonarm sweep`` and :func:`sweep`.

dask.distributed and pandas come with the ``sweep`` extra (``pip install
"tendonarm[sweep]"``); without them this package imports, and :func:`sweep`
raises :class:`SweepDependencyError` saying so.

>>> import tendonarm
>>> df = tendonarm.sweep("arm1x2", {"environment.Ke": [2.0, 4.0]}, seeds=2,
...                      duration=1.0, workers=2)  # doctest: +SKIP
>>> len(df)  # doctest: +SKIP
4
"""

from tendonarm.sweeps.plan import (
    METRICS,
    Run,
    code_version,
    parse_grid,
    plan_runs,
    row_of_result,
    run_id,
)
from tendonarm.sweeps.run import (
    SweepDependencyError,
    SweepIncomplete,
    missing_dependency,
    run_block,
    sweep,
)

__all__ = [
    "METRICS",
    "Run",
    "SweepDependencyError",
    "SweepIncomplete",
    "code_version",
    "missing_dependency",
    "parse_grid",
    "plan_runs",
    "row_of_result",
    "run_block",
    "run_id",
    "sweep",
]
