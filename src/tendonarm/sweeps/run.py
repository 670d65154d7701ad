"""Run a sweep on dask.distributed, a block of scenarios per task, resumable.

The client plans every run (:mod:`tendonarm.sweeps.plan`), leaves out those
whose key is already in the output folder, cuts the rest into blocks and
submits one task per block. A task runs its block through the compiled batch
driver (:func:`~tendonarm.sim.batch.simulate_batch`, one thread) and returns
its rows; the client writes each finished block at once as
``DIR/.parts/<block>.parquet`` (atomically), so a sweep killed at any moment
keeps every row it had received. At the end the parts are merged into
``DIR/results.parquet`` (atomically) and removed.

A worker that dies takes only its running block with it: dask hands the block
to another worker; if it cannot (every worker gone), the missing runs are
named and the same command completes them.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from tendonarm.errors import ParameterError, TendonarmError
from tendonarm.io.atomic import atomic_file, write_text_atomic
from tendonarm.model.params import SystemParams
from tendonarm.sweeps.plan import (
    METRICS,
    Run,
    code_version,
    parse_grid,
    plan_runs,
    row_of_batch,
)

__all__ = ["SweepDependencyError", "SweepIncomplete", "missing_dependency", "run_block", "sweep"]

RESULTS = "results.parquet"
PARTS = ".parts"
#: what a sweep needs beyond the core package (the ``sweep`` extra)
_NEEDS = (("distributed", "dask.distributed"), ("pandas", "pandas"))


class SweepIncomplete(TendonarmError):
    """Some runs of a sweep did not come back (their workers died); rerun to complete them."""


class SweepDependencyError(TendonarmError, ImportError):
    """A sweep needs the ``sweep`` extra (dask.distributed, pandas), which is not installed."""


def missing_dependency() -> str | None:
    """The one-line reason a sweep cannot run here, or None when it can.

    Returns
    -------
    str or None
        ``"tendonarm sweep needs dask.distributed, which is not installed: pip
        install \"tendonarm[sweep]\""`` (or pandas), None with both importable.
    """
    import importlib.util

    for module, name in _NEEDS:
        if importlib.util.find_spec(module) is None:
            return (
                f"tendonarm sweep needs {name}, which is not installed: "
                'pip install "tendonarm[sweep]"'
            )
    return None


def run_block(base: SystemParams, runs: list[Run], duration: float | None) -> list[dict]:
    """Run a block of a sweep in this process (a dask task); return its result rows."""
    from tendonarm.sim.batch import simulate_batch

    params = [r.params(base, duration) for r in runs]
    res = simulate_batch(params, n_jobs=1, on_error="mark")
    return [row_of_batch(r, res, i) for i, r in enumerate(runs)]


def _load_scenario(scenario) -> SystemParams:
    if isinstance(scenario, SystemParams):
        return scenario
    from tendonarm.config import load_system

    return load_system(str(scenario))


def _read_rows(path: Path) -> list[dict]:
    import pyarrow.parquet as pq

    try:
        return pq.read_table(path).to_pylist()
    except (OSError, ValueError) as exc:
        raise ParameterError(
            f"{path} is not a readable sweep result ({exc}); remove it or choose another --out"
        ) from None


def _write_rows(path: Path, rows: list[dict], meta: dict | None = None) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pylist(rows)
    if meta:
        table = table.replace_schema_metadata({b"tendonarm": json.dumps(meta).encode()})
    with atomic_file(path, "wb") as fh:
        pq.write_table(table, fh, compression="zstd")


def _done_rows(out: Path) -> dict[str, dict]:
    """Rows already in ``out`` (results.parquet and the parts of an interrupted sweep)."""
    done: dict[str, dict] = {}
    if (out / RESULTS).is_file():
        for row in _read_rows(out / RESULTS):
            done[row["run_id"]] = row
    parts = out / PARTS
    if parts.is_dir():
        for f in sorted(parts.glob("*.parquet")):
            for row in _read_rows(f):
                done[row["run_id"]] = row
    return done


def _merge(out: Path, plan: list[Run], done: dict[str, dict], meta: dict) -> list[dict]:
    """Write results.parquet: the plan's rows in plan order, then rows of earlier plans."""
    planned = {r.run_id for r in plan}
    rows = [done[r.run_id] for r in plan if r.run_id in done]
    rows += [row for k, row in done.items() if k not in planned]
    if rows:
        _write_rows(out / RESULTS, _uniform(rows), meta)
    parts = out / PARTS
    if parts.is_dir():
        for f in parts.iterdir():  # the saved blocks, and temporary files of a killed sweep
            if f.is_file():
                f.unlink()
        with contextlib.suppress(OSError):
            parts.rmdir()
    return [done[r.run_id] for r in plan if r.run_id in done]


def _uniform(rows: list[dict]) -> list[dict]:
    """Every row with every column (rows of earlier grids may lack this grid's keys)."""
    keys: list[str] = []
    for row in rows:
        keys += [k for k in row if k not in keys]
    return [{k: row.get(k) for k in keys} for row in rows]


def _client(workers: int | None, scheduler: str | None):
    """``(client, cluster)``: of a new LocalCluster of ``workers`` processes, or at ``scheduler``.

    ``cluster`` is None for a client of a running scheduler and False when the
    client is this process's own default client of that scheduler (reused, since
    two synchronous clients of one process can trip over each other's event loop).
    """
    import logging

    from distributed import Client, LocalCluster

    if scheduler is not None:
        if workers is not None:
            raise ParameterError("give --workers (a local cluster) or --scheduler, not both")
        try:  # this process's own client of that scheduler, if it has one (not closed after)
            from distributed import default_client

            mine = default_client()
            if mine.scheduler.address == scheduler and mine.status == "running":
                return mine, False
        except ValueError:
            pass
        try:
            return Client(scheduler, timeout="10s", set_as_default=False), None
        except (OSError, TimeoutError) as exc:
            raise ParameterError(
                f"cannot reach the dask scheduler at {scheduler} ({exc}); start one with "
                "`dask scheduler` and check the address"
            ) from None
    if workers is None:
        from tendonarm.sim.batch import default_jobs

        workers = default_jobs()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError(f"--workers must be a positive integer, got {workers!r}")
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",
        silence_logs=logging.ERROR,
    )
    return Client(cluster, set_as_default=False), cluster


def _n_slots(client) -> int:
    info = client.scheduler_info()
    return max(1, sum(w.get("nthreads", 1) for w in info.get("workers", {}).values()))


def sweep(
    scenario,
    grid: dict[str, Any] | list[str],
    *,
    seeds: int = 1,
    duration: float | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    out: str | Path | None = None,
    progress: bool = False,
    block_size: int | None = None,
    figure: bool = True,
):
    """Run a parameter sweep on dask.distributed; one row per run.

    Parameters
    ----------
    scenario : SystemParams or str
        The base scenario (a preset name or a TOML path).
    grid : dict or list of str
        ``{"environment.Ke": [2, 4, 8], ...}`` or ``["environment.Ke=2,4,8"]``:
        every combination is run.
    seeds : int
        Seeds per combination (``scenario.seed``, ``+1`` ...).
    duration : float, optional
        [s]; default the scenario's.
    workers : int, optional
        Processes of a new LocalCluster on this machine (default: the cores).
    scheduler : str, optional
        Address of a running dask scheduler (``tcp://host:8786``) instead.
    out : str or Path, optional
        Folder of ``results.parquet`` (and ``summary.png``); runs found there are
        not run again. Without it nothing is written.
    progress : bool
        A progress bar on stderr.
    block_size : int, optional
        Runs per task; default about four tasks per worker, at most 64 runs.
    figure : bool
        Write ``summary.png`` (with ``out``).

    Returns
    -------
    pandas.DataFrame
        One row per run of this grid: ``run_id``, the grid keys, ``seed``,
        ``diverged``, ``rms_q_error`` [rad], ``max_abs_tau_m`` [Nm],
        ``infeasible`` (clipped tension commands), ``Ke_hat_final``,
        ``De_hat_final`` (the on-line estimate's last value) and ``error``.
        ``df.attrs`` holds ``ran`` (runs simulated now), ``reused`` (found in
        ``out``) and ``wall_time_s``.

    Raises
    ------
    SweepIncomplete
        Some blocks were lost with their workers; the finished rows are saved
        and the same call completes the rest.
    SweepDependencyError
        dask.distributed or pandas is not installed (``pip install
        "tendonarm[sweep]"``); also an ``ImportError``.
    """
    missing = missing_dependency()
    if missing:
        raise SweepDependencyError(missing)
    import pandas as pd

    started = time.perf_counter()
    base = _load_scenario(scenario)
    if duration is not None and not duration > 0:
        raise ParameterError(f"--duration must be > 0 s, got {duration}")
    grid = parse_grid(base, grid)
    plan = plan_runs(base, grid, seeds, duration)
    out_dir = Path(out) if out is not None else None
    done = _done_rows(out_dir) if out_dir is not None else {}
    todo = [r for r in plan if r.run_id not in done]
    reused = len(plan) - len(todo)
    meta = {
        "scenario": base.name,
        "grid": grid,
        "seeds": seeds,
        "duration": duration if duration is not None else base.duration,
        "units": METRICS,
    }
    lost: list[Run] = []
    if todo:
        if out_dir is not None:
            (out_dir / PARTS).mkdir(parents=True, exist_ok=True)
            write_text_atomic(out_dir / "sweep.json", json.dumps(meta, indent=2) + "\n")
        try:
            lost = _execute(
                base, todo, duration, workers, scheduler, out_dir, done, progress, block_size
            )
        except KeyboardInterrupt:
            if out_dir is not None:  # every finished row into results.parquet, then stop
                _merge(out_dir, plan, done, meta)
            raise
    rows = (
        _merge(out_dir, plan, done, meta)
        if out_dir is not None
        else [done[r.run_id] for r in plan if r.run_id in done]
    )
    df = pd.DataFrame(_uniform(rows) if rows else [], columns=_columns(grid))
    df.attrs.update(
        ran=len(todo) - len(lost),
        reused=reused,
        wall_time_s=time.perf_counter() - started,
    )
    if out_dir is not None and figure and len(df):
        from tendonarm.sweeps.figure import plot_sweep, save_summary

        save_summary(plot_sweep(df, list(grid), units=_units(base, grid)), out_dir / "summary.png")
    if lost:
        raise SweepIncomplete(
            f"{len(lost)} of {len(plan)} runs were lost with their workers; "
            f"{len(rows)} rows are saved"
            + (
                f" in {out_dir / RESULTS}; run the same command again to complete the rest"
                if out_dir is not None
                else ""
            )
        )
    return df


def _units(base: SystemParams, grid) -> dict[str, str]:
    """Units of the grid keys the figure can name (the environment's and the duration)."""
    from tendonarm.sim.simulator import ENV_UNITS

    ke, de = ENV_UNITS[base.environment.kind]
    known = {"environment.Ke": ke, "environment.De": de, "duration": "s", "environment.q_c": "rad"}
    return {k: known[k] for k in grid if k in known}


def _columns(grid) -> list[str]:
    return ["run_id", *grid, "seed", *METRICS, "error", *code_version()]


def _check_code(rows: list[dict], mine: dict[str, str]) -> None:
    """Refuse rows that another version of tendonarm computed (a worker not upgraded)."""
    for row in rows:
        theirs = {k: row.get(k) for k in mine}
        if theirs != mine:
            raise TendonarmError(
                f"a dask worker runs tendonarm {theirs['tendonarm_version']} (kernels "
                f"{theirs['kernel_hash']}) but this client {mine['tendonarm_version']} (kernels "
                f"{mine['kernel_hash']}); install the same version on every machine"
            )


def _execute(base, todo, duration, workers, scheduler, out_dir, done, progress, block_size):
    """Submit the blocks, save each as it returns; return the runs that were lost."""
    from distributed import as_completed

    from tendonarm.sim.startup import announce_compilation

    if scheduler is None and progress:
        announce_compilation("sweep")  # the local workers share this machine's cache
    client, cluster = _client(workers, scheduler)
    mine = code_version()
    lost: list[Run] = []
    bar = None
    try:
        slots = _n_slots(client)
        size = block_size or max(1, min(64, math.ceil(len(todo) / (4 * slots))))
        blocks = [todo[i : i + size] for i in range(0, len(todo), size)]
        base_f = client.scatter(base, broadcast=True)
        futures = {}
        for b in blocks:
            key = f"tendonarm-sweep-{b[0].run_id}-{len(b)}"
            futures[client.submit(run_block, base_f, b, duration, key=key, pure=False)] = b
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=len(todo), unit="run", desc=f"sweep {base.name}", file=sys.stderr)
        for fut in as_completed(futures, loop=client.loop):
            b = futures[fut]
            try:
                rows = fut.result()
            except Exception as exc:
                if _is_lost_worker(exc):
                    lost += b
                    continue
                raise
            _check_code(rows, mine)
            for row in rows:
                done[row["run_id"]] = row
            if out_dir is not None:
                _write_rows(out_dir / PARTS / f"{b[0].run_id}-{len(b)}.parquet", rows)
            if bar is not None:
                bar.update(len(b))
    finally:
        if bar is not None:
            bar.close()
        if cluster is not False:  # False: the caller's client, left open
            client.close()
        if cluster:
            cluster.close()
    return lost


def _is_lost_worker(exc: BaseException) -> bool:
    from distributed.scheduler import KilledWorker

    return isinstance(exc, KilledWorker | OSError | TimeoutError) or type(exc).__name__ in (
        "CommClosedError",
        "FutureCancelledError",
    )
