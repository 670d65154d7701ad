"""Sweeps on real dask clusters (a LocalCluster, or `dask scheduler` and `dask worker` processes
from conftest.py, on localhost): rows, resumption, lost workers."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pyarrow.parquet as pq
import pytest
from distributed import Client, LocalCluster

import tendonarm
from tendonarm.errors import ParameterError
from tendonarm.sim import simulate
from tendonarm.sweeps import SweepIncomplete, parse_grid, plan_runs, row_of_result

KE = [2.0, 4.0, 6.0, 8.0]
ONLINE = {"environment.Ke": KE, "controller.env_compensation": ["online"]}


def test_online_estimation_sweep_rows_equal_simulate(tmp_path):
    """4 Ke x 2 seeds on a new LocalCluster: 8 rows, Ke_hat within 5 %, equal to simulate."""
    df = tendonarm.sweep("arm1x2", ONLINE, seeds=2, duration=5.0, workers=2, out=tmp_path)
    assert len(df) == 8 and df.attrs["ran"] == 8 and not df["diverged"].any()
    assert list(df.columns[:4]) == [
        "run_id",
        "environment.Ke",
        "controller.env_compensation",
        "seed",
    ]
    np.testing.assert_array_less(np.abs(df["Ke_hat_final"] / df["environment.Ke"] - 1), 0.05)
    base = tendonarm.make("arm1x2")
    for run in plan_runs(base, parse_grid(base, ONLINE), 2, 5.0):
        want = row_of_result(run, simulate(run.params(base, 5.0)))
        got = df[df["run_id"] == run.run_id].iloc[0]
        for key in ("rms_q_error", "max_abs_tau_m", "Ke_hat_final", "De_hat_final"):
            assert got[key] == pytest.approx(want[key], rel=1e-12, abs=0), key
        assert got["infeasible"] == want["infeasible"] and got["seed"] == want["seed"]
    on_disk = pq.read_table(tmp_path / "results.parquet").to_pandas()
    assert list(on_disk["run_id"]) == list(df["run_id"])
    assert (tmp_path / "summary.png").stat().st_size > 10_000
    assert not (tmp_path / ".parts").exists()


def test_rerun_skips_done_runs_and_runs_only_new_ones(tmp_path, dask_scheduler):
    grid = {"environment.Ke": [2.0, 4.0]}
    first = tendonarm.sweep("arm1x2", grid, duration=0.5, scheduler=dask_scheduler,
                            out=tmp_path, figure=False)  # fmt: skip
    again = tendonarm.sweep("arm1x2", grid, duration=0.5, scheduler=dask_scheduler,
                            out=tmp_path, figure=False)  # fmt: skip
    assert (first.attrs["ran"], again.attrs["ran"], again.attrs["reused"]) == (2, 0, 2)
    assert first.equals(again)
    grid = {"environment.Ke": [2.0, 4.0, 5.0]}
    more = tendonarm.sweep("arm1x2", grid, duration=0.5, scheduler=dask_scheduler,
                           out=tmp_path, figure=False)  # fmt: skip
    assert (more.attrs["ran"], more.attrs["reused"], len(more)) == (1, 2, 3)


def test_a_diverging_run_is_a_row(tmp_path, dask_scheduler):
    stiff = tendonarm.make("arm1x2").with_changes(**{"plant_spring.a2": (2000.0, 2000.0)})
    df = tendonarm.sweep(stiff.replace(substeps=1), {"environment.Ke": [2.0, 4.0]}, duration=2.0,
                         scheduler=dask_scheduler, out=tmp_path)  # fmt: skip
    assert len(df) == 2 and df["diverged"].all()
    assert all("diverged" in e and "t = " in e for e in df["error"])


def test_grid_errors_are_one_line(dask_scheduler):
    for grid, words in [
        (["environment.Kx=1,2"], "not a parameter"),
        (["environment.Ke"], "KEY=V1,V2"),
        (["seed=1,2"], "--seeds"),
        (["environment.Ke=1,1"], "repeats"),
    ]:
        with pytest.raises(ParameterError, match=words):
            tendonarm.sweep("arm1x2", grid, scheduler=dask_scheduler)


def _worker_pids(client: Client) -> list[int]:
    return list(client.run(os.getpid).values())


def test_killing_a_worker_loses_no_finished_row(tmp_path):
    """SIGKILL one worker once the first blocks are saved: every saved row survives unchanged,
    and the rerun runs only what is missing (none, if dask moved the block to the other)."""
    grid = {"environment.Ke": list(np.linspace(1.0, 9.0, 24))}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as c:  # fmt: skip
        with Client(c) as client:
            victim = _worker_pids(client)[0]
        parts = tmp_path / ".parts"
        saved: dict[str, bytes] = {}

        def kill_after_first_part():
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                files = sorted(parts.glob("*.parquet")) if parts.is_dir() else []
                if len(files) >= 2:
                    for f in files:
                        saved[f.name] = f.read_bytes()
                    os.kill(victim, signal.SIGKILL)
                    return
                time.sleep(0.005)

        killer = threading.Thread(target=kill_after_first_part)
        killer.start()
        try:
            df = tendonarm.sweep("arm1x2", grid, duration=8.0, scheduler=c.scheduler_address,
                                 out=tmp_path, block_size=2, figure=False)  # fmt: skip
            ran = df.attrs["ran"]
        except SweepIncomplete:
            ran = None
        killer.join()
        assert saved, "the sweep finished before a worker could be killed"
        with Client(c) as client:  # it really died (the nanny started another)
            assert victim not in _worker_pids(client)
        rerun = tendonarm.sweep("arm1x2", grid, duration=8.0, scheduler=c.scheduler_address,
                                out=tmp_path, block_size=2, figure=False)  # fmt: skip
    assert len(rerun) == 24 and rerun["run_id"].is_unique
    assert rerun.attrs["ran"] == (0 if ran is not None else 24 - rerun.attrs["reused"])
    before = {r["run_id"]: r for f in saved.values() for r in pq.read_table(
        pa_buffer(f)).to_pylist()}  # fmt: skip
    after = rerun.set_index("run_id")
    for rid, row in before.items():
        assert after.loc[rid, "rms_q_error"] == row["rms_q_error"]


def pa_buffer(data: bytes):
    import pyarrow as pa

    return pa.BufferReader(data)


def test_a_grid_key_without_effect_is_refused():
    free = tendonarm.make("arm1x2").with_changes(**{"environment.kind": "none"})
    with pytest.raises(ParameterError, match="has no effect"):
        parse_grid(free, {"environment.Ke": [1.0, 2.0]})
    assert parse_grid(free, {"environment.kind": ["joint"], "environment.Ke": [1.0]})
