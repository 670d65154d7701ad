"""Parameter sweeps on dask.distributed: ``tendonarm sweep`` and :func:`sweep`.

>>> import tendonarm
>>> df = tendonarm.sweep("arm1x2", {"environment.Ke": [2.0, 4.0]}, seeds=2,
...                      duration=1.0, workers=2)  # doctest: +SKIP
>>> len(df)  # doctest: +SKIP
4
"""

from tendonarm.sweeps.plan import METRICS, Run, parse_grid, plan_runs, row_of_result, run_id
from tendonarm.sweeps.run import SweepIncomplete, run_block, sweep

__all__ = [
    "METRICS",
    "Run",
    "SweepIncomplete",
    "parse_grid",
    "plan_runs",
    "row_of_result",
    "run_block",
    "run_id",
    "sweep",
]
